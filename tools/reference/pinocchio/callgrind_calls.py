"""Instructions per call of each function in a callgrind profile: a load-independent
cross-check of `run.sh`'s timings (the count, not the time, of what a call executes).

    valgrind --tool=callgrind --callgrind-out-file=P.out target/release/rac-bench model \
        --samples 2 --batch 500
    valgrind --tool=callgrind --callgrind-out-file=Q.out target/pinocchio/bench \
        target/pinocchio/baxter-pinocchio.urdf base right_hand 64 500 2 1
    python3 callgrind_calls.py P.out 'model::|aba::'      # regex on the function name

For every function that was called: its calls, the instructions (Ir) of those calls
including their callees, and Ir per call, largest total first. Inlined functions do not
appear: their cost is their caller's.
"""

import collections
import re
import sys


def per_call(path):
    names, calls, inclusive = {}, collections.Counter(), collections.Counter()

    def name(spec):
        # Compressed names: "(id) name" defines id, "(id)" refers to it.
        m = re.match(r"\((\d+)\)(?: (.*))?$", spec)
        if not m:
            return spec
        if m.group(2):
            names[m.group(1)] = m.group(2)
        return names.get(m.group(1), spec)

    callee, pending = None, None
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            line = line.rstrip("\n")
            if line.startswith("cfn="):
                callee = name(line[4:])
            elif line.startswith("fn="):
                name(line[3:])
            elif line.startswith("calls="):
                pending = int(line[6:].split()[0])
            elif pending is not None and line[:1] and (line[0].isdigit() or line[0] in "+-*"):
                # The cost line after calls=: position, then the inclusive Ir of the calls.
                fields = line.split()
                calls[callee] += pending
                inclusive[callee] += int(fields[1]) if len(fields) > 1 else 0
                pending = None
    return calls, inclusive


def main():
    if len(sys.argv) not in (2, 3):
        sys.exit(f"usage: {sys.argv[0]} CALLGRIND_OUT [FUNCTION_REGEX]")
    calls, inclusive = per_call(sys.argv[1])
    pattern = re.compile(sys.argv[2]) if len(sys.argv) == 3 else None
    for fn in sorted(calls, key=lambda k: -inclusive[k]):
        if pattern is None or pattern.search(fn):
            print(f"{inclusive[fn] / calls[fn]:12.1f} Ir/call {calls[fn]:>9} calls  {fn[:160]}")


if __name__ == "__main__":
    main()
