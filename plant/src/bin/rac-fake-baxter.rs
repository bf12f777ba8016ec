//! `rac-fake-baxter`: a fake Baxter on ROS 1 for tests and rehearsals of the bridge
//! ([`FakeBaxter`]: the scenario's simulated arm behind Baxter's topics). Publishes
//! `/robot/joint_states` at 100 Hz with all of Baxter's joint names, consumes
//! `/robot/limb/<side>/joint_command` and `…/suppress_gravity_compensation` like the
//! firmware. Logs every mode change (`mode=1` position, `mode=3` torque).
//!
//! Exit statuses: 0 clean stop (signal or `--duration`), 1 ROS or simulation failure,
//! 2 configuration error.

use clap::Parser;
use controller::rt::{monotonic_ns, sleep_until_ns};
use controller::scenario::{LoadedScenario, Scenario};
use plant::baxter::fake::{FakeBaxter, FakeEvent, FakeSettings};
use plant::ros::msg::{Empty, JointCommand, JointState};
use plant::ros::{NodeOptions, RosNode};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{SystemTime, UNIX_EPOCH};

#[derive(Parser, Debug)]
#[command(
    version,
    allow_negative_numbers = true,
    about = "A fake Baxter on ROS 1: the scenario's simulated arm behind /robot/joint_states and /robot/limb/<side>/joint_command"
)]
struct Cli {
    /// Scenario file: the simulated arm (its chain names the limb's joints) and q₀.
    #[arg(long)]
    scenario: PathBuf,
    /// The limb the arm is (topics /robot/limb/<side>/…).
    #[arg(long, default_value = "right")]
    side: String,
    /// Leave this joint out of the joint states (repeat for more): a robot that lacks it.
    #[arg(long)]
    omit: Vec<String>,
    /// Apply --omit only from this simulated time on [s]: a robot that loses joints mid-run.
    #[arg(long, default_value_t = 0.0)]
    omit_after: f64,
    /// Joint states rate [Hz].
    #[arg(long, default_value_t = 100.0)]
    rate_hz: f64,
    /// No joint command for this long [s]: leave torque mode and hold position.
    #[arg(long, default_value_t = 0.2)]
    command_timeout: f64,
    /// Each suppress_gravity_compensation message suppresses it for this long [s].
    #[arg(long, default_value_t = 0.2)]
    suppress_timeout: f64,
    /// Start this far from the scenario's q₀ [rad], every arm joint.
    #[arg(long, default_value_t = 0.0)]
    start_offset: f64,
    /// Give the arm the URDF's joint damping and friction, as a real Baxter has (the paper
    /// scenario's plant is lossless).
    #[arg(long)]
    joint_losses: bool,
    /// The ROS master (default: ROS_MASTER_URI).
    #[arg(long)]
    master_uri: Option<String>,
    /// The ROS node name.
    #[arg(long, default_value = "/fake_baxter")]
    node_name: String,
    /// Stop after this long [s]; default: run until SIGINT/SIGTERM.
    #[arg(long)]
    duration: Option<f64>,
}

/// Joints of one Baxter arm.
const ARM_JOINTS: usize = 7;

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    controller::rt::init_logging(controller::rt::LogFormat::Human);
    let scenario = match Scenario::load(&cli.scenario) {
        Ok(s) => s,
        Err(e) => {
            tracing::error!("configuration error: {e}");
            return ExitCode::from(2);
        }
    };
    if !(cli.rate_hz.is_finite() && cli.rate_hz > 0.0) {
        tracing::error!(
            "configuration error: --rate-hz: expected > 0, got {}",
            cli.rate_hz
        );
        return ExitCode::from(2);
    }
    if !(cli.omit_after.is_finite() && cli.omit_after >= 0.0) {
        tracing::error!(
            "configuration error: --omit-after: expected seconds >= 0, got {}",
            cli.omit_after
        );
        return ExitCode::from(2);
    }
    let dof = scenario.chain.dof();
    let result = if dof == ARM_JOINTS {
        run::<ARM_JOINTS>(&cli, &scenario)
    } else {
        Err((
            2,
            format!(
                "{}: the chain has {dof} joints; a Baxter arm has {ARM_JOINTS}",
                cli.scenario.display()
            ),
        ))
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err((status, m)) => {
            tracing::error!("{m}");
            ExitCode::from(status)
        }
    }
}

fn run<const N: usize>(cli: &Cli, scenario: &LoadedScenario) -> Result<(), (u8, String)> {
    let settings = FakeSettings {
        omit: cli.omit.clone(),
        omit_after: cli.omit_after,
        command_timeout: cli.command_timeout,
        suppress_timeout: cli.suppress_timeout,
        start_offset: cli.start_offset,
        joint_losses: cli.joint_losses,
        ..FakeSettings::default()
    };
    let fake = Arc::new(Mutex::new(
        FakeBaxter::<N>::new(scenario, settings).map_err(|e| (2, e.to_string()))?,
    ));
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .map_err(|e| (1, format!("signal handler: {e}")))?;
    }
    let ros = |e: plant::ros::RosError| (1, e.to_string());
    let node = RosNode::new(
        NodeOptions::from_env(&cli.node_name, cli.master_uri.as_deref()).map_err(ros)?,
    )
    .map_err(ros)?;
    let states = node
        .advertise::<JointState>("/robot/joint_states")
        .map_err(ros)?;
    let limb = format!("/robot/limb/{}", cli.side);
    let _commands = {
        let fake = Arc::clone(&fake);
        let mut msg = JointCommand::default();
        node.subscribe::<JointCommand>(&format!("{limb}/joint_command"), move |bytes| {
            if let Err(e) = msg.decode_into(bytes) {
                tracing::warn!("undecodable joint command: {e}");
                return;
            }
            let mut f = lock(&fake);
            let now = f.time();
            match f.on_command(&msg, now) {
                Some(FakeEvent::Mode(mode, why)) => {
                    tracing::info!(mode, why, q = ?f.q().as_slice(), "mode changed");
                }
                Some(FakeEvent::Ignored(why)) => tracing::warn!("joint command ignored: {why}"),
                _ => {}
            }
        })
        .map_err(ros)?
    };
    let _suppress = {
        let fake = Arc::clone(&fake);
        node.subscribe::<Empty>(
            &format!("{limb}/suppress_gravity_compensation"),
            move |_| {
                let mut f = lock(&fake);
                let now = f.time();
                f.on_suppress(now);
            },
        )
        .map_err(ros)?
    };
    tracing::info!(
        node = node.name(),
        joints = ?scenario.chain.joint_names,
        omitted = ?cli.omit,
        omit_after_s = cli.omit_after,
        "fake Baxter up: enabled, holding in position mode"
    );

    // The firmware's loop: physics at the scenario's rate, joint states every
    // 1/rate_hz, absolute deadlines; a late wake-up skips the missed steps.
    let h = 1.0 / scenario.scenario.plant.physics_rate_hz;
    let h_ns = (h * 1e9).round() as u64;
    let sensor_ns = (1e9 / cli.rate_hz).round() as u64;
    let end_ns = cli.duration.map(|d| (d * 1e9) as u64);
    let start = monotonic_ns();
    let (mut deadline, mut next_state) = (start, start);
    let mut msg = JointState::default();
    let mut events = Vec::new();
    while !stop.load(Ordering::Relaxed) && end_ns.is_none_or(|e| monotonic_ns() - start < e) {
        sleep_until_ns(deadline);
        let now = monotonic_ns();
        if now - deadline >= h_ns {
            deadline += (now - deadline) / h_ns * h_ns;
        }
        deadline += h_ns;
        let publish = now >= next_state;
        {
            let mut f = lock(&fake);
            f.step(h, &mut events)
                .map_err(|e| (1, format!("simulation: {e}")))?;
            if publish {
                let wall = SystemTime::now()
                    .duration_since(UNIX_EPOCH)
                    .unwrap_or_default();
                f.joint_state((wall.as_secs() as u32, wall.subsec_nanos()), &mut msg);
            }
            for e in events.drain(..) {
                match e {
                    FakeEvent::Mode(mode, why) => {
                        tracing::info!(mode, why, q = ?f.q().as_slice(), "mode changed");
                    }
                    FakeEvent::Suppressed(on) => {
                        tracing::info!(suppressed = on, "gravity compensation suppression");
                    }
                    FakeEvent::Ignored(why) => tracing::warn!("{why}"),
                }
            }
        }
        if publish {
            states.publish(&msg);
            while next_state <= now {
                next_state += sensor_ns;
            }
        }
    }
    let f = lock(&fake);
    tracing::info!(
        commands = f.commands(),
        mode = f.mode().number(),
        sim_time_s = f.time(),
        "fake Baxter stopped"
    );
    Ok(())
}
