"""The model's bindings against pinocchio's Python bindings in the same process: Baxter's
right arm (the project's URDF) and two arms of example-robot-data (UR5: base_link is not
the URDF's root; Kinova Jaco2: continuous joints), every quantity at 24 random states to
1e-10 (absolute below 1, relative above), one call per state and one batched call giving
the same bits. The pinocchio side is tools/fixtures/gen_fixtures.py's (the reduced chain,
expressed in the base frame B), the fixtures' generator."""

import importlib.metadata
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import udq_rac
from conftest import ROOT, module, need

pin = module("pinocchio")
sys.path.insert(0, str(ROOT / "tools" / "fixtures"))
import gen_fixtures as gf  # noqa: E402

TOL = 1e-10


def example_robot_data(path: str) -> Path:
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        need(False, "example-robot-data missing (tools/setup)")
    return Path(dist.locate_file(f"cmeel.prefix/share/example-robot-data/robots/{path}"))


ARMS = {
    "baxter_right": (ROOT / "configs/robots/baxter/baxter.urdf", "base", "right_hand"),
    "ur5": (lambda: example_robot_data("ur_description/urdf/ur5_robot.urdf"), "base_link", "tool0"),
    "jaco2": (lambda: example_robot_data("kinova_description/robots/kinova.urdf"), "base", "j2s6s200_end_effector"),
}


class Reference:
    """pinocchio on the chain base → tip of a URDF, in B (gen_fixtures.py's set-up)."""

    def __init__(self, urdf: Path, base: str, tip: str):
        full, names, _ = gf.load_full_model(str(urdf))
        ids = gf.path_joints(full, base, tip)
        model, _ = gf.reduce_to_chain(full, ids)
        base_fid, tip_fid = gf.body_frame(model, base), gf.body_frame(model, tip)
        d0 = model.createData()
        pin.framesForwardKinematics(model, d0, pin.neutral(model))
        T_WB = d0.oMf[base_fid].copy()
        model.gravity = pin.Motion(T_WB.rotation @ gf.G_BASE, np.zeros(3))
        self.chain = gf.Chain(model, tip_fid, T_WB)
        self.model = model
        self.joints = [names[model.names[j]] for j in range(1, model.njoints)]
        self.bounds = gf.sampling_bounds(model, math.pi, 2.0, 10.0)


def close(what, got, want):
    got, want = np.asarray(got, float), np.asarray(want, float)
    assert got.shape == want.shape, f"{what}: shape {got.shape}, pinocchio {want.shape}"
    err = np.abs(got - want)
    tol = TOL * np.maximum(1.0, np.abs(want))
    k = np.unravel_index(np.argmax(err - tol), err.shape)
    assert np.all(err <= tol), f"{what}{list(k)}: got {got[k]!r}, pinocchio {want[k]!r}, diff {err[k]:.3e}"


@pytest.fixture(scope="module", params=sorted(ARMS))
def arm(request):
    urdf, base, tip = ARMS[request.param]
    urdf = urdf() if callable(urdf) else urdf
    need(urdf.is_file(), f"{urdf} missing")
    ref = Reference(urdf, base, tip)
    chain = udq_rac.Chain.from_urdf(urdf, base, tip)
    lo, hi, vmax, tmax = ref.bounds
    rng = np.random.default_rng(25)
    n, N = chain.dof, 24
    states = {
        "q": rng.uniform(lo, hi, (N, n)),
        "qd": rng.uniform(-vmax, vmax, (N, n)),
        "qdd": rng.uniform(-5.0, 5.0, (N, n)),
        "tau": rng.uniform(-tmax, tmax, (N, n)),
    }
    return request.param, chain, ref, states


def test_the_chain_is_the_urdf_path_base_to_tip(arm):
    name, chain, ref, _ = arm
    assert chain.joint_names == ref.joints
    assert chain.dof == ref.model.nv
    lim = chain.limits
    assert set(lim) == {"lower", "upper", "velocity", "effort"} and lim["lower"].shape == (chain.dof,)


def test_kinematics_agree_with_pinocchio(arm):
    name, chain, ref, s = arm
    q, qd = s["q"], s["qd"]
    fk, dq = chain.fk(q), chain.fk_udq(q).to_array()
    js, jl = chain.jacobian(q), chain.jacobian(q, frame="local_world_aligned")
    bs, bl = chain.jdot_qdot(q, qd), chain.jdot_qdot(q, qd, frame="local_world_aligned")
    assert fk.shape == (24, 4, 4) and dq.shape == (24, 8) and js.shape == (24, 6, chain.dof)
    both = chain.fk_jacobian(q, frame="local_world_aligned")
    np.testing.assert_array_equal(both[0], fk)
    np.testing.assert_array_equal(both[1], jl)
    for i in range(len(q)):
        at = f"{name} state {i} "
        T, J_spatial, J_point = ref.chain.kinematics(q[i])
        bias_s, bias_p, _ = ref.chain.biases(q[i], qd[i])
        close(at + "fk", fk[i], T.homogeneous)
        # The unit dual quaternion r + ε·½·t·r of pinocchio's pose, canonical (w ≥ 0).
        r = gf.quat_wxyz(T.rotation)
        t = np.concatenate([[0.0], T.translation])
        w1, v1, w2, v2 = t[0], t[1:], r[0], r[1:]
        d = 0.5 * np.concatenate([[w1 * w2 - v1 @ v2], w1 * v2 + w2 * v1 + np.cross(v1, v2)])
        sign = 1.0 if dq[i][0] * r[0] + dq[i][1:4] @ r[1:] >= 0 else -1.0
        close(at + "fk_udq", dq[i] * sign, np.concatenate([r, d]))
        close(at + "jacobian screw", js[i], J_spatial)
        close(at + "jacobian local_world_aligned", jl[i], np.vstack([J_point[3:], J_point[:3]]))
        close(at + "jdot_qdot screw", bs[i], bias_s)
        close(at + "jdot_qdot local_world_aligned", bl[i], np.concatenate([bias_p[3:], bias_p[:3]]))


def test_local_world_aligned_is_pinocchio_s_own_frame_jacobian(arm):
    """Where B is pinocchio's world (Baxter's base is the URDF's root), the binding's
    LOCAL_WORLD_ALIGNED Jacobian is getFrameJacobian(..., LOCAL_WORLD_ALIGNED) as it comes."""
    name, chain, ref, s = arm
    if not ref.chain.T_BW.isIdentity(1e-12):
        pytest.skip(f"{name}: the base is not pinocchio's world")
    m, d = ref.model, ref.chain.data
    for q in s["q"][:4]:
        pin.computeJointJacobians(m, d, gf.config_from_dofs(m, q))
        pin.updateFramePlacements(m, d)
        want = pin.getFrameJacobian(m, d, ref.chain.tip, pin.LOCAL_WORLD_ALIGNED)
        close(name + " LOCAL_WORLD_ALIGNED", chain.jacobian(q, frame="local_world_aligned"), want)


def test_dynamics_agree_with_pinocchio(arm):
    name, chain, ref, s = arm
    q, qd, qdd, tau = s["q"], s["qd"], s["qdd"], s["tau"]
    H, C, G = chain.mass_matrix(q), chain.coriolis(q, qd), chain.gravity(q)
    R, A = chain.rnea(q, qd, qdd), chain.aba(q, qd, tau)
    for i in range(len(q)):
        at = f"{name} state {i} "
        H_, C_, G_, tau_, qdd_aba, _ = ref.chain.dynamics(q[i], qd[i], qdd[i], tau[i])
        close(at + "mass_matrix", H[i], H_)
        close(at + "coriolis", C[i], C_)
        close(at + "gravity", G[i], G_)
        close(at + "rnea", R[i], tau_)
        close(at + "aba", A[i], qdd_aba)


def test_a_batch_gives_the_bits_of_one_call_per_state(arm):
    name, chain, _, s = arm
    q, qd, qdd, tau = s["q"], s["qd"], s["qdd"], s["tau"]
    calls = {
        "fk": lambda *a: chain.fk(a[0]),
        "jacobian": lambda *a: chain.jacobian(a[0]),
        "jacobian lwa": lambda *a: chain.jacobian(a[0], "local_world_aligned"),
        "jdot_qdot": lambda *a: chain.jdot_qdot(a[0], a[1]),
        "fk_jacobian pose": lambda *a: chain.fk_jacobian(a[0], "local_world_aligned")[0],
        "fk_jacobian jacobian": lambda *a: chain.fk_jacobian(a[0], "local_world_aligned")[1],
        "mass_matrix": lambda *a: chain.mass_matrix(a[0]),
        "coriolis": lambda *a: chain.coriolis(a[0], a[1]),
        "gravity": lambda *a: chain.gravity(a[0]),
        "rnea": lambda *a: chain.rnea(a[0], a[1], a[2]),
        "aba": lambda *a: chain.aba(a[0], a[1], a[3]),
        "fk_udq": lambda *a: chain.fk_udq(a[0]).to_array(),
    }
    for what, f in calls.items():
        batch = f(q, qd, qdd, tau)
        one = np.stack([f(q[i], qd[i], qdd[i], tau[i]) for i in range(len(q))])
        np.testing.assert_array_equal(batch, one, err_msg=f"{name} {what}")
    # Lists and Fortran-ordered arrays are read as the same values.
    np.testing.assert_array_equal(chain.gravity(q.tolist()), chain.gravity(np.asfortranarray(q)))


def test_bad_arguments_name_the_argument_and_what_was_expected():
    chain = udq_rac.Chain.from_urdf(ROOT / "configs/robots/baxter/baxter.urdf", "base", "right_hand")
    with pytest.raises(ValueError, match=r"q: expected shape \(7,\) or \(N, 7\), got \(3,\)"):
        chain.fk(np.zeros(3))
    with pytest.raises(ValueError, match=r"qd\[2, 4\]: expected a finite number, got NaN"):
        qd = np.zeros((3, 7))
        qd[2, 4] = np.nan
        chain.coriolis(np.zeros((3, 7)), qd)
    with pytest.raises(ValueError, match="qd: 3 states given with one state of q"):
        chain.coriolis(np.zeros(7), np.zeros((3, 7)))
    with pytest.raises(ValueError, match="frame: expected 'screw' or 'local_world_aligned', got 'world'"):
        chain.jacobian(np.zeros(7), frame="world")
    with pytest.raises(udq_rac.ConfigError, match="no_such_link"):
        udq_rac.Chain.from_urdf(ROOT / "configs/robots/baxter/baxter.urdf", "base", "no_such_link")
    with pytest.raises(udq_rac.ConfigError, match="nowhere.urdf"):
        udq_rac.Chain.from_urdf("nowhere.urdf", "base", "right_hand")


def test_a_scenario_s_chain_is_its_robot(root):
    from_scenario = udq_rac.Chain.from_scenario(root / "configs/scenarios/paper.toml")
    from_urdf = udq_rac.Chain.from_urdf(root / "configs/robots/baxter/baxter.urdf", "base", "right_hand")
    q = np.random.default_rng(1).uniform(-1, 1, (5, 7))
    assert from_scenario.joint_names == from_urdf.joint_names
    np.testing.assert_array_equal(from_scenario.mass_matrix(q), from_urdf.mass_matrix(q))
    np.testing.assert_array_equal(from_scenario.gravity(q), from_urdf.gravity(q))


def test_a_large_batch_split_over_threads_gives_the_same_bits(arm):
    """A batch of 3000 runs on every core (512 states a thread at least, in blocks of 256
    taken by whichever thread is free); small ones on one: the same bits."""
    name, chain, ref, s = arm
    lo, hi, vmax, _ = ref.bounds
    rng = np.random.default_rng(3)
    Q, V = rng.uniform(lo, hi, (3000, chain.dof)), rng.uniform(-vmax, vmax, (3000, chain.dof))
    for what, f in (("mass_matrix", lambda q, v: chain.mass_matrix(q)), ("coriolis", chain.coriolis),
                    ("fk_jacobian", lambda q, v: chain.fk_jacobian(q)[1])):
        whole = f(Q, V)
        parts = np.concatenate([f(Q[i:i + 100], V[i:i + 100]) for i in range(0, 3000, 100)])
        np.testing.assert_array_equal(whole, parts, err_msg=f"{name} {what}")


def test_a_failing_batch_names_its_lowest_failing_state(tmp_path):
    """ABA of a chain whose tip link is massless fails at every state; on a batch split
    over threads (blocks of 256 states taken by whichever thread is free) the error raised
    is the lowest state's, the one a loop over the states would meet first."""
    inertial = ('<inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" '
                'izz="0.01"/></inertial>')

    def joint(name, parent, child):
        return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
                '<origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>'
                '<limit lower="-1" upper="1" effort="10" velocity="1"/></joint>')

    urdf = tmp_path / "massless_tip.urdf"
    urdf.write_text(f'<?xml version="1.0"?>\n<robot name="massless_tip"><link name="base">{inertial}</link>'
                    f'<link name="a">{inertial}</link><link name="b"/>{joint("j1", "base", "a")}'
                    f'{joint("j2", "a", "b")}</robot>\n')
    chain = udq_rac.Chain.from_urdf(urdf, "base", "b")
    zeros = np.zeros((3000, 2))
    for _ in range(20):  # the threads race to their first failure: every time, state 0's
        with pytest.raises(udq_rac.RunError, match=r"^state 0: joint 1: articulated inertia along the axis is zero"):
            chain.aba(zeros, zeros, zeros)
    with pytest.raises(udq_rac.RunError, match=r"^joint 1: articulated inertia"):
        chain.aba(zeros[0], zeros[0], zeros[0])
