//! The wire types over real iceoryx2 0.10 `ipc::Service`s (shared memory), in one process:
//! one node plays the plant, one the controller (or monitor). Every test uses its own
//! prefix `rac/test/<pid>/<test>`, so tests (and parallel runs) never share a service.
//!
//! Besides the round trip itself this file is a worked example of the iceoryx2 calls the
//! daemons need: QoS from `Topic::qos`, event services with the protocol's event ids, a
//! WaitSet with a notification and a deadline, history for the handshake.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use core::fmt::Debug;
use core::time::Duration;

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use iceoryx2::waitset::WaitSetRunResult;
use protocol::controller_to_monitor::{
    ControlLaw, HistogramSnapshot, LatencyStats, Metric, Telemetry, TimingMode,
};
use protocol::controller_to_plant::{CommandFlags, Mode, TorqueCommand};
use protocol::plant_to_controller::{
    FaultFlags, JointState, PlantKind, RobotDescription, StatusFlags,
};
use protocol::service::{ServiceNames, Topic, event_id};

fn names(test: &str) -> ServiceNames {
    ServiceNames::new(&format!("rac/test/{}/{test}", std::process::id())).unwrap()
}

/// Signal handling off: the test harness, not iceoryx2, owns SIGINT/SIGTERM. Log level
/// `Error` unless `IOX2_LOG_LEVEL` says otherwise (hides the "no config file" warning).
fn node(name: &str) -> Node<ipc::Service> {
    set_log_level_from_env_or(LogLevel::Error);
    NodeBuilder::new()
        .name(&NodeName::new(name).unwrap())
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .unwrap()
}

/// Opens or creates the publish-subscribe service of `topic` with the protocol's QoS.
fn pubsub<T: Debug + ZeroCopySend + 'static>(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
    topic: Topic,
) -> PubSubFactory<ipc::Service, T, ()> {
    let qos = topic.qos();
    node.service_builder(&ServiceName::new(&names.data(topic).to_string()).unwrap())
        .publish_subscribe::<T>()
        .history_size(qos.history_size)
        .subscriber_max_buffer_size(qos.subscriber_max_buffer_size)
        .enable_safe_overflow(qos.enable_safe_overflow)
        .max_publishers(qos.max_publishers)
        .max_subscribers(qos.max_subscribers)
        .open_or_create()
        .unwrap()
}

/// Opens or creates the event service of `topic` with the protocol's event ids.
fn event(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
    topic: Topic,
) -> EventFactory<ipc::Service> {
    node.service_builder(&ServiceName::new(&names.event(topic).to_string()).unwrap())
        .event()
        .event_id_max_value(event_id::MAX_VALUE)
        .notifier_created_event(EventId::new(event_id::NOTIFIER_CREATED))
        .notifier_dropped_event(EventId::new(event_id::NOTIFIER_DROPPED))
        .notifier_dead_event(EventId::new(event_id::NOTIFIER_DEAD))
        .open_or_create()
        .unwrap()
}

/// Sends `sample` from a publisher on `sender`'s side and receives it on `receiver`'s
/// side, through zero-copy loan → write → send → receive.
fn round_trip<T: Debug + ZeroCopySend + Copy + PartialEq + 'static>(
    sender: &Node<ipc::Service>,
    receiver: &Node<ipc::Service>,
    names: &ServiceNames,
    topic: Topic,
    sample: T,
) {
    let tx_service = pubsub::<T>(sender, names, topic);
    let rx_service = pubsub::<T>(receiver, names, topic);
    let publisher = tx_service.publisher_builder().create().unwrap();
    let subscriber = rx_service
        .subscriber_builder()
        .buffer_size(topic.qos().subscriber_max_buffer_size)
        .create()
        .unwrap();

    let loaned = publisher.loan_uninit().unwrap();
    let loaned = loaned.write_payload(sample);
    loaned.send().unwrap();

    let received = subscriber.receive().unwrap().expect("one sample");
    assert_eq!(*received, sample, "{topic}: payload changed in transit");
    assert!(subscriber.receive().unwrap().is_none());

    // The service carries the protocol's type name, size and alignment.
    let details = rx_service.static_config().message_type_details();
    // SAFETY: reading the name the derive generated.
    let type_name = unsafe { <T as ZeroCopySend>::type_name() };
    assert_eq!(details.payload.type_name().to_string(), type_name);
    assert_eq!(details.payload.size(), size_of::<T>());
    assert_eq!(details.payload.alignment(), align_of::<T>());
}

fn joint_state(sequence: u64) -> JointState {
    let mut s = JointState::zeroed();
    s.sequence = sequence;
    s.timestamp_ns = 1_000_000 + sequence;
    s.plant_time_ns = 5_000_000 * sequence;
    s.plant_instance = 0xfeed;
    s.last_command_sequence = sequence.saturating_sub(1);
    s.joint_count = 7;
    for j in 0..7 {
        s.q[j] = 0.1 * j as f64;
        s.qd[j] = -0.01 * j as f64;
        s.tau_measured[j] = 1.5 * j as f64;
    }
    s.status = StatusFlags::SIMULATED | StatusFlags::LOCKSTEP | StatusFlags::TORQUE_MEASURED;
    s.faults = FaultFlags::EMPTY;
    s
}

fn description() -> RobotDescription {
    let mut d = RobotDescription::new();
    d.set_joint_names(&["j1", "j2", "j3", "j4", "j5", "j6"])
        .unwrap();
    d.plant_kind = PlantKind::Simulator.into();
    d.instance_id = 0xfeed;
    d.physics_rate_hz = 1000.0;
    d.sensor_rate_hz = 500.0;
    for j in 0..6 {
        d.position_min[j] = -3.0;
        d.position_max[j] = 3.0;
        d.velocity_max[j] = 2.0;
        d.effort_max[j] = 150.0;
    }
    d.validate().unwrap();
    d
}

#[test]
fn every_wire_type_round_trips_between_two_nodes() {
    let names = names("round_trip");
    let plant = node("rac_test_plant");
    let controller = node("rac_test_controller");

    round_trip(
        &plant,
        &controller,
        &names,
        Topic::JointState,
        joint_state(1),
    );

    round_trip(
        &plant,
        &controller,
        &names,
        Topic::RobotDescription,
        description(),
    );

    let mut command = TorqueCommand::zeroed();
    command.sequence = 3;
    command.state_sequence = 1;
    command.timestamp_ns = 1_234_567;
    command.controller_instance = 0xc0de;
    command.joint_count = 7;
    command.tau[..7].copy_from_slice(&[1.0, -2.0, 3.0, -4.0, 5.0, -6.0, 7.0]);
    command.set_mode(Mode::Torque);
    command.flags = CommandFlags::REQUEST_LEAVE_SAFE_STATE;
    round_trip(&controller, &plant, &names, Topic::TorqueCommand, command);

    let monitor = node("rac_test_monitor");
    let stats = |base: u64| LatencyStats {
        count: 1000,
        p50_ns: base,
        p99_ns: 2 * base,
        p999_ns: 3 * base,
        max_ns: 10 * base,
    };
    let mut telemetry = Telemetry::zeroed();
    telemetry.sequence = 9;
    telemetry.timestamp_ns = 99;
    telemetry.controller_instance = 0xc0de;
    telemetry.ticks = 2000;
    telemetry.overruns = 2;
    telemetry.control_rate_hz = 200.0;
    telemetry.position_error_m = 1e-4;
    telemetry.orientation_error_rad = 2e-3;
    telemetry.tip_position_desired_m = [0.4, 0.0, 0.5];
    telemetry.tip_position_actual_m = [0.4001, 0.0, 0.5];
    telemetry.tip_orientation_desired = [0.0, 1.0, 0.0, 0.0];
    telemetry.tip_orientation_actual = [0.0, 0.999_999_5, 0.001, 0.0];
    telemetry.contact_ticks = 40;
    telemetry.contact_force_n = 12.5;
    telemetry.max_contact_force_n = 31.0;
    telemetry.wake_lateness = stats(50_000);
    telemetry.compute_time = stats(20_000);
    telemetry.state_age = stats(100_000);
    telemetry.state_to_torque = stats(120_000);
    telemetry.timing_mode = TimingMode::ControllerClocked.into();
    telemetry.law = ControlLaw::Decoupled.into();
    round_trip(&controller, &monitor, &names, Topic::Telemetry, telemetry);

    let mut snapshot = HistogramSnapshot::zeroed();
    snapshot.sequence = 9;
    snapshot.controller_instance = 0xc0de;
    snapshot.interval_start_ns = 1_000_000_000;
    snapshot.interval_end_ns = 1_100_000_000;
    snapshot.lowest_discernible_ns = 1;
    snapshot.highest_trackable_ns = 10_000_000_000;
    snapshot.significant_figures = 2;
    for (i, metric) in Metric::ALL.into_iter().enumerate() {
        let base = 10_000 * (i as u64 + 1);
        for k in 0..20 {
            assert!(snapshot.metric_mut(metric).push(base + 100 * k, k + 1));
        }
    }
    snapshot.validate().unwrap();
    round_trip(&controller, &monitor, &names, Topic::Histograms, snapshot);
}

/// `Topic::qos` of the joint state: buffer 1 with safe overflow, so a subscriber only ever
/// sees the newest sample and the publisher never blocks.
#[test]
fn subscriber_sees_only_the_latest_joint_state() {
    let names = names("latest_only");
    let plant = node("rac_test_plant");
    let controller = node("rac_test_controller");
    let publisher = pubsub::<JointState>(&plant, &names, Topic::JointState)
        .publisher_builder()
        .create()
        .unwrap();
    let subscriber = pubsub::<JointState>(&controller, &names, Topic::JointState)
        .subscriber_builder()
        .buffer_size(1)
        .create()
        .unwrap();
    for sequence in 1..=5 {
        // `loan()` writes `Default` (= zeroed), then fill in place.
        let mut sample = publisher.loan().unwrap();
        *sample.payload_mut() = joint_state(sequence);
        sample.send().unwrap();
    }
    let newest = subscriber.receive().unwrap().expect("newest sample");
    assert_eq!(newest.sequence, 5);
    assert!(subscriber.receive().unwrap().is_none());
}

/// The handshake: the plant publishes its description once; a controller that subscribes
/// later gets it from the history, but only once the publisher runs `update_connections()`
/// (or sends again). A plant must therefore call `update_connections()` on its description
/// publisher periodically (e.g. every sensor period; it is cheap when nothing changed).
#[test]
fn late_subscriber_gets_the_description_from_history() {
    let names = names("handshake");
    let plant = node("rac_test_plant");
    let controller = node("rac_test_controller");
    let publisher = pubsub::<RobotDescription>(&plant, &names, Topic::RobotDescription)
        .publisher_builder()
        .create()
        .unwrap();
    publisher.send_copy(description()).unwrap();

    let subscriber = pubsub::<RobotDescription>(&controller, &names, Topic::RobotDescription)
        .subscriber_builder()
        .create()
        .unwrap();
    assert!(
        subscriber.receive().unwrap().is_none(),
        "history arrives only after the publisher updates its connections"
    );
    publisher.update_connections().unwrap();
    let received = subscriber
        .receive()
        .unwrap()
        .expect("description from history");
    assert_eq!(*received, description());
    received.validate().unwrap();
}

/// A receiver built against another protocol version cannot open the service: iceoryx2
/// compares type name, size and alignment.
#[test]
fn another_protocol_version_cannot_open_the_service() {
    /// Same size and alignment as `JointState`, older type name.
    #[repr(C)]
    #[derive(Debug, ZeroCopySend)]
    #[type_name("rac::protocol::v0::JointState")]
    struct OldJointState {
        words: [u64; 49],
    }
    assert_eq!(size_of::<OldJointState>(), size_of::<JointState>());

    let names = names("version");
    let plant = node("rac_test_plant");
    let _service = pubsub::<JointState>(&plant, &names, Topic::JointState);

    let controller = node("rac_test_controller");
    let result = controller
        .service_builder(&ServiceName::new(&names.data(Topic::JointState).to_string()).unwrap())
        .publish_subscribe::<OldJointState>()
        .open();
    assert_eq!(
        result.err(),
        Some(PublishSubscribeOpenError::IncompatibleTypes)
    );
}

/// Wake-up: the sender notifies the paired event service after each send; the receiver
/// waits on a WaitSet. `notifier_created_event` tells the receiver a sender appeared.
#[test]
fn waitset_wakes_on_notification_and_reports_missed_deadlines() {
    let names = names("wakeup");
    let plant = node("rac_test_plant");
    let controller = node("rac_test_controller");

    let listener = event(&controller, &names, Topic::JointState)
        .listener_builder()
        .create()
        .unwrap();
    let notifier = event(&plant, &names, Topic::JointState)
        .notifier_builder()
        .default_event_id(EventId::new(event_id::NEW_SAMPLE))
        .create()
        .unwrap();
    notifier.notify().unwrap();

    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .unwrap();
    let guard = waitset
        .attach_deadline(&listener, Duration::from_millis(50))
        .unwrap();

    let mut ids = Vec::new();
    let mut missed = 0;
    let result = waitset
        .wait_and_process_once_with_timeout(
            |id| {
                if id.has_event_from(&guard) {
                    listener
                        .try_wait(|activation| ids.push(activation.id.as_value()))
                        .unwrap();
                } else if id.has_missed_deadline(&guard) {
                    missed += 1;
                }
                CallbackProgression::Continue
            },
            Duration::from_secs(5),
        )
        .unwrap();
    assert_eq!(result, WaitSetRunResult::AllEventsHandled);
    ids.sort_unstable();
    assert_eq!(ids, [event_id::NEW_SAMPLE, event_id::NOTIFIER_CREATED]);
    // (`missed` may already be 1 here if this machine stalled for > 50 ms between attach
    // and wait: the notes report host stalls of that size, so it is not asserted.)
    missed = 0;

    // Nothing more is sent: the deadline of 50 ms passes and the WaitSet says so (the
    // natural moment for a daemon to call `node.try_cleanup_dead_nodes()`).
    let result = waitset
        .wait_and_process_once_with_timeout(
            |id| {
                if id.has_missed_deadline(&guard) {
                    missed += 1;
                }
                CallbackProgression::Continue
            },
            Duration::from_secs(5),
        )
        .unwrap();
    assert_eq!(result, WaitSetRunResult::AllEventsHandled);
    assert_eq!(missed, 1);

    // A sender that leaves in order says goodbye.
    drop(notifier);
    let mut ids = Vec::new();
    listener
        .timed_wait(|a| ids.push(a.id.as_value()), Duration::from_secs(5))
        .unwrap();
    assert_eq!(ids, [event_id::NOTIFIER_DROPPED]);

    // Dead-node cleanup is what a daemon calls after a missed deadline. Do not treat
    // `failed_cleanups > 0` as an error: with other iceoryx2 processes starting and stopping
    // on the machine (parallel test runs), a node that is just shutting down shows as dead
    // and `try_` skips it while its owner or another cleaner holds it (seen here, 5 of 160
    // runs with 16 in parallel).
    let cleanup = controller.try_cleanup_dead_nodes();
    let _ = (cleanup.cleanups, cleanup.failed_cleanups);
}

/// `max_publishers`: while a plant publishes states, a second one cannot; torque
/// commands take up to `Topic::TorqueCommand.qos().max_publishers` publishers (authority is
/// the plant's session, not the slot), and one more is refused.
#[test]
fn publisher_slots_are_bounded_per_topic() {
    use iceoryx2::port::publisher::PublisherCreateError;

    let names = names("exclusive");
    let first = node("rac_test_plant");
    let second = node("rac_test_plant");
    let _states = pubsub::<JointState>(&first, &names, Topic::JointState)
        .publisher_builder()
        .create()
        .unwrap();
    let result = pubsub::<JointState>(&second, &names, Topic::JointState)
        .publisher_builder()
        .create();
    assert_eq!(
        result.err(),
        Some(PublisherCreateError::ExceedsMaxSupportedPublishers)
    );

    let slots = Topic::TorqueCommand.qos().max_publishers;
    let nodes: Vec<_> = (0..=slots).map(|_| node("rac_test_controller")).collect();
    let mut results: Vec<_> = nodes
        .iter()
        .map(|n| {
            pubsub::<TorqueCommand>(n, &names, Topic::TorqueCommand)
                .publisher_builder()
                .create()
        })
        .collect();
    let last = results.pop().unwrap();
    assert!(results.iter().all(Result::is_ok));
    assert_eq!(
        last.err(),
        Some(PublisherCreateError::ExceedsMaxSupportedPublishers)
    );
}
