//! Host stalls told apart from plant failures (issue 22, "The README's main command fails
//! on a busy machine"; `protocol/RUNTIME.md` section 7). The real `rac-plant` and
//! `rac-controller` at their default limits (a state-age limit and a watchdog of 3 control
//! periods, 15 ms at the paper's 200 Hz), placed as `rac demo` places them (SCHED_FIFO
//! where allowed, locked memory, the plant on another CPU and the controller spinning for
//! its states on a machine of two), stopped from this test with SIGSTOP:
//!
//! - both together for 20 ms, which is what a stall of the whole guest does to them, 40
//!   times at random phases of a 12 s run: the run goes on to its end, and the controller
//!   counts every stall (`host_stalls` in its `--summary-json`);
//! - the controller first and the plant 5.5 ms later (a state published while the
//!   controller was already stopped, the case of the failed demo), for 25 ms, the
//!   controller resumed first, 10 times: every time the controller steps on a state older
//!   than the limit, explained by its own stall, and goes on;
//! - the plant alone for 30 ms, five times: the controller faults on the stale state each
//!   time (exit status 5), and says that the plant published nothing newer.
//!
//! The stopper thread runs under SCHED_FIFO above both, so that its 20 ms are 20 ms.

use protocol::plant_to_controller::StatusFlags;
use std::path::Path;
use std::sync::Mutex;
use std::time::Duration;
use test_support::fake::StateWatch;
use test_support::{Proc, bin, paper, prefix, scratch, summary};

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// Joint stalls in the 12 s run.
const JOINT_STALLS: u64 = 40;
/// How long each joint stall lasts [ms].
const JOINT_STALL_MS: u64 = 20;
/// How long the plant alone is stopped [ms]: twice the 15 ms state-age limit.
const PLANT_STALL_MS: u64 = 30;
/// Stalls this machine adds by itself in a 12 s run at most, beyond the test's: a shared
/// host stalls the guest a few times a minute (`docs/performance.md`).
const MACHINE_STALLS: u64 = 10;

/// Flags of `rac-plant` and `rac-controller` as `rac demo` gives them, on `prefix`.
fn demo_flags(prefix: &str) -> (Vec<String>, Vec<String>) {
    let scenario = paper().display().to_string();
    let two_cpus = std::thread::available_parallelism().map_or(1, usize::from) >= 2;
    let (plant_core, core) = if two_cpus { ("0", "1") } else { ("0", "0") };
    let common = |core: &str, priority: &str| {
        ["--scenario", &scenario, "--prefix", prefix, "--core", core]
            .into_iter()
            .chain(["--priority", priority, "--lock-memory"])
            .map(String::from)
            .collect::<Vec<_>>()
    };
    let plant = common(plant_core, "70");
    let mut controller = common(core, "80");
    if two_cpus {
        controller.extend(["--spin-us".into(), "200".into()]);
    }
    (plant, controller)
}

fn start(name: &str, args: &[String], dir: &Path) -> Proc {
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    Proc::start(&bin(name), &args, dir, &[])
}

/// Puts this thread (the test's own: each test has one) under SCHED_FIFO 90 where allowed
/// (root, as on CI), for the rest of the test.
fn stopper_priority() {
    let _ = rt::thread::apply(&rt::thread::RtOptions {
        core: None,
        priority: Some(90),
        lock_memory: false,
        cpu_latency_zero: false,
    });
}

/// Sends `signal` to each of `pids` in turn.
fn signal_all(pids: &[u32], signal: i32) {
    for &pid in pids {
        // SAFETY: kill(2) on a child of this test, not yet reaped.
        let rc = unsafe { libc::kill(pid as i32, signal) };
        assert_eq!(rc, 0, "kill({pid}, {signal})");
    }
}

/// Stops `pids` for `ms` milliseconds (SIGSTOP, then SIGCONT in the order given).
fn stall(stop: &[u32], resume: &[u32], ms: u64) {
    signal_all(stop, libc::SIGSTOP);
    rt::clock::sleep_until_ns(rt::monotonic_ns() + ms * 1_000_000);
    signal_all(resume, libc::SIGCONT);
}

/// xorshift64: the stall phases, from a seed printed with the test's output.
fn next(seed: &mut u64) -> u64 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    *seed
}

fn seed() -> u64 {
    let seed = rt::monotonic_ns() | 1;
    println!("stall phases from seed {seed:#x}");
    seed
}

/// Waits until the controller has claimed the plant (the plant left its safe state).
fn until_active(watch: &StateWatch, controller: &Proc) {
    watch
        .until(Duration::from_secs(10), |s| {
            !s.status.contains(StatusFlags::SAFE_STATE)
        })
        .unwrap_or_else(|| panic!("the controller took over:\n{}", controller.log()));
}

#[test]
fn a_stall_of_both_processes_is_ridden_through_and_counted() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let test = "joint_stalls";
    let (p, dir) = (prefix(test), scratch(test));
    let (plant_flags, mut controller_flags) = demo_flags(&p);
    controller_flags.extend(["--duration", "12", "--summary-json"].map(String::from));
    let plant = start("rac-plant", &plant_flags, &dir);
    let mut controller = start("rac-controller", &controller_flags, &dir);
    let watch = StateWatch::new(&p);
    until_active(&watch, &controller);

    stopper_priority();
    let mut seed = seed();
    let both = [plant.id(), controller.id()];
    let reversed = [controller.id(), plant.id()];
    for i in 0..JOINT_STALLS {
        // 100 to 240 ms apart, at any phase of the 5 ms control period.
        let gap = 100_000_000 + next(&mut seed) % 140_000_000;
        rt::clock::sleep_until_ns(rt::monotonic_ns() + gap);
        assert!(
            controller.try_wait().is_none(),
            "the controller ended after {i} stalls:\n{}",
            controller.log()
        );
        // Either process may resume first.
        let resume = if next(&mut seed).is_multiple_of(2) {
            &both
        } else {
            &reversed
        };
        stall(&both, resume, JOINT_STALL_MS);
    }

    let status = controller.wait(Duration::from_secs(30));
    let out = controller.stdout();
    assert!(status.success(), "exit {status}:\n{}", controller.log());
    let s = summary(&out, "rac-controller");
    println!("{s}");
    assert_eq!(s["stop"], "Duration");
    assert_eq!(s["faults"], 0, "{s}");
    let stalls = s["host_stalls"].as_u64().unwrap();
    assert!(
        (JOINT_STALLS..=JOINT_STALLS + MACHINE_STALLS).contains(&stalls),
        "{stalls} host stalls counted for the test's {JOINT_STALLS} (and at most \
         {MACHINE_STALLS} of the machine's own)"
    );
    drop(plant);
}

/// The failed demo: the plant had published the period's state, then the guest
/// stalled before the controller woke for it, which found the state 17.6 ms old and
/// faulted. Here the controller is stopped first, the plant 5.5 ms later (it publishes at
/// least once meanwhile), both until 25 ms after the first stop, and the controller
/// resumes 1 ms before the plant: it steps on a state 19.5 to 25 ms old, beyond the 15 ms
/// limit, which its own lateness explains.
#[test]
fn a_state_made_old_by_the_controllers_own_stall_is_ridden_through() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let test = "staggered_stalls";
    let (p, dir) = (prefix(test), scratch(test));
    let (plant_flags, mut controller_flags) = demo_flags(&p);
    controller_flags.extend(["--duration", "5", "--summary-json"].map(String::from));
    let plant = start("rac-plant", &plant_flags, &dir);
    let mut controller = start("rac-controller", &controller_flags, &dir);
    let watch = StateWatch::new(&p);
    until_active(&watch, &controller);

    stopper_priority();
    let mut seed = seed();
    let (pl, c) = (plant.id(), controller.id());
    let stalls = 10;
    for i in 0..stalls {
        let gap = 150_000_000 + next(&mut seed) % 150_000_000;
        rt::clock::sleep_until_ns(rt::monotonic_ns() + gap);
        assert!(
            controller.try_wait().is_none(),
            "the controller ended after {i} stalls:\n{}",
            controller.log()
        );
        let first = rt::monotonic_ns();
        signal_all(&[c], libc::SIGSTOP);
        rt::clock::sleep_until_ns(first + 5_500_000);
        signal_all(&[pl], libc::SIGSTOP);
        rt::clock::sleep_until_ns(first + 25_000_000);
        signal_all(&[c], libc::SIGCONT);
        rt::clock::sleep_until_ns(first + 26_000_000);
        signal_all(&[pl], libc::SIGCONT);
    }

    let status = controller.wait(Duration::from_secs(30));
    let out = controller.stdout();
    assert!(status.success(), "exit {status}:\n{}", controller.log());
    let s = summary(&out, "rac-controller");
    println!("{s}");
    assert_eq!((&s["stop"], &s["faults"]), (&"Duration".into(), &0.into()));
    let counted = s["host_stalls"].as_u64().unwrap();
    assert!(
        (stalls..=stalls + MACHINE_STALLS).contains(&counted),
        "{counted} host stalls counted for {stalls}"
    );
    let oldest = test_support::number(&s, &["state_age_us", "max"]);
    assert!(
        oldest > 19_000.0,
        "the controller stepped on a state {oldest} µs old at most: the stalls did not make \
         one older than the 15 ms limit"
    );
    drop(plant);
}

#[test]
fn a_plant_stopped_alone_is_a_stale_state_every_time() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    stopper_priority();
    let mut seed = seed();
    for run in 0..5 {
        let test = format!("plant_stall_{run}");
        let (p, dir) = (prefix(&test), scratch(&test));
        let (plant_flags, mut controller_flags) = demo_flags(&p);
        controller_flags.extend(["--duration", "20", "--summary-json"].map(String::from));
        let plant = start("rac-plant", &plant_flags, &dir);
        let mut controller = start("rac-controller", &controller_flags, &dir);
        let watch = StateWatch::new(&p);
        until_active(&watch, &controller);
        // 0.3 to 0.8 s into the run, at any phase.
        let wait = 300_000_000 + next(&mut seed) % 500_000_000;
        rt::clock::sleep_until_ns(rt::monotonic_ns() + wait);
        stall(&[plant.id()], &[plant.id()], PLANT_STALL_MS);
        let status = controller.wait(Duration::from_secs(5));
        let log = controller.log();
        assert_eq!(status.code(), Some(5), "run {run}: a fault, exit 5:\n{log}");
        assert!(
            log.contains("joint state is") && log.contains("the plant published nothing newer"),
            "run {run}: the fault says it was the plant's:\n{log}"
        );
        for advice in ["--core", "--priority", "--max-state-age-periods"] {
            assert!(log.contains(advice), "run {run}: no {advice} in\n{log}");
        }
        let s = summary(&controller.stdout(), "rac-controller");
        assert_eq!(s["faults"], 1, "run {run}: {s}");
        drop(plant);
    }
}

/// RUNTIME.md's host-stall bounds are the code's.
#[test]
fn the_documented_host_stall_bounds_are_the_code() {
    use controller::daemon::schedule::HOST_STALL_PERIODS;
    use controller::daemon::stale::MAX_HOST_STALL_NS;
    let doc = std::fs::read_to_string(test_support::repo("protocol/RUNTIME.md")).unwrap();
    let doc = doc.split_whitespace().collect::<Vec<_>>().join(" ");
    let has = |text: String| assert!(doc.contains(&text), "RUNTIME.md lacks {text:?}");
    has(format!(
        "at most {} ms (`MAX_HOST_STALL_NS`)",
        MAX_HOST_STALL_NS / 1_000_000
    ));
    assert_eq!(HOST_STALL_PERIODS, 1, "the text says one period");
    has("more than one control period (`HOST_STALL_PERIODS`)".into());
}
