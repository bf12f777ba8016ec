//! The Python package's tests (pytest, `tools/python/tests/`) from `cargo test`: this
//! checkout's `udq_rac` (its Python sources and the extension cargo just built, as
//! `udq_rac/_native.abi3.so` in a scratch directory on PYTHONPATH) in the Python of
//! `tools/setup` (target/ext/venv: pytest, numpy, pinocchio, example-robot-data, ray,
//! matplotlib, mcap). The project's binaries are this profile's. Fails when pytest fails
//! (or collects nothing); without the venv it skips with a note, except under CI=true.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// `target/<profile>`: where cargo put the extension and the workspace's binaries.
fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test's own path");
    exe.parent()
        .and_then(Path::parent)
        .expect("tests run from target/<profile>/deps")
        .to_path_buf()
}

/// A `udq_rac` package of this checkout in `dir`: the Python sources, the stubs and the
/// extension module built by cargo.
fn package(dir: &Path) -> PathBuf {
    let sources = Path::new(env!("CARGO_MANIFEST_DIR")).join("python/udq_rac");
    let pkg = dir.join("udq_rac");
    std::fs::create_dir_all(&pkg).unwrap();
    for entry in std::fs::read_dir(&sources).unwrap() {
        let path = entry.unwrap().path();
        if path.is_file() {
            std::fs::copy(&path, pkg.join(path.file_name().unwrap())).unwrap();
        }
    }
    let built = profile_dir().join("lib_native.so");
    assert!(
        built.is_file(),
        "{} missing: cargo builds it with the crate udq-rac-python",
        built.display()
    );
    let module = pkg.join("_native.abi3.so");
    std::fs::remove_file(&module).ok();
    std::os::unix::fs::symlink(&built, &module).unwrap();
    dir.to_path_buf()
}

#[test]
fn the_python_package_passes_its_pytest_suite() {
    let Some(python) = test_support::ext::python("pytest", "udq_rac's pytest suite") else {
        return;
    };
    let scratch = test_support::scratch("udq-rac-pytest");
    let path = package(&scratch);
    let tests = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests");
    let out = Command::new(python)
        .args(["-m", "pytest", "-p", "no:cacheprovider", "-q", "-rs"])
        .arg(&tests)
        .env("PYTHONPATH", &path)
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .env("UDQ_RAC_BIN_DIR", profile_dir())
        .current_dir(test_support::repo(""))
        .output()
        .expect("python -m pytest starts");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    println!("{stdout}");
    eprintln!("{stderr}");
    assert!(
        out.status.success(),
        "pytest exited with {:?} (5: no tests collected):\n{stdout}\n{stderr}",
        out.status.code()
    );
    std::fs::remove_dir_all(&scratch).ok();
}
