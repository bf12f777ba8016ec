"""UDQ's algebra against pinocchio's SE3 (exp6, log6, Interpolate, the group product) and
against its own identities, for single values and batches."""

import numpy as np
import pytest

import udq_rac
from udq_rac import UDQ

from conftest import module

pin = module("pinocchio")
TOL = 1e-12


def random_poses(n, seed):
    rng = np.random.default_rng(seed)
    xi = np.concatenate([rng.uniform(-2, 2, (n, 3)), rng.uniform(-1, 1, (n, 3))], axis=1)
    return xi


def se3(x: UDQ) -> "pin.SE3":
    return pin.SE3(np.asarray(x.matrix()))


def test_exp_and_log_are_pinocchio_s_exp6_and_log6():
    xi = random_poses(32, 1)
    x = UDQ.exp(xi)
    assert x.is_batch and len(x) == 32
    for i in range(32):
        M = pin.exp6(pin.Motion(xi[i, 3:], xi[i, :3]))
        np.testing.assert_allclose(x[i].matrix(), M.homogeneous, atol=TOL)
        nu = pin.log6(M)
        np.testing.assert_allclose(x.log()[i], np.concatenate([nu.angular, nu.linear]), atol=1e-10)
    np.testing.assert_allclose(UDQ.exp(x.log()).matrix(), x.matrix(), atol=TOL)


def test_the_product_is_the_composition_of_poses():
    a, b = UDQ.exp(random_poses(16, 2)), UDQ.exp(random_poses(16, 3))
    ab = a * b
    for i in range(16):
        np.testing.assert_allclose(ab[i].matrix(), (se3(a[i]) * se3(b[i])).homogeneous, atol=TOL)
    # One pose broadcasts over a batch; the conjugate is the inverse.
    np.testing.assert_allclose((a[3] * b).matrix()[5], (se3(a[3]) * se3(b[5])).homogeneous, atol=TOL)
    np.testing.assert_allclose((a * a.conjugate()).to_array(), np.tile([1, 0, 0, 0, 0, 0, 0, 0], (16, 1)), atol=TOL)


def test_sclerp_is_pinocchio_s_interpolate_and_ends_at_both_poses():
    a, b = UDQ.exp(random_poses(1, 4)[0] * 0.5), UDQ.exp(random_poses(1, 5)[0] * 0.5)
    t = np.linspace(0, 1, 11)
    path = a.sclerp(b, t)
    assert len(path) == 11
    for i, ti in enumerate(t):
        want = pin.SE3.Interpolate(se3(a), se3(b), ti).homogeneous
        np.testing.assert_allclose(path[i].matrix(), want, atol=1e-10)
    np.testing.assert_allclose(path[0].matrix(), a.matrix(), atol=TOL)
    np.testing.assert_allclose(path[-1].matrix(), b.matrix(), atol=TOL)


def test_poses_are_built_from_matrices_and_positions_and_back():
    x = UDQ.exp(random_poses(8, 6))
    y = UDQ.from_matrix(x.matrix())
    np.testing.assert_allclose(y.matrix(), x.matrix(), atol=TOL)
    z = UDQ.from_position_rotation(x.position, x.rotation)
    np.testing.assert_allclose(z.matrix(), x.matrix(), atol=TOL)
    np.testing.assert_array_equal(np.asarray(x), x.to_array())
    np.testing.assert_array_equal(UDQ(x.to_array()).to_array(), x.to_array())
    assert np.asarray(UDQ.identity()).tolist() == [1, 0, 0, 0, 0, 0, 0, 0]


def test_fk_udq_is_the_pose_of_fk(root):
    arm = udq_rac.Chain.from_urdf(root / "configs/robots/baxter/baxter.urdf", "base", "right_hand")
    q = np.random.default_rng(7).uniform(-1, 1, (10, 7))
    np.testing.assert_allclose(arm.fk_udq(q).matrix(), arm.fk(q), atol=TOL)


def test_what_is_not_a_unit_dual_quaternion_is_refused():
    with pytest.raises(ValueError, match=r"components: not a unit dual quaternion: \|r\| = 2"):
        UDQ([2, 0, 0, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match=r"components\[1\]: not a unit dual quaternion"):
        UDQ([[1, 0, 0, 0, 0, 0, 0, 0], [1, 0, 0, 0, 1, 0, 0, 0]])
    with pytest.raises(ValueError, match="rigid transform"):
        UDQ.from_matrix(np.diag([2.0, 1, 1, 1]))
    with pytest.raises(ValueError, match="a batch of 3 with a batch of 2"):
        UDQ.exp(np.zeros((2, 6))) * UDQ.exp(np.zeros((3, 6)))
    with pytest.raises(TypeError, match="no len"):
        len(UDQ.identity())
