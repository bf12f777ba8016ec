//! Where a deployment's iceoryx2 resources live, so that no other user can see, command
//! or block them (`protocol/RUNTIME.md`, section 1).
//!
//! iceoryx2 keeps its service and node records under a root directory (by default a shared
//! `/tmp/iceoryx2`, which whoever makes it first owns), reads a config file from the
//! working directory, and keeps shared memory in `/dev/shm` under names made of a prefix
//! and fixed parts. One of them, the node-id counter (its "global management segment"), it
//! makes readable and writable by everyone. The project sets all of it explicitly:
//!
//! - the root is [`default_root`] (or `--ipc-root`): created owner-only, refused if another
//!   user owns it or others may write it, or if another user could replace it (a parent
//!   that others may write, unless sticky, or that a user other than root or this one owns);
//! - the prefix of every iceoryx2 name is drawn at random per root: `rac` + the 64-bit
//!   secret kept in `<root>/namespace.secret` (0600), so every process of the deployment
//!   derives the same names and nobody else can predict or pre-create one;
//! - the node-id counter is created by this module, owner-only, before iceoryx2 would make
//!   it for everyone. Should one under this prefix belong to someone else (who read the
//!   name off `/dev/shm` and made it after, say, a reboot emptied `/dev/shm`), a new secret
//!   is drawn, under a lock in the root, so that processes starting together agree.

extern crate std;

use iceoryx2::config::Config;
use iceoryx2::prelude::{FileName, Path as IoxPath, SemanticString as _};
use iceoryx2_bb_elementary::package_version::PackageVersion;
use std::format;
use std::fs::{File, OpenOptions};
use std::io::{Read as _, Write as _};
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::string::{String, ToString};
use std::vec::Vec;

/// A root that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum NamespaceError {
    /// The directory cannot be created or inspected.
    #[error("iceoryx2 root {root}: {reason}")]
    Io {
        /// The directory.
        root: PathBuf,
        /// Why.
        reason: String,
    },
    /// It is not a directory (a file, or a symbolic link someone may have planted).
    #[error("iceoryx2 root {root}: not a directory (a symbolic link is refused too)")]
    NotADirectory {
        /// The path.
        root: PathBuf,
    },
    /// Another user owns it: their processes could command this user's robot.
    #[error(
        "iceoryx2 root {root} is owned by {}, not by this user (uid {user}): another user made it; remove it, or pass --ipc-root with a directory of your own",
        user_label(*owner)
    )]
    Owner {
        /// The path.
        root: PathBuf,
        /// Its owner.
        owner: u32,
        /// The running user.
        user: u32,
    },
    /// Group or others may write it.
    #[error(
        "iceoryx2 root {root} has mode {mode:o}: others may write it; chmod go-w it, or pass --ipc-root with a directory of your own"
    )]
    Writable {
        /// The path.
        root: PathBuf,
        /// Its permission bits.
        mode: u32,
    },
    /// A parent of the root could be changed by another user, who could then move the
    /// root away and put a directory of theirs in its place.
    #[error(
        "iceoryx2 root {root}: its parent {parent} (owner {}, mode {mode:o}) can be changed by another user, who could replace the root with one of theirs; pass --ipc-root with a directory whose every parent is owned by root or you and not writable by others (or sticky and root's, like /tmp)",
        user_label(*owner)
    )]
    UnsafeParent {
        /// The root.
        root: PathBuf,
        /// The parent at fault.
        parent: PathBuf,
        /// Its owner.
        owner: u32,
        /// Its permission bits.
        mode: u32,
    },
    /// The namespace's secret file is not one this module wrote.
    #[error(
        "iceoryx2 namespace secret {file}: {reason}; remove it (a new one is drawn; restart every process of the deployment)"
    )]
    Secret {
        /// The file.
        file: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// iceoryx2's node-id counter under this namespace's names belongs to another user
    /// even after a new secret was drawn.
    #[error(
        "iceoryx2's node-id counter {file} belongs to {}, not to this user (uid {user}): another user made it, and does so again under a new name; ask root to remove it",
        user_label(*owner)
    )]
    Blocked {
        /// The file in `/dev/shm`.
        file: PathBuf,
        /// Its owner.
        owner: u32,
        /// The running user.
        user: u32,
    },
    /// A path iceoryx2 cannot take (too long, not valid UTF-8).
    #[error("iceoryx2 root {root}: not a path iceoryx2 accepts")]
    Path {
        /// The path.
        root: PathBuf,
    },
}

/// The running user's effective uid.
fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

/// "uid 1001 (alice)", or "uid 1001" for a uid without a passwd entry.
fn user_label(uid: u32) -> String {
    let mut buf = [0u8; 1024];
    // SAFETY: an all-zero passwd is a valid value of the plain C struct; getpwuid_r fills
    // it with pointers into `buf`, which outlives their use below.
    let mut entry: libc::passwd = unsafe { core::mem::zeroed() };
    let mut found: *mut libc::passwd = core::ptr::null_mut();
    // SAFETY: every pointer is valid for the call, `buf.len()` is its size.
    let rc = unsafe {
        libc::getpwuid_r(
            uid,
            &mut entry,
            buf.as_mut_ptr().cast(),
            buf.len(),
            &mut found,
        )
    };
    if rc != 0 || found.is_null() || entry.pw_name.is_null() {
        return format!("uid {uid}");
    }
    // SAFETY: getpwuid_r succeeded: pw_name is a NUL-terminated string inside `buf`.
    let name = unsafe { core::ffi::CStr::from_ptr(entry.pw_name) };
    format!("uid {uid} ({})", name.to_string_lossy())
}

/// The default root: `$XDG_RUNTIME_DIR/rac` if that is set (a login session's private
/// runtime directory), else `/run/user/<uid>/rac` if that exists, else `/tmp/rac-<uid>`.
#[must_use]
pub fn default_root() -> PathBuf {
    let uid = euid();
    if let Some(dir) = std::env::var_os("XDG_RUNTIME_DIR").map(PathBuf::from)
        && dir.is_absolute()
    {
        return dir.join("rac");
    }
    let run = PathBuf::from(format!("/run/user/{uid}"));
    if run.is_dir() {
        return run.join("rac");
    }
    PathBuf::from(format!("/tmp/rac-{uid}"))
}

/// The secret's file in the root.
pub const SECRET_FILE: &str = "namespace.secret";
/// The lock file in the root, held while the secret is read or drawn.
pub const LOCK_FILE: &str = "namespace.lock";
/// Where Linux keeps POSIX shared memory (`shm_open` names).
pub const SHM_DIR: &str = "/dev/shm";

/// The parts of iceoryx2 0.10's name for its node-id counter after the prefix: the SHA-1,
/// in hex, of the type name `iceoryx2::node::global_management_segment::State`, `_`, the
/// storage name `node`. iceoryx2 appends `.<major>_<minor>_<patch>` and
/// `global.node.global_mgmt_suffix` (`.global_mgmt`). A test
/// (`tests/namespace.rs`) checks that a node iceoryx2 creates counts in this very file.
const NODE_COUNTER_NAME: &str = "9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node";

/// A checked root directory and the iceoryx2 configuration that uses it.
#[derive(Clone, Debug)]
pub struct Namespace {
    root: PathBuf,
    config: Config,
}

impl Namespace {
    /// The namespace at `root` (the [`default_root`] if `None`): created owner-only if
    /// missing, refused if it is not a directory of this user that others cannot write or
    /// replace; its secret read (drawn on first use) and its node-id counter made
    /// owner-only.
    ///
    /// # Errors
    /// [`NamespaceError`] naming the directory or file and what to do.
    pub fn open(root: Option<&Path>) -> Result<Self, NamespaceError> {
        let root = root.map_or_else(default_root, Path::to_path_buf);
        let io = |e: std::io::Error| NamespaceError::Io {
            root: root.clone(),
            reason: e.to_string(),
        };
        check_parents(&root)?;
        match std::fs::symlink_metadata(&root) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => std::fs::DirBuilder::new()
                .recursive(true)
                .mode(0o700)
                .create(&root)
                .map_err(io)?,
            Err(e) => return Err(io(e)),
            Ok(_) => {}
        }
        let meta = std::fs::symlink_metadata(&root).map_err(io)?;
        if !meta.file_type().is_dir() {
            return Err(NamespaceError::NotADirectory { root });
        }
        let user = euid();
        if meta.uid() != user {
            return Err(NamespaceError::Owner {
                owner: meta.uid(),
                user,
                root,
            });
        }
        let mode = meta.permissions().mode() & 0o7777;
        if mode & 0o022 != 0 {
            return Err(NamespaceError::Writable { root, mode });
        }
        let lock = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o600)
            .custom_flags(libc::O_NOFOLLOW)
            .open(root.join(LOCK_FILE))
            .map_err(io)?;
        lock.lock().map_err(io)?;
        let mut secret = Secret::read_or_draw(&root)?;
        let config = loop {
            let config = Self::config_for(&root, secret.0)?;
            match claim_node_counter(&config, user)? {
                Claim::Ours => break config,
                Claim::Foreign { .. } if secret.1 == Drawn::Read => {
                    secret = Secret::replace(&root)?;
                }
                Claim::Foreign { file, owner } => {
                    return Err(NamespaceError::Blocked { file, owner, user });
                }
            }
        };
        drop(lock);
        Ok(Self { root, config })
    }

    /// iceoryx2's configuration: its defaults, with the root here and the file-name prefix
    /// `rac` + the secret in 16 hex digits + `_`, never a config file.
    fn config_for(root: &Path, secret: u64) -> Result<Config, NamespaceError> {
        let bad = || NamespaceError::Path {
            root: root.to_path_buf(),
        };
        // The canonical path, so that every spelling of one directory gives one namespace.
        let canonical = std::fs::canonicalize(root).map_err(|_| bad())?;
        let text = canonical.to_str().ok_or_else(bad)?;
        let mut config = Config::default();
        let dir = format!("{text}/");
        config
            .global
            .set_root_path(&IoxPath::new(dir.as_bytes()).map_err(|_| bad())?);
        let prefix = format!("rac{secret:016x}_");
        config.global.prefix = FileName::new(prefix.as_bytes()).map_err(|_| bad())?;
        Ok(config)
    }

    /// The root directory.
    #[must_use]
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The iceoryx2 configuration every node of this namespace is created with.
    #[must_use]
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The path of iceoryx2's node-id counter of this namespace in `/dev/shm` (owner-only).
    #[must_use]
    pub fn node_counter(&self) -> PathBuf {
        node_counter_path(&self.config)
    }
}

/// Refuses a root that another user could replace: every existing directory above it must
/// be owned by root or this user and not writable by group or others, unless it is sticky
/// (there only an entry's owner may rename or remove it) and root's.
fn check_parents(root: &Path) -> Result<(), NamespaceError> {
    let io = |e: std::io::Error| NamespaceError::Io {
        root: root.to_path_buf(),
        reason: e.to_string(),
    };
    let absolute = std::path::absolute(root).map_err(io)?;
    // The nearest existing ancestor, with its symbolic links resolved.
    let mut existing = absolute.parent();
    while let Some(dir) = existing
        && !dir.exists()
    {
        existing = dir.parent();
    }
    let Some(existing) = existing else {
        return Ok(());
    };
    let canonical = std::fs::canonicalize(existing).map_err(io)?;
    let user = euid();
    for parent in canonical.ancestors() {
        let meta = std::fs::metadata(parent).map_err(io)?;
        let mode = meta.permissions().mode() & 0o7777;
        let owner = meta.uid();
        let sticky = mode & 0o1000 != 0;
        let owner_ok = owner == 0 || owner == user;
        let writable = mode & 0o022 != 0;
        if !owner_ok || (writable && !(sticky && owner == 0)) {
            return Err(NamespaceError::UnsafeParent {
                root: root.to_path_buf(),
                parent: parent.to_path_buf(),
                owner,
                mode,
            });
        }
    }
    Ok(())
}

/// Whether the secret was read from its file or drawn just now.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Drawn {
    Read,
    New,
}

/// The namespace's secret and where it came from.
struct Secret(u64, Drawn);

impl Secret {
    /// The secret in `root`, drawn and written if there is none (the caller holds the lock).
    fn read_or_draw(root: &Path) -> Result<Self, NamespaceError> {
        let file = root.join(SECRET_FILE);
        match std::fs::symlink_metadata(&file) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Self::replace(root),
            Err(e) => Err(secret_error(&file, e.to_string())),
            Ok(_) => Ok(Self(read_secret(&file)?, Drawn::Read)),
        }
    }

    /// A new secret, written atomically over any old one (the caller holds the lock).
    fn replace(root: &Path) -> Result<Self, NamespaceError> {
        let file = root.join(SECRET_FILE);
        let secret = draw().map_err(|e| secret_error(&file, e.to_string()))?;
        let temp = root.join(format!(".{SECRET_FILE}.{}", std::process::id()));
        let write = || -> std::io::Result<()> {
            let _ = std::fs::remove_file(&temp);
            let mut f = OpenOptions::new()
                .write(true)
                .create_new(true)
                .mode(0o600)
                .open(&temp)?;
            writeln!(f, "{secret:016x}")?;
            f.sync_all()?;
            std::fs::rename(&temp, &file)
        };
        write().map_err(|e| secret_error(&file, e.to_string()))?;
        Ok(Self(secret, Drawn::New))
    }
}

fn secret_error(file: &Path, reason: String) -> NamespaceError {
    NamespaceError::Secret {
        file: file.to_path_buf(),
        reason,
    }
}

/// The secret of `file`: a regular file of this user, owner-only, holding 16 hex digits.
fn read_secret(file: &Path) -> Result<u64, NamespaceError> {
    let bad = |reason: String| secret_error(file, reason);
    let mut f = OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW)
        .open(file)
        .map_err(|e| bad(e.to_string()))?;
    let meta = f.metadata().map_err(|e| bad(e.to_string()))?;
    if !meta.file_type().is_file() || meta.uid() != euid() || meta.mode() & 0o077 != 0 {
        return Err(bad(format!(
            "expected a regular file of this user with mode 600, found owner {} mode {:o}",
            user_label(meta.uid()),
            meta.mode() & 0o7777
        )));
    }
    let mut text = String::new();
    std::io::Read::take(&mut f, 64)
        .read_to_string(&mut text)
        .map_err(|e| bad(e.to_string()))?;
    let hex = text.trim_end_matches('\n');
    match u64::from_str_radix(hex, 16) {
        Ok(v) if hex.len() == 16 => Ok(v),
        _ => Err(bad(format!("expected 16 hex digits, found {hex:?}"))),
    }
}

/// 64 bits from the kernel's random number generator.
fn draw() -> std::io::Result<u64> {
    let mut bytes = [0u8; 8];
    File::open("/dev/urandom")?.read_exact(&mut bytes)?;
    Ok(u64::from_ne_bytes(bytes))
}

/// The node-id counter of `config`'s namespace in `/dev/shm`.
fn node_counter_path(config: &Config) -> PathBuf {
    let v = PackageVersion::get();
    let name = format!(
        "{}{NODE_COUNTER_NAME}.{}_{}_{}{}",
        config.global.prefix.as_string(),
        v.major(),
        v.minor(),
        v.patch(),
        config.global.node.global_mgmt_suffix.as_string()
    );
    Path::new(SHM_DIR).join(name)
}

/// What [`claim_node_counter`] found.
enum Claim {
    /// The counter is this user's, owner-only.
    Ours,
    /// Another user's file (or not a regular file) holds the name.
    Foreign {
        /// The file.
        file: PathBuf,
        /// Its owner.
        owner: u32,
    },
}

/// Makes iceoryx2's node-id counter of `config` owner-only before iceoryx2 would create it
/// readable and writable by everyone (iceoryx2-cal's protocol for a dynamic storage: the
/// file is made write-only, filled, then made readable, so an opener waits until it is
/// whole): 16 bytes, the iceoryx2 version as a u64 (`major << 32 | minor << 16 | patch`)
/// and a u32 counter of 0, native-endian, then padding. A counter of this user's left
/// with wider permissions (made by iceoryx2 itself) is narrowed; one left half-made
/// (still write-only, or of another size) is made again. The caller holds the lock.
fn claim_node_counter(config: &Config, user: u32) -> Result<Claim, NamespaceError> {
    let file = node_counter_path(config);
    let io = |e: std::io::Error| NamespaceError::Io {
        root: file.clone(),
        reason: e.to_string(),
    };
    for _ in 0..2 {
        match std::fs::symlink_metadata(&file) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(io(e)),
            Ok(meta) if !meta.file_type().is_file() || meta.uid() != user => {
                return Ok(Claim::Foreign {
                    owner: meta.uid(),
                    file,
                });
            }
            Ok(meta) if meta.len() == 16 && meta.mode() & 0o400 != 0 => {
                if meta.mode() & 0o077 != 0 {
                    std::fs::set_permissions(&file, std::fs::Permissions::from_mode(0o600))
                        .map_err(io)?;
                }
                return Ok(Claim::Ours);
            }
            Ok(_) => std::fs::remove_file(&file).map_err(io)?,
        }
        let mut f = match OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o200)
            .custom_flags(libc::O_NOFOLLOW)
            .open(&file)
        {
            Ok(f) => f,
            // Made meanwhile (by another user: this user's processes hold the lock).
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(io(e)),
        };
        // Made with the mode asked for whatever the umask: owner write only.
        f.set_permissions(std::fs::Permissions::from_mode(0o200))
            .map_err(io)?;
        let mut data = Vec::with_capacity(16);
        data.extend_from_slice(&PackageVersion::get().to_u64().to_ne_bytes());
        data.extend_from_slice(&0u32.to_ne_bytes());
        data.extend_from_slice(&[0; 4]);
        f.write_all(&data).map_err(io)?;
        f.set_permissions(std::fs::Permissions::from_mode(0o600))
            .map_err(io)?;
        return Ok(Claim::Ours);
    }
    match std::fs::symlink_metadata(&file) {
        Ok(meta) => Ok(Claim::Foreign {
            owner: meta.uid(),
            file,
        }),
        Err(e) => Err(io(e)),
    }
}
