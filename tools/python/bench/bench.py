"""udq_rac against pinocchio's Python bindings and against the `rac` binary: medians of
repeated timings, printed (figures depend on the host and its load: quote them with the
date and "measured under load" on the shared machines).

    target/ext/venv/bin/python tools/python/bench/bench.py            # every section
    target/ext/venv/bin/python tools/python/bench/bench.py --only model,batch

Sections:
  model     per call on Baxter's right arm: udq_rac's fk_jacobian (LOCAL_WORLD_ALIGNED; and
            fk + jacobian as two calls)
            against pinocchio's forwardKinematics + computeJointJacobians +
            updateFramePlacement + getFrameJacobian (and the leanest pinocchio variant,
            computeJointJacobians + updateFramePlacement + getFrameJacobian);
  batch     per state, N = 10 000 states: udq_rac's batched calls (fk + jacobian, H, RNEA,
            ABA) against a Python loop over pinocchio (the same quantity);
  simulate  udq_rac.simulate(paper scenario) against `rac sim` (the process, its start
            included);
  ray       the sweep on a real local Ray cluster of 1 and of 2 worker CPUs (`ray start
            --head --num-cpus K`, one at a time, each stopped after its sweep) and locally
            on 1 and 2 threads (`--sweep-local`), alternating: the scaling and the
            distribution's cost per run.
"""

import argparse
import os
import signal
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

import udq_rac
from udq_rac._sweep import runs as sweep_runs

ROOT = Path(__file__).resolve().parents[3]
# Ray on loopback only, set before ray is imported (tools/python/tests/conftest.py says why).
os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
sys.path.insert(0, str(ROOT / "tools" / "fixtures"))


def median_call(f, reps: int, rounds: int = 7) -> float:
    """Median over `rounds` of the mean time of one call over `reps` calls [s]."""
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(reps):
            f()
        times.append((time.perf_counter() - t0) / reps)
    return statistics.median(times)


def baxter():
    import gen_fixtures as gf
    import pinocchio as pin

    urdf, base, tip = ROOT / "configs/robots/baxter/baxter.urdf", "base", "right_hand"
    full, _, _ = gf.load_full_model(str(urdf))
    model, _ = gf.reduce_to_chain(full, gf.path_joints(full, base, tip))
    return pin, model, model.createData(), gf.body_frame(model, tip), udq_rac.Chain.from_urdf(urdf, base, tip)


def section_model():
    pin, m, d, fid, arm = baxter()
    q = np.random.default_rng(1).uniform(-1, 1, 7)
    lwa = pin.LOCAL_WORLD_ALIGNED

    def ours():
        arm.fk_jacobian(q, "local_world_aligned")

    def ours_two():
        arm.fk(q)
        arm.jacobian(q, "local_world_aligned")

    def theirs():
        pin.forwardKinematics(m, d, q)
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacement(m, d, fid)
        pin.getFrameJacobian(m, d, fid, lwa)

    def theirs_lean():
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacement(m, d, fid)
        pin.getFrameJacobian(m, d, fid, lwa)

    a, a2, b, c = (median_call(f, 20000) for f in (ours, ours_two, theirs, theirs_lean))
    print("model, per call, Baxter right arm (fk 4x4 + LOCAL_WORLD_ALIGNED jacobian), median of 7 x 20000 calls")
    print(f"  udq_rac  fk_jacobian (one call)                               {a * 1e6:7.2f} us")
    print(f"  udq_rac  fk + jacobian (two calls)                            {a2 * 1e6:7.2f} us   ratio {a2 / b:.2f} / {a2 / c:.2f}")
    print(f"  pinocchio forwardKinematics + computeJointJacobians + frame   {b * 1e6:7.2f} us   ratio {a / b:.2f}")
    print(f"  pinocchio computeJointJacobians + frame (leanest)             {c * 1e6:7.2f} us   ratio {a / c:.2f}")


def section_batch(n: int = 10_000):
    pin, m, d, fid, arm = baxter()
    rng = np.random.default_rng(2)
    Q, V, A = rng.uniform(-1, 1, (n, 7)), rng.uniform(-1, 1, (n, 7)), rng.uniform(-1, 1, (n, 7))
    lwa = pin.LOCAL_WORLD_ALIGNED

    def loop(f):
        def run():
            for i in range(n):
                f(i)
        return run

    def kin(i):
        pin.computeJointJacobians(m, d, Q[i])
        pin.updateFramePlacement(m, d, fid)
        pin.getFrameJacobian(m, d, fid, lwa)

    cases = [
        ("fk + jacobian", lambda: arm.fk_jacobian(Q, "local_world_aligned"), loop(kin)),
        ("mass_matrix (crba)", lambda: arm.mass_matrix(Q), loop(lambda i: pin.crba(m, d, Q[i]))),
        ("rnea", lambda: arm.rnea(Q, V, A), loop(lambda i: pin.rnea(m, d, Q[i], V[i], A[i]))),
        ("aba", lambda: arm.aba(Q, V, A), loop(lambda i: pin.aba(m, d, Q[i], V[i], A[i]))),
    ]
    print(f"batch, per state, N = {n} states, median of 5 rounds")
    for name, ours, theirs in cases:
        a, b = median_call(ours, 1, 5) / n, median_call(theirs, 1, 5) / n
        print(f"  {name:20s} udq_rac batched {a * 1e9:8.0f} ns   pinocchio loop {b * 1e9:8.0f} ns   {b / a:5.1f}x")


def section_simulate(rounds: int = 5):
    scenario = ROOT / "configs/scenarios/paper.toml"
    rac = ROOT / "target/release/rac"
    ours, theirs = [], []
    for _ in range(rounds):  # alternating, so both see the same load
        t0 = time.perf_counter()
        udq_rac.simulate(scenario)
        ours.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        subprocess.run([rac, "sim", "--scenario", scenario], check=True, capture_output=True)
        theirs.append(time.perf_counter() - t0)
    a, b = statistics.median(ours), statistics.median(theirs)
    print(f"simulate, paper scenario (20 s, 4001 ticks), median of {rounds} alternating runs")
    print(f"  udq_rac.simulate {a * 1e3:7.1f} ms   rac sim (process) {b * 1e3:7.1f} ms   ratio {a / b:.3f}")


class RayHead:
    """`ray start --head --num-cpus K --block` in a session of its own, ended by its group."""

    def __init__(self, cpus: int, temp: Path):
        import socket

        def port():
            with socket.socket() as s:
                s.bind(("127.0.0.1", 0))
                return s.getsockname()[1]

        self.port = port()
        ray_exe = str(Path(sys.executable).with_name("ray"))
        self.p = subprocess.Popen(
            [ray_exe, "start", "--head", "--block", "--num-cpus", str(cpus), "--port", str(self.port),
             "--node-ip-address", "127.0.0.1", "--temp-dir", str(temp), "--include-dashboard", "false",
             "--disable-usage-stats"],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True,
            env=dict(os.environ, RAY_USAGE_STATS_ENABLED="0"))
        ready = threading.Event()

        def read():
            for line in self.p.stdout:
                if "Ray runtime started" in line:
                    ready.set()

        threading.Thread(target=read, daemon=True).start()
        if not ready.wait(180):
            self.stop()
            raise RuntimeError("ray start did not come up")
        self.address = f"127.0.0.1:{self.port}"

    def stop(self):
        import ray

        if ray.is_initialized():
            ray.shutdown()
        self.p.send_signal(signal.SIGTERM)
        try:
            self.p.wait(60)
        except subprocess.TimeoutExpired:
            pass
        try:
            os.killpg(self.p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def section_ray(draws: int, duration: float, rounds: int, local: list):
    """The sweep on a real local cluster of 1 and of 2 worker CPUs and locally on each of
    `local`'s thread counts, alternating for `rounds` rounds (the host's load drifts):
    medians. One cluster runs at a time (`ray start` before its sweep, stopped after), so no
    idle cluster's daemons share the CPUs with the one measured. The distribution's cost per
    run: the Ray run's wall time less the time its shards' runs took inside their tasks (per
    worker), over the runs. The files are compared with the first local run's."""
    import tempfile

    import ray

    config = ROOT / "configs/sweeps/paper.toml"
    over = {"draws": draws, "duration": duration}
    runs = sweep_runs(config, **over)
    out = Path(tempfile.mkdtemp(prefix="udq-rac-bench-"))
    print(f"ray, the paper sweep with draws = {draws}, duration = {duration} s: {runs} runs, "
          f"{rounds} alternating rounds, medians")
    walls = {k: [] for k in [f"local {t}" for t in local] + ["ray 1", "ray 2"]}
    cost = {1: [], 2: []}
    shards = {}
    same = True
    reference = out / f"local-{local[0]}"
    for r in range(rounds):
        for threads in local:
            res = udq_rac.sweep(config, out=out / f"local-{threads}", threads=threads, **over)
            walls[f"local {threads}"].append(res["wall_s"])
        for cpus in (1, 2):
            head = RayHead(cpus, out / f"ray-{cpus}-{r}")
            try:
                res = udq_rac.sweep(config, backend="ray", out=out / f"ray-{cpus}-out",
                                    address=head.address, **over)
            finally:
                head.stop()
            walls[f"ray {cpus}"].append(res["wall_s"])
            shards[cpus] = res["shards"]
            cost[cpus].append((res["wall_s"] - sum(res["task_s"]) / cpus) / runs)
            same &= all((out / f"ray-{cpus}-out" / f).read_bytes() == (reference / f).read_bytes()
                        for f in ("runs.csv", "summary.json", "pareto.png"))
    m = {k: statistics.median(v) for k, v in walls.items()}
    for k, v in walls.items():
        print(f"  {k:8s} {m[k]:7.1f} s   ({', '.join(f'{x:.1f}' for x in v)})")
    print(f"  shards: {shards[1]} on 1 worker, {shards[2]} on 2")
    scaling = (f"   local 2 / 1 threads: {m['local 2'] / m['local 1']:.2f}"
               if {"local 1", "local 2"} <= m.keys() else "")
    print(f"  Ray 2 workers / 1 worker: {m['ray 2'] / m['ray 1']:.2f}{scaling}   "
          f"files identical to the local run: {same}")
    print(f"  distribution's cost per run (wall - task time per worker, over the runs): "
          f"1 worker {statistics.median(cost[1]) * 1e3:.2f} ms, 2 workers {statistics.median(cost[2]) * 1e3:.2f} ms, "
          f"of {m[f'local {local[0]}'] * local[0] / runs * 1e3:.2f} ms a run locally ({local[0]} threads)")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="model,batch,simulate,ray")
    ap.add_argument("--sweep-draws", type=int, default=20, help="the ray section's draws (20: the default sweep)")
    ap.add_argument("--sweep-duration", type=float, default=20.0)
    ap.add_argument("--sweep-rounds", type=int, default=2)
    ap.add_argument("--sweep-local", default="1,2", help="the ray section's local thread counts (the first: the files' reference)")
    a = ap.parse_args()
    only = a.only.split(",")
    print(time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), f"on {os.cpu_count()} CPUs")
    if "model" in only:
        section_model()
    if "batch" in only:
        section_batch()
    if "simulate" in only:
        section_simulate()
    if "ray" in only:
        section_ray(a.sweep_draws, a.sweep_duration, a.sweep_rounds, [int(t) for t in a.sweep_local.split(",")])


if __name__ == "__main__":
    main()
