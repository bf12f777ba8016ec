//! The plant's command authority, safe-state rules and command watchdog
//! (`protocol/RUNTIME.md`, "Authority" and "Faults and safe states"), as a pure state
//! machine: commands (with the publisher that sent them) and loop iterations in, the phase,
//! the torque to apply and the wire fields out. No I/O, no clock, no allocation; the
//! protocol side ([`crate::endpoint`]) drives the [`Driver`](crate::driver::Driver) from
//! its answers.
//!
//! - **Sessions.** The plant obeys one controller at a time: the one that claimed the
//!   current session. Without a session it offers a token (`session_offer`, new for every
//!   session); a controller claims it with a valid `Torque` command that carries
//!   `REQUEST_LEAVE_SAFE_STATE` and the offered token in `session`. The claim is applied,
//!   and from then on only commands of that session — the same iceoryx2 publisher, the
//!   same `controller_instance`, the same `session` token — are considered. Any other
//!   command is ignored and counted ([`Supervisor::foreign`]).
//! - A session ends when the plant enters its safe state (a fault, the watchdog, a
//!   `SafeStop`) or holds on request (`Hold`, how a controller ends a run); a new token is
//!   then offered. So after a controller dies nothing leaves the safe state until a
//!   controller claims the new session: stray or stale commands never move the arm.
//! - Start: [`Phase::Safe`] with no fault ("waiting for a controller").
//! - A session's command is *fresh* if its sequence grew; sequence 0 or a sequence that
//!   did not grow is [`FaultFlags::SEQUENCE_ERROR`].
//! - A fresh command is *valid* if its joint count is the plant's
//!   ([`FaultFlags::JOINT_COUNT_MISMATCH`]), its mode is known ([`FaultFlags::UNKNOWN_MODE`])
//!   and, for `Torque`, its first N torques are finite ([`FaultFlags::NON_FINITE_COMMAND`]).
//!   Invalid commands and `SafeStop` ([`FaultFlags::SAFE_STOP_REQUESTED`]) enter the safe
//!   state.
//! - A valid `Torque` is applied, a valid `Hold` holds ([`Phase::Hold`],
//!   [`StatusFlags::HOLDING`], no fault) and ends the session.
//! - Watchdog: while applying torques, `timeout` loop iterations in a row without a fresh
//!   command of the session enter the safe state with [`FaultFlags::COMMAND_TIMEOUT`].
//!   Counting iterations, not wall time, means a stall of the whole machine is not a lost
//!   controller. A requested `Hold` is not watched: it is already safe.
//! - Faults latch until a controller claims a new session.

use crate::driver::SafeMode;
use nalgebra::SVector;
use protocol::controller_to_plant::{Mode, TorqueCommand};
use protocol::plant_to_controller::{FaultFlags, StatusFlags};

/// What the plant applies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Its safe state: the driver's configured safe mode, commands ignored.
    Safe,
    /// The newest valid torque command of the session (zero-order hold).
    Torque,
    /// `Mode::Hold`: the driver's hold, on request, without a fault.
    Hold,
}

/// What one call changed, for the protocol side to act on and log.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Outcome {
    /// The command was a fresh one of the session (or claimed it); lockstep advances only
    /// on fresh commands that answer the current state.
    pub fresh: bool,
    /// A new torque was accepted: write [`Supervisor::tau`] to the driver.
    pub accepted: bool,
    /// The safe state was entered by this call.
    pub entered_safe: bool,
    /// The safe state (or a hold) was left by this call: a controller claimed the plant.
    pub left_safe: bool,
    /// The command was not the session's and was ignored.
    pub foreign: bool,
    /// Fault bits this call added (also while already in the safe state).
    pub new_faults: FaultFlags,
}

/// Who the plant obeys.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Session {
    /// The iceoryx2 publisher the claim came from.
    publisher: u128,
    /// The claim's `controller_instance`.
    instance: u64,
    /// The token.
    token: u64,
    /// `sequence` of the newest command of the session.
    sequence: u64,
}

/// The plant's authority, safe-state latch and watchdog for N joints.
#[derive(Clone, Debug)]
pub struct Supervisor<const N: usize> {
    safe_mode: SafeMode,
    timeout: u32,
    phase: Phase,
    faults: FaultFlags,
    session: Option<Session>,
    /// The token offered while there is no session.
    offer: u64,
    /// Generator state of the offers.
    nonce: u64,
    foreign: u64,
    idle: u32,
    tau: SVector<f64, N>,
    applied_sequence: u64,
}

/// splitmix64: a new nonzero token from the generator state.
fn next_token(state: &mut u64) -> u64 {
    loop {
        *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = *state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        if z != 0 {
            return z;
        }
    }
}

impl<const N: usize> Supervisor<N> {
    /// In the safe state, no fault, no session; `safe_mode` is what the safe state does,
    /// `timeout` the watchdog's limit in loop iterations (at least 1), `seed` the start of
    /// the session tokens (the plant's instance id, say: different for every start).
    #[must_use]
    pub fn new(safe_mode: SafeMode, timeout: u32, seed: u64) -> Self {
        let mut nonce = seed;
        let offer = next_token(&mut nonce);
        Self {
            safe_mode,
            timeout: timeout.max(1),
            phase: Phase::Safe,
            faults: FaultFlags::EMPTY,
            session: None,
            offer,
            nonce,
            foreign: 0,
            idle: 0,
            tau: SVector::zeros(),
            applied_sequence: 0,
        }
    }

    /// The current phase.
    #[must_use]
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The safe state's behaviour.
    #[must_use]
    pub fn safe_mode(&self) -> SafeMode {
        self.safe_mode
    }

    /// The newest accepted torque [N·m or N].
    #[must_use]
    pub fn tau(&self) -> &SVector<f64, N> {
        &self.tau
    }

    /// Latched faults.
    #[must_use]
    pub fn faults(&self) -> FaultFlags {
        self.faults
    }

    /// `sequence` of the newest command the plant acted on (accepted, or that changed its
    /// phase); 0 = none: the `last_command_sequence` of the next state.
    #[must_use]
    pub fn applied_sequence(&self) -> u64 {
        self.applied_sequence
    }

    /// The open session's token; 0 = none (the state's `session`).
    #[must_use]
    pub fn session(&self) -> u64 {
        self.session.map_or(0, |s| s.token)
    }

    /// The iceoryx2 publisher id of the session's holder; 0 = no session (the state's
    /// `session_holder`).
    #[must_use]
    pub fn holder(&self) -> u128 {
        self.session.map_or(0, |s| s.publisher)
    }

    /// The token a controller claims the plant with; 0 while a session is open (the
    /// state's `session_offer`).
    #[must_use]
    pub fn offer(&self) -> u64 {
        if self.session.is_some() {
            0
        } else {
            self.offer
        }
    }

    /// Commands ignored because they were not the session's (the state's
    /// `foreign_commands`).
    #[must_use]
    pub fn foreign(&self) -> u64 {
        self.foreign
    }

    /// The status bits of the phase: `SAFE_STATE` with `SAFE_HOLD` or `SAFE_DAMP`, or
    /// `HOLDING`, or none (the protocol side adds `SIMULATED`, `LOCKSTEP`, …).
    #[must_use]
    pub fn status(&self) -> StatusFlags {
        match (self.phase, self.safe_mode) {
            (Phase::Safe, SafeMode::Hold) => StatusFlags::SAFE_STATE | StatusFlags::SAFE_HOLD,
            (Phase::Safe, SafeMode::Damp) => StatusFlags::SAFE_STATE | StatusFlags::SAFE_DAMP,
            (Phase::Hold, _) => StatusFlags::HOLDING,
            (Phase::Torque, _) => StatusFlags::EMPTY,
        }
    }

    /// Ends the session (if any) and offers a new token.
    fn end_session(&mut self) {
        if self.session.take().is_some() {
            self.offer = next_token(&mut self.nonce);
        }
    }

    /// Latches `faults`, enters the safe state (if not in it) and ends the session.
    pub fn fault(&mut self, faults: FaultFlags) -> Outcome {
        let new_faults = faults.difference(self.faults);
        self.faults.insert(faults);
        let entered_safe = self.phase != Phase::Safe;
        self.phase = Phase::Safe;
        self.end_session();
        Outcome {
            entered_safe,
            new_faults,
            ..Outcome::default()
        }
    }

    /// True if `command` from `publisher` would be considered: it belongs to the open
    /// session, or claims the offered one. Anything else [`on_command`](Self::on_command)
    /// ignores and counts.
    #[must_use]
    pub fn admits(&self, command: &TorqueCommand, publisher: u128) -> bool {
        match self.session {
            Some(s) => {
                publisher == s.publisher
                    && command.controller_instance == s.instance
                    && command.session == s.token
            }
            None => {
                command.sequence != 0
                    && command.session == self.offer
                    && command.joint_count as usize == N
                    && command.mode() == Ok(Mode::Torque)
                    && command.requests_leave_safe_state()
                    && command.is_finite(N)
            }
        }
    }

    /// One received command, from the iceoryx2 publisher `publisher`.
    pub fn on_command(&mut self, command: &TorqueCommand, publisher: u128) -> Outcome {
        if !self.admits(command, publisher) {
            return self.ignore();
        }
        let Some(session) = self.session else {
            return self.claim(command, publisher);
        };
        if command.sequence <= session.sequence {
            return self.fault(FaultFlags::SEQUENCE_ERROR);
        }
        self.session = Some(Session {
            sequence: command.sequence,
            ..session
        });
        self.idle = 0;
        let mut outcome = self.validate_and_apply(command);
        outcome.fresh = true;
        outcome
    }

    /// Counts an ignored command (one that [`admits`](Self::admits) refuses).
    pub fn ignore(&mut self) -> Outcome {
        self.foreign += 1;
        Outcome {
            foreign: true,
            ..Outcome::default()
        }
    }

    /// Without a session: a valid `Torque` with `REQUEST_LEAVE_SAFE_STATE` and the offered
    /// token (checked by [`admits`](Self::admits)) opens one, and is applied.
    fn claim(&mut self, command: &TorqueCommand, publisher: u128) -> Outcome {
        self.session = Some(Session {
            publisher,
            instance: command.controller_instance,
            token: self.offer,
            sequence: command.sequence,
        });
        self.idle = 0;
        self.faults = FaultFlags::EMPTY;
        self.phase = Phase::Torque;
        self.tau = SVector::from_fn(|i, _| command.tau[i]);
        self.applied_sequence = command.sequence;
        Outcome {
            fresh: true,
            accepted: true,
            left_safe: true,
            ..Outcome::default()
        }
    }

    fn validate_and_apply(&mut self, command: &TorqueCommand) -> Outcome {
        if command.joint_count as usize != N {
            return self.fault(FaultFlags::JOINT_COUNT_MISMATCH);
        }
        let Ok(mode) = command.mode() else {
            return self.fault(FaultFlags::UNKNOWN_MODE);
        };
        self.applied_sequence = command.sequence;
        match mode {
            Mode::Torque => {
                if !command.is_finite(N) {
                    return self.fault(FaultFlags::NON_FINITE_COMMAND);
                }
                self.phase = Phase::Torque;
                self.tau = SVector::from_fn(|i, _| command.tau[i]);
                Outcome {
                    accepted: true,
                    ..Outcome::default()
                }
            }
            Mode::Hold => {
                self.phase = Phase::Hold;
                self.end_session();
                Outcome::default()
            }
            Mode::SafeStop => self.fault(FaultFlags::SAFE_STOP_REQUESTED),
        }
    }

    /// One loop iteration has passed (call once per iteration, after its command): the
    /// watchdog.
    pub fn on_iteration(&mut self) -> Outcome {
        if self.phase != Phase::Torque {
            self.idle = 0;
            return Outcome::default();
        }
        self.idle += 1;
        if self.idle >= self.timeout {
            return self.fault(FaultFlags::COMMAND_TIMEOUT);
        }
        Outcome::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::controller_to_plant::CommandFlags;

    const PUBLISHER: u128 = 0xbeef;

    fn command(sequence: u64, mode: Mode, leave: bool, session: u64) -> TorqueCommand {
        let mut c = TorqueCommand::zeroed();
        c.sequence = sequence;
        c.controller_instance = 7;
        c.session = session;
        c.joint_count = 2;
        c.tau[..2].copy_from_slice(&[1.0, -2.0]);
        c.set_mode(mode);
        if leave {
            c.flags = CommandFlags::REQUEST_LEAVE_SAFE_STATE;
        }
        c
    }

    /// A supervisor claimed by the test's controller; its token.
    fn claimed(timeout: u32) -> (Supervisor<2>, u64) {
        let mut s = Supervisor::<2>::new(SafeMode::Hold, timeout, 42);
        let token = s.offer();
        assert!(
            s.on_command(&command(1, Mode::Torque, true, token), PUBLISHER)
                .left_safe
        );
        (s, token)
    }

    #[test]
    fn starts_safe_and_only_a_claim_with_the_offered_token_leaves_it() {
        let mut s = Supervisor::<2>::new(SafeMode::Hold, 3, 42);
        assert_eq!(s.phase(), Phase::Safe);
        assert_eq!(s.status(), StatusFlags::SAFE_STATE | StatusFlags::SAFE_HOLD);
        assert!(s.faults().is_empty());
        let offer = s.offer();
        assert!(offer != 0 && s.session() == 0);
        // No request, a wrong token, a Hold, a NaN torque: all ignored and counted.
        let mut nan = command(4, Mode::Torque, true, offer);
        nan.tau[0] = f64::NAN;
        for c in [
            command(1, Mode::Torque, false, offer),
            command(2, Mode::Torque, true, offer ^ 1),
            command(3, Mode::Hold, true, offer),
            nan,
        ] {
            let o = s.on_command(&c, PUBLISHER);
            assert!(o.foreign && !o.accepted && !o.fresh);
        }
        assert_eq!((s.phase(), s.foreign()), (Phase::Safe, 4));
        let o = s.on_command(&command(5, Mode::Torque, true, offer), PUBLISHER);
        assert!(o.accepted && o.left_safe && o.fresh);
        assert_eq!(s.phase(), Phase::Torque);
        assert_eq!((s.session(), s.offer()), (offer, 0));
        assert_eq!(s.tau().as_slice(), &[1.0, -2.0]);
        assert_eq!(s.applied_sequence(), 5);
    }

    #[test]
    fn only_the_sessions_publisher_instance_and_token_are_obeyed() {
        let (mut s, token) = claimed(10);
        let mut other_instance = command(2, Mode::SafeStop, false, token);
        other_instance.controller_instance = 8;
        for (c, publisher) in [
            (command(2, Mode::SafeStop, false, token), PUBLISHER + 1),
            (other_instance, PUBLISHER),
            (command(2, Mode::SafeStop, false, token ^ 1), PUBLISHER),
        ] {
            assert!(s.on_command(&c, publisher).foreign);
        }
        assert_eq!((s.phase(), s.foreign()), (Phase::Torque, 3));
        assert!(
            s.on_command(&command(2, Mode::Torque, false, token), PUBLISHER)
                .accepted
        );
    }

    #[test]
    fn the_watchdog_ends_the_session_and_a_new_claim_needs_the_new_offer() {
        let (mut s, token) = claimed(3);
        assert!(!s.on_iteration().entered_safe);
        assert!(!s.on_iteration().entered_safe);
        s.on_command(&command(2, Mode::Torque, false, token), PUBLISHER);
        assert!(!s.on_iteration().entered_safe);
        assert!(!s.on_iteration().entered_safe);
        let o = s.on_iteration();
        assert!(o.entered_safe);
        assert_eq!(o.new_faults, FaultFlags::COMMAND_TIMEOUT);
        assert_eq!(s.session(), 0);
        let offer = s.offer();
        assert!(
            offer != 0 && offer != token,
            "a new token for a new session"
        );
        // The old session's commands, even asking to leave, are stale now.
        assert!(
            s.on_command(&command(3, Mode::Torque, true, token), PUBLISHER)
                .foreign
        );
        assert_eq!(s.faults(), FaultFlags::COMMAND_TIMEOUT);
        assert!(
            s.on_command(&command(4, Mode::Torque, true, offer), PUBLISHER)
                .left_safe
        );
        assert!(s.faults().is_empty());
    }

    #[test]
    fn invalid_commands_of_the_session_fault_and_end_it() {
        let (mut s, token) = claimed(10);
        let mut bad = command(2, Mode::Torque, false, token);
        bad.tau[1] = f64::NAN;
        let o = s.on_command(&bad, PUBLISHER);
        assert!(o.entered_safe && o.fresh);
        assert_eq!(o.new_faults, FaultFlags::NON_FINITE_COMMAND);
        assert_eq!(s.session(), 0);
        for (fault, change) in [
            (
                FaultFlags::JOINT_COUNT_MISMATCH,
                (|c: &mut TorqueCommand| c.joint_count = 3) as fn(&mut TorqueCommand),
            ),
            (FaultFlags::UNKNOWN_MODE, |c| c.mode = 9),
        ] {
            let offer = s.offer();
            s.on_command(&command(10, Mode::Torque, true, offer), PUBLISHER);
            let mut c = command(11, Mode::Torque, false, offer);
            change(&mut c);
            assert_eq!(s.on_command(&c, PUBLISHER).new_faults, fault);
        }
        let offer = s.offer();
        s.on_command(&command(20, Mode::Torque, true, offer), PUBLISHER);
        let o = s.on_command(&command(20, Mode::Torque, false, offer), PUBLISHER);
        assert_eq!(o.new_faults, FaultFlags::SEQUENCE_ERROR);
    }

    #[test]
    fn hold_releases_the_plant_without_a_fault_and_safe_stop_latches() {
        let (mut s, token) = claimed(10);
        s.on_command(&command(2, Mode::Hold, false, token), PUBLISHER);
        assert_eq!(s.phase(), Phase::Hold);
        assert_eq!(s.status(), StatusFlags::HOLDING);
        assert!(s.faults().is_empty());
        assert_eq!(s.applied_sequence(), 2);
        // The controller that asked for the hold may exit: no timeout, and the session is
        // over: its later commands are foreign, a new controller claims the new offer.
        for _ in 0..100 {
            assert_eq!(s.on_iteration(), Outcome::default());
        }
        assert!(
            s.on_command(&command(3, Mode::Torque, false, token), PUBLISHER)
                .foreign
        );
        let offer = s.offer();
        assert!(
            s.on_command(&command(1, Mode::Torque, true, offer), PUBLISHER + 5)
                .left_safe
        );
        let o = s.on_command(&command(2, Mode::SafeStop, false, offer), PUBLISHER + 5);
        assert!(o.entered_safe);
        assert_eq!(s.faults(), FaultFlags::SAFE_STOP_REQUESTED);
        assert_eq!(s.applied_sequence(), 2);
    }
}
