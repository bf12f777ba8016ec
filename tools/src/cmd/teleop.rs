//! `rac teleop`: stream setpoints (`GoalKind::Stream`, `protocol/RUNTIME.md`, section 11)
//! to the running controller, as a teleoperation device would: a scripted circle about
//! the tip's pose when the stream starts (`--circle RADIUS`), sent at `--rate`, or lines
//! of standard input, each sent as it arrives, so any device driver can pipe into it
//! ([`source::LINE_FORMAT`]).
//!
//! Every setpoint of one run carries one goal id. When the source ends (Ctrl-C,
//! `--duration`, end of input) the command stops sending; the controller's stream
//! timeout (`goals.stream_timeout`) then ends the stream (`Aborted`, `StreamTimeout`) and
//! the arm holds the last setpoint's pose. The command waits for that status and ends
//! with 0.
//!
//! Exit statuses (as the other goal verbs, [`crate::goal_client`]): 0 the stream ended
//! and the controller holds; 2 bad arguments or a bad input line; 4 no controller;
//! 7 preempted or canceled by another request; 8 the stream's first setpoint rejected;
//! 9 aborted (a fault, the controller's end, or a stream timeout while it was still
//! sending: the sender stalled); 1 other failures.

pub mod source;

use crate::goal_client::{GoalClient, GoalError, Target, outcome, reason, seconds};
use core::time::Duration;
use protocol::client_to_controller::{Frame, GoalKind, GoalRequest, RequestFlags};
use protocol::controller_to_client::{GoalState, GoalStatus, ReasonCode};
use rand_pcg::Pcg64Mcg;
use rand_pcg::rand_core::{Rng, SeedableRng};
use source::{Circle, Plane, Setpoint};
use std::io::BufRead;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Instant;

/// How long the command waits for the stream's end after it stopped sending, beyond the
/// controller's timeout [s] (the timeout itself is the controller's; the status says it).
const END_WAIT: f64 = 5.0;
/// How many refused setpoints are described on standard error (the rest counted).
const REFUSALS_SHOWN: u64 = 5;

/// The frame of the streamed poses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FrameArg {
    /// The chain's base frame B.
    Base,
    /// Offsets from the tip's pose when the stream starts, in B's axes.
    Relative,
    /// In the tip's frame at the stream's start.
    Tool,
}

impl From<FrameArg> for Frame {
    fn from(f: FrameArg) -> Self {
        match f {
            FrameArg::Base => Self::Base,
            FrameArg::Relative => Self::Relative,
            FrameArg::Tool => Self::Tool,
        }
    }
}

/// `rac teleop` options.
#[derive(Debug, Clone, clap::Args)]
#[command(after_help = "\
Without --circle, standard input gives the setpoints, one a line, each sent as it \
arrives: `x y z qw qx qy qz` (13 numbers with the twist `wx wy wz vx vy vz`, 19 with the \
acceleration too), or a JSON object {\"position\":[x,y,z],\"orientation\":[w,x,y,z],\
\"twist\":[..6]?,\"accel\":[..6]?}; blank lines and # comments are skipped.

On Ctrl-C, --duration or the end of input the command stops sending: after the \
controller's stream timeout (goals.stream_timeout) the arm holds the last setpoint's pose \
and the stream ends (Aborted, StreamTimeout); the command waits for that and exits 0.

Exit status: 0 the stream ended and the arm holds, 1 runtime failure, 2 bad arguments or \
a bad input line, 4 no controller on the prefix, 7 preempted or canceled by another \
request, 8 the stream's first setpoint rejected, 9 aborted (a fault, the controller's end, \
a stream timeout while still sending).")]
pub struct TeleopArgs {
    /// Scripted motion: a circle of RADIUS [m] about the tip's pose when the stream
    /// starts, starting there (instead of standard input).
    #[arg(long, value_name = "RADIUS", value_parser = seconds)]
    pub circle: Option<f64>,
    /// The circle's period [s].
    #[arg(long, default_value_t = 4.0, value_parser = positive)]
    pub period: f64,
    /// The circle's plane (the axes of --frame).
    #[arg(long, value_enum, default_value = "xy")]
    pub plane: Plane,
    /// Send the circle's exact twist and acceleration with each setpoint (feed-forward);
    /// without it the controller estimates the twist from consecutive setpoints.
    #[arg(long, requires = "circle")]
    pub twist: bool,
    /// The circle's setpoint rate [Hz].
    #[arg(long, default_value_t = 200.0, value_parser = positive)]
    pub rate: f64,
    /// Frame of the poses: base, relative (offsets in B's axes from the tip's pose when
    /// the stream starts) or tool (in the tip's frame then). Default: base for standard
    /// input, relative for --circle (which needs relative or tool).
    #[arg(long, value_enum)]
    pub frame: Option<FrameArg>,
    /// Stop sending after this many seconds (default: until Ctrl-C or the end of input).
    #[arg(long, value_parser = seconds)]
    pub duration: Option<f64>,
    /// Delay each of the circle's sends by a random time, uniform in 0..JITTER [s] (to
    /// try the controller against a sender's jitter).
    #[arg(long, default_value_t = 0.0, value_parser = seconds)]
    pub jitter: f64,
    /// Seed of the jitter's generator.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The stream's largest tip velocity: TRANSLATION or TRANSLATION,ROTATION [m/s, rad/s] (0 or
    /// absent: the scenario's default); setpoints whose twist exceeds it are refused.
    #[arg(long, value_parser = crate::cmd::goto::pair)]
    pub max_vel: Option<[f64; 2]>,
    /// Largest tip acceleration [m/s², rad/s²], likewise.
    #[arg(long, value_parser = crate::cmd::goto::pair)]
    pub max_acc: Option<[f64; 2]>,
    /// Largest tip jerk [m/s³, rad/s³], likewise.
    #[arg(long, value_parser = crate::cmd::goto::pair)]
    pub max_jerk: Option<[f64; 2]>,
    /// The controller addressed.
    #[command(flatten)]
    pub target: Target,
}

fn positive(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("expected a finite number > 0, got '{s}'")),
    }
}

/// The request a setpoint makes in `frame` with `args`' limits (ids, sequence and stamp
/// are the client's).
#[must_use]
pub fn request(args: &TeleopArgs, frame: Frame, s: &Setpoint) -> GoalRequest {
    let mut r = GoalRequest::zeroed();
    r.kind = GoalKind::Stream.into();
    r.frame = frame.into();
    r.pose_count = 1;
    r.poses[0] = s.pose;
    if let Some(t) = s.twist {
        r.flags = r.flags.union(RequestFlags::HAS_TWIST);
        r.twist = t;
    }
    if let Some(a) = s.accel {
        r.flags = r.flags.union(RequestFlags::HAS_ACCEL);
        r.accel = a;
    }
    r.max_velocity = args.max_vel.unwrap_or_default();
    r.max_acceleration = args.max_acc.unwrap_or_default();
    r.max_jerk = args.max_jerk.unwrap_or_default();
    r
}

/// What happened to the stream, as the command prints it.
#[derive(Debug, Default)]
struct Tally {
    goal: Option<u64>,
    sent: u64,
    refused: u64,
    first: Option<Instant>,
    last: Option<Instant>,
}

/// The stream being sent: its client and what came back.
struct Stream<'a> {
    client: GoalClient,
    args: &'a TeleopArgs,
    frame: Frame,
    tally: Tally,
}

impl Stream<'_> {
    /// Sends one setpoint (the first makes the goal id) and reads the statuses waiting.
    fn send(&mut self, s: &Setpoint) -> Result<(), GoalError> {
        let mut r = request(self.args, self.frame, s);
        match self.tally.goal {
            None => self.tally.goal = Some(self.client.send(r)?),
            Some(goal) => {
                r.goal_id = goal;
                self.client.send_as(r)?;
            }
        }
        let now = Instant::now();
        self.tally.first.get_or_insert(now);
        self.tally.last = Some(now);
        self.tally.sent += 1;
        self.drain()
    }

    /// Reads the statuses waiting: a final one ends the command with its outcome.
    fn drain(&mut self) -> Result<(), GoalError> {
        let Some(goal) = self.tally.goal else {
            return Ok(());
        };
        while let Some(s) = self.client.poll(goal)? {
            self.on_status(goal, s)?;
        }
        Ok(())
    }

    fn on_status(&mut self, goal: u64, s: GoalStatus) -> Result<(), GoalError> {
        match s.state() {
            Ok(GoalState::SetpointRefused) => {
                self.tally.refused += 1;
                if self.tally.refused <= REFUSALS_SHOWN && !self.args.target.json {
                    eprintln!(
                        "rac teleop: setpoint (request {}) refused: {}",
                        s.request_sequence,
                        reason(&s)
                    );
                }
                Ok(())
            }
            Ok(st) if st.is_final() => outcome(goal, s).map(|_| ()),
            _ => Ok(()),
        }
    }

    /// After the last setpoint: waits for the controller's `StreamTimeout` and reports.
    fn finish(mut self) -> Result<(), GoalError> {
        let Some(goal) = self.tally.goal else {
            if !self.args.target.json {
                println!("no setpoint sent");
            }
            return Ok(());
        };
        let end = self
            .client
            .wait(goal, Duration::from_secs_f64(END_WAIT), "final", |_| false);
        let end = end?;
        let timed_out = end.reason().ok().flatten() == Some(ReasonCode::StreamTimeout);
        if end.state() != Ok(GoalState::Aborted) || !timed_out {
            return outcome(goal, end).map(|_| ());
        }
        if !self.args.target.json {
            let t = &self.tally;
            let span = match (t.first, t.last) {
                (Some(a), Some(b)) => b.duration_since(a).as_secs_f64(),
                _ => 0.0,
            };
            println!(
                "stream goal {goal}: {} setpoints in {span:.3} s, {} refused; ended by the \
                 controller's stream timeout (StreamTimeout, {:.3} s after the last \
                 setpoint): the arm holds the last setpoint's pose",
                t.sent, t.refused, end.value
            );
        }
        Ok(())
    }
}

/// Runs `rac teleop`.
///
/// # Errors
/// [`GoalError`]: bad arguments or input, no controller, rejected, superseded, aborted.
pub fn run(args: &TeleopArgs) -> Result<(), GoalError> {
    let frame = match (args.circle, args.frame) {
        (Some(_), Some(FrameArg::Base)) => {
            return Err(GoalError::Argument(
                "--circle runs about the tip's pose when the stream starts: give --frame \
                 relative (the base frame's axes) or --frame tool (the tip's axes)"
                    .into(),
            ));
        }
        (Some(_), f) => f.unwrap_or(FrameArg::Relative),
        (None, f) => f.unwrap_or(FrameArg::Base),
    };
    let stop = rt::signal::stop_flag_or_exit(rt::ExitStatus::Runtime)
        .map_err(|e| GoalError::Argument(format!("cannot handle SIGINT/SIGTERM: {e}")))?;
    let mut stream = Stream {
        client: GoalClient::open(&args.target)?,
        args,
        frame: frame.into(),
        tally: Tally::default(),
    };
    match args.circle {
        Some(radius) => circle(&mut stream, radius, &stop)?,
        None => lines(&mut stream, &stop)?,
    }
    stream.finish()
}

/// Sends the circle at `args.rate`, each send delayed by its jitter.
fn circle(stream: &mut Stream, radius: f64, stop: &AtomicBool) -> Result<(), GoalError> {
    let args = stream.args;
    let c = Circle {
        radius,
        period: args.period,
        plane: args.plane,
    };
    let mut rng = Pcg64Mcg::seed_from_u64(args.seed);
    let period = 1.0 / args.rate;
    let start = Instant::now();
    for k in 0u64.. {
        // A uniform number in [0, 1) from the top 53 bits.
        let u = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
        let due = k as f64 * period + u * args.jitter;
        if args.duration.is_some_and(|d| due > d) || stop.load(Ordering::Relaxed) {
            break;
        }
        let now = start.elapsed().as_secs_f64();
        if due > now {
            std::thread::sleep(Duration::from_secs_f64(due - now));
        }
        // Sampled when sent: the stamp the client puts on it is its sample time.
        let mut s = c.at(start.elapsed().as_secs_f64());
        if !args.twist {
            (s.twist, s.accel) = (None, None);
        }
        stream.send(&s)?;
    }
    Ok(())
}

/// Sends the setpoints of standard input as they arrive (read on a thread of its own, so
/// that statuses and Ctrl-C are seen while it waits).
fn lines(stream: &mut Stream, stop: &AtomicBool) -> Result<(), GoalError> {
    let (tx, rx) = mpsc::sync_channel::<Result<Setpoint, String>>(64);
    std::thread::spawn(move || {
        for (i, line) in std::io::stdin().lock().lines().enumerate() {
            let parsed = match line {
                Ok(l) => source::parse_line(&l),
                Err(e) => Err(format!("cannot be read: {e}")),
            };
            let sent = match parsed {
                Ok(None) => Ok(()),
                Ok(Some(s)) => tx.send(Ok(s)),
                Err(e) => tx.send(Err(format!("standard input, line {}: {e}", i + 1))),
            };
            if sent.is_err() {
                break;
            }
        }
    });
    let start = Instant::now();
    loop {
        if stop.load(Ordering::Relaxed)
            || stream
                .args
                .duration
                .is_some_and(|d| start.elapsed().as_secs_f64() >= d)
        {
            return Ok(());
        }
        match rx.recv_timeout(Duration::from_millis(10)) {
            Ok(Ok(s)) => stream.send(&s)?,
            Ok(Err(e)) => return Err(GoalError::Argument(e)),
            Err(mpsc::RecvTimeoutError::Timeout) => stream.drain()?,
            Err(mpsc::RecvTimeoutError::Disconnected) => return Ok(()),
        }
    }
}
