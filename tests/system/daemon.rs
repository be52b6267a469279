//! End-to-end tests of the real `orientd` binary: the `listening on` line,
//! graceful shutdown (SIGTERM) flushing everything, `kill -9` recovery in
//! `snapshot` and `sync` modes, and refusing an open non-loopback listener.
//! Each test has its own data dir and binds 127.0.0.1 port 0.

use serde_json::{Value, json};
use std::path::Path;
use std::process::{Command, ExitStatus};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::support;

use support::Orientd;

/// The real binary plus an HTTP client.
struct Daemon {
    proc: Orientd,
    base: String,
    http: reqwest::blocking::Client,
}

impl Daemon {
    fn start(data_dir: &Path, extra: &[&str]) -> Daemon {
        let mut args = vec!["--no-shm"];
        args.extend_from_slice(extra);
        let proc = Orientd::start(data_dir, &args);
        Daemon {
            base: proc.base(),
            proc,
            http: reqwest::blocking::Client::builder()
                .timeout(Duration::from_secs(30))
                .build()
                .expect("client"),
        }
    }

    fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    fn put(&self, id: &str, body: Value) -> Value {
        let r = self
            .http
            .put(self.url(&format!("/v1/streams/{id}")))
            .json(&body)
            .send()
            .expect("put");
        assert!(r.status().is_success(), "{}", r.status());
        r.json().expect("json")
    }

    fn post(
        &self,
        id: &str,
        samples: &[(u64, [f64; 3])],
    ) -> reqwest::Result<reqwest::blocking::Response> {
        let body = json!({"samples": samples.iter().map(|(t, g)| json!({"t_ns": t, "gyro": g})).collect::<Vec<_>>()});
        self.http
            .post(self.url(&format!("/v1/streams/{id}/samples")))
            .json(&body)
            .send()
    }

    fn get(&self, path: &str) -> Value {
        let r = self.http.get(self.url(path)).send().expect("get");
        assert!(r.status().is_success(), "{path}: {}", r.status());
        r.json().expect("json")
    }

    fn sigterm(mut self) -> ExitStatus {
        self.proc.sigterm()
    }

    fn kill9(mut self) {
        self.proc.kill9();
    }
}

fn ramp(start: u64, n: usize, dt: u64, w: f64) -> Vec<(u64, [f64; 3])> {
    (0..n)
        .map(|k| {
            let t = start + k as u64 * dt;
            let s = t as f64 * 1e-9;
            (t, [w * (0.7 * s).sin(), 0.3 * w, w * (0.5 * s).cos()])
        })
        .collect()
}

#[test]
fn listening_line_and_health() {
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(&dir.path().join("data"), &["--durability", "none"]);
    assert_eq!(d.http.get(d.url("/healthz")).send().unwrap().status(), 200);
    assert_eq!(d.http.get(d.url("/readyz")).send().unwrap().status(), 200);
    assert!(d.sigterm().success());
}

/// Everything a client can see of a stream, for before/after comparisons.
fn observe(d: &Daemon, id: &str, t_query: u64) -> Value {
    json!({
        "stream": d.get(&format!("/v1/streams/{id}")),
        "attitude": d.get(&format!("/v1/streams/{id}/attitude")),
        "forces": d.get(&format!("/v1/streams/{id}/forces")),
        "past": d.get(&format!("/v1/streams/{id}/attitude?t_ns={t_query}")),
    })
}

#[test]
fn sigterm_flushes_everything() {
    for mode in ["snapshot", "sync"] {
        let dir = tempfile::tempdir().unwrap();
        let data = dir.path().join("data");
        // A long interval: only the shutdown flush can have written (snapshot mode).
        let args = ["--durability", mode, "--snapshot-interval-ms", "600000"];
        let d = Daemon::start(&data, &args);
        d.put("a", json!({"integrator": "exp", "history_s": 5.0}));
        d.put("b", json!({"gyro_frame": "world", "initial_attitude": [0.1, 0.2, 0.3, 0.9],
                          "body": {"mass": 2.0, "point": [0.1, 0.0, 0.2], "point_velocity": [0.0, 1.0, 0.0]}}));
        d.put("c", json!({}));
        for (i, id) in ["a", "b"].iter().enumerate() {
            for b in 0..5u64 {
                let r = d
                    .post(id, &ramp(b * 100_000_000, 50, 2_000_000, 1.0 + i as f64))
                    .unwrap();
                assert_eq!(r.status(), 200, "{mode}");
            }
        }
        let before: Vec<Value> = ["a", "b"]
            .iter()
            .map(|id| observe(&d, id, 123_456_789))
            .collect();
        let c_before = d.get("/v1/streams/c");
        assert!(d.sigterm().success(), "{mode}: clean exit 0");
        let d = Daemon::start(&data, &args);
        let after: Vec<Value> = ["a", "b"]
            .iter()
            .map(|id| observe(&d, id, 123_456_789))
            .collect();
        assert_eq!(
            before, after,
            "{mode}: state, config and history survive a clean restart"
        );
        assert_eq!(c_before, d.get("/v1/streams/c"));
        assert_eq!(d.get("/v1/streams")["streams"].as_array().unwrap().len(), 3);
        // And the restored streams carry on: the next sample integrates.
        assert_eq!(
            d.post("a", &ramp(600_000_000, 2, 2_000_000, 1.0))
                .unwrap()
                .status(),
            200
        );
        assert!(d.sigterm().success());
    }
}

#[test]
fn kill9_in_snapshot_mode_restores_a_state_it_really_had() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let args = ["--durability", "snapshot", "--snapshot-interval-ms", "50"];
    let d = Daemon::start(&data, &args);
    d.put("s", json!({}));
    // (time acknowledged, samples after the batch, attitude after the batch)
    let mut acks: Vec<(Instant, u64, Value)> = Vec::new();
    let mut t = 0u64;
    let deadline = Instant::now() + Duration::from_millis(1500);
    while Instant::now() < deadline {
        let r = d.post("s", &ramp(t, 10, 1_000_000, 2.0)).unwrap();
        assert_eq!(r.status(), 200);
        let v: Value = r.json().unwrap();
        t += 10_000_000;
        acks.push((
            Instant::now(),
            acks.last().map_or(0, |a| a.1) + 10,
            v["attitude"].clone(),
        ));
    }
    let killed_at = Instant::now();
    d.kill9();
    let d = Daemon::start(&data, &args);
    let att = d.get("/v1/streams/s/attitude");
    let samples = att["samples"].as_u64().unwrap();
    let had = acks
        .iter()
        .find(|a| a.1 == samples)
        .unwrap_or_else(|| panic!("restored samples {samples} is not a state the stream had"));
    assert_eq!(
        att["quaternion"], had.2,
        "attitude matches the state at that count"
    );
    // No older than the interval, with generous slack for a loaded machine.
    let fresh_enough = acks
        .iter()
        .rev()
        .find(|a| killed_at - a.0 >= Duration::from_millis(750))
        .map_or(0, |a| a.1);
    assert!(
        samples >= fresh_enough,
        "restored {samples} < {fresh_enough} acknowledged 750 ms before the kill"
    );
    // The restored stream accepts the next batch after its last time.
    let last_t = att["t_ns"].as_u64().unwrap();
    assert_eq!(
        d.post("s", &ramp(last_t + 1_000_000, 3, 1_000_000, 2.0))
            .unwrap()
            .status(),
        200
    );
}

#[test]
fn kill9_in_sync_mode_keeps_every_acknowledged_sample() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let args = ["--durability", "sync"];
    let mut d = Daemon::start(&data, &args);
    const WRITERS: usize = 16;
    for w in 0..WRITERS {
        d.put(&format!("w{w}"), json!({}));
    }
    let stop = Arc::new(AtomicBool::new(false));
    let handles: Vec<_> = (0..WRITERS)
        .map(|w| {
            let (base, http, stop) = (d.base.clone(), d.http.clone(), stop.clone());
            std::thread::spawn(move || {
                let url = format!("{base}/v1/streams/w{w}/samples");
                let (mut acked, mut t) = (0u64, 0u64);
                while !stop.load(Ordering::Relaxed) {
                    let body = json!({"samples": ramp(t, 5, 1_000_000, 1.0).iter()
                        .map(|(t, g)| json!({"t_ns": t, "gyro": g})).collect::<Vec<_>>()});
                    match http.post(&url).json(&body).send() {
                        Ok(r) if r.status() == 200 => acked += 5,
                        _ => break, // the daemon is gone
                    }
                    t += 5_000_000;
                }
                acked
            })
        })
        .collect();
    std::thread::sleep(Duration::from_millis(1500));
    // Kill while the writers are mid-flight.
    d.proc.kill9();
    stop.store(true, Ordering::Relaxed);
    let acked: Vec<u64> = handles.into_iter().map(|h| h.join().unwrap()).collect();
    drop(d);
    let d = Daemon::start(&data, &args);
    let mut total = 0;
    for (w, a) in acked.iter().enumerate() {
        let s = d.get(&format!("/v1/streams/w{w}/attitude"))["samples"]
            .as_u64()
            .unwrap();
        assert!(s >= *a, "w{w}: {s} on disk < {a} acknowledged");
        assert!(
            s <= a + 5,
            "w{w}: at most the one in-flight batch more ({s} vs {a})"
        );
        total += a;
    }
    assert!(total > 0, "the writers made progress before the kill");
}

#[test]
fn refuses_open_api_on_non_loopback() {
    let out = Command::new(support::bin("orientd"))
        .args(["--listen", "0.0.0.0:0", "--durability", "none", "--no-shm"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stdout.is_empty(), "no listening line");
    assert!(String::from_utf8_lossy(&out.stderr).contains("--auth-file"));
}

#[test]
fn stalled_clients_are_dropped_and_do_not_block_others() {
    use std::io::{Read, Write};
    let dir = tempfile::tempdir().unwrap();
    let d = Daemon::start(
        &dir.path().join("data"),
        &["--durability", "none", "--request-timeout-ms", "300"],
    );
    let addr = d.base.trim_start_matches("http://").to_string();
    // Fifty connections that send half a request head and then stall.
    let mut stalled: Vec<std::net::TcpStream> = (0..50)
        .map(|_| {
            let mut s = std::net::TcpStream::connect(&addr).unwrap();
            s.write_all(b"POST /v1/samples HTTP/1.1\r\nHost: x\r\nContent-Type: appl")
                .unwrap();
            s
        })
        .collect();
    // Meanwhile the daemon serves everyone else.
    d.put("live", json!({}));
    assert_eq!(
        d.post("live", &ramp(0, 10, 1_000_000, 1.0))
            .unwrap()
            .status(),
        200
    );
    // And it hangs up on the stalled ones once the header timeout passes.
    for s in &mut stalled {
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        let mut buf = Vec::new();
        let r = s.read_to_end(&mut buf);
        assert!(r.is_ok(), "connection not closed by the daemon: {r:?}");
    }
    // A stalled body (headers complete, body never sent) gets a 408 problem.
    let mut s = std::net::TcpStream::connect(&addr).unwrap();
    s.write_all(b"POST /v1/streams/live/samples HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 100\r\n\r\n{\"sam")
        .unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let mut buf = [0u8; 512];
    let n = s.read(&mut buf).unwrap();
    let head = String::from_utf8_lossy(&buf[..n]);
    assert!(head.starts_with("HTTP/1.1 408"), "{head}");
    assert!(head.contains("application/problem+json"), "{head}");
    assert_eq!(
        d.get("/v1/streams/live/attitude")["samples"],
        10,
        "nothing applied"
    );
}
