//! `rac model`: every kinematic and dynamic quantity of a chain at given states, in the
//! base frame, as one JSON object (the interface the project is checked through from
//! outside, against pinocchio).

use model::Chain;
use model::udq;
use model::urdf::{ChainDescription, UrdfError};
use nalgebra::{SMatrix, SVector, Vector3};
use plant::sim::aba::{ArticulatedBodies, Singular};
use protocol::MAX_JOINTS;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Longest `--gravity` accepted [m/s²] (the scenario's `robot.gravity` bound).
pub const GRAVITY_MAX: f64 = 100.0;

/// One input state: joint positions, velocities, accelerations and torques.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StateIn {
    /// Joint positions [rad or m].
    pub q: Vec<f64>,
    /// Joint velocities (zero when absent).
    #[serde(default)]
    pub qd: Option<Vec<f64>>,
    /// Joint accelerations for inverse dynamics (zero when absent).
    #[serde(default)]
    pub qdd: Option<Vec<f64>>,
    /// Joint torques for forward dynamics (zero when absent).
    #[serde(default)]
    pub tau: Option<Vec<f64>>,
}

/// The input file: `{"states": [...]}`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StatesIn {
    /// The states to evaluate.
    pub states: Vec<StateIn>,
}

/// Pose of the tip link in the base frame.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
pub struct PoseOut {
    /// Position [m].
    pub p: [f64; 3],
    /// Orientation as a unit quaternion (w, x, y, z) with w ≥ 0.
    pub quat_wxyz: [f64; 4],
}

/// Everything at one state; matrices are lists of rows.
#[expect(
    non_snake_case,
    reason = "the paper's symbols as the JSON keys (J, H, G)"
)]
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
pub struct StateOut {
    /// Tip pose.
    pub pose: PoseOut,
    /// Screw Jacobian, rows ωx, ωy, ωz, v₀x, v₀y, v₀z.
    pub J_spatial: Vec<Vec<f64>>,
    /// J̇·q̇ of the screw Jacobian [ω̇; v̇₀].
    pub Jdot_qd_spatial: Vec<f64>,
    /// Tip-point Jacobian, rows ω then ṗ of the tip origin.
    pub J_point: Vec<Vec<f64>>,
    /// Tip-point acceleration bias [ω̇; p̈] at q̈ = 0.
    pub Jdot_qd_point: Vec<f64>,
    /// Joint-space inertia matrix.
    pub H: Vec<Vec<f64>>,
    /// Coriolis and centrifugal torques C(q,q̇)·q̇.
    pub C_qd: Vec<f64>,
    /// Gravity torques G(q).
    pub G: Vec<f64>,
    /// Inverse dynamics RNEA(q, q̇, q̈).
    pub tau: Vec<f64>,
    /// Forward dynamics ABA(q, q̇, τ_input).
    pub qdd_aba: Vec<f64>,
}

/// The command's output.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
pub struct ModelOut {
    /// Joint names, base → tip.
    pub joints: Vec<String>,
    /// One entry per input state.
    pub states: Vec<StateOut>,
}

/// Why the `model` command cannot answer.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The URDF does not give the chain.
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    /// The states file cannot be read or parsed.
    #[error("{file}: {reason}")]
    States {
        /// The states file.
        file: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A state has a vector of the wrong length or a non-finite value.
    #[error("{file}: states[{index}].{field}: {reason}")]
    BadState {
        /// The states file.
        file: PathBuf,
        /// Index of the state.
        index: usize,
        /// The field at fault.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The chain's joint count is out of range.
    #[error("{file}: the chain has {dof} joints; the model command handles 1 to {MAX_JOINTS}")]
    Dof {
        /// The URDF file.
        file: PathBuf,
        /// Joints found.
        dof: usize,
    },
    /// A quantity came out NaN or infinite (inputs too large for the chain).
    #[error(
        "{file}: states[{index}]: {quantity} is not finite; the state's values are too large for this chain"
    )]
    NonFiniteOutput {
        /// The states file.
        file: PathBuf,
        /// Index of the state.
        index: usize,
        /// The output field.
        quantity: &'static str,
    },
    /// The `--gravity` vector is not finite or longer than [`GRAVITY_MAX`].
    #[error("--gravity: expected a finite vector of length ≤ {GRAVITY_MAX} m/s², got {0:?}")]
    Gravity([f64; 3]),
    /// Forward dynamics is undefined at a state.
    #[error("states[{index}]: {source}")]
    Singular {
        /// Index of the state.
        index: usize,
        /// Which joint.
        source: Singular,
    },
}

/// Reads a states file.
pub fn read_states(file: &std::path::Path) -> Result<StatesIn, ModelError> {
    let text = model::file::read_text(file).map_err(|e| ModelError::States {
        file: file.to_owned(),
        reason: e.to_string(),
    })?;
    parse_states(&text, file)
}

/// Parses the text of a states file; `file` names it in errors.
pub fn parse_states(text: &str, file: &std::path::Path) -> Result<StatesIn, ModelError> {
    serde_json::from_str(text).map_err(|e| ModelError::States {
        file: file.to_owned(),
        reason: format!(
            "expected {{\"states\":[{{\"q\":[..],\"qd\":[..],\"qdd\":[..],\"tau\":[..]}}]}}: {e}"
        ),
    })
}

/// Evaluates every state on the chain under `gravity` (base frame, m/s²); `file`
/// names the states file in errors.
pub fn evaluate(
    desc: &ChainDescription,
    states: &StatesIn,
    gravity: Vector3<f64>,
    file: &std::path::Path,
) -> Result<ModelOut, ModelError> {
    let out = model::with_dof!(
        desc.dof(),
        evaluate_n(desc, states, gravity, file),
        otherwise Err(ModelError::Dof { file: desc.file.clone(), dof: desc.dof() })
    )?;
    Ok(ModelOut {
        joints: desc.joint_names.clone(),
        states: out,
    })
}

fn evaluate_n<const N: usize>(
    desc: &ChainDescription,
    states: &StatesIn,
    gravity: Vector3<f64>,
    file: &std::path::Path,
) -> Result<Vec<StateOut>, ModelError> {
    let chain: Chain<N> = desc.chain::<N>()?.with_gravity(gravity);
    let aba = ArticulatedBodies::new(&chain);
    states
        .states
        .iter()
        .enumerate()
        .map(|(index, s)| {
            let vector = |field: &'static str, v: Option<&Vec<f64>>| {
                let bad = |reason: String| ModelError::BadState {
                    file: file.to_owned(),
                    index,
                    field,
                    reason,
                };
                match v {
                    None => Ok(SVector::<f64, N>::zeros()),
                    Some(v) if v.len() != N => Err(bad(format!(
                        "expected {N} values (one per joint), got {}",
                        v.len()
                    ))),
                    Some(v) => match v.iter().position(|x| !x.is_finite()) {
                        Some(k) => Err(bad(format!("value {k} is not finite"))),
                        None => Ok(SVector::from_column_slice(v)),
                    },
                }
            };
            let q = vector("q", Some(&s.q))?;
            let qd = vector("qd", s.qd.as_ref())?;
            let qdd = vector("qdd", s.qdd.as_ref())?;
            let tau = vector("tau", s.tau.as_ref())?;
            let qdd_aba = aba
                .forward_dynamics(&q, &qd, &tau)
                .map_err(|source| ModelError::Singular { index, source })?;
            let out = state_out(&chain, &q, &qd, &qdd, &qdd_aba);
            match out.first_non_finite() {
                Some(quantity) => Err(ModelError::NonFiniteOutput {
                    file: file.to_owned(),
                    index,
                    quantity,
                }),
                None => Ok(out),
            }
        })
        .collect()
}

impl StateOut {
    /// The first output field holding a NaN or an infinity, if any.
    #[must_use]
    pub fn first_non_finite(&self) -> Option<&'static str> {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let matrix = |m: &[Vec<f64>]| m.iter().all(|r| finite(r));
        [
            ("pose.p", finite(&self.pose.p)),
            ("pose.quat_wxyz", finite(&self.pose.quat_wxyz)),
            ("J_spatial", matrix(&self.J_spatial)),
            ("Jdot_qd_spatial", finite(&self.Jdot_qd_spatial)),
            ("J_point", matrix(&self.J_point)),
            ("Jdot_qd_point", finite(&self.Jdot_qd_point)),
            ("H", matrix(&self.H)),
            ("C_qd", finite(&self.C_qd)),
            ("G", finite(&self.G)),
            ("tau", finite(&self.tau)),
            ("qdd_aba", finite(&self.qdd_aba)),
        ]
        .into_iter()
        .find_map(|(name, ok)| (!ok).then_some(name))
    }
}

fn state_out<const N: usize>(
    chain: &Chain<N>,
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
    qdd: &SVector<f64, N>,
    qdd_aba: &SVector<f64, N>,
) -> StateOut {
    let kin = chain.kinematics(q);
    let dynamics = chain.dynamics(&kin);
    let bias = dynamics.bias_forces(qd);
    let pose = udq::canonical(&kin.pose());
    let p = kin.position();
    let r = pose.rotation();
    StateOut {
        pose: PoseOut {
            p: [p.x, p.y, p.z],
            quat_wxyz: [r.w, r.i, r.j, r.k],
        },
        J_spatial: rows(&kin.jacobian()),
        Jdot_qd_spatial: kin.jdot_qd(qd).to_vector().as_slice().to_vec(),
        J_point: rows(&kin.point_jacobian()),
        Jdot_qd_point: kin.point_jdot_qd(qd).to_vector().as_slice().to_vec(),
        H: rows(&dynamics.mass_matrix()),
        C_qd: bias.coriolis.as_slice().to_vec(),
        G: bias.gravity.as_slice().to_vec(),
        tau: dynamics.inverse_dynamics(qd, qdd).as_slice().to_vec(),
        qdd_aba: qdd_aba.as_slice().to_vec(),
    }
}

fn rows<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

/// `rac model` options.
#[derive(Debug, Clone, clap::Args)]
pub struct ModelArgs {
    /// URDF file.
    #[arg(long)]
    pub urdf: PathBuf,
    /// Base link (frame of every output).
    #[arg(long)]
    pub base: String,
    /// Tip link.
    #[arg(long)]
    pub tip: String,
    /// JSON file {"states":[{"q":[..],"qd":[..],"qdd":[..],"tau":[..]}]}.
    #[arg(long)]
    pub states: PathBuf,
    /// Gravity in the base frame [m/s²].
    #[arg(long, value_parser = crate::cli::parse_vector3, default_value = "0,0,-9.81", allow_hyphen_values = true)]
    pub gravity: Vector3<f64>,
}

impl rt::HasExitStatus for ModelError {
    fn exit_status(&self) -> rt::ExitStatus {
        rt::ExitStatus::Config
    }
}

/// Evaluates the chain at every state and prints the JSON object.
///
/// # Errors
/// [`ModelError`] naming the file and the element (exit status 2).
pub fn run(args: &ModelArgs) -> Result<(), ModelError> {
    let g = args.gravity;
    if !(g.iter().all(|x| x.is_finite()) && g.norm() <= GRAVITY_MAX) {
        return Err(ModelError::Gravity([g.x, g.y, g.z]));
    }
    let desc = ChainDescription::from_file(&args.urdf, &args.base, &args.tip)?;
    let input = read_states(&args.states)?;
    let out = evaluate(&desc, &input, args.gravity, &args.states)?;
    println!(
        "{}",
        serde_json::to_string(&out)
            .unwrap_or_else(|e| unreachable!("model output serialises: {e}"))
    );
    Ok(())
}
