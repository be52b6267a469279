//! Cross-language shared memory against the real binary, with the official
//! iceoryx2 Python binding (PyPI `iceoryx2==0.10.0`, matching the daemon's
//! crate) and the example clients in `clients/python/`:
//! - v1: `publish.py` sends a stream's gyro batches (some invalid) on
//!   `{prefix}/v1/gyro`; `subscribe.py` follows its attitudes on its own
//!   service and on the all-streams one. Results, counters and the last
//!   attitude must equal what HTTP answers for the stream and for a second
//!   stream fed the accepted batches over HTTP, bit for bit.
//! - v1.1: the same for a `marg` stream fed samples with `acc`/`mag` on
//!   `{prefix}/v1/samples`, followed on `{prefix}/v1/estimates`: the
//!   attitude and every estimate field equal the HTTP attitude document of a
//!   `marg` stream fed the same samples over HTTP.
//!
//! The venv is made by `pyenv::iceoryx2`; when pip cannot make it these
//! tests fail (never a skip counted as a pass).

use crate::pyenv;
use crate::support::Orientd;
use orient_testkit::shm::ShmWorld;
use orient_wire::json::{SampleJson, SamplesRequest};
use serde_json::{Value, json};
use std::io::{BufRead, BufReader, Lines};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

/// Bounds how long a broken test hangs (never asserted as speed).
const TIMEOUT: Duration = Duration::from_secs(30);

/// A body whose fictitious forces are all non-zero.
fn body() -> Value {
    json!({"mass": 2.5, "point": [0.3, -0.2, 0.1], "point_velocity": [0.0, 0.4, -0.1]})
}

/// One sample (with `acc`/`mag` where it has them), as HTTP takes it.
type S = SampleJson;

/// `n` samples every `dt_ms` from `t0_ms`, with a rate that ramps (so the
/// angular acceleration and all forces are non-zero).
fn ramp(t0_ms: u64, n: usize, dt_ms: u64) -> Vec<S> {
    (0..n as u64)
        .map(|k| {
            let t_ms = t0_ms + k * dt_ms;
            let t = t_ms as f64 * 1e-3;
            S {
                t_ns: t_ms * 1_000_000,
                gyro: [0.2 + 0.5 * t, -0.3 + 0.1 * t, 0.7 - 0.2 * t],
                acc: None,
                mag: None,
            }
        })
        .collect()
}

/// As [`ramp`], slower, with an accelerometer reading on every sample and a
/// magnetometer reading on every other one (a tilted, slowly turning body).
fn marg(t0_ms: u64, n: usize) -> Vec<S> {
    let mut v = ramp(t0_ms, n, 10);
    for (k, s) in v.iter_mut().enumerate() {
        let t = s.t_ns as f64 * 1e-9;
        s.gyro = [0.05 * t.sin(), -0.02, 0.1 + 0.01 * t];
        s.acc = Some([0.8 + 0.1 * t.cos(), -0.3, 9.7]);
        s.mag = (k % 2 == 0).then_some([5.0 * t.cos(), 20.0, -42.0 + t]);
    }
    v
}

fn num(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        // JSON has no NaN/inf: publish.py reads these strings with float().
        json!(x.to_string().to_lowercase())
    }
}

/// A batch as `publish.py` reads it.
fn batch_file_entry(samples: &[S]) -> Value {
    let v = |x: &[f64; 3]| Value::Array(x.iter().map(|&c| num(c)).collect());
    Value::Array(
        samples
            .iter()
            .map(|s| {
                json!([
                    s.t_ns,
                    v(&s.gyro),
                    s.acc.as_ref().map(v),
                    s.mag.as_ref().map(v)
                ])
            })
            .collect(),
    )
}

fn f64s(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(f64s).collect(),
        Value::Number(n) => vec![n.as_f64().unwrap()],
        other => panic!("not a number: {other}"),
    }
}

fn clients_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../clients/python")
}

/// The daemon, its HTTP client and the Python venv of one test (fields drop
/// in this order: the daemon before its shared-memory world).
struct World {
    d: Orientd,
    http: reqwest::blocking::Client,
    py: PathBuf,
    env: ShmWorld,
}

impl World {
    fn start(tag: &str, py: PathBuf) -> World {
        let env = ShmWorld::new(tag);
        let mut args = vec!["--durability".to_string(), "none".into()];
        args.extend(env.args());
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let d = Orientd::start(&env.data_dir(), &args);
        World {
            d,
            http: reqwest::blocking::Client::new(),
            py,
            env,
        }
    }

    fn url(&self, path: &str) -> String {
        format!("{}{path}", self.d.base())
    }

    /// `PUT /v1/streams/{id}` with `config`; returns the `shm_key`.
    fn create(&self, id: &str, config: &Value) -> u64 {
        let r = self
            .http
            .put(self.url(&format!("/v1/streams/{id}")))
            .json(config)
            .send();
        let desc: Value = r.unwrap().json().unwrap();
        desc["shm_key"].as_u64().expect("shm_key")
    }

    fn get(&self, path: &str) -> Value {
        let r = self.http.get(self.url(path)).send().unwrap();
        assert_eq!(r.status(), 200, "GET {path}");
        r.json().unwrap()
    }

    fn post(&self, id: &str, samples: &[S]) {
        let r = self
            .http
            .post(self.url(&format!("/v1/streams/{id}/samples")))
            .json(&SamplesRequest {
                samples: samples.to_vec(),
            })
            .send()
            .unwrap();
        assert_eq!(r.status(), 200, "POST to {id}: {}", r.text().unwrap());
    }

    fn spawn(&self, script: &str, args: &[String]) -> Child {
        Command::new(&self.py)
            .arg(clients_dir().join(script))
            .args(args)
            .envs(self.env.env())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawn python")
    }

    /// `subscribe.py --key KEY --until-samples N EXTRA`, once it says it subscribed.
    fn subscribe(
        &self,
        key: u64,
        until: u64,
        extra: &[&str],
    ) -> (Child, Lines<BufReader<ChildStdout>>) {
        let mut args: Vec<String> = vec![
            "--key".into(),
            key.to_string(),
            "--until-samples".into(),
            until.to_string(),
            "--timeout".into(),
            TIMEOUT.as_secs().to_string(),
        ];
        args.extend(extra.iter().map(|s| s.to_string()));
        let mut child = self.spawn("subscribe.py", &args);
        let lines = BufReader::new(child.stdout.take().unwrap()).lines();
        (child, lines)
    }

    /// Writes `batches` to a file, runs `publish.py` on it and returns one
    /// result line per batch.
    fn publish(&self, key: u64, batches: &[Vec<S>], extra: &[&str]) -> Vec<Value> {
        let file = self.env.dir.path().join(format!("batches-{key}.json"));
        let doc = Value::Array(batches.iter().map(|b| batch_file_entry(b)).collect());
        std::fs::write(&file, doc.to_string()).unwrap();
        let mut args = vec!["--key".into(), key.to_string(), "--batches".into()];
        args.push(file.display().to_string());
        args.extend(extra.iter().map(|s| s.to_string()));
        let out = self.spawn("publish.py", &args).wait_with_output().unwrap();
        assert!(out.status.success(), "publish.py failed");
        let results: Vec<Value> = String::from_utf8(out.stdout)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(results.len(), batches.len());
        results
    }
}

impl Drop for World {
    /// A graceful stop, so the daemon closes its services before the world goes.
    fn drop(&mut self) {
        self.d.terminate();
    }
}

/// Waits for the `{"subscribed": key}` line.
fn subscribed(key: u64, lines: &mut Lines<BufReader<ChildStdout>>) {
    let first: Value = serde_json::from_str(&lines.next().unwrap().unwrap()).unwrap();
    assert_eq!(first, json!({ "subscribed": key }));
}

/// Reads a subscriber to its end; checks that `samples` only grew and that
/// it exited 0 (it saw the wanted count); returns the last message.
fn last_message(which: &str, (mut child, lines): (Child, Lines<BufReader<ChildStdout>>)) -> Value {
    let started = Instant::now();
    let mut messages = Vec::new();
    for line in lines {
        let v: Value = serde_json::from_str(&line.unwrap()).unwrap();
        if v.get("samples").is_some() {
            messages.push(v);
        }
        assert!(started.elapsed() < TIMEOUT);
    }
    assert!(
        child.wait().unwrap().success(),
        "subscribe.py on the {which} did not see the last update"
    );
    let samples: Vec<u64> = messages
        .iter()
        .map(|a| a["samples"].as_u64().unwrap())
        .collect();
    assert!(
        samples.windows(2).all(|w| w[0] < w[1]),
        "{which}: {samples:?}"
    );
    messages.pop().expect("at least one message")
}

/// Checks each batch's result line: status, index, accepted.
fn check_results(results: &[Value], batches: &[(Vec<S>, u32, Option<u64>)]) {
    for (i, (r, (b, status, index))) in results.iter().zip(batches).enumerate() {
        assert_eq!(r["batch_seq"], json!(i + 1));
        assert_eq!(r["status"], json!(status), "batch {i}: {r}");
        assert_eq!(r["index"], json!(index), "batch {i}: {r}");
        let accepted = if *status == 0 { b.len() } else { 0 };
        assert_eq!(r["accepted"], json!(accepted), "batch {i}: {r}");
    }
}

/// The message's attitude fields against an HTTP attitude and forces document.
fn check_attitude(msg: &Value, att: &Value, forces: &Value) {
    assert_eq!(msg["t_ns"], att["t_ns"]);
    assert_eq!(msg["samples"], att["samples"]);
    assert_eq!(f64s(&msg["quaternion"]), f64s(&att["quaternion"]));
    assert_eq!(f64s(&msg["matrix"]), f64s(&att["matrix"]));
    assert_eq!(
        f64s(&msg["angular_velocity"]),
        f64s(&att["angular_velocity"])
    );
    assert_eq!(
        f64s(&msg["angular_acceleration"]),
        f64s(&forces["angular_acceleration"])
    );
    for f in ["centrifugal", "coriolis", "euler", "total"] {
        assert_eq!(
            f64s(&msg["forces_body"][f]),
            f64s(&forces["body"][f]),
            "{f}"
        );
    }
}

#[test]
fn python_gyro_clients_agree_with_http() {
    let py = pyenv::iceoryx2().expect("the iceoryx2 venv (pip iceoryx2==0.10.0) could not be made");
    let w = World::start("py-gyro", py);
    let config = json!({ "body": body() });
    let key = w.create("py-imu", &config);
    w.create("http-imu", &config);
    // 20 good batches, with an out-of-order and a non-finite one in between.
    let mut batches: Vec<(Vec<S>, u32, Option<u64>)> = Vec::new();
    for b in 0..20u64 {
        batches.push((ramp(b * 50, 5, 10), 0, None));
        if b == 7 {
            batches.push((ramp(b * 50, 2, 10), 1, Some(0)));
        }
        if b == 13 {
            let mut bad = ramp(b * 50 + 45, 3, 1);
            bad[2].gyro[1] = f64::NAN;
            batches.push((bad, 2, Some(2)));
        }
    }
    let total: u64 = batches
        .iter()
        .filter(|b| b.1 == 0)
        .map(|b| b.0.len() as u64)
        .sum();
    // The all-streams service has no history: subscribed before the first
    // batch. The stream's own service appears with its first update.
    let mut all = w.subscribe(key, total, &["--all"]);
    subscribed(key, &mut all.1);
    let mut own = w.subscribe(key, total, &[]);
    let plain: Vec<Vec<S>> = batches.iter().map(|b| b.0.clone()).collect();
    check_results(&w.publish(key, &plain, &[]), &batches);
    subscribed(key, &mut own.1);
    let own = last_message("own service", own);
    let all = last_message("all-streams service", all);
    assert_eq!(own, all, "both services carried the same final message");
    assert_eq!(own["shm_key"], json!(key));
    assert_eq!(own["samples"], json!(total));
    // What HTTP answers for this stream, and for one fed the accepted batches.
    for (b, status, _) in &batches {
        if *status == 0 {
            w.post("http-imu", b);
        }
    }
    for id in ["py-imu", "http-imu"] {
        let att = w.get(&format!("/v1/streams/{id}/attitude"));
        check_attitude(&own, &att, &w.get(&format!("/v1/streams/{id}/forces")));
    }
    // Rejections over shm were counted on the stream, per reason.
    let desc = w.get("/v1/streams/py-imu");
    let rejected = &desc["counters"]["rejected"];
    assert_eq!(rejected["out_of_order"], 2, "{desc}");
    assert_eq!(rejected["non_finite"], 3, "{desc}");
}

#[test]
fn python_marg_samples_and_estimates_agree_with_http() {
    let py = pyenv::iceoryx2().expect("the iceoryx2 venv (pip iceoryx2==0.10.0) could not be made");
    let w = World::start("py-marg", py);
    let config = json!({ "estimator": "marg", "body": body() });
    let key = w.create("py-marg", &config);
    w.create("http-marg", &config);
    let mut batches: Vec<(Vec<S>, u32, Option<u64>)> = Vec::new();
    for b in 0..12u64 {
        batches.push((marg(b * 500, 50), 0, None));
        if b == 4 {
            // A non-finite accelerometer reading: the whole batch is refused.
            let mut bad = marg(b * 500 + 495, 3);
            bad[1].acc = Some([0.0, f64::INFINITY, 9.8]);
            batches.push((bad, 2, Some(1)));
        }
        if b == 9 {
            let mut bad = marg(b * 500 + 495, 2);
            bad[0].mag = Some([f64::NAN, 0.0, 0.0]);
            batches.push((bad, 2, Some(0)));
        }
    }
    let total: u64 = batches
        .iter()
        .filter(|b| b.1 == 0)
        .map(|b| b.0.len() as u64)
        .sum();
    let mut est = w.subscribe(key, total, &["--estimates"]);
    subscribed(key, &mut est.1);
    let plain: Vec<Vec<S>> = batches.iter().map(|b| b.0.clone()).collect();
    check_results(&w.publish(key, &plain, &["--samples"]), &batches);
    let msg = last_message("estimates service", est);
    assert_eq!(msg["shm_key"], json!(key));
    for (b, status, _) in &batches {
        if *status == 0 {
            w.post("http-marg", b);
        }
    }
    for id in ["py-marg", "http-marg"] {
        let att = w.get(&format!("/v1/streams/{id}/attitude"));
        check_attitude(&msg, &att, &w.get(&format!("/v1/streams/{id}/forces")));
        for field in ["gyro_bias", "gyro_bias_sigma", "orientation_covariance"] {
            assert!(!att[field].is_null(), "{id}: a marg stream has {field}");
            assert_eq!(f64s(&msg[field]), f64s(&att[field]), "{id}: {field}");
        }
        assert_eq!(msg["rest"], att["rest"], "{id}");
        assert_eq!(msg["mag_disturbed"], att["mag_disturbed"], "{id}");
    }
    let desc = w.get("/v1/streams/py-marg");
    assert_eq!(desc["counters"]["rejected"]["non_finite"], 5, "{desc}");
}
