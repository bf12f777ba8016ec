//! `docs/usage.md`, "Accepted values", and the code agree: each range the table gives is
//! the constant the process checks with; and every binary that reads a scenario gives the
//! same verdict on each key's edges (issue 22).
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use model::number::Number;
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
    range("`control.kp`, `control.kv` (each axis)", control::GAIN);
    range(
        "`control.null_space.kp`, `control.null_space.kd`",
        control::NULL_SPACE_GAIN,
    );
    range("`control.damping`", control::DAMPING);
    range("`control.limits.velocity_scale`", control::VELOCITY_SCALE);
    range("`control.limits.position_margin`", control::POSITION_MARGIN);
    range("`trajectory.duration`", trajectory::TRAJECTORY_DURATION);
    range(
        "`trajectory.line_point`, `line_direction`, `start_position`, `position` (each coordinate)",
        trajectory::POSITION,
    );
    range("`trajectory.theta_start`, `theta_end`", trajectory::ANGLE);
    range(
        "`trajectory.start_rpy`, `rpy` (each angle)",
        trajectory::RPY,
    );
    range("`trajectory.pitch`", trajectory::PITCH);
    range("`mujoco.timestep`", scenario::mujoco::TIMESTEP);
    range(
        "`mujoco.box[i].pos` (each coordinate)",
        scenario::mujoco::BOX_POS,
    );
    range(
        "`mujoco.box[i].half_size` (each)",
        scenario::mujoco::BOX_HALF_SIZE,
    );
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
    let magnitude = |v: f64, unit: &str| format!("at most {} {unit} in magnitude", Number(v));
    text(
        "`trajectory.line_direction` (its length)",
        format!("at least {}", trajectory::DIRECTION_LENGTH),
    );
    text(
        "URDF `<origin xyz>` (joint or inertial, each coordinate)",
        magnitude(bounds::LENGTH_M, "m"),
    );
    text(
        "URDF `<origin rpy>` (joint or inertial, each angle)",
        magnitude(bounds::ANGLE_RAD, "rad"),
    );
    text(
        "URDF `<axis xyz>` (its length)",
        format!("at least {}", bounds::AXIS_LENGTH),
    );
    text(
        "URDF `<mass>`",
        format!("[0, {}] kg", Number(bounds::MASS_KG)),
    );
    text(
        "URDF `<inertia>` (each entry)",
        magnitude(bounds::INERTIA_KG_M2, "kg·m²"),
    );
    text(
        "URDF `<limit lower/upper>`",
        format!(
            "finite, {}, lower < upper",
            magnitude(bounds::POSITION, "rad or m")
        ),
    );
    text(
        "URDF `<limit velocity>`",
        format!("(0, {}] rad/s or m/s", Number(bounds::VELOCITY)),
    );
    text(
        "URDF `<limit effort>`",
        format!("(0, {}] N·m or N", Number(bounds::EFFORT)),
    );
    text(
        "URDF `<dynamics damping/friction>`",
        format!("[0, {}]", Number(bounds::DYNAMICS)),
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

// ---------------------------------------------------------------------------------------
// Every binary that reads a scenario judges every file alike (issue 22): each key's
// documented edges, just inside and just beyond, non-finite values, typos in each section
// and URDFs with values no arm has, against each binary's `--check-config`.

use std::path::{Path, PathBuf};
use toml::{Table, Value};

/// A binary that reads the scenario, and the arguments of its `--check-config`.
struct Judge {
    name: &'static str,
    program: PathBuf,
    extra: Vec<String>,
}

/// The binaries that read a scenario: the controller and the simulator always, the MuJoCo
/// plant and the bridges where they are built (`cargo test --workspace --all-features`
/// builds them; they are required on CI).
fn judges() -> Vec<Judge> {
    let mut all = vec![
        Judge {
            name: "rac-controller",
            program: test_support::bin("rac-controller"),
            extra: vec![],
        },
        Judge {
            name: "rac-plant",
            program: test_support::bin("rac-plant"),
            extra: vec![],
        },
    ];
    let configs = |f: &str| test_support::repo(&format!("configs/bridges/{f}"));
    let bin_dir = all[0].program.parent().unwrap().to_path_buf();
    for (name, extra) in [
        ("rac-mujoco-plant", vec![]),
        (
            "rac-baxter-bridge",
            vec![
                "--config".into(),
                configs("baxter.toml").display().to_string(),
            ],
        ),
        (
            "rac-franka-bridge",
            vec![
                "--config".into(),
                configs("franka.toml").display().to_string(),
            ],
        ),
    ] {
        let program = bin_dir.join(name);
        if program.exists() {
            all.push(Judge {
                name,
                program,
                extra,
            });
        } else {
            assert!(!test_support::on_ci(), "CI builds {name}");
            eprintln!(
                "{name} is not built: not judged (cargo build --release --workspace --all-features)"
            );
        }
    }
    all
}

/// Exit status and stderr of `judge`'s `--check-config` on `file`.
fn verdict(judge: &Judge, file: &Path) -> (Option<i32>, String) {
    let out = std::process::Command::new(&judge.program)
        .arg("--scenario")
        .arg(file)
        .args(&judge.extra)
        .arg("--check-config")
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The paper scenario as a table, its URDF at `urdf`.
fn paper_table(urdf: &Path) -> Table {
    let text = std::fs::read_to_string(test_support::paper()).unwrap();
    let mut t: Table = toml::from_str(&text).unwrap();
    set(
        &mut t,
        "robot.urdf",
        Value::String(urdf.display().to_string()),
    );
    t
}

/// Sets the dotted `path` of `t` to `v`, making the tables on the way.
fn set(t: &mut Table, path: &str, v: Value) {
    let (head, last) = path.rsplit_once('.').map_or(("", path), |(h, l)| (h, l));
    let mut at = t;
    for part in head.split('.').filter(|p| !p.is_empty()) {
        at = at
            .entry(part)
            .or_insert_with(|| Value::Table(Table::new()))
            .as_table_mut()
            .unwrap();
    }
    at.insert(last.into(), v);
}

/// A TOML value written as in a file (`inf`, `nan`, arrays, inline tables).
fn value(text: &str) -> Value {
    toml::from_str::<Table>(&format!("v = {text}")).unwrap()["v"].clone()
}

/// How a key's value is written.
#[derive(Clone, Copy)]
enum Put {
    /// The key itself, a float.
    Scalar,
    /// The key itself, an integer.
    Integer,
    /// Coordinate 0 of a 3-vector whose others are these.
    First(f64, f64),
    /// A 3-vector of this length along −z (`robot.gravity`) or +z.
    Length(f64),
}

/// A key, its range as the code checks it, and what is set first so that the key is read
/// and its edges pass every other key's check (TOML values, dotted keys).
struct Key {
    key: &'static str,
    range: Range,
    put: Put,
    context: &'static [(&'static str, &'static str)],
}

const HOLD: (&str, &str) = ("trajectory", r#"{ kind = "hold" }"#);
const MUJOCO: (&str, &str) = ("mujoco", "{}");
const NULL_SPACE: (&str, &str) = ("control.null_space", "{ kp = 1.0, kd = 1.0 }");
const BOX: (&str, &str) = (
    "mujoco.box",
    r#"[{ name = "b", pos = [3.0, 3.0, 3.0], half_size = [0.1, 0.1, 0.1] }]"#,
);

fn keys() -> Vec<Key> {
    use scenario::{control as c, mujoco as m, plant as p, trajectory as tr};
    let k = |key, range, put, context| Key {
        key,
        range,
        put,
        context,
    };
    let fast: &[(&str, &str)] = &[("plant.physics_rate_hz", "20000.0")];
    vec![
        k("control.rate_hz", c::CONTROL_RATE, Put::Scalar, fast),
        k("run.duration", scenario::RUN_DURATION, Put::Scalar, &[]),
        k("robot.gravity", scenario::GRAVITY, Put::Length(-1.0), &[]),
        k("control.kp", c::GAIN, Put::Scalar, &[]),
        k("control.kv", c::GAIN, Put::Scalar, &[]),
        k(
            "control.null_space.kp",
            c::NULL_SPACE_GAIN,
            Put::Scalar,
            &[NULL_SPACE],
        ),
        k(
            "control.null_space.kd",
            c::NULL_SPACE_GAIN,
            Put::Scalar,
            &[NULL_SPACE],
        ),
        k("control.damping", c::DAMPING, Put::Scalar, &[]),
        k(
            "control.limits.velocity_scale",
            c::VELOCITY_SCALE,
            Put::Scalar,
            &[],
        ),
        k(
            "control.limits.position_margin",
            c::POSITION_MARGIN,
            Put::Scalar,
            &[],
        ),
        k(
            "trajectory.duration",
            tr::TRAJECTORY_DURATION,
            Put::Scalar,
            &[],
        ),
        k("trajectory.theta_start", tr::ANGLE, Put::Scalar, &[]),
        k("trajectory.theta_end", tr::ANGLE, Put::Scalar, &[]),
        k("trajectory.pitch", tr::PITCH, Put::Scalar, &[]),
        k(
            "trajectory.line_point",
            tr::POSITION,
            Put::First(-0.5, 0.15),
            &[],
        ),
        k(
            "trajectory.line_direction",
            tr::POSITION,
            Put::First(0.0, 1.0),
            &[],
        ),
        k(
            "trajectory.line_direction",
            Range::closed(tr::DIRECTION_LENGTH, 100.0, ""),
            Put::Length(1.0),
            &[],
        ),
        k(
            "trajectory.start_position",
            tr::POSITION,
            Put::First(-0.9, 0.15),
            &[],
        ),
        k(
            "trajectory.start_rpy",
            tr::RPY,
            Put::First(std::f64::consts::PI, 0.0),
            &[],
        ),
        k(
            "trajectory.position",
            tr::POSITION,
            Put::First(0.0, 0.0),
            &[HOLD],
        ),
        k("trajectory.rpy", tr::RPY, Put::First(0.0, 0.0), &[HOLD]),
        k(
            "plant.physics_rate_hz",
            p::PHYSICS_RATE,
            Put::Scalar,
            &[("control.rate_hz", "10.0")],
        ),
        k("plant.mismatch.mass_scale", p::SCALE, Put::Scalar, &[]),
        k("plant.mismatch.inertia_scale", p::SCALE, Put::Scalar, &[]),
        k(
            "plant.mismatch.payload_mass",
            p::PAYLOAD_MASS,
            Put::Scalar,
            &[],
        ),
        k(
            "plant.mismatch.payload_com",
            p::PAYLOAD_COM,
            Put::First(0.0, 0.0),
            &[],
        ),
        k("plant.mismatch.noise_q_std", p::NOISE_Q, Put::Scalar, &[]),
        k("plant.mismatch.noise_qd_std", p::NOISE_QD, Put::Scalar, &[]),
        k(
            "plant.mismatch.delay_ticks",
            Range::closed(0.0, p::MAX_DELAY_TICKS as f64, ""),
            Put::Integer,
            &[],
        ),
        k(
            "mujoco.timestep",
            Range::closed(m::TIMESTEP.min, 0.1, "s"),
            Put::Scalar,
            &[MUJOCO, ("control.rate_hz", "10.0")],
        ),
        k("mujoco.box.0.pos", m::BOX_POS, Put::First(3.0, 3.0), &[BOX]),
        k(
            "mujoco.box.0.half_size",
            m::BOX_HALF_SIZE,
            Put::First(0.1, 0.1),
            &[BOX],
        ),
    ]
}

/// A file to judge and what every binary must say: `None` accepted, `Some(text)` refused
/// with exit status 2 and a message containing `text`.
struct Case {
    name: String,
    file: PathBuf,
    refused: Option<String>,
    /// Declares a `[plant.mismatch]`, which the MuJoCo plant refuses as a whole.
    mismatch: bool,
}

/// True if a `[plant.mismatch]` table sets a key away from its default (the mismatch of
/// an ideal plant, which every plant applies: scales 1, no payload, noise, delay or
/// joint losses; `MismatchConfig::default`).
fn declares_mismatch(m: &Table) -> bool {
    let neutral = |key: &str| match key {
        "mass_scale" | "inertia_scale" | "noise_seed" => 1.0,
        _ => 0.0,
    };
    m.iter().any(|(key, v)| match v {
        Value::Float(x) => *x != neutral(key),
        Value::Integer(x) => *x as f64 != neutral(key),
        Value::Array(a) => a.iter().any(|x| x.as_float() != Some(0.0)),
        Value::Boolean(b) => *b,
        _ => true,
    })
}

/// The edges of `r` with the verdict on each: the ends (or just inside an open end),
/// just beyond each, and non-finite values.
fn edges(r: Range) -> Vec<(f64, bool)> {
    let low = if r.min_exclusive {
        vec![(r.min, false), (r.min.next_up(), true)]
    } else {
        vec![(r.min, true), (r.min.next_down(), false)]
    };
    let mut all = low;
    all.extend([
        (r.max, true),
        (r.max.next_up(), false),
        (f64::NAN, false),
        (f64::INFINITY, false),
    ]);
    all
}

/// Writes `v` as `put` says at `key` (a `.0.` in the key indexes an array of tables).
fn place(t: &mut Table, key: &str, put: Put, v: f64) -> Option<Value> {
    let value = match put {
        Put::Scalar => Value::Float(v),
        // An integer key has no spelling of a fraction or a non-finite value to try.
        Put::Integer if v.is_finite() && v.fract() == 0.0 => Value::Integer(v as i64),
        Put::Integer => return None,
        Put::First(b, c) => Value::Array(vec![v.into(), b.into(), c.into()]),
        Put::Length(sign) => Value::Array(vec![0.0.into(), 0.0.into(), (sign * v).into()]),
    };
    if let Some((head, rest)) = key.split_once(".0.") {
        let (section, name) = head.split_once('.').unwrap();
        let entry = t[section][name].as_array_mut().unwrap()[0]
            .as_table_mut()
            .unwrap();
        entry.insert(rest.into(), value.clone());
    } else {
        set(t, key, value.clone());
    }
    Some(value)
}

fn cases(dir: &Path) -> Vec<Case> {
    let urdf = test_support::repo("configs/robots/baxter/baxter.urdf");
    let mut cases = Vec::new();
    let mut write = |name: String, t: &Table, refused: Option<String>| {
        let file = dir.join(format!("{name}.toml"));
        std::fs::write(&file, toml::to_string(t).unwrap()).unwrap();
        let mismatch = t
            .get("plant")
            .and_then(|p| p.get("mismatch"))
            .and_then(Value::as_table)
            .is_some_and(declares_mismatch);
        cases.push(Case {
            name,
            file,
            refused,
            mismatch,
        });
    };
    for (n, key) in keys().iter().enumerate() {
        for (i, (v, accepted)) in edges(key.range).into_iter().enumerate() {
            let mut t = paper_table(&urdf);
            for (k, v) in key.context {
                set(&mut t, k, value(v));
            }
            // A length below 0 has no spelling (the vector's norm is ≥ 0).
            let negative_length = matches!(key.put, Put::Length(_)) && v < 0.0;
            if negative_length || place(&mut t, key.key, key.put, v).is_none() {
                continue;
            }
            let shown = key.key.replace(".0.", "[0].");
            let refused = (!accepted).then_some(shown.clone());
            write(
                format!("k{n:02}_{i}_{}", shown.replace(['.', '[', ']'], "_")),
                &t,
                refused,
            );
        }
    }
    // Nothing but the paper scenario (and its hold variant): accepted.
    let t = paper_table(&urdf);
    write("paper".into(), &t, None);
    // A typo in each section: refused by every binary, naming the key, whichever binary
    // reads the section (`rac-plant` used to pass a `[control]` typo).
    for section in [
        "robot",
        "initial",
        "control",
        "trajectory",
        "plant",
        "run",
        "mujoco",
        "control.limits",
        "plant.mismatch",
    ] {
        let mut t = paper_table(&urdf);
        set(&mut t, &format!("{section}.kpp"), Value::Float(1.0));
        write(
            format!("typo_{}", section.replace('.', "_")),
            &t,
            Some("unknown field `kpp`".into()),
        );
    }
    // Keys the edge table does not reach.
    let mut other = |name: &str, edits: &[(&str, &str)], refused: Option<&str>| {
        let mut t = paper_table(&urdf);
        for (k, v) in edits {
            set(&mut t, k, value(v));
        }
        write(name.into(), &t, refused.map(Into::into));
    };
    other(
        "kp_kv_zero",
        &[("control.kp", "0.0"), ("control.kv", "0.0")],
        Some("control.kp"),
    );
    other("kv_zero", &[("control.kv", "0.0")], Some("control.kv"));
    other(
        "kp_axis_zero",
        &[("control.kp", "[190.0, 190.0, 0.0, 190.0, 190.0, 190.0]")],
        Some("control.kp: value 2: expected a finite number > 0"),
    );
    other(
        "rate_over_physics",
        &[("control.rate_hz", "2000.0")],
        Some("plant.physics_rate_hz"),
    );
    other(
        "delay_over",
        &[("plant.mismatch.delay_ticks", "17")],
        Some("plant.mismatch.delay_ticks"),
    );
    other(
        "q0_outside",
        &[("initial.q", "[0.0, -0.55, 0.0, 3.0, 0.0, 1.26, 0.0]")],
        Some("initial.q: joint 4 (right_e1) = 3"),
    );
    other(
        "q0_outside_allowed",
        &[
            ("initial.q", "[0.0, -0.55, 0.0, 3.0, 0.0, 1.26, 0.0]"),
            ("initial.allow_outside_limits", "true"),
        ],
        None,
    );
    other(
        "qd_over",
        &[("initial.qd", "[0.0, 0.0, 0.0, 0.0, 5.0, 0.0, 0.0]")],
        Some("initial.qd: joint 5 (right_w0) = 5"),
    );
    other(
        "q0_count",
        &[("initial.q", "[0.0, 0.0]")],
        Some("initial.q: expected 7 values"),
    );
    other(
        "tip_typo",
        &[("robot.tip", "\"right_hnd\"")],
        Some("robot.tip: "),
    );
    other(
        "base_swapped",
        &[("robot.base", "\"right_hand\""), ("robot.tip", "\"base\"")],
        Some("robot.base: "),
    );
    other(
        "no_joints",
        &[("robot.base", "\"right_hand\"")],
        Some("robot.base: "),
    );
    other(
        "urdf_missing",
        &[("robot.urdf", "\"/nonexistent/robot.urdf\"")],
        Some("robot.urdf: /nonexistent/robot.urdf: cannot read URDF"),
    );
    other(
        "urdf_missing_relative",
        &[("robot.urdf", "\"nowhere/robot.urdf\"")],
        Some("is resolved against the scenario file's folder"),
    );
    other(
        "mjcf_missing",
        &[("mujoco.mjcf", "\"nowhere.xml\"")],
        Some("mujoco.mjcf"),
    );
    other(
        "box_name_twice",
        &[(
            "mujoco.box",
            r#"[{ name = "b", pos = [3.0, 3.0, 3.0], half_size = [0.1, 0.1, 0.1] }, { name = "b", pos = [-3.0, 3.0, 3.0], half_size = [0.1, 0.1, 0.1] }]"#,
        )],
        Some("mujoco.box[1].name"),
    );
    // URDFs with values no arm has, each in a copy of the Baxter's (on the chain's joint
    // right_s0, or every link of the right arm massless).
    let baxter = std::fs::read_to_string(&urdf).unwrap();
    let s0 = r#"<origin rpy="0 0 0" xyz="0.055695 0 0.011038"/>
    <axis xyz="0 0 1"/>
    <parent link="right_arm_mount"/>
    <child link="right_upper_shoulder"/>
    <limit effort="50.0" lower="-1.70167993878" upper="1.70167993878" velocity="1.5"/>"#;
    assert!(baxter.contains(s0), "right_s0 as this test knows it");
    let massless = {
        let mut out = String::new();
        // Every <mass value=…> of a right-arm link set to 0.
        for part in baxter.split_inclusive("</link>") {
            if part.contains("<link name=\"right_") && !part.contains("right_arm_mount") {
                let re = part
                    .split("<mass value=\"")
                    .enumerate()
                    .map(|(i, p)| match (i, p.split_once('"')) {
                        (0, _) | (_, None) => p.to_string(),
                        (_, Some((_, rest))) => format!("0\"{rest}"),
                    })
                    .collect::<Vec<_>>()
                    .join("<mass value=\"");
                out.push_str(&re);
            } else {
                out.push_str(part);
            }
        }
        out
    };
    let urdf_cases: Vec<(&str, String, Option<&str>)> = vec![
        (
            "rpy_huge",
            baxter.replacen(
                s0,
                &s0.replacen(r#"rpy="0 0 0""#, r#"rpy="1e300 0 0""#, 1),
                1,
            ),
            Some(
                "joint 'right_s0': <origin rpy> must be finite with each |roll|, |pitch|, |yaw| ≤ 10 rad, got [1e300, 0, 0]",
            ),
        ),
        (
            "rpy_edge",
            baxter.replacen(s0, &s0.replacen(r#"rpy="0 0 0""#, r#"rpy="0 0 10""#, 1), 1),
            None,
        ),
        (
            "upper_inf",
            baxter.replacen(
                s0,
                &s0.replacen(r#"upper="1.70167993878""#, r#"upper="inf""#, 1),
                1,
            ),
            Some("joint 'right_s0': <limit> of a revolute joint needs finite lower and upper"),
        ),
        (
            "lower_inf",
            baxter.replacen(
                s0,
                &s0.replacen(r#"lower="-1.70167993878""#, r#"lower="-inf""#, 1),
                1,
            ),
            Some("got lower -inf"),
        ),
        (
            "zero_range",
            baxter.replacen(
                s0,
                &s0.replacen(
                    r#"lower="-1.70167993878" upper="1.70167993878""#,
                    r#"lower="-0.3321068405771921" upper="-0.3321068405771921""#,
                    1,
                ),
                1,
            ),
            Some("joint 'right_s0': <limit> needs lower < upper"),
        ),
        (
            "effort_zero",
            baxter.replacen(s0, &s0.replacen(r#"effort="50.0""#, r#"effort="0""#, 1), 1),
            Some(
                "joint 'right_s0': <limit effort> of a revolute joint must be in (0, 1e6] N·m or N, got 0",
            ),
        ),
        (
            "velocity_zero",
            baxter.replacen(
                s0,
                &s0.replacen(r#"velocity="1.5""#, r#"velocity="0""#, 1),
                1,
            ),
            Some("<limit velocity> of a revolute joint must be in (0, 10000] rad/s or m/s, got 0"),
        ),
        (
            "axis_tiny",
            baxter.replacen(
                s0,
                &s0.replacen(r#"<axis xyz="0 0 1"/>"#, r#"<axis xyz="0 0 2e-9"/>"#, 1),
                1,
            ),
            Some("joint 'right_s0': <axis xyz> must be a finite vector of length ≥ 0.001"),
        ),
        (
            "axis_edge",
            baxter.replacen(
                s0,
                &s0.replacen(r#"<axis xyz="0 0 1"/>"#, r#"<axis xyz="0 0 0.001"/>"#, 1),
                1,
            ),
            None,
        ),
        ("massless", massless, Some("robot.urdf: ")),
    ];
    for (name, text, refused) in urdf_cases {
        assert_ne!(text, baxter, "{name}: the edit applies");
        let file = dir.join(format!("{name}.urdf"));
        std::fs::write(&file, text).unwrap();
        write(
            format!("urdf_{name}"),
            &paper_table(&file),
            refused.map(Into::into),
        );
    }
    cases
}

/// Issue 22, finding "values still accepted that no arm has": every case gets the same
/// verdict from every binary that reads the scenario, the verdict the table expects, and a
/// refusal names the key (or the URDF element) with exit status 2. The one documented
/// difference: the MuJoCo plant refuses any declared `[plant.mismatch]` (it applies none).
#[test]
fn every_binary_judges_every_edge_alike() {
    let dir = test_support::scratch("accepted_edges");
    let cases = cases(&dir);
    let judges = judges();
    // Each case's verdicts, judged on two threads (each a chain of short processes).
    let verdicts: Vec<Vec<(Option<i32>, String)>> = std::thread::scope(|s| {
        let chunks: Vec<_> = cases
            .chunks(cases.len().div_ceil(2))
            .map(|chunk| {
                s.spawn(|| {
                    chunk
                        .iter()
                        .map(|c| judges.iter().map(|j| verdict(j, &c.file)).collect())
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        chunks.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    let mut wrong = Vec::new();
    for (case, verdicts) in cases.iter().zip(&verdicts) {
        for (judge, (code, err)) in judges.iter().zip(verdicts) {
            let expected = match &case.refused {
                _ if case.mismatch
                    && judge.name == "rac-mujoco-plant"
                    && case.refused.is_none() =>
                {
                    Some(
                        "plant.mismatch: the MuJoCo plant applies no declared mismatch".to_string(),
                    )
                }
                r => r.clone(),
            };
            let last = err.lines().last().unwrap_or("");
            let ok = match &expected {
                None => *code == Some(0),
                Some(text) => *code == Some(2) && err.contains(text.as_str()),
            };
            if !ok {
                wrong.push(format!(
                    "{} ({}), {}: expected {}, got exit {code:?}: {last}",
                    case.name,
                    case.file.display(),
                    judge.name,
                    expected.map_or("acceptance".into(), |t| format!("a refusal naming {t:?}")),
                ));
            }
        }
    }
    eprintln!(
        "{} files judged by {} ({})",
        cases.len(),
        judges.len(),
        judges.iter().map(|j| j.name).collect::<Vec<_>>().join(", ")
    );
    assert!(
        wrong.is_empty(),
        "{} wrong verdicts:\n{}",
        wrong.len(),
        wrong.join("\n")
    );
    let _ = std::fs::remove_dir_all(&dir);
}
