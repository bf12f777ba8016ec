//! Monitoring from another host, on this machine: two network namespaces made by each test
//! (a veth pair, private addresses that exist only inside them, removed at the end). The
//! plant, the controller, the gateway and a local `rac monitor` run in one ("the robot's
//! PC"); the remote monitor and Python's eclipse-zenoh (an independent subscriber,
//! `target/ext/venv`) in the other ("the workstation"). A second test puts a hostile
//! Python publisher in front of the remote monitor. Needs root (`ip netns`), the
//! workspace's binaries (`rac`, `rac-plant`, `rac-controller`: `cargo build --release
//! --workspace` or the workspace's test command) and this crate's `zenoh` feature;
//! without root or the venv it skips, except on CI.
//!
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]
#![cfg(feature = "zenoh")]

use serde_json::Value;
use std::path::Path;
use std::process::Command;
use std::time::Duration;
use test_support::{Proc, bin, on_ci, paper, prefix, repo, scratch};

/// Two namespaces joined by a veth pair, deleted on drop.
struct Namespaces {
    robot: String,
    workstation: String,
    robot_ip: String,
    workstation_ip: String,
}

fn ip(args: &[&str]) -> bool {
    Command::new("ip")
        .args(args)
        .status()
        .is_ok_and(|s| s.success())
}

impl Namespaces {
    /// Makes the pair number `n` of this process (one per test, tests run in parallel), or
    /// `None` (a note) without the rights to, except on CI.
    fn new(test: &str, n: u32) -> Option<Self> {
        let id = std::process::id() % 250;
        let (robot, workstation) = (format!("racr{id}x{n}"), format!("racw{id}x{n}"));
        let (va, vb) = (format!("racvr{id}x{n}"), format!("racvw{id}x{n}"));
        if !ip(&["netns", "add", &robot]) {
            assert!(!on_ci(), "{test}: ip netns add failed on CI (needs root)");
            eprintln!("skipped {test}: cannot make network namespaces (needs root and ip)");
            return None;
        }
        let ns = Self {
            robot,
            workstation,
            robot_ip: format!("10.213.{id}.{}", 4 * n + 1),
            workstation_ip: format!("10.213.{id}.{}", 4 * n + 2),
        };
        let peer = format!("{}/30", ns.workstation_ip);
        let own = format!("{}/30", ns.robot_ip);
        let steps: [&[&str]; 10] = [
            &["netns", "add", &ns.workstation],
            &["link", "add", &va, "type", "veth", "peer", "name", &vb],
            &["link", "set", &va, "netns", &ns.robot],
            &["link", "set", &vb, "netns", &ns.workstation],
            &["-n", &ns.robot, "addr", "add", &own, "dev", &va],
            &["-n", &ns.workstation, "addr", "add", &peer, "dev", &vb],
            &["-n", &ns.robot, "link", "set", &va, "up"],
            &["-n", &ns.workstation, "link", "set", &vb, "up"],
            &["-n", &ns.robot, "link", "set", "lo", "up"],
            &["-n", &ns.workstation, "link", "set", "lo", "up"],
        ];
        for step in steps {
            assert!(ip(step), "ip {step:?}");
        }
        Some(ns)
    }

    /// `program args` inside namespace `ns`, its log in `dir`.
    fn start(ns: &str, program: &Path, args: &[&str], dir: &Path) -> Proc {
        let mut all = vec!["netns", "exec", ns, program.to_str().unwrap()];
        all.extend_from_slice(args);
        Proc::start(Path::new("/usr/sbin/ip"), &all, dir, &[])
    }
}

impl Drop for Namespaces {
    fn drop(&mut self) {
        // Deleting a namespace deletes its end of the veth pair, and so the pair.
        ip(&["netns", "del", &self.robot]);
        ip(&["netns", "del", &self.workstation]);
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn summary(p: &mut Proc, who: &str) -> Value {
    let out = p.stdout();
    let line = out.lines().last().unwrap_or_default();
    serde_json::from_str(line).unwrap_or_else(|e| panic!("{who}: {e}: {out:?}\n{}", p.log()))
}

/// Delays from the remote monitor's `--delays` CSV for `kind`, µs: controller → here.
fn delays(csv: &Path, kind: &str) -> Vec<f64> {
    std::fs::read_to_string(csv)
        .unwrap()
        .lines()
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0] == kind)
                .then(|| (f[4].parse::<f64>().unwrap() - f[2].parse::<f64>().unwrap()) * 1e-3)
        })
        .collect()
}

/// The figures of a `rac monitor --json` summary that two monitors of one controller
/// agree on when both saw all its loop's snapshots (not `rate_hz`, from the first
/// telemetry each saw, nor the count of snapshots received: those before the loop started
/// are empty, and one may have attached a snapshot earlier).
fn figures(s: &Value) -> Value {
    let mut s = s.clone();
    let o = s.as_object_mut().unwrap();
    o.remove("rate_hz");
    o["snapshots"].as_object_mut().unwrap().remove("received");
    s
}

#[test]
fn a_remote_monitor_in_another_namespace_shows_what_the_local_monitor_shows() {
    let test = "gateway_remote";
    let Some(ns) = Namespaces::new(test, 0) else {
        return;
    };
    let (p, dir) = (prefix(test), scratch(test));
    let scenario = paper();
    let scenario = scenario.to_str().unwrap();
    let endpoint = format!("tcp/{}:7447", ns.robot_ip);
    let common = ["--scenario", scenario, "--prefix", &p];
    let mut ctl_args = common.to_vec();
    ctl_args.extend([
        "--duration",
        "8",
        "--max-state-age-periods",
        "40",
        "--summary-json",
    ]);
    // The controllers first, their plants 2 s later: the gateway and the local monitor are
    // attached before the loop's first snapshot, so both see every one.
    let mut controller = Namespaces::start(&ns.robot, &bin("rac-controller"), &ctl_args, &dir);
    // The same pair again, no gateway on it, at the same time: what the gateway adds to
    // the loop's timing, under the same load.
    let p2 = format!("{p}/bare");
    let mut bare_ctl_args = ctl_args.clone();
    bare_ctl_args[3] = p2.as_str();
    let mut bare = Namespaces::start(&ns.robot, &bin("rac-controller"), &bare_ctl_args, &dir);
    let gateway_args = [
        "serve",
        "--prefix",
        &p,
        "--listen",
        &endpoint,
        "--duration",
        "25",
    ];
    let mut gateway = Namespaces::start(&ns.robot, &bin("rac-gateway"), &gateway_args, &dir);
    let local_args = [
        "monitor",
        "--prefix",
        &p,
        "--json",
        "--duration",
        "14",
        "--wait",
        "20",
    ];
    let mut local = Namespaces::start(&ns.robot, &bin("rac"), &local_args, &dir);

    // The address exists only inside the pair: no interface of the host's own namespace
    // has it. (A TCP connect from here proves nothing: a sandbox may answer any address.)
    let host = Command::new("ip").args(["-o", "addr"]).output().unwrap();
    assert!(!String::from_utf8_lossy(&host.stdout).contains(&ns.robot_ip));

    let python = test_support::ext::python("zenoh", test);
    let mut py = python.as_ref().map(|py| {
        let script = repo("tools/gateway/tests/zenoh_sub.py");
        Namespaces::start(
            &ns.workstation,
            py,
            &[script.to_str().unwrap(), &endpoint, &p, "40"],
            &dir,
        )
    });
    let csv = dir.join("delays.csv");
    let remote_args = [
        "monitor",
        "--remote",
        &endpoint,
        "--prefix",
        &p,
        "--json",
        "--duration",
        "14",
        "--wait",
        "20",
        "--delays",
        csv.to_str().unwrap(),
    ];
    let mut remote = Namespaces::start(&ns.workstation, &bin("rac-gateway"), &remote_args, &dir);
    // And a remote live view, to compare its text with the local one's.
    let view_args = [
        "monitor",
        "--frames",
        "--remote",
        &endpoint,
        "--prefix",
        &p,
        "--duration",
        "14",
        "--wait",
        "20",
    ];
    let mut view = Namespaces::start(&ns.workstation, &bin("rac-gateway"), &view_args, &dir);

    std::thread::sleep(Duration::from_secs(2));
    let mut plant_args = common.to_vec();
    plant_args.extend(["--command-timeout-periods", "40"]);
    let _plant = Namespaces::start(&ns.robot, &bin("rac-plant"), &plant_args, &dir);
    let mut bare_plant_args = plant_args.clone();
    bare_plant_args[3] = p2.as_str();
    let _bare_plant = Namespaces::start(&ns.robot, &bin("rac-plant"), &bare_plant_args, &dir);

    for (name, c) in [
        ("controller", &mut controller),
        ("bare controller", &mut bare),
    ] {
        assert!(
            c.wait(Duration::from_secs(30)).success(),
            "{name}:\n{}",
            c.log()
        );
    }
    for (name, m) in [
        ("local monitor", &mut local),
        ("remote monitor", &mut remote),
        ("remote view", &mut view),
    ] {
        assert!(
            m.wait(Duration::from_secs(30)).success(),
            "{name}:\n{}",
            m.log()
        );
    }
    let (local_summary, remote_summary) =
        (summary(&mut local, "local"), summary(&mut remote, "remote"));
    eprintln!("{test}: local  {local_summary}\n{test}: remote {remote_summary}");
    // Exactly the same figures: counts, percentiles of the four histograms, counters,
    // tracking errors.
    assert_eq!(figures(&remote_summary), figures(&local_summary));
    let ticks = remote_summary["ticks"].as_u64().unwrap();
    assert!(ticks > 1000, "the loop ran: {ticks} ticks");
    assert_eq!(
        remote_summary["counts"]["compute_time"].as_u64(),
        Some(ticks),
        "every tick's compute time came through the snapshots"
    );
    assert!(
        remote_summary["pos_err_m"]
            .as_f64()
            .is_some_and(|e| e < 0.01)
    );
    let ctl = summary(&mut controller, "controller");
    eprintln!("{test}: the controller's own summary {ctl}");

    // The remote live view's last frame: the local view's lines, with the network's line.
    let frames = view.stdout();
    let last = &frames[frames.rfind("rac monitor  prefix").unwrap()..];
    for part in [
        "telemetry #".to_owned(),
        format!("ticks    {ticks}"),
        "state to torque".to_owned(),
        "snapshots ".to_owned(),
        "network: accepted".to_owned(),
        "refused telemetry 0, tracking 0, histograms 0, other keys 0".to_owned(),
    ] {
        assert!(
            last.contains(&part),
            "{part:?} not in the remote view:\n{last}"
        );
    }

    let tel = delays(&csv, "telemetry");
    let hist = delays(&csv, "histograms");
    assert!(
        tel.len() > 50 && hist.len() > 50,
        "{} telemetry, {} histogram delays",
        tel.len(),
        hist.len()
    );
    assert!(
        tel.iter().chain(&hist).all(|d| *d > 0.0 && *d < 1e6),
        "{tel:?} {hist:?}"
    );
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    eprintln!(
        "{test}: controller → remote monitor: telemetry median {:.0} µs (max {:.0}), histograms median {:.0} µs (max {:.0}); {} and {} messages; load {}",
        median(tel.clone()),
        tel.iter().copied().fold(0.0, f64::max),
        median(hist.clone()),
        hist.iter().copied().fold(0.0, f64::max),
        tel.len(),
        hist.len(),
        load.trim()
    );

    if let Some(py) = py.as_mut() {
        assert!(
            py.wait(Duration::from_secs(50)).success(),
            "python:\n{}",
            py.log()
        );
        let got: Value = serde_json::from_str(py.stdout().trim()).unwrap();
        let tel = got["telemetry"].as_array().unwrap();
        assert_eq!(tel.len(), 40, "the Python subscriber's telemetry");
        assert!(
            tel.windows(2)
                .all(|w| w[1]["sequence"].as_u64() > w[0]["sequence"].as_u64())
        );
        let hist = got["histograms"].as_array().unwrap();
        assert!(hist.len() >= 30, "{} histogram messages", hist.len());
        // Its counts were checked against the buckets there; the loop's 200 Hz is in them:
        // about 20 compute samples per 100 ms interval once the loop runs.
        let counts: Vec<u64> = hist
            .iter()
            .map(|h| h["counts"]["compute_time"].as_u64().unwrap())
            .collect();
        assert!(counts.iter().any(|&c| (15..=25).contains(&c)), "{counts:?}");
        // The tracking, on its own key: the paper's initial 0.2 m error, converging.
        let errors: Vec<f64> = got["tracking"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|t| t["position_error_m"].as_f64())
            .collect();
        assert!(
            errors.len() > 10 && errors.iter().all(|e| *e < 0.5) && errors.last() < errors.first(),
            "position errors: {errors:?}"
        );
        let d: Vec<f64> = hist
            .iter()
            .map(|s| {
                (s["received_ns"].as_f64().unwrap() - s["interval_end_ns"].as_f64().unwrap()) * 1e-3
            })
            .collect();
        eprintln!(
            "{test}: controller → Python subscriber, histograms: median {:.0} µs",
            median(d)
        );
    }
    for (name, c) in [
        ("with the gateway", &mut controller),
        ("without", &mut bare),
    ] {
        let s = if name == "without" {
            summary(c, name)
        } else {
            ctl.clone()
        };
        eprintln!(
            "{test}: controller {name}: wake p50 {} p99 {} µs, compute p50 {} p99 {} µs, state→torque p50 {} p99 {} µs",
            s["wake_latency_us"]["p50"],
            s["wake_latency_us"]["p99"],
            s["compute_us"]["p50"],
            s["compute_us"]["p99"],
            s["state_to_torque_us"]["p50"],
            s["state_to_torque_us"]["p99"]
        );
    }
    assert!(
        gateway.wait(Duration::from_secs(30)).success(),
        "gateway:\n{}",
        gateway.log()
    );
    assert!(
        gateway.log().contains("invalid snapshots"),
        "{}",
        gateway.log()
    );
}

#[test]
fn a_hostile_publisher_neither_crashes_the_remote_monitor_nor_corrupts_its_view() {
    let test = "gateway_hostile";
    let Some(ns) = Namespaces::new(test, 1) else {
        return;
    };
    let Some(python) = test_support::ext::python("zenoh", test) else {
        return;
    };
    let (p, dir) = (prefix(test), scratch(test));
    let endpoint = format!("tcp/{}:7448", ns.workstation_ip);
    let script = repo("tools/gateway/tests/zenoh_hostile.py");
    let mut hostile = Namespaces::start(
        &ns.workstation,
        &python,
        &[script.to_str().unwrap(), &endpoint, &p],
        &dir,
    );
    let args = [
        "monitor",
        "--frames",
        "--remote",
        &endpoint,
        "--prefix",
        &p,
        "--wait",
        "20",
        "--exit-after-silence",
        "2",
    ];
    let mut monitor = Namespaces::start(&ns.workstation, &bin("rac-gateway"), &args, &dir);
    assert!(
        hostile.wait(Duration::from_secs(40)).success(),
        "hostile:\n{}",
        hostile.log()
    );
    let sent: Value = serde_json::from_str(hostile.stdout().trim()).unwrap();
    let status = monitor.wait(Duration::from_secs(20));
    let log = monitor.log();
    // The publisher went away: reported, exit status 4 (not a crash: a signal has no code).
    assert_eq!(status.code(), Some(4), "monitor:\n{log}");
    assert!(
        log.contains("no samples for 2.") && log.contains(&format!("from {endpoint}")),
        "{log}"
    );
    // Every hostile message refused and counted, per key; the valid ones accepted.
    let n = |k: &str| sent[k].as_u64().unwrap();
    let counts = format!(
        "accepted telemetry 2, tracking 2, histograms 2; refused telemetry {}, tracking {}, histograms {}, other keys {}",
        n("telemetry"),
        n("tracking"),
        n("histograms"),
        n("evil")
    );
    assert!(log.contains(&counts), "{counts:?} not in\n{log}");
    for refusal in [
        format!("rac/{p}/telemetry: not JSON"),
        format!("rac/{p}/telemetry: ticks: expected an unsigned integer"),
        format!("rac/{p}/telemetry: compute_time.p99_ns: expected an unsigned integer"),
        format!("rac/{p}/tracking: tip_position_actual_m: expected 3 finite numbers or nulls"),
        format!("rac/{p}/telemetry: max_contact_force_n: expected a force ≥ 0 N"),
        format!(
            "rac/{p}/tracking: tip_orientation_desired: expected a unit quaternion (w, x, y, z), all 0 or all null; its norm is 2"
        ),
        format!("rac/{p}/histograms: metrics.compute_time.count: 21, but the buckets hold 20"),
        format!("rac/{p}/histograms: metrics.state_age.buckets: 600 buckets, more than 512"),
        format!("rac/{p}/evil: not a key of this controller"),
    ] {
        assert!(log.contains(&refusal), "{refusal:?} not in\n{log}");
    }
    // The view: the valid samples' figures, untouched by the rest, marked stale at the end.
    let frames = monitor.stdout();
    let last = &frames[frames.rfind("rac monitor  prefix").unwrap()..];
    for part in [
        "telemetry #2",
        "ticks    200",
        "position 4.000e-2 m",
        "contact  20 ticks in contact   force 4.5 N now, 9.0 N max",
        "snapshots 2 received, 0 lost, 0 invalid",
        "!! no telemetry for 2.",
    ] {
        assert!(last.contains(part), "{part:?} not in the view:\n{last}");
    }
    // The compute row: the valid snapshots' 20 095 ns and 41 215 ns buckets (p50, p99 in
    // the last second) and the telemetry's cumulative figures, the same values.
    let compute = last.lines().find(|l| l.starts_with("compute")).unwrap();
    assert_eq!(compute.matches("20.1").count(), 2, "{compute}");
    assert_eq!(compute.matches("41.2").count(), 6, "{compute}");
}
