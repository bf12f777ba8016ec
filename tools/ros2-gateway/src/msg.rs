//! The ROS 2 messages the gateway adds to the bridge's ([`ros2_bridge::msg`]: `Time`,
//! `Header`, `Float64MultiArray`, and the [`RosMessage`] trait that names a type for
//! DDS), as serde structs in the field order of their `.msg` definitions, which is their
//! XCDR1 layout (the conventions are in [`ros2_bridge::msg`]'s docs).
//!
//! Units and frames are ROS's (REP 103): metres, radians, quaternions as (x, y, z, w);
//! every pose is in the frame its header's `frame_id` names.

pub use ros2_bridge::msg::{
    Float64MultiArray, Header, MultiArrayDimension, MultiArrayLayout, RosMessage, Time,
};
use ros2_client::Message;
use serde::{Deserialize, Serialize};

macro_rules! ros_message {
    ($t:ty, $package:literal, $name:literal) => {
        impl Message for $t {}
        impl RosMessage for $t {
            const PACKAGE: &'static str = $package;
            const NAME: &'static str = $name;
        }
    };
}

/// `geometry_msgs/msg/Point` [m].
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x [m].
    pub x: f64,
    /// y [m].
    pub y: f64,
    /// z [m].
    pub z: f64,
}

/// `geometry_msgs/msg/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/msg/Quaternion`: (x, y, z, w), ROS's order (the goal wire's is w first).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    /// The identity, as ROS's default.
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/msg/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position [m].
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `geometry_msgs/msg/PoseStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The pose in `header.frame_id`.
    pub pose: Pose,
}
ros_message!(PoseStamped, "geometry_msgs", "PoseStamped");

/// `geometry_msgs/msg/PoseArray`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseArray {
    /// Stamp and frame (of every pose).
    pub header: Header,
    /// The poses.
    pub poses: Vec<Pose>,
}
ros_message!(PoseArray, "geometry_msgs", "PoseArray");

/// `geometry_msgs/msg/Transform`: the child frame's pose in the parent's.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// Translation [m].
    pub translation: Vector3,
    /// Rotation.
    pub rotation: Quaternion,
}

/// `geometry_msgs/msg/TransformStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    /// Stamp and the parent frame.
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// The child's pose in the parent.
    pub transform: Transform,
}

/// `tf2_msgs/msg/TFMessage`: what `/tf` and `/tf_static` carry.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TFMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}
ros_message!(TFMessage, "tf2_msgs", "TFMessage");

/// `std_msgs/msg/String`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StringMsg {
    /// The text.
    pub data: String,
}
ros_message!(StringMsg, "std_msgs", "String");

/// `diagnostic_msgs/msg/KeyValue`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct KeyValue {
    /// The key.
    pub key: String,
    /// The value, as text.
    pub value: String,
}

/// `diagnostic_msgs/msg/DiagnosticStatus`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// [`level`]: OK 0, WARN 1, ERROR 2, STALE 3 (a `byte`).
    pub level: u8,
    /// What is diagnosed.
    pub name: String,
    /// The state in words.
    pub message: String,
    /// Which hardware.
    pub hardware_id: String,
    /// The figures.
    pub values: Vec<KeyValue>,
}

/// `DiagnosticStatus::level`'s constants.
pub mod level {
    /// OK.
    pub const OK: u8 = 0;
    /// WARN.
    pub const WARN: u8 = 1;
    /// ERROR.
    pub const ERROR: u8 = 2;
    /// STALE.
    pub const STALE: u8 = 3;
}

/// `diagnostic_msgs/msg/DiagnosticArray`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    /// Stamp.
    pub header: Header,
    /// One status per thing diagnosed.
    pub status: Vec<DiagnosticStatus>,
}
ros_message!(DiagnosticArray, "diagnostic_msgs", "DiagnosticArray");

impl From<&nalgebra::Isometry3<f64>> for Pose {
    fn from(x: &nalgebra::Isometry3<f64>) -> Self {
        let (t, q) = (&x.translation.vector, x.rotation.quaternion());
        Self {
            position: Point {
                x: t.x,
                y: t.y,
                z: t.z,
            },
            orientation: Quaternion {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        }
    }
}

impl From<&nalgebra::Isometry3<f64>> for Transform {
    fn from(x: &nalgebra::Isometry3<f64>) -> Self {
        let p = Pose::from(x);
        Self {
            translation: Vector3 {
                x: p.position.x,
                y: p.position.y,
                z: p.position.z,
            },
            rotation: p.orientation,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use byteorder::LittleEndian;
    use ros2_client::dds::rustdds::cdr_encoding;

    fn cdr<T: Serialize>(v: &T) -> Vec<u8> {
        cdr_encoding::to_vec::<T, LittleEndian>(v).unwrap()
    }

    #[test]
    fn dds_type_names_follow_ros2s_mangling() {
        for (got, want) in [
            (
                PoseStamped::dds_type_name(),
                "geometry_msgs::msg::dds_::PoseStamped_",
            ),
            (
                PoseArray::dds_type_name(),
                "geometry_msgs::msg::dds_::PoseArray_",
            ),
            (
                TFMessage::dds_type_name(),
                "tf2_msgs::msg::dds_::TFMessage_",
            ),
            (StringMsg::dds_type_name(), "std_msgs::msg::dds_::String_"),
            (
                DiagnosticArray::dds_type_name(),
                "diagnostic_msgs::msg::dds_::DiagnosticArray_",
            ),
        ] {
            assert_eq!(got, want);
        }
    }

    /// The bytes after the encapsulation header, by the XCDR1 rules (each primitive
    /// aligned to its size from the end of that header).
    #[test]
    fn pose_stamped_encodes_as_xcdr1_little_endian() {
        let msg = PoseStamped {
            header: Header {
                stamp: Time { sec: 1, nanosec: 2 },
                frame_id: "ab".into(),
            },
            pose: Pose {
                position: Point {
                    x: 0.5,
                    y: -1.0,
                    z: 2.0,
                },
                orientation: Quaternion::default(),
            },
        };
        let mut want = Vec::new();
        want.extend(1i32.to_le_bytes()); // 0: sec
        want.extend(2u32.to_le_bytes()); // 4: nanosec
        want.extend(3u32.to_le_bytes()); // 8: "ab" + NUL
        want.extend([b'a', b'b', 0, 0]); // 12: padding to 16
        for v in [0.5f64, -1.0, 2.0, 0.0, 0.0, 0.0, 1.0] {
            want.extend(v.to_le_bytes()); // 16..72: aligned to 8
        }
        assert_eq!(cdr(&msg), want);
        let (back, used) =
            cdr_encoding::from_bytes::<PoseStamped, LittleEndian>(&want).expect("decodes");
        assert_eq!((back, used), (msg, want.len()));
    }

    #[test]
    fn an_isometry_is_a_pose_with_xyzw() {
        let x = nalgebra::Isometry3::new(
            nalgebra::Vector3::new(1.0, 2.0, 3.0),
            nalgebra::Vector3::new(0.0, 0.0, core::f64::consts::FRAC_PI_2),
        );
        let p = Pose::from(&x);
        let h = core::f64::consts::FRAC_1_SQRT_2;
        assert_eq!((p.position.x, p.position.y, p.position.z), (1.0, 2.0, 3.0));
        let q = p.orientation;
        assert!(q.x.abs() < 1e-15 && q.y.abs() < 1e-15);
        assert!((q.z - h).abs() < 1e-15 && (q.w - h).abs() < 1e-15);
        assert_eq!(Transform::from(&x).rotation, q);
    }

    #[test]
    fn a_diagnostic_status_level_is_one_byte() {
        let msg = DiagnosticStatus {
            level: level::ERROR,
            name: "n".into(),
            message: String::new(),
            hardware_id: String::new(),
            values: vec![KeyValue {
                key: "k".into(),
                value: "v".into(),
            }],
        };
        let mut want = vec![2u8, 0, 0, 0]; // 0: level, padding to 4
        want.extend(2u32.to_le_bytes()); // 4: "n" + NUL
        want.extend([b'n', 0, 0, 0]); // 8
        want.extend(1u32.to_le_bytes()); // 12: "" (the NUL)
        want.extend([0, 0, 0, 0]); // 16
        want.extend(1u32.to_le_bytes()); // 20: ""
        want.extend([0, 0, 0, 0]); // 24
        want.extend(1u32.to_le_bytes()); // 28: one value
        want.extend(2u32.to_le_bytes()); // 32: "k"
        want.extend([b'k', 0, 0, 0]); // 36
        want.extend(2u32.to_le_bytes()); // 40: "v"
        want.extend([b'v', 0]); // 44
        assert_eq!(cdr(&msg), want);
    }
}
