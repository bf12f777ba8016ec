//! The remote monitor's side of the wire, without the network: every message received is
//! decoded ([`wire::decode`]), refused and counted if wrong, and what is accepted becomes
//! the [`Sample`]s `rac monitor`'s loop takes. The tracking figures of a telemetry sample
//! come on their own key just before it; a telemetry sample whose tracking did not come
//! (refused, or lost) shows none (NaN), never the figures of another sample.

use crate::wire::{self, Kind, Message, Refused, Tracking};
use std::io::Write;
use tools::cmd::monitor::Sample;

/// How many refusals per key are reported on stderr (all are counted).
pub const REPORTED_PER_KEY: u64 = 5;

/// One accepted message's stamps, for the delay: the controller's, the gateway's and the
/// receiver's CLOCK_MONOTONIC, ns (comparable when all three share a host's clock).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamps {
    /// The key.
    pub kind: Kind,
    /// The sample's sequence.
    pub sequence: u64,
    /// The controller's stamp of the figures.
    pub controller_ns: u64,
    /// When the gateway sent them.
    pub gateway_ns: u64,
    /// When they were received.
    pub received_ns: u64,
}

/// Decodes, refuses, counts and merges the messages of one controller's keys.
#[derive(Debug)]
pub struct Inbox {
    keys: [(Kind, String); 3],
    /// Messages accepted, per key (in [`Kind::ALL`] order).
    pub accepted: [u64; 3],
    /// Messages refused, per key (in [`Kind::ALL`] order).
    pub refused: [u64; 3],
    /// Messages on other keys under the prefix (refused).
    pub unknown: u64,
    /// Telemetry samples shown without tracking figures (theirs did not come).
    pub untracked: u64,
    tracking: Option<Tracking>,
}

impl Inbox {
    /// For the controller on `prefix`.
    #[must_use]
    pub fn new(prefix: &str) -> Self {
        Self {
            keys: Kind::ALL.map(|k| (k, k.key(prefix))),
            accepted: [0; 3],
            refused: [0; 3],
            unknown: 0,
            untracked: 0,
            tracking: None,
        }
    }

    /// Takes a message of `len` bytes (`bytes`, or nothing if it was too long to copy)
    /// received on `key` at `received_ns`: the sample for the monitor if it makes one, and
    /// its stamps if it was accepted. A refusal is counted, and reported on `log` for the
    /// first [`REPORTED_PER_KEY`] of each key.
    pub fn take(
        &mut self,
        key: &str,
        bytes: &[u8],
        len: usize,
        received_ns: u64,
        log: &mut impl Write,
    ) -> (Option<Sample>, Option<Stamps>) {
        let Some(index) = self.keys.iter().position(|(_, k)| k == key) else {
            self.unknown += 1;
            if self.unknown <= REPORTED_PER_KEY {
                let _ = writeln!(
                    log,
                    "rac-gateway: refused (counted): {key}: not a key of this controller"
                );
            }
            return (None, None);
        };
        let kind = self.keys[index].0;
        match wire::check_size(kind, key, len).and_then(|()| wire::decode(kind, key, bytes)) {
            Ok(r) => {
                self.accepted[index] += 1;
                let stamps = Stamps {
                    kind,
                    sequence: r.message.sequence(),
                    controller_ns: r.message.controller_ns(),
                    gateway_ns: r.gateway_ns,
                    received_ns,
                };
                (self.sample(r.message), Some(stamps))
            }
            Err(e) => {
                self.refuse(index, &e, log);
                (None, None)
            }
        }
    }

    fn refuse(&mut self, index: usize, e: &Refused, log: &mut impl Write) {
        self.refused[index] += 1;
        if self.refused[index] <= REPORTED_PER_KEY {
            let _ = writeln!(log, "rac-gateway: refused (counted): {e}");
        }
        if self.refused[index] == REPORTED_PER_KEY {
            let _ = writeln!(
                log,
                "rac-gateway: further refusals on {} are only counted",
                e.key
            );
        }
    }

    fn sample(&mut self, message: Message) -> Option<Sample> {
        match message {
            Message::Tracking(t) => {
                self.tracking = Some(t);
                None
            }
            Message::Telemetry(mut t) => {
                match self.tracking.take() {
                    Some(tr)
                        if tr.sequence == t.sequence
                            && tr.controller_instance == t.controller_instance =>
                    {
                        tr.apply(&mut t);
                    }
                    _ => self.untracked += 1,
                }
                Some(Sample::Telemetry(t))
            }
            Message::Histograms(s) => Some(Sample::Snapshot(s)),
        }
    }

    /// Messages refused, all keys.
    #[must_use]
    pub fn refused_total(&self) -> u64 {
        self.refused.iter().sum::<u64>() + self.unknown
    }

    /// One line: what was accepted and refused, per key.
    #[must_use]
    pub fn status(&self) -> String {
        let per_key = |counts: &[u64; 3]| {
            Kind::ALL
                .iter()
                .zip(counts)
                .map(|(k, n)| format!("{} {n}", k.as_str()))
                .collect::<Vec<_>>()
                .join(", ")
        };
        format!(
            "network: accepted {}; refused {}, other keys {}; telemetry without tracking {}",
            per_key(&self.accepted),
            per_key(&self.refused),
            self.unknown,
            self.untracked
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::{telemetry_json, tracking_json};
    use protocol::controller_to_monitor::Telemetry;

    #[test]
    fn tracking_joins_its_own_telemetry_sample_only_and_refusals_are_counted() {
        let mut inbox = Inbox::new("p");
        let mut log = Vec::new();
        let mut t = Telemetry::zeroed();
        t.sequence = 1;
        t.control_rate_hz = 200.0;
        t.position_error_m = 0.2;
        let tracking = tracking_json(&t, 0);
        assert!(
            inbox
                .take(
                    "rac/p/tracking",
                    tracking.as_bytes(),
                    tracking.len(),
                    0,
                    &mut log
                )
                .0
                .is_none()
        );
        let json = telemetry_json(&t, 0);
        let (sample, stamps) =
            inbox.take("rac/p/telemetry", json.as_bytes(), json.len(), 9, &mut log);
        let Some(Sample::Telemetry(got)) = sample else {
            panic!("telemetry")
        };
        assert_eq!(got.position_error_m, 0.2);
        assert_eq!(stamps.unwrap().received_ns, 9);

        // The next sample's tracking is refused: that sample shows none, not the old one.
        t.sequence = 2;
        inbox.take("rac/p/tracking", b"{\"sequence\": 2}", 15, 0, &mut log);
        let Some(Sample::Telemetry(got)) = inbox
            .take(
                "rac/p/telemetry",
                telemetry_json(&t, 0).as_bytes(),
                900,
                0,
                &mut log,
            )
            .0
        else {
            panic!("telemetry")
        };
        assert!(got.position_error_m.is_nan());
        inbox.take("rac/p/other", b"{}", 2, 0, &mut log);
        inbox.take("rac/p/histograms", b"", 1 << 30, 0, &mut log);
        assert_eq!(
            (inbox.refused, inbox.unknown, inbox.untracked),
            ([0, 1, 1], 1, 1)
        );
        let log = String::from_utf8(log).unwrap();
        assert!(
            log.contains("rac/p/tracking: controller_instance: missing"),
            "{log}"
        );
        assert!(
            log.contains("rac/p/histograms: 1073741824 bytes, more than"),
            "{log}"
        );
        assert!(
            inbox
                .status()
                .contains("refused telemetry 0, tracking 1, histograms 1")
        );
    }
}
