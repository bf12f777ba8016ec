//! Recordings in MCAP (<https://mcap.dev>), the format rosbag2, Foxglove and PlotJuggler
//! read: every message JSON-encoded with a JSON schema (`jsonschema`), so a viewer needs
//! no plugin, the poses under Foxglove's well-known schema names.
//!
//! | topic | schema | per | what |
//! |---|---|---|---|
//! | [`JOINT_STATES`] | `sensor_msgs/msg/JointState` (its fields, as JSON) | row | measured q [rad or m], q̇ [rad/s or m/s]; `header.stamp` the row's time |
//! | [`COMMAND`] | `rac.TorqueCommand` | row | τ [N·m or N] (controller: commanded; plant: applied), the saturation bits and the saturated joints' names, the state's `state_sequence`, the row's time `t` [s] exactly (the stamps are whole nanoseconds) |
//! | [`CONTACT`] | `rac.Contact` | row | whether the arm touched something over the period the row's state ends (`contact`) and the largest contact force on it then (`force_n` [N], 0 without): the state's `CONTACT` flag and `contact_force` (`protocol/RUNTIME.md`) |
//! | [`TF`] | `foxglove.FrameTransforms` | tick | base → `tip_desired`, base → `tip_actual` (base: the chain's base link, [`BASE_FRAME`] without one), and every joint of the chain: its parent link → its child link at the row's q (`tf`) |
//! | [`TF_STATIC`] | `foxglove.FrameTransforms` | once | every other URDF joint (fixed, or off the chain and locked at 0): parent link → child link, stamped 0 |
//! | [`TIP_DESIRED`], [`TIP_ACTUAL`] | `foxglove.PoseInFrame` | tick | the tip poses in `base` [m] |
//! | [`TIP_TWIST`] | `rac.TipTwist` | tick | desired and measured tip-point twists (angular [rad/s], linear [m/s], base frame) |
//! | [`TRACKING`] | `rac.TrackingError` | tick | p_d − p_c [m], rotation vector of q_d·q_c* [rad], velocity errors, their norms |
//! | [`TIMING`] | `rac.TickTiming` | tick | wake-up lateness, compute, state age, state → torque [ns] |
//! | [`EVENTS`] | `foxglove.Log` | event | lifecycle changes, faults, the stop; contact (name `contact`): a plant's where contact begins and ends, naming the two parts that touch and the strongest force, a controller's warnings of its contact policy |
//! | [`TELEMETRY`] | `rac.Telemetry` | 10 Hz | the counters, contact (ticks, force now and largest [N]) and latency percentiles the monitor sees |
//! | [`ROBOT_DESCRIPTION`] | `std_msgs/msg/String` | once | the URDF |
//! | [`APPLIED`](crate::goals::APPLIED) | `rac.GoalApplied` | goal | a goal the loop applied: its tick's `t` [s], its latency [ns], the resolved request ([`crate::goals`]) |
//! | [`STATUS`](crate::goals::STATUS) | `rac.GoalStatus` | status | a goal status the controller published (every field of `GoalStatus`) |
//!
//! "tick" rows are a controller's ([`Columns::Tracking`](crate::Columns::Tracking)); a plant's rows have the first
//! three topics only, and a plant's recording has [`EVENTS`] too (contact only). A file
//! without [`CONTACT`] (written before it existed) reads with no contact in its rows.
//! Every message's `log_time` and `publish_time` are the row's time `t`
//! [ns] on the run's clock (t = 0 at the first tick), so two lockstep runs of one scenario
//! give the same messages on every topic but [`TIMING`] and [`TELEMETRY`], whose figures
//! are wall-clock times (how long a tick took, latency percentiles); its `sequence` is
//! the row's index, on every per-row topic. The `rac`
//! metadata record holds the header ([`Header::metadata`](crate::Header::metadata), `joints` as a JSON array,
//! `columns`); attachments hold the URDF and the scenario.
//!
//! Numbers are written as Rust's `{:e}` (shortest round-trip) and read back with
//! `serde_json`'s exact parser, so a value read equals the value written, bit for bit
//! (what `rac replay` needs); a non-finite value is `null`. Chunks are uncompressed (no C
//! library to build) and closed at least every [`CHUNK_PERIOD`], so a process killed
//! mid-run leaves a file readable up to its last closed chunk.
//!
//! Reading treats the file as untrusted ([`read`], [`read_prefix`]): every length is
//! checked against the bytes that remain before anything is sliced or allocated; every
//! CRC is checked (each chunk's before its records are used, each attachment's, the data
//! section's, the summary's); the summary's indexes and statistics, the message indexes
//! and the chunks' time ranges are checked against the records they describe; each
//! message against what its topic holds (a row's messages whole and in order, one per
//! topic, their sequences, stamps and log times the row's, every value finite). The first
//! problem is a [`Damage`] at its byte offset: [`read`] refuses the file, [`read_prefix`]
//! keeps the whole rows before it (never a partial row) and says where and why it
//! stopped.

mod bytes;
mod file;
mod read;
mod schema;
mod summary;
mod write;

pub use crate::Damage;
pub use read::{Counters, Recorded, read, read_prefix};
pub(crate) use write::McapSink;

use schema::schemas;
use std::time::Duration;

/// Measured joint state, per row.
pub const JOINT_STATES: &str = "/joint_states";
/// Torque command (or applied torque), per row.
pub const COMMAND: &str = "/command";
/// Contact of the arm, per row.
pub const CONTACT: &str = "/contact";
/// The tip frames and the chain's links, per tick.
pub const TF: &str = "/tf";
/// The URDF's constant link transforms, once.
pub const TF_STATIC: &str = "/tf_static";
/// Desired tip pose, per tick.
pub const TIP_DESIRED: &str = "/tip/desired";
/// Measured tip pose, per tick.
pub const TIP_ACTUAL: &str = "/tip/actual";
/// Tip twists, per tick.
pub const TIP_TWIST: &str = "/tip/twist";
/// Tracking errors, per tick.
pub const TRACKING: &str = "/tracking";
/// Loop timings, per tick.
pub const TIMING: &str = "/timing";
/// Lifecycle changes, faults, the stop.
pub const EVENTS: &str = "/events";
/// Telemetry, as published.
pub const TELEMETRY: &str = "/telemetry";
/// The URDF, once.
pub const ROBOT_DESCRIPTION: &str = "/robot_description";

/// A chunk is closed (written whole) at least this often.
pub const CHUNK_PERIOD: Duration = Duration::from_millis(500);

/// The frame the poses are in when the header names no base link (metadata
/// `robot_base`).
pub const BASE_FRAME: &str = "base";

/// The media type of a URDF attachment (its text is also the [`ROBOT_DESCRIPTION`]).
pub const URDF_MEDIA_TYPE: &str = "application/xml";

#[cfg(test)]
mod tests;
