//! Freezes the wire layout: every size, alignment and field offset, written out literally.
//!
//! If this test fails you changed the layout of a wire type. That is allowed only together
//! with bumping `PROTOCOL_VERSION` and the `vN` in every `#[type_name(..)]` (see the crate
//! docs, "Versioning"); then update the numbers here.

use core::mem::{align_of, offset_of, size_of};

use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use protocol::client_to_controller::{GoalPose, GoalRequest, MAX_WAYPOINTS, RequestFlags};
use protocol::controller_to_client::{GoalStatus, MESSAGE_CAPACITY};
use protocol::controller_to_monitor::{
    HistogramSnapshot, LatencyStats, METRIC_COUNT, Metric, SPARSE_CAPACITY, SparseHistogram,
    Telemetry,
};
use protocol::controller_to_plant::{CommandFlags, TorqueCommand};
use protocol::plant_to_controller::{FaultFlags, JointState, RobotDescription, StatusFlags};
use protocol::{MAX_JOINTS, PROTOCOL_VERSION};

/// Asserts size and alignment of `$t` and the offset of each field, and that the fields
/// (given with their sizes) tile the struct without a gap, i.e. no implicit padding.
macro_rules! assert_layout {
    ($t:ty, size $size:literal, align $align:literal, { $($field:ident : $offset:literal + $len:literal),+ $(,)? }) => {{
        assert_eq!(size_of::<$t>(), $size, "size_of::<{}>", stringify!($t));
        assert_eq!(align_of::<$t>(), $align, "align_of::<{}>", stringify!($t));
        $(
            assert_eq!(offset_of!($t, $field), $offset, "offset of {}::{}", stringify!($t), stringify!($field));
        )+
        let mut next = 0;
        $(
            assert_eq!($offset, next, "gap (padding) before {}::{}", stringify!($t), stringify!($field));
            next = $offset + $len;
        )+
        assert_eq!(next, $size, "padding at the end of {}", stringify!($t));
    }};
}

#[test]
fn constants_are_frozen() {
    assert_eq!(MAX_JOINTS, 12);
    assert_eq!(PROTOCOL_VERSION, 6);
    assert_eq!(MAX_WAYPOINTS, 16);
    assert_eq!(MESSAGE_CAPACITY, 160);
    assert_eq!(protocol::plant_to_controller::JOINT_NAME_CAPACITY, 64);
    assert_eq!(SPARSE_CAPACITY, 512);
    assert_eq!(METRIC_COUNT, 4);
}

#[test]
fn flags_are_one_u32() {
    for (size, align) in [
        (size_of::<StatusFlags>(), align_of::<StatusFlags>()),
        (size_of::<FaultFlags>(), align_of::<FaultFlags>()),
        (size_of::<CommandFlags>(), align_of::<CommandFlags>()),
        (size_of::<RequestFlags>(), align_of::<RequestFlags>()),
    ] {
        assert_eq!((size, align), (4, 4));
    }
}

#[test]
fn joint_state_layout() {
    assert_layout!(JointState, size 392, align 8, {
        sequence: 0 + 8,
        timestamp_ns: 8 + 8,
        plant_time_ns: 16 + 8,
        plant_instance: 24 + 8,
        last_command_sequence: 32 + 8,
        session: 40 + 8,
        session_offer: 48 + 8,
        foreign_commands: 56 + 8,
        session_holder: 64 + 16,
        contact_force: 80 + 8,
        q: 88 + 96,
        qd: 184 + 96,
        tau_measured: 280 + 96,
        joint_count: 376 + 4,
        status: 380 + 4,
        faults: 384 + 4,
        reserved: 388 + 4,
    });
}

#[test]
fn torque_command_layout() {
    assert_layout!(TorqueCommand, size 152, align 8, {
        sequence: 0 + 8,
        state_sequence: 8 + 8,
        timestamp_ns: 16 + 8,
        controller_instance: 24 + 8,
        session: 32 + 8,
        tau: 40 + 96,
        joint_count: 136 + 4,
        mode: 140 + 4,
        flags: 144 + 4,
        reserved: 148 + 4,
    });
}

#[test]
fn goal_pose_layout() {
    assert_layout!(GoalPose, size 56, align 8, {
        position: 0 + 24,
        orientation: 24 + 32,
    });
}

#[test]
fn goal_request_layout() {
    assert_layout!(GoalRequest, size 1240, align 8, {
        sequence: 0 + 8,
        timestamp_ns: 8 + 8,
        client_instance: 16 + 8,
        goal_id: 24 + 8,
        controller_instance: 32 + 8,
        target_client: 40 + 8,
        target_goal: 48 + 8,
        kind: 56 + 4,
        frame: 60 + 4,
        flags: 64 + 4,
        pose_count: 68 + 4,
        max_velocity: 72 + 16,
        max_acceleration: 88 + 16,
        max_jerk: 104 + 16,
        twist: 120 + 48,
        accel: 168 + 48,
        poses: 216 + 896,
        durations: 1112 + 128,
    });
}

#[test]
fn goal_status_layout() {
    assert_layout!(GoalStatus, size 288, align 8, {
        sequence: 0 + 8,
        timestamp_ns: 8 + 8,
        controller_instance: 16 + 8,
        client_instance: 24 + 8,
        goal_id: 32 + 8,
        request_sequence: 40 + 8,
        time_s: 48 + 8,
        value: 56 + 8,
        lower: 64 + 8,
        upper: 72 + 8,
        progress: 80 + 8,
        remaining_s: 88 + 8,
        duration_s: 96 + 8,
        state: 104 + 4,
        reason: 108 + 4,
        kind: 112 + 4,
        index: 116 + 4,
        waypoint: 120 + 4,
        reserved: 124 + 4,
        message: 128 + 160,
    });
}

#[test]
fn robot_description_layout() {
    assert_layout!(RobotDescription, size 1200, align 8, {
        protocol_version: 0 + 4,
        joint_count: 4 + 4,
        plant_kind: 8 + 4,
        reserved: 12 + 4,
        instance_id: 16 + 8,
        joint_names_hash: 24 + 8,
        physics_rate_hz: 32 + 8,
        sensor_rate_hz: 40 + 8,
        position_min: 48 + 96,
        position_max: 144 + 96,
        velocity_max: 240 + 96,
        effort_max: 336 + 96,
        joint_names: 432 + 768,
    });
}

#[test]
fn latency_stats_layout() {
    assert_layout!(LatencyStats, size 40, align 8, {
        count: 0 + 8,
        p50_ns: 8 + 8,
        p99_ns: 16 + 8,
        p999_ns: 24 + 8,
        max_ns: 32 + 8,
    });
}

#[test]
fn telemetry_layout() {
    assert_layout!(Telemetry, size 448, align 8, {
        sequence: 0 + 8,
        timestamp_ns: 8 + 8,
        controller_instance: 16 + 8,
        controller_start_ns: 24 + 8,
        plant_instance: 32 + 8,
        ticks: 40 + 8,
        overruns: 48 + 8,
        late_states: 56 + 8,
        reused_states: 64 + 8,
        skipped_states: 72 + 8,
        host_stalls: 80 + 8,
        fault_count: 88 + 8,
        last_state_sequence: 96 + 8,
        last_command_sequence: 104 + 8,
        control_rate_hz: 112 + 8,
        position_error_m: 120 + 8,
        orientation_error_rad: 128 + 8,
        tip_position_desired_m: 136 + 24,
        tip_position_actual_m: 160 + 24,
        tip_orientation_desired: 184 + 32,
        tip_orientation_actual: 216 + 32,
        contact_ticks: 248 + 8,
        contact_force_n: 256 + 8,
        max_contact_force_n: 264 + 8,
        wake_lateness: 272 + 40,
        compute_time: 312 + 40,
        state_age: 352 + 40,
        state_to_torque: 392 + 40,
        fault_code: 432 + 4,
        faulted: 436 + 4,
        timing_mode: 440 + 4,
        law: 444 + 4,
    });
}

#[test]
fn sparse_histogram_layout() {
    assert_layout!(SparseHistogram, size 8200, align 8, {
        len: 0 + 4,
        truncated: 4 + 4,
        values: 8 + 4096,
        counts: 4104 + 4096,
    });
}

#[test]
fn histogram_snapshot_layout() {
    assert_layout!(HistogramSnapshot, size 32856, align 8, {
        sequence: 0 + 8,
        controller_instance: 8 + 8,
        interval_start_ns: 16 + 8,
        interval_end_ns: 24 + 8,
        lowest_discernible_ns: 32 + 8,
        highest_trackable_ns: 40 + 8,
        significant_figures: 48 + 4,
        reserved: 52 + 4,
        metrics: 56 + 32800,
    });
}

/// The metric order is the index into `HistogramSnapshot::metrics`.
#[test]
fn metric_order_is_frozen() {
    assert_eq!(Metric::ALL.map(Metric::index), [0, 1, 2, 3], "index order");
    assert_eq!(
        Metric::ALL,
        [
            Metric::WakeLateness,
            Metric::ComputeTime,
            Metric::StateAge,
            Metric::StateToTorque
        ]
    );
}

/// The iceoryx2 type names, which both processes compare when opening a service, are frozen
/// too and carry the protocol version.
#[test]
fn type_names_are_frozen_and_versioned() {
    // SAFETY: `type_name` is unsafe only because implementors promise layout equality.
    let names = unsafe {
        [
            <JointState as ZeroCopySend>::type_name(),
            <TorqueCommand as ZeroCopySend>::type_name(),
            <RobotDescription as ZeroCopySend>::type_name(),
            <Telemetry as ZeroCopySend>::type_name(),
            <LatencyStats as ZeroCopySend>::type_name(),
            <HistogramSnapshot as ZeroCopySend>::type_name(),
            <SparseHistogram as ZeroCopySend>::type_name(),
            <StatusFlags as ZeroCopySend>::type_name(),
            <FaultFlags as ZeroCopySend>::type_name(),
            <CommandFlags as ZeroCopySend>::type_name(),
            <GoalRequest as ZeroCopySend>::type_name(),
            <GoalPose as ZeroCopySend>::type_name(),
            <RequestFlags as ZeroCopySend>::type_name(),
            <GoalStatus as ZeroCopySend>::type_name(),
        ]
    };
    assert_eq!(
        names,
        [
            "rac::protocol::v6::JointState",
            "rac::protocol::v6::TorqueCommand",
            "rac::protocol::v6::RobotDescription",
            "rac::protocol::v6::Telemetry",
            "rac::protocol::v6::LatencyStats",
            "rac::protocol::v6::HistogramSnapshot",
            "rac::protocol::v6::SparseHistogram",
            "rac::protocol::v6::StatusFlags",
            "rac::protocol::v6::FaultFlags",
            "rac::protocol::v6::CommandFlags",
            "rac::protocol::v6::GoalRequest",
            "rac::protocol::v6::GoalPose",
            "rac::protocol::v6::RequestFlags",
            "rac::protocol::v6::GoalStatus",
        ]
    );
    let versioned = format!("rac::protocol::v{PROTOCOL_VERSION}::");
    for name in names {
        assert!(
            name.starts_with(&versioned),
            "{name} does not carry v{PROTOCOL_VERSION}"
        );
    }
}

/// Flag bits and enum values are part of the wire format as well.
#[test]
fn flag_bits_and_enum_values_are_frozen() {
    use protocol::controller_to_monitor::{ControlLaw, TimingMode};
    use protocol::controller_to_plant::Mode;
    use protocol::plant_to_controller::PlantKind;

    assert_eq!(StatusFlags::SAFE_STATE.bits(), 1 << 0);
    assert_eq!(StatusFlags::SAFE_HOLD.bits(), 1 << 1);
    assert_eq!(StatusFlags::SAFE_DAMP.bits(), 1 << 2);
    assert_eq!(StatusFlags::CONTACT.bits(), 1 << 3);
    assert_eq!(StatusFlags::LOCKSTEP.bits(), 1 << 4);
    assert_eq!(StatusFlags::SIMULATED.bits(), 1 << 5);
    assert_eq!(StatusFlags::TORQUE_MEASURED.bits(), 1 << 6);
    assert_eq!(StatusFlags::HOLDING.bits(), 1 << 7);
    assert_eq!(StatusFlags::COMMAND_HELD.bits(), 1 << 8);
    assert_eq!(StatusFlags::ALL.bits(), 0x1ff);

    assert_eq!(FaultFlags::COMMAND_TIMEOUT.bits(), 1 << 0);
    assert_eq!(FaultFlags::NON_FINITE_COMMAND.bits(), 1 << 1);
    assert_eq!(FaultFlags::JOINT_LIMIT.bits(), 1 << 2);
    assert_eq!(FaultFlags::VELOCITY_LIMIT.bits(), 1 << 3);
    assert_eq!(FaultFlags::TORQUE_LIMIT.bits(), 1 << 4);
    assert_eq!(FaultFlags::UNKNOWN_MODE.bits(), 1 << 5);
    assert_eq!(FaultFlags::JOINT_COUNT_MISMATCH.bits(), 1 << 6);
    assert_eq!(FaultFlags::SEQUENCE_ERROR.bits(), 1 << 7);
    assert_eq!(FaultFlags::NON_FINITE_STATE.bits(), 1 << 8);
    assert_eq!(FaultFlags::SAFE_STOP_REQUESTED.bits(), 1 << 9);
    assert_eq!(FaultFlags::DRIVER_ERROR.bits(), 1 << 10);
    assert_eq!(FaultFlags::ALL.bits(), 0x7ff);

    assert_eq!(CommandFlags::REQUEST_LEAVE_SAFE_STATE.bits(), 1 << 0);
    assert_eq!(CommandFlags::ALL.bits(), 0x1);

    assert_eq!(
        [
            Mode::Torque as u32,
            Mode::Hold as u32,
            Mode::SafeStop as u32
        ],
        [1, 2, 3]
    );
    assert_eq!(
        [
            PlantKind::Simulator as u32,
            PlantKind::HardwareBridge as u32
        ],
        [1, 2]
    );
    assert_eq!(
        [
            TimingMode::ControllerClocked as u32,
            TimingMode::PlantClocked as u32,
            TimingMode::Lockstep as u32
        ],
        [1, 2, 3]
    );
    assert_eq!(
        [ControlLaw::Coupled as u32, ControlLaw::Decoupled as u32],
        [1, 2]
    );

    use protocol::client_to_controller::{Frame, GoalKind};
    use protocol::controller_to_client::{GoalState, ReasonCode};
    assert_eq!(RequestFlags::APPEND.bits(), 1 << 0);
    assert_eq!(RequestFlags::BLEND.bits(), 1 << 1);
    assert_eq!(RequestFlags::HAS_TWIST.bits(), 1 << 2);
    assert_eq!(RequestFlags::HAS_ACCEL.bits(), 1 << 3);
    assert_eq!(RequestFlags::ALL.bits(), 0xf);
    assert_eq!(
        GoalKind::ALL.iter().map(|k| *k as u32).collect::<Vec<_>>(),
        [1, 2, 3, 4, 5, 6]
    );
    assert_eq!(
        GoalKind::ALL.iter().map(|k| k.name()).collect::<Vec<_>>(),
        ["MoveTo", "Waypoints", "Stream", "Hold", "Stop", "Cancel"]
    );
    assert_eq!(
        Frame::ALL
            .iter()
            .map(|f| (*f as u32, f.name()))
            .collect::<Vec<_>>(),
        [(1, "Base"), (2, "Relative"), (3, "Tool")]
    );
    assert_eq!(
        GoalState::ALL
            .iter()
            .map(|s| (*s as u32, s.name()))
            .collect::<Vec<_>>(),
        [
            (1, "Accepted"),
            (2, "Rejected"),
            (3, "Active"),
            (4, "Reached"),
            (5, "Preempted"),
            (6, "Canceled"),
            (7, "Aborted"),
            (8, "SetpointRefused")
        ]
    );
    let reasons: Vec<(u32, &str)> = ReasonCode::ALL
        .iter()
        .map(|r| (*r as u32, r.name()))
        .collect();
    assert_eq!(
        reasons,
        [
            (1, "NotFinite"),
            (2, "NotUnitQuaternion"),
            (3, "LimitNotPositive"),
            (4, "LimitAboveMaximum"),
            (5, "OutsideWorkspace"),
            (6, "DurationNotPositive"),
            (7, "DurationTooShort"),
            (8, "JointPositionLimit"),
            (9, "JointVelocityLimit"),
            (10, "Unreachable"),
            (11, "QueueFull"),
            (12, "ProfileFailed"),
            (13, "TimeBackwards"),
            (14, "Busy"),
            (15, "Superseded"),
            (16, "RequestsLost"),
            (17, "GoalsDisabled"),
            (18, "InvalidRequest"),
            (19, "NotRunning"),
            (20, "OtherController"),
            (21, "UnknownGoal"),
            (22, "DuplicateGoal"),
            (23, "StreamTimeout"),
            (24, "ControllerFault"),
            (25, "ControllerStopped"),
            (26, "GoalTolerance"),
        ]
    );
}

/// `zeroed()` really is all-zero bytes, so `loan_uninit().write_payload(T::zeroed())` and
/// a zero-filled shared-memory chunk mean the same thing.
#[test]
fn zeroed_is_all_zero_bytes() {
    fn bytes_of<T>(value: &T) -> &[u8] {
        // SAFETY: the wire types have no padding (checked above), so every byte is
        // initialised.
        unsafe { core::slice::from_raw_parts((value as *const T).cast::<u8>(), size_of::<T>()) }
    }
    assert!(bytes_of(&JointState::zeroed()).iter().all(|&b| b == 0));
    assert!(bytes_of(&TorqueCommand::zeroed()).iter().all(|&b| b == 0));
    assert!(
        bytes_of(&RobotDescription::zeroed())
            .iter()
            .all(|&b| b == 0)
    );
    assert!(bytes_of(&Telemetry::zeroed()).iter().all(|&b| b == 0));
    assert!(bytes_of(&GoalRequest::zeroed()).iter().all(|&b| b == 0));
    assert!(bytes_of(&GoalStatus::zeroed()).iter().all(|&b| b == 0));
    assert_eq!(GoalRequest::default(), GoalRequest::zeroed());
    assert_eq!(GoalStatus::default(), GoalStatus::zeroed());
    assert!(
        bytes_of(&HistogramSnapshot::zeroed())
            .iter()
            .all(|&b| b == 0)
    );
    assert_eq!(JointState::default(), JointState::zeroed());
    assert_eq!(TorqueCommand::default(), TorqueCommand::zeroed());
    assert_eq!(RobotDescription::default(), RobotDescription::zeroed());
    assert_eq!(Telemetry::default(), Telemetry::zeroed());
    assert_eq!(HistogramSnapshot::default(), HistogramSnapshot::zeroed());
    assert_eq!(SparseHistogram::default(), SparseHistogram::zeroed());
}
