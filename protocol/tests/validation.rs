//! The validation helpers: enum conversions, joint names and their hash, the description
//! check, finiteness, flags, service names and QoS, and the sparse histogram helpers.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use protocol::controller_to_monitor::{
    ControlLaw, HistogramSnapshot, Metric, SPARSE_CAPACITY, SnapshotError, SparseHistogram,
    Telemetry, TimingMode,
};
use protocol::controller_to_plant::{CommandFlags, Mode, TorqueCommand};
use protocol::hash::{fnv1a_64, joint_names_hash};
use protocol::plant_to_controller::{
    DescriptionError, FaultFlags, JOINT_NAME_CAPACITY, JointNameError, JointState, PlantKind,
    RobotDescription, StatusFlags,
};
use protocol::service::{
    Channel, MAX_PREFIX_LEN, MAX_SERVICE_NAME_LEN, PrefixError, Qos, ServiceNames, Topic,
};
use protocol::{JointCountError, MAX_JOINTS, PROTOCOL_VERSION, UnknownValue, checked_joint_count};

#[test]
fn mode_refuses_unknown_values() {
    let mut command = TorqueCommand::zeroed();
    assert_eq!(
        command.mode(),
        Err(UnknownValue {
            what: "TorqueCommand mode",
            value: 0
        })
    );
    for mode in [Mode::Torque, Mode::Hold, Mode::SafeStop] {
        command.set_mode(mode);
        assert_eq!(command.mode(), Ok(mode));
        assert_eq!(Mode::try_from(u32::from(mode)), Ok(mode));
    }
    for value in [0, 4, 17, u32::MAX] {
        assert!(Mode::try_from(value).is_err());
    }
    let message = Mode::try_from(9).unwrap_err().to_string();
    assert_eq!(
        message,
        "unknown TorqueCommand mode value 9 on the wire (protocol version 6)"
    );
}

#[test]
fn other_enums_refuse_unknown_values() {
    assert_eq!(PlantKind::try_from(1), Ok(PlantKind::Simulator));
    assert_eq!(PlantKind::try_from(2), Ok(PlantKind::HardwareBridge));
    assert!(PlantKind::try_from(0).is_err());
    assert_eq!(TimingMode::try_from(3), Ok(TimingMode::Lockstep));
    assert!(TimingMode::try_from(4).is_err());
    assert_eq!(ControlLaw::try_from(2), Ok(ControlLaw::Decoupled));
    assert!(ControlLaw::try_from(0).is_err());
    let telemetry = Telemetry::zeroed();
    assert!(telemetry.law().is_err() && telemetry.timing_mode().is_err());
    assert!(!telemetry.is_faulted());
}

#[test]
fn leave_safe_state_is_an_explicit_flag() {
    let mut command = TorqueCommand::zeroed();
    assert!(!command.requests_leave_safe_state());
    command.flags.insert(CommandFlags::REQUEST_LEAVE_SAFE_STATE);
    assert!(command.requests_leave_safe_state());
    // Unknown bits alone do not count as the request.
    command.flags = CommandFlags::from_bits_retain(0x8000_0000);
    assert!(!command.requests_leave_safe_state());
}

#[test]
fn joint_count_is_checked() {
    assert_eq!(checked_joint_count(1), Ok(1));
    assert_eq!(checked_joint_count(12), Ok(MAX_JOINTS));
    assert_eq!(checked_joint_count(0), Err(JointCountError { count: 0 }));
    assert_eq!(checked_joint_count(13), Err(JointCountError { count: 13 }));
    let mut state = JointState::zeroed();
    state.joint_count = 7;
    assert_eq!(state.checked_joint_count(), Ok(7));
}

#[test]
fn finiteness_checks_only_the_joints_in_use() {
    let mut state = JointState::zeroed();
    state.joint_count = 6;
    assert!(state.is_finite(6));
    state.q[6] = f64::NAN; // beyond the joints in use
    assert!(state.is_finite(6));
    assert!(!state.is_finite(7));
    assert!(!state.is_finite(100)); // clamped to MAX_JOINTS, still sees q[6]
    state.q[6] = 0.0;
    state.qd[2] = f64::INFINITY;
    assert!(!state.is_finite(6));
    state.qd[2] = 0.0;
    // Measured torque is checked only if the plant has it.
    state.tau_measured[0] = f64::NAN;
    assert!(state.is_finite(6));
    state.status.insert(StatusFlags::TORQUE_MEASURED);
    assert!(state.has_measured_torque());
    assert!(!state.is_finite(6));

    let mut command = TorqueCommand::zeroed();
    assert!(command.is_finite(12));
    command.tau[11] = f64::NEG_INFINITY;
    assert!(command.is_finite(11) && !command.is_finite(12));
}

#[test]
fn flags_set_operations_and_debug() {
    let mut status = StatusFlags::SAFE_STATE | StatusFlags::SAFE_DAMP;
    assert!(status.contains(StatusFlags::SAFE_STATE));
    assert!(!status.contains(StatusFlags::SAFE_STATE | StatusFlags::SAFE_HOLD));
    assert!(status.intersects(StatusFlags::SAFE_STATE | StatusFlags::SAFE_HOLD));
    status.remove(StatusFlags::SAFE_DAMP);
    status.set(StatusFlags::SIMULATED, true);
    assert_eq!(status, StatusFlags::SAFE_STATE | StatusFlags::SIMULATED);
    assert_eq!(format!("{status:?}"), "StatusFlags(SAFE_STATE | SIMULATED)");
    assert_eq!(format!("{:?}", FaultFlags::EMPTY), "FaultFlags(EMPTY)");
    let odd = FaultFlags::from_bits_retain(FaultFlags::JOINT_LIMIT.bits() | 1 << 20);
    assert_eq!(odd.unknown_bits(), 1 << 20);
    assert_eq!(format!("{odd:?}"), "FaultFlags(JOINT_LIMIT | 0x100000)");
    assert_eq!(
        FaultFlags::ALL
            .difference(FaultFlags::COMMAND_TIMEOUT)
            .bits(),
        0x7fe
    );
}

#[test]
fn fnv1a_test_vectors() {
    // From the FNV reference (isthe.com/chongo/tech/comp/fnv).
    assert_eq!(fnv1a_64(b""), 0xcbf2_9ce4_8422_2325);
    assert_eq!(fnv1a_64(b"a"), 0xaf63_dc4c_8601_ec8c);
    assert_eq!(fnv1a_64(b"foobar"), 0x8594_4171_f739_67e8);
    // The names hash separates names with one 0x00.
    assert_eq!(joint_names_hash(&["foobar"]), fnv1a_64(b"foobar\0"));
    assert_eq!(joint_names_hash(&["a", "b"]), fnv1a_64(b"a\0b\0"));
    assert_ne!(
        joint_names_hash(&["ab", "c"]),
        joint_names_hash(&["a", "bc"])
    );
    const AT_COMPILE_TIME: u64 = joint_names_hash(&["j1", "j2"]);
    assert_eq!(AT_COMPILE_TIME, fnv1a_64(b"j1\0j2\0"));
}

const PANDA: [&str; 7] = [
    "panda_joint1",
    "panda_joint2",
    "panda_joint3",
    "panda_joint4",
    "panda_joint5",
    "panda_joint6",
    "panda_joint7",
];

fn panda() -> RobotDescription {
    let mut d = RobotDescription::new();
    d.set_joint_names(&PANDA).unwrap();
    d.plant_kind = PlantKind::Simulator.into();
    d.instance_id = 42;
    d.physics_rate_hz = 1000.0;
    d.sensor_rate_hz = 1000.0;
    for j in 0..PANDA.len() {
        d.position_min[j] = -2.8;
        d.position_max[j] = 2.8;
        d.velocity_max[j] = 2.1;
        d.effort_max[j] = 87.0;
    }
    d
}

#[test]
fn joint_names_round_trip_and_hash() {
    let d = panda();
    assert_eq!(d.protocol_version, PROTOCOL_VERSION);
    assert_eq!(d.joint_count, 7);
    for (i, name) in PANDA.iter().enumerate() {
        assert_eq!(d.joint_name(i), Ok(*name));
    }
    assert_eq!(
        d.joint_name(7),
        Err(JointNameError::IndexOutOfRange {
            index: 7,
            joint_count: 7
        })
    );
    assert_eq!(d.joint_names_hash, joint_names_hash(&PANDA));
    assert_eq!(d.compute_joint_names_hash(), Ok(joint_names_hash(&PANDA)));
    assert!(
        d.joint_names[7..]
            .iter()
            .all(|slot| slot.iter().all(|&b| b == 0))
    );
    assert_eq!(d.validate(), Ok(()));
}

#[test]
fn joint_names_are_refused_when_they_do_not_fit() {
    let mut d = panda();
    let before = d;
    let full = "x".repeat(JOINT_NAME_CAPACITY);
    let too_long = "x".repeat(JOINT_NAME_CAPACITY + 1);
    assert_eq!(
        d.set_joint_names(&["a", &too_long]),
        Err(JointNameError::TooLong {
            index: 1,
            len: JOINT_NAME_CAPACITY + 1
        })
    );
    assert_eq!(
        d.set_joint_names(&["a", ""]),
        Err(JointNameError::Empty { index: 1 })
    );
    assert_eq!(
        d.set_joint_names(&["a\0b"]),
        Err(JointNameError::ContainsNul { index: 0 })
    );
    assert_eq!(
        d.set_joint_names(&[]),
        Err(JointNameError::Count(JointCountError { count: 0 }))
    );
    assert_eq!(
        d.set_joint_names(&["j"; 13]),
        Err(JointNameError::Count(JointCountError { count: 13 }))
    );
    assert_eq!(d, before, "a refused call leaves the description unchanged");

    // A name may use every byte (no NUL terminator needed), and UTF-8 is fine.
    d.set_joint_names(&[&full, "Gelenk_ä"]).unwrap();
    assert_eq!(d.joint_name(0), Ok(full.as_str()));
    assert_eq!(d.joint_name(1), Ok("Gelenk_ä"));

    // Garbage from the wire is reported, not trusted.
    d.joint_names[1] = [0xff; JOINT_NAME_CAPACITY];
    assert_eq!(
        d.joint_name(1),
        Err(JointNameError::InvalidUtf8 { index: 1 })
    );
    let msg = JointNameError::TooLong { index: 3, len: 70 }.to_string();
    assert_eq!(msg, "joint 3: name is 70 bytes, at most 64 fit");
}

#[test]
fn description_validation_finds_each_problem() {
    assert_eq!(
        RobotDescription::zeroed().validate(),
        Err(DescriptionError::Version { found: 0 })
    );
    let mut d = panda();
    d.protocol_version = 1;
    assert_eq!(d.validate(), Err(DescriptionError::Version { found: 1 }));
    assert_eq!(
        d.validate().unwrap_err().to_string(),
        "plant speaks protocol version 1, this build speaks 6"
    );

    let mut d = panda();
    d.plant_kind = 0;
    assert!(matches!(d.validate(), Err(DescriptionError::PlantKind(_))));

    let mut d = panda();
    d.joint_names_hash ^= 1;
    assert!(matches!(
        d.validate(),
        Err(DescriptionError::NamesHash { .. })
    ));

    let mut d = panda();
    d.joint_count = 8; // slot 7 is empty
    assert_eq!(
        d.validate(),
        Err(DescriptionError::JointName(JointNameError::Empty {
            index: 7
        }))
    );

    let mut d = panda();
    d.position_min[3] = 3.0;
    assert!(matches!(
        d.validate(),
        Err(DescriptionError::PositionLimits { joint: 3, .. })
    ));
    d.position_min[3] = f64::NAN;
    assert!(matches!(
        d.validate(),
        Err(DescriptionError::PositionLimits { joint: 3, .. })
    ));

    let mut d = panda();
    d.position_min[0] = f64::NEG_INFINITY; // continuous joint: allowed
    d.position_max[0] = f64::INFINITY;
    d.effort_max[1] = f64::INFINITY; // no limit: allowed
    assert_eq!(d.validate(), Ok(()));
    d.velocity_max[2] = 0.0;
    assert!(matches!(
        d.validate(),
        Err(DescriptionError::VelocityLimit { joint: 2, .. })
    ));

    let mut d = panda();
    d.effort_max[6] = -1.0;
    assert!(matches!(
        d.validate(),
        Err(DescriptionError::EffortLimit { joint: 6, .. })
    ));

    let mut d = panda();
    d.sensor_rate_hz = f64::INFINITY;
    assert!(matches!(
        d.validate(),
        Err(DescriptionError::Rate {
            what: "sensor_rate_hz",
            ..
        })
    ));
}

#[test]
fn service_names_follow_the_prefix() {
    let names = ServiceNames::new("rac/ur5e").unwrap();
    assert_eq!(names.prefix(), "rac/ur5e");
    let expect = [
        (Topic::JointState, "rac/ur5e/joint_state"),
        (Topic::TorqueCommand, "rac/ur5e/torque_command"),
        (Topic::RobotDescription, "rac/ur5e/robot_description"),
        (Topic::Telemetry, "rac/ur5e/telemetry"),
        (Topic::Histograms, "rac/ur5e/histograms"),
        (Topic::GoalRequest, "rac/ur5e/goal_request"),
        (Topic::GoalStatus, "rac/ur5e/goal_status"),
    ];
    assert_eq!(expect.map(|(t, _)| t), Topic::ALL, "every topic, in order");
    for (topic, data) in expect {
        assert_eq!(names.data(topic).to_string(), data);
        assert_eq!(names.data(topic).to_fixed().as_str(), data);
        assert_eq!(names.data(topic).len(), data.len());
        let event = format!("{data}/event");
        assert_eq!(names.event(topic).to_string(), event);
        assert_eq!(&*names.event(topic).to_fixed(), event);
        assert_eq!(names.event(topic).len(), event.len());
        assert_eq!(names.name(topic, Channel::Event), names.event(topic));
    }
    assert_eq!(ServiceNames::default().prefix(), "rac");
    assert_eq!(
        format!("{names:?}"),
        r#"ServiceNames { prefix: "rac/ur5e" }"#
    );
}

#[test]
fn prefixes_are_validated() {
    assert_eq!(ServiceNames::new("").unwrap_err(), PrefixError::Empty);
    assert_eq!(
        ServiceNames::new("/rac").unwrap_err(),
        PrefixError::EmptySegment { index: 0 }
    );
    assert_eq!(
        ServiceNames::new("rac/").unwrap_err(),
        PrefixError::EmptySegment { index: 3 }
    );
    assert_eq!(
        ServiceNames::new("rac//x").unwrap_err(),
        PrefixError::EmptySegment { index: 4 }
    );
    assert_eq!(
        ServiceNames::new("rac robot").unwrap_err(),
        PrefixError::InvalidCharacter {
            index: 3,
            character: ' '
        }
    );
    assert_eq!(
        ServiceNames::new("iox2://x").unwrap_err(),
        PrefixError::InvalidCharacter {
            index: 4,
            character: ':'
        }
    );
    assert_eq!(
        ServiceNames::new("räc").unwrap_err(),
        PrefixError::InvalidCharacter {
            index: 1,
            character: 'ä'
        }
    );
    assert!(ServiceNames::new("rac/test/1234/e2e-run_3.a").is_ok());

    // The longest allowed prefix still gives names iceoryx2 accepts.
    let longest = "p".repeat(MAX_PREFIX_LEN);
    let names = ServiceNames::new(&longest).unwrap();
    let longest_name = Topic::ALL
        .iter()
        .map(|&t| names.event(t).len())
        .max()
        .unwrap();
    assert_eq!(longest_name, MAX_SERVICE_NAME_LEN);
    assert_eq!(
        ServiceNames::new(&format!("{longest}p")).unwrap_err(),
        PrefixError::TooLong {
            len: MAX_PREFIX_LEN + 1
        }
    );
    assert_eq!(
        PrefixError::TooLong { len: 300 }.to_string(),
        format!("service prefix is 300 bytes long, at most {MAX_PREFIX_LEN} are allowed")
    );
}

/// The QoS of every topic is part of the contract: iceoryx2 refuses to open a service with
/// other settings, so both sides must agree.
#[test]
fn qos_is_frozen() {
    let qos = |history_size, subscriber_max_buffer_size, max_publishers, max_subscribers| Qos {
        history_size,
        subscriber_max_buffer_size,
        enable_safe_overflow: true,
        max_publishers,
        max_subscribers,
    };
    assert_eq!(Topic::JointState.qos(), qos(0, 1, 1, 8));
    assert_eq!(Topic::TorqueCommand.qos(), qos(0, 1, 4, 4));
    assert_eq!(Topic::RobotDescription.qos(), qos(1, 1, 1, 8));
    assert_eq!(Topic::Telemetry.qos(), qos(1, 16, 1, 16));
    assert_eq!(Topic::Histograms.qos(), qos(0, 16, 1, 16));
    assert_eq!(Topic::GoalRequest.qos(), qos(0, 64, 8, 2));
    assert_eq!(Topic::GoalStatus.qos(), qos(16, 64, 1, 16));
}

#[test]
fn sparse_histogram_fills_truncates_and_clears() {
    let mut sparse = SparseHistogram::zeroed();
    assert!(sparse.is_empty());
    assert!(
        sparse.push(7, 0),
        "a count of 0 is accepted and stores nothing"
    );
    assert!(sparse.is_empty());
    for i in 0..SPARSE_CAPACITY as u64 {
        assert!(sparse.push(1000 + i, i + 1));
    }
    assert_eq!(sparse.len(), SPARSE_CAPACITY);
    assert!(!sparse.push(99_999, 3));
    assert!(!sparse.push(99_999, u64::MAX));
    assert_eq!(sparse.truncated, u32::MAX, "saturates");
    let n = SPARSE_CAPACITY as u64;
    assert_eq!(sparse.recorded(), n * (n + 1) / 2);
    assert_eq!(sparse.entries().len(), SPARSE_CAPACITY);
    assert_eq!(sparse.entries().last(), Some((1000 + n - 1, n)));

    sparse.clear();
    assert_eq!(
        sparse,
        SparseHistogram::zeroed(),
        "clear leaves no stale entries"
    );

    // A `len` beyond the capacity on the wire is clamped, never read out of bounds.
    sparse.len = u32::MAX;
    assert_eq!(sparse.len(), SPARSE_CAPACITY);
    assert_eq!(sparse.entries().len(), SPARSE_CAPACITY);
    sparse.clear();
    assert_eq!(sparse, SparseHistogram::zeroed());

    let mut one = SparseHistogram::zeroed();
    one.push(52_000, 2);
    assert_eq!(
        format!("{one:?}"),
        "SparseHistogram { len: 1, truncated: 0, entries: {52000: 2} }"
    );
}

#[test]
fn histogram_snapshot_validation() {
    let mut snapshot = HistogramSnapshot::zeroed();
    snapshot.lowest_discernible_ns = 1;
    snapshot.highest_trackable_ns = 10_000_000_000;
    snapshot.significant_figures = 2;
    snapshot.interval_start_ns = 100;
    snapshot.interval_end_ns = 200;
    snapshot.metric_mut(Metric::StateAge).push(5, 1);
    assert_eq!(snapshot.validate(), Ok(()));
    assert_eq!(snapshot.metrics[2].len(), 1, "StateAge is index 2");

    let mut bad = snapshot;
    bad.significant_figures = 6;
    assert!(matches!(bad.validate(), Err(SnapshotError::Config { .. })));
    let mut bad = snapshot;
    bad.lowest_discernible_ns = 0;
    assert!(matches!(bad.validate(), Err(SnapshotError::Config { .. })));
    let mut bad = snapshot;
    bad.highest_trackable_ns = 1;
    assert!(matches!(bad.validate(), Err(SnapshotError::Config { .. })));
    let mut bad = snapshot;
    bad.interval_end_ns = 99;
    assert_eq!(
        bad.validate(),
        Err(SnapshotError::Interval {
            start_ns: 100,
            end_ns: 99
        })
    );
    let mut bad = snapshot;
    bad.metric_mut(Metric::StateToTorque).len = 513;
    assert_eq!(
        bad.validate(),
        Err(SnapshotError::Len {
            metric: Metric::StateToTorque,
            len: 513
        })
    );

    snapshot.clear();
    assert!(snapshot.metrics.iter().all(SparseHistogram::is_empty));
    assert_eq!(snapshot.interval_end_ns, 200, "clear keeps the header");
}
