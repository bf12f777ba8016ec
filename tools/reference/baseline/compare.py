#!/usr/bin/env python3
"""Alternate two builds' `rac-bench throughput --json` and print their lockstep rates.

Usage: compare.py --rounds R --duration D  NAME_A BENCH_A DIR_A  NAME_B BENCH_B DIR_B

Each round runs A then B (each bench from its own tree, with its own default placements).
Printed: every placement's simulated seconds per wall second (median over the rounds and
range), the in-process loop beside them, and B's placements over A's best placement and over
A's same placement, each ratio paired (this round's B over this round's A), median and range.
"""
import argparse
import json
import statistics
import subprocess
import sys


def label(p):
    pl = p["placement"]
    kind = "same core" if pl["plant_side_core"] == pl["controller_core"] else "cross-core"
    spin = f" spin {pl['spin_us']} µs" if pl.get("spin_us") else ""
    return f"{kind} ({pl['plant_side_core']}, {pl['controller_core']}){spin}"


def run(bench, cwd, duration):
    out = subprocess.run(
        [bench, "throughput", "--json", "--runs", "1", "--duration", str(duration)],
        cwd=cwd, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"compare.py: {bench} throughput failed:\n{out.stderr[-2000:]}")
    j = json.loads(out.stdout)
    rates = {label(p): p["sim_per_wall"] for p in j["placements"]}
    rates["in process (no IPC)"] = j["in_process"]["closed_loop_sim_per_wall"]
    return rates


def spread(xs, digits=1):
    m, lo, hi = statistics.median(xs), min(xs), max(xs)
    return f"{m:.{digits}f} ({lo:.{digits}f}-{hi:.{digits}f})"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--duration", type=float, default=100)
    ap.add_argument("sides", nargs=6)
    a = ap.parse_args()
    sides = [tuple(a.sides[i:i + 3]) for i in (0, 3)]
    rounds = []
    for r in range(a.rounds):
        rounds.append([run(bench, cwd, a.duration) for _, bench, cwd in sides])
        print(f"compare.py: round {r + 1} of {a.rounds} done", file=sys.stderr, flush=True)
    (name_a, _, _), (name_b, _, _) = sides
    print(f"lockstep sim-s per wall-s, median (range) over {a.rounds} alternating rounds")
    for side, (name, _, _) in enumerate(sides):
        print(f"\n{name}:")
        for key in rounds[0][side]:
            print(f"  {key:<34} {spread([r[side][key] for r in rounds])}")
    lockstep = lambda rates: {k: v for k, v in rates.items() if not k.startswith("in process")}
    print(f"\n{name_b} over {name_a}, paired per round:")
    for key in lockstep(rounds[0][1]):
        best = [r[1][key] / max(lockstep(r[0]).values()) for r in rounds]
        line = f"  {key:<34} over A's best placement {spread(best, 2)}"
        if key in rounds[0][0]:
            same = [r[1][key] / r[0][key] for r in rounds]
            line += f"   over A's same placement {spread(same, 2)}"
        print(line)
    ip = [r[1]["in process (no IPC)"] / r[0]["in process (no IPC)"] for r in rounds]
    print(f"  {'in process (no IPC)':<34} over A's in process {spread(ip, 2)}")


if __name__ == "__main__":
    main()
