//! The controller's side of the plant's session (`protocol/RUNTIME.md` section 5): the
//! plant instance of the handshake, the token it claims and commands in, the publisher id
//! the plant must echo as the session's holder, and what the newest state said. Pure: the
//! loop hands in each state and the commands it has sent; nothing here sends or waits.

use super::control_loop::{Lifecycle, TAKE_OVER_TIMEOUT_S};
use crate::fault::Fault;
use protocol::plant_to_controller::{JointState, StatusFlags};

/// The session with one plant instance, as the states tell it.
#[derive(Clone, Copy, Debug)]
pub struct Session {
    /// The plant instance of the handshake.
    plant_instance: u64,
    /// The token we claim the plant with and command in (0: none offered yet).
    token: u64,
    /// Our `torque_command` publisher's iceoryx2 id: the session is ours only while the
    /// plant echoes it as the session's holder.
    publisher: u128,
    /// `sequence` of the newest state accepted (0: none yet).
    last_state_sequence: u64,
    /// The fault bits of the newest state ([`JointState::faults`]).
    plant_faults: u32,
    /// The newest state's count of commands the plant ignored as not its session's.
    foreign_commands: u64,
}

/// A state's sequence that did not grow.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Regressed {
    /// The newest sequence accepted before.
    pub previous: u64,
    /// The state's.
    pub got: u64,
}

impl Session {
    /// No session yet with plant `plant_instance`, claimed through publisher `publisher`.
    #[must_use]
    pub const fn new(plant_instance: u64, publisher: u128) -> Self {
        Self {
            plant_instance,
            token: 0,
            publisher,
            last_state_sequence: 0,
            plant_faults: 0,
            foreign_commands: 0,
        }
    }

    /// The token commands carry (0: none offered yet).
    #[must_use]
    pub const fn token(&self) -> u64 {
        self.token
    }

    /// The fault bits of the newest state the loop stepped on.
    #[must_use]
    pub const fn plant_faults(&self) -> u32 {
        self.plant_faults
    }

    /// The newest accepted state's `foreign_commands`.
    #[must_use]
    pub const fn foreign_commands(&self) -> u64 {
        self.foreign_commands
    }

    /// Whether `state` comes from the plant of the handshake; if not, the instance it
    /// names.
    ///
    /// # Errors
    /// The other instance.
    pub const fn same_plant(&self, state: &JointState) -> Result<(), u64> {
        match state.plant_instance == self.plant_instance {
            true => Ok(()),
            false => Err(state.plant_instance),
        }
    }

    /// Takes `state`'s sequence: `Ok(true)` for a new state, `Ok(false)` for a re-send of
    /// the newest one (only in `lockstep`, where the plant repeats its state until it has
    /// an answer).
    ///
    /// # Errors
    /// [`Regressed`]: a sequence that did not grow.
    pub const fn take_sequence(
        &mut self,
        state: &JointState,
        lockstep: bool,
    ) -> Result<bool, Regressed> {
        if lockstep && state.sequence == self.last_state_sequence {
            return Ok(false);
        }
        if state.sequence <= self.last_state_sequence {
            return Err(Regressed {
                previous: self.last_state_sequence,
                got: state.sequence,
            });
        }
        self.last_state_sequence = state.sequence;
        self.foreign_commands = state.foreign_commands;
        Ok(true)
    }

    /// The lifecycle's step on `state`, the loop having sent `commands_sent` commands at
    /// `period_s` [s] each: claiming the plant's offered session, keeping it. Returns the
    /// lifecycle after it and the fault if the plant refuses us or obeys someone else.
    pub fn follow(
        &mut self,
        lifecycle: Lifecycle,
        state: &JointState,
        commands_sent: u64,
        period_s: f64,
    ) -> (Lifecycle, Option<Fault>) {
        let safe = state.status.contains(StatusFlags::SAFE_STATE);
        self.plant_faults = state.faults.bits();
        let refused = Fault::PlantFault {
            flags: state.faults.bits(),
        };
        let foreign = Fault::ForeignSession {
            session: state.session,
        };
        let ours = state.session_holder() == self.publisher;
        let fault = match lifecycle {
            Lifecycle::WaitingForPlant | Lifecycle::TakingOver => {
                if self.token != 0 && state.session == self.token {
                    if !ours {
                        // Another publisher's claim of the offer we claimed was admitted.
                        let lost = Fault::ClaimLost {
                            session: state.session,
                        };
                        return (lifecycle, Some(lost));
                    }
                    return (Lifecycle::Active, None);
                }
                // Not ours yet: take the plant's current offer (a new one after each
                // session), until the take-over time is up.
                if state.session == 0 && state.session_offer != 0 {
                    self.token = state.session_offer;
                }
                let waited = commands_sent as f64 * period_s;
                match waited > TAKE_OVER_TIMEOUT_S {
                    true if state.session != 0 => Some(foreign),
                    true => Some(refused),
                    false => None,
                }
            }
            Lifecycle::Active if state.session != self.token => {
                Some(if state.session == 0 { refused } else { foreign })
            }
            Lifecycle::Active if !ours => Some(foreign),
            // The plant applied a command we never sent.
            Lifecycle::Active if state.last_command_sequence > commands_sent => Some(foreign),
            Lifecycle::Active if safe || !state.faults.is_empty() => Some(refused),
            Lifecycle::Active | Lifecycle::Faulted | Lifecycle::Stopping => None,
        };
        (lifecycle, fault)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::plant_to_controller::FaultFlags;

    const PLANT: u64 = 0x91a7;
    const US: u128 = 0xc0ffee;
    const OFFER: u64 = 0x5e55;
    const T: f64 = 0.005;

    /// A state of the plant offering `OFFER`, in its safe state.
    fn offering(sequence: u64) -> JointState {
        let mut s = JointState::zeroed();
        s.plant_instance = PLANT;
        s.sequence = sequence;
        s.session_offer = OFFER;
        s.status = StatusFlags::SAFE_STATE;
        s
    }

    /// The same plant with the session `OFFER` open for `holder`.
    fn admitted(sequence: u64, holder: u128) -> JointState {
        let mut s = offering(sequence);
        s.session = OFFER;
        s.session_offer = 0;
        s.status = StatusFlags::EMPTY;
        s.set_session_holder(holder);
        s
    }

    #[test]
    fn a_claim_the_plant_admits_for_us_makes_us_active() {
        let mut session = Session::new(PLANT, US);
        let (l, f) = session.follow(Lifecycle::TakingOver, &offering(1), 1, T);
        assert_eq!(
            (l, f, session.token()),
            (Lifecycle::TakingOver, None, OFFER)
        );
        let (l, f) = session.follow(l, &admitted(2, US), 2, T);
        assert_eq!((l, f), (Lifecycle::Active, None));
        let (l, f) = session.follow(l, &admitted(3, US), 3, T);
        assert_eq!((l, f), (Lifecycle::Active, None));
    }

    #[test]
    fn our_token_with_another_holder_is_a_lost_claim() {
        let mut session = Session::new(PLANT, US);
        let _ = session.follow(Lifecycle::TakingOver, &offering(1), 1, T);
        let (l, f) = session.follow(Lifecycle::TakingOver, &admitted(2, US + 1), 2, T);
        assert_eq!(l, Lifecycle::TakingOver);
        assert_eq!(f, Some(Fault::ClaimLost { session: OFFER }));
    }

    #[test]
    fn an_active_session_faults_on_another_holder_a_closed_session_or_a_plant_fault() {
        let active = |state: &JointState, sent| {
            let mut session = Session::new(PLANT, US);
            let _ = session.follow(Lifecycle::TakingOver, &offering(1), 1, T);
            session.follow(Lifecycle::Active, state, sent, T).1
        };
        assert_eq!(active(&admitted(2, US), 2), None);
        let foreign = Some(Fault::ForeignSession { session: OFFER });
        assert_eq!(active(&admitted(2, US + 1), 2), foreign);
        let mut applied_unsent = admitted(2, US);
        applied_unsent.last_command_sequence = 3;
        assert_eq!(
            active(&applied_unsent, 2),
            foreign,
            "a command we never sent"
        );
        let mut closed = admitted(2, US);
        closed.session = 0;
        assert_eq!(active(&closed, 2), Some(Fault::PlantFault { flags: 0 }));
        let mut faulted = admitted(2, US);
        faulted.faults = FaultFlags::COMMAND_TIMEOUT;
        let flags = FaultFlags::COMMAND_TIMEOUT.bits();
        assert_eq!(active(&faulted, 2), Some(Fault::PlantFault { flags }));
        assert_eq!(
            Session::new(PLANT, US).plant_faults(),
            0,
            "no state, no bits"
        );
    }

    #[test]
    fn a_plant_that_never_admits_us_refuses_us_after_the_take_over_time() {
        let mut session = Session::new(PLANT, US);
        let sent = (TAKE_OVER_TIMEOUT_S / T) as u64;
        assert_eq!(
            session
                .follow(Lifecycle::TakingOver, &offering(1), sent, T)
                .1,
            None
        );
        let (_, f) = session.follow(Lifecycle::TakingOver, &offering(2), sent + 1, T);
        assert_eq!(f, Some(Fault::PlantFault { flags: 0 }));
        // Another controller's session open all along: foreign.
        let mut other = admitted(3, US + 1);
        other.session = OFFER + 1;
        let (_, f) = session.follow(Lifecycle::TakingOver, &other, sent + 1, T);
        assert_eq!(f, Some(Fault::ForeignSession { session: OFFER + 1 }));
    }

    #[test]
    fn sequences_grow_except_a_lockstep_resend() {
        let mut session = Session::new(PLANT, US);
        let mut s = offering(4);
        s.foreign_commands = 2;
        assert_eq!(session.take_sequence(&s, false), Ok(true));
        assert_eq!(session.foreign_commands(), 2);
        assert_eq!(session.take_sequence(&s, true), Ok(false), "a re-send");
        assert_eq!(
            session.take_sequence(&s, false),
            Err(Regressed {
                previous: 4,
                got: 4
            })
        );
        assert_eq!(
            session.take_sequence(&offering(3), true),
            Err(Regressed {
                previous: 4,
                got: 3
            })
        );
        let mut other = offering(5);
        other.plant_instance = PLANT + 1;
        assert_eq!(session.same_plant(&other), Err(PLANT + 1));
        assert_eq!(session.same_plant(&offering(5)), Ok(()));
    }
}
