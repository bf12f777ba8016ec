//! The QoS of each topic the gateway uses, after what the ROS 2 side it talks to creates
//! (`plant/ros2/ROS2.md`, "The controller as a ROS 2 node", lists them):
//!
//! - [`GOALS`], the readers of `goal/pose`, `goal/waypoints`, `goal/command`: RELIABLE,
//!   KEEP_LAST 10, VOLATILE, rclcpp's and rclpy's default (`QoS(10)`), what
//!   `ros2 topic pub` and rviz2's goal tool publish with; a RELIABLE reader matches only a
//!   RELIABLE writer, and a goal is worth a retransmission;
//! - [`STREAM`], the reader of `goal/stream`: BEST_EFFORT, KEEP_LAST 1, VOLATILE (a
//!   stream is newest-wins; it matches a RELIABLE or BEST_EFFORT writer, e.g.
//!   `SensorDataQoS`);
//! - [`STATUS`], the writer of `goal/status`: RELIABLE, KEEP_LAST 32, TRANSIENT_LOCAL,
//!   like a ROS 2 action's `_action/status` (`rcl_action_qos_profile_status_default`:
//!   RELIABLE, TRANSIENT_LOCAL): a client that subscribes late still gets the last ones;
//! - [`TF`], the writer of `/tf`: tf2's `DynamicBroadcasterQoS` (RELIABLE, KEEP_LAST 100,
//!   VOLATILE);
//! - [`TF_STATIC`], the writer of `/tf_static`: tf2's `StaticBroadcasterQoS` (RELIABLE,
//!   KEEP_LAST 1, TRANSIENT_LOCAL): sent once, kept for late listeners;
//! - [`OUT`], the writers of the tip's poses, the tracking error and `/diagnostics`:
//!   RELIABLE, KEEP_LAST 10, VOLATILE, the default publisher QoS (matches rviz2's and
//!   `ros2 topic echo`'s default readers).
//!
//! Every RELIABLE writer fails a write rather than block when its window is full.

use ros2_client::QosProfile;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};

const RELIABLE: Reliability = Reliability::Reliable {
    when_full: WhenFull::Fail,
};

const fn profile(reliability: Reliability, durability: Durability, depth: usize) -> QosProfile {
    QosProfile::subscription_default()
        .reliability(reliability)
        .durability(durability)
        .history(History::KeepLast { depth })
}

/// Goal readers: reliable, keep last 10, volatile.
pub const GOALS: QosProfile = profile(RELIABLE, Durability::Volatile, 10);
/// The stream reader: best effort, keep last 1, volatile.
pub const STREAM: QosProfile = profile(Reliability::BestEffort, Durability::Volatile, 1);
/// The status writer: reliable, keep last 32, transient local.
pub const STATUS: QosProfile = profile(RELIABLE, Durability::TransientLocal, 32);
/// `/tf`: reliable, keep last 100, volatile.
pub const TF: QosProfile = profile(RELIABLE, Durability::Volatile, 100);
/// `/tf_static`: reliable, keep last 1, transient local.
pub const TF_STATIC: QosProfile = profile(RELIABLE, Durability::TransientLocal, 1);
/// Poses, tracking error, diagnostics: reliable, keep last 10, volatile.
pub const OUT: QosProfile = profile(RELIABLE, Durability::Volatile, 10);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_profiles_are_what_the_docs_say() {
        let want = [
            (&GOALS, true, false, 10),
            (&STREAM, false, false, 1),
            (&STATUS, true, true, 32),
            (&TF, true, false, 100),
            (&TF_STATIC, true, true, 1),
            (&OUT, true, false, 10),
        ];
        for (q, reliable, transient, depth) in want {
            assert_eq!(
                matches!(q.reliability, Reliability::Reliable { .. }),
                reliable
            );
            assert_eq!(q.durability == Durability::TransientLocal, transient);
            assert_eq!(q.history, History::KeepLast { depth });
            assert_eq!(q.deadline, None);
        }
    }
}
