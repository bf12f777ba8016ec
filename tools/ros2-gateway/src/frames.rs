//! The arm's link frames from a measured q, for `/tf`, `/tf_static` and the tip's
//! actual pose: one transform per URDF joint, parent link → child link, named by the
//! URDF's link names (what rviz2's RobotModel display and tf2 look up).
//!
//! A joint of the controller's chain (the scenario's, base → tip, as the plant's q)
//! moves with q: T = origin · Rot(axis, qᵢ) (revolute, continuous) or origin ·
//! Trans(axis · qᵢ) (prismatic), URDF's convention (the child link's frame is the
//! joint's frame). Every other joint (fixed, or off the chain and locked at 0 as the
//! controller's model locks it) is constant, T = origin: those go on `/tf_static` once.
//! The tip's pose in the chain's base link is the product of the transforms on the path
//! base → tip (held to the model's dual-quaternion forward kinematics by the tests).

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use std::collections::HashMap;

/// One transform of the tree: parent and child link names, and how it moves.
#[derive(Clone, Debug)]
struct Edge {
    parent: String,
    child: String,
    /// The joint's frame at q = 0 in the parent link's frame (URDF `origin`).
    origin: Isometry3<f64>,
    /// `Some((index in the chain's q, unit axis, prismatic))` for a chain joint.
    moving: Option<(usize, Unit<Vector3<f64>>, bool)>,
}

impl Edge {
    /// The child's pose in the parent's frame at the chain's joint positions `q`.
    fn at(&self, q: &[f64]) -> Isometry3<f64> {
        let Some((i, axis, prismatic)) = self.moving else {
            return self.origin;
        };
        let qi = q[i];
        let motion = if prismatic {
            Isometry3::from_parts(
                Translation3::from(axis.into_inner() * qi),
                UnitQuaternion::identity(),
            )
        } else {
            Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&axis, qi),
            )
        };
        self.origin * motion
    }
}

/// One named transform: `child`'s pose in `parent`'s frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame<'a> {
    /// The parent link.
    pub parent: &'a str,
    /// The child link.
    pub child: &'a str,
    /// The child's pose in the parent's frame [m].
    pub pose: Isometry3<f64>,
}

/// Every URDF joint's transform, and the path from the chain's base to its tip.
#[derive(Clone, Debug)]
pub struct LinkFrames {
    edges: Vec<Edge>,
    /// Indices into `edges`, base → tip.
    path: Vec<usize>,
    dof: usize,
    base: String,
    tip: String,
}

impl LinkFrames {
    /// The frames of the URDF `text` with the chain `joints` (base → tip, the q's order)
    /// moving, and the path from link `base` to link `tip`.
    ///
    /// # Errors
    /// What is wrong, for the caller to name the file: not a URDF, an origin or axis not
    /// finite, a chain joint the URDF lacks or has fixed, no path base → tip.
    pub fn new(text: &str, joints: &[String], base: &str, tip: &str) -> Result<Self, String> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| format!("not a URDF: {e}"))?;
        let mut edges = Vec::with_capacity(robot.joints.len());
        for j in &robot.joints {
            let (xyz, rpy) = (j.origin.xyz.0, j.origin.rpy.0);
            if !xyz.iter().chain(&rpy).all(|x| x.is_finite()) {
                return Err(format!("joint '{}': <origin> is not finite", j.name));
            }
            let moving = match joints.iter().position(|n| *n == j.name) {
                None => None,
                Some(index) => {
                    let prismatic = match j.joint_type {
                        urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => false,
                        urdf_rs::JointType::Prismatic => true,
                        ref other => {
                            return Err(format!(
                                "joint '{}' of the chain is {other:?}, expected revolute, continuous or prismatic",
                                j.name
                            ));
                        }
                    };
                    let v = Vector3::from(j.axis.xyz.0);
                    let axis = Unit::try_new(v, 1e-12)
                        .filter(|_| v.iter().all(|x| x.is_finite()))
                        .ok_or(format!(
                            "joint '{}': <axis> is not a finite non-zero vector",
                            j.name
                        ))?;
                    Some((index, axis, prismatic))
                }
            };
            edges.push(Edge {
                parent: j.parent.link.clone(),
                child: j.child.link.clone(),
                origin: model::urdf::pose(xyz, rpy),
                moving,
            });
        }
        if let Some(missing) = joints.iter().enumerate().find_map(|(i, n)| {
            (!edges.iter().any(|e| e.moving.is_some_and(|m| m.0 == i))).then_some(n)
        }) {
            return Err(format!(
                "the chain's joint '{missing}' is not a joint of the URDF"
            ));
        }
        let by_child: HashMap<&str, usize> = edges
            .iter()
            .enumerate()
            .map(|(i, e)| (e.child.as_str(), i))
            .collect();
        let mut path = Vec::new();
        let mut link = tip;
        while link != base {
            let Some(&i) = by_child.get(link) else {
                return Err(format!("no path from link '{base}' to link '{tip}'"));
            };
            if path.len() > edges.len() {
                return Err(format!("the links above '{tip}' make a loop"));
            }
            path.push(i);
            link = &edges[i].parent;
        }
        path.reverse();
        Ok(Self {
            edges,
            path,
            dof: joints.len(),
            base: base.to_owned(),
            tip: tip.to_owned(),
        })
    }

    /// The chain's joint count (the length of q every method takes).
    #[must_use]
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// The chain's base link (frame B, every pose's `frame_id`).
    #[must_use]
    pub fn base(&self) -> &str {
        &self.base
    }

    /// The chain's tip link.
    #[must_use]
    pub fn tip(&self) -> &str {
        &self.tip
    }

    /// The constant transforms (for `/tf_static`).
    pub fn fixed(&self) -> impl Iterator<Item = Frame<'_>> {
        self.edges
            .iter()
            .filter(|e| e.moving.is_none())
            .map(|e| Frame {
                parent: &e.parent,
                child: &e.child,
                pose: e.origin,
            })
    }

    /// The chain joints' transforms at `q` (for `/tf`); `q.len()` must be [`Self::dof`].
    pub fn moving<'a>(&'a self, q: &'a [f64]) -> impl Iterator<Item = Frame<'a>> {
        debug_assert_eq!(q.len(), self.dof);
        self.edges
            .iter()
            .filter(|e| e.moving.is_some())
            .map(move |e| Frame {
                parent: &e.parent,
                child: &e.child,
                pose: e.at(q),
            })
    }

    /// The tip link's pose in the base link's frame at `q` [m].
    #[must_use]
    pub fn tip_pose(&self, q: &[f64]) -> Isometry3<f64> {
        self.path
            .iter()
            .fold(Isometry3::identity(), |acc, &i| acc * self.edges[i].at(q))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use test_support::repo;

    fn baxter() -> (String, scenario::Scenario) {
        let s = scenario::Scenario::load(&repo("configs/scenarios/paper.toml")).unwrap();
        (std::fs::read_to_string(&s.chain.file).unwrap(), s)
    }

    /// The tip pose by the URDF's transforms against the model's forward kinematics
    /// (eq 18's dual-quaternion product of screws): two independent derivations.
    #[test]
    fn the_tip_pose_is_the_models_forward_kinematics() {
        let (text, s) = baxter();
        let c = &s.chain;
        let frames = LinkFrames::new(&text, &c.joint_names, &c.base, &c.tip).unwrap();
        assert_eq!(frames.dof(), 7);
        let chain: model::Chain<7> = c.chain().unwrap();
        let mut seed = 7u64;
        for _ in 0..50 {
            let q: [f64; 7] = test_support::uniform(&mut seed, 2.5);
            let mine = frames.tip_pose(&q);
            let fk = chain.forward_kinematics(&nalgebra::SVector::from(q));
            let p = model::udq::position(&fk);
            assert!((mine.translation.vector - p).norm() < 1e-12, "{q:?}");
            let theirs = fk.rotation();
            assert!(mine.rotation.angle_to(&theirs) < 1e-12, "{q:?}");
        }
    }

    #[test]
    fn every_urdf_joint_is_one_transform_and_the_chains_move() {
        let (text, s) = baxter();
        let c = &s.chain;
        let frames = LinkFrames::new(&text, &c.joint_names, &c.base, &c.tip).unwrap();
        let robot = urdf_rs::read_from_string(&text).unwrap();
        let q = [0.1; 7];
        let moving: Vec<_> = frames.moving(&q).map(|f| f.child.to_owned()).collect();
        assert_eq!(moving.len(), 7);
        assert_eq!(frames.fixed().count() + moving.len(), robot.joints.len());
        // right_s0 moves right_upper_shoulder about its z by q.
        let s0 = robot.joints.iter().find(|j| j.name == "right_s0").unwrap();
        assert_eq!(moving[0], s0.child.link);
        let f = frames.moving(&q).next().unwrap();
        let origin = model::urdf::pose(s0.origin.xyz.0, s0.origin.rpy.0);
        assert!((origin.inverse() * f.pose).rotation.angle() - 0.1 < 1e-12);
    }

    #[test]
    fn a_bad_chain_is_refused_by_name() {
        let (text, s) = baxter();
        let c = &s.chain;
        let mut joints = c.joint_names.clone();
        joints[3] = "nope".into();
        let e = LinkFrames::new(&text, &joints, &c.base, &c.tip).unwrap_err();
        assert!(e.contains("'nope'"), "{e}");
        let e = LinkFrames::new(&text, &c.joint_names, "right_hand", "base").unwrap_err();
        assert!(e.contains("no path"), "{e}");
        assert!(LinkFrames::new("<robot", &c.joint_names, "base", "right_hand").is_err());
    }
}
