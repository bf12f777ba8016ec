//! `protocol/RUNTIME.md` and the code agree: every number an implementer in another
//! language takes from the document — service settings, event ids, layouts, type names,
//! flag bits, enum values, the hash example, limits, time constants, defaults and exit
//! statuses — is read out of its tables and compared with the code.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use clap::Parser;
use core::mem::{offset_of, size_of};
use iceoryx2::prelude::ZeroCopySend;
use protocol::client_to_controller::{Frame, GoalKind, GoalPose, GoalRequest, RequestFlags};
use protocol::controller_to_client::{GoalState, GoalStatus, ReasonCode};
use protocol::controller_to_monitor::{
    ControlLaw, FaultCode, HistogramSnapshot, LatencyStats, SparseHistogram, Telemetry, TimingMode,
};
use protocol::controller_to_plant::{CommandFlags, Mode, TorqueCommand};
use protocol::plant_to_controller::{
    FaultFlags, JointState, PlantKind, RobotDescription, StatusFlags,
};
use protocol::service::{MAX_PREFIX_LEN, Topic, event_id};
use rt::ExitStatus;

fn doc() -> String {
    std::fs::read_to_string(test_support::repo("protocol/RUNTIME.md")).unwrap()
}

/// The rows (cells trimmed, backticks removed) of the first table after the first line
/// containing `marker`, without its header and separator.
fn table(doc: &str, marker: &str) -> Vec<Vec<String>> {
    let lines: Vec<&str> = doc.lines().collect();
    let at = lines
        .iter()
        .position(|l| l.contains(marker))
        .unwrap_or_else(|| panic!("RUNTIME.md has no {marker:?}"));
    let rows: Vec<Vec<String>> = lines[at..]
        .iter()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2)
        .map(|l| {
            l.trim_matches('|')
                .split(" | ")
                .map(|c| c.trim().replace('`', ""))
                .collect()
        })
        .collect();
    assert!(!rows.is_empty(), "no table after {marker:?}");
    rows
}

fn number(cell: &str) -> usize {
    cell.parse()
        .unwrap_or_else(|_| panic!("{cell:?} is not a number"))
}

/// The fields of a wire type: (name, offset, size), from the compiler.
macro_rules! fields {
    ($t:ty, $value:expr, [$($f:ident),+ $(,)?]) => {{
        let v: $t = $value;
        vec![$((stringify!($f).to_string(), offset_of!($t, $f), size_of_val(&v.$f))),+]
    }};
}

fn type_name<T: ZeroCopySend>() -> &'static str {
    // SAFETY: `type_name` only reads the name the derive wrote.
    unsafe { <T as ZeroCopySend>::type_name() }
}

#[test]
fn the_service_table_is_the_code() {
    let doc = doc();
    let rows = table(&doc, "| topic | payload |");
    assert_eq!(rows.len(), Topic::ALL.len());
    for (row, topic) in rows.iter().zip(Topic::ALL) {
        let q = topic.qos();
        assert_eq!(row[0], topic.as_str());
        let payload = match topic {
            Topic::JointState => type_name::<JointState>(),
            Topic::TorqueCommand => type_name::<TorqueCommand>(),
            Topic::RobotDescription => type_name::<RobotDescription>(),
            Topic::Telemetry => type_name::<Telemetry>(),
            Topic::Histograms => type_name::<HistogramSnapshot>(),
            Topic::GoalRequest => type_name::<GoalRequest>(),
            Topic::GoalStatus => type_name::<GoalStatus>(),
        };
        assert!(
            payload.ends_with(&format!("::{}", row[1])),
            "{topic}: {payload}"
        );
        let got = (
            number(&row[2]),
            number(&row[3]),
            row[4] == "true",
            number(&row[5]),
            number(&row[6]),
        );
        let want = (
            q.history_size,
            q.subscriber_max_buffer_size,
            q.enable_safe_overflow,
            q.max_publishers,
            q.max_subscribers,
        );
        assert_eq!(got, want, "{topic}");
    }
    let events = table(&doc, "| event setting | value |");
    let values: Vec<usize> = events.iter().map(|r| number(&r[1])).collect();
    assert_eq!(
        values,
        [
            event_id::MAX_VALUE,
            event_id::NEW_SAMPLE,
            event_id::NOTIFIER_CREATED,
            event_id::NOTIFIER_DROPPED,
            event_id::NOTIFIER_DEAD
        ]
    );
    assert!(doc.contains(&format!("at most {MAX_PREFIX_LEN} bytes")));
    assert!(doc.contains("iceoryx2 **0.10**"));
    let lock = std::fs::read_to_string(test_support::repo("Cargo.lock")).unwrap();
    assert!(
        lock.contains("name = \"iceoryx2\"\nversion = \"0.10."),
        "the release RUNTIME.md names"
    );
}

/// The layout table under `### <name>` against the compiler's offsets and sizes, and the
/// heading's type name and size.
fn check_layout<T: ZeroCopySend>(doc: &str, name: &str, fields: Vec<(String, usize, usize)>) {
    let heading = format!("### `{name}`");
    let rows = table(doc, &heading);
    let got: Vec<(String, usize, usize)> = rows
        .iter()
        .map(|r| (r[2].clone(), number(&r[0]), number(&r[1])))
        .collect();
    assert_eq!(got, fields, "{name}");
    let intro = format!("Type name `{}`, {} bytes", type_name::<T>(), size_of::<T>());
    assert!(doc.contains(&intro), "RUNTIME.md lacks {intro:?}");
}

#[test]
fn the_layout_tables_are_the_code() {
    let doc = doc();
    check_layout::<JointState>(
        &doc,
        "JointState",
        fields!(
            JointState,
            JointState::zeroed(),
            [
                sequence,
                timestamp_ns,
                plant_time_ns,
                plant_instance,
                last_command_sequence,
                session,
                session_offer,
                foreign_commands,
                session_holder,
                contact_force,
                q,
                qd,
                tau_measured,
                joint_count,
                status,
                faults,
                reserved
            ]
        ),
    );
    check_layout::<TorqueCommand>(
        &doc,
        "TorqueCommand",
        fields!(
            TorqueCommand,
            TorqueCommand::zeroed(),
            [
                sequence,
                state_sequence,
                timestamp_ns,
                controller_instance,
                session,
                tau,
                joint_count,
                mode,
                flags,
                reserved
            ]
        ),
    );
    check_layout::<RobotDescription>(
        &doc,
        "RobotDescription",
        fields!(
            RobotDescription,
            RobotDescription::zeroed(),
            [
                protocol_version,
                joint_count,
                plant_kind,
                reserved,
                instance_id,
                joint_names_hash,
                physics_rate_hz,
                sensor_rate_hz,
                position_min,
                position_max,
                velocity_max,
                effort_max,
                joint_names
            ]
        ),
    );
    check_layout::<GoalRequest>(
        &doc,
        "GoalRequest",
        fields!(
            GoalRequest,
            GoalRequest::zeroed(),
            [
                sequence,
                timestamp_ns,
                client_instance,
                goal_id,
                controller_instance,
                target_client,
                target_goal,
                kind,
                frame,
                flags,
                pose_count,
                max_velocity,
                max_acceleration,
                max_jerk,
                twist,
                accel,
                poses,
                durations
            ]
        ),
    );
    check_layout::<GoalPose>(
        &doc,
        "GoalPose",
        fields!(GoalPose, GoalPose::zeroed(), [position, orientation]),
    );
    check_layout::<GoalStatus>(
        &doc,
        "GoalStatus",
        fields!(
            GoalStatus,
            GoalStatus::zeroed(),
            [
                sequence,
                timestamp_ns,
                controller_instance,
                client_instance,
                goal_id,
                request_sequence,
                time_s,
                value,
                lower,
                upper,
                progress,
                remaining_s,
                duration_s,
                state,
                reason,
                kind,
                index,
                waypoint,
                reserved,
                message
            ]
        ),
    );
    for (name, size) in [
        (type_name::<Telemetry>(), size_of::<Telemetry>()),
        (type_name::<LatencyStats>(), size_of::<LatencyStats>()),
        (
            type_name::<HistogramSnapshot>(),
            size_of::<HistogramSnapshot>(),
        ),
        (type_name::<SparseHistogram>(), size_of::<SparseHistogram>()),
    ] {
        let flat = doc.replace('\n', " ");
        assert!(
            flat.contains(&format!("`{name}`, {size} bytes")),
            "{name}, {size} bytes"
        );
    }
}

fn check_flags(doc: &str, marker: &str, all: u32, flags: &[(&str, u32)]) {
    let rows = table(doc, marker);
    let mut union = 0;
    for row in &rows {
        let bit = number(&row[0]);
        let value = flags
            .iter()
            .find(|(n, _)| *n == row[1])
            .unwrap_or_else(|| panic!("{marker}: no flag {}", row[1]))
            .1;
        assert_eq!(value, 1 << bit, "{marker} {}", row[1]);
        union |= value;
    }
    assert_eq!(union, all, "{marker}: every flag documented");
}

#[test]
fn the_flag_and_enum_tables_are_the_code() {
    let doc = doc();
    let s = |f: StatusFlags| f.bits();
    check_flags(
        &doc,
        "`StatusFlags` (`JointState::status`)",
        StatusFlags::ALL.bits(),
        &[
            ("SAFE_STATE", s(StatusFlags::SAFE_STATE)),
            ("SAFE_HOLD", s(StatusFlags::SAFE_HOLD)),
            ("SAFE_DAMP", s(StatusFlags::SAFE_DAMP)),
            ("LOCKSTEP", s(StatusFlags::LOCKSTEP)),
            ("CONTACT", s(StatusFlags::CONTACT)),
            ("SIMULATED", s(StatusFlags::SIMULATED)),
            ("TORQUE_MEASURED", s(StatusFlags::TORQUE_MEASURED)),
            ("HOLDING", s(StatusFlags::HOLDING)),
            ("COMMAND_HELD", s(StatusFlags::COMMAND_HELD)),
            ("CONTACT", s(StatusFlags::CONTACT)),
        ],
    );
    let f = |f: FaultFlags| f.bits();
    check_flags(
        &doc,
        "`FaultFlags` (`JointState::faults`",
        FaultFlags::ALL.bits(),
        &[
            ("COMMAND_TIMEOUT", f(FaultFlags::COMMAND_TIMEOUT)),
            ("NON_FINITE_COMMAND", f(FaultFlags::NON_FINITE_COMMAND)),
            ("JOINT_LIMIT", f(FaultFlags::JOINT_LIMIT)),
            ("VELOCITY_LIMIT", f(FaultFlags::VELOCITY_LIMIT)),
            ("TORQUE_LIMIT", f(FaultFlags::TORQUE_LIMIT)),
            ("UNKNOWN_MODE", f(FaultFlags::UNKNOWN_MODE)),
            ("JOINT_COUNT_MISMATCH", f(FaultFlags::JOINT_COUNT_MISMATCH)),
            ("SEQUENCE_ERROR", f(FaultFlags::SEQUENCE_ERROR)),
            ("NON_FINITE_STATE", f(FaultFlags::NON_FINITE_STATE)),
            ("SAFE_STOP_REQUESTED", f(FaultFlags::SAFE_STOP_REQUESTED)),
            ("DRIVER_ERROR", f(FaultFlags::DRIVER_ERROR)),
        ],
    );
    check_flags(
        &doc,
        "`CommandFlags` (`TorqueCommand::flags`)",
        CommandFlags::ALL.bits(),
        &[(
            "REQUEST_LEAVE_SAFE_STATE",
            CommandFlags::REQUEST_LEAVE_SAFE_STATE.bits(),
        )],
    );

    for row in table(&doc, "| enum | value | name |") {
        let value = number(&row[1]) as u32;
        let name = row[2].split([':', ' ']).next().unwrap().to_string();
        let debug = match row[0].as_str() {
            "Mode" => Mode::try_from(value).map(|m| format!("{m:?}")),
            "PlantKind" => PlantKind::try_from(value).map(|m| format!("{m:?}")),
            "TimingMode" => TimingMode::try_from(value).map(|m| format!("{m:?}")),
            "ControlLaw" => ControlLaw::try_from(value).map(|m| format!("{m:?}")),
            "FaultCode" => FaultCode::try_from(value).map(|m| format!("{m:?}")),
            other => panic!("unknown enum {other}"),
        };
        assert_eq!(debug.as_deref(), Ok(name.as_str()), "{row:?}");
    }

    let r = |f: RequestFlags| f.bits();
    check_flags(
        &doc,
        "`RequestFlags` (`GoalRequest::flags`",
        RequestFlags::ALL.bits(),
        &[
            ("APPEND", r(RequestFlags::APPEND)),
            ("BLEND", r(RequestFlags::BLEND)),
            ("HAS_TWIST", r(RequestFlags::HAS_TWIST)),
            ("HAS_ACCEL", r(RequestFlags::HAS_ACCEL)),
        ],
    );
    let rows = table(&doc, "The goal enums");
    for row in &rows {
        let value = number(&row[1]) as u32;
        let name = row[2].split([':', ' ']).next().unwrap().to_string();
        let named = match row[0].as_str() {
            "GoalKind" => GoalKind::try_from(value).map(GoalKind::name),
            "Frame" => Frame::try_from(value).map(Frame::name),
            "GoalState" => GoalState::try_from(value).map(GoalState::name),
            other => panic!("unknown enum {other}"),
        };
        assert_eq!(named, Ok(name.as_str()), "{row:?}");
    }
    let documented = GoalKind::ALL.len() + Frame::ALL.len() + GoalState::ALL.len();
    assert_eq!(rows.len(), documented, "every goal enum value documented");
    let reasons = table(&doc, "### Reason codes");
    let got: Vec<(u32, String)> = reasons
        .iter()
        .map(|r| (number(&r[0]) as u32, r[1].clone()))
        .collect();
    let want: Vec<(u32, String)> = ReasonCode::ALL
        .iter()
        .map(|c| (*c as u32, c.name().to_string()))
        .collect();
    assert_eq!(got, want, "the reason codes table");
}

#[test]
fn the_hash_example_is_the_code() {
    let doc = doc();
    let line = doc
        .lines()
        .find(|l| l.contains("joint_names_hash([\"shoulder\", \"elbow\"]) = 0x"))
        .expect("the worked example");
    let hex = line.rsplit("0x").next().unwrap().trim();
    assert_eq!(
        u64::from_str_radix(hex, 16).unwrap(),
        protocol::hash::joint_names_hash(&["shoulder", "elbow"])
    );
    let partial = protocol::hash::fnv1a_64(b"shoulder\0");
    assert!(doc.contains(&format!("the state is {partial:#018x}")));
}

#[derive(Parser)]
struct Controller {
    #[command(flatten)]
    args: controller::daemon::config::DaemonArgs,
}

#[derive(Parser)]
struct Plant {
    #[command(flatten)]
    args: plant::process::PlantArgs,
}

#[test]
fn the_time_constants_and_defaults_are_the_code() {
    use controller::daemon::control_loop::{
        FUTURE_TOLERANCE_NS, IMPLAUSIBLE_MARGIN, IMPLAUSIBLE_SPEED, TAKE_OVER_TIMEOUT_S,
    };
    let doc = doc().replace('\n', " ").replace("   ", " ");
    let has = |text: String| assert!(doc.contains(&text), "RUNTIME.md lacks {text:?}");
    has(format!("{TAKE_OVER_TIMEOUT_S} s (`TAKE_OVER_TIMEOUT_S`"));
    has(format!(
        "{} ms (`FUTURE_TOLERANCE_NS`)",
        FUTURE_TOLERANCE_NS / 1_000_000
    ));
    has(format!("{IMPLAUSIBLE_MARGIN} rad (`IMPLAUSIBLE_MARGIN`)"));
    use controller::daemon::timing::{SLOT_GRACE, SLOT_OPENS};
    has(format!("T/{SLOT_OPENS} before it (`SLOT_OPENS`)"));
    has(format!("T/{SLOT_GRACE} after it (`SLOT_GRACE`)"));
    has(format!("above {IMPLAUSIBLE_SPEED} (`IMPLAUSIBLE_SPEED`)"));
    has(format!(
        "re-sent every {} ms",
        plant::endpoint::LOCKSTEP_RESEND.as_millis()
    ));
    has(format!("within {} ms", rt::clock::STOP_POLL_NS / 1_000_000));

    let c = Controller::parse_from(["rac-controller", "--scenario", "x.toml"]);
    let c = controller::daemon::config::DaemonConfig::resolve(&c.args).unwrap();
    has(format!(
        "`--max-state-age-periods` (default {})",
        c.max_state_age_periods
    ));
    has(format!("`--plant-timeout`, default {} s", c.plant_timeout));
    let p = Plant::parse_from(["rac-plant", "--scenario", "x.toml"]).args;
    has(format!(
        "`--command-timeout-periods` (default {})",
        p.command_timeout_periods
    ));
    has(format!("(`--lockstep-timeout`, {} s)", p.lockstep_timeout));
}

#[test]
fn the_exit_status_table_is_the_code() {
    let rows = table(&doc(), "| status | name | meaning |");
    let got: Vec<(u8, String)> = rows
        .iter()
        .map(|r| (number(&r[0]) as u8, r[1].clone()))
        .collect();
    let want: Vec<(u8, String)> = ExitStatus::ALL
        .iter()
        .map(|s| (s.code(), format!("{s:?}")))
        .collect();
    assert_eq!(got, want);
}

/// Section 7: the outcome of each check names the status the controller exits with.
#[test]
fn the_state_checks_name_the_statuses_of_their_stops() {
    use controller::daemon::control_loop::Stop;
    use controller::daemon::handshake::Mismatch;
    use controller::fault::Fault;
    let rows = table(&doc(), "| check | outcome |");
    let status_of = |outcome: &str| -> u8 {
        let stop = if outcome.starts_with("PlantRestarted") {
            Stop::PlantRestarted { instance: 1 }
        } else if outcome.starts_with("PlantMismatch") {
            Stop::PlantMismatch(Mismatch::StateJointCount {
                state: 6,
                described: 7,
            })
        } else if outcome.starts_with("plant lost") {
            Stop::PlantLost(controller::daemon::control_loop::PlantLoss::NoFirstState)
        } else {
            Stop::Fault(Fault::StaleState { age_us: 1 })
        };
        stop.exit_status().code()
    };
    for row in rows {
        let outcome = &row[1];
        let code: u8 = outcome
            .split("exit status ")
            .nth(1)
            .and_then(|s| s.get(..1))
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| panic!("{outcome:?} names no exit status"));
        assert_eq!(status_of(outcome), code, "{outcome}");
    }
}
