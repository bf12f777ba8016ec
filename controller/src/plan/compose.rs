//! Composing a motion on top of a moving one: x = P(t) ⊗ D(t), D given in P's moving frame.
//!
//! With ẋ = ½·ω·x in B: ω = ω_P + Ad(P)·ω_D, and, as d/dt Ad(P)·m = ω_P ×ₘ Ad(P)·m,
//! ω̇ = ω̇_P + Ad(P)·ω̇_D + ω_P ×ₘ Ad(P)·ω_D, where ω_D and ω̇_D are D's own twist and
//! acceleration (Ḋ = ½·ω_D·D) in the frame D is expressed in.

use crate::trajectory::Reference;
use model::udq;

/// The reference of P ⊗ D from P's (in B) and D's (in P's frame).
#[must_use]
pub fn compose(prefix: &Reference, local: &Reference) -> Reference {
    let twist = udq::adjoint(&prefix.pose, &local.twist);
    Reference {
        pose: prefix.pose * local.pose,
        twist: prefix.twist + twist,
        accel: prefix.accel + udq::adjoint(&prefix.pose, &local.accel) + prefix.twist.cross(&twist),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::screw::ScrewPath;
    use crate::plan::screw::tests::{fd_twist, pose};
    use model::udq::Pose;

    #[test]
    fn the_composition_s_twist_and_acceleration_are_derivatives_of_its_pose() {
        // P moves along one screw with s(t) = t², D along another with σ(t) = sin t.
        let p = ScrewPath::between(
            &pose([0.5, 0.1, 0.3], [0.0, 0.3, 1.0], 0.4),
            &pose([0.2, -0.3, 0.6], [1.0, 0.0, 0.2], 1.9),
        );
        let d = ScrewPath::between(
            &Pose::identity(),
            &pose([0.1, 0.3, -0.2], [0.3, -1.0, 0.5], 1.2),
        );
        let at = |t: f64| {
            compose(
                &p.reference(t * t, 2.0 * t, 2.0),
                &d.reference(t.sin(), t.cos(), -t.sin()),
            )
        };
        for t in [0.1, 0.6, 1.3] {
            let r = at(t);
            let fd = fd_twist(|t| at(t).pose, t, 1e-5);
            assert!((fd.to_vector() - r.twist.to_vector()).norm() < 1e-9, "{t}");
            let h = 1e-5;
            let fd_acc = (at(t + h).twist.to_vector() - at(t - h).twist.to_vector()) / (2.0 * h);
            assert!(
                (fd_acc - r.accel.to_vector()).norm() < 1e-8,
                "{t}: {fd_acc} {:?}",
                r.accel
            );
        }
    }
}
