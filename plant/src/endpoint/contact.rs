//! Contact as the protocol side reports it: in every state (`StatusFlags::CONTACT`,
//! `contact_force`), in the run's totals ([`super::RunReport`]) and, in a plant's
//! recording, as events where contact begins and ends, naming the parts that touch
//! (`Driver::contact_names`). Allocation-free: the events' text is formatted into the
//! recording's fixed-size entries.

use crate::driver::Contact;
use record::{Event, EventKind};

/// What the run's states said about contact.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactTotals {
    /// States published with contact.
    pub states: u64,
    /// The strongest contact of the run (largest force, its pair); [`Contact::NONE`] if
    /// the arm touched nothing.
    pub strongest: Contact,
}

/// Contact state by state: the totals, and the episode under way (consecutive states in
/// contact).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct ContactTrack {
    pub(super) totals: ContactTotals,
    /// The episode under way: when it began [s] and its strongest contact.
    episode: Option<(f64, Contact)>,
}

impl ContactTrack {
    /// The contact of a state published at `t` [s], its force made safe for the wire (a
    /// non-finite or negative force counts as 0); returns the event that records a contact
    /// beginning or ending with it, if it does.
    pub(super) fn on_state(
        &mut self,
        t: f64,
        contact: &Contact,
        names: &[String],
    ) -> (Contact, Option<Event>) {
        let mut c = *contact;
        if !(c.in_contact && c.force.is_finite() && c.force >= 0.0) {
            c.force = 0.0;
        }
        if !c.in_contact {
            c.pair = None;
        }
        let event = match (&mut self.episode, c.in_contact) {
            (None, true) => {
                self.episode = Some((t, c));
                Some(Event::new(
                    t,
                    EventKind::Contact,
                    format_args!("contact began: {}, {:.1} N", Pair(c.pair, names), c.force),
                ))
            }
            (Some((_, strongest)), true) => {
                if c.force > strongest.force {
                    *strongest = c;
                }
                None
            }
            (Some((start, strongest)), false) => {
                let e = ended(t, *start, strongest, names, "ended after");
                self.episode = None;
                Some(e)
            }
            (None, false) => None,
        };
        if c.in_contact {
            self.totals.states += 1;
            let s = &mut self.totals.strongest;
            if !s.in_contact || c.force > s.force {
                *s = c;
            }
        }
        (c, event)
    }

    /// The event that closes an episode still under way at the end of the run (at `t` [s]).
    pub(super) fn finish(&mut self, t: f64, names: &[String]) -> Option<Event> {
        let (start, strongest) = self.episode.take()?;
        Some(ended(t, start, &strongest, names, "lasting to the end,"))
    }
}

fn ended(t: f64, start: f64, strongest: &Contact, names: &[String], how: &str) -> Event {
    Event::new(
        t,
        EventKind::Contact,
        format_args!(
            "contact {how} {:.3} s: strongest {:.1} N, {}",
            t - start,
            strongest.force,
            Pair(strongest.pair, names)
        ),
    )
}

/// A contact's two parts by name ("a – b"); "unnamed parts" if the driver names none.
pub struct Pair<'a>(pub Option<[u16; 2]>, pub &'a [String]);

impl core::fmt::Display for Pair<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let name = |i: u16| self.1.get(usize::from(i)).map(String::as_str);
        match self.0.map(|[a, b]| (name(a), name(b))) {
            Some((Some(a), Some(b))) => write!(f, "{a} – {b}"),
            _ => f.write_str("unnamed parts"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn touch(force: f64, pair: [u16; 2]) -> Contact {
        Contact {
            in_contact: true,
            force,
            pair: Some(pair),
        }
    }

    #[test]
    fn an_episode_is_named_where_it_begins_and_summed_up_where_it_ends() {
        let names = ["right_wrist".to_owned(), "wall".to_owned(), "elbow".into()];
        let mut track = ContactTrack::default();
        let (_, e) = track.on_state(0.0, &Contact::NONE, &names);
        assert!(e.is_none());
        let (_, e) = track.on_state(1.0, &touch(12.34, [0, 1]), &names);
        assert_eq!(
            e.unwrap().text(),
            "contact began: right_wrist – wall, 12.3 N"
        );
        let (_, e) = track.on_state(1.005, &touch(80.0, [2, 1]), &names);
        assert!(e.is_none(), "the same episode");
        let (_, e) = track.on_state(1.01, &touch(5.0, [0, 1]), &names);
        assert!(e.is_none());
        let (c, e) = track.on_state(1.5, &Contact::NONE, &names);
        assert_eq!(c, Contact::NONE);
        let e = e.unwrap();
        assert_eq!(e.t, 1.5);
        assert_eq!(e.kind, EventKind::Contact);
        assert_eq!(
            e.text(),
            "contact ended after 0.500 s: strongest 80.0 N, elbow – wall"
        );
        assert_eq!(track.totals.states, 3);
        assert_eq!(track.totals.strongest, touch(80.0, [2, 1]));
        assert!(track.finish(2.0, &names).is_none(), "no episode under way");
        track.on_state(3.0, &touch(1.0, [0, 1]), &names);
        let last = track.finish(4.0, &names).unwrap();
        assert_eq!(
            last.text(),
            "contact lasting to the end, 1.000 s: strongest 1.0 N, right_wrist – wall"
        );
    }

    #[test]
    fn a_force_not_fit_for_the_wire_is_sent_as_0_and_unnamed_parts_say_so() {
        let mut track = ContactTrack::default();
        for bad in [f64::NAN, f64::INFINITY, -1.0] {
            let (c, _) = track.on_state(0.0, &touch(bad, [0, 9]), &[]);
            assert!(c.in_contact);
            assert_eq!(c.force, 0.0);
        }
        let (c, _) = track.on_state(
            0.0,
            &Contact {
                in_contact: false,
                force: 3.0,
                pair: Some([0, 0]),
            },
            &[],
        );
        assert_eq!(c, Contact::NONE, "no contact carries no force");
        assert_eq!(Pair(Some([0, 9]), &[]).to_string(), "unnamed parts");
        assert_eq!(Pair(None, &["a".into()]).to_string(), "unnamed parts");
    }
}
