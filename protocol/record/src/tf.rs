//! The arm's per-link frames for a recording's TF (std, the writer thread only): one
//! transform per URDF joint, parent link → child link, with the URDF's link names as
//! frame ids, so that a viewer's URDF layer (Foxglove's names frames after links) places
//! every link.
//!
//! A joint of the recorded chain (named in the header's `joints`, base → tip) moves with
//! that row's q: T = origin · Rot(axis, qᵢ) (revolute, continuous) or origin ·
//! Trans(axis · qᵢ) (prismatic), the URDF convention (the child link's frame is the
//! joint's frame). Every other joint (fixed, or off the chain and locked at 0 as the
//! controller's model locks it) is constant: T = origin. The constant ones are written
//! once (`/tf_static`), the moving ones every tick; per tick nothing is allocated (the
//! frame ids are escaped once, the numbers written into the sink's reused buffer).

use crate::json::{number, stamp};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use serde_json::Value;
use std::fmt::Write as _;

/// One joint's frames, as the JSON fields `"parent_frame_id":…,"child_frame_id":…`.
#[derive(Debug)]
struct Frames(String);

impl Frames {
    fn new(j: &urdf_rs::Joint) -> Self {
        Self(format!(
            r#""parent_frame_id":{},"child_frame_id":{}"#,
            Value::from(j.parent.link.as_str()),
            Value::from(j.child.link.as_str())
        ))
    }
}

/// A joint of the recorded chain.
#[derive(Debug)]
struct Moving {
    frames: Frames,
    /// The joint's frame at q = 0 in its parent link's frame (URDF `origin`).
    origin: Isometry3<f64>,
    /// Unit axis in the joint's frame.
    axis: Unit<Vector3<f64>>,
    prismatic: bool,
    /// Its index in the row's q.
    index: usize,
}

impl Moving {
    /// The child link's pose in the parent link's frame at joint position `q` [rad or m].
    fn at(&self, q: f64) -> Isometry3<f64> {
        let motion = if self.prismatic {
            Isometry3::from_parts(
                Translation3::from(self.axis.into_inner() * q),
                UnitQuaternion::identity(),
            )
        } else {
            Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&self.axis, q),
            )
        };
        self.origin * motion
    }
}

/// Every URDF joint's transform, split into constant and moving ones.
#[derive(Debug)]
pub(crate) struct LinkFrames {
    fixed: Vec<(Frames, Isometry3<f64>)>,
    moving: Vec<Moving>,
}

impl LinkFrames {
    /// The frames of the URDF `text`, with the chain joints `joints` (base → tip, as in
    /// the rows' q) moving.
    ///
    /// # Errors
    /// What is wrong (not URDF, a joint origin or axis that is not finite, a chain joint
    /// the URDF has not as a moving joint), for the caller to name the file.
    pub(crate) fn new(text: &str, joints: &[String]) -> Result<Self, String> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| format!("not a URDF: {e}"))?;
        let (mut fixed, mut moving) = (Vec::new(), Vec::new());
        for j in &robot.joints {
            let (xyz, rpy) = (j.origin.xyz.0, j.origin.rpy.0);
            if !xyz.iter().chain(&rpy).all(|x| x.is_finite()) {
                return Err(format!("joint '{}': <origin> is not finite", j.name));
            }
            let origin = model::urdf::pose(xyz, rpy);
            let Some(index) = joints.iter().position(|n| *n == j.name) else {
                fixed.push((Frames::new(j), origin));
                continue;
            };
            let prismatic = match j.joint_type {
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => false,
                urdf_rs::JointType::Prismatic => true,
                ref other => {
                    return Err(format!(
                        "joint '{}' of the recorded chain is {other:?}, expected revolute, continuous or prismatic",
                        j.name
                    ));
                }
            };
            let axis = Vector3::from(j.axis.xyz.0);
            let axis = Unit::try_new(axis, 1e-12)
                .filter(|_| axis.iter().all(|x| x.is_finite()))
                .ok_or(format!(
                    "joint '{}': <axis> is not a finite non-zero vector",
                    j.name
                ))?;
            moving.push(Moving {
                frames: Frames::new(j),
                origin,
                axis,
                prismatic,
                index,
            });
        }
        if let Some(missing) = joints
            .iter()
            .find(|n| !moving.iter().any(|m| joints[m.index] == **n))
        {
            return Err(format!(
                "the recorded joint '{missing}' is not a joint of the URDF"
            ));
        }
        Ok(Self { fixed, moving })
    }

    /// Joints written once ([`Self::write_fixed`]).
    #[cfg(test)]
    pub(crate) fn fixed_count(&self) -> usize {
        self.fixed.len()
    }

    /// Appends the constant transforms, each stamped `ns`, as `,{…}` array items.
    pub(crate) fn write_fixed(&self, b: &mut String, ns: u64) {
        for (frames, pose) in &self.fixed {
            transform(b, ns, frames, pose);
        }
    }

    /// Appends the moving transforms at the joint positions `q` (indexed as the rows'),
    /// each stamped `ns`, as `,{…}` array items.
    pub(crate) fn write_moving(&self, b: &mut String, ns: u64, q: &[f64]) {
        for m in &self.moving {
            transform(b, ns, &m.frames, &m.at(q[m.index]));
        }
    }
}

/// `,{"timestamp":…,"parent_frame_id":…,"child_frame_id":…,"translation":…,"rotation":…}`.
fn transform(b: &mut String, ns: u64, frames: &Frames, pose: &Isometry3<f64>) {
    b.push_str(r#",{"timestamp":"#);
    stamp(b, ns);
    let _ = write!(b, r#",{},"translation":{{"x":"#, frames.0);
    let t = &pose.translation.vector;
    number(b, t.x);
    b.push_str(r#","y":"#);
    number(b, t.y);
    b.push_str(r#","z":"#);
    number(b, t.z);
    let q = pose.rotation.quaternion();
    b.push_str(r#"},"rotation":{"x":"#);
    number(b, q.i);
    b.push_str(r#","y":"#);
    number(b, q.j);
    b.push_str(r#","z":"#);
    number(b, q.k);
    b.push_str(r#","w":"#);
    number(b, q.w);
    b.push_str("}}");
}

#[cfg(test)]
mod tests {
    use super::*;

    const URDF: &str = r#"<robot name="r">
      <link name="base"/><link name="a"/><link name="b"/><link name="tool"/><link name="side"/>
      <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
        <origin xyz="0 0 0.5" rpy="0 0 0.3"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
      <joint name="j2" type="prismatic"><parent link="a"/><child link="b"/>
        <origin xyz="0.1 0 0" rpy="0.2 0 0"/><axis xyz="0 2 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
      <joint name="flange" type="fixed"><parent link="b"/><child link="tool"/><origin xyz="0 0 0.1"/></joint>
      <joint name="off" type="revolute"><parent link="base"/><child link="side"/>
        <origin xyz="0 1 0"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
    </robot>"#;

    fn joints() -> Vec<String> {
        vec!["j1".into(), "j2".into()]
    }

    #[test]
    fn chain_joints_move_with_q_and_the_others_are_their_origins() {
        let f = LinkFrames::new(URDF, &joints()).unwrap();
        assert_eq!((f.fixed_count(), f.moving.len()), (2, 2));
        let (q1, q2) = (0.7, -0.25);
        let a = f.moving[0].at(q1);
        let expected = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3 + q1);
        assert!((a.rotation.angle_to(&expected)).abs() < 1e-15);
        assert_eq!(a.translation.vector, Vector3::new(0.0, 0.0, 0.5));
        let b = f.moving[1].at(q2);
        // y, rotated by roll 0.2 about x, moved by q2 (the axis normalised).
        let y = Vector3::new(0.0, 0.2f64.cos(), 0.2f64.sin());
        assert!((b.translation.vector - (Vector3::new(0.1, 0.0, 0.0) + y * q2)).norm() < 1e-15);
        let mut s = String::from("[");
        f.write_moving(&mut s, 5, &[q1, q2]);
        f.write_fixed(&mut s, 0);
        s.remove(1);
        s.push(']');
        let v: Value = serde_json::from_str(&s).unwrap();
        let ids: Vec<(&str, &str)> = v
            .as_array()
            .unwrap()
            .iter()
            .map(|t| {
                (
                    t["parent_frame_id"].as_str().unwrap(),
                    t["child_frame_id"].as_str().unwrap(),
                )
            })
            .collect();
        assert_eq!(
            ids,
            [("base", "a"), ("a", "b"), ("b", "tool"), ("base", "side")]
        );
        assert_eq!(v[3]["translation"]["y"], 1.0);
        assert_eq!(v[0]["timestamp"]["nsec"], 5);
    }

    #[test]
    fn a_chain_joint_missing_or_fixed_in_the_urdf_is_refused_by_name() {
        let e = LinkFrames::new(URDF, &["j1".into(), "nope".into()]).unwrap_err();
        assert!(e.contains("'nope'"), "{e}");
        let e = LinkFrames::new(URDF, &["flange".into()]).unwrap_err();
        assert!(e.contains("'flange'") && e.contains("Fixed"), "{e}");
        assert!(LinkFrames::new("<robot", &joints()).is_err());
    }
}
