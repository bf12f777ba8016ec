//! Feasibility before the arm moves: the planned path followed in joint space with
//! closed-loop differential IK, q̇ = J⁺(q)·(ω_d + k·2ln(x_d ⊗ x_c*)), J⁺ the same damped
//! least-squares inverse as the torque law ([`crate::torque::DampedInverse`]) on the
//! chain's screw Jacobian, from a given joint state. A path is refused when a joint would
//! leave its position limits or exceed its velocity limit, or when the tip cannot follow.
//!
//! **The step.** The path is integrated with explicit Euler steps of h, between
//! [`Follow::step`] (the control period) and 1/k, chosen so that it is sampled about
//! [`Follow::samples`] times ([`Follow::step_for`]). Why that is enough:
//! - *Stability*: the tip error obeys e₊ = (1 − k·h)·e + ½(ẍ_d − J̇q̇)·h², stable for
//!   k·h < 2; h ≤ 1/k keeps k·h ≤ 1 (at k·h = 1 the error left is the second term alone:
//!   at 0.5 m/s on a 0.5 m lever, J̇q̇ ≈ v²/r = 0.5 m/s², h = 50 ms: 0.6 mm, against the
//!   path tolerance of 10 mm), so the settle after the end converges in a few steps.
//! - *Joint positions*: the integrated q is linear between samples, so checking it at the
//!   samples checks all of it; it differs from the exact flow by O(h) (the error above).
//! - *Joint velocities*: q̇ is sampled every h; near a smooth peak of a jerk-limited
//!   profile a sample misses at most ½·j·(h/2)² of the tip speed (5 m/s³, h = 40 ms:
//!   1 mm/s, 1 % of 0.1 m/s), while the feedback k·e of the coarser step adds to the
//!   sampled q̇: the test `the_coarse_step_agrees_with_the_control_period` compares the
//!   verdicts on 90 seeded random goals with the control-period step's; the one that
//!   differs is a path at 0.992 of a joint's speed limit that the coarse step refuses.
//!   With [`Follow::samples`] 0 the step is always [`Follow::step`] (the check before
//!   2026-12-25, kept for the bench comparing both).

use super::queue::Plan;
use super::refusal::Refusal;
use crate::torque::DampedInverse;
use model::Chain;
use model::udq;
use nalgebra::SVector;

/// How to follow and what to accept.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Follow {
    /// μ of the damped least-squares inverse (the law's `damping`).
    pub damping: f64,
    /// The finest integration step [s] (the control period is a good choice).
    pub step: f64,
    /// Samples of the path aimed for: the step is its span over this many, within
    /// `step..=1/gain` ([`Follow::step_for`]); 0 = always `step`.
    pub samples: usize,
    /// Gain k of the pose-error feedback [1/s] (keeps the integration on the path).
    pub gain: f64,
    /// Largest tip error while following: position [m], orientation [rad].
    pub path_tolerance: (f64, f64),
    /// Largest tip error at the end, after at most `settle` [s] more: [m], [rad].
    pub end_tolerance: (f64, f64),
    /// Time allowed after the plan's end to settle on its end pose [s].
    pub settle: f64,
    /// Fraction of each joint's velocity limit allowed (1 = the URDF's limit).
    pub velocity_scale: f64,
}

impl Default for Follow {
    fn default() -> Self {
        Self {
            damping: 1e-3,
            step: 5e-3,
            samples: 64,
            gain: 20.0,
            path_tolerance: (0.01, 0.05),
            end_tolerance: (1e-4, 1e-3),
            settle: 0.5,
            velocity_scale: 1.0,
        }
    }
}

impl Follow {
    /// The integration step [s] for a path of `span` [s]: `span / samples`, at least
    /// `step` and at most 1/`gain` (k·h ≤ 1, half the Euler stability bound k·h < 2), and
    /// never below `step`; `step` alone with `samples` 0. A path is followed in at most
    /// max(`samples`, ⌈k·span⌉) steps, plus the settle.
    #[must_use]
    pub fn step_for(&self, span: f64) -> f64 {
        if self.samples == 0 || !(span.is_finite() && span > 0.0) {
            return self.step;
        }
        let coarsest = if self.gain > 0.0 {
            1.0 / self.gain
        } else {
            self.step
        };
        (span / self.samples as f64).min(coarsest).max(self.step)
    }
}

/// What following a path found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Followed<const N: usize> {
    /// The joint state at the end [rad or m].
    pub q: SVector<f64, N>,
    /// Largest tip position error on the way [m].
    pub position_error: f64,
    /// Largest tip orientation error on the way [rad].
    pub orientation_error: f64,
    /// The largest |q̇ᵢ| over the velocity limit, over all joints with a limit.
    pub velocity_ratio: f64,
}

/// Follows `plan` from time `from` [s] to its end from joint positions `q0`.
///
/// # Errors
/// [`Refusal::JointPositionLimit`] and [`Refusal::JointVelocityLimit`] name the first
/// joint (1-based) and value found; [`Refusal::Unreachable`] when the tip is further than
/// the tolerances from the path, or when the damped inverse fails.
pub fn follow<const N: usize>(
    chain: &Chain<N>,
    q0: &SVector<f64, N>,
    plan: &Plan,
    from: f64,
    how: &Follow,
) -> Result<Followed<N>, Refusal> {
    let end = plan.end_time();
    let span = (end - from).max(0.0);
    let h = how.step_for(span);
    let steps = libm::ceil(span / h) as usize;
    let settle = libm::ceil(how.settle / h) as usize;
    let mut out = Followed {
        q: *q0,
        position_error: 0.0,
        orientation_error: 0.0,
        velocity_ratio: 0.0,
    };
    let mut k = 0;
    loop {
        let t = (from + k as f64 * h).min(end);
        let time = from + k as f64 * h;
        let desired = plan.sample(t);
        let kin = chain.kinematics(&out.q);
        let error = udq::log(&(desired.pose * kin.pose().conjugate()));
        let (pe, oe) = (
            (udq::position(&desired.pose) - kin.position()).norm(),
            error.ang.norm(),
        );
        let off = |tol: (f64, f64)| pe > tol.0 || oe > tol.1;
        let unreachable = Refusal::Unreachable {
            position_error: pe,
            orientation_error: oe,
            time,
        };
        if k <= steps {
            out.position_error = out.position_error.max(pe);
            out.orientation_error = out.orientation_error.max(oe);
            if off(how.path_tolerance) {
                return Err(unreachable);
            }
        }
        if k >= steps && !off(how.end_tolerance) {
            return Ok(out);
        }
        if k >= steps + settle {
            return Err(unreachable);
        }
        let inverse = DampedInverse::new(&kin.jacobian(), how.damping).ok_or(unreachable)?;
        let qd = inverse.solve(&(desired.twist + error * how.gain).to_vector());
        out.q += qd * h;
        for (i, j) in chain.joints().iter().enumerate() {
            let joint = (i + 1) as u8;
            let l = &j.limits;
            if l.velocity > 0.0 {
                let ratio = qd[i].abs() / l.velocity;
                out.velocity_ratio = out.velocity_ratio.max(ratio);
                if ratio > how.velocity_scale {
                    return Err(Refusal::JointVelocityLimit {
                        joint,
                        value: qd[i],
                        limit: l.velocity * how.velocity_scale,
                        time,
                    });
                }
            }
            let q = out.q[i];
            if !(q.is_finite() && q >= l.lower && q <= l.upper) {
                return Err(Refusal::JointPositionLimit {
                    joint,
                    value: q,
                    lower: l.lower,
                    upper: l.upper,
                    time,
                });
            }
        }
        k += 1;
    }
}

#[cfg(test)]
#[cfg(feature = "std")]
mod tests {
    use super::*;
    use crate::plan::limits::{Bound, MotionLimits};
    use crate::plan::profile::Profiler;
    use crate::plan::queue::Goal;
    use model::udq::Pose;
    use nalgebra::{UnitQuaternion, Vector3};

    fn baxter() -> Chain<7> {
        let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../configs/robots/baxter/baxter.urdf");
        model::urdf::ChainDescription::from_file(&urdf, "base", "right_hand")
            .unwrap()
            .chain()
            .unwrap()
    }

    /// The paper scenario's initial joint positions.
    fn q0() -> SVector<f64, 7> {
        SVector::from_column_slice(&[-0.332, -0.732, -0.536, 1.130, 0.291, 1.068, -1.646])
    }

    fn limits(k: f64) -> MotionLimits {
        MotionLimits {
            velocity: Bound::new(0.2, 0.6),
            acceleration: Bound::new(1.0, 2.0),
            jerk: Bound::new(10.0, 20.0),
        }
        .scaled(k)
    }

    fn plan_to(chain: &Chain<7>, goal: impl Fn(&Pose) -> Pose, k: f64) -> Plan {
        let start = chain.forward_kinematics(&q0());
        let mut plan = Plan::hold(start, 0.0);
        let g = Goal {
            pose: goal(&start),
            limits: limits(k),
            duration: None,
        };
        plan.append(0.0, &g, false, &mut Profiler::new()).unwrap();
        plan
    }

    #[test]
    fn a_reachable_goal_is_followed_to_its_end() {
        let chain = baxter();
        let shift = |x: &Pose| {
            udq::from_position_rotation(
                udq::position(x) + Vector3::new(0.1, 0.05, -0.1),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3) * x.rotation(),
            )
        };
        let plan = plan_to(&chain, shift, 1.0);
        let out = follow(&chain, &q0(), &plan, 0.0, &Follow::default()).unwrap();
        let end = chain.forward_kinematics(&out.q);
        assert!((udq::position(&end) - udq::position(&plan.end_pose())).norm() < 1e-4);
        assert!(
            out.position_error < 1e-3 && out.velocity_ratio < 1.0,
            "{out:?}"
        );
    }

    #[test]
    fn a_wrist_turn_past_its_limit_names_the_joint_and_value() {
        let chain = baxter();
        // Turning the hand −1.6 rad about its own z needs w2 (at −1.646) beyond −3.059.
        let turn = |x: &Pose| {
            *x * udq::from_position_rotation(
                Vector3::zeros(),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -1.6),
            )
        };
        let plan = plan_to(&chain, turn, 1.0);
        match follow(&chain, &q0(), &plan, 0.0, &Follow::default()) {
            Err(Refusal::JointPositionLimit {
                joint,
                value,
                lower,
                ..
            }) => {
                assert_eq!(joint, 7, "right_w2, the 7th joint");
                assert!(value < lower && lower == -3.059, "{value} {lower}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn too_fast_a_motion_exceeds_a_joint_velocity_limit() {
        let chain = baxter();
        let far = |x: &Pose| {
            udq::from_position_rotation(
                udq::position(x) + Vector3::new(0.0, 0.3, 0.0),
                x.rotation(),
            )
        };
        let plan = plan_to(&chain, far, 10.0);
        let err = follow(&chain, &q0(), &plan, 0.0, &Follow::default()).unwrap_err();
        assert_eq!(err.code(), 9, "{err}");
        // The same path at the ordinary limits passes.
        let plan = plan_to(&chain, far, 1.0);
        assert!(follow(&chain, &q0(), &plan, 0.0, &Follow::default()).is_ok());
    }

    /// Seeded random goals (the FK of joint positions within ±0.6 rad of q₀ turned by up to
    /// ±2 rad about the tip's z, at 1, 3 and 10 times the limits: some refused for joint
    /// positions, some for speeds) followed at
    /// the adaptive step and at the control period: the same verdict, the same joint.
    #[test]
    fn the_coarse_step_agrees_with_the_control_period() {
        let chain = baxter();
        let fine = Follow {
            samples: 0,
            ..Follow::default()
        };
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut uniform = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut refused, mut by_position, mut total, mut differ) = (0, 0, 0, Vec::new());
        for i in 0..90 {
            let mut q = q0();
            for (k, j) in chain.joints().iter().enumerate() {
                q[k] = (q[k] + 1.2 * (uniform() - 0.5)).clamp(j.limits.lower, j.limits.upper);
            }
            // A turn of the hand about its own z (its wrist's range is ±3.06 rad, q₀'s at
            // −1.65): some of these leave the joint limits on the way.
            let turn = udq::from_position_rotation(
                Vector3::zeros(),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 4.0 * (uniform() - 0.5)),
            );
            let target = chain.forward_kinematics(&q) * turn;
            let plan = plan_to(&chain, |_| target, [1.0, 3.0, 10.0][i % 3]);
            let verdict = |how: &Follow| match follow(&chain, &q0(), &plan, 0.0, how) {
                Ok(_) => (0, 0),
                Err(
                    r @ (Refusal::JointPositionLimit { joint, .. }
                    | Refusal::JointVelocityLimit { joint, .. }),
                ) => (r.code(), joint),
                Err(r) => (r.code(), 0),
            };
            let (a, b) = (verdict(&fine), verdict(&Follow::default()));
            total += 1;
            refused += usize::from(a != (0, 0));
            by_position += usize::from(a.0 == 8);
            if a != b {
                // Only a stricter verdict, for a path within 5 % of a joint's speed limit
                // at the control period (the feedback of the coarser step adds to q̇).
                let ratio = follow(&chain, &q0(), &plan, 0.0, &fine).map(|f| f.velocity_ratio);
                differ.push((i, a, b, ratio));
            }
        }
        differ.retain(|(_, a, b, ratio)| {
            !(*a == (0, 0) && b.0 == 9 && ratio.as_ref().is_ok_and(|r| *r > 0.95))
        });
        assert!(
            refused >= 10 && refused + 10 <= total,
            "{refused} of {total}"
        );
        assert!(
            by_position >= 5 && by_position + 5 <= refused,
            "{by_position}"
        );
        assert!(differ.is_empty(), "{differ:?} of {total}");
    }

    #[test]
    fn a_goal_out_of_reach_is_refused() {
        let chain = baxter();
        let away = |x: &Pose| {
            udq::from_position_rotation(
                udq::position(x) + Vector3::new(1.5, 0.0, 0.0),
                x.rotation(),
            )
        };
        let plan = plan_to(&chain, away, 1.0);
        let err = follow(&chain, &q0(), &plan, 0.0, &Follow::default()).unwrap_err();
        // Near full stretch the elbow speeds up before the tip falls behind: either reason.
        assert!(matches!(err.code(), 8..=10), "{err}");
    }
}
