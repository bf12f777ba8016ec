//! The QoS of each topic the bridge uses, chosen to match what ros2_control's side
//! creates (sources in `ROS2.md`, "Messages and QoS"):
//!
//! - `joint_state_broadcaster` publishes `joint_states` with `rclcpp::SystemDefaultsQoS()`
//!   (ros2_controllers, `joint_state_broadcaster/src/joint_state_broadcaster.cpp`);
//! - the `forward_command_controller` subscribes `~/commands` with
//!   `rclcpp::SystemDefaultsQoS()` (`forward_command_controller/src/forward_controllers_base.cpp`,
//!   `on_configure`).
//!
//! `SystemDefaultsQoS` is `rmw_qos_profile_system_default`: every policy "system default",
//! which each rmw turns into its DDS's own: rmw_cyclonedds_cpp into RELIABLE, KEEP_LAST 1,
//! VOLATILE for readers and writers alike (`create_readwrite_qos` in `rmw_node.cpp`);
//! rmw_fastrtps_cpp leaves Fast DDS's defaults (documented: RELIABLE writers, BEST_EFFORT readers,
//! KEEP_LAST 1). The bridge's ends are chosen to match either:
//!
//! - [`JOINT_STATES`], the reader: BEST_EFFORT (matches a RELIABLE or BEST_EFFORT writer;
//!   a lost state is not worth a retransmission that arrives after the next one),
//!   KEEP_LAST 1 (only the newest state matters), VOLATILE;
//! - [`COMMANDS`], the writer: RELIABLE (a RELIABLE reader, Cyclone's system default,
//!   matches only a RELIABLE writer; a BEST_EFFORT reader takes it too), KEEP_LAST 1 (a
//!   retransmission carries only the newest effort), VOLATILE, and never blocking the
//!   writer thread when the send window is full.

use ros2_client::QosProfile;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};

/// The `joint_states` subscription: best effort, keep last 1, volatile.
pub const JOINT_STATES: QosProfile = QosProfile::subscription_default()
    .reliability(Reliability::BestEffort)
    .durability(Durability::Volatile)
    .history(History::KeepLast { depth: 1 });

/// The effort command publisher: reliable (never blocking), keep last 1, volatile.
pub const COMMANDS: QosProfile = QosProfile::subscription_default()
    .reliability(Reliability::Reliable {
        when_full: WhenFull::Fail,
    })
    .durability(Durability::Volatile)
    .history(History::KeepLast { depth: 1 });

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_profiles_are_what_the_docs_say() {
        assert_eq!(JOINT_STATES.reliability, Reliability::BestEffort);
        assert!(matches!(COMMANDS.reliability, Reliability::Reliable { .. }));
        for q in [&JOINT_STATES, &COMMANDS] {
            assert_eq!(q.history, History::KeepLast { depth: 1 });
            assert_eq!(q.durability, Durability::Volatile);
            assert_eq!(q.deadline, None);
        }
    }
}
