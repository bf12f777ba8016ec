//! Process plumbing shared by the controller daemon, the plant and the bridges (Linux):
//! the monotonic clock every process stamps samples with, absolute-deadline sleep, the
//! real-time thread set-up (core pinning, SCHED_FIFO, locked memory, CPU latency request)
//! and the log set-up.

use std::fs::File;
use std::io::Write;

/// Log output format (`--log-format`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum LogFormat {
    /// Human-readable lines (coloured on a terminal).
    #[default]
    Human,
    /// One JSON object per line.
    Json,
}

/// Logs to stderr in `format`, filtered by `RUST_LOG` (default `info`).
pub fn init_logging(format: LogFormat) {
    let filter =
        tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into());
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(ansi)
        .with_writer(std::io::stderr);
    match format {
        LogFormat::Human => builder.init(),
        LogFormat::Json => builder.json().init(),
    }
}

/// CLOCK_MONOTONIC in nanoseconds: the time base of every timestamp on the wire. The
/// same clock in every process of the machine.
#[must_use]
#[inline]
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns` (an absolute deadline, so sleep
/// errors do not accumulate), resuming after signals.
#[inline]
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; a null remainder is allowed with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if rc != libc::EINTR {
            return;
        }
    }
}

/// What real-time treatment to ask for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RtOptions {
    /// CPU core to pin the calling thread to.
    pub core: Option<usize>,
    /// SCHED_FIFO priority (1-99) for the calling thread.
    pub priority: Option<u8>,
    /// Lock all current and future memory of the process (mlockall).
    pub lock_memory: bool,
    /// Hold /dev/cpu_dma_latency at 0 while running: idle CPUs poll instead of halting
    /// (system-wide; lowers wake-up latency, costs power).
    pub cpu_latency_zero: bool,
}

/// One real-time setting that could not be applied.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{setting}: {reason}")]
pub struct RtShortfall {
    /// Which setting.
    pub setting: &'static str,
    /// Why it failed.
    pub reason: String,
}

/// Resources held while the real-time settings are in force.
#[derive(Debug)]
pub struct RtGuard {
    _cpu_latency: Option<File>,
}

/// Applies `opts` to the calling thread (and, for memory, the process). Returns the
/// guard to keep for as long as the settings should hold, and each setting that failed
/// (the caller decides whether a shortfall is fatal).
pub fn apply(opts: &RtOptions) -> (RtGuard, Vec<RtShortfall>) {
    let mut shortfalls = Vec::new();
    if let Some(core) = opts.core {
        let ids = core_affinity::get_core_ids().unwrap_or_default();
        match ids.into_iter().find(|c| c.id == core) {
            Some(id) if core_affinity::set_for_current(id) => {}
            Some(_) => shortfalls.push(RtShortfall {
                setting: "core",
                reason: format!("cannot pin to core {core}"),
            }),
            None => shortfalls.push(RtShortfall {
                setting: "core",
                reason: format!("no core {core} on this machine"),
            }),
        }
    }
    if let Some(p) = opts.priority {
        use thread_priority::{
            RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue,
            ThreadSchedulePolicy, set_thread_priority_and_policy, thread_native_id,
        };
        let result = ThreadPriorityValue::try_from(p)
            .map_err(|e| e.to_string())
            .and_then(|v| {
                set_thread_priority_and_policy(
                    thread_native_id(),
                    ThreadPriority::Crossplatform(v),
                    ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
                )
                .map_err(|e| format!("{e:?} (needs root or CAP_SYS_NICE and an RT budget)"))
            });
        if let Err(reason) = result {
            shortfalls.push(RtShortfall {
                setting: "SCHED_FIFO",
                reason,
            });
        }
    }
    if opts.lock_memory {
        // SAFETY: mlockall takes flags only.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
            let e = std::io::Error::last_os_error();
            shortfalls.push(RtShortfall {
                setting: "mlockall",
                reason: format!("{e} (needs CAP_IPC_LOCK or a memlock limit)"),
            });
        }
    }
    let cpu_latency = if opts.cpu_latency_zero {
        match File::options()
            .write(true)
            .open("/dev/cpu_dma_latency")
            .and_then(|mut f| {
                f.write_all(&0i32.to_ne_bytes())?;
                Ok(f)
            }) {
            Ok(f) => Some(f),
            Err(e) => {
                shortfalls.push(RtShortfall {
                    setting: "cpu_dma_latency",
                    reason: e.to_string(),
                });
                None
            }
        }
    } else {
        None
    };
    (
        RtGuard {
            _cpu_latency: cpu_latency,
        },
        shortfalls,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clock_moves_forward_and_sleep_reaches_its_deadline() {
        let t0 = monotonic_ns();
        let deadline = t0 + 2_000_000;
        sleep_until_ns(deadline);
        assert!(monotonic_ns() >= deadline);
    }

    #[test]
    fn nothing_asked_nothing_missing() {
        let opts = RtOptions {
            core: None,
            priority: None,
            lock_memory: false,
            cpu_latency_zero: false,
        };
        assert!(apply(&opts).1.is_empty());
        let bad = RtOptions {
            core: Some(4096),
            ..opts
        };
        assert_eq!(apply(&bad).1[0].setting, "core");
    }
}
