//! A child process of a test: stderr into a log file, stdout piped and drained as it comes
//! (a child that prints more than a pipe holds must not block on it), `RUST_LOG=info`, and
//! killed (SIGKILL) and reaped when dropped, so a failing test leaves nothing running.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// A child process of a test.
pub struct Proc {
    name: String,
    child: Child,
    log: PathBuf,
    /// The thread reading its stdout to the end.
    stdout: Option<std::thread::JoinHandle<String>>,
}

impl Proc {
    /// Starts `program` with `args` and the extra environment `env`; its log goes into
    /// `dir`.
    ///
    /// # Panics
    /// If it cannot be started.
    #[must_use]
    pub fn start(program: &Path, args: &[&str], dir: &Path, env: &[(&str, &str)]) -> Self {
        let mut command = Command::new(program);
        command.args(args).envs(env.iter().copied());
        Self::spawn(command, dir)
    }

    /// Starts `command` as prepared by the test (working directory, another user, …);
    /// its log goes into `dir`.
    ///
    /// # Panics
    /// If it cannot be started.
    #[must_use]
    pub fn spawn(mut command: Command, dir: &Path) -> Self {
        static N: AtomicU64 = AtomicU64::new(0);
        let name = Path::new(command.get_program())
            .file_name()
            .map_or_else(|| "child".into(), |n| n.to_string_lossy().to_string());
        let log = dir.join(format!("{name}-{}.log", N.fetch_add(1, Ordering::Relaxed)));
        let mut child = command
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(&log).expect("log file"))
            .spawn()
            .unwrap_or_else(|e| panic!("start {name}: {e}"));
        let stdout = child.stdout.take().map(|mut out| {
            std::thread::spawn(move || {
                let mut s = String::new();
                let _ = std::io::Read::read_to_string(&mut out, &mut s);
                s
            })
        });
        Self {
            name,
            child,
            log,
            stdout,
        }
    }

    /// Its process id.
    #[must_use]
    pub fn id(&self) -> u32 {
        self.child.id()
    }

    /// Everything it logged so far (stderr).
    #[must_use]
    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Everything it wrote to stdout; call after it ended (it waits for the end of its
    /// stdout), once: later calls return nothing.
    pub fn stdout(&mut self) -> String {
        self.stdout
            .take()
            .and_then(|reader| reader.join().ok())
            .unwrap_or_default()
    }

    /// Its exit status, if it has exited.
    pub fn try_wait(&mut self) -> Option<ExitStatus> {
        self.child.try_wait().ok().flatten()
    }

    /// Waits for it to exit by itself.
    ///
    /// # Panics
    /// If it does not within `timeout`, with its log.
    pub fn wait(&mut self, timeout: Duration) -> ExitStatus {
        let end = Instant::now() + timeout;
        loop {
            if let Some(s) = self.try_wait() {
                return s;
            }
            assert!(
                Instant::now() < end,
                "{} did not exit within {timeout:?}; log:\n{}",
                self.name,
                self.log()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Waits for its log to contain `text`.
    ///
    /// # Panics
    /// If it exits first or `timeout` passes, with its log.
    pub fn wait_log(&mut self, text: &str, timeout: Duration) {
        let end = Instant::now() + timeout;
        while !self.log().contains(text) {
            if let Some(status) = self.try_wait() {
                panic!(
                    "{} exited ({status}) before logging {text:?}; log:\n{}",
                    self.name,
                    self.log()
                );
            }
            assert!(
                Instant::now() < end,
                "{} did not log {text:?} within {timeout:?}; log:\n{}",
                self.name,
                self.log()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Sends it `signal`.
    pub fn signal(&self, signal: i32) {
        // SAFETY: kill(2) with the pid of our own, not yet reaped, child.
        unsafe { libc::kill(self.child.id() as i32, signal) };
    }

    /// SIGTERM, then waits up to 15 s: a clean stop.
    pub fn terminate(&mut self) -> ExitStatus {
        self.signal(libc::SIGTERM);
        self.wait(Duration::from_secs(15))
    }

    /// SIGKILL, and reaps it.
    pub fn kill9(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill9();
    }
}
