//! End-to-end estimation (issue #10): an `imu` and a `marg` stream of the real
//! daemon are fed the first 12,000 samples (42 s: the initial rest and the
//! start of the motion) of a BROAD recording over HTTP in 1,000-sample
//! batches, JSON and protobuf, with every third magnetometer reading withheld
//! (sensors at different rates; protobuf's `mag_index`). Half way the daemon
//! is stopped with SIGTERM and started again on the same data dir: the
//! snapshot restores each estimator's state (bias, filters, covariance), so
//! the estimate resumes. Then `GET /v1/streams/{id}/history`, read whole and
//! in three inclusive windows, and the attitude documents must equal, bit for
//! bit, an in-process `orient_core::Estimator` run over the same samples
//! without a restart (the daemon adds no error and the restart loses
//! nothing).

use crate::support::{Orientd, shared_data};
use orient_core::quat::to_xyzw;
use orient_core::{EstimateView, Estimator, EstimatorKind, ImuSample, Vec3};
use orient_testkit::broad;
use prost::Message;
use serde_json::{Value, json};
use std::path::Path;
use std::time::Duration;

/// The recording (shared data; see `support::shared_data`).
const TRIAL: &str = "broad/07_undisturbed_fast_rotation_B.csv";
/// Samples used (of 52,518); the movement starts at sample 7,573.
const SAMPLES: usize = 12_000;
/// Samples per POST.
const BATCH: usize = 1_000;
/// Batches (0-based) sent as protobuf; the others are JSON.
const PROTOBUF: [usize; 2] = [6, 9];
/// The daemon restarts after this many batches.
const RESTART_AFTER: usize = 6;
/// The streams: id and estimator.
const STREAMS: [(&str, EstimatorKind); 2] =
    [("imu", EstimatorKind::Imu), ("marg", EstimatorKind::Marg)];
/// The daemon's flags (snapshots: a clean shutdown writes everything).
const FLAGS: [&str; 3] = ["--no-shm", "--durability", "snapshot"];

/// The first `SAMPLES` samples of a BROAD CSV (orient-testkit's reader),
/// with the magnetometer reading of every third sample left out.
fn load(path: &Path) -> Vec<ImuSample> {
    let mut samples = broad::load(path).expect("a BROAD CSV").samples;
    samples.truncate(SAMPLES);
    for (k, s) in samples.iter_mut().enumerate() {
        if k % 3 == 2 {
            s.mag = None;
        }
    }
    samples
}

/// What the in-process estimator reported: each sample's history entry
/// (`t_ns`, quaternion, bias-corrected body rate), and its attitude and
/// estimate view after the last sample before the restart and at the end.
struct Reference {
    rows: Vec<(u64, [f64; 4], [f64; 3])>,
    at_restart: ([f64; 4], EstimateView),
    at_end: ([f64; 4], EstimateView),
}

/// The stream defaults for `kind` (`coning`, body-frame gyro, `rate_sample:
/// mean`, bias estimated from zero, the start from the first sensor samples)
/// with `max_gap_s: 1`: what the test's `PUT` asks for, and checks.
fn reference(kind: EstimatorKind, samples: &[ImuSample]) -> Reference {
    let mut e = Estimator::new(broad::default_config(kind, true));
    let mut rows = Vec::with_capacity(samples.len());
    let mut at_restart = None;
    for (k, s) in samples.iter().enumerate() {
        e.step(s).expect("a valid sample");
        let w = e.body_rate();
        rows.push((s.t_ns, to_xyzw(&e.attitude()), [w.x, w.y, w.z]));
        if k + 1 == RESTART_AFTER * BATCH {
            at_restart = Some((to_xyzw(&e.attitude()), e.view()));
        }
    }
    Reference {
        rows,
        at_restart: at_restart.expect("the restart lies inside the samples"),
        at_end: (to_xyzw(&e.attitude()), e.view()),
    }
}

/// A daemon and a client of it.
struct Daemon {
    proc: Orientd,
    http: reqwest::blocking::Client,
}

impl Daemon {
    fn start(data: &Path) -> Daemon {
        Daemon {
            proc: Orientd::start(data, &FLAGS),
            http: reqwest::blocking::Client::builder()
                .timeout(Duration::from_secs(60))
                .build()
                .expect("client"),
        }
    }

    /// A request; asserts `want` and returns the JSON answer.
    #[track_caller]
    fn call(&self, r: reqwest::blocking::RequestBuilder, want: u16) -> Value {
        let r = r.send().expect("request");
        let status = r.status().as_u16();
        let text = r.text().expect("body");
        assert_eq!(status, want, "{text}");
        serde_json::from_str(&text).expect("JSON")
    }

    fn url(&self, path: &str) -> String {
        format!("{}{path}", self.proc.base())
    }

    /// Posts `batch` as JSON or protobuf; asserts that all were accepted.
    fn post(&self, id: &str, batch: &[ImuSample], protobuf: bool) {
        let req = self
            .http
            .post(self.url(&format!("/v1/streams/{id}/samples")));
        let req = if protobuf {
            req.header("content-type", "application/x-protobuf")
                .body(pb_batch(batch))
        } else {
            req.json(&json_batch(batch))
        };
        let ok = self.call(req, 200);
        assert_eq!(ok["accepted"], BATCH, "{id}: {ok}");
        assert_eq!(ok["t_ns"], batch[batch.len() - 1].t_ns, "{id}: {ok}");
    }

    /// The history between the inclusive bounds, following `next_t_ns`.
    fn history(&self, id: &str, from: Option<u64>, to: Option<u64>) -> Vec<Value> {
        let mut out = Vec::new();
        let mut from = from;
        loop {
            let mut q = Vec::new();
            q.extend(from.map(|f| format!("from_t_ns={f}")));
            q.extend(to.map(|t| format!("to_t_ns={t}")));
            let path = format!("/v1/streams/{id}/history?{}", q.join("&"));
            let page = self.call(self.http.get(self.url(&path)), 200);
            out.extend(page["samples"].as_array().expect("samples").iter().cloned());
            match page["next_t_ns"].as_u64() {
                Some(next) => from = Some(next),
                None => break,
            }
        }
        out
    }
}

fn vec3(v: Option<Vec3>) -> Option<[f64; 3]> {
    v.map(|v| [v.x, v.y, v.z])
}

fn json_batch(batch: &[ImuSample]) -> Value {
    let samples: Vec<Value> = batch
        .iter()
        .map(|s| {
            let mut j = json!({"t_ns": s.t_ns, "gyro": vec3(Some(s.gyro)), "acc": vec3(s.acc)});
            if let Some(m) = vec3(s.mag) {
                j["mag"] = json!(m);
            }
            j
        })
        .collect();
    json!({ "samples": samples })
}

fn pb_batch(batch: &[ImuSample]) -> Vec<u8> {
    let mut b = orient_wire::pb::SampleBatch::default();
    for (k, s) in batch.iter().enumerate() {
        b.t_ns.push(s.t_ns);
        b.gyro.extend(vec3(Some(s.gyro)).expect("gyro"));
        b.acc.extend(vec3(s.acc).expect("every sample has acc"));
        if let Some(m) = vec3(s.mag) {
            b.mag.extend(m);
            b.mag_index.push(u32::try_from(k).expect("index"));
        }
    }
    b.encode_to_vec()
}

/// The bits of the numbers of a JSON array (`null` for `null`).
#[track_caller]
fn bits(v: &Value) -> Option<Vec<u64>> {
    if v.is_null() {
        return None;
    }
    let a = v.as_array().unwrap_or_else(|| panic!("not an array: {v}"));
    Some(
        a.iter()
            .map(|x| x.as_f64().expect("a number").to_bits())
            .collect(),
    )
}

fn bits_of(x: &[f64]) -> Option<Vec<u64>> {
    Some(x.iter().map(|x| x.to_bits()).collect())
}

/// Asserts that the attitude document `doc` is the reference's `(q, view)`,
/// bit for bit.
#[track_caller]
fn check_attitude(what: &str, doc: &Value, (q, view): &([f64; 4], EstimateView)) {
    assert_eq!(bits(&doc["quaternion"]), bits_of(q), "{what}: quaternion");
    let b = view.gyro_bias;
    assert_eq!(
        bits(&doc["gyro_bias"]),
        bits_of(&[b.x, b.y, b.z]),
        "{what}: gyro_bias"
    );
    assert_eq!(
        doc["gyro_bias_sigma"].as_f64().map(f64::to_bits),
        view.gyro_bias_sigma.map(f64::to_bits),
        "{what}: gyro_bias_sigma"
    );
    assert_eq!(
        bits(&doc["orientation_covariance"]),
        view.orientation_covariance.and_then(|c| bits_of(&c)),
        "{what}: orientation_covariance"
    );
    assert_eq!(doc["rest"], view.rest, "{what}: rest");
    assert_eq!(
        doc["mag_disturbed"], view.mag_disturbed,
        "{what}: mag_disturbed"
    );
}

/// Asserts that the history listing is the reference's, entry by entry, bit
/// for bit.
#[track_caller]
fn check_history(id: &str, got: &[Value], want: &Reference) {
    assert_eq!(got.len(), want.rows.len(), "{id}: history length");
    for (k, (g, (t, q, w))) in got.iter().zip(&want.rows).enumerate() {
        assert_eq!(g["t_ns"].as_u64(), Some(*t), "{id}: entry {k} t_ns");
        assert_eq!(
            bits(&g["quaternion"]),
            bits_of(q),
            "{id}: entry {k} quaternion"
        );
        assert_eq!(
            bits(&g["angular_velocity"]),
            bits_of(w),
            "{id}: entry {k} angular_velocity"
        );
    }
}

/// Feeds batches `range` to every stream.
fn feed(d: &Daemon, samples: &[ImuSample], range: std::ops::Range<usize>) {
    for b in range {
        let batch = &samples[b * BATCH..(b + 1) * BATCH];
        for (id, _) in STREAMS {
            d.post(id, batch, PROTOBUF.contains(&b));
        }
    }
}

#[test]
fn imu_and_marg_streams_over_http_with_a_restart_match_the_in_process_estimator_bit_for_bit() {
    let Some(csv) = shared_data(TRIAL) else {
        return;
    };
    let samples = load(&csv);
    assert_eq!(samples.len(), SAMPLES, "{TRIAL} is shorter than expected");
    let refs: Vec<Reference> = STREAMS
        .iter()
        .map(|(_, k)| reference(*k, &samples))
        .collect();

    let dir = tempfile::tempdir().expect("tempdir");
    let data = dir.path().join("data");
    let mut d = Daemon::start(&data);
    for (id, kind) in STREAMS {
        let kind = format!("{kind:?}").to_lowercase();
        let put = json!({"estimator": kind, "max_gap_s": 1.0, "history_s": 3600.0});
        let r = d.call(
            d.http.put(d.url(&format!("/v1/streams/{id}"))).json(&put),
            201,
        );
        // The defaults the reference assumes (the contract's, filled in).
        let c = &r["config"];
        assert_eq!(c["estimator"], kind, "{r}");
        assert_eq!(c["integrator"], "coning", "{r}");
        assert_eq!(c["gyro_frame"], "body", "{r}");
        assert_eq!(c["rate_sample"], "mean", "{r}");
        assert_eq!(c["estimate_bias"], true, "{r}");
        assert_eq!(c["gyro_bias"], json!([0.0, 0.0, 0.0]), "{r}");
        assert_eq!(c["max_gap_s"], 1.0, "{r}");
        assert!(c["initial_attitude"].is_null(), "{r}");
    }
    feed(&d, &samples, 0..RESTART_AFTER);
    let status = d.proc.sigterm();
    assert!(status.success(), "orientd exited with {status}");

    let d = Daemon::start(&data);
    for ((id, _), want) in STREAMS.iter().zip(&refs) {
        let doc = d.call(
            d.http.get(d.url(&format!("/v1/streams/{id}/attitude"))),
            200,
        );
        check_attitude(&format!("{id} after the restart"), &doc, &want.at_restart);
    }
    feed(&d, &samples, RESTART_AFTER..SAMPLES / BATCH);

    for ((id, _), want) in STREAMS.iter().zip(&refs) {
        let doc = d.call(
            d.http.get(d.url(&format!("/v1/streams/{id}/attitude"))),
            200,
        );
        check_attitude(&format!("{id} at the end"), &doc, &want.at_end);
        let all = d.history(id, None, None);
        check_history(id, &all, want);
        // Three windows with inclusive bounds: nothing repeated or skipped.
        let (a, b) = (samples[3_999].t_ns, samples[8_999].t_ns);
        let mut windows = d.history(id, None, Some(a));
        windows.extend(d.history(id, Some(a + 1), Some(b)));
        windows.extend(d.history(id, Some(b + 1), None));
        assert_eq!(windows, all, "{id}: the windows are the whole history");
    }
}
