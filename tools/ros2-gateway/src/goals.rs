//! ROS 2 goal messages → the controller's goal requests (`protocol/RUNTIME.md`, section
//! 11), and the ids they go under. Pure: the node ([`crate::node`]) sends what these make.
//!
//! | topic (under the gateway's namespace) | message | request |
//! |---|---|---|
//! | `goal/pose` | `geometry_msgs/msg/PoseStamped` | one `MoveTo` |
//! | `goal/waypoints` | `geometry_msgs/msg/PoseArray`, 1-16 poses | one `Waypoints` (stopping at each) |
//! | `goal/stream` | `geometry_msgs/msg/PoseStamped` | one `Stream` setpoint (one goal id while the stream lives) |
//! | `goal/command` | `std_msgs/msg/String`: `stop`, `hold`, `cancel`, `cancel <goal_id>` | `Stop`, `Hold`, `Cancel` (of the gateway's newest goal, or the one named) |
//!
//! A pose's frame is its header's `frame_id`: the chain's base link → `Frame::Base` (the
//! pose of the tip in B); the chain's tip link → `Frame::Tool` (a displacement in the tip
//! frame of the controller's current reference pose, x = x_r ⊗ Δx: the identity pose
//! stays, z = 0.05 moves 5 cm along the tool's z). Any other frame is refused here, with
//! the reason, and nothing is sent (the gateway does no tf lookups). Quaternions come in
//! ROS's (x, y, z, w) and go out as the wire's (w, x, y, z); the values (finite, unit
//! norm, the workspace, reachability) are the controller's checks, answered in statuses.

use crate::msg::Pose;
use protocol::client_to_controller::{Frame, GoalKind, GoalPose, GoalRequest, MAX_WAYPOINTS};
use protocol::controller_to_client::GoalStatus;

/// A message the gateway refuses before anything is sent, with why.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// The header's frame is neither the chain's base link nor its tip link.
    #[error(
        "frame_id '{got}' is neither the chain's base link '{base}' (a pose in the base frame) nor its tip link '{tip}' (a displacement in the tip frame); the gateway does not transform between frames"
    )]
    Frame {
        /// The frame that came.
        got: String,
        /// The chain's base link.
        base: String,
        /// The chain's tip link.
        tip: String,
    },
    /// A pose array without poses, or with more than a request carries.
    #[error("a PoseArray of {got} poses, expected 1 to {MAX_WAYPOINTS}")]
    PoseCount {
        /// How many came.
        got: usize,
    },
    /// A command that is not one of the verbs.
    #[error("command '{got}' is not one of: stop, hold, cancel, cancel <goal_id>")]
    Verb {
        /// What came (cut to 64 characters).
        got: String,
    },
    /// `cancel` before the gateway sent any goal.
    #[error("cancel: this gateway has sent no goal yet (name one: cancel <goal_id>)")]
    NothingToCancel,
}

/// The chain's two link names a goal frame may be.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GoalFrames {
    /// The base link: poses in B.
    pub base: String,
    /// The tip link: displacements in the tip frame.
    pub tip: String,
}

impl GoalFrames {
    /// The wire's frame for a header's `frame_id`.
    ///
    /// # Errors
    /// [`Refusal::Frame`].
    pub fn frame(&self, frame_id: &str) -> Result<Frame, Refusal> {
        if frame_id == self.base {
            Ok(Frame::Base)
        } else if frame_id == self.tip {
            Ok(Frame::Tool)
        } else {
            Err(Refusal::Frame {
                got: frame_id.chars().take(64).collect(),
                base: self.base.clone(),
                tip: self.tip.clone(),
            })
        }
    }
}

/// A ROS pose as the wire's: position [m], quaternion (w, x, y, z).
#[must_use]
pub fn goal_pose(p: &Pose) -> GoalPose {
    let (t, q) = (&p.position, &p.orientation);
    GoalPose {
        position: [t.x, t.y, t.z],
        orientation: [q.w, q.x, q.y, q.z],
    }
}

/// A command verb of `goal/command`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verb {
    /// `stop`: decelerate along the path, to rest.
    Stop,
    /// `hold`: the same motion, then hold.
    Hold,
    /// `cancel` (the gateway's newest goal) or `cancel <goal_id>`.
    Cancel(Option<u64>),
}

impl Verb {
    /// Parses a command (surrounding white space and case ignored).
    ///
    /// # Errors
    /// [`Refusal::Verb`].
    pub fn parse(text: &str) -> Result<Self, Refusal> {
        let lower = text.trim().to_ascii_lowercase();
        let mut words = lower.split_whitespace();
        let verb = match (words.next(), words.next(), words.next()) {
            (Some("stop"), None, _) => Some(Self::Stop),
            (Some("hold"), None, _) => Some(Self::Hold),
            (Some("cancel"), None, _) => Some(Self::Cancel(None)),
            (Some("cancel"), Some(id), None) => id
                .parse::<u64>()
                .ok()
                .filter(|&g| g > 0)
                .map(|g| Self::Cancel(Some(g))),
            _ => None,
        };
        verb.ok_or_else(|| Refusal::Verb {
            got: text.chars().take(64).collect(),
        })
    }
}

/// The gateway's goal ids (it is one goal client: 1, 2, … per start) and its stream.
#[derive(Debug)]
pub struct Goals {
    frames: GoalFrames,
    next_id: u64,
    /// The newest goal sent that moves the arm (`MoveTo`, `Waypoints`, a stream).
    newest: Option<u64>,
    /// The live stream: its goal id and frame.
    stream: Option<(u64, Frame)>,
}

impl Goals {
    /// No goal yet.
    #[must_use]
    pub fn new(frames: GoalFrames) -> Self {
        Self {
            frames,
            next_id: 1,
            newest: None,
            stream: None,
        }
    }

    fn take_id(&mut self) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        id
    }

    fn poses(
        &mut self,
        kind: GoalKind,
        frame_id: &str,
        poses: &[Pose],
    ) -> Result<GoalRequest, Refusal> {
        let frame = self.frames.frame(frame_id)?;
        if poses.is_empty() || poses.len() > MAX_WAYPOINTS {
            return Err(Refusal::PoseCount { got: poses.len() });
        }
        let mut r = GoalRequest::zeroed();
        r.kind = kind.into();
        r.frame = frame.into();
        r.pose_count = poses.len() as u32;
        for (slot, p) in r.poses.iter_mut().zip(poses) {
            *slot = goal_pose(p);
        }
        r.goal_id = self.take_id();
        self.newest = Some(r.goal_id);
        // A plan replaces the stream (the controller preempts it).
        self.stream = None;
        Ok(r)
    }

    /// `goal/pose`: a `MoveTo`.
    ///
    /// # Errors
    /// [`Refusal::Frame`].
    pub fn move_to(&mut self, frame_id: &str, pose: &Pose) -> Result<GoalRequest, Refusal> {
        self.poses(GoalKind::MoveTo, frame_id, core::slice::from_ref(pose))
    }

    /// `goal/waypoints`: a `Waypoints` through every pose, stopping at each.
    ///
    /// # Errors
    /// [`Refusal::Frame`], [`Refusal::PoseCount`].
    pub fn waypoints(&mut self, frame_id: &str, poses: &[Pose]) -> Result<GoalRequest, Refusal> {
        self.poses(GoalKind::Waypoints, frame_id, poses)
    }

    /// `goal/stream`: one setpoint, under the live stream's id (a new stream when none
    /// lives, or when the frame changed).
    ///
    /// # Errors
    /// [`Refusal::Frame`].
    pub fn setpoint(&mut self, frame_id: &str, pose: &Pose) -> Result<GoalRequest, Refusal> {
        let frame = self.frames.frame(frame_id)?;
        let id = match self.stream {
            Some((id, f)) if f == frame => id,
            _ => {
                let id = self.take_id();
                self.stream = Some((id, frame));
                id
            }
        };
        self.newest = Some(id);
        let mut r = GoalRequest::zeroed();
        r.kind = GoalKind::Stream.into();
        r.frame = frame.into();
        r.pose_count = 1;
        r.poses[0] = goal_pose(pose);
        r.goal_id = id;
        Ok(r)
    }

    /// `goal/command`.
    ///
    /// # Errors
    /// [`Refusal::Verb`], [`Refusal::NothingToCancel`].
    pub fn command(&mut self, text: &str) -> Result<GoalRequest, Refusal> {
        let mut r = GoalRequest::zeroed();
        match Verb::parse(text)? {
            Verb::Stop => r.kind = GoalKind::Stop.into(),
            Verb::Hold => r.kind = GoalKind::Hold.into(),
            Verb::Cancel(target) => {
                r.kind = GoalKind::Cancel.into();
                r.target_goal = target.or(self.newest).ok_or(Refusal::NothingToCancel)?;
            }
        }
        r.goal_id = self.take_id();
        self.stream = None;
        Ok(r)
    }

    /// Takes a status of this gateway's goals: a final one of the live stream ends it
    /// (the next setpoint starts a new stream).
    pub fn on_status(&mut self, s: &GoalStatus) {
        let done = s.state().is_ok_and(|st| st.is_final());
        if done && self.stream.is_some_and(|(id, _)| id == s.goal_id) {
            self.stream = None;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::{Point, Quaternion};
    use protocol::controller_to_client::GoalState;

    fn goals() -> Goals {
        Goals::new(GoalFrames {
            base: "base".into(),
            tip: "right_hand".into(),
        })
    }

    fn pose(x: f64) -> Pose {
        Pose {
            position: Point { x, y: 0.2, z: 0.3 },
            orientation: Quaternion {
                x: 0.1,
                y: 0.2,
                z: 0.3,
                w: 0.9,
            },
        }
    }

    #[test]
    fn a_pose_in_the_base_or_tip_link_is_a_move_to_in_that_frame() {
        let mut g = goals();
        let mut r = g.move_to("base", &pose(0.5)).unwrap();
        r.client_instance = 1;
        assert_eq!(r.check(), Ok(GoalKind::MoveTo));
        assert_eq!(r.frame(), Ok(Frame::Base));
        assert_eq!(r.poses[0].position, [0.5, 0.2, 0.3]);
        assert_eq!(r.poses[0].orientation, [0.9, 0.1, 0.2, 0.3]);
        let r = g.move_to("right_hand", &pose(0.0)).unwrap();
        assert_eq!(r.frame(), Ok(Frame::Tool));
        assert_eq!(r.goal_id, 2);
    }

    #[test]
    fn another_frame_is_refused_naming_it_and_both_accepted_ones() {
        let mut g = goals();
        let e = g.move_to("world", &pose(0.5)).unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("'world'") && text.contains("'base'") && text.contains("'right_hand'"),
            "{text}"
        );
        // Nothing was numbered.
        assert_eq!(g.move_to("base", &pose(0.5)).unwrap().goal_id, 1);
    }

    #[test]
    fn waypoints_carry_one_to_sixteen_poses() {
        let mut g = goals();
        let mut r = g.waypoints("base", &[pose(0.1), pose(0.2)]).unwrap();
        r.client_instance = 1;
        assert_eq!(r.check(), Ok(GoalKind::Waypoints));
        assert_eq!(r.pose_count, 2);
        assert_eq!(r.poses[1].position[0], 0.2);
        assert_eq!(g.waypoints("base", &[]), Err(Refusal::PoseCount { got: 0 }));
        assert_eq!(
            g.waypoints("base", &[pose(0.0); 17]),
            Err(Refusal::PoseCount { got: 17 })
        );
    }

    #[test]
    fn a_stream_keeps_its_id_until_its_final_status_or_another_goal() {
        let mut g = goals();
        let a = g.setpoint("base", &pose(0.1)).unwrap();
        let b = g.setpoint("base", &pose(0.2)).unwrap();
        assert_eq!((a.goal_id, b.goal_id), (1, 1));
        assert_eq!(GoalKind::try_from(a.kind), Ok(GoalKind::Stream));
        // Another frame: another stream.
        assert_eq!(g.setpoint("right_hand", &pose(0.0)).unwrap().goal_id, 2);
        let mut s = GoalStatus::zeroed();
        s.goal_id = 2;
        s.state = GoalState::Active.into();
        g.on_status(&s);
        assert_eq!(g.setpoint("right_hand", &pose(0.0)).unwrap().goal_id, 2);
        s.state = GoalState::Aborted.into();
        g.on_status(&s);
        assert_eq!(g.setpoint("right_hand", &pose(0.0)).unwrap().goal_id, 3);
        g.move_to("base", &pose(0.0)).unwrap();
        assert_eq!(g.setpoint("right_hand", &pose(0.0)).unwrap().goal_id, 5);
    }

    #[test]
    fn commands_are_stop_hold_and_cancel_of_the_newest_or_a_named_goal() {
        let mut g = goals();
        assert_eq!(g.command("cancel"), Err(Refusal::NothingToCancel));
        let stop = g.command(" Stop\n").unwrap();
        assert_eq!(GoalKind::try_from(stop.kind), Ok(GoalKind::Stop));
        assert_eq!(
            GoalKind::try_from(g.command("hold").unwrap().kind),
            Ok(GoalKind::Hold)
        );
        let moved = g.move_to("base", &pose(0.0)).unwrap().goal_id;
        let c = g.command("cancel").unwrap();
        assert_eq!(
            (GoalKind::try_from(c.kind), c.target_goal),
            (Ok(GoalKind::Cancel), moved)
        );
        assert_eq!(g.command("cancel 7").unwrap().target_goal, 7);
        for bad in ["", "go", "cancel 0", "cancel x", "stop now"] {
            assert!(
                matches!(g.command(bad), Err(Refusal::Verb { .. })),
                "{bad:?}"
            );
        }
    }
}
