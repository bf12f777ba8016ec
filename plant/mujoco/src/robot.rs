//! The scenario's robot as a MuJoCo model: the same rigid bodies as the controller's
//! `model::Chain`, plus what `[mujoco]` switches on.
//!
//! Built through MuJoCo's model editor (`MjSpec`) from the scenario's URDF (MuJoCo's
//! URDF import: a body per link, `fusestatic` off so that every link keeps its frame, the
//! root link fixed to the world) or from `mujoco.mjcf`:
//! - URDF only: every mesh geom and mesh asset is deleted (the project ships no meshes,
//!   and MuJoCo reads no COLLADA); the primitive collision geoms (cylinders, boxes,
//!   spheres) stay, for contact with the scene, and collide with the scene only, not with
//!   each other. URDF inertials are explicit, so geoms never add mass.
//! - **Welding**: every joint that is not on the scenario's base → tip chain is deleted,
//!   which makes its child body a rigid part of its parent at the joint's zero, exactly as
//!   `model::urdf` holds off-chain joints at zero and merges what they carry (a URDF
//!   `<mimic>`'s equality on a deleted joint goes with it). MuJoCo's joints are then the
//!   chain's, in chain order.
//! - Gravity is the scenario's (given in the base frame, turned into the world frame by
//!   the base body's pose, which the welding fixes).
//! - Options: integrator, time step, joint range limits and contact (MuJoCo's disable
//!   flags), and the model's joint damping, friction loss and armature (zeroed when off).
//! - With contact on, the scene must be clear of the arm at the scenario's initial state:
//!   a scene geom that touches or overlaps an arm geom there (a contact after
//!   `mj_forward` at `initial.q`) is refused ([`RobotError::Overlap`]), naming both, since
//!   MuJoCo would push the two apart with whatever force it takes at the first step.

use model::JointKind;
use mujoco_rs::prelude::*;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use scenario::Scenario;
use scenario::mujoco::{Integrator, MujocoConfig};
use std::path::PathBuf;

/// Contact bit of the arm's geoms (`contype`); the scene's boxes have it as `conaffinity`.
const ARM_CONTACT_BIT: i32 = 1 << 1;

/// Why the scenario's robot cannot be made into a MuJoCo model.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// MuJoCo cannot parse the file (its message, which MuJoCo-rs cuts at 100 characters).
    #[error("{file}: MuJoCo cannot read it: {message}")]
    Parse {
        /// The URDF or MJCF.
        file: PathBuf,
        /// MuJoCo's message.
        message: String,
    },
    /// MuJoCo cannot compile the edited model.
    #[error("{file}: MuJoCo cannot compile it: {message}")]
    Compile {
        /// The URDF or MJCF.
        file: PathBuf,
        /// MuJoCo's message.
        message: String,
    },
    /// A joint of the scenario's chain is not in the MuJoCo model.
    #[error("{file}: no joint '{joint}' (of the chain {base} → {tip}) in the MuJoCo model")]
    MissingJoint {
        /// The URDF or MJCF.
        file: PathBuf,
        /// The joint.
        joint: String,
        /// The scenario's base link.
        base: String,
        /// The scenario's tip link.
        tip: String,
    },
    /// A link of the scenario (base or tip) is not a body of the MuJoCo model.
    #[error("{file}: no body '{body}' (the scenario's robot.{role}) in the MuJoCo model")]
    MissingBody {
        /// The URDF or MJCF.
        file: PathBuf,
        /// The link.
        body: String,
        /// `base` or `tip`.
        role: &'static str,
    },
    /// A chain joint is of another kind in MuJoCo than in the chain.
    #[error("{file}: joint '{joint}' is {found} in the MuJoCo model, the chain needs {expected}")]
    JointKind {
        /// The URDF or MJCF.
        file: PathBuf,
        /// The joint.
        joint: String,
        /// MuJoCo's kind.
        found: String,
        /// The chain's.
        expected: &'static str,
    },
    /// With contact on, a scene geom touches or overlaps the arm at the initial state.
    #[error(
        "{scenario}: {scene} overlaps the arm's body '{body}' at the initial state (initial.q) by {depth:.4} m{more}: MuJoCo would push them apart at the first step with whatever force it takes; move the box or the initial pose, or set mujoco.contact = false"
    )]
    Overlap {
        /// The scenario file.
        scenario: PathBuf,
        /// The scene's geom: `mujoco.box 'name'`, or `the scene's geom 'name' (geom g)`.
        scene: String,
        /// The arm's body (the URDF link) it overlaps.
        body: String,
        /// Penetration depth [m] (0: just touching).
        depth: f64,
        /// `", and N more pairs touch"` when there are more, else empty.
        more: String,
    },
    /// The MuJoCo model has joints, or degrees of freedom, besides the chain's after welding.
    #[error(
        "{file}: after welding, the MuJoCo model has {nq} positions and {nv} velocities; the chain has {chain} joints"
    )]
    Extra {
        /// The URDF or MJCF.
        file: PathBuf,
        /// `nq`.
        nq: usize,
        /// `nv`.
        nv: usize,
        /// The chain's joints.
        chain: usize,
    },
}

/// Where the chain's joint i is in MuJoCo's arrays.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct JointIndex {
    /// Joint id.
    pub joint: usize,
    /// Index in `qpos`.
    pub qpos: usize,
    /// Index in `qvel`, `qfrc_*` and the rows of M.
    pub dof: usize,
}

/// The scenario's robot in MuJoCo.
#[derive(Clone, Debug)]
pub struct Robot {
    /// The compiled model, with `[mujoco]`'s options applied.
    pub model: MjModel,
    /// The file it was built from.
    pub file: PathBuf,
    /// Per chain joint (base → tip), where it is in MuJoCo.
    pub joints: Vec<JointIndex>,
    /// The body of the scenario's base link.
    pub base_body: usize,
    /// The body of the scenario's tip link.
    pub tip_body: usize,
    /// The joints deleted (welded at zero).
    pub welded: Vec<String>,
    /// Mesh geoms deleted.
    pub meshes_removed: usize,
    /// The arm's geoms left (primitive shapes; contact with the scene).
    pub arm_geoms: usize,
}

impl Robot {
    /// The robot of `scenario` with the options of `config`.
    ///
    /// # Errors
    /// [`RobotError`] naming the file and what is wrong.
    pub fn build(scenario: &Scenario, config: &MujocoConfig) -> Result<Self, RobotError> {
        let (file, urdf) = match &config.mjcf {
            Some(f) => (f.clone(), false),
            None => (scenario.chain.file.clone(), true),
        };
        let mut spec = MjSpec::from_xml(&file).map_err(|e| RobotError::Parse {
            file: file.clone(),
            message: e.to_string(),
        })?;
        spec.compiler_mut().set_fusestatic(false);
        let meshes_removed = if urdf { remove_meshes(&mut spec) } else { 0 };
        let chain_names = &scenario.chain.joint_names;
        let welded = weld_off_chain(&mut spec, chain_names);
        let arm_geoms = if urdf {
            arm_collides_with_scene_only(&mut spec)
        } else {
            spec.geom_iter_mut().count()
        };
        add_boxes(&mut spec, config);
        let model = spec.compile().map_err(|e| RobotError::Compile {
            file: file.clone(),
            message: e.to_string(),
        })?;
        let mut robot = Self {
            joints: Vec::new(),
            base_body: body(&model, &file, &scenario.chain.base, "base")?,
            tip_body: body(&model, &file, &scenario.chain.tip, "tip")?,
            model,
            file,
            welded,
            meshes_removed,
            arm_geoms,
        };
        robot.joints = robot.index_chain(scenario)?;
        robot.apply_options(scenario, config);
        if config.contact {
            robot.refuse_initial_overlap(scenario, config)?;
        }
        Ok(robot)
    }

    /// [`RobotError::Overlap`] if a scene geom touches or overlaps an arm geom (one of a
    /// body other than the world) at the scenario's initial joint positions: the deepest
    /// such contact after `mj_forward`, and how many more there are.
    fn refuse_initial_overlap(
        &self,
        scenario: &Scenario,
        config: &MujocoConfig,
    ) -> Result<(), RobotError> {
        let m = &self.model;
        let mut d = MjData::new(m);
        for (j, q) in self.joints.iter().zip(&scenario.initial.q) {
            d.qpos_mut()[j.qpos] = *q;
        }
        d.forward();
        let bodies = m.geom_bodyid();
        let on_arm = |g: usize| bodies.get(g).is_some_and(|&b| b != 0);
        let mut overlaps = d.contact().iter().filter_map(|c| {
            let [g1, g2] = c.geom.map(|g| usize::try_from(g).ok());
            let (g1, g2) = (g1?, g2?);
            match (on_arm(g1), on_arm(g2)) {
                (true, false) => Some((g1, g2, -c.dist)),
                (false, true) => Some((g2, g1, -c.dist)),
                _ => None,
            }
        });
        let Some(first) = overlaps.next() else {
            return Ok(());
        };
        let (mut deepest, mut more) = (first, 0usize);
        for o in overlaps {
            more += 1;
            if o.2 > deepest.2 {
                deepest = o;
            }
        }
        let (arm, scene, depth) = deepest;
        let name = |kind, id| m.id_to_name(kind, id).unwrap_or("").to_owned();
        let scene_name = name(MjtObjBase::mjOBJ_GEOM, scene);
        let scene = if config.boxes.iter().any(|b| b.name == scene_name) {
            format!("mujoco.box '{scene_name}'")
        } else {
            format!("the scene's geom '{scene_name}' (geom {scene})")
        };
        Err(RobotError::Overlap {
            scenario: scenario.file.clone(),
            scene,
            body: name(
                MjtObjBase::mjOBJ_BODY,
                usize::try_from(bodies[arm]).unwrap_or(0),
            ),
            depth: depth.max(0.0),
            more: match more {
                0 => String::new(),
                1 => ", and 1 more pair touches".into(),
                n => format!(", and {n} more pairs touch"),
            },
        })
    }

    /// Finds every chain joint and checks that nothing else moves.
    fn index_chain(&self, scenario: &Scenario) -> Result<Vec<JointIndex>, RobotError> {
        let m = &self.model;
        let chain = &scenario.chain;
        let mut joints = Vec::new();
        for (name, j) in chain.joint_names.iter().zip(&chain.joints) {
            let id = m
                .joint(name)
                .ok_or_else(|| RobotError::MissingJoint {
                    file: self.file.clone(),
                    joint: name.clone(),
                    base: chain.base.clone(),
                    tip: chain.tip.clone(),
                })?
                .id;
            let kind = m.jnt_type()[id];
            let (want, expected) = match j.kind {
                JointKind::Revolute => (MjtJoint::mjJNT_HINGE, "a hinge (revolute)"),
                JointKind::Prismatic => (MjtJoint::mjJNT_SLIDE, "a slide (prismatic)"),
            };
            if kind != want {
                return Err(RobotError::JointKind {
                    file: self.file.clone(),
                    joint: name.clone(),
                    found: format!("{kind:?}"),
                    expected,
                });
            }
            joints.push(JointIndex {
                joint: id,
                qpos: m.jnt_qposadr()[id] as usize,
                dof: m.jnt_dofadr()[id] as usize,
            });
        }
        let (nq, nv) = (m.ffi().nq as usize, m.ffi().nv as usize);
        if nq != joints.len() || nv != joints.len() {
            return Err(RobotError::Extra {
                file: self.file.clone(),
                nq,
                nv,
                chain: joints.len(),
            });
        }
        Ok(joints)
    }

    fn apply_options(&mut self, scenario: &Scenario, config: &MujocoConfig) {
        let g_base = Vector3::from(scenario.robot.gravity.unwrap_or([0.0, 0.0, -9.81]));
        let g_world = self.base_in_world().rotation * g_base;
        let m = &mut self.model;
        let opt = m.opt_mut();
        opt.integrator = match config.integrator {
            Integrator::Euler => MjtIntegrator::mjINT_EULER,
            Integrator::Implicit => MjtIntegrator::mjINT_IMPLICIT,
            Integrator::Implicitfast => MjtIntegrator::mjINT_IMPLICITFAST,
            Integrator::Rk4 => MjtIntegrator::mjINT_RK4,
        } as i32;
        opt.timestep = config.timestep;
        opt.gravity = [g_world.x, g_world.y, g_world.z];
        if !config.limits {
            opt.disableflags |= MjtDisableBit::mjDSBL_LIMIT as i32;
        }
        if !config.contact {
            opt.disableflags |= MjtDisableBit::mjDSBL_CONTACT as i32;
        }
        if !config.damping {
            m.dof_damping_mut().fill(0.0);
        }
        if !config.frictionloss {
            m.dof_frictionloss_mut().fill(0.0);
        }
        if !config.armature {
            m.dof_armature_mut().fill(0.0);
        }
    }

    /// Pose of the base body in the world (fixed: every joint above it is welded).
    #[must_use]
    pub fn base_in_world(&self) -> Isometry3<f64> {
        let mut d = MjData::new(&self.model);
        d.forward();
        body_pose(&d, self.base_body)
    }

    /// Joint names in chain order, as MuJoCo names them.
    #[must_use]
    pub fn joint_names(&self) -> Vec<String> {
        self.joints
            .iter()
            .map(|j| {
                self.model
                    .id_to_name(MjtObjBase::mjOBJ_JOINT, j.joint)
                    .unwrap_or_default()
                    .to_owned()
            })
            .collect()
    }
}

/// Pose of `body` in the world, from MuJoCo's `xpos`/`xquat` (after `mj_forward`).
pub fn body_pose<M: mujoco_rs::wrappers::mj_model::traits::ModelType>(
    d: &MjData<M>,
    body: usize,
) -> Isometry3<f64> {
    let (p, q) = (d.xpos()[body], d.xquat()[body]);
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3])),
    )
}

fn body(
    model: &MjModel,
    file: &std::path::Path,
    name: &str,
    role: &'static str,
) -> Result<usize, RobotError> {
    model
        .body(name)
        .map(|b| b.id)
        .ok_or_else(|| RobotError::MissingBody {
            file: file.to_owned(),
            body: name.to_owned(),
            role,
        })
}

/// Deletes every mesh geom and mesh asset; returns how many geoms went.
fn remove_meshes(spec: &mut MjSpec) -> usize {
    let mut removed = 0;
    // Deleting invalidates iterators: one element at a time, from a fresh iterator.
    while let Some(g) = spec
        .geom_iter_mut()
        .find(|g| g.type_() == MjtGeomBase::mjGEOM_MESH)
    {
        // SAFETY: the geom is live and deleted once; its handle is not used afterwards.
        if unsafe { g.delete() }.is_err() {
            break;
        }
        removed += 1;
    }
    while let Some(m) = spec.mesh_iter_mut().next() {
        // SAFETY: as above.
        if unsafe { m.delete() }.is_err() {
            break;
        }
    }
    removed
}

/// Deletes every joint not named in `chain` (and any equality constraint naming one);
/// returns the deleted joints' names.
fn weld_off_chain(spec: &mut MjSpec, chain: &[String]) -> Vec<String> {
    let off: Vec<String> = spec
        .joint_iter_mut()
        .map(|j| j.name().to_owned())
        .filter(|n| !chain.contains(n))
        .collect();
    for name in &off {
        if let Some(j) = spec.joint_mut(name) {
            // SAFETY: the joint is live and deleted once; its handle is not used afterwards.
            let _ = unsafe { j.delete() };
        }
    }
    while let Some(e) = spec
        .equality_iter_mut()
        .find(|e| off.iter().any(|n| n == e.name1() || n == e.name2()))
    {
        // SAFETY: as above.
        if unsafe { e.delete() }.is_err() {
            break;
        }
    }
    off
}

/// The arm's geoms collide with the scene's boxes only; returns how many there are.
fn arm_collides_with_scene_only(spec: &mut MjSpec) -> usize {
    let mut n = 0;
    for g in spec.geom_iter_mut() {
        g.set_contype(ARM_CONTACT_BIT);
        g.set_conaffinity(0);
        n += 1;
    }
    n
}

fn add_boxes(spec: &mut MjSpec, config: &MujocoConfig) {
    for b in &config.boxes {
        spec.world_body_mut()
            .add_geom()
            .with_name(&b.name)
            .with_type(MjtGeomBase::mjGEOM_BOX)
            .with_size(b.half_size)
            .with_pos(b.pos)
            .with_rgba([0.6, 0.45, 0.3, 1.0])
            .with_contype(0)
            .with_conaffinity(ARM_CONTACT_BIT);
    }
}
