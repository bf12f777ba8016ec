#!/usr/bin/env python3
"""compare.py --out F.json [--statistic min|median] [--build TEXT] [--core C] [--cxx FLAGS] [--rust FLAGS] ROUND_FILES...

The table run.sh prints: per quantity, the project's ns per call (`rac-bench model --json`),
pinocchio's best variant's (bench.cpp) and their ratio. A round's figure of a side is its
fastest sample (--statistic min, the default: on a shared host other work only ever adds
time, so the fastest of many samples is the least disturbed) or its median sample; each
side's figure is the median over the rounds of that; a pinocchio variant is chosen by it. The ratio is paired: each round's project figure over the same round's best pinocchio
variant (the two measured one right after the other), then the median of those and their
range, so that a host that runs faster or slower from one round to the next moves both sides
of a ratio together. ROUND_FILES are the JSON outputs of both sides, a project file before
the pinocchio file of its round; F.json gets everything."""
import argparse
import json
import statistics
import sys

# Where the two sides compute different things for the same quantity.
NOTES = {
    "fk": "project: tip pose (unit dual quaternion) only; pinocchio: the SE3 of every joint, then the tip frame",
    "jacobian": "both from q: FK + every joint's screw in the base frame at its origin (pinocchio WORLD)",
    "jdot_qd": "both from (q, q'): project FK + screw recursion; pinocchio joint accelerations at q''=0, the tip's moved to WORLD",
    "mass_matrix": "pinocchio's crba fills the upper triangle only, the project's H is full",
    "coriolis_gravity": "project: C q' and G apart in one pass; pinocchio's nonLinearEffects and rnea(q,v,0) give only their sum",
    "rnea": "same output tau; project on screws in the base frame, pinocchio in LOCAL joint frames",
    "aba": "same output q''; project: the plant's ABA (plant/src/sim/aba.rs)",
    "per_tick": "project Chain::terms: pose, J, J q', J'q', H full, C q' and G apart; pinocchio: the same outputs from its "
    "algorithms (H upper triangle, C q' = nle - g left undone; computeAllTerms also computes CoM, its Jacobian, "
    "centroidal momentum and energies)",
}


def load(path):
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except (OSError, json.JSONDecodeError) as e:
        sys.exit(f"{path}: expected one JSON object from rac-bench model or bench.cpp: {e}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--build", default="build time unknown", help="how the C++ side was built: time")
    ap.add_argument("--core", default=None)
    ap.add_argument("--cxx", default="")
    ap.add_argument("--rust", default="")
    ap.add_argument("--statistic", choices=["min", "median"], default="min")
    ap.add_argument("files", nargs="+")
    a = ap.parse_args()
    runs = [(p, load(p)) for p in a.files]
    project = [r for _, r in runs if "pinocchio" not in r]
    pin = [r for _, r in runs if "pinocchio" in r]
    if not project or len(project) != len(pin):
        sys.exit("compare.py: expected as many outputs of rac-bench model as of bench.cpp, one pair per round")

    stat = a.statistic + "_ns"
    names = [q["name"] for q in project[0]["quantities"]]
    rows = {}
    for name in names:
        try:
            ours = [next(q[stat] for q in r["quantities"] if q["name"] == name) for r in project]
            variants = {v: [r["quantities"][name][v][stat] for r in pin] for v in pin[0]["quantities"][name]}
        except KeyError as e:
            sys.exit(f"compare.py: an output has no {e} (quantity {name}, statistic {stat}): rebuild both sides")
        best = min(variants, key=lambda v: statistics.median(variants[v]))
        p, b = statistics.median(ours), statistics.median(variants[best])
        paired = [o / min(ns[r] for ns in variants.values()) for r, o in enumerate(ours)]
        rows[name] = {
            "project_ns": p,
            "project_rounds_ns": ours,
            "pinocchio_ns": b,
            "pinocchio_variant": best,
            "pinocchio_variants_rounds_ns": variants,
            "ratio": statistics.median(paired),
            "ratio_rounds": paired,
            "computes": next(q["computes"] for q in project[0]["quantities"] if q["name"] == name),
            "note": NOTES.get(name, ""),
        }

    def maxdiff(key):
        return max(abs(x - y) for x, y in zip(project[0]["check"][key], pin[0]["check"][key]))

    check = {"max_abs_diff_rnea_tau0": maxdiff("rnea_tau0"), "max_abs_diff_jdot_qd0": maxdiff("jdot_qd0")}
    cfg = project[0]["config"]
    m = project[0]["machine"]
    print(f"\nproject (rac-bench model) beside pinocchio {pin[0]['pinocchio']} (C++), {project[0]['chain']}, "
          f"{project[0]['dof']} joints")
    print(f"machine: {m['cpus']} CPUs, {m.get('cpu_model')}; load at start {m.get('load_average')}")
    print(f"both sides: {len(project)} alternating rounds, pinned to CPU {a.core}, {cfg['states']} states (seed "
          f"{cfg['seed']}), {cfg['samples']} samples x {cfg['batch']} calls; figure = median over rounds of each "
          f"round's {a.statistic} sample's ns per call;\nratio = median over rounds of that round's project / best pinocchio variant "
          "(paired), with its range over the rounds")
    print(f"rust: {a.rust}")
    print(f"c++ : {a.cxx} (pinocchio header-only templates compiled here; {a.build})")
    ok = max(check.values()) < 1e-6
    print(f"same model and states: max |d tau| = {check['max_abs_diff_rnea_tau0']:.1e} N m, "
          f"max |d J'q'| = {check['max_abs_diff_jdot_qd0']:.1e}" + ("" if ok else "  WARNING: the sides differ"))
    print()
    print(f"{'quantity':<17}{'project ns':>11}{'pinocchio ns':>13}  {'ratio':>6}  {'range':>11}  pinocchio variant")
    for name, r in rows.items():
        lo, hi = min(r["ratio_rounds"]), max(r["ratio_rounds"])
        print(f"{name:<17}{r['project_ns']:>11.1f}{r['pinocchio_ns']:>13.1f}  {r['ratio']:>6.2f}  "
              f"{lo:>5.2f}-{hi:<5.2f}  {r['pinocchio_variant']}")
    print("\nratio = project / pinocchio (below 1: the project is faster)\n\nall pinocchio variants (ns per round):")
    for name, r in rows.items():
        for v, ns in r["pinocchio_variants_rounds_ns"].items():
            print(f"  {name:<17}{' '.join(f'{x:8.1f}' for x in ns)}  {v}")
    print("\nproject rounds (ns):")
    for name, r in rows.items():
        print(f"  {name:<17}{' '.join(f'{x:8.1f}' for x in r['project_rounds_ns'])}  {r['computes']}")
    print("\nwhere the sides differ:")
    for name, r in rows.items():
        print(f"  {name:<17}{r['note']}")
    report = {"rounds": len(project), "statistic": a.statistic, "core": a.core, "rust": a.rust, "cxx": a.cxx, "build": a.build,
              "pinocchio": pin[0]["pinocchio"], "machine": m, "config": cfg, "check": check, "quantities": rows}
    with open(a.out, "w", encoding="utf-8") as f:
        json.dump(report, f, indent=1)
    print(f"\nwritten: {a.out}")


if __name__ == "__main__":
    main()
