"""A worked example of udq_rac's goal client: drive the running simulator from Python and
plot the tracking error.

    python tools/python/examples/goal_sequence.py --out out/examples/goal_sequence.png
    python tools/python/examples/goal_sequence.py --prefix rac   # attach to a running one

(run from the repository root after `cargo build --release` and tools/setup, or `pip
install ./tools/python matplotlib`). Without --prefix it starts `rac-plant` and an idle
`rac-controller` (configs/scenarios/paper_idle.toml: Baxter's right arm, holding its tip
and waiting for goals) on a prefix of its own, and stops them at the end. Then:
  1. loads the arm's URDF (`Chain.from_urdf`) and reads the tip pose T₀ in the base frame
     B by forward kinematics of the plant's measured joint positions;
  2. sends a goal sequence with the orientation of T₀ kept: three `goto`s to the corners
     of a 6 cm square in B's y-z plane, each waited for, then one blended `waypoints`
     goal back through the square's centre to T₀;
  3. meanwhile reads the controller's telemetry (about 10 Hz: the tracking error
     ‖p_d − p‖ [m] and the orientation error [rad]) and the plant's joint states (the tip
     by FK, its distance to the goal being followed);
  4. plots both against time with matplotlib (Agg) into --out and prints, per goal, the
     planned duration and the tip's final distance from the goal by FK.
"""

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import udq_rac  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
SCENARIO = ROOT / "configs/scenarios/paper_idle.toml"


def start_system(bin_dir: Path, prefix: str, stall: int, logs: Path):
    """`rac-plant` and an idle `rac-controller` on `prefix` (their logs in `logs`)."""
    logs.mkdir(parents=True, exist_ok=True)
    common = ["--scenario", str(SCENARIO), "--prefix", prefix]
    plant = subprocess.Popen([bin_dir / "rac-plant", *common, "--command-timeout-periods", str(stall)],
                             stdout=open(logs / "plant.log", "w"), stderr=subprocess.STDOUT)
    controller = subprocess.Popen([bin_dir / "rac-controller", *common, "--max-state-age-periods", str(stall)],
                                  stdout=open(logs / "controller.log", "w"), stderr=subprocess.STDOUT)
    return [controller, plant]


def stop_system(processes) -> None:
    for p in processes:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()


class Log:
    """What the script reads while the goals run, against the monotonic clock [s] (the
    telemetry's stamps are the controller's CLOCK_MONOTONIC, the same clock)."""

    def __init__(self, monitor, chain, t0_ns: int):
        self.monitor, self.chain, self.t0_ns = monitor, chain, t0_ns
        self.telemetry = []  # (t, position error [m], orientation error [rad])
        self.to_goal = []  # (t, distance of the FK tip from the goal's target [m])
        self.seen = -1
        self.last_state = -1

    def sample(self, target) -> None:
        self.monitor.poll()
        t = self.monitor.telemetry
        if t is not None and t["sequence"] != self.seen:
            self.seen = t["sequence"]
            self.telemetry.append(((t["timestamp_ns"] - self.t0_ns) * 1e-9, t["position_error_m"],
                                   t["orientation_error_rad"]))
        s = self.monitor.state
        if s is not None and s["sequence"] != self.last_state and target is not None:
            self.last_state = s["sequence"]
            tip = self.chain.fk(s["q"])[:3, 3]
            self.to_goal.append(((time.monotonic_ns() - self.t0_ns) * 1e-9, np.linalg.norm(tip - target)))

    def follow(self, client, goal: int, target, settle: float = 0.5) -> dict:
        """Samples every 5 ms until `goal` ends, then `settle` s more; its final status
        (raises as `client.wait` does when it was not reached), with `distance_m`: the FK
        tip's distance from `target` at the end of the settling."""
        while (st := client.status(goal)) is None or st["state"] in ("accepted", "active"):
            self.sample(target)
            time.sleep(0.005)
        done = client.wait(goal, timeout=1.0)
        end = time.monotonic() + settle
        while time.monotonic() < end:
            self.sample(target)
            time.sleep(0.005)
        done["distance_m"] = self.to_goal[-1][1]
        return done


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/examples/goal_sequence.png")
    ap.add_argument("--prefix", help="attach to the controller on this service prefix instead of starting one")
    ap.add_argument("--bin-dir", default=str(ROOT / "target/release"), help="where rac-plant and rac-controller are")
    ap.add_argument("--stall-periods", type=int, default=20,
                    help="the plant's watchdog and the controller's state-age limit [control periods]")
    a = ap.parse_args()

    processes = []
    prefix = a.prefix
    if prefix is None:
        prefix = f"rac/example/{os.getpid()}"
        processes = start_system(Path(a.bin_dir), prefix, a.stall_periods, Path(a.out).with_suffix(".logs"))
    try:
        chain = udq_rac.Chain.from_urdf(ROOT / "configs/robots/baxter/baxter.urdf", "base", "right_hand")
        monitor = udq_rac.Monitor(prefix=prefix, states=True)
        monitor.wait(timeout=20.0)
        client = udq_rac.GoalClient(prefix=prefix, connect=10.0)
        while monitor.state is None:
            monitor.poll()
            time.sleep(0.01)
        T0 = chain.fk(monitor.state["q"])  # (4, 4): the tip in B
        print(f"tip at {np.round(T0[:3, 3], 4)} m in B")

        log = Log(monitor, chain, time.monotonic_ns())
        spans = []  # (label, start [s], end [s])
        results = []
        corners = [[0, 0.06, 0], [0, 0.06, 0.06], [0, 0, 0.06]]
        for k, c in enumerate(corners, 1):
            pose = T0.copy()
            pose[:3, 3] += c
            start = (time.monotonic_ns() - log.t0_ns) * 1e-9
            goal = client.goto(pose)
            done = log.follow(client, goal, pose[:3, 3])
            spans.append((f"goto {k}", start))
            results.append((f"goto {k}", done))
        # Back to T₀ through the centre, blended: (N, 7) rows [x, y, z, qw, qx, qy, qz].
        q = udq_rac.UDQ.from_matrix(T0).to_array()[:4]
        rows = np.array([[*(T0[:3, 3] + [0, 0.03, 0.03]), *q], [*T0[:3, 3], *q]])
        start = (time.monotonic_ns() - log.t0_ns) * 1e-9
        goal = client.waypoints(rows, blend=True)
        done = log.follow(client, goal, rows[-1, :3], settle=1.0)
        spans.append(("waypoints", start))
        results.append(("waypoints", done))
    finally:
        stop_system(processes)

    for label, done in results:
        print(f"{label:9s}: {done['state']}, planned {done['duration_s']:.3f} s; "
              f"tip (FK of the measured q) {done['distance_m'] * 1e3:.3f} mm from the goal at the end")
    tel = np.array(log.telemetry)
    print(f"telemetry: {len(tel)} samples, largest tracking error {tel[:, 1].max() * 1e3:.3f} mm, "
          f"{tel[:, 2].max() * 1e3:.3f} mrad")
    plot(log, spans, Path(a.out))
    print(f"figure: {a.out}")
    return 0


def plot(log: Log, spans, out: Path) -> None:
    tel = np.array(log.telemetry)
    near = np.array(log.to_goal)
    fig, ax = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True, constrained_layout=True)
    ax[0].plot(tel[:, 0], tel[:, 1] * 1e3, ".-", label="position ‖p_d − p‖ [mm]")
    ax[0].plot(tel[:, 0], tel[:, 2] * 1e3, ".-", label="orientation [mrad]")
    ax[0].set_ylabel("tracking error [mm, mrad]\n(telemetry, about 10 Hz)")
    ax[0].set_title("Goals sent from Python to the running controller (paper_idle, Baxter right arm)")
    ax[1].semilogy(near[:, 0], np.maximum(near[:, 1], 1e-6) * 1e3, label="tip (FK of measured q) to the goal")
    ax[1].axhline(1.0, color="k", ls=":", lw=1, label="1 mm")
    ax[1].set_ylabel("distance to the goal [mm]")
    ax[1].set_xlabel("time since the first goal [s]")
    for i, (label, start) in enumerate(spans):
        end = spans[i + 1][1] if i + 1 < len(spans) else near[-1, 0]
        for a in ax:
            a.axvspan(start, end, color=f"C{i + 2}", alpha=0.12, lw=0)
        ax[0].text((start + end) / 2, 0.97, label, transform=ax[0].get_xaxis_transform(),
                   ha="center", va="top", fontsize=8)
    for a in ax:
        a.grid(True, alpha=0.3)
        a.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)


if __name__ == "__main__":
    sys.exit(main())
