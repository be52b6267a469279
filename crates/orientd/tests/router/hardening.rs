//! Regressions of issue #14 (hostile input and limits), each named after what
//! broke, through the real router (`oneshot`).

use crate::common::*;
use axum::body::Body;
use prost::Message;
use serde_json::{Value, json};

/// Every number in `v`, with its JSON path; panics on a `null` where a
/// number belongs (every leaf of these documents but `t_ns` before the first
/// sample is a number).
fn numbers(v: &Value, path: &str, out: &mut Vec<(String, f64)>) {
    match v {
        Value::Number(n) => out.push((path.to_string(), n.as_f64().unwrap())),
        Value::Array(a) => a
            .iter()
            .enumerate()
            .for_each(|(i, x)| numbers(x, &format!("{path}[{i}]"), out)),
        Value::Object(m) => m
            .iter()
            .for_each(|(k, x)| numbers(x, &format!("{path}.{k}"), out)),
        Value::Null => panic!("{path} is null"),
        Value::Bool(_) | Value::String(_) => {}
    }
}

// ------------------------------------------------------------------ item 3

/// `MultiBatch` of `n` empty `StreamBatch`es (2 bytes each on the wire).
fn empty_batches_pb(n: usize) -> Vec<u8> {
    orient_wire::pb::MultiBatch {
        batches: vec![orient_wire::pb::StreamBatch::default(); n],
    }
    .encode_to_vec()
}

#[tokio::test]
async fn multi_batch_amplification_is_refused_with_413() {
    let d = Daemon::new();
    d.put("a", &json!({})).await;
    d.post_ok("a", &[(1, [0.1, 0.0, 0.0])]).await;
    let before = d.observe("a").await;
    // The report: a 1 MB body of 500,000 empty batches answered 64 MB.
    let body = empty_batches_pb(500_000);
    assert!(body.len() <= 1_000_000);
    let r = d.call("POST", "/v1/samples", Some(PB), body).await;
    let p = r.problem(413);
    assert!(
        p["detail"].as_str().unwrap().contains("10000"),
        "the limit in the detail: {p}"
    );
    // One over the limit, JSON and protobuf, with a valid batch first:
    // nothing is applied.
    let mut batches = vec![json!({"stream": "a", "samples": [{"t_ns": 2, "gyro": [0, 0, 0]}]})];
    batches.extend(std::iter::repeat_n(
        json!({"stream": "b", "samples": []}),
        10_000,
    ));
    let r = d
        .call(
            "POST",
            "/v1/samples",
            Some(JSON),
            serde_json::to_vec(&json!({ "batches": batches })).unwrap(),
        )
        .await;
    r.problem(413);
    let mut m = orient_wire::pb::MultiBatch {
        batches: vec![orient_wire::pb::StreamBatch::default(); 10_001],
    };
    m.batches[0] = orient_wire::pb::StreamBatch {
        stream: "a".into(),
        batch: Some(orient_wire::pb::SampleBatch {
            t_ns: vec![2],
            gyro: vec![0.0; 3],
            ..Default::default()
        }),
    };
    d.call("POST", "/v1/samples", Some(PB), m.encode_to_vec())
        .await
        .problem(413);
    assert_eq!(
        d.observe("a").await,
        before,
        "a refused request changes nothing"
    );
}

#[tokio::test]
async fn multi_batch_answer_grows_with_the_request_only() {
    let d = Daemon::new();
    // At the limit: 10,000 empty batches (20 kB) are answered, one outcome
    // each, every one a bounded problem (no id is echoed beyond its own).
    let body = empty_batches_pb(10_000);
    let r = d.call("POST", "/v1/samples", Some(PB), body).await;
    let out = r.ok(200);
    let results = out["results"].as_array().unwrap();
    assert_eq!(results.len(), 10_000);
    assert!(results.iter().all(|o| o["status"] == 400), "{}", results[0]);
    let per_batch = r.body.len() / 10_000;
    assert!(
        per_batch <= 300,
        "{per_batch} bytes an outcome: {}",
        results[0]
    );
}

// ------------------------------------------------------------------ item 4

#[tokio::test]
async fn initial_attitude_normalisation_under_and_overflow() {
    let d = Daemon::new();
    let h = std::f64::consts::FRAC_1_SQRT_2;
    for (given, unit) in [
        (json!([1e200, 0, 0, 0]), [1.0, 0.0, 0.0, 0.0]),
        (json!([1e-200, 1e-200, 0, 0]), [h, h, 0.0, 0.0]),
        (json!([5e-324, 0, 0, 0]), [1.0, 0.0, 0.0, 0.0]),
        (json!([1e-160, 0, 0, 0]), [1.0, 0.0, 0.0, 0.0]),
        (
            json!([0, 0, -1.7976931348623157e308, 0]),
            [0.0, 0.0, -1.0, 0.0],
        ),
    ] {
        let r = d
            .json(
                "PUT",
                "/v1/streams/q",
                &json!({ "initial_attitude": given }),
            )
            .await;
        assert!(r.status == 200 || r.status == 201, "{given}: {}", r.text());
        let got: [f64; 4] = nums(&r.json()["config"]["initial_attitude"]);
        close("normalised", got, unit, 2.0 * f64::EPSILON);
        let n = got.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((n - 1.0).abs() <= 4.0 * f64::EPSILON, "{given}: {got:?}");
        let doc: [f64; 4] = nums(&d.attitude("q").await["quaternion"]);
        close("attitude document", doc, got, 2.0 * f64::EPSILON);
    }
    d.json(
        "PUT",
        "/v1/streams/q",
        &json!({"initial_attitude": [0, -0.0, 0, 0]}),
    )
    .await
    .problem(422);
}

// ------------------------------------------------------------------ item 5

#[tokio::test]
async fn forces_stay_numbers_at_the_body_bounds() {
    let d = Daemon::new();
    // Beyond the bounds: 422, and the stream (if any) is unchanged.
    for body in [
        json!({"mass": 1e300}),
        json!({"mass": 1.0000001e12}),
        json!({"point": [0, 1e300, 0]}),
        json!({"point": [-1.0000001e7, 0, 0]}),
        json!({"point_velocity": [0, 0, 1e300]}),
        json!({"point_velocity": [0, 0, -1.0000001e8]}),
    ] {
        let r = d
            .json("PUT", "/v1/streams/f", &json!({ "body": body }))
            .await;
        let p = r.problem(422);
        assert!(p["detail"].as_str().unwrap().contains("body."), "{p}");
    }
    d.get("/v1/streams/f").await.problem(404);
    d.put("f", &json!({"max_rate": 10000.0})).await;
    for body in [json!({"mass": 1e300}), json!({"point": [1e300, 0, 0]})] {
        d.json("PATCH", "/v1/streams/f/body", &body)
            .await
            .problem(422);
    }
    // At the bounds, with the largest rates flipping every nanosecond (the
    // largest angular acceleration samples can make): every force a number.
    d.json(
        "PATCH",
        "/v1/streams/f/body",
        &json!({"mass": 1e12, "point": [1e7, 1e7, -1e7], "point_velocity": [-1e8, 1e8, 1e8]}),
    )
    .await
    .ok(200);
    let w = 0.999e4 / 3f64.sqrt();
    let samples: Vec<(u64, [f64; 3])> = (1..=6u64)
        .map(|k| {
            let s = if k % 2 == 0 { 1.0 } else { -1.0 };
            (k, [s * w, -s * w, s * w])
        })
        .collect();
    d.post_ok("f", &samples).await;
    let forces = d.get("/v1/streams/f/forces").await.ok(200);
    let mut all = Vec::new();
    numbers(&forces, "forces", &mut all);
    assert!(all.len() > 30, "{forces}");
    for (path, x) in &all {
        assert!(x.is_finite(), "{path} = {x}");
    }
    // The Euler force is really large here (so the bound was tested).
    let euler: [f64; 3] = nums(&forces["body"]["euler"]);
    assert!(norm3(euler) > 1e25, "{euler:?}");
}

// ------------------------------------------------------------------ item 7

#[tokio::test]
async fn a_panicking_handler_answers_500_problem_and_the_router_serves_on() {
    use tower::ServiceExt;
    let app = axum::Router::new()
        .route(
            "/boom",
            axum::routing::get(|| async {
                if std::hint::black_box(true) {
                    panic!("a bug in a handler");
                }
                "unreachable"
            }),
        )
        .route("/fine", axum::routing::get(|| async { "fine" }))
        .layer(orientd::panic::layer());
    for _ in 0..3 {
        let resp = app
            .clone()
            .oneshot(
                axum::http::Request::get("/boom")
                    .body(Body::empty())
                    .unwrap(),
            )
            .await
            .unwrap();
        // The same checks as every other problem answer.
        let (parts, body) = resp.into_parts();
        let r = Reply {
            status: parts.status,
            headers: parts.headers,
            body: axum::body::to_bytes(body, usize::MAX).await.unwrap(),
        };
        let p = r.problem(500);
        assert!(!p["detail"].as_str().unwrap().contains("a bug"), "{p}");
        let ok = app
            .clone()
            .oneshot(
                axum::http::Request::get("/fine")
                    .body(Body::empty())
                    .unwrap(),
            )
            .await
            .unwrap();
        assert_eq!(ok.status(), 200);
    }
}

// ------------------------------------------------------------------ item 8

/// FNV-1a 64, written here from its definition (not the engine's).
fn fnv1a64(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Two ids with one FNV-1a 64 hash, constructed (not searched for at test
/// time): Brent's cycle finding on "the top 56 bits of the FNV state after a
/// 10-character id" found two prefixes whose states differ in the low byte
/// only (12 s), and the last characters XOR that difference away, so the
/// states, and with them the hashes, are equal from there on.
const COLLIDING: [&str; 2] = ["gwMGuXTRQCA", "OmkgHz_faCM"];

#[tokio::test]
async fn shm_key_collision_is_refused_with_409() {
    let [a, b] = COLLIDING;
    assert_ne!(a, b);
    assert_eq!(fnv1a64(a), fnv1a64(b), "a real collision");
    let d = Daemon::new();
    let first = d.put(a, &json!({})).await;
    assert_eq!(first["shm_key"].as_u64(), Some(fnv1a64(a)));
    let before = d.observe(a).await;
    let r = d.json("PUT", &format!("/v1/streams/{b}"), &json!({})).await;
    let p = r.problem(409);
    let detail = p["detail"].as_str().unwrap();
    assert!(
        detail.contains(a) && detail.contains(&fnv1a64(a).to_string()),
        "{p}"
    );
    d.get(&format!("/v1/streams/{b}")).await.problem(404);
    assert_eq!(d.observe(a).await, before);
    // Replacing the first is fine (same id, same key).
    d.json("PUT", &format!("/v1/streams/{a}"), &json!({}))
        .await
        .ok(200);
    // Once the first is gone, the second gets the key; then the first is
    // the one refused.
    assert_eq!(
        d.call("DELETE", &format!("/v1/streams/{a}"), None, "")
            .await
            .status,
        204
    );
    let second = d.put(b, &json!({})).await;
    assert_eq!(second["shm_key"].as_u64(), Some(fnv1a64(b)));
    d.json("PUT", &format!("/v1/streams/{a}"), &json!({}))
        .await
        .problem(409);
}

#[tokio::test]
async fn shm_key_is_the_same_after_delete_and_recreate() {
    let d = Daemon::new();
    let k = d.put("robot-7", &json!({})).await["shm_key"].clone();
    assert_eq!(k.as_u64(), Some(fnv1a64("robot-7")));
    d.put("other", &json!({})).await;
    assert_eq!(
        d.call("DELETE", "/v1/streams/robot-7", None, "")
            .await
            .status,
        204
    );
    assert_eq!(d.put("robot-7", &json!({})).await["shm_key"], k);
}

// ------------------------------------------------------- sweep: t_ns spellings

/// schemathesis sent `t_ns: 605.0` (an integer to JSON Schema) and got 400:
/// a number with an integral value is that integer, in bodies and queries.
#[tokio::test]
async fn integral_json_floats_are_times() {
    let d = Daemon::new();
    d.put("t", &json!({})).await;
    let body = br#"{"samples": [{"t_ns": 605.0, "gyro": [0, 0, 0.1]}, {"t_ns": 1.21e3, "gyro": [0, 0, 0.1]}]}"#;
    let r = d
        .call("POST", "/v1/streams/t/samples", Some(JSON), body.to_vec())
        .await
        .ok(200);
    assert_eq!(
        (r["accepted"].clone(), r["t_ns"].clone()),
        (json!(2), json!(1210))
    );
    let multi =
        br#"{"batches": [{"stream": "t", "samples": [{"t_ns": 2e3, "gyro": [0, 0, 0.1]}]}]}"#;
    let r = d
        .call("POST", "/v1/samples", Some(JSON), multi.to_vec())
        .await
        .ok(200);
    assert_eq!(r["results"][0]["t_ns"], 2000, "{r}");
    let before = d.observe("t").await;
    for bad in ["2000.5", "-1", "1.8446744073709552e19", "\"3000\""] {
        let body = format!(r#"{{"samples": [{{"t_ns": {bad}, "gyro": [0, 0, 0]}}]}}"#);
        d.call("POST", "/v1/streams/t/samples", Some(JSON), body)
            .await
            .problem(400);
    }
    assert_eq!(d.observe("t").await, before);
    let at = d.get("/v1/streams/t/attitude?t_ns=1210.0").await.ok(200);
    assert_eq!(at["t_ns"], 1210);
    let at = d.get("/v1/streams/t/attitude?t_ns=1.21e3").await.ok(200);
    assert_eq!(at["t_ns"], 1210);
    let h = d
        .get("/v1/streams/t/history?from_t_ns=1.21e3&to_t_ns=2000.0")
        .await
        .ok(200);
    let times: Vec<u64> = h["samples"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["t_ns"].as_u64().unwrap())
        .collect();
    assert_eq!(times, [1210, 2000], "{h}");
    for bad in ["1210.5", "-1210", "inf", "NaN"] {
        d.get(&format!("/v1/streams/t/attitude?t_ns={bad}"))
            .await
            .problem(400);
        d.get(&format!("/v1/streams/t/history?from_t_ns={bad}"))
            .await
            .problem(400);
    }
}
