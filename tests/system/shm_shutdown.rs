//! SIGTERM with many per-stream shared-memory services open (issue #14, item
//! 10): with 1,000 streams each holding its own attitude service, the daemon
//! exits 0 within 2 s of the signal (the contract's graceful shutdown, which a
//! service manager bounds: systemd's stop timeout, Kubernetes' grace period),
//! and it really closed every service on the way (none is left under its
//! iceoryx2 root, so the speed is not bought by leaking them).

use crate::support::Orientd;
use iceoryx2::prelude::*;
use orient_testkit::shm::ShmWorld;
use std::time::{Duration, Instant};

const STREAMS: usize = 1000;

/// The SIGTERM-to-exit bound of issue #14 (it was 9.4 s with 1,666 services).
const EXIT_WITHIN: Duration = Duration::from_secs(2);

/// A metric's value in a Prometheus text page.
fn metric(page: &str, name: &str) -> Option<f64> {
    page.lines()
        .find_map(|l| l.strip_prefix(name)?.strip_prefix(' ')?.parse().ok())
}

/// The services under `env`'s iceoryx2 root whose names start with its prefix.
fn services_left(env: &ShmWorld) -> Vec<String> {
    let mut names = Vec::new();
    ipc::Service::list(&env.iox_config(), |s| {
        let name = s.static_details.name().to_string();
        if name.starts_with(&env.prefix) {
            names.push(name);
        }
        CallbackProgression::Continue
    })
    .expect("list the iceoryx2 services");
    names
}

#[test]
fn sigterm_exits_within_2_s_with_1000_stream_services_open() {
    let env = ShmWorld::new("shutdown");
    let mut args = vec!["--durability".to_string(), "none".into()];
    args.extend(env.args());
    args.extend(["--shm-max-stream-services".into(), STREAMS.to_string()]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let mut d = Orientd::start(&env.data_dir(), &args);
    let http = reqwest::blocking::Client::new();
    let base = d.base();
    for i in 0..STREAMS {
        let r = http
            .put(format!("{base}/v1/streams/s{i}"))
            .json(&serde_json::json!({}))
            .send()
            .expect("PUT");
        assert_eq!(r.status(), 201, "PUT s{i}");
    }
    // A stream's service is asked for at its first update (a create is
    // none): one sample each, in one request.
    let batches: Vec<serde_json::Value> = (0..STREAMS)
        .map(|i| {
            serde_json::json!({"stream": format!("s{i}"),
                "samples": [{"t_ns": 1_000_000, "gyro": [0.1, 0.0, 0.0]}]})
        })
        .collect();
    let r = http
        .post(format!("{base}/v1/samples"))
        .json(&serde_json::json!({ "batches": batches }))
        .send()
        .expect("POST /v1/samples");
    assert_eq!(r.status(), 200, "{}", r.text().unwrap_or_default());
    let started = Instant::now();
    loop {
        let page = http
            .get(format!("{base}/metrics"))
            .send()
            .and_then(|r| r.text())
            .expect("/metrics");
        let limit = metric(&page, "orientd_shm_stream_services_limit").unwrap_or(0.0);
        assert!(
            limit >= STREAMS as f64,
            "the open-file limit allows only {limit} per-stream services (raise ulimit -n)"
        );
        if metric(&page, "orientd_shm_stream_services") == Some(STREAMS as f64) {
            break;
        }
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "the {STREAMS} services did not open:\n{page}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(
        services_left(&env).len() > 2 * STREAMS,
        "the services exist"
    );
    let signalled = Instant::now();
    let status = d.sigterm();
    let took = signalled.elapsed();
    eprintln!("SIGTERM to exit with {STREAMS} per-stream services open: {took:?}");
    assert!(status.success(), "orientd exited with {status}");
    assert!(
        took < EXIT_WITHIN,
        "SIGTERM to exit took {took:?} with {STREAMS} stream services (bound {EXIT_WITHIN:?})"
    );
    let left = services_left(&env);
    assert!(left.is_empty(), "services left behind: {left:?}");
}
