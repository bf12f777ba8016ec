//! What the tests of every crate share (a dev-dependency only):
//!
//! - [`alloc`]: a counting global allocator, armed per thread;
//! - [`repo`], [`bin`], [`scratch`], [`prefix`]: the workspace's files and built binaries, a
//!   scratch directory and a service-name prefix unique to a test;
//! - [`Proc`]: a child process with its stderr in a file, killed when the test ends;
//!   [`paper_plant`], [`paper_controller`]: the real binaries on the paper scenario;
//! - [`fake`] (feature `ipc`): a fake controller and a fake plant on the role ports, and a
//!   watcher of a plant's states;
//! - [`goals`] (feature `goals`): the real plant and controller for the goal tests, a raw
//!   goal client, what they check in the recording;
//! - [`ros`] (feature `ros`): a ROS master of a test's own;
//! - [`ext`]: what `tools/setup` installs (the tests' Python environment);
//! - [`summary`], [`number`]: a process's JSON summary line and the numbers in it;
//! - [`fuzz`]: a small mutation fuzzer over a committed corpus.
#![warn(missing_docs)]

pub mod alloc;
pub mod ext;
#[cfg(feature = "ipc")]
pub mod fake;
pub mod fuzz;
#[cfg(feature = "goals")]
pub mod goals;
pub mod netns;
mod proc;
#[cfg(feature = "ros")]
pub mod ros;
mod summary;

pub use proc::Proc;
use std::path::{Path, PathBuf};
pub use summary::{number, summary};

/// `path` relative to the workspace's root.
#[must_use]
pub fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

/// The workspace's binary `name`, built in the profile of the running test
/// (`target/<profile>/<name>`; `cargo test --workspace` builds every binary first).
///
/// # Panics
/// If it is not there, saying how to build it.
#[must_use]
pub fn bin(name: &str) -> PathBuf {
    // target/<profile>/deps/<this test> → target/<profile>/<name>
    let exe = std::env::current_exe().expect("the test's own path");
    let profile = exe
        .parent()
        .and_then(Path::parent)
        .expect("tests run from target/<profile>/deps");
    let path = profile.join(name);
    assert!(
        path.exists(),
        "{} missing: run the tests with `cargo test --workspace`",
        path.display()
    );
    path
}

/// A service-name prefix no other test or run on the machine uses:
/// `rac/test/<pid>/<test>`.
#[must_use]
pub fn prefix(test: &str) -> String {
    format!("rac/test/{}/{test}", std::process::id())
}

/// A fresh directory for `test`'s files under the temporary directory.
///
/// # Panics
/// If it cannot be created.
#[must_use]
pub fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rac-test-{}-{test}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch directory");
    dir
}

/// True on CI (`CI` set), where a test whose tool is missing must fail, not skip.
#[must_use]
pub fn on_ci() -> bool {
    std::env::var_os("CI").is_some()
}

/// A deterministic pseudo-random array, uniform in [-span, span] (xorshift64 on `seed`).
pub fn uniform<const N: usize>(seed: &mut u64, span: f64) -> [f64; N] {
    core::array::from_fn(|_| {
        *seed ^= *seed << 13;
        *seed ^= *seed >> 7;
        *seed ^= *seed << 17;
        span * ((*seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0)
    })
}

/// The paper's scenario, `configs/scenarios/paper.toml`.
#[must_use]
pub fn paper() -> PathBuf {
    repo("configs/scenarios/paper.toml")
}

/// The plant's watchdog and the controller's state-age limit in the system tests, in
/// control periods. The guest stalls for up to ~70 ms now and then (`docs/performance.md`,
/// known limitations), which trips the defaults of 3 periods; these tests check behaviour,
/// not the machine's jitter.
pub const STALL_TOLERANT: &str = "20";

/// `rac-plant` on the paper scenario and prefix `p` with a stall-tolerant watchdog, its
/// log in `dir`; with `--keep-serving`, since the tests watch the plant, or run another
/// controller on it, after a controller's clean end.
#[must_use]
pub fn paper_plant(p: &str, dir: &Path, extra: &[&str]) -> Proc {
    let mut args = vec!["--keep-serving"];
    args.extend_from_slice(extra);
    paper_process("rac-plant", "--command-timeout-periods", p, dir, &args)
}

/// `rac-controller` on the paper scenario and prefix `p` with a stall-tolerant state-age
/// limit, its log in `dir`.
#[must_use]
pub fn paper_controller(p: &str, dir: &Path, extra: &[&str]) -> Proc {
    paper_process("rac-controller", "--max-state-age-periods", p, dir, extra)
}

fn paper_process(name: &str, tolerance: &str, p: &str, dir: &Path, extra: &[&str]) -> Proc {
    let scenario = paper();
    let scenario = scenario.to_str().expect("a UTF-8 path");
    let mut args = vec![
        "--scenario",
        scenario,
        "--prefix",
        p,
        tolerance,
        STALL_TOLERANT,
    ];
    args.extend_from_slice(extra);
    Proc::start(&bin(name), &args, dir, &[])
}
