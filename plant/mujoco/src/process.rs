//! `rac-mujoco-plant`: from its flags to its exit status.
//!
//! - serving (the flags of `rac-plant`, `plant::process::PlantArgs`): the scenario, its
//!   `[plant]` and `[mujoco]`, the [`Robot`] and its [`MujocoDriver`], then
//!   `plant::process::serve`, the protocol side every plant shares (real time, lockstep,
//!   watchdog, safe states, record); after the run, what the stops and the scene saw;
//! - `check`: MuJoCo against the project's model at random states ([`crate::check`]).

use crate::check::{Agreement, compare};
use crate::driver::{ContactAt, Events, MujocoDriver};
use crate::robot::{Robot, RobotError};
use clap::Args;
use model::Chain;
use plant::process::{PlantArgs, ProcessError};
use rt::{ExitStatus, HasExitStatus};
use scenario::Scenario;
use scenario::check::{Origin, Range};
use scenario::mujoco::MujocoConfig;
use std::path::PathBuf;

/// `rac-mujoco-plant check`'s flags.
#[derive(Args, Debug, Clone)]
pub struct CheckArgs {
    /// Scenario file (TOML): the robot, its chain and `[mujoco]`.
    #[arg(long)]
    pub scenario: PathBuf,
    /// Random joint states to compare at.
    #[arg(long, default_value_t = 1000)]
    pub states: usize,
    /// Joint speeds are uniform in ±this [rad/s or m/s].
    #[arg(long, default_value_t = 2.0)]
    pub speed: f64,
    /// Seed of the states.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// Why `rac-mujoco-plant` did not end cleanly, each with its exit status.
#[derive(Debug, thiserror::Error)]
pub enum MujocoError {
    /// The robot cannot be made a MuJoCo model (2).
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// A flag, the scenario, a chain the plant cannot run, the shared plant process (its
    /// own statuses).
    #[error(transparent)]
    Process(#[from] ProcessError),
    /// A record that cannot be read (2).
    #[error("--from: {0}")]
    Record(#[from] record::RecordError),
    /// Rendering failed (1).
    #[error("{what}: {message}")]
    Render {
        /// What failed.
        what: String,
        /// Why.
        message: String,
    },
}

plant::from_process_errors!(MujocoError: Invalid, ConfigError);

impl HasExitStatus for MujocoError {
    fn exit_status(&self) -> ExitStatus {
        match self {
            Self::Robot(_) | Self::Record(_) => ExitStatus::Config,
            Self::Process(e) => e.exit_status(),
            Self::Render { .. } => ExitStatus::Runtime,
        }
    }
}

/// `check --states`: at least one, at most a million.
pub const STATES: Range = Range::closed(1.0, 1e6, "");
/// `check --speed` [rad/s or m/s].
pub const SPEED: Range = Range::closed(0.0, 100.0, "rad/s or m/s");

/// The scenario, its plant sections and its MuJoCo robot.
pub(crate) struct Loaded {
    pub(crate) scenario: Scenario,
    pub(crate) config: MujocoConfig,
    pub(crate) robot: Robot,
}

pub(crate) fn load(file: &std::path::Path) -> Result<Loaded, MujocoError> {
    let scenario = Scenario::load(file)?;
    MujocoConfig::refuse_mismatch(&scenario)?;
    let config = MujocoConfig::resolve(&scenario)?;
    let robot = Robot::build(&scenario, &config)?;
    Ok(Loaded {
        scenario,
        config,
        robot,
    })
}

/// Serves the scenario's robot in MuJoCo to the end of the run: `Ok` for a clean stop.
///
/// # Errors
/// [`MujocoError`], whose exit status the process exits with.
pub fn run(args: &PlantArgs) -> Result<(), MujocoError> {
    rt::init_logging(args.process.log_format);
    let loaded = load(&args.scenario)?;
    let joints = loaded.scenario.chain.dof();
    model::with_dof!(joints, serve_n(args, loaded), otherwise {
        Err(ProcessError::unsupported_joints(&args.scenario, joints).into())
    })
}

fn serve_n<const N: usize>(args: &PlantArgs, loaded: Loaded) -> Result<(), MujocoError> {
    let Loaded {
        scenario,
        config,
        robot,
    } = loaded;
    let chain: Chain<N> = scenario.chain()?;
    let extra = format!(
        "MuJoCo {} {:?} at {} s, limits {}, contact {} ({} arm geoms, {} boxes), damping {}, frictionloss {}, armature {}, welded {} joints, {} mesh geoms removed, from {}",
        mujoco_rs::mujoco_version(),
        config.integrator,
        config.timestep,
        config.limits,
        config.contact,
        robot.arm_geoms,
        config.boxes.len(),
        config.damping,
        config.frictionloss,
        config.armature,
        robot.welded.len(),
        robot.meshes_removed,
        robot.file.display(),
    );
    let mut driver = MujocoDriver::<N>::new(
        robot,
        &scenario,
        chain,
        args.hold_stiffness,
        args.damping_ratio,
    );
    if plant::process::serve(args, &scenario, &mut driver, &extra)?.is_some() {
        log_events(&driver, driver.events());
    }
    Ok(())
}

/// After the run: each joint that reached a stop (which, when first, how often), and
/// the contact with the scene.
fn log_events<const N: usize>(driver: &MujocoDriver<N>, events: &Events<N>) {
    let names = &plant::driver::Driver::info(driver).joint_names;
    let mut any = false;
    let what = if events.stops_on {
        "joint stop reached"
    } else {
        "joint beyond its range (stops off)"
    };
    for (i, hits) in events.stops.iter().enumerate() {
        if let Some(first) = hits.first_ns {
            any = true;
            tracing::warn!(
                joint = %names[i],
                index = i,
                first_at_s = first as f64 * 1e-9,
                limit = if hits.first_upper { "upper" } else { "lower" },
                entries = hits.entries,
                max_excursion_rad = hits.max_excursion,
                "{what}"
            );
        }
    }
    if !any {
        tracing::info!(
            stops_on = events.stops_on,
            "every joint stayed within its range"
        );
    }
    let c = &events.contact;
    if let (Some(first), Some(strongest)) = (c.first, c.strongest) {
        let names = plant::driver::Driver::contact_names(driver);
        let pair = |a: &ContactAt| {
            let name = |g: usize| names.get(g).map_or("?", String::as_str);
            format!("{} – {}", name(a.arm), name(a.other))
        };
        tracing::warn!(
            first_at_s = first.t_ns as f64 * 1e-9,
            first_pair = %pair(&first),
            strongest_at_s = strongest.t_ns as f64 * 1e-9,
            strongest_n = strongest.force,
            strongest_pair = %pair(&strongest),
            steps_in_contact = c.steps_in_contact,
            max_contacts = c.max_contacts,
            "contact with the scene"
        );
    }
}

/// Compares MuJoCo with the project's model; prints the result.
///
/// # Errors
/// [`MujocoError`] for a bad flag or scenario.
pub fn check(args: &CheckArgs) -> Result<Agreement, MujocoError> {
    Origin::flag("--states").check(args.states as f64, STATES)?;
    Origin::flag("--speed").check(args.speed, SPEED)?;
    let loaded = load(&args.scenario)?;
    let joints = loaded.scenario.chain.dof();
    let a = model::with_dof!(joints, check_n(&loaded, args), otherwise {
        Err(ProcessError::unsupported_joints(&args.scenario, joints).into())
    })?;
    println!(
        "{}: MuJoCo {} against the model at {} states (|q̇| ≤ {}), chain {} → {}, {} joints welded:",
        args.scenario.display(),
        mujoco_rs::mujoco_version(),
        a.states,
        args.speed,
        loaded.scenario.chain.base,
        loaded.scenario.chain.tip,
        loaded.robot.welded.len(),
    );
    println!(
        "  mass matrix  max |ΔM|    = {:.3e}  (largest |M| entry {:.3e})",
        a.mass_matrix, a.mass_matrix_scale
    );
    println!(
        "  bias forces  max |Δbias| = {:.3e}  (largest |C·q̇+G| {:.3e})",
        a.bias, a.bias_scale
    );
    println!("  tip position max |Δp|    = {:.3e} m", a.tip_position);
    println!("  tip rotation max angle   = {:.3e} rad", a.tip_rotation);
    Ok(a)
}

fn check_n<const N: usize>(loaded: &Loaded, args: &CheckArgs) -> Result<Agreement, MujocoError> {
    let chain: Chain<N> = loaded.scenario.chain()?;
    Ok(compare(
        &loaded.robot,
        &chain,
        args.states,
        args.speed,
        args.seed,
    ))
}
