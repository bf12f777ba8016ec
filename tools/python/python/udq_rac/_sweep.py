"""The gain sweep of `rac sweep` from Python, on this machine or on a Ray cluster.

`sweep(config, backend="local")` runs it on this machine's threads; `backend="ray"` splits
it into deterministic shards (shard K of N holds runs K*R/N up to (K+1)*R/N of the R runs;
a run's result depends on its index alone), runs each shard as a Ray task (one CPU) and
merges them into the same `runs.csv`, `summary.json` and `pareto.png` as a local run, byte
for byte. The merge refuses shards of another sweep (another config or overrides) and
reports runs no shard holds.

From the command line (the same as the function, the report on stdout):

    python -m udq_rac.sweep --ray auto configs/sweeps/paper.toml --out out/sweep
    python -m udq_rac.sweep configs/sweeps/paper.toml            # local, like rac sweep

Every node of the cluster needs udq_rac installed and the sweep's files (the sweep file,
its scenario, the URDF) at the same path, or shipped with `runtime_env={"working_dir": ...}`
(tools/python/README.md: a cluster with Ray's cluster launcher or KubeRay).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple, Union

from . import _native

PathLike = Union[str, "os.PathLike[str]"]

#: The overrides of `rac sweep`'s flags of the same names.
OVERRIDES = ("draws", "grid_points", "duration", "seed")


def runs(config: PathLike, **overrides: Any) -> int:
    """The number of runs of the sweep `config` with `overrides`."""
    return _native.sweep_runs(os.fspath(config), **overrides)


#: Most runs in a shard of the default split (3-4 s of a 20 s run's simulation here).
SHARD_RUNS = 250


def default_shards(runs: int, cpus: int) -> int:
    """Shards of a sweep of `runs` runs on `cpus` CPUs when none are asked for: four per CPU,
    and more for a large sweep, so that none holds more than SHARD_RUNS runs. Contiguous
    shards differ in cost (their gains: 6.4 to 9.0 s for the 8 shards of 4000 runs here),
    and the last shard a worker takes leaves the others idle until it ends; small shards
    keep that short (a shard's own cost, reading the sweep file and building the chain, is
    about 10 ms)."""
    return max(4 * max(cpus, 1), -(-runs // SHARD_RUNS))


def _shard(config: str, index: int, count: int, overrides: Dict[str, Any]) -> Tuple[str, bytes, float]:
    """One shard's file name and bytes, and the seconds its runs took (what a Ray task
    runs, on one thread)."""
    t0 = time.perf_counter()
    data = _native.sweep_shard(config, index, count, threads=1, **overrides)
    return f"shard-{index}-of-{count}.csv", data, time.perf_counter() - t0


def sweep(
    config: PathLike,
    backend: str = "local",
    out: Optional[PathLike] = None,
    *,
    threads: Optional[int] = None,
    address: Optional[str] = None,
    shards: Optional[int] = None,
    runtime_env: Optional[Dict[str, Any]] = None,
    **overrides: Any,
) -> Dict[str, Any]:
    """Runs the sweep `config` (a `rac sweep` file) and writes `runs.csv`, `summary.json` and
    `pareto.png` under `out` (default: out/sweep), as `rac sweep --config CONFIG --out OUT`.

    backend: "local" (this machine, `threads` threads, default every core) or "ray" (shards
    as Ray tasks on the cluster at `address`, default: the one `RAY_ADDRESS` or `ray start`
    names, else a local one; `shards` shards, default four per CPU of the cluster and at
    least one per 250 runs (`default_shards`), at most one per run; `runtime_env` for the
    tasks, e.g. {"working_dir": "."}).
    overrides: draws, grid_points, duration [s], seed (`rac sweep`'s flags).

    Returns a dict: `out` (the directory), `report` (the text `rac sweep` prints),
    `summary` (summary.json, parsed), `runs` (the number of runs), `shards` (None locally),
    `wall_s` (the wall time of the runs and the merge), `task_s` (Ray: the seconds each
    shard's runs took inside its task; None locally).

    Raises ConfigError naming the file and the key (or the shard), RunError.
    """
    import json

    bad = sorted(set(overrides) - set(OVERRIDES))
    if bad:
        raise TypeError(f"unknown override {bad[0]!r}; expected one of {', '.join(OVERRIDES)}")
    config = os.fspath(config)  # as given: errors name it as rac sweep does
    out = os.path.abspath(os.fspath(out if out is not None else os.path.join("out", "sweep")))
    total = runs(config, **overrides)
    t0 = time.perf_counter()
    used = task_s = None
    if backend == "local":
        report = _native.sweep_local(config, out, threads=threads, **overrides)
    elif backend == "ray":
        report, used, task_s = _on_ray(config, out, total, address, shards, runtime_env, overrides)
    else:
        raise ValueError(f"backend: expected 'local' or 'ray', got {backend!r}")
    wall = time.perf_counter() - t0
    with open(os.path.join(out, "summary.json"), encoding="utf-8") as f:
        summary = json.load(f)
    return {"out": out, "report": report, "summary": summary, "runs": total, "shards": used, "wall_s": wall,
            "task_s": task_s}


def _on_ray(
    config: str,
    out: str,
    total: int,
    address: Optional[str],
    shards: Optional[int],
    runtime_env: Optional[Dict[str, Any]],
    overrides: Dict[str, Any],
) -> Tuple[str, int, List[float]]:
    import ray

    if not ray.is_initialized():
        ray.init(address=address, runtime_env=runtime_env, log_to_driver=False)
    if shards is None:
        shards = default_shards(total, int(ray.cluster_resources().get("CPU", 1)))
    shards = max(1, min(shards, total))
    # The tasks run elsewhere: the sweep file by its absolute path, or, with a working_dir
    # (the tasks run in Ray's copy of it), relative to that.
    where = os.path.abspath(config)
    if runtime_env and runtime_env.get("working_dir"):
        where = os.path.relpath(config, os.path.abspath(runtime_env["working_dir"]))
    task = ray.remote(num_cpus=1)(_shard)
    refs = [task.remote(where, k, shards, overrides) for k in range(shards)]
    done: List[Tuple[str, bytes, float]] = ray.get(refs)
    report = _native.sweep_merge(config, [(name, data) for name, data, _ in done], out, **overrides)
    return report, shards, [t for _, _, t in done]


def main(argv: Optional[List[str]] = None) -> int:
    """`python -m udq_rac.sweep`: the sweep on Ray (`--ray ADDRESS`) or locally."""
    ap = argparse.ArgumentParser(
        prog="python -m udq_rac.sweep",
        description="rac sweep's gain sweep, on this machine or split into shards run as Ray tasks; "
        "the same runs.csv, summary.json and pareto.png either way.",
    )
    ap.add_argument("config", help="sweep file (rac sweep --config)")
    ap.add_argument("--ray", metavar="ADDRESS", help="Ray cluster address ('auto': the running one; "
                    "'local': start one in this process); without it the sweep runs locally")
    ap.add_argument("--shards", type=int,
                    help=f"shards (default: 4 per CPU of the cluster, at least one per {SHARD_RUNS} runs)")
    ap.add_argument("--threads", type=int, help="local threads (default: every core)")
    ap.add_argument("--out", default=os.path.join("out", "sweep"), help="output directory")
    ap.add_argument("--working-dir", help="Ray runtime_env working_dir shipped to every node")
    for name, kind in (("draws", int), ("grid-points", int), ("duration", float), ("seed", int)):
        ap.add_argument(f"--{name}", type=kind, help=f"override {name.replace('-', '_')}")
    a = ap.parse_args(argv)
    overrides = {k: v for k, v in (("draws", a.draws), ("grid_points", a.grid_points),
                                   ("duration", a.duration), ("seed", a.seed)) if v is not None}
    try:
        if a.ray:
            env = {"working_dir": a.working_dir} if a.working_dir else None
            address = None if a.ray == "local" else a.ray
            r = sweep(a.config, "ray", a.out, address=address, shards=a.shards, runtime_env=env, **overrides)
            how = f"{r['shards']} shards on Ray"
        else:
            r = sweep(a.config, "local", a.out, threads=a.threads, **overrides)
            how = "locally"
    except _native.UdqRacError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2 if isinstance(e, _native.ConfigError) else 1
    sys.stdout.write(r["report"])
    print(f"\n{r['runs']} runs {how} in {r['wall_s']:.1f} s wall; files in {Path(r['out'])}")
    return 0
