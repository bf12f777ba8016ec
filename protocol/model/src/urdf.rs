//! The serial chain between two links of a URDF file (std only).
//!
//! Fixed joints on the chain are folded into the joint origins; joints off the chain
//! are held at zero, and every body rigidly attached to a chain link (a hand, fingers
//! beyond the tip, sensor frames, branches) is merged into that link's inertia.
//!
//! The file is untrusted input: it must be a regular file; the links must form a tree
//! (unique link and joint names, no joint whose parent is its child, no cycle); and every
//! value the model uses must be finite and within [`bounds`], physical magnitudes no arm
//! exceeds, so that the kinematics and dynamics of any accepted chain are finite.

use crate::chain::{Chain, Joint, JointKind, Limits, ModelError};
use crate::inertia::RigidBody;
use crate::number::{Number, Numbers3};
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

/// The magnitudes a URDF value may have (SI units). Beyond them a model is not an arm and
/// its dynamics may overflow; `docs/usage.md` lists them with the scenario ranges.
pub mod bounds {
    /// |x|, |y|, |z| of any `<origin xyz>` (joint or inertial) [m].
    pub const LENGTH_M: f64 = 100.0;
    /// |roll|, |pitch|, |yaw| of any `<origin rpy>` [rad]. Every rotation has angles within
    /// ±π, and files write them within a turn (xacro's `${2*pi}`, UR's ±6.28318530718);
    /// ten radians leaves all of those. Beyond it the value is no angle anyone measured but
    /// a typo or garbage (1e300 rad is a finite number whose sine is rounding noise).
    pub const ANGLE_RAD: f64 = 10.0;
    /// The length `<axis xyz>` must have at least. The axis is normalised, so its length
    /// does not matter, except that a vector this short is zero written with rounding
    /// noise (CAD exports write 1e-9 for 0), whose direction is the noise's; honest
    /// spellings of a unit vector (`0.7071 0 0.7071`) are far above it.
    pub const AXIS_LENGTH: f64 = 1e-3;
    /// A link's mass [kg].
    pub const MASS_KG: f64 = 1e4;
    /// Each entry of a link's inertia tensor [kg·m²].
    pub const INERTIA_KG_M2: f64 = 1e4;
    /// |lower|, |upper| of a revolute or prismatic joint's `<limit>` [rad or m]. Both must
    /// be finite with lower < upper: a revolute joint without limits is a `continuous`
    /// one, and one that cannot move (lower = upper) is a `fixed` one.
    pub const POSITION: f64 = 1e3;
    /// A joint's `<limit velocity>` [rad/s or m/s]: > 0 for revolute and prismatic joints
    /// (URDF requires it; a joint rated at 0 cannot move); a continuous joint's may be
    /// absent (0, or infinite in URDF 1.2), meaning none given.
    pub const VELOCITY: f64 = 1e4;
    /// A joint's `<limit effort>` [N·m or N]: > 0 for revolute and prismatic joints (URDF
    /// requires it; a motor rated at 0 moves nothing, and an infinite one is no motor); a
    /// continuous joint's may be absent (0, or infinite in URDF 1.2), meaning none given.
    pub const EFFORT: f64 = 1e6;
    /// A joint's `<dynamics damping>` [N·m·s/rad or N·s/m] and `friction` [N·m or N].
    pub const DYNAMICS: f64 = 1e6;
}

/// A URDF that does not give a usable chain. Every variant names the file and the
/// element at fault.
#[derive(Debug, thiserror::Error)]
pub enum UrdfError {
    /// The file cannot be read, or is not a regular file.
    #[error("{file}: cannot read URDF: {source}")]
    Read {
        /// The URDF file.
        file: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The file cannot be read or is not valid URDF XML.
    #[error("{file}: cannot read URDF: {source}")]
    Parse {
        /// The URDF file.
        file: PathBuf,
        /// What the parser said.
        source: urdf_rs::UrdfError,
    },
    /// A link named on the command line or in a joint does not exist.
    #[error("{file}: no link named '{link}'{context}; {known}")]
    MissingLink {
        /// The URDF file.
        file: PathBuf,
        /// The missing link.
        link: String,
        /// Where the name came from.
        context: String,
        /// The links the file has: all of them if few, else the names nearest `link`.
        known: String,
    },
    /// Two links, or two joints, have the same name.
    #[error("{file}: two {element}s are named '{name}'; names must be unique")]
    DuplicateName {
        /// The URDF file.
        file: PathBuf,
        /// `link` or `joint`.
        element: &'static str,
        /// The name.
        name: String,
    },
    /// A joint's parent link is its child link, or the joints close a loop.
    #[error("{file}: joint '{joint}' closes a kinematic loop (link '{link}' is its own ancestor)")]
    Cycle {
        /// The URDF file.
        file: PathBuf,
        /// A joint on the loop.
        joint: String,
        /// A link on the loop.
        link: String,
    },
    /// The links do not form a tree.
    #[error("{file}: link '{link}' is the child of two joints, '{first}' and '{second}'")]
    NotATree {
        /// The URDF file.
        file: PathBuf,
        /// The link with two parents.
        link: String,
        /// One parent joint.
        first: String,
        /// The other parent joint.
        second: String,
    },
    /// The base link is not on the path from the root to the tip.
    #[error(
        "{file}: link '{base}' is not an ancestor of link '{tip}'; the links from the root to it are {ancestors} (the base must be one of them)"
    )]
    NotAncestor {
        /// The URDF file.
        file: PathBuf,
        /// The requested base link.
        base: String,
        /// The requested tip link.
        tip: String,
        /// The links from the root down to the tip, `a → b → …`.
        ancestors: String,
    },
    /// A joint on the chain is of a type a serial chain cannot have.
    #[error(
        "{file}: joint '{joint}' on the chain is '{kind}'; expected revolute, continuous, prismatic or fixed"
    )]
    UnsupportedJoint {
        /// The URDF file.
        file: PathBuf,
        /// The joint.
        joint: String,
        /// Its URDF type.
        kind: String,
    },
    /// The chain has another number of joints than the caller's `N`.
    #[error("{file}: the chain {base} → {tip} has {found} joints ({joints}), expected {expected}")]
    JointCount {
        /// The URDF file.
        file: PathBuf,
        /// Base link.
        base: String,
        /// Tip link.
        tip: String,
        /// Joints found.
        found: usize,
        /// Joints expected.
        expected: usize,
        /// Their names.
        joints: String,
    },
    /// A link's inertial element is not physical.
    #[error("{file}: link '{link}' <inertial>: {reason}")]
    NonPhysicalInertia {
        /// The URDF file.
        file: PathBuf,
        /// The link.
        link: String,
        /// What is wrong, with the offending values.
        reason: String,
    },
    /// A joint's values cannot be used.
    #[error("{file}: joint '{joint}': {reason}")]
    BadJoint {
        /// The URDF file.
        file: PathBuf,
        /// The joint.
        joint: String,
        /// What is wrong.
        reason: String,
    },
    /// The chain has no joint that moves: base and tip are one body.
    #[error(
        "{file}: the chain {base} → {tip} has no revolute, continuous or prismatic joint: pick a base nearer the root or a tip further out"
    )]
    NoJoints {
        /// The URDF file.
        file: PathBuf,
        /// Base link.
        base: String,
        /// Tip link.
        tip: String,
    },
    /// A joint of the chain moves no mass: its column of the mass matrix is zero.
    #[error(
        "{file}: joint '{joint}' moves no mass: the links it carries ({links}) are all massless, so the chain's mass matrix H is singular at every pose (H_ii = 0) and neither the controller's dynamics nor a simulator can use it; give those links their <inertial> masses"
    )]
    Massless {
        /// The URDF file.
        file: PathBuf,
        /// The joint.
        joint: String,
        /// The links it moves.
        links: String,
    },
    /// The chain model refused the values.
    #[error("{file}: {source}")]
    Model {
        /// The URDF file.
        file: PathBuf,
        /// The model's complaint.
        source: ModelError,
    },
}

/// The serial chain between a base link and a tip link of a URDF file, with any
/// number of joints; [`ChainDescription::chain`] makes the fixed-size model of it.
#[derive(Clone, Debug)]
pub struct ChainDescription {
    /// The URDF file it was read from.
    pub file: PathBuf,
    /// Base link (frame B).
    pub base: String,
    /// Tip link (frame E).
    pub tip: String,
    /// Joint names, base → tip.
    pub joint_names: Vec<String>,
    /// The joints, base → tip.
    pub joints: Vec<Joint>,
    /// The body each joint moves, in that joint's frame, attached bodies merged in.
    pub bodies: Vec<RigidBody>,
    /// The URDF links that make up each body.
    pub body_links: Vec<Vec<String>>,
    /// Pose of the tip link in the last body's frame.
    pub tip_frame: Isometry3<f64>,
}

impl ChainDescription {
    /// Reads the chain `base` → `tip` of a URDF file.
    pub fn from_file(path: &Path, base: &str, tip: &str) -> Result<Self, UrdfError> {
        let text = crate::file::read_text(path).map_err(|source| UrdfError::Read {
            file: path.to_owned(),
            source,
        })?;
        Self::from_text(&text, path, base, tip)
    }

    /// The chain `base` → `tip` of the URDF `text` (e.g. a recording's attachment); `file`
    /// names it in errors.
    ///
    /// A pendulum: one hinge about y, a 1 kg rod, its end 1 m along x. A tip link the file
    /// does not have is refused, naming the file:
    ///
    /// ```
    /// # use model::urdf::ChainDescription;
    /// # use nalgebra::{SVector, Vector3};
    /// # use std::path::Path;
    /// let urdf = r#"<robot name="pendulum">
    ///   <link name="base"/>
    ///   <link name="rod">
    ///     <inertial>
    ///       <origin xyz="0.5 0 0"/>
    ///       <mass value="1"/>
    ///       <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>
    ///     </inertial>
    ///   </link>
    ///   <link name="end"/>
    ///   <joint name="hinge" type="revolute">
    ///     <parent link="base"/> <child link="rod"/> <axis xyz="0 1 0"/>
    ///     <limit lower="-3" upper="3" velocity="2" effort="50"/>
    ///   </joint>
    ///   <joint name="rod_end" type="fixed">
    ///     <parent link="rod"/> <child link="end"/> <origin xyz="1 0 0"/>
    ///   </joint>
    /// </robot>"#;
    /// let file = Path::new("pendulum.urdf");
    /// let description = ChainDescription::from_text(urdf, file, "base", "end").unwrap();
    /// assert_eq!(description.dof(), 1);
    /// let chain = description.chain::<1>().unwrap();
    /// let x = chain.forward_kinematics(&SVector::zeros());
    /// assert!((model::udq::position(&x) - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-15);
    ///
    /// let err = ChainDescription::from_text(urdf, file, "base", "hand").unwrap_err();
    /// assert!(err.to_string().contains("pendulum.urdf"), "{err}");
    /// ```
    pub fn from_text(text: &str, file: &Path, base: &str, tip: &str) -> Result<Self, UrdfError> {
        let robot = urdf_rs::read_from_string(text).map_err(|source| UrdfError::Parse {
            file: file.to_owned(),
            source,
        })?;
        Self::from_robot(&robot, file, base, tip)
    }

    /// The chain `base` → `tip` of a parsed URDF; `file` names it in errors.
    pub fn from_robot(
        robot: &urdf_rs::Robot,
        file: &Path,
        base: &str,
        tip: &str,
    ) -> Result<Self, UrdfError> {
        Builder::new(robot, file)?.chain(base, tip)
    }

    /// Number of joints on the chain.
    #[must_use]
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Refuses a chain no arm is: one without a moving joint, or with a joint whose moved
    /// links (its body and every body beyond it) are all massless. That joint's column of
    /// the mass matrix H is zero at every pose, so H is singular: the simulator's
    /// articulated-body inertia divides by zero and the controller's τ = H q̈ + … ignores
    /// the joint. (A chain that only the kinematics read, a recording's TF, needs no
    /// masses: this is separate from loading.)
    ///
    /// # Errors
    /// [`UrdfError::NoJoints`], or [`UrdfError::Massless`] naming the joint nearest the
    /// tip that moves no mass.
    pub fn check_dynamics(&self) -> Result<(), UrdfError> {
        if self.dof() == 0 {
            return Err(UrdfError::NoJoints {
                file: self.file.clone(),
                base: self.base.clone(),
                tip: self.tip.clone(),
            });
        }
        let mut moved = 0.0;
        for i in (0..self.dof()).rev() {
            moved += self.bodies[i].mass;
            if moved <= 0.0 {
                return Err(UrdfError::Massless {
                    file: self.file.clone(),
                    joint: self.joint_names[i].clone(),
                    links: self.body_links[i..].concat().join(", "),
                });
            }
        }
        Ok(())
    }

    /// The fixed-size chain model; refuses a chain whose joint count is not `N`.
    pub fn chain<const N: usize>(&self) -> Result<Chain<N>, UrdfError> {
        let count_error = || UrdfError::JointCount {
            file: self.file.clone(),
            base: self.base.clone(),
            tip: self.tip.clone(),
            found: self.dof(),
            expected: N,
            joints: self.joint_names.join(", "),
        };
        let joints: [Joint; N] = self.joints.clone().try_into().map_err(|_| count_error())?;
        let bodies: [RigidBody; N] = self.bodies.clone().try_into().map_err(|_| count_error())?;
        Chain::new(joints, bodies, self.tip_frame).map_err(|source| UrdfError::Model {
            file: self.file.clone(),
            source,
        })
    }
}

/// Indexes of a parsed URDF.
struct Builder<'a> {
    file: &'a Path,
    links: HashMap<&'a str, &'a urdf_rs::Link>,
    parent_of: HashMap<&'a str, &'a urdf_rs::Joint>,
    children_of: HashMap<&'a str, Vec<&'a urdf_rs::Joint>>,
}

impl<'a> Builder<'a> {
    fn new(robot: &'a urdf_rs::Robot, file: &'a Path) -> Result<Self, UrdfError> {
        let duplicate = |element, name: &str| UrdfError::DuplicateName {
            file: file.to_owned(),
            element,
            name: name.to_owned(),
        };
        let mut links: HashMap<&str, &urdf_rs::Link> = HashMap::new();
        for l in &robot.links {
            if links.insert(&l.name, l).is_some() {
                return Err(duplicate("link", &l.name));
            }
        }
        let mut joint_names = HashSet::new();
        let mut parent_of: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
        let mut children_of: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
        for j in &robot.joints {
            if !joint_names.insert(j.name.as_str()) {
                return Err(duplicate("joint", &j.name));
            }
            for (link, role) in [(&j.parent.link, "parent"), (&j.child.link, "child")] {
                if !links.contains_key(link.as_str()) {
                    return Err(UrdfError::MissingLink {
                        file: file.to_owned(),
                        link: link.clone(),
                        context: format!(" (the {role} of joint '{}')", j.name),
                        known: known_links(links.keys().copied(), link),
                    });
                }
            }
            if let Some(first) = parent_of.insert(&j.child.link, j) {
                return Err(UrdfError::NotATree {
                    file: file.to_owned(),
                    link: j.child.link.clone(),
                    first: first.name.clone(),
                    second: j.name.clone(),
                });
            }
            children_of.entry(&j.parent.link).or_default().push(j);
        }
        let builder = Self {
            file,
            links,
            parent_of,
            children_of,
        };
        builder.refuse_cycles()?;
        Ok(builder)
    }

    /// Every link has at most one parent, so the joints form a tree unless following the
    /// parents from some link comes back to it: each link's walk to its root is bounded by
    /// the number of joints. Visited links are marked, so the whole check is linear.
    fn refuse_cycles(&self) -> Result<(), UrdfError> {
        let mut rooted: HashSet<&str> = HashSet::new();
        for &start in self.links.keys() {
            let mut walk: HashSet<&str> = HashSet::new();
            let mut link = start;
            while !rooted.contains(link) {
                let Some(j) = self.parent_of.get(link) else {
                    break; // a root
                };
                if !walk.insert(link) || j.parent.link == j.child.link {
                    return Err(UrdfError::Cycle {
                        file: self.file.to_owned(),
                        joint: j.name.clone(),
                        link: link.to_owned(),
                    });
                }
                link = &j.parent.link;
            }
            rooted.extend(walk);
            rooted.insert(link);
        }
        Ok(())
    }

    fn chain(&self, base: &str, tip: &str) -> Result<ChainDescription, UrdfError> {
        for (link, role) in [(base, "base"), (tip, "tip")] {
            if !self.links.contains_key(link) {
                return Err(UrdfError::MissingLink {
                    file: self.file.to_owned(),
                    link: link.to_owned(),
                    context: format!(" (the chain's {role})"),
                    known: known_links(self.links.keys().copied(), link),
                });
            }
        }
        let path = self.path(base, tip)?;
        let on_path: HashSet<&str> = path.iter().map(|j| j.name.as_str()).collect();

        let mut joints = Vec::new();
        let mut names = Vec::new();
        // Per body: (link, pose of the link in the body's frame) of the links on the path.
        let mut path_links: Vec<Vec<(&str, Isometry3<f64>)>> = Vec::new();
        let mut in_body = Isometry3::identity(); // current link in the current body (or base) frame
        for j in &path {
            let origin = in_body * self.origin(j)?;
            match j.joint_type {
                urdf_rs::JointType::Fixed => in_body = origin,
                urdf_rs::JointType::Revolute
                | urdf_rs::JointType::Continuous
                | urdf_rs::JointType::Prismatic => {
                    joints.push(self.joint(j, origin)?);
                    names.push(j.name.clone());
                    path_links.push(Vec::new());
                    in_body = Isometry3::identity();
                }
                ref other => {
                    return Err(UrdfError::UnsupportedJoint {
                        file: self.file.to_owned(),
                        joint: j.name.clone(),
                        kind: format!("{other:?}").to_lowercase(),
                    });
                }
            }
            if let Some(body) = path_links.last_mut() {
                body.push((j.child.link.as_str(), in_body));
            }
        }

        let mut bodies = Vec::new();
        let mut body_links = Vec::new();
        for links in &path_links {
            let mut body = RigidBody::ZERO;
            let mut members = Vec::new();
            let mut stack: Vec<(&str, Isometry3<f64>)> = links.clone();
            while let Some((link, pose)) = stack.pop() {
                body = body.merged(&self.inertial(link)?.transformed(&pose));
                members.push(link.to_owned());
                for j in self.children_of.get(link).into_iter().flatten() {
                    if !on_path.contains(j.name.as_str()) {
                        stack.push((j.child.link.as_str(), pose * self.origin(j)?));
                    }
                }
            }
            members.sort();
            bodies.push(body);
            body_links.push(members);
        }

        Ok(ChainDescription {
            file: self.file.to_owned(),
            base: base.to_owned(),
            tip: tip.to_owned(),
            joint_names: names,
            joints,
            bodies,
            body_links,
            tip_frame: in_body,
        })
    }

    /// The joints from `base` down to `tip`, in that order.
    fn path(&self, base: &str, tip: &str) -> Result<Vec<&'a urdf_rs::Joint>, UrdfError> {
        let mut path = Vec::new();
        let mut link = tip;
        while link != base {
            match self.parent_of.get(link) {
                Some(j) => {
                    path.push(*j);
                    link = &j.parent.link;
                }
                None => {
                    // `link` is the root: the tip's ancestors, root first.
                    let mut ancestors: Vec<&str> =
                        path.iter().map(|j| j.child.link.as_str()).collect();
                    ancestors.push(link);
                    ancestors.reverse();
                    return Err(UrdfError::NotAncestor {
                        file: self.file.to_owned(),
                        base: base.to_owned(),
                        tip: tip.to_owned(),
                        ancestors: ancestors.join(" → "),
                    });
                }
            }
        }
        path.reverse();
        Ok(path)
    }

    fn bad_joint(&self, j: &urdf_rs::Joint, reason: String) -> UrdfError {
        UrdfError::BadJoint {
            file: self.file.to_owned(),
            joint: j.name.clone(),
            reason,
        }
    }

    /// Pose of the joint's frame in its parent link's frame (URDF `origin`).
    fn origin(&self, j: &urdf_rs::Joint) -> Result<Isometry3<f64>, UrdfError> {
        let (xyz, rpy) = (j.origin.xyz.0, j.origin.rpy.0);
        if let Some(reason) = origin_problem(xyz, rpy) {
            return Err(self.bad_joint(j, reason));
        }
        Ok(pose(xyz, rpy))
    }

    fn joint(&self, j: &urdf_rs::Joint, origin: Isometry3<f64>) -> Result<Joint, UrdfError> {
        let axis = Vector3::from(j.axis.xyz.0);
        if !(axis.iter().all(|x| x.is_finite()) && axis.norm() >= bounds::AXIS_LENGTH) {
            return Err(self.bad_joint(
                j,
                format!(
                    "<axis xyz> must be a finite vector of length ≥ {} (it is normalised; a shorter one is zero up to rounding), got {}",
                    bounds::AXIS_LENGTH,
                    Numbers3(j.axis.xyz.0)
                ),
            ));
        }
        let l = &j.limit;
        let (kind, lower, upper, rated) = match j.joint_type {
            urdf_rs::JointType::Continuous => {
                (JointKind::Revolute, f64::NEG_INFINITY, f64::INFINITY, false)
            }
            urdf_rs::JointType::Revolute => (JointKind::Revolute, l.lower, l.upper, true),
            _ => (JointKind::Prismatic, l.lower, l.upper, true),
        };
        let kind_name = format!("{:?}", j.joint_type).to_lowercase();
        if rated {
            let finite = |x: f64| x.is_finite() && x.abs() <= bounds::POSITION;
            if !(finite(lower) && finite(upper)) {
                return Err(self.bad_joint(
                    j,
                    format!(
                        "<limit> of a {kind_name} joint needs finite lower and upper within ±{} rad or m, got lower {} upper {} (a joint without position limits is type \"continuous\")",
                        bounds::POSITION,
                        Number(lower),
                        Number(upper)
                    ),
                ));
            }
            if lower >= upper {
                return Err(self.bad_joint(
                    j,
                    format!(
                        "<limit> needs lower < upper, got lower {} upper {} (a joint that cannot move is type \"fixed\")",
                        Number(lower),
                        Number(upper)
                    ),
                ));
            }
        }
        // A continuous joint may give no velocity or effort (0, or infinite in URDF 1.2):
        // none, stored as 0. A revolute or prismatic one must give both, > 0.
        let rating = |name: &str, v: f64, max: f64, unit: &str| {
            if !rated && (v == 0.0 || v == f64::INFINITY) {
                return Ok(0.0);
            }
            let low = if rated { v > 0.0 } else { v >= 0.0 };
            if low && v <= max {
                return Ok(v);
            }
            let range = if rated {
                format!("(0, {}] {unit}", Number(max))
            } else {
                format!("[0, {}] {unit} (or none)", Number(max))
            };
            Err(self.bad_joint(
                j,
                format!(
                    "<limit {name}> of a {kind_name} joint must be in {range}, got {}{}",
                    Number(v),
                    if rated && v == 0.0 {
                        " (the joint could not move; URDF requires the rated value)"
                    } else if v == f64::INFINITY {
                        " (URDF 1.2 reads an omitted value as none; an arm's joint has one)"
                    } else {
                        ""
                    }
                ),
            ))
        };
        let velocity = rating("velocity", l.velocity, bounds::VELOCITY, "rad/s or m/s")?;
        let effort = rating("effort", l.effort, bounds::EFFORT, "N·m or N")?;
        let (damping, friction) = j
            .dynamics
            .as_ref()
            .map_or((0.0, 0.0), |d| (d.damping, d.friction));
        let dynamics = 0.0..=bounds::DYNAMICS;
        if !(dynamics.contains(&damping) && dynamics.contains(&friction)) {
            return Err(self.bad_joint(
                j,
                format!(
                    "<dynamics> damping and friction must be in [0, {}], got {} and {}",
                    Number(bounds::DYNAMICS),
                    Number(damping),
                    Number(friction)
                ),
            ));
        }
        Ok(Joint {
            kind,
            origin,
            axis: axis.normalize(),
            limits: Limits {
                lower,
                upper,
                velocity,
                effort,
            },
            damping,
            friction,
        })
    }

    /// The link's inertia in the link's frame, checked for physical consistency.
    fn inertial(&self, link: &str) -> Result<RigidBody, UrdfError> {
        let inertial = &self.links[link].inertial;
        let bad = |reason: String| UrdfError::NonPhysicalInertia {
            file: self.file.to_owned(),
            link: link.to_owned(),
            reason,
        };
        let m = inertial.mass.value;
        let i = &inertial.inertia;
        let tensor = Matrix3::new(
            i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
        );
        if !(0.0..=bounds::MASS_KG).contains(&m) {
            return Err(bad(format!(
                "mass must be in [0, {}] kg, got {}",
                Number(bounds::MASS_KG),
                Number(m)
            )));
        }
        if !tensor.iter().all(|x| x.abs() <= bounds::INERTIA_KG_M2) {
            return Err(bad(format!(
                "inertia values must be finite with magnitude ≤ {} kg·m²",
                bounds::INERTIA_KG_M2
            )));
        }
        let (xyz, rpy) = (inertial.origin.xyz.0, inertial.origin.rpy.0);
        if let Some(reason) = origin_problem(xyz, rpy) {
            return Err(bad(reason));
        }
        // Principal moments must be ≥ 0 and satisfy the triangle inequality.
        let mut p = tensor.symmetric_eigenvalues();
        p.as_mut_slice().sort_by(f64::total_cmp);
        let tol = 1e-9 * p[2].abs().max(1e-12);
        if p[0] < -tol {
            return Err(bad(format!(
                "inertia must be positive semi-definite, principal moments {p:?}"
            )));
        }
        if p[0] + p[1] < p[2] - tol {
            return Err(bad(format!(
                "principal moments {:?} violate the triangle inequality (I1 + I2 ≥ I3)",
                p.as_slice()
            )));
        }
        Ok(RigidBody {
            mass: m,
            com: Vector3::zeros(),
            inertia: tensor,
        }
        .transformed(&pose(xyz, rpy)))
    }
}

/// What is wrong with an `<origin>`, if anything: each of `xyz` finite within
/// [`bounds::LENGTH_M`], each of `rpy` finite within [`bounds::ANGLE_RAD`].
fn origin_problem(xyz: [f64; 3], rpy: [f64; 3]) -> Option<String> {
    if !xyz.iter().all(|x| x.abs() <= bounds::LENGTH_M) {
        return Some(format!(
            "<origin xyz> must be finite with each |x|, |y|, |z| ≤ {} m, got {}",
            bounds::LENGTH_M,
            Numbers3(xyz)
        ));
    }
    if !rpy.iter().all(|x| x.abs() <= bounds::ANGLE_RAD) {
        return Some(format!(
            "<origin rpy> must be finite with each |roll|, |pitch|, |yaw| ≤ {} rad, got {}",
            bounds::ANGLE_RAD,
            Numbers3(rpy)
        ));
    }
    None
}

/// What a [`UrdfError::MissingLink`] lists: every link if there are at most 12, else the
/// 6 names nearest `missing` (normalised Levenshtein similarity), with the count.
fn known_links<'n>(links: impl Iterator<Item = &'n str>, missing: &str) -> String {
    let mut names: Vec<&str> = links.collect();
    let count = names.len();
    if count <= 12 {
        names.sort_unstable();
        return format!("its links are {}", names.join(", "));
    }
    names.sort_by(|a, b| {
        let (sa, sb) = (
            strsim::normalized_levenshtein(a, missing),
            strsim::normalized_levenshtein(b, missing),
        );
        sb.total_cmp(&sa).then(a.cmp(b))
    });
    format!(
        "the nearest of its {count} links are {}",
        names[..6].join(", ")
    )
}

/// The pose of a URDF `<origin xyz rpy>`: R = Rz(yaw)·Ry(pitch)·Rx(roll).
pub fn pose(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}
