#!/usr/bin/env python3
"""rename_joint.py IN OUT: a copy of the URDF IN with every joint that shares its name with a
link renamed <name>_joint (pinocchio 4.1's buildReducedModel refuses such a model: "Several
frames match", e.g. Baxter's joint and link `right_hand`). Links, chain and inertias are
unchanged, so link names (base, tip) still name the same bodies."""
import sys
import xml.etree.ElementTree as ET

if len(sys.argv) != 3:
    sys.exit("usage: rename_joint.py IN.urdf OUT.urdf")
src, dst = sys.argv[1], sys.argv[2]
try:
    text = open(src, encoding="utf-8").read()
    root = ET.fromstring(text)
except (OSError, ET.ParseError) as e:
    sys.exit(f"{src}: expected a readable URDF (XML): {e}")
clash = {l.get("name") for l in root.iter("link")} & {j.get("name") for j in root.iter("joint")}
for name in sorted(clash):
    text = text.replace(f'<joint name="{name}"', f'<joint name="{name}_joint"')
open(dst, "w", encoding="utf-8").write(text)
print(f"{dst}: joints renamed: {', '.join(sorted(clash)) or 'none'}", file=sys.stderr)
