//! `rac-fake-baxter`: the fake Baxter ([`FakeBaxter`]) behind Baxter's ROS topics, for
//! tests and rehearsals without the robot. From its flags to its exit status.

use crate::fake::{FakeBaxter, FakeEvent, FakeSettings};
use crate::msg::JointCommand;
use clap::Args;
use plant::sim::integrator::SimError;
use ros1::msg::{Empty, JointState};
use ros1::{NodeOptions, RosError, RosNode};
use rt::clock::sleep_until_ns_or_stop;
use rt::{ExitStatus, HasExitStatus, monotonic_ns};
use scenario::check::{Invalid, Origin, Range};
use scenario::{ConfigError, Scenario};
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{SystemTime, UNIX_EPOCH};

/// `rac-fake-baxter`'s flags.
#[derive(Args, Debug, Clone)]
pub struct FakeArgs {
    /// Scenario file: the simulated arm (its chain names the limb's joints) and q₀.
    #[arg(long)]
    pub scenario: PathBuf,
    /// The limb the arm is (topics `/robot/limb/<side>/…`).
    #[arg(long, default_value = "right")]
    pub side: String,
    /// Leave this joint out of the joint states (repeat for more): a robot that lacks it.
    #[arg(long)]
    pub omit: Vec<String>,
    /// Apply --omit only from this simulated time on [s]: a robot that loses joints mid-run.
    #[arg(long, default_value_t = 0.0)]
    pub omit_after: f64,
    /// Joint states rate [Hz].
    #[arg(long, default_value_t = 100.0)]
    pub rate_hz: f64,
    /// No joint command for this long [s]: leave torque mode and hold position.
    #[arg(long, default_value_t = 0.2)]
    pub command_timeout: f64,
    /// Each suppress_gravity_compensation message suppresses it for this long [s].
    #[arg(long, default_value_t = 0.2)]
    pub suppress_timeout: f64,
    /// Start this far from the scenario's q₀ [rad], every arm joint.
    #[arg(long, default_value_t = 0.0)]
    pub start_offset: f64,
    /// Give the arm the URDF's joint damping and friction, as a real Baxter has (the paper
    /// scenario's plant is lossless).
    #[arg(long)]
    pub joint_losses: bool,
    /// The ROS master (default: ROS_MASTER_URI).
    #[arg(long)]
    pub master_uri: Option<String>,
    /// The ROS node name.
    #[arg(long, default_value = "/fake_baxter")]
    pub node_name: String,
    /// Stop after this long [s]; default: run until SIGINT/SIGTERM.
    #[arg(long)]
    pub duration: Option<f64>,
}

/// Joints of one Baxter arm.
const ARM_JOINTS: usize = 7;

/// `--rate-hz` [Hz].
pub const RATE: Range = Range::above(0.0, 10_000.0, "Hz");
/// `--omit-after` [s].
pub const OMIT_AFTER: Range = Range::closed(0.0, 1e7, "s");
/// `--command-timeout` and `--suppress-timeout` [s].
pub const TIMEOUT: Range = Range::above(0.0, 3600.0, "s");

/// Why the fake did not end cleanly, each with its exit status.
#[derive(Debug, thiserror::Error)]
pub enum FakeError {
    /// A flag (2).
    #[error(transparent)]
    Setting(#[from] Invalid),
    /// The scenario (2).
    #[error(transparent)]
    Scenario(#[from] ConfigError),
    /// A chain that is not one Baxter arm (2).
    #[error("{file}: the chain has {joints} joints; a Baxter arm has {ARM_JOINTS}")]
    Joints {
        /// The scenario.
        file: PathBuf,
        /// Its chain's joints.
        joints: usize,
    },
    /// ROS failed (1).
    #[error(transparent)]
    Ros(#[from] RosError),
    /// SIGINT/SIGTERM cannot be handled (1).
    #[error("cannot handle SIGINT/SIGTERM: {0}")]
    Signals(std::io::Error),
    /// The simulation diverged (1).
    #[error("simulation: {0}")]
    Simulation(#[from] SimError),
}

impl HasExitStatus for FakeError {
    fn exit_status(&self) -> ExitStatus {
        match self {
            Self::Setting(_) | Self::Scenario(_) | Self::Joints { .. } => ExitStatus::Config,
            Self::Ros(RosError::NoMaster { .. }) => ExitStatus::PeerLost,
            // A signal while registering (the node's first call is handled where it starts).
            Self::Ros(RosError::Stopped { .. }) => ExitStatus::Clean,
            Self::Ros(_) | Self::Signals(_) | Self::Simulation(_) => ExitStatus::Runtime,
        }
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Runs the fake Baxter until SIGINT/SIGTERM or `--duration`.
///
/// # Errors
/// [`FakeError`], whose exit status the process exits with.
pub fn run(cli: &FakeArgs) -> Result<(), FakeError> {
    rt::init_logging(rt::LogFormat::Human);
    let scenario = Scenario::load(&cli.scenario)?;
    Origin::flag("--rate-hz").check(cli.rate_hz, RATE)?;
    Origin::flag("--omit-after").check(cli.omit_after, OMIT_AFTER)?;
    Origin::flag("--command-timeout").check(cli.command_timeout, TIMEOUT)?;
    Origin::flag("--suppress-timeout").check(cli.suppress_timeout, TIMEOUT)?;
    let joints = scenario.chain.dof();
    if joints != ARM_JOINTS {
        return Err(FakeError::Joints {
            file: cli.scenario.clone(),
            joints,
        });
    }
    run_arm::<ARM_JOINTS>(cli, &scenario)
}

fn run_arm<const N: usize>(cli: &FakeArgs, scenario: &Scenario) -> Result<(), FakeError> {
    let settings = FakeSettings {
        omit: cli.omit.clone(),
        omit_after: cli.omit_after,
        command_timeout: cli.command_timeout,
        suppress_timeout: cli.suppress_timeout,
        start_offset: cli.start_offset,
        joint_losses: cli.joint_losses,
        ..FakeSettings::default()
    };
    let fake = Arc::new(Mutex::new(FakeBaxter::<N>::new(scenario, settings)?));
    let stop = rt::signal::stop_flag().map_err(FakeError::Signals)?;
    let node = match RosNode::start(
        NodeOptions::from_env(&cli.node_name, cli.master_uri.as_deref())?,
        Arc::clone(&stop),
    ) {
        Ok(node) => node,
        Err(RosError::Stopped { what }) => {
            tracing::info!("stopped by a signal while waiting for {what}");
            return Ok(());
        }
        Err(e) => return Err(e.into()),
    };
    let states = node.advertise::<JointState>("/robot/joint_states")?;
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
        })?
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
        )?
    };
    tracing::info!(
        node = node.name(),
        joints = ?scenario.chain.joint_names,
        omitted = ?cli.omit,
        omit_after_s = cli.omit_after,
        "fake Baxter up: enabled, holding in position mode"
    );

    firmware_loop(
        cli,
        &fake,
        &states,
        1.0 / scenario.plant.physics_rate_hz,
        &stop,
    )?;
    let f = lock(&fake);
    tracing::info!(
        commands = f.commands(),
        mode = f.mode().number(),
        sim_time_s = f.time(),
        "fake Baxter stopped"
    );
    Ok(())
}

/// The firmware's loop: physics every `h` [s], joint states every 1/`--rate-hz`, on
/// absolute deadlines; a late wake-up skips the missed steps.
fn firmware_loop<const N: usize>(
    cli: &FakeArgs,
    fake: &Mutex<FakeBaxter<N>>,
    states: &ros1::Publisher<JointState>,
    h: f64,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<(), FakeError> {
    // The firmware's loop: physics at the scenario's rate, joint states every
    // 1/rate_hz, absolute deadlines; a late wake-up skips the missed steps.
    let h_ns = (h * 1e9).round() as u64;
    let sensor_ns = (1e9 / cli.rate_hz).round() as u64;
    let end_ns = cli.duration.map(|d| (d * 1e9) as u64);
    let start = monotonic_ns();
    let (mut deadline, mut next_state) = (start, start);
    let mut msg = JointState::default();
    let mut events = Vec::new();
    while !stop.load(Ordering::Relaxed) && end_ns.is_none_or(|e| monotonic_ns() - start < e) {
        if !sleep_until_ns_or_stop(deadline, stop) {
            break;
        }
        let now = monotonic_ns();
        if now - deadline >= h_ns {
            deadline += (now - deadline) / h_ns * h_ns;
        }
        deadline += h_ns;
        let publish = now >= next_state;
        {
            let mut f = lock(fake);
            f.step(h, &mut events)?;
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
    Ok(())
}
