//! Configuration: the shipped example files parse and validate, flags beat
//! the file, and an open API on a non-loopback address is refused.

use clap::Parser;
use orientd::config::{Durability, RawConfig, Shm};
use std::path::PathBuf;

fn deploy(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../deploy")
        .join(name)
}

fn parse(args: &[&str]) -> anyhow::Result<orientd::Config> {
    let mut v = vec!["orientd"];
    v.extend_from_slice(args);
    RawConfig::try_parse_from(v)?.validate()
}

#[test]
fn defaults_are_the_contracts() {
    let c = parse(&[]).unwrap();
    assert_eq!(c.listen.to_string(), "127.0.0.1:8080");
    assert_eq!(c.data_dir, PathBuf::from("./data"));
    assert_eq!(c.durability, Durability::Snapshot);
    assert_eq!(c.snapshot_interval.as_millis(), 100);
    assert!(c.auth.is_none());
    assert_eq!(c.shm, Shm::Enabled);
    assert_eq!(c.max_body_bytes, 8 * 1024 * 1024);
}

#[test]
fn example_config_parses_and_flags_win() {
    let file = deploy("orientd.toml");
    let c = parse(&["--config", file.to_str().unwrap()]).unwrap();
    assert_eq!(c.listen.to_string(), "127.0.0.1:8080");
    assert_eq!(c.durability, Durability::Snapshot);
    let c = parse(&[
        "--config",
        file.to_str().unwrap(),
        "--durability",
        "sync",
        "--listen",
        "127.0.0.1:0",
    ])
    .unwrap();
    assert_eq!(c.durability, Durability::Sync);
    assert_eq!(c.listen.port(), 0);
}

#[test]
fn example_auth_file_parses() {
    let file = deploy("auth.example.toml");
    let c = parse(&[
        "--auth-file",
        file.to_str().unwrap(),
        "--listen",
        "0.0.0.0:0",
    ])
    .unwrap();
    assert!(
        c.auth.is_some(),
        "auth on, so a non-loopback address is fine"
    );
}

#[test]
fn open_api_on_non_loopback_is_refused() {
    let err = parse(&["--listen", "0.0.0.0:8080"]).unwrap_err();
    assert!(err.to_string().contains("--auth-file"), "{err}");
    assert!(parse(&["--listen", "0.0.0.0:8080", "--insecure"]).is_ok());
    assert!(
        parse(&["--listen", "[::1]:0"]).is_ok(),
        "IPv6 loopback is loopback"
    );
}

#[test]
fn bad_values_are_refused() {
    for args in [
        &["--snapshot-interval-ms", "0"][..],
        &["--durability", "sometimes"],
        &["--listen", "nowhere"],
        &["--max-body-bytes", "10"],
        &["--shm-prefix", "a/b"],
        &["--shm-iox-root", "relative/dir"],
        &["--shm-iox-prefix", "a/b"],
        &["--shm-iox-prefix", ""],
        &["--shm-max-stream-services", "2000000"],
        &["--config", "/nonexistent/orientd.toml"],
    ] {
        assert!(parse(args).is_err(), "{args:?}");
    }
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "listen = \"127.0.0.1:1\"\nunknown_key = 3\n").unwrap();
    let err = parse(&["--config", bad.to_str().unwrap()]).unwrap_err();
    assert!(format!("{err:#}").contains("unknown"), "{err:#}");
}

#[test]
fn shared_memory_settings_reach_the_config() {
    let c = parse(&[]).unwrap();
    assert_eq!(
        (c.shm_iox_root.as_deref(), c.shm_iox_prefix.as_deref()),
        (None, None)
    );
    assert_eq!(c.shm_max_stream_services, 4096);
    let c = parse(&[
        "--shm-iox-root",
        "/run/orientd/iox",
        "--shm-iox-prefix",
        "od_",
        "--shm-max-stream-services",
        "0",
    ])
    .unwrap();
    assert_eq!(c.shm_iox_root, Some(PathBuf::from("/run/orientd/iox")));
    assert_eq!(c.shm_iox_prefix.as_deref(), Some("od_"));
    assert_eq!(c.shm_max_stream_services, 0);
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("o.toml");
    std::fs::write(
        &f,
        "shm_iox_prefix = \"t_\"\nshm_max_stream_services = 10\n",
    )
    .unwrap();
    let c = parse(&["--config", f.to_str().unwrap()]).unwrap();
    assert_eq!(c.shm_iox_prefix.as_deref(), Some("t_"));
    assert_eq!(c.shm_max_stream_services, 10);
}

#[test]
fn foxglove_and_recording_are_off_by_default_and_validated() {
    let c = parse(&[]).unwrap();
    assert!(c.foxglove.is_none() && c.record.is_none());
    let c = parse(&["--foxglove", "127.0.0.1:8765", "--record", "/tmp/r"]).unwrap();
    let f = c.foxglove.expect("foxglove");
    assert_eq!(f.addr.to_string(), "127.0.0.1:8765");
    assert_eq!(f.period.as_millis(), 20, "50 Hz by default");
    let r = c.record.expect("record");
    assert_eq!(r.max_file_bytes, 256 << 20);
    assert_eq!(r.attitude_period.as_millis(), 20);
    // No authentication in the Foxglove protocol: loopback only, unless
    // --insecure, even with an auth file.
    let auth = deploy("auth.example.toml");
    let err = parse(&[
        "--foxglove",
        "0.0.0.0:8765",
        "--auth-file",
        auth.to_str().unwrap(),
    ])
    .unwrap_err();
    assert!(err.to_string().contains("--insecure"), "{err}");
    assert!(parse(&["--foxglove", "0.0.0.0:8765", "--insecure"]).is_ok());
    for bad in [
        &["--foxglove-max-hz", "0"][..],
        &["--foxglove-max-hz", "2000"],
        &["--record-max-mb", "0"],
    ] {
        assert!(parse(bad).is_err(), "{bad:?}");
    }
    let c = parse(&["--foxglove-max-hz", "10", "--record-max-mb", "3"]).unwrap();
    assert!(c.foxglove.is_none());
    assert_eq!(c.record.map(|r| r.max_file_bytes), None);
}

#[test]
fn foxglove_and_recording_are_read_from_the_toml_file() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("o.toml");
    std::fs::write(
        &file,
        "foxglove = \"127.0.0.1:9000\"\nfoxglove_max_hz = 10.0\nrecord = \"/tmp/rec\"\nrecord_max_mb = 3\n",
    )
    .unwrap();
    let c = parse(&["--config", file.to_str().unwrap()]).unwrap();
    assert_eq!(c.foxglove.as_ref().unwrap().addr.port(), 9000);
    assert_eq!(c.foxglove.unwrap().period.as_millis(), 100);
    let r = c.record.unwrap();
    assert_eq!(r.dir, PathBuf::from("/tmp/rec"));
    assert_eq!(r.max_file_bytes, 3 << 20);
}

#[test]
fn the_history_budget_defaults_to_a_quarter_of_the_memory_and_is_validated() {
    // The default: a quarter of MemTotal (or of the cgroup's limit, if lower).
    let meminfo = std::fs::read_to_string("/proc/meminfo").unwrap();
    let kib: usize = meminfo
        .lines()
        .find_map(|l| l.strip_prefix("MemTotal:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap();
    let mut limit = kib * 1024;
    if let Some(c) = std::fs::read_to_string("/sys/fs/cgroup/memory.max")
        .ok()
        .and_then(|t| t.trim().parse::<usize>().ok())
    {
        limit = limit.min(c);
    }
    assert_eq!(parse(&[]).unwrap().max_history_bytes, limit / 4);
    let c = parse(&["--max-history-mb", "3"]).unwrap();
    assert_eq!(c.max_history_bytes, 3 << 20);
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("o.toml");
    std::fs::write(&file, "max_history_mb = 5\n").unwrap();
    let c = parse(&["--config", file.to_str().unwrap()]).unwrap();
    assert_eq!(c.max_history_bytes, 5 << 20);
    let c = parse(&["--config", file.to_str().unwrap(), "--max-history-mb", "7"]).unwrap();
    assert_eq!(c.max_history_bytes, 7 << 20, "the flag wins");
    for bad in ["0", "16777217", "-1", "1.5"] {
        assert!(parse(&["--max-history-mb", bad]).is_err(), "{bad}");
    }
}
