//! Monitoring from another host, on this machine: two network namespaces made by the test
//! (a veth pair, private addresses that exist only inside them, removed at the end). The
//! plant, the controller and the gateway run in one ("the robot's PC"); the remote monitor
//! and Python's eclipse-zenoh (an independent subscriber, `target/ext/venv`) in the other
//! ("the workstation"). Needs root (`ip netns`), the workspace's binaries and this
//! crate's `zenoh` feature; without root or the venv it skips, except on CI.
//!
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
}

fn ip(args: &[&str]) -> bool {
    Command::new("ip")
        .args(args)
        .status()
        .is_ok_and(|s| s.success())
}

impl Namespaces {
    /// Makes them, or `None` (a note) without the rights to, except on CI.
    fn new(test: &str) -> Option<Self> {
        let id = std::process::id() % 250;
        let (robot, workstation) = (format!("racr{id}"), format!("racw{id}"));
        let (va, vb) = (format!("racvr{id}"), format!("racvw{id}"));
        if !ip(&["netns", "add", &robot]) {
            assert!(!on_ci(), "{test}: ip netns add failed on CI (needs root)");
            eprintln!("skipped {test}: cannot make network namespaces (needs root and ip)");
            return None;
        }
        let ns = Self {
            robot,
            workstation,
            robot_ip: format!("10.213.{id}.1"),
        };
        let peer = format!("10.213.{id}.2/30");
        let own = format!("{}/30", ns.robot_ip);
        let steps: [&[&str]; 9] = [
            &["netns", "add", &ns.workstation],
            &["link", "add", &va, "type", "veth", "peer", "name", &vb],
            &["link", "set", &va, "netns", &ns.robot],
            &["link", "set", &vb, "netns", &ns.workstation],
            &["-n", &ns.robot, "addr", "add", &own, "dev", &va],
            &["-n", &ns.workstation, "addr", "add", &peer, "dev", &vb],
            &["-n", &ns.robot, "link", "set", &va, "up"],
            &["-n", &ns.workstation, "link", "set", &vb, "up"],
            &["-n", &ns.robot, "link", "set", "lo", "up"],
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

#[test]
fn a_remote_monitor_in_another_namespace_sees_the_controller_through_the_gateway() {
    let test = "gateway_remote";
    let Some(ns) = Namespaces::new(test) else {
        return;
    };
    let (p, dir) = (prefix(test), scratch(test));
    let scenario = paper();
    let scenario = scenario.to_str().unwrap();
    let endpoint = format!("tcp/{}:7447", ns.robot_ip);
    let common = ["--scenario", scenario, "--prefix", &p];
    let mut plant_args = common.to_vec();
    plant_args.extend(["--command-timeout-periods", "40"]);
    let _plant = Namespaces::start(&ns.robot, &bin("rac-plant"), &plant_args, &dir);
    let mut ctl_args = common.to_vec();
    ctl_args.extend([
        "--duration",
        "8",
        "--max-state-age-periods",
        "40",
        "--summary-json",
    ]);
    let mut controller = Namespaces::start(&ns.robot, &bin("rac-controller"), &ctl_args, &dir);
    // The same pair again, no gateway on it, at the same time: what the gateway adds to
    // the loop's timing, under the same load.
    let p2 = format!("{p}/bare");
    let mut bare_plant_args = plant_args.clone();
    bare_plant_args[3] = p2.as_str();
    let _bare_plant = Namespaces::start(&ns.robot, &bin("rac-plant"), &bare_plant_args, &dir);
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
        "10",
    ];
    let mut gateway = Namespaces::start(&ns.robot, &bin("rac-gateway"), &gateway_args, &dir);

    // The address exists only inside the pair: no interface of the host's own namespace
    // has it. (A TCP connect from here proves nothing: a sandbox may answer any address.)
    let host = Command::new("ip").args(["-o", "addr"]).output().unwrap();
    assert!(!String::from_utf8_lossy(&host.stdout).contains(&ns.robot_ip));

    let python = test_support::ext::python("zenoh", test);
    let key = rac_gateway::telemetry_key(&p);
    let mut py = python.as_ref().map(|py| {
        let script = repo("tools/gateway/tests/zenoh_sub.py");
        Namespaces::start(
            &ns.workstation,
            py,
            &[script.to_str().unwrap(), &endpoint, &key, "20"],
            &dir,
        )
    });
    let monitor_args = [
        "monitor",
        "--remote",
        &endpoint,
        "--prefix",
        &p,
        "--samples",
        "30",
        "--json",
    ];
    let mut monitor = Namespaces::start(&ns.workstation, &bin("rac-gateway"), &monitor_args, &dir);
    assert!(
        monitor.wait(Duration::from_secs(30)).success(),
        "monitor:\n{}",
        monitor.log()
    );
    let samples: Vec<Value> = monitor
        .stdout()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(samples.len(), 30);
    assert!(
        samples
            .windows(2)
            .all(|w| w[1]["sequence"].as_u64() > w[0]["sequence"].as_u64())
    );
    assert!(
        samples
            .windows(2)
            .all(|w| w[1]["ticks"].as_u64() >= w[0]["ticks"].as_u64())
    );
    assert!(
        samples.last().unwrap()["ticks"].as_u64().unwrap() > 100,
        "the loop runs"
    );
    // The tracking error from the first tick on (a sample before it carries none: null):
    // the paper's initial error of about 0.2 m, converging.
    let errors: Vec<f64> = samples
        .iter()
        .filter(|s| s["ticks"].as_u64() > Some(0))
        .map(|s| s["position_error_m"].as_f64().unwrap_or(f64::NAN))
        .collect();
    assert!(
        errors.iter().all(|e| e.is_finite() && *e < 0.5)
            && errors.last() < errors.first()
            && errors.last().is_some_and(|e| *e < 0.01),
        "position errors: {errors:?}"
    );
    let delays: Vec<f64> = samples
        .iter()
        .map(|s| s["delay_us"].as_f64().unwrap())
        .collect();
    let gateway_delays: Vec<f64> = samples
        .iter()
        .map(|s| s["gateway_delay_us"].as_f64().unwrap())
        .collect();
    assert!(delays.iter().all(|d| *d > 0.0 && *d < 1e6), "{delays:?}");
    eprintln!(
        "{test}: telemetry controller → remote monitor: median {:.0} µs, max {:.0} µs (controller → gateway median {:.0} µs), {} samples",
        median(delays.clone()),
        delays.iter().copied().fold(0.0, f64::max),
        median(gateway_delays),
        delays.len()
    );

    if let Some(py) = py.as_mut() {
        assert!(
            py.wait(Duration::from_secs(40)).success(),
            "python:\n{}",
            py.log()
        );
        let got: Vec<Value> = serde_json::from_str(py.stdout().trim()).unwrap();
        assert_eq!(got.len(), 20, "the Python subscriber's samples");
        assert!(got.iter().all(|s| s["key"] == key.as_str()));
        assert!(
            got.windows(2)
                .all(|w| w[1]["sequence"].as_u64() > w[0]["sequence"].as_u64())
        );
        let d: Vec<f64> = got
            .iter()
            .map(|s| {
                (s["received_ns"].as_f64().unwrap() - s["timestamp_ns"].as_f64().unwrap()) * 1e-3
            })
            .collect();
        eprintln!(
            "{test}: controller → Python subscriber: median {:.0} µs",
            median(d)
        );
    }
    assert!(
        controller.wait(Duration::from_secs(30)).success(),
        "controller:\n{}",
        controller.log()
    );
    assert!(
        bare.wait(Duration::from_secs(30)).success(),
        "controller:\n{}",
        bare.log()
    );
    for (name, c) in [
        ("with the gateway", &mut controller),
        ("without", &mut bare),
    ] {
        let s: Value = serde_json::from_str(c.stdout().lines().last().unwrap()).unwrap();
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
        gateway.wait(Duration::from_secs(20)).success(),
        "gateway:\n{}",
        gateway.log()
    );
}
