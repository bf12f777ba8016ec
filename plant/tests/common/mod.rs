//! Shared by the plant's integration tests: the paper scenario, a fake controller's
//! script, small conversions.
#![allow(
    clippy::unwrap_used,
    dead_code,
    unused_imports,
    reason = "each test binary uses a part; an unwrap is a test's assertion"
)]

use model::{ArmState, Chain};
use nalgebra::SVector;
use protocol::controller_to_plant::Mode;
use protocol::plant_to_controller::JointState;
use scenario::Scenario;
use std::path::PathBuf;
use std::sync::OnceLock;
pub use test_support::fake::FakeController;
pub use test_support::prefix;

pub const N: usize = 7;

/// An optimized build keeps up with real time (RK4 at 1 kHz); a debug build does not, so
/// wall-clock rates are checked only in optimized builds (CI runs `--release`). Everything
/// else is checked in plant time and holds in both.
pub const REAL_TIME: bool = !cfg!(debug_assertions);
pub const BAXTER: [&str; N] = [
    "right_s0", "right_s1", "right_e0", "right_e1", "right_w0", "right_w1", "right_w2",
];

pub fn scenario_path() -> PathBuf {
    test_support::repo("configs/scenarios/paper.toml")
}

pub fn scenario() -> Scenario {
    Scenario::load(&scenario_path()).unwrap()
}

/// Answers the next `count` states with `command(state)`; returns them.
pub fn drive(
    ctl: &mut FakeController,
    count: usize,
    mut command: impl FnMut(&JointState) -> (Mode, [f64; N], bool),
) -> Vec<JointState> {
    let mut seen = Vec::with_capacity(count);
    while seen.len() < count {
        let s = ctl.state();
        let (mode, tau, leave) = command(&s);
        ctl.send(mode, &tau, s.sequence, leave);
        seen.push(s);
    }
    seen
}

pub fn q_of(s: &JointState) -> [f64; N] {
    core::array::from_fn(|i| s.q[i])
}

pub fn model_state(s: &JointState) -> ArmState<N> {
    ArmState {
        q: SVector::from_fn(|i, _| s.q[i]),
        qd: SVector::from_fn(|i, _| s.qd[i]),
    }
}

/// Gravity compensation of the measured state on the controller's model.
pub fn gravity(s: &JointState) -> [f64; N] {
    static CHAIN: OnceLock<Chain<N>> = OnceLock::new();
    let chain = CHAIN.get_or_init(|| scenario().chain::<N>().unwrap());
    let g = chain
        .dynamics(&chain.kinematics(&model_state(s).q))
        .gravity_torques();
    core::array::from_fn(|i| g[i])
}
