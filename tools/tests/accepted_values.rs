//! `docs/usage.md`, "Accepted values", and the code agree: each range the table gives is
//! the constant the process checks with.

use scenario::check::Range;
use std::collections::BTreeMap;

fn rows() -> BTreeMap<String, String> {
    let doc = std::fs::read_to_string(test_support::repo("docs/usage.md")).unwrap();
    let at = doc.find("## Accepted values").expect("the section");
    doc[at..]
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2)
        .map(|l| {
            let cells: Vec<&str> = l.trim_matches('|').split(" | ").map(str::trim).collect();
            (cells[0].to_string(), cells[1].to_string())
        })
        .collect()
}

#[test]
fn every_documented_range_is_the_one_the_code_checks() {
    use controller::daemon::config as daemon;
    use model::urdf::bounds;
    use plant::process as flags;
    use scenario as shared;
    use scenario::control;
    use scenario::plant as sim;
    use scenario::trajectory;

    let rows = rows();
    let range = |key: &str, r: Range| {
        let cell = rows.get(key).unwrap_or_else(|| panic!("no row {key:?}"));
        assert!(
            cell.starts_with(&r.to_string()),
            "{key}: doc {cell:?}, code {r}"
        );
    };
    range("`control.rate_hz`", control::CONTROL_RATE);
    range("`run.duration`", shared::RUN_DURATION);
    range("`robot.gravity` (its length)", shared::GRAVITY);
    range(
        "`control.kp`, `control.kv`, `control.null_space.kp`, `control.null_space.kd`",
        control::GAIN,
    );
    range("`control.damping`", control::DAMPING);
    range("`control.limits.velocity_scale`", control::VELOCITY_SCALE);
    range("`control.limits.position_margin`", control::POSITION_MARGIN);
    range("`trajectory.duration`", trajectory::TRAJECTORY_DURATION);
    range(
        "`trajectory.line_point`, `line_direction`, `start_position`, `position` (each coordinate)",
        trajectory::POSITION,
    );
    range(
        "`trajectory.theta_start`, `theta_end`, `start_rpy`, `rpy`",
        trajectory::ANGLE,
    );
    range("`trajectory.pitch`", trajectory::PITCH);
    range("`--duration` (controller)", daemon::DURATION);
    range("`--max-state-age-periods`", daemon::STATE_AGE_PERIODS);
    range("`--plant-timeout`", daemon::PLANT_TIMEOUT);
    range("`--telemetry-hz`", daemon::TELEMETRY_HZ);
    range("`--spin-us` (controller)", daemon::SPIN_US);
    range("`plant.physics_rate_hz`", sim::PHYSICS_RATE);
    range("`plant.mismatch.mass_scale`, `inertia_scale`", sim::SCALE);
    range("`plant.mismatch.payload_mass`", sim::PAYLOAD_MASS);
    range(
        "`plant.mismatch.payload_com` (each coordinate)",
        sim::PAYLOAD_COM,
    );
    range("`plant.mismatch.noise_q_std`", sim::NOISE_Q);
    range("`plant.mismatch.noise_qd_std`", sim::NOISE_QD);
    range("`--sensor-rate-hz`", flags::SENSOR_RATE);
    range("`--lockstep-timeout`", flags::LOCKSTEP_TIMEOUT);
    range("`--spin-us` (plant)", flags::SPIN_US);
    range("`--duration` (plant, bridges)", flags::DURATION);
    range("`--hold-stiffness`", flags::HOLD_STIFFNESS);
    range("`--damping-ratio`", flags::DAMPING_RATIO);

    let text = |key: &str, expected: String| {
        let cell = rows.get(key).unwrap_or_else(|| panic!("no row {key:?}"));
        assert!(
            cell.starts_with(&expected),
            "{key}: doc {cell:?}, code {expected:?}"
        );
    };
    text(
        "`plant.mismatch.delay_ticks`",
        format!("at most {}", sim::MAX_DELAY_TICKS),
    );
    let magnitude = |v: f64, unit: &str| format!("at most {v} {unit} in magnitude");
    text(
        "URDF `<origin xyz>` (joint or inertial, each coordinate)",
        magnitude(bounds::LENGTH_M, "m"),
    );
    text("URDF `<mass>`", format!("[0, {}] kg", bounds::MASS_KG));
    text(
        "URDF `<inertia>` (each entry)",
        magnitude(bounds::INERTIA_KG_M2, "kg·m²"),
    );
    text(
        "URDF `<limit lower/upper>`",
        magnitude(bounds::POSITION, "rad or m"),
    );
    text(
        "URDF `<limit velocity>`",
        format!("[0, {}] rad/s or m/s", bounds::VELOCITY),
    );
    text(
        "URDF `<limit effort>`",
        format!("[0, {}] N·m or N", bounds::EFFORT),
    );
    text(
        "URDF `<dynamics damping/friction>`",
        format!("[0, {}]", bounds::DYNAMICS),
    );
    text(
        "`rac model --gravity` (its length)",
        format!("at most {} m/s²", tools::cmd::model::GRAVITY_MAX),
    );
    text(
        "ticks of an in-process run (`run.duration` × `control.rate_hz`)",
        format!("at most {}", tools::closed_loop::MAX_IN_PROCESS_TICKS),
    );
}
