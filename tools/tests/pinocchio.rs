//! The model against pinocchio: fixtures written by `tools/fixtures/gen_fixtures.py`
//! (pinocchio 4.1 from PyPI) for Baxter's right arm, the Franka Panda and a
//! three-joint chain with prismatic and continuous joints. No Python needed here.

use serde::Deserialize;
use std::path::{Path, PathBuf};
use tools::cmd::model::{self as inspect, ModelOut, StatesIn};

/// Agreement required on every quantity: absolute below 1, relative above. Observed
/// (2026-12-25, printed by each check): Baxter 5.2e-12 (ABA's q̈), Panda 8.6e-13, the
/// mixed chain 3.6e-14; 10x the largest (was 1e-9, 200x).
const TOL: f64 = 5e-11;

#[derive(Deserialize)]
struct Meta {
    urdf: String,
    base: String,
    tip: String,
    gravity: [f64; 3],
}

#[derive(Deserialize)]
struct Fixture {
    meta: Meta,
    input: StatesIn,
    expected: ModelOut,
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn fixture(name: &str) -> (Fixture, PathBuf) {
    let path = root().join("tools/tests/fixtures").join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    (serde_json::from_str(&text).expect("fixture parses"), path)
}

thread_local! {
    /// The largest difference seen, in units of the tolerance's scale (absolute below 1,
    /// relative above), and where: printed by each check, what `TOL` is set from.
    static WORST: std::cell::RefCell<(f64, String)> = const { std::cell::RefCell::new((0.0, String::new())) };
}

fn close(what: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        let scaled = (g - w).abs() / w.abs().max(1.0);
        WORST.with_borrow_mut(|worst| {
            if scaled > worst.0 {
                *worst = (scaled, format!("{what}[{k}]"));
            }
        });
        let tol = TOL * w.abs().max(1.0);
        assert!(
            (g - w).abs() <= tol,
            "{what}[{k}]: got {g:e}, pinocchio {w:e}, diff {:e}",
            (g - w).abs()
        );
    }
}

fn close_rows(what: &str, got: &[Vec<f64>], want: &[Vec<f64>]) {
    assert_eq!(got.len(), want.len(), "{what}: rows");
    for (r, (g, w)) in got.iter().zip(want).enumerate() {
        close(&format!("{what} row {r}"), g, w);
    }
}

fn check(name: &str) {
    let (fx, path) = fixture(name);
    assert!(fx.input.states.len() >= 20, "{name}: at least 20 states");
    let desc = model::urdf::ChainDescription::from_file(
        &root().join(&fx.meta.urdf),
        &fx.meta.base,
        &fx.meta.tip,
    )
    .expect("URDF loads");
    let gravity = nalgebra::Vector3::from(fx.meta.gravity);
    let out = inspect::evaluate(&desc, &fx.input, gravity, &path).expect("model evaluates");
    assert_eq!(out.joints, fx.expected.joints, "{name}: joint names");
    assert_eq!(out.states.len(), fx.expected.states.len(), "{name}: states");
    for (i, (g, w)) in out.states.iter().zip(&fx.expected.states).enumerate() {
        let at = |q: &str| format!("{name} state {i} {q}");
        close(&at("p"), &g.pose.p, &w.pose.p);
        // w ≥ 0 on both sides; at w = 0 the quaternion sign is free.
        let (gq, wq) = (g.pose.quat_wxyz, w.pose.quat_wxyz);
        let sign = if gq.iter().zip(&wq).map(|(a, b)| a * b).sum::<f64>() < 0.0 {
            -1.0
        } else {
            1.0
        };
        close(&at("quat_wxyz"), &gq.map(|c| c * sign), &wq);
        close_rows(&at("J_spatial"), &g.J_spatial, &w.J_spatial);
        close(
            &at("Jdot_qd_spatial"),
            &g.Jdot_qd_spatial,
            &w.Jdot_qd_spatial,
        );
        close_rows(&at("J_point"), &g.J_point, &w.J_point);
        close(&at("Jdot_qd_point"), &g.Jdot_qd_point, &w.Jdot_qd_point);
        close_rows(&at("H"), &g.H, &w.H);
        close(&at("C_qd"), &g.C_qd, &w.C_qd);
        close(&at("G"), &g.G, &w.G);
        close(&at("tau"), &g.tau, &w.tau);
        close(&at("qdd_aba"), &g.qdd_aba, &w.qdd_aba);
    }
    WORST.with_borrow(|(worst, at)| eprintln!("{name}: largest difference {worst:.1e} (at {at})"));
}

#[test]
fn baxter_right_arm_agrees_with_pinocchio() {
    check("baxter_right.json");
}

#[test]
fn panda_agrees_with_pinocchio() {
    check("panda.json");
}

#[test]
fn prismatic_and_continuous_joints_agree_with_pinocchio() {
    check("mixed3.json");
}

/// The same check through the `rac model` binary, as a user calls it.
#[test]
fn the_model_command_prints_what_pinocchio_computes() {
    let (fx, _) = fixture("baxter_right.json");
    let dir = std::env::temp_dir().join(format!("rac-model-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let states = dir.join("states.json");
    std::fs::write(&states, serde_json::to_string(&fx.input).unwrap()).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rac"))
        .args(["model", "--urdf"])
        .arg(root().join(&fx.meta.urdf))
        .args(["--base", "base", "--tip", "right_hand", "--states"])
        .arg(&states)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got: ModelOut = serde_json::from_slice(&out.stdout).expect("one JSON object on stdout");
    assert_eq!(got.joints, fx.expected.joints);
    assert_eq!(got.states.len(), fx.expected.states.len());
    for (g, w) in got.states.iter().zip(&fx.expected.states) {
        close("tau", &g.tau, &w.tau);
        close_rows("H", &g.H, &w.H);
        close("qdd_aba", &g.qdd_aba, &w.qdd_aba);
    }
    std::fs::remove_dir_all(&dir).ok();
}
