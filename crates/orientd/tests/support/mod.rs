//! Shared by the tests that run the real `orientd` binary: spawn it with a
//! data dir and flags, read its `listening on` line, stop it with SIGTERM
//! (expecting a clean exit) or SIGKILL. Killed on drop, so nothing outlives a
//! failing test.

#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// A running `orientd` child process.
pub struct Orientd {
    /// The process.
    pub child: Child,
    /// `IP:PORT` from its `listening on http://IP:PORT` line.
    pub addr: String,
}

impl Orientd {
    /// Starts `orientd --listen 127.0.0.1:0 --log warn --data-dir DATA ARGS...`
    /// (stderr to `DATA.log`) and waits for its listening line.
    pub fn start(data_dir: &Path, args: &[&str]) -> Orientd {
        std::fs::create_dir_all(data_dir.parent().unwrap_or(Path::new(".")))
            .expect("data dir parent");
        let log = std::fs::File::create(data_dir.with_extension("log")).expect("log file");
        let mut child = Command::new(env!("CARGO_BIN_EXE_orientd"))
            .args(["--listen", "127.0.0.1:0", "--log", "warn", "--data-dir"])
            .arg(data_dir)
            .args(args)
            .stdout(Stdio::piped())
            .stderr(log)
            .spawn()
            .expect("spawn orientd");
        let mut line = String::new();
        BufReader::new(child.stdout.take().expect("stdout"))
            .read_line(&mut line)
            .expect("read the listening line");
        let addr = line
            .strip_prefix("listening on http://")
            .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
            .trim()
            .to_string();
        assert!(
            addr.starts_with("127.0.0.1:") && !addr.ends_with(":0"),
            "{addr}"
        );
        Orientd { child, addr }
    }

    /// `http://IP:PORT`.
    pub fn base(&self) -> String {
        format!("http://{}", self.addr)
    }

    /// SIGTERM, then waits (at most 30 s) for the exit status.
    pub fn sigterm(&mut self) -> ExitStatus {
        let ok = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status()
            .expect("kill -TERM");
        assert!(ok.success());
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            if let Some(s) = self.child.try_wait().expect("wait") {
                return s;
            }
            assert!(
                Instant::now() < deadline,
                "orientd did not exit after SIGTERM"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// SIGTERM, and SIGKILL only if it has not exited after 10 s; never
    /// panics (for `Drop` impls that want a graceful stop, e.g. to let the
    /// daemon close its shared-memory services).
    pub fn terminate(&mut self) {
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        let deadline = Instant::now() + Duration::from_secs(10);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// SIGKILL (no chance to flush), then reaps the process.
    pub fn kill9(&mut self) {
        self.child.kill().expect("SIGKILL");
        self.child.wait().expect("wait");
    }
}

impl Drop for Orientd {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
