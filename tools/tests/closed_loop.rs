//! The paper's experiment in simulation (in-process closed loop, no IPC): convergence and
//! tracking of both laws, the effect of the control rate, the error dynamics of eq 36,
//! determinism, and that every declared mismatch changes the result.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use model::udq;
use nalgebra::{UnitQuaternion, Vector3};
use record::Row;
use scenario::Scenario;
use scenario::{Gain, LawKind, TrajectoryConfig};
use tools::closed_loop::{self, RunLog};

fn scenario(name: &str) -> Scenario {
    Scenario::load(&test_support::repo("configs/scenarios").join(name)).unwrap()
}

fn with_law(mut s: Scenario, law: LawKind, kp: f64, kv: f64) -> Scenario {
    s.control.law = law;
    s.control.kp = Gain::Uniform(kp);
    s.control.kv = Gain::Uniform(kv);
    s
}

fn run(s: &Scenario) -> RunLog {
    let log = closed_loop::run(s).unwrap();
    assert!(log.fault.is_none(), "{:?}", log.fault);
    log
}

#[test]
fn both_laws_converge_from_the_papers_initial_error_and_track() {
    for (law, kp, kv) in [
        (LawKind::Coupled, 190.0, 6.0),
        (LawKind::Decoupled, 190.0, 6.0),
        (LawKind::Decoupled, 270.0, 8.0),
    ] {
        let log = run(&with_law(scenario("paper.toml"), law, kp, kv));
        let first = &log.rows[0];
        // The logged runs start about 0.205 m and 0.33 rad off the trajectory.
        assert!(
            (first.position_error() - 0.205).abs() < 0.005,
            "{}",
            first.position_error()
        );
        assert!(
            (first.orientation_error() - 0.33).abs() < 0.01,
            "{}",
            first.orientation_error()
        );
        let s = log.summary((2.0, 20.0));
        assert!(
            s.rmse_pos_m < 5e-4 && s.rmse_orient_rad < 5e-3,
            "{law:?} {kp}/{kv}: {s:?}"
        );
        assert!(
            s.final_pos_err_m < 1e-4 && s.final_orient_err_rad < 1e-3,
            "{law:?} {kp}/{kv}: {s:?}"
        );
        assert_eq!(log.rows.len(), 4001, "20 s at 200 Hz, both ends included");
    }
}

/// RMSE of position and orientation error once the initial transient is gone.
fn steady_error(s: &Scenario) -> (f64, f64) {
    let sm = run(s).summary((10.0, 20.0));
    (sm.rmse_pos_m, sm.rmse_orient_rad)
}

#[test]
fn the_remaining_error_shrinks_as_the_control_rate_rises() {
    for law in [LawKind::Coupled, LawKind::Decoupled] {
        let mut slow = with_law(scenario("paper.toml"), law, 190.0, 6.0);
        slow.control.damping = 0.0; // leave only the sampling error
        let mut fast = slow.clone();
        fast.control.rate_hz = 1000.0;
        let ((p200, o200), (p1k, o1k)) = (steady_error(&slow), steady_error(&fast));
        eprintln!(
            "{law:?} steady error: 200 Hz ({p200:e} m, {o200:e} rad), 1 kHz ({p1k:e} m, {o1k:e} rad)"
        );
        assert!(
            p1k < 0.7 * p200 && o1k < 0.7 * o200,
            "{law:?}: 200 Hz ({p200:e}, {o200:e}), 1 kHz ({p1k:e}, {o1k:e})"
        );
    }
}

/// Largest deviation of 2·ln x_e from the solution of eq 36, ξ̈ + K_v ξ̇ + K_p ξ = 0 with
/// ξ(0) = ξ₀ and ξ̇(0) = 0, over the first 3 s, relative to |ξ₀|.
fn eq36_deviation(rate_hz: f64) -> f64 {
    let (kp, kv) = (190.0, 6.0);
    let mut s = with_law(scenario("paper.toml"), LawKind::Coupled, kp, kv);
    s.control.rate_hz = rate_hz;
    s.control.damping = 0.0;
    s.run.duration = Some(3.0);
    // Hold a pose 5 mm and 0.01 rad away from where the arm starts, at rest.
    let chain = s.chain::<7>().unwrap();
    let here = chain.forward_kinematics(&s.initial_state::<7>().q);
    let offset = udq::exp(&model::screw::Motion::new(
        Vector3::new(0.006, -0.004, 0.0065),
        Vector3::new(0.003, 0.002, -0.0035),
    ));
    let target = offset * here;
    let (r, p, y) = target.rotation().euler_angles();
    let t = udq::position(&target);
    s.trajectory = TrajectoryConfig::Hold {
        position: Some([t.x, t.y, t.z]),
        rpy: Some([r, p, y]),
    };
    let xi0 = udq::log(&(target * here.conjugate())).to_vector();

    let (wn, zeta) = (f64::sqrt(kp), kv / (2.0 * f64::sqrt(kp)));
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    let analytic = |t: f64| {
        xi0 * ((-zeta * wn * t).exp() * ((wd * t).cos() + zeta * wn / wd * (wd * t).sin()))
    };
    let pose = |x: [f64; 7]| {
        udq::from_position_rotation(
            Vector3::new(x[0], x[1], x[2]),
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(x[3], x[4], x[5], x[6])),
        )
    };
    run(&s)
        .rows
        .iter()
        .map(|x| {
            let xi = udq::log(&(pose(x.desired) * pose(x.actual).conjugate())).to_vector();
            (xi - analytic(x.t)).norm() / xi0.norm()
        })
        .fold(0.0, f64::max)
}

#[test]
fn small_errors_follow_the_second_order_dynamics_of_eq_36() {
    let (d200, d1k) = (eq36_deviation(200.0), eq36_deviation(1000.0));
    eprintln!("eq 36 deviation: 200 Hz {d200:.4}, 1 kHz {d1k:.4}");
    // The sampled loop follows eq 36 ever closer as the period shrinks.
    assert!(d1k < 0.05, "1 kHz: {d1k}");
    assert!(d1k < 0.5 * d200, "200 Hz: {d200}, 1 kHz: {d1k}");
}

#[test]
fn the_same_scenario_twice_gives_bit_identical_time_series() {
    let mut s = scenario("paper.toml");
    s.plant.mismatch.noise_q_std = 1e-4;
    s.plant.mismatch.noise_qd_std = 1e-3;
    let (a, b) = (run(&s), run(&s));
    assert_eq!(a.rows, b.rows);
    let dir = test_support::scratch("determinism");
    let (fa, fb) = (dir.join("a.csv"), dir.join("b.csv"));
    record::write_csv(&fa, &a.header(), &a.rows).unwrap();
    record::write_csv(&fb, &b.header(), &b.rows).unwrap();
    assert_eq!(std::fs::read(&fa).unwrap(), std::fs::read(&fb).unwrap());
    // What `rac report --from` reads back is what was run, bit for bit, in every column
    // the CSV has (the twists are MCAP's only: `record::Row`).
    let (_, back) = record::read_csv(&fa).unwrap();
    let csv_columns = |r: &record::Row| record::Row {
        desired_twist: [0.0; 6],
        actual_twist: [0.0; 6],
        ..*r
    };
    assert!(a.rows.iter().any(|r| r.actual_twist != [0.0; 6]));
    assert_eq!(back, a.rows.iter().map(csv_columns).collect::<Vec<_>>());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn every_mismatch_option_changes_the_result() {
    let exact = run(&scenario("paper.toml"));
    type Set = fn(&mut scenario::MismatchConfig);
    let options: [(&str, Set); 7] = [
        ("joint_losses", |m| m.joint_losses = true),
        ("mass_scale", |m| m.mass_scale = 1.1),
        ("inertia_scale", |m| m.inertia_scale = 1.1),
        ("payload", |m| m.payload_mass = 0.5),
        ("noise_q_std", |m| m.noise_q_std = 2e-4),
        ("noise_qd_std", |m| m.noise_qd_std = 5e-3),
        ("delay_ticks", |m| m.delay_ticks = 1),
    ];
    for (name, set) in options {
        let mut s = scenario("paper.toml");
        set(&mut s.plant.mismatch);
        let log = run(&s);
        let position = |r: &Row| Vector3::new(r.pose_error[0], r.pose_error[1], r.pose_error[2]);
        let worst = log
            .rows
            .iter()
            .zip(&exact.rows)
            .map(|(a, b)| (position(a) - position(b)).norm())
            .fold(0.0, f64::max);
        assert!(
            worst > 1e-5,
            "{name} changes the position error by at most {worst:e} m"
        );
    }
}

#[test]
fn another_arm_tracks_too() {
    // The Panda with a null-space posture task: nothing here is tied to Baxter.
    let s = scenario("panda.toml");
    let log = run(&s);
    let sm = log.summary((2.0, 10.0));
    assert!(sm.rmse_pos_m < 2e-3 && sm.rmse_orient_rad < 2e-3, "{sm:?}");
    assert_eq!(log.joints.len(), 7);
    assert_eq!(log.joints[0], "panda_joint1");
}
