//! End-to-end tests of the load harness (orient-load, called as a library) against
//! the real `orientd` binary: short runs whose JSON report must be consistent and
//! whose correctness check must pass, and deliberately wrong expectations (a
//! skewed truth, an integrator mismatch) and refused access that must fail.
//! Each test starts its own daemon (`--durability none`, its own data dir,
//! 127.0.0.1:0; `--no-shm`, or for the shared-memory runs an iceoryx2 world
//! of the test's own) and stops it with SIGTERM. No test asserts a speed.

use crate::support::{self, shared_data};

use clap::Parser;
use orient_load::{Args, LoadError, Report};
use orient_testkit::shm::ShmWorld;
use serde_json::Value;

struct Daemon {
    /// Dropped (killed) after `Drop::drop` has stopped it gracefully.
    proc: support::Orientd,
    url: String,
    /// The test's own iceoryx2 world when shared memory is on.
    shm: Option<ShmWorld>,
    _dir: tempfile::TempDir,
}

impl Daemon {
    fn start(extra: &[&str]) -> Daemon {
        Self::start_with(None, extra)
    }

    /// A daemon with shared memory on, in an iceoryx2 world of the test's
    /// own (root, file prefix and service prefix), which the harness is
    /// given too: no other test or process meets it, and nothing of it is
    /// left in `/dev/shm`.
    fn start_shm(tag: &str, extra: &[&str]) -> Daemon {
        Self::start_with(Some(ShmWorld::new(&format!("load-{tag}"))), extra)
    }

    fn start_with(shm: Option<ShmWorld>, extra: &[&str]) -> Daemon {
        let dir = tempfile::tempdir().expect("tempdir");
        let world_args = shm.as_ref().map(ShmWorld::args).unwrap_or_default();
        let mut args: Vec<&str> = match &shm {
            None => vec!["--no-shm"],
            Some(_) => world_args.iter().map(String::as_str).collect(),
        };
        args.extend(["--durability", "none"]);
        args.extend_from_slice(extra);
        let proc = support::Orientd::start(&dir.path().join("data"), &args);
        Daemon {
            url: proc.base(),
            proc,
            shm,
            _dir: dir,
        }
    }
}

impl Drop for Daemon {
    /// SIGTERM (graceful: the daemon closes its shared-memory services), and
    /// SIGKILL only if it has not exited after 10 s.
    fn drop(&mut self) {
        self.proc.terminate();
    }
}

/// Runs the harness with command-line style arguments (so the CLI parsing is
/// exercised too) and returns the report, plus the `--json` file re-read.
async fn harness(d: &Daemon, args: &[&str]) -> (Result<Report, LoadError>, Option<Value>) {
    let dir = tempfile::tempdir().expect("tempdir");
    let json = dir.path().join("report.json");
    let mut v: Vec<String> = [
        "orient-load",
        "--url",
        &d.url,
        "--progress",
        "never",
        "--json",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    v.push(json.display().to_string());
    if let Some(w) = &d.shm {
        v.extend([
            "--transport".into(),
            "shm".into(),
            "--shm-prefix".into(),
            w.prefix.clone(),
            "--iox-root".into(),
            format!("{}/", w.root.display()),
            "--iox-prefix".into(),
            w.iox_prefix.clone(),
        ]);
    }
    v.extend(args.iter().map(|s| s.to_string()));
    let config = Args::try_parse_from(&v)
        .expect("args")
        .validate()
        .expect("valid args");
    let r = orient_load::run(config).await;
    let file = std::fs::read_to_string(&json)
        .ok()
        .map(|t| serde_json::from_str(&t).expect("report JSON"));
    (r, file)
}

/// The figures of a report must add up, in the struct and in the JSON file.
fn check_consistent(r: &Report, j: &Value) {
    let s = &r.samples;
    assert_eq!(s.accepted, s.sent - s.rejected, "{}", r.table());
    assert_eq!(j["samples"]["sent"], s.sent);
    assert_eq!(j["samples"]["accepted"], s.accepted);
    assert_eq!(j["samples"]["rejected"], s.rejected);
    assert_eq!(
        j["samples"]["accepted"].as_u64().unwrap(),
        j["samples"]["sent"].as_u64().unwrap() - j["samples"]["rejected"].as_u64().unwrap()
    );
    let by_reason: u64 = r.rejected_by_reason.values().sum();
    assert_eq!(by_reason, s.rejected, "{:?}", r.rejected_by_reason);
    assert_eq!(r.requests.ok + r.requests.failed, r.requests.sent);
    assert_eq!(r.latency_us.count, r.requests.sent);
    assert!(r.latency_us.p50 <= r.latency_us.p99 && r.latency_us.p99 <= r.latency_us.max);
    // The daemon's own counters agree with the harness (a private daemon).
    let d = r.daemon.as_ref().expect("/metrics scraped");
    assert_eq!(d.samples_accepted, s.accepted as f64);
    assert_eq!(
        d.samples_rejected_by_reason.values().sum::<f64>(),
        s.rejected as f64
    );
    // Every stream: daemon samples == acknowledged.
    for c in &r.correctness.streams {
        assert_eq!(c.daemon_samples, c.accepted, "{}", c.stream);
    }
    assert_eq!(j["correctness"]["passed"], r.passed());
    assert!(j["latency_us"]["p999"].is_u64() && j["freshness_us"]["p50"].is_u64());
    assert!(j["cpu"]["harness_cores"].is_f64());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn coning_fleet_over_json_passes_with_consistent_figures() {
    let d = Daemon::start(&[]);
    let (r, j) = harness(
        &d,
        &[
            "--streams",
            "8",
            "--rate-hz",
            "100",
            "--batch",
            "10",
            "--duration-s",
            "1.5",
            "--connections",
            "3",
        ],
    )
    .await;
    let r = r.expect("run");
    let j = j.expect("json written");
    check_consistent(&r, &j);
    assert!(r.passed(), "{}", r.table());
    assert!(r.samples.accepted > 0 && r.samples.rejected == 0);
    assert_eq!(r.correctness.streams_checked, 8);
    let e = r
        .correctness
        .max_truth_error_rad
        .expect("closed-form error");
    assert!(e <= r.correctness.max_truth_error_tolerance_rad.unwrap());
    assert!(r.freshness_us.count > 0, "{}", r.table());
    assert_eq!(orient_load::exit_code(&r), 0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn protobuf_as_fast_as_possible_with_invalid_batches_rejected_whole() {
    let d = Daemon::start(&[]);
    let (r, j) = harness(
        &d,
        &[
            "--encoding",
            "protobuf",
            "--pace",
            "max",
            "--streams",
            "6",
            "--samples",
            "400",
            "--batch",
            "7",
            "--motion",
            "ramp",
            "--integrator",
            "exp",
            "--jitter",
            "0.2",
            "--inject-invalid-every",
            "4",
        ],
    )
    .await;
    let r = r.expect("run");
    check_consistent(&r, &j.expect("json"));
    assert!(r.passed(), "{}", r.table());
    // Sample-count mode: exactly 400 valid samples per stream got in.
    assert_eq!(r.samples.accepted, 6 * 400);
    assert!(r.samples.rejected > 0);
    assert_eq!(r.samples.rejected, r.samples.rejected_expected);
    assert!(
        r.rejected_by_reason.contains_key("409 out_of_order"),
        "{:?}",
        r.rejected_by_reason
    );
    assert!(
        r.rejected_by_reason.contains_key("422 unprocessable"),
        "{:?}",
        r.rejected_by_reason
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn constant_rate_with_euler_passes() {
    let d = Daemon::start(&[]);
    let (r, j) = harness(
        &d,
        &[
            "--motion",
            "constant",
            "--omega",
            "3",
            "--integrator",
            "euler",
            "--streams",
            "3",
            "--rate-hz",
            "200",
            "--duration-s",
            "1",
        ],
    )
    .await;
    let r = r.expect("run");
    check_consistent(&r, &j.expect("json"));
    assert!(r.passed(), "{}", r.table());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn replayed_broad_recording_matches_the_reference_integration() {
    let Some(csv) = shared_data("broad/07_undisturbed_fast_rotation_B.csv") else {
        return;
    };
    let d = Daemon::start(&[]);
    let csv = csv.display().to_string();
    let (r, j) = harness(
        &d,
        &[
            "--motion",
            "replay",
            "--replay",
            &csv,
            "--streams",
            "4",
            "--pace",
            "max",
            "--samples",
            "3000",
            "--batch",
            "50",
        ],
    )
    .await;
    let r = r.expect("run");
    check_consistent(&r, &j.expect("json"));
    assert!(r.passed(), "{}", r.table());
    assert_eq!(
        r.correctness.max_truth_error_rad, None,
        "a replay has no closed form"
    );
    assert!(r.correctness.max_reference_error_rad <= 1e-9);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn replayed_xio_recording_in_degrees_passes() {
    let Some(csv) = shared_data("xio/sensor_data.csv") else {
        return;
    };
    let d = Daemon::start(&[]);
    let csv = csv.display().to_string();
    let (r, _) = harness(
        &d,
        &[
            "--motion",
            "replay",
            "--replay",
            &csv,
            "--streams",
            "2",
            "--pace",
            "max",
            "--samples",
            "2000",
            "--encoding",
            "protobuf",
        ],
    )
    .await;
    let r = r.expect("run");
    assert!(r.passed(), "{}", r.table());
    assert_eq!(r.samples.accepted, 4000);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_wrong_truth_fails_the_run() {
    let d = Daemon::start(&[]);
    let (r, j) = harness(
        &d,
        &[
            "--streams",
            "3",
            "--duration-s",
            "0.5",
            "--inject-wrong-truth",
        ],
    )
    .await;
    let r = r.expect("run");
    let j = j.expect("json");
    check_consistent(&r, &j);
    assert!(!r.passed());
    assert_eq!(orient_load::exit_code(&r), 1);
    assert_eq!(j["correctness"]["passed"], false);
    assert_eq!(r.correctness.streams_failed, 3);
    let e = r.correctness.max_truth_error_rad.unwrap();
    assert!((e - orient_load::WRONG_TRUTH_RAD).abs() < 1e-3, "{e}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_daemon_integrator_other_than_assumed_fails_the_run() {
    let d = Daemon::start(&[]);
    // The daemon integrates with exp, the harness assumes coning: on the coning
    // motion both the closed-form and the reference comparison must catch it.
    let (r, _) = harness(
        &d,
        &[
            "--streams",
            "3",
            "--samples",
            "150",
            "--pace",
            "max",
            "--integrator",
            "coning",
            "--daemon-integrator",
            "exp",
        ],
    )
    .await;
    let r = r.expect("run");
    assert!(!r.passed(), "{}", r.table());
    assert_eq!(r.correctness.streams_failed, 3);
    for s in r
        .correctness
        .streams
        .iter()
        .filter(|s| !s.failures.is_empty())
    {
        assert!(
            s.failures.iter().any(|f| f.contains("closed-form")),
            "{:?}",
            s.failures
        );
        assert!(
            s.failures.iter().any(|f| f.contains("integration")),
            "{:?}",
            s.failures
        );
    }
}

const READ_ADMIN: &str = "read-and-admin-token-0123456789";
const ALL: &str = "all-scopes-token-0123456789abcdef";

fn auth_daemon() -> Daemon {
    let dir = tempfile::tempdir().unwrap();
    let auth = dir.path().join("auth.toml");
    std::fs::write(
        &auth,
        format!(
            "[[token]]\nname = \"ra\"\ntoken = \"{READ_ADMIN}\"\nscopes = [\"read\", \"admin\"]\n\n\
             [[token]]\nname = \"all\"\ntoken = \"{ALL}\"\nscopes = [\"read\", \"write\", \"admin\"]\n"
        ),
    )
    .unwrap();
    let d = Daemon::start(&["--auth-file", auth.to_str().unwrap()]);
    // The auth file only needs to exist at start-up.
    std::mem::forget(dir);
    d
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn auth_failures_are_clear_errors_and_a_good_token_works() {
    let d = auth_daemon();
    let base = ["--streams", "2", "--duration-s", "0.3"];
    match harness(&d, &base).await.0 {
        Err(e @ LoadError::Auth { status: 401, .. }) => {
            assert_eq!(e.exit_code(), 4);
            assert!(e.to_string().contains("--token"), "{e}");
        }
        other => panic!("no token: {other:?}"),
    }
    let mut args = base.to_vec();
    args.extend(["--token", READ_ADMIN]);
    match harness(&d, &args).await.0 {
        Err(e @ LoadError::Auth { status: 403, .. }) => {
            assert!(e.to_string().contains("write"), "{e}")
        }
        other => panic!("token without write: {other:?}"),
    }
    let mut args = base.to_vec();
    args.extend(["--token", ALL]);
    let r = harness(&d, &args).await.0.expect("run with a good token");
    assert!(r.passed(), "{}", r.table());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stream_the_daemon_refuses_is_a_create_error() {
    let d = Daemon::start(&[]);
    match harness(
        &d,
        &[
            "--stream-prefix",
            "bad id!",
            "--streams",
            "1",
            "--duration-s",
            "0.2",
        ],
    )
    .await
    .0
    {
        Err(e @ LoadError::CreateStream { status: 400, .. }) => assert_eq!(e.exit_code(), 5),
        other => panic!("{other:?}"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn coning_fleet_over_shared_memory_passes_with_consistent_figures() {
    let d = Daemon::start_shm("coning", &[]);
    let (r, j) = harness(
        &d,
        &[
            "--streams",
            "5",
            "--rate-hz",
            "100",
            "--batch",
            "10",
            "--duration-s",
            "1.5",
            "--pace",
            "2000",
            "--connections",
            "3",
            "--freshness-streams",
            "2",
        ],
    )
    .await;
    let r = r.expect("run");
    let j = j.expect("json");
    check_consistent(&r, &j);
    assert!(r.passed(), "{}", r.table());
    assert_eq!(j["config"]["transport"], "shm");
    assert!(
        r.samples.accepted > 0 && r.samples.rejected == 0,
        "{}",
        r.table()
    );
    // Freshness came from shm attitude subscribers, not HTTP polls.
    assert!(r.freshness_us.count > 0, "{}", r.table());
    assert_eq!(r.reader_errors, 0);
    // No sample went over HTTP.
    let d = r.daemon.as_ref().expect("/metrics");
    assert!(
        !d.deltas
            .keys()
            .any(|k| k.starts_with("orientd_samples_accepted_total") && k.contains("\"http\"")),
        "{:?}",
        d.deltas
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shared_memory_with_invalid_batches_counts_rejections() {
    let d = Daemon::start_shm("invalid", &[]);
    let (r, j) = harness(
        &d,
        &[
            "--pace",
            "max",
            "--streams",
            "4",
            "--samples",
            "300",
            "--batch",
            "7",
            "--motion",
            "ramp",
            "--integrator",
            "exp",
            "--inject-invalid-every",
            "3",
            "--freshness-streams",
            "1",
        ],
    )
    .await;
    let r = r.expect("run");
    check_consistent(&r, &j.expect("json"));
    assert!(r.passed(), "{}", r.table());
    assert_eq!(r.samples.accepted, 4 * 300);
    assert!(r.samples.rejected > 0);
    assert_eq!(r.samples.rejected, r.samples.rejected_expected);
    for reason in ["409 out_of_order", "422 unprocessable"] {
        assert!(
            r.rejected_by_reason.contains_key(reason),
            "{reason}: {:?}",
            r.rejected_by_reason
        );
    }
    // The daemon counted the same rejections on its shm transport.
    let m = r.daemon.as_ref().expect("/metrics");
    assert_eq!(
        m.samples_rejected_by_reason.values().sum::<f64>(),
        r.samples.rejected as f64
    );
}
