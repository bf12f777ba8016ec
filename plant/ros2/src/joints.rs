//! The chain's joints in a robot's joint states: [`Mapper`] picks them by name (any
//! order, other joints ignored, a missing one a fault) into a fixed-size [`Sample`] in
//! chain order; [`code`] names the bridge's fault codes.

use crate::msg::JointState;

/// [`plant::driver::DriverFault::Hardware`] codes of the ROS 2 bridge.
pub mod code {
    /// A joint state lacked some of the chain's joints.
    pub const MISSING_JOINTS: u32 = 1;
    /// A joint state had a non-finite position or velocity.
    pub const NON_FINITE: u32 = 2;
    /// A joint state without one position and one velocity per name.
    pub const BAD_MESSAGE: u32 = 3;
    /// Torque mode was requested with the arm away from the scenario's q₀.
    pub const START_POSE: u32 = 4;
    /// Joint states silent for `lost_timeout_s`: the robot is lost.
    pub const ROBOT_LOST: u32 = 5;
}

/// One joint-state sample of the chain's joints, in chain order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample<const N: usize> {
    /// 1, 2, … per message of ours (0: none yet).
    pub seq: u64,
    /// When the receiver had taken it (CLOCK_MONOTONIC) [ns].
    pub rx_ns: u64,
    /// Its header stamp (the robot's ROS time) [ns]; 0 if unset.
    pub stamp_ns: u64,
    /// Positions [rad or m].
    pub q: [f64; N],
    /// Velocities [rad/s or m/s].
    pub qd: [f64; N],
    /// Efforts [N·m or N] if `has_effort`.
    pub effort: [f64; N],
    /// The message had one effort per name.
    pub has_effort: bool,
    /// 0, or a [`code`].
    pub fault: u32,
}

impl<const N: usize> Sample<N> {
    /// No sample.
    pub const NONE: Self = Self {
        seq: 0,
        rx_ns: 0,
        stamp_ns: 0,
        q: [0.0; N],
        qd: [0.0; N],
        effort: [0.0; N],
        has_effort: false,
        fault: 0,
    };
}

/// Picks the chain's joints out of joint states by name. Allocates only when the
/// message's names change.
#[derive(Clone, Debug)]
pub struct Mapper<const N: usize> {
    want: Vec<String>,
    names: Vec<String>,
    index: [Option<usize>; N],
}

impl<const N: usize> Mapper<N> {
    /// For the chain's joint names, base first (N of them).
    #[must_use]
    pub fn new(want: &[String]) -> Self {
        assert_eq!(want.len(), N, "one name per joint");
        Self {
            want: want.to_vec(),
            names: Vec::new(),
            index: [None; N],
        }
    }

    /// The chain's joints of `msg` (sequence number `seq`, taken at `rx_ns`): `None` if
    /// it names none of them (another publisher's joints); a sample with
    /// [`Sample::fault`] set if it names some but not all, lacks positions or velocities,
    /// or has a non-finite one.
    pub fn map(&mut self, msg: &JointState, seq: u64, rx_ns: u64) -> Option<Sample<N>> {
        if msg.name != self.names {
            self.names.clone_from(&msg.name);
            for (i, want) in self.want.iter().enumerate() {
                self.index[i] = msg.name.iter().position(|n| n == want);
            }
        }
        let found = self.index.iter().filter(|i| i.is_some()).count();
        if found == 0 {
            return None;
        }
        let mut s = Sample {
            seq,
            rx_ns,
            stamp_ns: msg.header.stamp.as_ns(),
            ..Sample::NONE
        };
        let n = msg.name.len();
        if found < N {
            s.fault = code::MISSING_JOINTS;
        } else if msg.position.len() != n || msg.velocity.len() != n {
            s.fault = code::BAD_MESSAGE;
        } else {
            s.has_effort = msg.effort.len() == n;
            for (i, k) in self.index.iter().enumerate() {
                let k = k.unwrap_or(0);
                s.q[i] = msg.position[k];
                s.qd[i] = msg.velocity[k];
                if s.has_effort {
                    s.effort[i] = msg.effort[k];
                }
            }
            if !s.q.iter().chain(&s.qd).all(|v| v.is_finite()) {
                s.fault = code::NON_FINITE;
            }
        }
        Some(s)
    }

    /// The chain's joints that the last message did not name.
    #[must_use]
    pub fn missing(&self) -> Vec<String> {
        self.want
            .iter()
            .zip(&self.index)
            .filter(|(_, i)| i.is_none())
            .map(|(n, _)| n.clone())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{Header, Time};

    fn names(n: &[&str]) -> Vec<String> {
        n.iter().map(|s| (*s).to_owned()).collect()
    }

    fn msg(n: &[&str], q: &[f64], qd: &[f64]) -> JointState {
        JointState {
            header: Header {
                stamp: Time { sec: 1, nanosec: 2 },
                frame_id: String::new(),
            },
            name: names(n),
            position: q.to_vec(),
            velocity: qd.to_vec(),
            effort: vec![],
        }
    }

    #[test]
    fn joints_are_picked_by_name_in_any_order_extra_ones_ignored() {
        let mut m = Mapper::<3>::new(&names(&["a", "b", "c"]));
        let s = m
            .map(
                &msg(
                    &["finger", "c", "a", "b"],
                    &[9.0, 3.0, 1.0, 2.0],
                    &[-9.0, -3.0, -1.0, -2.0],
                ),
                7,
                11,
            )
            .unwrap();
        assert_eq!((s.seq, s.rx_ns, s.fault), (7, 11, 0));
        assert_eq!(s.q, [1.0, 2.0, 3.0]);
        assert_eq!(s.qd, [-1.0, -2.0, -3.0]);
        assert_eq!(s.stamp_ns, 1_000_000_002);
        assert!(!s.has_effort);
        // Another order next time: remapped.
        let s = m
            .map(&msg(&["b", "a", "c"], &[2.0, 1.0, 3.0], &[0.0; 3]), 8, 12)
            .unwrap();
        assert_eq!(s.q, [1.0, 2.0, 3.0]);
    }

    #[test]
    fn another_publishers_joints_are_not_ours_and_partial_ones_are_faults() {
        let mut m = Mapper::<2>::new(&names(&["a", "b"]));
        assert_eq!(m.map(&msg(&["x"], &[0.0], &[0.0]), 1, 1), None);
        let s = m
            .map(&msg(&["x", "b"], &[0.0; 2], &[0.0; 2]), 1, 1)
            .unwrap();
        assert_eq!(s.fault, code::MISSING_JOINTS);
        assert_eq!(m.missing(), names(&["a"]));
        let s = m.map(&msg(&["a", "b"], &[0.0; 2], &[]), 2, 2).unwrap();
        assert_eq!(s.fault, code::BAD_MESSAGE);
        let s = m
            .map(&msg(&["a", "b"], &[0.0, f64::NAN], &[0.0; 2]), 3, 3)
            .unwrap();
        assert_eq!(s.fault, code::NON_FINITE);
        let mut with_effort = msg(&["b", "a"], &[0.0; 2], &[0.0; 2]);
        with_effort.effort = vec![5.0, 4.0];
        let s = m.map(&with_effort, 4, 4).unwrap();
        assert!(s.has_effort);
        assert_eq!(s.effort, [4.0, 5.0]);
    }
}
