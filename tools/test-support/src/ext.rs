//! What `tools/setup` installs under `target/ext/`: the Python environment of the tests'
//! independent parts (franky-sim, mcap, eclipse-zenoh) and MuJoCo's library. Without it a
//! test skips, except on CI (`.ci/run` runs `tools/setup` first).

use crate::{on_ci, repo};
use std::path::PathBuf;

/// `target/ext/venv/bin/python` if `tools/setup` made it and it imports `module`.
/// Without it: a failure on CI, else a note naming the test and `None`.
///
/// # Panics
/// On CI when the environment or the module is missing.
#[must_use]
pub fn python(module: &str, test: &str) -> Option<PathBuf> {
    let python = repo("target/ext/venv/bin/python");
    let ok = python.is_file()
        && std::process::Command::new(&python)
            .args(["-c", &format!("import {module}")])
            .output()
            .is_ok_and(|out| out.status.success());
    if !ok {
        assert!(
            !on_ci(),
            "{test}: Python module {module} missing from target/ext/venv on CI: run tools/setup"
        );
        eprintln!("skipped {test}: Python module {module} missing (run tools/setup)");
        return None;
    }
    Some(python)
}
