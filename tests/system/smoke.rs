//! The newcomer's path: the daemon starts on its defaults (with a private data
//! dir and port), answers `/healthz`, and a stream created over HTTP reports
//! the attitude its samples give.

use crate::support::Orientd;

#[test]
fn a_stream_created_over_http_reports_its_attitude() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut d = Orientd::start(&dir.path().join("data"), &["--no-shm"]);
    let http = reqwest::blocking::Client::new();
    let base = d.base();
    assert!(
        http.get(format!("{base}/healthz"))
            .send()
            .expect("healthz")
            .status()
            .is_success()
    );
    let put = http
        .put(format!("{base}/v1/streams/smoke"))
        .json(&serde_json::json!({"integrator": "exp"}))
        .send()
        .expect("PUT");
    assert_eq!(put.status().as_u16(), 201);
    // 1 rad/s about z for 1 s: exactly 1 rad of yaw.
    let post = http
        .post(format!("{base}/v1/streams/smoke/samples"))
        .json(&serde_json::json!({"samples": [
            {"t_ns": 0, "gyro": [0.0, 0.0, 1.0]},
            {"t_ns": 1_000_000_000u64, "gyro": [0.0, 0.0, 1.0]}]}))
        .send()
        .expect("POST");
    assert_eq!(post.status().as_u16(), 200);
    let att: serde_json::Value = http
        .get(format!("{base}/v1/streams/smoke/attitude"))
        .send()
        .expect("GET")
        .json()
        .expect("json");
    let yaw = att["euler"]["yaw"].as_f64().expect("yaw");
    assert!((yaw - 1.0).abs() < 1e-12, "yaw {yaw}");
    assert!(d.sigterm().success());
}
