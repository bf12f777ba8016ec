//! The ROS 2 message types the bridge uses, as plain serde structs in the field order of
//! their `.msg` definitions (which is their CDR layout), for any crate that talks to a
//! ROS 2 system through `ros2-client` (the bridge; a gateway publishing `/tf` and
//! diagnostics can add its types here).
//!
//! On the wire (what rmw_cyclonedds_cpp and rmw_fastrtps_cpp send, and what a DDS peer
//! must match): topic `rt/<name>`, type name `<package>::msg::dds_::<Type>_`
//! ([`RosMessage::type_name`]), XCDR1 little-endian after the 4-byte encapsulation header
//! `00 01 00 00` (RustDDS's `CDR_LE`). XCDR1 aligns each primitive to its own size
//! counted from the end of that header; a string is a `u32` length including its NUL,
//! the bytes and the NUL; a sequence a `u32` count and its elements.

use ros2_client::{Message, MessageTypeName};
use serde::{Deserialize, Serialize};

/// A ROS 2 message type: its package and name, for topic creation and for peers.
pub trait RosMessage: Message {
    /// The package, e.g. `sensor_msgs`.
    const PACKAGE: &'static str;
    /// The type, e.g. `JointState`.
    const NAME: &'static str;

    /// `ros2-client`'s name of the type.
    #[must_use]
    fn type_name() -> MessageTypeName {
        MessageTypeName::new(Self::PACKAGE, Self::NAME)
    }

    /// The DDS type name peers match: `<package>::msg::dds_::<Type>_`.
    #[must_use]
    fn dds_type_name() -> String {
        Self::type_name().dds_msg_type()
    }
}

/// `builtin_interfaces/msg/Time`: seconds and nanoseconds since the epoch of the sender's
/// clock (ROS time: the system clock, or `/clock` in simulation).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds [s].
    pub sec: i32,
    /// Nanoseconds within the second, 0..1e9 [ns].
    pub nanosec: u32,
}

impl Time {
    /// The time in ns (negative seconds saturate at 0).
    #[must_use]
    pub fn as_ns(&self) -> u64 {
        u64::try_from(self.sec)
            .unwrap_or(0)
            .saturating_mul(1_000_000_000)
            .saturating_add(u64::from(self.nanosec))
    }

    /// `ns` since the epoch as a ROS time (seconds saturate at `i32::MAX`).
    #[must_use]
    pub fn from_ns(ns: u64) -> Self {
        Self {
            sec: i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX),
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    /// When the data was taken.
    pub stamp: Time,
    /// The frame the data is in (empty for joint states).
    pub frame_id: String,
}

/// `sensor_msgs/msg/JointState`: per joint, by name, in the publisher's order. Position
/// [rad or m], velocity [rad/s or m/s] and effort [N·m or N] are each empty or one per
/// name (ros2_control's `joint_state_broadcaster` fills what the joints' state interfaces
/// have).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// Stamp of the measurement.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions.
    pub position: Vec<f64>,
    /// Velocities.
    pub velocity: Vec<f64>,
    /// Efforts.
    pub effort: Vec<f64>,
}

impl Message for JointState {}
impl RosMessage for JointState {
    const PACKAGE: &'static str = "sensor_msgs";
    const NAME: &'static str = "JointState";
}

/// `std_msgs/msg/MultiArrayDimension`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    /// Label of the dimension.
    pub label: String,
    /// Its size.
    pub size: u32,
    /// Its stride.
    pub stride: u32,
}

/// `std_msgs/msg/MultiArrayLayout`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    /// Dimensions (empty: a plain vector, what ros2_control's forward controllers take).
    pub dim: Vec<MultiArrayDimension>,
    /// Offset of the first element in `data`.
    pub data_offset: u32,
}

/// `std_msgs/msg/Float64MultiArray`: what an effort `forward_command_controller` takes on
/// `/<controller>/commands`, one value per configured joint in its `joints` order
/// [N·m or N].
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64MultiArray {
    /// The layout (empty dimensions for a vector).
    pub layout: MultiArrayLayout,
    /// The values.
    pub data: Vec<f64>,
}

impl Float64MultiArray {
    /// A plain vector of `data` (empty layout).
    #[must_use]
    pub fn vector(data: Vec<f64>) -> Self {
        Self {
            layout: MultiArrayLayout::default(),
            data,
        }
    }
}

impl Message for Float64MultiArray {}
impl RosMessage for Float64MultiArray {
    const PACKAGE: &'static str = "std_msgs";
    const NAME: &'static str = "Float64MultiArray";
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
        assert_eq!(
            JointState::dds_type_name(),
            "sensor_msgs::msg::dds_::JointState_"
        );
        assert_eq!(
            Float64MultiArray::dds_type_name(),
            "std_msgs::msg::dds_::Float64MultiArray_"
        );
    }

    /// The bytes after the encapsulation header, worked out by hand from the XCDR1 rules
    /// (module docs).
    #[test]
    fn joint_state_encodes_as_xcdr1_little_endian() {
        let msg = JointState {
            header: Header {
                stamp: Time { sec: 2, nanosec: 5 },
                frame_id: String::new(),
            },
            name: vec!["a".into()],
            position: vec![1.0],
            velocity: vec![],
            effort: vec![],
        };
        let mut want = Vec::new();
        want.extend(2i32.to_le_bytes()); // 0: sec
        want.extend(5u32.to_le_bytes()); // 4: nanosec
        want.extend(1u32.to_le_bytes()); // 8: frame_id length (the NUL)
        want.extend([0, 0, 0, 0]); // 12: NUL, padding to 4
        want.extend(1u32.to_le_bytes()); // 16: one name
        want.extend(2u32.to_le_bytes()); // 20: "a" + NUL
        want.extend([b'a', 0, 0, 0]); // 24: padding to 4
        want.extend(1u32.to_le_bytes()); // 28: one position
        want.extend(1.0f64.to_le_bytes()); // 32: aligned to 8 already
        want.extend(0u32.to_le_bytes()); // 40: no velocity
        want.extend(0u32.to_le_bytes()); // 44: no effort
        assert_eq!(cdr(&msg), want);
        let (back, used) =
            cdr_encoding::from_bytes::<JointState, LittleEndian>(&want).expect("decodes");
        assert_eq!((back, used), (msg, want.len()));
    }

    #[test]
    fn float64_multi_array_aligns_its_doubles_to_eight() {
        let msg = Float64MultiArray::vector(vec![0.5, -2.0]);
        let mut want = Vec::new();
        want.extend(0u32.to_le_bytes()); // 0: no dimensions
        want.extend(0u32.to_le_bytes()); // 4: data_offset
        want.extend(2u32.to_le_bytes()); // 8: two values
        want.extend([0; 4]); // 12: padding to 8
        want.extend(0.5f64.to_le_bytes()); // 16
        want.extend((-2.0f64).to_le_bytes()); // 24
        assert_eq!(cdr(&msg), want);
    }

    #[test]
    fn time_converts_to_and_from_ns() {
        let t = Time::from_ns(3_000_000_007);
        assert_eq!(t, Time { sec: 3, nanosec: 7 });
        assert_eq!(t.as_ns(), 3_000_000_007);
        assert_eq!(
            Time {
                sec: -1,
                nanosec: 9
            }
            .as_ns(),
            9
        );
    }
}
