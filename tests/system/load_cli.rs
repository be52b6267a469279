//! The `orient-load` binary without a daemon: exit codes and messages for an
//! unreachable daemon and bad arguments, and `--help` documenting every flag.

use crate::support;
use std::process::Command;

fn orient_load(args: &[&str]) -> std::process::Output {
    Command::new(support::bin("orient-load"))
        .args(args)
        .output()
        .expect("run orient-load")
}

#[test]
fn an_unreachable_daemon_exits_3_with_a_clear_message() {
    // A port that was free a moment ago: nothing listens there now.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let url = format!("http://127.0.0.1:{port}");
    let out = orient_load(&["--url", &url, "--duration-s", "1", "--progress", "never"]);
    assert_eq!(out.status.code(), Some(3), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("cannot reach the daemon") && err.contains(&url),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_arguments_exit_2_naming_the_flag() {
    for (args, needle) in [
        (&["--streams", "0"][..], "--streams"),
        (&["--pace", "warp"], "--pace"),
        (
            &["--motion", "replay", "--replay", "/nonexistent.csv"],
            "--replay",
        ),
    ] {
        let out = orient_load(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {out:?}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(needle),
            "{args:?}"
        );
    }
}

#[test]
fn help_documents_every_flag_and_the_exit_codes() {
    let out = orient_load(&["--help"]);
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for flag in [
        "--url",
        "--token",
        "--transport",
        "--encoding",
        "--shm-prefix",
        "--iox-root",
        "--iox-prefix",
        "--streams",
        "--rate-hz",
        "--batch",
        "--motion",
        "--omega",
        "--alpha",
        "--beta-deg",
        "--jitter",
        "--replay",
        "--pace",
        "--duration-s",
        "--samples",
        "--connections",
        "--freshness-streams",
        "--poll-interval-ms",
        "--stream-prefix",
        "--integrator",
        "--daemon-integrator",
        "--max-gap-s",
        "--tolerance-rad",
        "--inject-invalid-every",
        "--inject-wrong-truth",
        "--seed",
        "--timeout-s",
        "--json",
        "--plot",
        "--progress",
        "--keep-streams",
        "--threads",
    ] {
        assert!(help.contains(flag), "--help lacks {flag}");
    }
    assert!(help.contains("Exit codes"), "{help}");
    // The README documents the same flags.
    let readme =
        std::fs::read_to_string(support::root().join("crates/orient-load/README.md")).unwrap();
    for line in help.lines().map(str::trim).filter(|l| l.starts_with("--")) {
        let flag = line.split([' ', ',', '<']).next().unwrap();
        if flag != "--help" && flag != "--version" {
            assert!(readme.contains(&format!("`{flag}")), "README lacks {flag}");
        }
    }
}
