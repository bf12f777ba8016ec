//! The goal the controller follows, as the monitor sees it: from the controller's goal
//! statuses (`<prefix>/goal_status`, `protocol/RUNTIME.md`, section 11), subscribed as any
//! observer, read-only. Shown in the live view beside the loop's figures: the active goal
//! (id, client, kind, state, progress and remaining time) and the last one that ended.

use protocol::client_to_controller::GoalKind;
use protocol::controller_to_client::{GoalState, GoalStatus};
use std::fmt::Write;

/// What the goal statuses said so far.
#[derive(Debug, Default, Clone)]
pub struct GoalView {
    /// The newest status of the goal that is accepted or active, if one is.
    pub active: Option<GoalStatus>,
    /// The newest final status (reached, rejected, preempted, canceled, aborted).
    pub last: Option<GoalStatus>,
    /// Setpoints of the active stream refused.
    pub refused: u64,
    /// Statuses received.
    pub received: u64,
}

fn same_goal(a: &GoalStatus, b: &GoalStatus) -> bool {
    (a.client_instance, a.goal_id) == (b.client_instance, b.goal_id)
}

impl GoalView {
    /// Takes one status (one of an unknown state is counted only).
    pub fn on_status(&mut self, s: &GoalStatus) {
        self.received += 1;
        let Ok(state) = s.state() else { return };
        if state == GoalState::SetpointRefused {
            self.refused += 1;
        } else if state.is_final() {
            if self.active.as_ref().is_some_and(|a| same_goal(a, s)) {
                self.active = None;
            }
            self.last = Some(*s);
        } else {
            if !self.active.as_ref().is_some_and(|a| same_goal(a, s)) {
                self.refused = 0;
            }
            self.active = Some(*s);
        }
    }

    /// The active goal in words: `#ID kind state …` (`none` without one).
    #[must_use]
    pub fn active_text(&self) -> String {
        let Some(s) = &self.active else {
            return "none".into();
        };
        let mut out = head(s);
        if s.kind == GoalKind::Stream as u32 {
            let _ = write!(out, ", {} setpoints refused", self.refused);
        } else if s.remaining_s.is_finite() && s.duration_s > 0.0 {
            let _ = write!(
                out,
                " {:.0}%, {:.2} s left of {:.2} s",
                100.0 * s.progress,
                s.remaining_s,
                s.duration_s
            );
        }
        if s.waypoint > 0 {
            let _ = write!(out, ", waypoint {}", s.waypoint);
        }
        out
    }

    /// The active goal, or without one `none, last #ID kind state (reason)`: for one line.
    #[must_use]
    pub fn short_text(&self) -> String {
        match (&self.active, &self.last) {
            (None, Some(s)) => {
                let mut out = format!("none, last {}", head(s));
                if let Ok(Some(r)) = s.reason() {
                    let _ = write!(out, " ({})", r.name());
                }
                out
            }
            _ => self.active_text(),
        }
    }

    /// The last goal that ended, in words (`none` yet).
    #[must_use]
    pub fn last_text(&self) -> String {
        let Some(s) = &self.last else {
            return "none".into();
        };
        let mut out = head(s);
        let _ = write!(out, " at t = {:.3} s", s.time_s);
        if let Ok(Some(r)) = s.reason() {
            let _ = write!(out, " ({}: {})", r.name(), s.message());
        }
        out
    }
}

/// `#ID (client 0x…) kind state`.
fn head(s: &GoalStatus) -> String {
    let kind = GoalKind::try_from(s.kind).map_or("unknown", GoalKind::name);
    let state = s.state().map_or("unknown", GoalState::name);
    format!(
        "#{} (client {:#x}) {kind} {state}",
        s.goal_id, s.client_instance
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn status(goal: u64, kind: GoalKind, state: GoalState) -> GoalStatus {
        let mut s = GoalStatus::zeroed();
        s.client_instance = 0xab;
        s.goal_id = goal;
        s.kind = kind.into();
        s.state = state.into();
        s
    }

    #[test]
    fn the_active_goal_and_the_last_result_follow_the_statuses() {
        let mut v = GoalView::default();
        assert_eq!(
            (v.active_text(), v.last_text()),
            ("none".into(), "none".into())
        );
        let mut a = status(3, GoalKind::MoveTo, GoalState::Active);
        (a.progress, a.remaining_s, a.duration_s) = (0.4, 1.2, 2.0);
        v.on_status(&a);
        assert_eq!(
            v.active_text(),
            "#3 (client 0xab) MoveTo Active 40%, 1.20 s left of 2.00 s"
        );
        let mut r = status(3, GoalKind::MoveTo, GoalState::Reached);
        r.time_s = 4.5;
        v.on_status(&r);
        assert_eq!(v.active_text(), "none");
        assert_eq!(
            v.last_text(),
            "#3 (client 0xab) MoveTo Reached at t = 4.500 s"
        );
        v.on_status(&status(4, GoalKind::Stream, GoalState::Active));
        v.on_status(&status(4, GoalKind::Stream, GoalState::SetpointRefused));
        assert_eq!(
            v.active_text(),
            "#4 (client 0xab) Stream Active, 1 setpoints refused"
        );
        assert_eq!(v.received, 4);
    }
}
