//! The ingestion conformance table (`orient_conformance`, the same cases
//! `crates/orient-shm/tests/shm/conformance.rs` runs over shared memory) over
//! HTTP through the real router: each batch's status, `accepted` and problem
//! `index`; each stream's counters; and its final attitude against a
//! reference engine fed only the accepted batches. One suite, two transports.

use crate::common::{Daemon, PB, Reply, check_problem_doc};
use orient_conformance::{Batch, Expect, Reason, Target, UNKNOWN_ID, cases};
use orient_engine::{
    Engine, EngineConfig, EstimatorKind, GyroFrame, Integrator, RawStreamConfig, StreamId,
};
use serde_json::{Map, Value, json};

/// Posts a case's batch: JSON, or protobuf when it holds a non-finite number
/// (acc and mag as the contract's optional members / indexed fields).
async fn post_batch(d: &Daemon, id: &str, b: &Batch) -> Reply {
    use orient_wire::json::{SampleJson, SamplesRequest};
    let path = format!("/v1/streams/{id}/samples");
    let samples: Vec<SampleJson> = b
        .samples
        .iter()
        .map(orientd::convert::sample_json)
        .collect();
    if b.needs_binary() {
        use prost::Message;
        let pb = orient_wire::samples::json_to_pb(&samples).encode_to_vec();
        d.call("POST", &path, Some(PB), pb).await
    } else {
        let body = serde_json::to_value(SamplesRequest { samples }).unwrap();
        d.json("POST", &path, &body).await
    }
}

/// The PUT body of a case's raw configuration (only the fields it sets).
fn config_json(c: &RawStreamConfig) -> Value {
    let mut m = Map::new();
    if let Some(q) = c.initial_attitude {
        m.insert("initial_attitude".into(), json!(q));
    }
    if let Some(f) = c.gyro_frame {
        m.insert(
            "gyro_frame".into(),
            json!(if f == GyroFrame::World {
                "world"
            } else {
                "body"
            }),
        );
    }
    if let Some(e) = c.estimator {
        let name = match e {
            EstimatorKind::Imu => "imu",
            EstimatorKind::Marg => "marg",
            _ => "gyro",
        };
        m.insert("estimator".into(), json!(name));
    }
    if let Some(i) = c.integrator {
        let name = match i {
            Integrator::Euler => "euler",
            Integrator::Exp => "exp",
            _ => "coning",
        };
        m.insert("integrator".into(), json!(name));
    }
    for (k, v) in [
        ("max_rate", c.max_rate),
        ("max_gap_s", c.max_gap_s),
        ("history_s", c.history_s),
    ] {
        if let Some(v) = v {
            m.insert(k.into(), json!(v));
        }
    }
    if let Some(b) = c.body {
        let mut bm = Map::new();
        if let Some(x) = b.mass {
            bm.insert("mass".into(), json!(x));
        }
        if let Some(x) = b.point {
            bm.insert("point".into(), json!(x));
        }
        if let Some(x) = b.point_velocity {
            bm.insert("point_velocity".into(), json!(x));
        }
        m.insert("body".into(), Value::Object(bm));
    }
    Value::Object(m)
}

#[tokio::test]
async fn conformance_cases_over_http() {
    let d = Daemon::new();
    let mut unknown_total = 0;
    for case in cases() {
        let desc = d.put(case.name, &config_json(&case.config)).await;
        assert_eq!(desc["id"], case.name);
        let reference = Engine::new(EngineConfig::default(), vec![]);
        reference
            .put(&StreamId::parse(case.name).unwrap(), &case.config)
            .unwrap();
        for (i, b) in case.batches.iter().enumerate() {
            let at = format!("{} batch {i}", case.name);
            let id = match b.target {
                Target::Stream => case.name,
                Target::Unknown => UNKNOWN_ID,
            };
            let r = post_batch(&d, id, b).await;
            match b.expect {
                Expect::Accepted => {
                    assert_eq!(r.status.as_u16(), 200, "{at}: {}", r.text());
                    let v = r.json();
                    assert_eq!(v["accepted"], b.samples.len() as u64, "{at}");
                    if let Some(last) = b.samples.last() {
                        assert_eq!(v["t_ns"], last.t_ns, "{at}");
                    }
                    reference
                        .ingest(case.name, &b.samples)
                        .expect("reference accepts");
                }
                Expect::Rejected { reason, index } => {
                    assert_eq!(
                        r.status.as_u16(),
                        reason.http_status(),
                        "{at}: {}",
                        r.text()
                    );
                    let p = check_problem_doc(&r);
                    assert_eq!(p["index"].as_u64(), index.map(|i| i as u64), "{at}: {p}");
                    if reason == Reason::UnknownStream {
                        unknown_total += b.samples.len().max(1) as u64;
                    }
                }
            }
        }
        let want = case.expected_counters();
        let got = d.describe(case.name).await;
        assert_eq!(got["counters"]["accepted"], want.accepted, "{}", case.name);
        for (label, n) in got["counters"]["rejected"].as_object().unwrap() {
            let expected = want
                .rejected
                .iter()
                .find(|(l, _)| l == label)
                .map_or(0, |&(_, n)| n);
            assert_eq!(
                n.as_u64(),
                Some(expected),
                "{}: rejected {label}",
                case.name
            );
        }
        // Exactly the reference's state: rejected batches changed nothing.
        let r = reference.attitude(case.name).unwrap();
        let a = d.attitude(case.name).await;
        assert_eq!(
            a["quaternion"],
            json!(orient_core::quat::to_xyzw(&r.attitude)),
            "{}",
            case.name
        );
        assert_eq!(a["samples"], r.samples, "{}", case.name);
        assert_eq!(a["t_ns"], json!(r.t_ns), "{}", case.name);
        assert_eq!(
            got["counters"]["gaps"],
            reference.view(case.name).unwrap().counters.gaps,
            "{}",
            case.name
        );
    }
    assert!(unknown_total > 0, "the table exercises unknown streams");
    let metrics = d.get("/metrics").await.text();
    let line = metrics
        .lines()
        .find(|l| {
            l.starts_with("orientd_samples_rejected_total")
                && l.contains("reason=\"unknown_stream\"")
        })
        .unwrap_or_else(|| panic!("no unknown_stream counter in\n{metrics}"));
    assert!(
        line.ends_with(&format!(" {unknown_total}")),
        "{line} vs {unknown_total}"
    );
    let _ = PB;
}
