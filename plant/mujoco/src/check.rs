//! MuJoCo against the project's model: the joint-space inertia M(q) (`mj_fullM` against
//! `model`'s CRBA), the bias forces C(q,q̇)·q̇ + G(q) (`qfrc_bias` against its RNEA) and the
//! tip pose in the base frame (MuJoCo's body poses against its dual-quaternion FK), at
//! random joint states, reporting the largest differences.
//!
//! States: q uniform within each joint's limits (±π where a joint has none, and within
//! ±π of zero where its range is wider), q̇ uniform in ±`speed` rad/s, from a seeded
//! xorshift generator, so a check is reproducible.

use crate::robot::{Robot, body_pose};
use model::Chain;
use model::udq;
use mujoco_rs::prelude::*;
use nalgebra::{SMatrix, SVector};

/// The largest differences over the states, and where the worst of M was.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Agreement {
    /// States compared.
    pub states: usize,
    /// max |M_mujoco − H_model| over entries and states [kg·m² or kg].
    pub mass_matrix: f64,
    /// Largest |H_model| entry seen, for scale.
    pub mass_matrix_scale: f64,
    /// max |qfrc_bias − (C·q̇ + G)| [N·m or N].
    pub bias: f64,
    /// Largest |C·q̇ + G| entry seen, for scale.
    pub bias_scale: f64,
    /// max distance between the tip positions [m].
    pub tip_position: f64,
    /// max angle between the tip orientations [rad].
    pub tip_rotation: f64,
}

/// Compares `robot` with `chain` at `states` random states from `seed`.
#[must_use]
pub fn compare<const N: usize>(
    robot: &Robot,
    chain: &Chain<N>,
    states: usize,
    speed: f64,
    seed: u64,
) -> Agreement {
    let mut d = MjData::new(&robot.model);
    let mut rng = seed.max(1);
    let mut a = Agreement {
        states,
        ..Agreement::default()
    };
    let nv = robot.model.ffi().nv as usize;
    let mut full = vec![0.0; nv * nv];
    for _ in 0..states {
        let q = SVector::<f64, N>::from_fn(|i, _| {
            let l = chain.joints()[i].limits;
            let (lo, hi) = (
                l.lower.max(-core::f64::consts::PI),
                l.upper.min(core::f64::consts::PI),
            );
            lo + (hi - lo) * unit(&mut rng)
        });
        let qd = SVector::<f64, N>::from_fn(|_, _| speed * (2.0 * unit(&mut rng) - 1.0));
        for (i, j) in robot.joints.iter().enumerate() {
            d.qpos_mut()[j.qpos] = q[i];
            d.qvel_mut()[j.dof] = qd[i];
        }
        d.forward();
        // mj_fullM only fails on a wrong buffer size, which nv·nv is not.
        let _ = d.full_m(&mut full);
        let m_mj = SMatrix::<f64, N, N>::from_fn(|r, c| {
            full[robot.joints[r].dof * nv + robot.joints[c].dof]
        });
        let bias_mj = SVector::<f64, N>::from_fn(|i, _| d.qfrc_bias()[robot.joints[i].dof]);
        let kin = chain.kinematics(&q);
        let dynamics = chain.dynamics(&kin);
        let h = dynamics.mass_matrix();
        let b = dynamics.bias_forces(&qd);
        let bias = b.coriolis + b.gravity;
        a.mass_matrix = a.mass_matrix.max((m_mj - h).amax());
        a.mass_matrix_scale = a.mass_matrix_scale.max(h.amax());
        a.bias = a.bias.max((bias_mj - bias).amax());
        a.bias_scale = a.bias_scale.max(bias.amax());
        let tip_mj = body_pose(&d, robot.base_body).inverse() * body_pose(&d, robot.tip_body);
        let x = chain.forward_kinematics(&q);
        let p = udq::position(&x);
        a.tip_position = a.tip_position.max((p - tip_mj.translation.vector).norm());
        a.tip_rotation = a.tip_rotation.max(x.rotation().angle_to(&tip_mj.rotation));
    }
    a
}

/// Uniform in [0, 1) (xorshift64).
fn unit(s: &mut u64) -> f64 {
    *s ^= *s << 13;
    *s ^= *s >> 7;
    *s ^= *s << 17;
    (*s >> 11) as f64 / (1u64 << 53) as f64
}
