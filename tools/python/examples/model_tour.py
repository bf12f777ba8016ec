"""A worked example of udq_rac: load Baxter's right arm from its URDF, compute things on a
batch of states, run both control laws on the paper's scenario, plot with matplotlib.

    python tools/python/examples/model_tour.py --out out/examples/model_tour.png

(run from the repository root, after `pip install ./tools/python matplotlib` or
tools/setup). What it shows, in the base frame B of the arm, SI units:
  1. the tracking error of the coupled law (eq 35) and the decoupled law (eq 39) at the
     same gains, from `simulate` (what `rac sim` runs);
  2. along the coupled run: the manipulability sqrt(det(J Jᵀ)) of the screw Jacobian and
     the largest eigenvalue of H(q), one batched call each over every tick;
  3. the gravity torques G(q) along the run.
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import udq_rac  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/examples/model_tour.png")
    a = ap.parse_args()

    arm = udq_rac.Chain.from_urdf(ROOT / "configs/robots/baxter/baxter.urdf", "base", "right_hand")
    print(arm)

    scenario = ROOT / "configs/scenarios/paper.toml"
    runs = {law: udq_rac.simulate(scenario, law=law) for law in ("coupled", "decoupled")}
    for law, run in runs.items():
        s = run["summary"]
        print(f"{law:9s}: RMSE pos {s['rmse_pos_m']:.2e} m, orient {s['rmse_orient_rad']:.2e} rad")

    run = runs["coupled"]
    q = run["q"]  # (T, 7): every tick of the run
    J = arm.jacobian(q)  # (T, 6, 7), one call
    manipulability = np.sqrt(np.linalg.det(J @ J.transpose(0, 2, 1)))
    H = arm.mass_matrix(q)  # (T, 7, 7), one call
    largest_inertia = np.linalg.eigvalsh(H)[:, -1]
    G = arm.gravity(q)  # (T, 7)
    # The tip pose from the model against the run's own record of it.
    tip = arm.fk_udq(q).position
    print(f"FK against the run's recorded tip: {np.abs(tip - run['actual'][:, :3]).max():.1e} m")

    fig, ax = plt.subplots(3, 1, figsize=(8, 9), sharex=True, constrained_layout=True)
    t = run["t"]
    for law, r in runs.items():
        e = r["pose_error"]
        ax[0].semilogy(t[1:], np.linalg.norm(e[1:, 3:], axis=1), label=f"{law}: orientation [rad]")
        ax[0].semilogy(t[1:], np.linalg.norm(e[1:, :3], axis=1), "--", label=f"{law}: position [m]")
    ax[0].set_title("Tracking error, paper scenario, K_p = 190, K_v = 6")
    ax[0].legend(fontsize=8, ncol=2)
    ax[1].plot(t, manipulability, color="C0")
    ax[1].set_ylabel("manipulability √det(J Jᵀ)", color="C0")
    right = ax[1].twinx()
    right.plot(t, largest_inertia, color="C1")
    right.set_ylabel("largest eigenvalue of H(q) [kg·m²]", color="C1")
    ax[1].set_title("Along the coupled run (one batched call each)")
    for i, name in enumerate(arm.joint_names):
        ax[2].plot(t, G[:, i], label=name)
    ax[2].set_xlabel("t [s]")
    ax[2].legend(fontsize=7, ncol=7, loc="lower center", bbox_to_anchor=(0.5, 1.0), frameon=False,
                 title="Gravity torques G(q) [N·m]", title_fontsize=11)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(f"figure: {out}")


if __name__ == "__main__":
    main()
