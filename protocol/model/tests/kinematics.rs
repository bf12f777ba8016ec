//! Kinematics checked by finite differences, with no reference data: the screw
//! Jacobian against the derivative of FK, J̇·q̇ against the derivative of J·q̇, and the
//! tip-point forms against the derivative of the tip position.

mod common;
use common::{baxter, mixed3, vector};
use model::Chain;
use model::screw::Motion;
use model::udq;

const H: f64 = 1e-6;

/// Screw velocity of a pose path from central differences: ξ = 2·ẋ·x*.
fn fd_twist(minus: &udq::Pose, plus: &udq::Pose, x: &udq::Pose) -> Motion {
    // Align the double cover before differencing.
    let (m, p) = (minus.into_inner(), plus.into_inner());
    let p = if m.real.coords.dot(&p.real.coords) < 0.0 {
        -p
    } else {
        p
    };
    let x = x.into_inner();
    let x = if m.real.coords.dot(&x.real.coords) < 0.0 {
        -x
    } else {
        x
    };
    let xdot = (p - m) * (0.5 / H);
    udq::vector_parts(&(xdot * x.conjugate() * 2.0))
}

/// The screws, axis frames and tip pose of `kin` are those of eq 18-21 evaluated in unit
/// dual quaternions: ŝᵢ = Ad(δ₁⋯δᵢ₋₁)·ŝᵢ₀, body i's axis frame δ₁⋯δᵢ times its pose at
/// q = 0, x_c = δ₁⋯δₙ·x_c0 (the same pose, whichever sign).
fn by_dual_quaternions<const N: usize>(
    chain: &Chain<N>,
    q: &nalgebra::SVector<f64, N>,
    kin: &model::kinematics::Kinematics<N>,
) {
    let pose = |f: &nalgebra::IsometryMatrix3<f64>| {
        udq::Pose::from_isometry(&nalgebra::Isometry3::from_parts(
            f.translation,
            nalgebra::UnitQuaternion::from_matrix(f.rotation.matrix()),
        ))
    };
    let same = |a: &udq::Pose, b: &udq::Pose| {
        let (a, b) = (
            udq::canonical(a).into_inner(),
            udq::canonical(b).into_inner(),
        );
        (a.real.coords - b.real.coords)
            .amax()
            .max((a.dual.coords - b.dual.coords).amax())
    };
    let (mut x, mut frame0) = (udq::Pose::identity(), udq::Pose::identity());
    for i in 0..N {
        let s = udq::adjoint(&x, &chain.screws0()[i]);
        assert!(
            (s.to_vector() - kin.screws[i].to_vector()).amax() < 1e-14,
            "screw {i}: {s:?} against {:?}",
            kin.screws[i]
        );
        let zero = pose(&chain.axis_frames0()[i]);
        frame0 *= zero;
        // δᵢ = exp(qᵢ/2·ŝᵢ₀): the joint's move, in B, at q = 0.
        let s0 = chain.screws0()[i];
        let delta = match chain.joints()[i].kind {
            model::JointKind::Revolute => {
                let (sn, c) = (0.5 * q[i]).sin_cos();
                udq::Pose::new_unchecked(nalgebra::DualQuaternion::from_real_and_dual(
                    nalgebra::Quaternion::from_parts(c, s0.ang * sn),
                    nalgebra::Quaternion::from_parts(0.0, s0.lin * sn),
                ))
            }
            model::JointKind::Prismatic => {
                udq::Pose::new_unchecked(nalgebra::DualQuaternion::from_real_and_dual(
                    nalgebra::Quaternion::identity(),
                    nalgebra::Quaternion::from_parts(0.0, s0.lin * (0.5 * q[i])),
                ))
            }
        };
        x *= delta;
        let d = same(&(x * frame0), &pose(&kin.frames[i]));
        assert!(d < 1e-14, "axis frame {i} off by {d}");
    }
    let fk = chain.forward_kinematics(q);
    assert!(
        same(&fk, &kin.pose()) < 1e-14,
        "{fk:?} against {:?}",
        kin.pose()
    );
    assert!(same(&(x * *chain.tip0()), &fk) < 1e-15);
}

fn check<const N: usize>(chain: &Chain<N>, seed: u64) {
    let mut seed = seed;
    for _ in 0..20 {
        let q = vector::<N>(&mut seed, 1.5);
        let qd = vector::<N>(&mut seed, 1.0);
        let kin = chain.kinematics(&q);
        by_dual_quaternions(chain, &q, &kin);

        // J·q̇ is the screw velocity of the tip.
        let (minus, plus) = (
            chain.kinematics(&(q - qd * H)),
            chain.kinematics(&(q + qd * H)),
        );
        let fd = fd_twist(&minus.pose(), &plus.pose(), &kin.pose());
        let jqd = kin.twist(&qd);
        assert!(
            (fd.to_vector() - jqd.to_vector()).norm() < 1e-8,
            "J q̇ {jqd:?} vs FD {fd:?}"
        );
        assert!((kin.jacobian() * qd - jqd.to_vector()).norm() < 1e-14);

        // J̇·q̇ is the derivative of J·q̇ along q̇, and jacobian_dot agrees.
        let fd = (plus.twist(&qd).to_vector() - minus.twist(&qd).to_vector()) / (2.0 * H);
        let jd = kin.jdot_qd(&qd).to_vector();
        assert!(
            (fd - jd).norm() < 1e-7 * (1.0 + jd.norm()),
            "J̇ q̇ {jd} vs FD {fd}"
        );
        assert!((kin.jacobian_dot(&qd) * qd - jd).norm() < 1e-13);

        // Tip-point Jacobian: ṗ of the tip origin; its bias: p̈ at q̈ = 0.
        let pdot_fd = (plus.position() - minus.position()) / (2.0 * H);
        let jp = kin.point_jacobian() * qd;
        assert!((jp.fixed_rows::<3>(3) - pdot_fd).norm() < 1e-8);
        assert!((jp.fixed_rows::<3>(0) - jqd.ang).norm() < 1e-15);
        let pdot = |k: &model::kinematics::Kinematics<N>| k.point_jacobian() * qd;
        let fd = (pdot(&plus) - pdot(&minus)) / (2.0 * H);
        let bias = kin.point_jdot_qd(&qd).to_vector();
        assert!(
            (fd - bias).norm() < 1e-7 * (1.0 + bias.norm()),
            "point bias {bias} vs FD {fd}"
        );
    }
}

#[test]
fn baxter_jacobians_are_derivatives_of_fk() {
    check(&baxter(), 0x9e37_79b9_7f4a_7c15);
}

#[test]
fn prismatic_and_continuous_jacobians_are_derivatives_of_fk() {
    check(&mixed3(), 0x2545_f491_4f6c_dd1d);
}

#[test]
fn zero_configuration_is_the_urdf_pose() {
    let chain = baxter();
    let q = nalgebra::SVector::<f64, 7>::zeros();
    let x = chain.forward_kinematics(&q);
    assert_eq!(x, *chain.tip0());
    // Each zero-configuration screw of a revolute joint is a unit line: |l| = 1, l·m = 0.
    for s in chain.screws0() {
        assert!((s.ang.norm() - 1.0).abs() < 1e-15 && s.ang.dot(&s.lin).abs() < 1e-15);
    }
}
