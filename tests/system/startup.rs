//! Issue #14 item 9: a start on the defaults (with only a private port, data
//! dir and iceoryx2 root/prefix, so tests stay apart) prints only our own
//! log lines, none of them WARN or ERROR (where the open-file limit lowers
//! the default number of per-stream services, that is an INFO line, not the
//! WARN it was), and exits 0 on SIGTERM. The SIGTERM is sent as
//! soon as the `listening on` line is read: it once came before the signal
//! handlers were in place and killed the daemon (exit by signal, not 0).

use crate::support::bin;
use std::io::{BufRead, BufReader, Read};
use std::process::{Command, Stdio};

#[test]
fn a_start_on_defaults_prints_only_our_info_lines() {
    // Its own iceoryx2 world; dropped at the end, it removes the /dev/shm
    // segment iceoryx2 keeps per file prefix.
    let shm = orient_testkit::shm::ShmWorld::new("startup");
    let mut child = Command::new(bin("orientd"))
        .args(["--listen", "127.0.0.1:0", "--log", "info", "--data-dir"])
        .arg(shm.data_dir())
        .args(shm.args())
        .env_remove("RUST_LOG")
        .env_remove("IOX2_LOG_LEVEL")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn orientd");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    assert!(line.starts_with("listening on http://"), "{line:?}");
    let term = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(term.success());
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let status = child.wait().unwrap();
    assert!(status.success(), "exit {status}: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert!(!lines.is_empty(), "no log at all");
    for l in &lines {
        // tracing-subscriber's format: `2026-…Z  INFO target: message`.
        let mut words = l.split_whitespace();
        let ts = words.next().unwrap_or("");
        let level = words.next().unwrap_or("");
        assert!(
            ts.len() >= 20 && ts.ends_with('Z') && ts.as_bytes()[4] == b'-',
            "not our log format: {l:?}\n{err}"
        );
        assert_eq!(level, "INFO", "{l:?}\n{err}");
    }
    assert!(lines.iter().any(|l| l.contains("orientd serving")), "{err}");
}
