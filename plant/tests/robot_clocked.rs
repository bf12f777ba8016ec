//! The driver boundary from the hardware side: a mock bridge whose robot sets the rate
//! (100 Hz joint states, like Baxter over ROS, its own 1 kHz joint loop inside), run by the
//! same protocol side ([`Endpoint`]) as the simulator, in this process, with a fake
//! controller on another thread. The handshake says "hardware bridge" with the robot's
//! rates; the plant answers at the robot's rate, leaves its safe state on request, and the
//! watchdog fires when the controller goes silent.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

mod common;

use common::{FakeController, N, drive, gravity, scenario};
use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;
use nalgebra::SVector;
use plant::driver::{Clocking, Driver, DriverFault, DriverInfo, DriverKind, Reading, SafeMode};
use plant::endpoint::{Endpoint, EndpointConfig, Pacing, RunReport, describe};
use plant::sim::SimDriver;
use protocol::controller_to_plant::Mode;
use protocol::plant_to_controller::{FaultFlags, JointState, PlantKind, StatusFlags};
use protocol::service::ServiceNames;
use rt::{monotonic_ns, sleep_until_ns};

/// A "robot" with its own clock: every 10 ms it has a new sample, having run its 1 kHz
/// joint loop (here: the simulator) under the last torque or its own safe mode.
struct MockBridge {
    robot: SimDriver<N>,
    info: DriverInfo<N>,
    next_sample_ns: Option<u64>,
}

const SAMPLE_NS: u64 = 10_000_000;

impl Driver<N> for MockBridge {
    fn info(&self) -> &DriverInfo<N> {
        &self.info
    }
    fn read(&mut self) -> Reading<N> {
        Reading {
            time_ns: monotonic_ns(),
            ..self.robot.read()
        }
    }
    fn write(&mut self, tau: &SVector<f64, N>) -> Result<(), DriverFault> {
        self.robot.write(tau)
    }
    fn enter_safe_mode(&mut self, mode: SafeMode) -> Result<(), DriverFault> {
        self.robot.enter_safe_mode(mode)
    }
    fn leave_safe_mode(&mut self) -> Result<(), DriverFault> {
        self.robot.leave_safe_mode()
    }
    fn applied_torque(&self) -> Option<SVector<f64, N>> {
        self.robot.applied_torque()
    }
    fn wait_sample(&mut self, timeout: Duration) -> Result<bool, DriverFault> {
        let now = monotonic_ns();
        let next = *self.next_sample_ns.get_or_insert(now + SAMPLE_NS);
        if next > now + timeout.as_nanos() as u64 {
            sleep_until_ns(now + timeout.as_nanos() as u64);
            return Ok(false);
        }
        sleep_until_ns(next);
        for _ in 0..10 {
            self.robot.step(0.001)?;
        }
        self.next_sample_ns = Some(next + SAMPLE_NS);
        Ok(true)
    }
}

/// The mock bridge (100 Hz states, 1 kHz robot loop) run by the protocol side in this
/// process until `controller`, on another thread with a fake controller, returns. The
/// watchdog fires after `watchdog_periods` control periods (5 ms) without a command.
fn run_bridge<T: Send + 'static>(
    test: &'static str,
    watchdog_periods: u32,
    controller: impl FnOnce(&mut FakeController) -> T + Send + 'static,
) -> (RunReport, T) {
    let s = scenario();
    let robot = SimDriver::<N>::from_scenario(&s, 1.0, 1.0).unwrap();
    let info = DriverInfo {
        kind: DriverKind::HardwareBridge,
        clocking: Clocking::Robot {
            sensor_rate_hz: 100.0,
            driver_rate_hz: 1000.0,
        },
        safe_modes: vec![SafeMode::Hold],
        ..robot.info().clone()
    };
    let d = describe(&info, 200.0, 7).unwrap();
    assert_eq!(d.plant_kind(), Ok(PlantKind::HardwareBridge));
    assert_eq!((d.sensor_rate_hz, d.physics_rate_hz), (100.0, 1000.0));
    let mut bridge = MockBridge {
        robot,
        info,
        next_sample_ns: None,
    };

    let done = std::sync::Arc::new(AtomicBool::new(false));
    let controller = {
        let done = done.clone();
        std::thread::spawn(move || {
            let mut ctl = FakeController::new(test);
            ctl.description(Duration::from_secs(10));
            let result = controller(&mut ctl);
            done.store(true, Ordering::Relaxed);
            result
        })
    };
    let config = EndpointConfig {
        names: ServiceNames::new(&common::prefix(test)).unwrap(),
        namespace: protocol::ipc::Namespace::open(None).unwrap(),
        pacing: Pacing::RealTime,
        safe_mode: SafeMode::Hold,
        command_timeout_periods: watchdog_periods,
        control_period: s.control_period(),
        sensor_rate_hz: 200.0,
        duration: Some(30.0),
        instance_id: 7,
    };
    let mut endpoint = Endpoint::open(&mut bridge, &config, None).unwrap();
    // Runs until the controller thread is done (or 30 s).
    let report = endpoint.run(&done).unwrap();
    (report, controller.join().unwrap())
}

#[test]
fn a_robot_clocked_bridge_runs_on_the_same_protocol_side() {
    let (report, (seen, silent)) = run_bridge("robot_clocked", 3, |ctl| {
        // 100 answered states (1 s), then silence.
        let seen = drive(ctl, 100, |s| (Mode::Torque, gravity(s), true));
        let silent = ctl.wait_for(Duration::from_secs(5), |s| {
            s.status.contains(StatusFlags::SAFE_STATE)
        });
        (seen, silent)
    });

    assert!(report.states_published >= 100, "{report:?}");
    assert_eq!(
        report.held_states, 0,
        "every state was answered: {report:?}"
    );
    let running: Vec<_> = seen
        .iter()
        .filter(|s| !s.status.contains(StatusFlags::SAFE_STATE))
        .collect();
    assert!(
        running.len() > 50,
        "{} states outside the safe state",
        running.len()
    );
    // The robot's rate: 10 ms between samples, on its own clock.
    let (first, last) = (running[0], running[running.len() - 1]);
    let per_sample = (last.plant_time_ns - first.plant_time_ns) / (last.sequence - first.sequence);
    assert!(
        (5_000_000..=40_000_000).contains(&per_sample),
        "{per_sample} ns per sample"
    );
    assert_eq!(last.status, StatusFlags::EMPTY, "a bridge is not SIMULATED");
    // Silence: 3 control periods = 2 robot samples, then the safe state.
    assert_eq!(
        silent.status,
        StatusFlags::SAFE_STATE | StatusFlags::SAFE_HOLD
    );
    assert_eq!(silent.faults, FaultFlags::COMMAND_TIMEOUT);
}

/// A controller at half the robot's rate: it answers only the states of even sequence, so
/// (and a watchdog of 50 ms, so that one unanswered state is not a lost controller)
/// about every other state in torque mode says `COMMAND_HELD`, exactly those whose period
/// applied no new command (the same `last_command_sequence` as the state before); neither
/// the safe state before the claim nor the one after the silence ever says it.
#[test]
fn a_state_says_when_the_plant_held_the_previous_command() {
    let (report, seen) = run_bridge("robot_clocked_held", 10, |ctl| {
        let mut seen = Vec::new();
        let mut answered = 0;
        while answered < 60 {
            let s = ctl.state();
            if s.sequence % 2 == 0 {
                ctl.send(Mode::Torque, &gravity(&s), s.sequence, true);
                answered += 1;
            }
            seen.push(s);
        }
        seen.push(ctl.wait_for(Duration::from_secs(5), |s| {
            s.status.contains(StatusFlags::SAFE_STATE)
        }));
        seen
    });

    let held = |s: &JointState| s.status.contains(StatusFlags::COMMAND_HELD);
    let first_torque = seen
        .iter()
        .position(|s| !s.status.contains(StatusFlags::SAFE_STATE))
        .expect("the claim was taken");
    assert!(
        !seen[..first_torque].iter().any(held),
        "held before the session's first command"
    );
    let torque: Vec<_> = seen[first_torque..]
        .iter()
        .filter(|s| !s.status.contains(StatusFlags::SAFE_STATE))
        .collect();
    assert!(torque.len() > 40, "{} states in torque mode", torque.len());
    for pair in torque.windows(2) {
        let (before, s) = (pair[0], pair[1]);
        if s.sequence == before.sequence + 1 {
            assert_eq!(
                held(s),
                s.last_command_sequence == before.last_command_sequence,
                "state {} (status {:?}, command {} after {})",
                s.sequence,
                s.status,
                s.last_command_sequence,
                before.last_command_sequence
            );
        }
    }
    let held_count = torque.iter().filter(|s| held(s)).count();
    assert!(
        (torque.len() / 3..=2 * torque.len() / 3).contains(&held_count),
        "{held_count} of {} states held, about half expected",
        torque.len()
    );
    assert!(!held(seen.last().unwrap()), "held in the safe state");
    assert!(
        report.held_states >= torque.iter().filter(|s| held(s)).count() as u64,
        "{report:?}"
    );
}
