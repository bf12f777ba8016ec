//! How old a state may be (`protocol/RUNTIME.md` section 7): the limit of
//! `--max-state-age-periods`, and the host stall it rides through. A state older than the
//! limit is stale unless the controller's own late wake-up ([`Wake::stalled`]) explains the
//! excess: when the whole guest stalled, the plant stalled with it, and its newest state is
//! old for the same reason the controller is late. Such a stall adds to the limit, up to
//! [`MAX_HOST_STALL_NS`]; a plant that stops publishing while the controller keeps time
//! gains nothing and is stale at the limit.
//!
//! [`Wake::stalled`]: super::schedule::Wake::stalled

use super::time::Nanos;
use core::fmt;

/// The longest host stall a state's age may be excused by [ns]. The machines this runs on
/// stall for 2-70 ms a few times a minute (`docs/performance.md`); a stall longer than this
/// left the arm without a fresh command for too long to carry on as if nothing happened.
pub const MAX_HOST_STALL_NS: u64 = 100_000_000;

/// The state-age limit of the controller-clocked and plant-clocked modes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AgeLimit {
    max_age: Nanos,
}

/// A state too old to step on, and why: the diagnosis a stale-state fault gives, with what
/// to do about it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Staleness {
    /// The age beyond what the controller's own lateness explains is over the limit: the
    /// plant published nothing newer while the controller kept time.
    Plant {
        /// The state's age at the tick.
        age: Nanos,
        /// The controller's own lateness that tick.
        stalled: Nanos,
        /// `--max-state-age-periods` in time.
        limit: Nanos,
    },
    /// The controller's own lateness explains the age, but it is longer than the
    /// ride-through bound [`MAX_HOST_STALL_NS`]: the machine stalled both processes.
    HostStall {
        /// The state's age at the tick.
        age: Nanos,
        /// The controller's own lateness that tick.
        stalled: Nanos,
        /// `--max-state-age-periods` in time.
        limit: Nanos,
    },
}

impl AgeLimit {
    /// A limit of `max_age`.
    #[must_use]
    pub const fn new(max_age: Nanos) -> Self {
        Self { max_age }
    }

    /// The limit without a host stall.
    #[must_use]
    pub const fn max_age(&self) -> Nanos {
        self.max_age
    }

    /// Whether a state of `age`, stepped on by a tick the controller began `stalled` late,
    /// may be used; if not, why.
    ///
    /// # Errors
    /// [`Staleness`]: the plant's, or a host stall beyond the bound.
    pub fn judge(&self, age: Nanos, stalled: Nanos) -> Result<(), Staleness> {
        let excused = stalled.min(Nanos::from_ns(MAX_HOST_STALL_NS));
        if age <= self.max_age + excused {
            return Ok(());
        }
        let limit = self.max_age;
        Err(match age.saturating_sub(stalled) <= limit {
            true => Staleness::HostStall {
                age,
                stalled,
                limit,
            },
            false => Staleness::Plant {
                age,
                stalled,
                limit,
            },
        })
    }
}

impl Staleness {
    /// Which it was, in a few words (for a recording's event).
    #[must_use]
    pub const fn cause(&self) -> &'static str {
        match self {
            Self::Plant { .. } => "the plant published nothing newer",
            Self::HostStall { .. } => "the machine stalled the controller",
        }
    }
}

impl fmt::Display for Staleness {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Plant {
                age,
                stalled,
                limit,
            } => write!(
                f,
                "the plant published nothing newer for {age} while this controller kept time \
                 (it woke {stalled} late; the limit is {limit}): the plant stalled or stopped. \
                 Give it a CPU of its own (rac-plant --core, another CPU than the \
                 controller's), run it with --priority and --lock-memory, or allow older \
                 states with --max-state-age-periods"
            ),
            Self::HostStall {
                age,
                stalled,
                limit,
            } => write!(
                f,
                "the state is {age} old because this controller itself woke {stalled} late \
                 (the machine stalled both processes), longer than the {} it rides through \
                 beyond the {limit} limit: run both with --priority and --lock-memory, on a \
                 less loaded machine, or allow older states with --max-state-age-periods",
                Nanos::from_ns(MAX_HOST_STALL_NS)
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn ms(n: u64) -> Nanos {
        Nanos::from_ns(n * MS)
    }

    #[test]
    fn a_host_stall_adds_to_the_limit_up_to_the_bound() {
        let limit = AgeLimit::new(ms(15));
        assert_eq!(limit.judge(ms(15), Nanos::ZERO), Ok(()));
        // The tick: 17.63 ms old, the controller 17.7 ms late.
        assert_eq!(limit.judge(Nanos::from_ns(17_630_000), ms(17)), Ok(()));
        // 70 ms (the longest stall seen on these machines) and the limit.
        assert_eq!(limit.judge(ms(85), ms(70)), Ok(()));
        // The bound: 100 ms excused, not 101.
        assert_eq!(limit.judge(ms(115), ms(100)), Ok(()));
        assert_eq!(
            limit.judge(ms(116), ms(101)),
            Err(Staleness::HostStall {
                age: ms(116),
                stalled: ms(101),
                limit: ms(15)
            })
        );
    }

    #[test]
    fn a_plant_silent_while_the_controller_keeps_time_is_stale_at_the_limit() {
        let limit = AgeLimit::new(ms(15));
        let silent = limit.judge(ms(16), Nanos::from_ns(60_000)).unwrap_err();
        assert!(matches!(silent, Staleness::Plant { .. }), "{silent:?}");
        // A stall explains part of it, not all: still the plant's.
        let partly = limit.judge(ms(40), ms(20)).unwrap_err();
        assert!(matches!(partly, Staleness::Plant { .. }), "{partly:?}");
    }

    #[test]
    fn each_diagnosis_says_which_it_was_and_what_to_do() {
        let plant = Staleness::Plant {
            age: Nanos::from_ns(22_500_000),
            stalled: Nanos::from_ns(60_000),
            limit: ms(15),
        }
        .to_string();
        for text in [
            "published nothing newer for 22.500 ms",
            "woke 0.060 ms late",
            "limit is 15.000 ms",
            "--core",
            "--priority",
            "--lock-memory",
            "--max-state-age-periods",
        ] {
            assert!(plant.contains(text), "{text:?} not in {plant:?}");
        }
        let host = Staleness::HostStall {
            age: ms(130),
            stalled: ms(120),
            limit: ms(15),
        }
        .to_string();
        for text in [
            "itself woke 120.000 ms late",
            "stalled both processes",
            "100.000 ms it rides through",
            "--priority",
            "--lock-memory",
            "--max-state-age-periods",
        ] {
            assert!(host.contains(text), "{text:?} not in {host:?}");
        }
    }
}
