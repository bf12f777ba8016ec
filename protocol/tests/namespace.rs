//! The namespace (`protocol/RUNTIME.md`, section 1): its secret, the node-id counter it
//! makes owner-only for iceoryx2, and the roots it refuses. The tests that act as another
//! user run the real binaries (`tools/tests/hostile.rs`); here another user's files are
//! made by root with `chown`, where the test runs as root.
#![allow(
    clippy::unwrap_used,
    reason = "test code: an unwrap is its assertion (clippy.toml's allow-unwrap-in-tests covers #[test] functions, not their helpers)"
)]

use protocol::ipc::{Namespace, NamespaceError, PLANT_NODE, node};
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

/// A fresh directory of this test's, mode 0755 (its parents are /tmp and root's).
fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rac-ns-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o755)).unwrap();
    dir
}

fn is_root() -> bool {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() == 0 }
}

/// Skips (with a note) a test that needs root, except on CI, which runs as root.
fn needs_root(test: &str) -> bool {
    if is_root() {
        return true;
    }
    assert!(std::env::var_os("CI").is_none(), "CI runs {test} as root");
    eprintln!("{test}: skipped, needs root (to make files of another user)");
    false
}

fn prefix(ns: &Namespace) -> String {
    ns.config().global.prefix.to_string()
}

/// The node counter's u32 after iceoryx2's version (bytes 8..12).
fn count(file: &Path) -> u32 {
    let bytes = std::fs::read(file).unwrap();
    assert_eq!(bytes.len(), 16, "{}", file.display());
    u32::from_ne_bytes(bytes[8..12].try_into().unwrap())
}

/// Every file in /dev/shm under `prefix`.
fn shm_files(prefix: &str) -> Vec<PathBuf> {
    std::fs::read_dir("/dev/shm")
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with(prefix))
        .map(|e| e.path())
        .collect()
}

#[test]
fn the_node_counter_is_made_owner_only_and_iceoryx2_counts_in_it() {
    let root = scratch("counter").join("ns");
    let ns = Namespace::open(Some(&root)).unwrap();
    let p = prefix(&ns);
    assert!(
        p.starts_with("rac") && p.ends_with('_') && p.len() == 20,
        "{p}"
    );
    let counter = ns.node_counter();
    let meta = std::fs::metadata(&counter).unwrap();
    assert_eq!(meta.mode() & 0o7777, 0o600, "{}", counter.display());
    assert_eq!(meta.uid(), unsafe { libc::geteuid() });
    assert_eq!(count(&counter), 0);
    {
        let _a = node(PLANT_NODE, &ns).unwrap();
        let _b = node(PLANT_NODE, &ns).unwrap();
        // iceoryx2 counted both nodes in this file, and made no other counter.
        assert_eq!(count(&counter), 2);
        let counters: Vec<_> = shm_files(&p)
            .into_iter()
            .filter(|f| f.to_string_lossy().ends_with(".global_mgmt"))
            .collect();
        assert_eq!(counters, std::slice::from_ref(&counter));
        // Nothing of the namespace in /dev/shm is open to others.
        for f in shm_files(&p) {
            let mode = std::fs::metadata(&f).unwrap().mode() & 0o077;
            assert_eq!(mode, 0, "{} is open to others", f.display());
        }
    }
    // The secret is kept, owner-only: a second process derives the same names.
    let secret = root.join(protocol::ipc::SECRET_FILE);
    assert_eq!(std::fs::metadata(&secret).unwrap().mode() & 0o7777, 0o600);
    let again = Namespace::open(Some(&root)).unwrap();
    assert_eq!(prefix(&again), p);
    assert_eq!(count(&counter), 2, "opening again keeps the count");
    // Another root draws another secret.
    let other = Namespace::open(Some(&scratch("counter_other").join("ns"))).unwrap();
    assert_ne!(prefix(&other), p);
    let _ = std::fs::remove_file(counter);
    let _ = std::fs::remove_file(other.node_counter());
}

/// A counter of this user's that iceoryx2 made for everyone (0666) is narrowed, and a
/// half-made one (write-only, or cut short) is made again.
#[test]
fn a_counter_left_open_or_half_made_is_repaired() {
    let root = scratch("repair").join("ns");
    let counter = Namespace::open(Some(&root)).unwrap().node_counter();
    std::fs::set_permissions(&counter, std::fs::Permissions::from_mode(0o666)).unwrap();
    Namespace::open(Some(&root)).unwrap();
    assert_eq!(std::fs::metadata(&counter).unwrap().mode() & 0o7777, 0o600);
    for (what, mode, bytes) in [("write-only", 0o200, 16), ("cut", 0o600, 3)] {
        std::fs::write(&counter, vec![0xff; bytes]).unwrap();
        std::fs::set_permissions(&counter, std::fs::Permissions::from_mode(mode)).unwrap();
        let ns = Namespace::open(Some(&root)).unwrap();
        assert_eq!(count(&counter), 0, "{what}");
        node(PLANT_NODE, &ns).unwrap_or_else(|e| panic!("{what}: {e}"));
    }
    let _ = std::fs::remove_file(counter);
}

/// Issue 22, 4: another user made the counter under this namespace's name (they read it off
/// /dev/shm, which anyone may list, and /dev/shm was emptied since, e.g. by a reboot): a new
/// secret is drawn, nodes are made under new names, and the other user's file is untouched.
#[test]
fn another_users_counter_under_our_name_draws_a_new_secret() {
    if !needs_root("another_users_counter_under_our_name_draws_a_new_secret") {
        return;
    }
    let root = scratch("squat").join("ns");
    let ns = Namespace::open(Some(&root)).unwrap();
    let (old, counter) = (prefix(&ns), ns.node_counter());
    std::fs::remove_file(&counter).unwrap();
    std::fs::write(&counter, b"").unwrap();
    std::fs::set_permissions(&counter, std::fs::Permissions::from_mode(0o666)).unwrap();
    std::os::unix::fs::chown(&counter, Some(65534), Some(65534)).unwrap();
    let ns = Namespace::open(Some(&root)).unwrap();
    assert_ne!(prefix(&ns), old);
    assert_ne!(ns.node_counter(), counter);
    node(PLANT_NODE, &ns).unwrap();
    assert_eq!(std::fs::metadata(&counter).unwrap().uid(), 65534);
    assert_eq!(std::fs::metadata(&counter).unwrap().len(), 0);
    // Everyone opening the namespace now agrees on the new names.
    assert_eq!(prefix(&Namespace::open(Some(&root)).unwrap()), prefix(&ns));
    let _ = std::fs::remove_file(&counter);
    let _ = std::fs::remove_file(ns.node_counter());
}

/// The parent of the root: refused if others may write it (unless sticky and root's), or if
/// a user other than root or this one owns it; the message names the parent.
#[test]
fn a_root_another_user_could_replace_is_refused() {
    let dir = scratch("parent");
    let open = dir.join("open");
    std::fs::create_dir(&open).unwrap();
    std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o777)).unwrap();
    let err = Namespace::open(Some(&open.join("deeper/ns"))).unwrap_err();
    assert!(matches!(err, NamespaceError::UnsafeParent { .. }), "{err}");
    let msg = err.to_string();
    assert!(
        msg.contains(&format!("its parent {} (owner uid", open.display()))
            && msg.contains("mode 777"),
        "{msg}"
    );
    assert!(!open.join("deeper").exists(), "nothing made there");
    // Sticky and this user's: only root's sticky directories (like /tmp) are trusted.
    std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o1777)).unwrap();
    let sticky = Namespace::open(Some(&open.join("ns")));
    if is_root() {
        let ns = sticky.unwrap();
        let _ = std::fs::remove_file(ns.node_counter());
        std::os::unix::fs::chown(&open, Some(65534), None).unwrap();
        std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o755)).unwrap();
        let err = Namespace::open(Some(&open.join("ns")))
            .unwrap_err()
            .to_string();
        assert!(err.contains("owner uid 65534"), "{err}");
    } else {
        assert!(
            sticky.is_err(),
            "a sticky directory of a user is not root's"
        );
    }
}

/// A secret file another process of this user widened or damaged is refused, naming it.
#[test]
fn a_damaged_secret_is_refused_naming_its_file() {
    let root = scratch("secret").join("ns");
    let ns = Namespace::open(Some(&root)).unwrap();
    let _ = std::fs::remove_file(ns.node_counter());
    let secret = root.join(protocol::ipc::SECRET_FILE);
    std::fs::set_permissions(&secret, std::fs::Permissions::from_mode(0o644)).unwrap();
    let msg = Namespace::open(Some(&root)).unwrap_err().to_string();
    assert!(
        msg.contains(&secret.display().to_string()) && msg.contains("mode 644"),
        "{msg}"
    );
    std::fs::write(&secret, "not hex\n").unwrap();
    std::fs::set_permissions(&secret, std::fs::Permissions::from_mode(0o600)).unwrap();
    let msg = Namespace::open(Some(&root)).unwrap_err().to_string();
    assert!(msg.contains("expected 16 hex digits"), "{msg}");
}
