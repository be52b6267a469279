//! Every HTTP point of CONTRACT.md, through the real router without a socket
//! (`tower::ServiceExt::oneshot`): streams, samples (JSON and protobuf), every
//! error status with its problem+json body and the unchanged state after it,
//! multi-stream batches, propagation semantics, the attitude and forces
//! documents, time queries, auth scopes and metrics.
//!
//! Expected values are computed in the test from the contract's formulas
//! (tests/common), never with orient-core.

mod common;
#[path = "http_contract/dashboard.rs"]
mod dashboard;
#[path = "http_contract/estimation.rs"]
mod estimation;
#[path = "http_contract/hardening.rs"]
mod hardening;

use axum::body::Body;
use common::*;
use prost::Message;
use serde_json::{Value, json};

const T0: u64 = 1_000_000_000;

/// Samples as `(t_ns, gyro)`.
type Batch = Vec<(u64, [f64; 3])>;

/// An auth case: method, path, content type, body, scope needed (`None`: open).
type AuthCase = (
    &'static str,
    &'static str,
    Option<&'static str>,
    Vec<u8>,
    Option<&'static str>,
);
const MS: u64 = 1_000_000;

fn pb_batch(t_ns: Vec<u64>, gyro: Vec<f64>) -> Vec<u8> {
    orient_wire::pb::SampleBatch {
        t_ns,
        gyro,
        ..Default::default()
    }
    .encode_to_vec()
}

// ---------------------------------------------------------------------------
// Streams: PUT, GET, list, DELETE, PATCH
// ---------------------------------------------------------------------------

#[tokio::test]
async fn put_creates_201_then_replaces_200_with_description() {
    let d = Daemon::new();
    let r = d.json("PUT", "/v1/streams/imu-1", &json!({})).await;
    let created = r.ok(201);
    assert_eq!(created["id"], "imu-1");
    assert_eq!(
        created["config"],
        json!({
            "initial_attitude": [0.0, 0.0, 0.0, 1.0],
            "gyro_frame": "body",
            "integrator": "coning",
            "max_rate": 100.0,
            "max_gap_s": 1.0,
            "history_s": 10.0,
            "body": {"mass": 1.0, "point": [0.0, 0.0, 0.0], "point_velocity": [0.0, 0.0, 0.0]},
            // v1.1 (the gyro defaults).
            "estimator": "gyro",
            "gyro_bias": [0.0, 0.0, 0.0],
            "estimate_bias": false,
            "rate_sample": "instant"
        })
    );
    assert!(created["shm_key"].is_u64(), "{created}");
    let c = &created["counters"];
    assert_eq!(c["accepted"], 0);
    assert_eq!(c["gaps"], 0);
    assert_eq!(c["samples"], 0);
    assert_eq!(d.describe("imu-1").await, created, "GET = PUT answer");

    // An empty body (no content type) is a create with every default too.
    let r = d
        .call("PUT", "/v1/streams/imu-2", None, Body::empty())
        .await;
    assert_eq!(r.ok(201)["config"], created["config"]);

    // Traffic, then a replace: 200, same shm_key, new config, counters and
    // attitude reset.
    d.post_ok(
        "imu-1",
        &[(T0, [0.0, 0.0, 1.0]), (T0 + 10 * MS, [0.0, 0.0, 1.0])],
    )
    .await;
    d.post("imu-1", &[(T0, [0.0, 0.0, 1.0])]).await.problem(409);
    let before = d.describe("imu-1").await;
    assert_eq!(before["counters"]["accepted"], 2);
    assert_eq!(before["counters"]["rejected"]["out_of_order"], 1);
    let cfg = json!({
        "initial_attitude": [0.0, 0.0, 2.0, 2.0],
        "gyro_frame": "world",
        "integrator": "euler",
        "max_rate": 5.5,
        "max_gap_s": 0.25,
        "history_s": 2.0,
        "body": {"mass": 3.0, "point": [1.0, 2.0, 3.0], "point_velocity": [0.5, 0.0, -0.5]}
    });
    let r = d.json("PUT", "/v1/streams/imu-1", &cfg).await;
    let replaced = r.ok(200);
    assert_eq!(replaced["shm_key"], created["shm_key"], "shm_key stable");
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let mut want = cfg.clone();
    want["initial_attitude"] = json!([0.0, 0.0, h, h]);
    close(
        "normalised initial_attitude",
        nums::<4>(&replaced["config"]["initial_attitude"]),
        [0.0, 0.0, h, h],
        1e-15,
    );
    want["initial_attitude"] = replaced["config"]["initial_attitude"].clone();
    // v1.1: the estimation fields, with the gyro defaults.
    want["estimator"] = json!("gyro");
    want["gyro_bias"] = json!([0.0, 0.0, 0.0]);
    want["estimate_bias"] = json!(false);
    want["rate_sample"] = json!("instant");
    assert_eq!(replaced["config"], want);
    assert_eq!(replaced["counters"]["accepted"], 0);
    assert_eq!(replaced["counters"]["samples"], 0);
    assert_eq!(replaced["counters"]["gaps"], 0);
    let zero_rejections = replaced["counters"]["rejected"]
        .as_object()
        .is_none_or(|m| m.values().all(|v| v == 0));
    assert!(zero_rejections, "{replaced}");
    let a = d.attitude("imu-1").await;
    assert_eq!(a["t_ns"], Value::Null);
    assert_eq!(a["samples"], 0);
    close(
        "reset attitude",
        nums::<4>(&a["quaternion"]),
        [0.0, 0.0, h, h],
        1e-15,
    );
    // The time history is reset too.
    d.get(&format!("/v1/streams/imu-1/attitude?t_ns={T0}"))
        .await
        .problem(422);

    // `null` members are absent members.
    let r = d
        .json(
            "PUT",
            "/v1/streams/imu-3",
            &json!({"max_rate": null, "body": null}),
        )
        .await;
    assert_eq!(r.ok(201)["config"], created["config"]);
    // A parameter on the media type is fine.
    let r = d
        .call(
            "PUT",
            "/v1/streams/imu-4",
            Some("application/json; charset=utf-8"),
            r#"{"integrator":"exp"}"#,
        )
        .await;
    assert_eq!(r.ok(201)["config"]["integrator"], "exp");
}

#[tokio::test]
async fn get_list_and_delete() {
    let d = Daemon::new();
    assert_eq!(d.get("/v1/streams").await.ok(200), json!({"streams": []}));
    let ids = ["b", "a.1", "C_2", "..", "-", "x".repeat(128).leak() as &str];
    let mut keys = Vec::new();
    for id in ids {
        let desc = d.put(id, &json!({})).await;
        assert_eq!(desc["id"], id);
        keys.push(desc["shm_key"].as_u64().unwrap());
    }
    keys.sort_unstable();
    keys.dedup();
    assert_eq!(keys.len(), ids.len(), "distinct shm keys");
    let list = d.get("/v1/streams").await.ok(200);
    let listed: Vec<&str> = list["streams"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["id"].as_str().unwrap())
        .collect();
    let mut sorted = ids.to_vec();
    sorted.sort_unstable();
    assert_eq!(listed, sorted);
    for s in list["streams"].as_array().unwrap() {
        assert_eq!(*s, d.describe(s["id"].as_str().unwrap()).await);
    }

    let r = d.call("DELETE", "/v1/streams/b", None, Body::empty()).await;
    assert_eq!(r.status, 204);
    assert!(r.body.is_empty());
    for path in [
        "/v1/streams/b",
        "/v1/streams/b/attitude",
        "/v1/streams/b/forces",
    ] {
        d.get(path).await.problem(404);
    }
    d.call("DELETE", "/v1/streams/b", None, Body::empty())
        .await
        .problem(404);
    d.post("b", &[(1, [0.0; 3])]).await.problem(404);
    d.json("PATCH", "/v1/streams/b/body", &json!({"mass": 2.0}))
        .await
        .problem(404);
    let list = d.get("/v1/streams").await.ok(200);
    assert_eq!(list["streams"].as_array().unwrap().len(), ids.len() - 1);
    // Re-creating after a delete is a create.
    d.json("PUT", "/v1/streams/b", &json!({})).await.ok(201);
}

#[tokio::test]
async fn patch_body_changes_the_body_and_keeps_the_attitude() {
    let d = Daemon::new();
    d.put(
        "s",
        &json!({"body": {"mass": 2.0, "point": [1.0, 0.0, 0.0], "point_velocity": [0.0, 1.0, 0.0]}}),
    )
    .await;
    let w = [0.2, -0.1, 0.4];
    d.post_ok("s", &[(T0, w), (T0 + 10 * MS, w), (T0 + 20 * MS, w)])
        .await;
    let before = d.observe("s").await;
    // (patch, the body afterwards)
    let cases = [
        (
            json!({"mass": 5.0}),
            json!({"mass": 5.0, "point": [1.0, 0.0, 0.0], "point_velocity": [0.0, 1.0, 0.0]}),
        ),
        (
            json!({"point": [0.0, 2.0, 0.0]}),
            json!({"mass": 5.0, "point": [0.0, 2.0, 0.0], "point_velocity": [0.0, 1.0, 0.0]}),
        ),
        (
            json!({"point_velocity": [3.0, 0.0, 0.0], "mass": 0.0}),
            json!({"mass": 0.0, "point": [0.0, 2.0, 0.0], "point_velocity": [3.0, 0.0, 0.0]}),
        ),
        (
            json!({}),
            json!({"mass": 0.0, "point": [0.0, 2.0, 0.0], "point_velocity": [3.0, 0.0, 0.0]}),
        ),
        (
            json!({"mass": 1.5, "point": [0.1, 0.2, 0.3], "point_velocity": [0.4, 0.5, 0.6]}),
            json!({"mass": 1.5, "point": [0.1, 0.2, 0.3], "point_velocity": [0.4, 0.5, 0.6]}),
        ),
    ];
    for (patch, body) in cases {
        let r = d.json("PATCH", "/v1/streams/s/body", &patch).await;
        let desc = r.ok(200);
        assert_eq!(desc["config"]["body"], body, "after {patch}");
        assert_eq!(desc, d.describe("s").await);
        let now = d.observe("s").await;
        assert_eq!(now.attitude, before.attitude, "attitude kept after {patch}");
        let mut a = now.description.clone();
        let mut b = before.description.clone();
        a["config"]["body"] = Value::Null;
        b["config"]["body"] = Value::Null;
        assert_eq!(a, b, "only the body changed after {patch}");
        // The history stays too.
        d.get(&format!("/v1/streams/s/attitude?t_ns={}", T0 + 10 * MS))
            .await
            .ok(200);
        let f = d.get("/v1/streams/s/forces").await.ok(200);
        assert_eq!(f["mass"], body["mass"]);
        assert_eq!(f["point"], body["point"]);
        assert_eq!(f["point_velocity"], body["point_velocity"]);
    }
    // Integration continues from the kept attitude.
    d.post_ok("s", &[(T0 + 30 * MS, w)]).await;
    assert_eq!(d.attitude("s").await["samples"], 4);
}

// ---------------------------------------------------------------------------
// Ids, configuration errors
// ---------------------------------------------------------------------------

/// Every route with an `{id}`: method, path suffix, content type, body.
fn id_routes() -> Vec<(&'static str, &'static str, Option<&'static str>, Vec<u8>)> {
    let samples = serde_json::to_vec(&samples_json(&[(1, [0.0; 3])])).unwrap();
    vec![
        ("PUT", "", Some(JSON), b"{}".to_vec()),
        ("GET", "", None, vec![]),
        ("DELETE", "", None, vec![]),
        ("PATCH", "/body", Some(JSON), br#"{"mass":1}"#.to_vec()),
        ("POST", "/samples", Some(JSON), samples),
        (
            "POST",
            "/samples",
            Some(PB),
            pb_batch(vec![1], vec![0.0; 3]),
        ),
        ("GET", "/attitude", None, vec![]),
        ("GET", "/attitude?t_ns=1", None, vec![]),
        ("GET", "/forces", None, vec![]),
        ("GET", "/ws", None, vec![]),
    ]
}

#[tokio::test]
async fn invalid_ids_are_400_on_every_route() {
    let d = Daemon::new();
    let long = "a".repeat(129);
    let bad = [
        long.as_str(),
        "a%20b",
        "%C3%A4",
        "a%2Fb",
        "a%00",
        "%FF",
        "a+b",
        "a:b",
        "a%3Fb",
        "%E2%82%AC",
    ];
    for id in bad {
        for (method, suffix, ct, body) in id_routes() {
            let path = format!("/v1/streams/{id}{suffix}");
            let r = d.call(method, &path, ct, body).await;
            r.problem(400);
        }
    }
    assert_eq!(d.get("/v1/streams").await.ok(200), json!({"streams": []}));
    // The empty id: `/v1/streams/` is no route; `/v1/streams//attitude`
    // has an id of length 0, which is not 1–128 characters.
    for (method, suffix, ct, body) in id_routes() {
        let r = d
            .call(method, &format!("/v1/streams/{suffix}"), ct, body)
            .await;
        let want = if suffix.is_empty() { 404 } else { 400 };
        assert_eq!(
            r.status,
            want,
            "{method} /v1/streams/{suffix}: {}",
            r.text()
        );
        check_problem_doc(&r);
    }
    d.call("PUT", "/v1/streams/", Some(JSON), "{}")
        .await
        .problem(404);
    // 128 characters of every allowed class are fine.
    let ok: String = "Az09._-".chars().cycle().take(128).collect();
    d.json("PUT", &format!("/v1/streams/{ok}"), &json!({}))
        .await
        .ok(201);
    d.attitude(&ok).await;
}

#[tokio::test]
async fn configuration_errors_are_422_and_shape_errors_400() {
    let d = Daemon::new();
    d.put("s", &json!({"integrator": "exp"})).await;
    d.post_ok("s", &[(T0, [0.1, 0.0, 0.0]), (T0 + MS, [0.1, 0.0, 0.0])])
        .await;
    // (content type, body, status)
    let cases: Vec<(Option<&str>, &str, u16)> = vec![
        (Some(JSON), r#"{"initial_attitude":[0,0,0,0]}"#, 422),
        (Some(JSON), r#"{"initial_attitude":[0,0,0,1e999]}"#, 422),
        (Some(JSON), r#"{"initial_attitude":[-1e999,0,0,1]}"#, 422),
        (Some(JSON), r#"{"max_rate":0}"#, 422),
        (Some(JSON), r#"{"max_rate":-1}"#, 422),
        (Some(JSON), r#"{"max_rate":1e999}"#, 422),
        (Some(JSON), r#"{"max_gap_s":0}"#, 422),
        (Some(JSON), r#"{"max_gap_s":-0.5}"#, 422),
        (Some(JSON), r#"{"history_s":-1}"#, 422),
        (Some(JSON), r#"{"body":{"mass":-1}}"#, 422),
        (Some(JSON), r#"{"body":{"mass":1e999}}"#, 422),
        (Some(JSON), r#"{"body":{"point":[0,1e999,0]}}"#, 422),
        (
            Some(JSON),
            r#"{"body":{"point_velocity":[-1e999,0,0]}}"#,
            422,
        ),
        (Some(JSON), r#"{"max_rte":1}"#, 400),
        (Some(JSON), r#"{"body":{"mas":1}}"#, 400),
        (Some(JSON), r#"{"shm_key":1}"#, 400),
        (Some(JSON), r#"{"initial_attitude":[0,0,1]}"#, 400),
        (Some(JSON), r#"{"initial_attitude":[0,0,0,1,0]}"#, 400),
        (Some(JSON), r#"{"initial_attitude":"identity"}"#, 400),
        (Some(JSON), r#"{"gyro_frame":"up"}"#, 400),
        (Some(JSON), r#"{"integrator":"rk4"}"#, 400),
        (Some(JSON), r#"{"max_rate":"fast"}"#, 400),
        (Some(JSON), r#"{"body":{"point":[0,0]}}"#, 400),
        (Some(JSON), r#"{"max_rate":1"#, 400),
        // Objects only where the contract has objects (serde would read a
        // struct from an array, positionally).
        (Some(JSON), "[]", 400),
        (Some(JSON), "[[0,0,1,0]]", 400),
        (Some(JSON), r#"{"body":[]}"#, 400),
        (Some(JSON), r#"{"body":[5.0]}"#, 400),
        (Some(JSON), "null", 400),
        (Some(JSON), "3", 400),
        (Some(JSON), "\u{0}", 400),
        (Some("text/plain"), "{}", 415),
        (Some(PB), "{}", 415),
        (None, "{}", 415),
    ];
    for (ct, body, status) in &cases {
        // On an existing stream: nothing changes.
        let before = d.observe("s").await;
        let r = d.call("PUT", "/v1/streams/s", *ct, *body).await;
        assert_eq!(r.status, *status, "PUT {body:?} as {ct:?}: {}", r.text());
        let p = r.problem(*status);
        if *status == 422 && !body.contains("1e999") {
            assert_eq!(p["title"], "Invalid stream configuration", "{body}: {p}");
        }
        assert_eq!(d.observe("s").await, before, "PUT {body} changed state");
        // On a new id: nothing is created.
        let r = d.call("PUT", "/v1/streams/fresh", *ct, *body).await;
        r.problem(*status);
        d.get("/v1/streams/fresh").await.problem(404);
    }
    // The same rules for PATCH .../body.
    let patches: Vec<(Option<&str>, &str, u16)> = vec![
        (Some(JSON), r#"{"mass":-1}"#, 422),
        (Some(JSON), r#"{"mass":1e999}"#, 422),
        (Some(JSON), r#"{"point":[1e999,0,0]}"#, 422),
        (Some(JSON), r#"{"mas":1}"#, 400),
        (Some(JSON), "[5.0]", 400),
        (Some(JSON), "[]", 400),
        (Some(JSON), "null", 400),
        (Some(JSON), r#"{"point":[1,2]}"#, 400),
        (Some(JSON), r#"{"mass":"heavy"}"#, 400),
        (Some(JSON), "", 400),
        (Some(JSON), "{", 400),
        (Some("text/plain"), r#"{"mass":1}"#, 415),
        (None, r#"{"mass":1}"#, 415),
    ];
    for (ct, body, status) in &patches {
        let before = d.observe("s").await;
        let r = d.call("PATCH", "/v1/streams/s/body", *ct, *body).await;
        r.problem(*status);
        assert_eq!(d.observe("s").await, before, "PATCH {body} changed state");
    }
}

// ---------------------------------------------------------------------------
// Samples
// ---------------------------------------------------------------------------

#[tokio::test]
async fn samples_json_and_protobuf_answer_accepted_t_ns_attitude() {
    let d = Daemon::new();
    d.put("j", &json!({"integrator": "exp"})).await;
    d.put("p", &json!({"integrator": "exp"})).await;
    let w = [0.3, -0.2, 0.1];
    let batch: Batch = (0..5).map(|k| (T0 + k * 10 * MS, w)).collect();
    let rj = d.post_ok("j", &batch).await;
    let rp = d
        .post_pb(
            "p",
            batch.iter().map(|s| s.0).collect(),
            batch.iter().flat_map(|s| s.1).collect(),
        )
        .await
        .ok(200);
    for r in [&rj, &rp] {
        assert_eq!(r["accepted"], 5, "{r}");
        assert_eq!(r["t_ns"], T0 + 40 * MS);
        let want = rotvec(scale3(0.04, w));
        close("attitude", nums::<4>(&r["attitude"]), want, 1e-13);
        let keys: Vec<&String> = r.as_object().unwrap().keys().collect();
        assert_eq!(keys, ["accepted", "attitude", "t_ns"]);
    }
    assert_eq!(rj, rp, "JSON and protobuf give the same answer");
    assert_eq!(d.attitude("j").await, d.attitude("p").await);
    // An empty batch is accepted and changes nothing.
    let before = d.observe("j").await;
    let r = d.post_ok("j", &[]).await;
    assert_eq!(r["accepted"], 0);
    assert_eq!(r["t_ns"], T0 + 40 * MS);
    assert_eq!(d.observe("j").await, before);
    let r = d.post_pb("p", vec![], vec![]).await.ok(200);
    assert_eq!(r["accepted"], 0);
    // An empty stream's empty batch: t_ns null.
    d.put("e", &json!({})).await;
    let r = d.post_ok("e", &[]).await;
    assert_eq!(
        r,
        json!({"accepted": 0, "t_ns": null, "attitude": [0.0, 0.0, 0.0, 1.0]})
    );
    // Other protobuf media type spellings and parameters.
    let r = d
        .call(
            "POST",
            "/v1/streams/p/samples",
            Some("application/x-protobuf; proto=orientd.v1.SampleBatch"),
            pb_batch(vec![T0 + 50 * MS], w.to_vec()),
        )
        .await;
    assert_eq!(r.ok(200)["accepted"], 1);
    let r = d
        .call(
            "POST",
            "/v1/streams/j/samples",
            Some("Application/JSON; charset=utf-8"),
            serde_json::to_vec(&samples_json(&[(T0 + 50 * MS, w)])).unwrap(),
        )
        .await;
    assert_eq!(r.ok(200)["accepted"], 1);
    // Exactly max_rate is not above it.
    d.put("m", &json!({"max_rate": 2.0})).await;
    d.post_ok("m", &[(1, [2.0, 0.0, 0.0]), (2, [0.0, -2.0, 0.0])])
        .await;
}

/// One rejected sample request: content type, body, status, `index` in the
/// problem (if the contract's "which sample" applies).
struct Reject {
    what: &'static str,
    ct: Option<&'static str>,
    body: Vec<u8>,
    status: u16,
    index: Option<u64>,
}

fn rj(what: &'static str, body: &str, status: u16, index: Option<u64>) -> Reject {
    Reject {
        what,
        ct: Some(JSON),
        body: body.as_bytes().to_vec(),
        status,
        index,
    }
}

fn rp(what: &'static str, t: Vec<u64>, g: Vec<f64>, status: u16, index: Option<u64>) -> Reject {
    Reject {
        what,
        ct: Some(PB),
        body: pb_batch(t, g),
        status,
        index,
    }
}

/// Sends each rejection to stream `id` and checks status, problem body and
/// that the stream (and the list of streams) is exactly as before.
async fn check_rejections(d: &Daemon, id: &str, cases: &[Reject]) {
    for c in cases {
        let before = d.observe(id).await;
        let r = d
            .call(
                "POST",
                &format!("/v1/streams/{id}/samples"),
                c.ct,
                c.body.clone(),
            )
            .await;
        assert_eq!(r.status, c.status, "{}: {}", c.what, r.text());
        let p = check_problem_doc(&r);
        if let Some(i) = c.index {
            assert_eq!(p["index"], i, "{}: {p}", c.what);
        }
        assert_eq!(d.observe(id).await, before, "{} changed the state", c.what);
    }
}

#[tokio::test]
async fn every_sample_rejection_has_its_status_and_changes_nothing() {
    let d = Daemon::new();
    d.put("s", &json!({"max_rate": 10.0})).await;
    // The last accepted sample is at t = 1000.
    d.post_ok("s", &[(900, [1.0, 0.0, 0.0]), (1000, [0.0, 1.0, 0.0])])
        .await;
    let g3 = |n: usize| vec![0.5; 3 * n];
    let cases = vec![
        // 400: malformed or wrong shape.
        rj("not JSON", "{", 400, None),
        rj("empty JSON body", "", 400, None),
        rj("no samples member", "{}", 400, None),
        rj("samples not an array", r#"{"samples":{}}"#, 400, None),
        rj(
            "two gyro components",
            r#"{"samples":[{"t_ns":2000,"gyro":[1,2]}]}"#,
            400,
            None,
        ),
        rj(
            "four gyro components",
            r#"{"samples":[{"t_ns":2000,"gyro":[1,2,3,4]}]}"#,
            400,
            None,
        ),
        rj(
            "gyro null",
            r#"{"samples":[{"t_ns":2000,"gyro":null}]}"#,
            400,
            None,
        ),
        rj(
            "t_ns missing",
            r#"{"samples":[{"gyro":[1,2,3]}]}"#,
            400,
            None,
        ),
        rj(
            "t_ns negative",
            r#"{"samples":[{"t_ns":-1,"gyro":[1,2,3]}]}"#,
            400,
            None,
        ),
        rj(
            "t_ns fractional",
            r#"{"samples":[{"t_ns":2000.5,"gyro":[1,2,3]}]}"#,
            400,
            None,
        ),
        rj(
            "t_ns a string",
            r#"{"samples":[{"t_ns":"2000","gyro":[1,2,3]}]}"#,
            400,
            None,
        ),
        rj(
            "t_ns above u64",
            r#"{"samples":[{"t_ns":18446744073709551616,"gyro":[1,2,3]}]}"#,
            400,
            None,
        ),
        rj(
            "gyro a string",
            r#"{"samples":[{"t_ns":2000,"gyro":["1",2,3]}]}"#,
            400,
            None,
        ),
        rj(
            "unknown sample member",
            r#"{"samples":[{"t_ns":2000,"gyro":[1,2,3],"x":1}]}"#,
            400,
            None,
        ),
        rj(
            "unknown top member",
            r#"{"samples":[],"stream":"s"}"#,
            400,
            None,
        ),
        rj(
            "valid then truncated",
            r#"{"samples":[{"t_ns":2000,"gyro":[1,2,3]},{"t_ns":3000,"gyro":[1,2"#,
            400,
            None,
        ),
        rj("trailing garbage", r#"{"samples":[]} x"#, 400, None),
        rj(
            "top level an array",
            r#"[[{"t_ns":2000,"gyro":[1,2,3]}]]"#,
            400,
            None,
        ),
        rj(
            "sample an array",
            r#"{"samples":[[2000,[1,2,3]]]}"#,
            400,
            None,
        ),
        rj(
            "duplicate member",
            r#"{"samples":[{"t_ns":2000,"t_ns":3000,"gyro":[1,2,3]}]}"#,
            400,
            None,
        ),
        rj("null", "null", 400, None),
        rp(
            "protobuf gyro too short",
            vec![2000, 3000],
            g3(2)[..5].to_vec(),
            400,
            None,
        ),
        rp("protobuf gyro too long", vec![2000], g3(2), 400, None),
        rp("protobuf gyro without t_ns", vec![], g3(1), 400, None),
        rp("protobuf t_ns without gyro", vec![2000], vec![], 400, None),
        Reject {
            what: "protobuf garbage",
            ct: Some(PB),
            body: vec![0xff, 0xff, 0xff, 0xff, 0x0f],
            status: 400,
            index: None,
        },
        Reject {
            what: "protobuf truncated",
            ct: Some(PB),
            body: pb_batch(vec![2000, 3000], g3(2))[..10].to_vec(),
            status: 400,
            index: None,
        },
        // 409: t_ns not increasing.
        rj(
            "equal to the last accepted",
            r#"{"samples":[{"t_ns":1000,"gyro":[0,0,0]}]}"#,
            409,
            Some(0),
        ),
        rj(
            "before the last accepted",
            r#"{"samples":[{"t_ns":5,"gyro":[0,0,0]}]}"#,
            409,
            Some(0),
        ),
        rj(
            "repeated in the batch",
            r#"{"samples":[{"t_ns":2000,"gyro":[0,0,0]},{"t_ns":2000,"gyro":[0,0,0]}]}"#,
            409,
            Some(1),
        ),
        rj(
            "decreasing in the batch",
            r#"{"samples":[{"t_ns":2000,"gyro":[0,0,0]},{"t_ns":3000,"gyro":[0,0,0]},{"t_ns":2500,"gyro":[0,0,0]}]}"#,
            409,
            Some(2),
        ),
        rp(
            "protobuf repeated",
            vec![2000, 3000, 3000],
            g3(3),
            409,
            Some(2),
        ),
        rp("protobuf before last", vec![999, 3000], g3(2), 409, Some(0)),
        // 415: other content types.
        Reject {
            what: "text/plain",
            ct: Some("text/plain"),
            body: br#"{"samples":[]}"#.to_vec(),
            status: 415,
            index: None,
        },
        Reject {
            what: "no content type",
            ct: None,
            body: br#"{"samples":[]}"#.to_vec(),
            status: 415,
            index: None,
        },
        Reject {
            what: "form",
            ct: Some("application/x-www-form-urlencoded"),
            body: b"samples=1".to_vec(),
            status: 415,
            index: None,
        },
        Reject {
            what: "json-like",
            ct: Some("application/jsonx"),
            body: br#"{"samples":[]}"#.to_vec(),
            status: 415,
            index: None,
        },
        Reject {
            what: "msgpack",
            ct: Some("application/msgpack"),
            body: vec![0x80],
            status: 415,
            index: None,
        },
        Reject {
            what: "garbage content type",
            ct: Some("json"),
            body: vec![],
            status: 415,
            index: None,
        },
        // 422: non-finite, above max_rate.
        rj(
            "1e999",
            r#"{"samples":[{"t_ns":2000,"gyro":[1e999,0,0]}]}"#,
            422,
            None,
        ),
        rj(
            "-1e999 in the 2nd sample",
            r#"{"samples":[{"t_ns":2000,"gyro":[0,0,0]},{"t_ns":3000,"gyro":[0,-1e999,0]}]}"#,
            422,
            None,
        ),
        rp(
            "protobuf NaN",
            vec![2000, 3000],
            vec![0.0, 0.0, 0.0, 0.0, f64::NAN, 0.0],
            422,
            Some(1),
        ),
        rp(
            "protobuf +inf",
            vec![2000],
            vec![f64::INFINITY, 0.0, 0.0],
            422,
            Some(0),
        ),
        rp(
            "protobuf -inf",
            vec![2000, 3000, 4000],
            {
                let mut g = g3(3);
                g[8] = f64::NEG_INFINITY;
                g
            },
            422,
            Some(2),
        ),
        rj(
            "one component above max_rate",
            r#"{"samples":[{"t_ns":2000,"gyro":[0,0,10.001]}]}"#,
            422,
            Some(0),
        ),
        rj(
            "norm above max_rate, components below",
            r#"{"samples":[{"t_ns":2000,"gyro":[1,1,1]},{"t_ns":3000,"gyro":[6,6,6]}]}"#,
            422,
            Some(1),
        ),
        rp(
            "protobuf above max_rate",
            vec![2000, 3000],
            vec![0.0, 0.0, 0.0, -8.0, 0.0, 6.1],
            422,
            Some(1),
        ),
    ];
    check_rejections(&d, "s", &cases).await;

    // A batch whose last sample is bad applies none of its good ones; and the
    // rejection counters count every sample of a rejected batch, by reason.
    let desc = d.describe("s").await;
    let rejected = &desc["counters"]["rejected"];
    assert_eq!(rejected["out_of_order"], 1 + 1 + 2 + 3 + 3 + 2, "{desc}");
    assert_eq!(rejected["non_finite"], 2 + 1 + 3, "{desc}");
    assert_eq!(rejected["rate_limit"], 1 + 2 + 2, "{desc}");
    assert_eq!(desc["counters"]["accepted"], 2);

    // The conflict's detail names both times, as in the contract's example.
    d.put("t", &json!({})).await;
    d.post_ok("t", &[(7, [0.0; 3])]).await;
    let p = d.post("t", &[(5, [0.0; 3])]).await.problem(409);
    assert!(
        p["detail"]
            .as_str()
            .unwrap()
            .contains("t_ns 5 is not after 7"),
        "{p}"
    );

    // Still 404 for an unknown stream, whatever the body's form.
    let unknown = [
        (
            Some(JSON),
            serde_json::to_vec(&samples_json(&[(1, [0.0; 3])])).unwrap(),
        ),
        (Some(PB), pb_batch(vec![1], vec![0.0; 3])),
    ];
    for (ct, body) in unknown {
        let r = d.call("POST", "/v1/streams/nope/samples", ct, body).await;
        r.problem(404);
    }
    d.get("/v1/streams/nope").await.problem(404);
}

#[tokio::test]
async fn bodies_over_the_limit_are_413() {
    let mut config = orientd::Config::for_tests();
    config.max_body_bytes = 4096;
    let d = Daemon::with(config);
    d.put("s", &json!({})).await;
    d.post_ok("s", &[(10, [0.0; 3])]).await;
    let n = 400; // ~ 11 kB of JSON, ~ 10 kB of protobuf
    let many: Batch = (0..n).map(|k| (100 + k, [0.125, 0.25, 0.5])).collect();
    let big_json = serde_json::to_vec(&samples_json(&many)).unwrap();
    let big_pb = pb_batch(
        many.iter().map(|s| s.0).collect(),
        many.iter().flat_map(|s| s.1).collect(),
    );
    assert!(big_json.len() > 4096 && big_pb.len() > 4096);
    let mut cases = vec![
        Reject {
            what: "JSON over the limit",
            ct: Some(JSON),
            body: big_json.clone(),
            status: 413,
            index: None,
        },
        Reject {
            what: "protobuf over the limit",
            ct: Some(PB),
            body: big_pb.clone(),
            status: 413,
            index: None,
        },
    ];
    // Just under the limit is fine (whitespace padding keeps it valid JSON).
    let small = serde_json::to_vec(&samples_json(&many[..10])).unwrap();
    let mut padded = small.clone();
    padded.resize(4096, b' ');
    cases.push(Reject {
        what: "padded to one past the limit",
        ct: Some(JSON),
        body: {
            let mut p = padded.clone();
            p.push(b' ');
            p
        },
        status: 413,
        index: None,
    });
    check_rejections(&d, "s", &cases).await;
    let r = d
        .call("POST", "/v1/streams/s/samples", Some(JSON), padded)
        .await;
    assert_eq!(r.ok(200)["accepted"], 10);

    // With a Content-Length header, and streamed in chunks without one.
    let before = d.observe("s").await;
    let req = axum::http::Request::builder()
        .method("POST")
        .uri("/v1/streams/s/samples")
        .header("content-type", JSON)
        .header("content-length", big_json.len().to_string())
        .body(Body::from(big_json.clone()))
        .unwrap();
    d.send(req).await.problem(413);
    let chunks: Vec<Result<Vec<u8>, std::io::Error>> =
        big_json.chunks(1000).map(|c| Ok(c.to_vec())).collect();
    let req = axum::http::Request::builder()
        .method("POST")
        .uri("/v1/streams/s/samples")
        .header("content-type", JSON)
        .body(Body::from_stream(futures_util::stream::iter(chunks)))
        .unwrap();
    d.send(req).await.problem(413);
    // The multi-stream route and PUT have the same limit.
    let multi = serde_json::to_vec(
        &json!({"batches": [{"stream": "s", "samples": samples_json(&many)["samples"]}]}),
    )
    .unwrap();
    d.call("POST", "/v1/samples", Some(JSON), multi)
        .await
        .problem(413);
    let mut put = b"{}".to_vec();
    put.resize(5000, b' ');
    d.call("PUT", "/v1/streams/s", Some(JSON), put)
        .await
        .problem(413);
    assert_eq!(d.observe("s").await, before);
}

#[tokio::test]
async fn more_than_100000_samples_is_413() {
    let d = Daemon::new();
    d.put("s", &json!({"max_gap_s": 10.0})).await;
    let t = |k: u64| T0 + k * MS;
    let json_body = |n: u64, first: u64| {
        let mut s = String::from(r#"{"samples":["#);
        for k in 0..n {
            if k > 0 {
                s.push(',');
            }
            s.push_str(&format!(r#"{{"t_ns":{},"gyro":[0,0,0.01]}}"#, t(first + k)));
        }
        s.push_str("]}");
        s.into_bytes()
    };
    let pb_body = |n: u64, first: u64| {
        pb_batch(
            (first..first + n).map(t).collect(),
            (0..n).flat_map(|_| [0.0, 0.0, 0.01]).collect(),
        )
    };
    let cases = vec![
        Reject {
            what: "100,001 JSON samples",
            ct: Some(JSON),
            body: json_body(100_001, 0),
            status: 413,
            index: None,
        },
        Reject {
            what: "100,001 protobuf samples",
            ct: Some(PB),
            body: pb_body(100_001, 0),
            status: 413,
            index: None,
        },
    ];
    check_rejections(&d, "s", &cases).await;
    // Exactly 100,000 is accepted, in either form.
    let r = d
        .call(
            "POST",
            "/v1/streams/s/samples",
            Some(JSON),
            json_body(100_000, 0),
        )
        .await;
    assert_eq!(r.ok(200)["accepted"], 100_000);
    let r = d
        .call(
            "POST",
            "/v1/streams/s/samples",
            Some(PB),
            pb_body(100_000, 100_000),
        )
        .await;
    assert_eq!(r.ok(200)["accepted"], 100_000);
    // The multi-stream route: more than 100,000 in one batch.
    d.put("u", &json!({})).await;
    let before = d.observe("u").await;
    let batch = |n: u64| {
        let v: Value = serde_json::from_slice(&json_body(n, 0)).unwrap();
        json!({"stream": "u", "samples": v["samples"]})
    };
    let r = d
        .json("POST", "/v1/samples", &json!({"batches": [batch(100_001)]}))
        .await;
    assert_eq!(r.status, 200, "{}", r.text());
    let out = r.json();
    assert_eq!(out["results"][0]["status"], 413, "{out}");
    assert_eq!(d.observe("u").await, before);
}

// ---------------------------------------------------------------------------
// Multi-stream batches
// ---------------------------------------------------------------------------

/// `POST /v1/samples` in both encodings: the same request, the same outcomes.
#[tokio::test]
async fn multi_stream_batches_are_each_atomic_and_reported_in_order() {
    for encoding in [JSON, PB] {
        let d = Daemon::new();
        d.put("a", &json!({"integrator": "exp"})).await;
        d.put("b", &json!({"integrator": "exp", "max_rate": 1.0}))
            .await;
        let w = [0.0, 0.0, 0.5];
        // (stream, samples, expected status of the batch)
        let batches: Vec<(&str, Batch, u16)> = vec![
            ("a", vec![(T0, w), (T0 + 10 * MS, w)], 200),
            ("nope", vec![(T0, w)], 404),
            // Not after a's first batch of this same request.
            ("a", vec![(T0 + 20 * MS, w), (T0 + 10 * MS, w)], 409),
            ("b", vec![(T0, w), (T0 + 10 * MS, [2.0, 0.0, 0.0])], 422),
            ("bad id", vec![(T0, w)], 400),
            ("", vec![(T0, w)], 400),
            ("b", vec![(T0, w), (T0 + 10 * MS, w)], 200),
            ("a", vec![(T0 + 30 * MS, w)], 200),
            ("a", vec![], 200),
        ];
        let body = if encoding == JSON {
            serde_json::to_vec(&json!({"batches": batches.iter().map(|(s, v, _)| {
                json!({"stream": s, "samples": samples_json(v)["samples"]})
            }).collect::<Vec<_>>()}))
            .unwrap()
        } else {
            orient_wire::pb::MultiBatch {
                batches: batches
                    .iter()
                    .map(|(s, v, _)| orient_wire::pb::StreamBatch {
                        stream: s.to_string(),
                        batch: Some(orient_wire::pb::SampleBatch {
                            t_ns: v.iter().map(|x| x.0).collect(),
                            gyro: v.iter().flat_map(|x| x.1).collect(),
                            ..Default::default()
                        }),
                    })
                    .collect(),
            }
            .encode_to_vec()
        };
        let r = d.call("POST", "/v1/samples", Some(encoding), body).await;
        let out = r.ok(200);
        let results = out["results"].as_array().expect("results");
        assert_eq!(results.len(), batches.len(), "{out}");
        for (res, (stream, v, status)) in results.iter().zip(&batches) {
            assert_eq!(res["stream"], *stream, "{encoding}: {res}");
            assert_eq!(res["status"], *status, "{encoding}: {res}");
            if *status == 200 {
                assert_eq!(res["accepted"], v.len(), "{res}");
                assert!(res["attitude"].is_array(), "{res}");
            } else {
                assert!(
                    res["title"].is_string() && res["detail"].is_string(),
                    "{res}"
                );
                assert!(res["type"].is_string(), "{res}");
            }
        }
        assert_eq!(results[2]["index"], 1, "{out}");
        assert_eq!(results[3]["index"], 1, "{out}");
        // Each batch atomic on its own: a has 3 samples (batches 1 and 8),
        // b has 2 (batch 7), "nope" was not created.
        let a = d.attitude("a").await;
        assert_eq!(a["samples"], 3);
        assert_eq!(a["t_ns"], T0 + 30 * MS);
        close(
            "a after two batches",
            nums::<4>(&a["quaternion"]),
            rotvec(scale3(0.03, w)),
            1e-13,
        );
        assert_eq!(results[7]["attitude"], a["quaternion"]);
        let b = d.attitude("b").await;
        assert_eq!(b["samples"], 2);
        close(
            "b",
            nums::<4>(&b["quaternion"]),
            rotvec(scale3(0.01, w)),
            1e-13,
        );
        d.get("/v1/streams/nope").await.problem(404);
        assert_eq!(
            d.describe("b").await["counters"]["rejected"]["rate_limit"],
            2
        );
    }
}

#[tokio::test]
async fn multi_stream_request_errors() {
    let d = Daemon::new();
    d.put("a", &json!({})).await;
    d.post_ok("a", &[(T0, [0.1, 0.0, 0.0])]).await;
    let before = d.observe("a").await;
    let cases: Vec<(Option<&str>, Vec<u8>, u16)> = vec![
        (Some(JSON), b"{".to_vec(), 400),
        (Some(JSON), b"{}".to_vec(), 400),
        (Some(JSON), br#"{"batches":[{"samples":[]}]}"#.to_vec(), 400),
        (Some(JSON), br#"[[["a",[]]]]"#.to_vec(), 400),
        (Some(JSON), br#"{"batches":[["a",[]]]}"#.to_vec(), 400),
        (
            Some(JSON),
            br#"{"batches":[{"stream":"a","samples":[[2000000000,[0,0,0]]]}]}"#.to_vec(),
            400,
        ),
        (
            Some(JSON),
            br#"{"batches":[{"stream":"a","samples":[],"x":1}]}"#.to_vec(),
            400,
        ),
        (
            Some(JSON),
            br#"{"batches":[{"stream":7,"samples":[]}]}"#.to_vec(),
            400,
        ),
        (
            Some(JSON),
            br#"{"batches":[{"stream":"a","samples":[{"t_ns":1}]}]}"#.to_vec(),
            400,
        ),
        (
            Some(JSON),
            br#"{"batches":[{"stream":"a","samples":[{"t_ns":2000000000,"gyro":[0,1e999,0]}]}]}"#
                .to_vec(),
            422,
        ),
        (Some(PB), vec![0x0a, 0xff, 0xff], 400),
        (Some("text/plain"), br#"{"batches":[]}"#.to_vec(), 415),
        (None, br#"{"batches":[]}"#.to_vec(), 415),
    ];
    for (ct, body, status) in cases {
        let r = d.call("POST", "/v1/samples", ct, body.clone()).await;
        r.problem(status);
        assert_eq!(
            d.observe("a").await,
            before,
            "{}",
            String::from_utf8_lossy(&body)
        );
    }
    // A protobuf batch of the wrong shape fails alone; NaN too.
    let m = orient_wire::pb::MultiBatch {
        batches: vec![
            orient_wire::pb::StreamBatch {
                stream: "a".into(),
                batch: Some(orient_wire::pb::SampleBatch {
                    t_ns: vec![T0 + MS, T0 + 2 * MS],
                    gyro: vec![0.0; 5],
                    ..Default::default()
                }),
            },
            orient_wire::pb::StreamBatch {
                stream: "a".into(),
                batch: Some(orient_wire::pb::SampleBatch {
                    t_ns: vec![T0 + MS],
                    gyro: vec![0.0, f64::NAN, 0.0],
                    ..Default::default()
                }),
            },
            orient_wire::pb::StreamBatch {
                stream: "a".into(),
                batch: None,
            },
        ],
    };
    let r = d
        .call("POST", "/v1/samples", Some(PB), m.encode_to_vec())
        .await;
    let out = r.ok(200);
    let statuses: Vec<&Value> = out["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| &r["status"])
        .collect();
    assert_eq!(statuses, [400, 422, 200], "{out}");
    assert_eq!(out["results"][2]["accepted"], 0);
    assert_eq!(d.observe("a").await, before);
    // No batches at all.
    let r = d.json("POST", "/v1/samples", &json!({"batches": []})).await;
    assert_eq!(r.ok(200), json!({"results": []}));
}

// ---------------------------------------------------------------------------
// Propagation semantics
// ---------------------------------------------------------------------------

#[tokio::test]
async fn the_first_sample_only_sets_the_clock() {
    let d = Daemon::new();
    let q0 = qnorm([0.1, -0.3, 0.2, 0.9]);
    for integrator in ["euler", "exp", "coning"] {
        for frame in ["body", "world"] {
            let id = format!("{integrator}-{frame}");
            d.put(
                &id,
                &json!({"initial_attitude": q0, "integrator": integrator, "gyro_frame": frame}),
            )
            .await;
            let r = d.post_ok(&id, &[(T0, [1.0, -2.0, 3.0])]).await;
            close(&id, nums::<4>(&r["attitude"]), q0, 1e-15);
            let a = d.attitude(&id).await;
            close(&id, nums::<4>(&a["quaternion"]), q0, 1e-15);
            assert_eq!(a["samples"], 1);
            assert_eq!(a["t_ns"], T0);
            let want_w = if frame == "body" {
                [1.0, -2.0, 3.0]
            } else {
                rotate(qconj(q0), [1.0, -2.0, 3.0])
            };
            close(&id, nums::<3>(&a["angular_velocity"]), want_w, 1e-14);
        }
    }
}

#[tokio::test]
async fn constant_rate_gives_the_closed_form_attitude() {
    let d = Daemon::new();
    let q0 = qnorm([0.2, 0.1, -0.4, 0.8]);
    let w = [0.4, -0.7, 1.1];
    let dt_s = 0.01;
    let n = 201u64; // 200 intervals: 2 s
    let samples: Batch = (0..n).map(|k| (T0 + k * 10 * MS, w)).collect();
    let total = dt_s * (n - 1) as f64;
    let wn = norm3(w);
    let axis = scale3(1.0 / wn, w);
    // euler: normalise(q ⊗ (½ω dt, 1)) = q ⊗ rotation by 2·atan(|ω| dt / 2).
    let euler_step = 2.0 * (0.5 * wn * dt_s).atan();
    for frame in ["body", "world"] {
        let compose = |inc: [f64; 4]| {
            if frame == "body" {
                qmul(q0, inc)
            } else {
                qmul(inc, q0)
            }
        };
        let exact = compose(rotvec(scale3(total, w)));
        let euler = compose(axis_angle(axis, euler_step * (n - 1) as f64));
        // (integrator, expected, tolerance, sent in how many batches)
        let cases = [
            ("exp", exact, 1e-12, 1),
            ("coning", exact, 1e-11, 1),
            ("euler", euler, 1e-12, 1),
            ("coning", exact, 1e-11, 7),
            ("exp", exact, 1e-12, 3),
        ];
        let mut answers = Vec::new();
        for (i, (integrator, want, tol, parts)) in cases.iter().enumerate() {
            let id = format!("{frame}-{i}");
            let desc = d
                .put(
                    &id,
                    &json!({"initial_attitude": q0, "integrator": integrator, "gyro_frame": frame}),
                )
                .await;
            assert_eq!(desc["config"]["integrator"], *integrator);
            assert_eq!(desc["config"]["gyro_frame"], frame);
            let chunk = samples.len().div_ceil(*parts);
            let mut last = Value::Null;
            for part in samples.chunks(chunk) {
                last = d.post_ok(&id, part).await;
            }
            let a = d.attitude(&id).await;
            assert_eq!(a["samples"], n);
            assert_eq!(a["t_ns"], T0 + (n - 1) * 10 * MS);
            assert_eq!(a["quaternion"], last["attitude"]);
            let q = nums::<4>(&a["quaternion"]);
            close(&format!("{id} {integrator}"), q, *want, *tol);
            let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
            assert!((norm - 1.0).abs() < 1e-14, "{id}: |q| = {norm}");
            let want_w = if frame == "body" {
                w
            } else {
                rotate(qconj(q), w)
            };
            close(&id, nums::<3>(&a["angular_velocity"]), want_w, 1e-12);
            answers.push(q);
        }
        // coning equals exp to 1e-12 for a constant rate.
        close(
            &format!("{frame}: coning vs exp"),
            answers[1],
            answers[0],
            1e-12,
        );
        // Body and world differ for this q0 (the frame really is used).
        let other = if frame == "body" {
            qmul(rotvec(scale3(total, w)), q0)
        } else {
            qmul(q0, rotvec(scale3(total, w)))
        };
        let diff = answers[0]
            .iter()
            .zip(&other)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(diff > 1e-2, "{frame}: body and world frames agree?");
    }
}

#[tokio::test]
async fn a_gap_longer_than_max_gap_s_is_held_and_counted() {
    let d = Daemon::new();
    let q0 = qnorm([0.0, 0.3, 0.0, 1.0]);
    let w = [0.2, 0.5, -0.3];
    for integrator in ["exp", "coning", "euler"] {
        let id = format!("gap-{integrator}");
        d.put(
            &id,
            &json!({"initial_attitude": q0, "integrator": integrator, "max_gap_s": 0.5}),
        )
        .await;
        // Intervals: 0.1, 0.1, 0.5 (= max_gap_s: integrated), 1.3 (a gap:
        // held), 0.1, 0.1 → 0.9 s integrated in 5 intervals.
        let times_ms = [0u64, 100, 200, 700, 2000, 2100, 2200];
        let samples: Batch = times_ms.iter().map(|&t| (T0 + t * MS, w)).collect();
        // In two requests, the gap between them.
        d.post_ok(&id, &samples[..4]).await;
        let held = d.attitude(&id).await;
        let r = d.post_ok(&id, &samples[4..5]).await;
        assert_eq!(
            r["attitude"], held["quaternion"],
            "{id}: held across the gap"
        );
        d.post_ok(&id, &samples[5..]).await;
        let a = d.attitude(&id).await;
        let desc = d.describe(&id).await;
        assert_eq!(desc["counters"]["gaps"], 1, "{desc}");
        assert_eq!(desc["counters"]["accepted"], 7, "{desc}");
        assert_eq!(a["samples"], 7);
        let want = if integrator == "euler" {
            let wn = norm3(w);
            let step = |dt: f64| 2.0 * (0.5 * wn * dt).atan();
            let angle = 4.0 * step(0.1) + step(0.5);
            qmul(q0, axis_angle(scale3(1.0 / wn, w), angle))
        } else {
            qmul(q0, rotvec(scale3(0.9, w)))
        };
        close(&id, nums::<4>(&a["quaternion"]), want, 1e-12);
    }
    // A gap inside one batch counts as well; two gaps count twice.
    d.put("g2", &json!({"max_gap_s": 0.01, "integrator": "exp"}))
        .await;
    d.post_ok(
        "g2",
        &[
            (T0, w),
            (T0 + 20 * MS, w),
            (T0 + 25 * MS, w),
            (T0 + 50 * MS, w),
        ],
    )
    .await;
    assert_eq!(d.describe("g2").await["counters"]["gaps"], 2);
    close(
        "g2",
        nums::<4>(&d.attitude("g2").await["quaternion"]),
        rotvec(scale3(0.005, w)),
        1e-13,
    );
}

// ---------------------------------------------------------------------------
// Reading: the attitude document and time queries
// ---------------------------------------------------------------------------

#[tokio::test]
async fn attitude_document_follows_the_conventions() {
    let d = Daemon::new();
    // Before the first sample.
    d.put("s", &json!({})).await;
    let a = d.attitude("s").await;
    assert_eq!(
        a,
        json!({"t_ns": null, "quaternion": [0.0, 0.0, 0.0, 1.0],
               "matrix": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
               "euler": {"roll": 0.0, "pitch": 0.0, "yaw": 0.0},
               "angular_velocity": [0.0, 0.0, 0.0], "samples": 0,
               // v1.1: a gyro stream's bias is the configured one, not estimated.
               "gyro_bias": [0.0, 0.0, 0.0], "gyro_bias_sigma": null, "rest": false,
               "mag_disturbed": false, "orientation_covariance": null})
    );
    // 90° about z: the body x axis points along world y.
    let h = std::f64::consts::FRAC_1_SQRT_2;
    d.put("z90", &json!({"initial_attitude": [0.0, 0.0, h, h]}))
        .await;
    let a = d.attitude("z90").await;
    close_m(
        "z90 matrix",
        mat(&a["matrix"]),
        [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
        1e-15,
    );
    let e = &a["euler"];
    close(
        "z90 euler",
        [
            e["roll"].as_f64().unwrap(),
            e["pitch"].as_f64().unwrap(),
            e["yaw"].as_f64().unwrap(),
        ],
        [0.0, 0.0, std::f64::consts::FRAC_PI_2],
        1e-15,
    );
    // (roll, pitch, yaw) → q = qz(yaw) ⊗ qy(pitch) ⊗ qx(roll), built here.
    let angles = [
        (0.3, -0.4, 1.1),
        (-2.5, 1.2, -3.0),
        (1.0, 0.0, 0.0),
        (0.0, 1.0, 0.0),
        (0.0, 0.0, 1.0),
        (0.7, -1.5, 2.9),
        (3.1, 0.2, -0.1),
    ];
    for (i, (roll, pitch, yaw)) in angles.into_iter().enumerate() {
        let q = qmul(
            qmul(
                axis_angle([0.0, 0.0, 1.0], yaw),
                axis_angle([0.0, 1.0, 0.0], pitch),
            ),
            axis_angle([1.0, 0.0, 0.0], roll),
        );
        let id = format!("e{i}");
        d.put(&id, &json!({"initial_attitude": q})).await;
        let w = [0.3, -0.2, 0.6];
        d.post_ok(&id, &[(T0, w)]).await;
        let a = d.attitude(&id).await;
        assert_eq!(a["t_ns"], T0);
        assert_eq!(a["samples"], 1);
        let got_q = nums::<4>(&a["quaternion"]);
        close(&id, got_q, q, 1e-15);
        let m = mat(&a["matrix"]);
        let want_m = matrix_of(q);
        close_m(&format!("{id} matrix = R(q)"), m, want_m, 1e-15);
        let by_angles = matmul(matmul(rz(yaw), ry(pitch)), rx(roll));
        close_m(&format!("{id} R = Rz Ry Rx"), m, by_angles, 1e-14);
        // v_world = R · v_body.
        let v = [0.3, -1.7, 2.2];
        close(&id, matvec(m, v), rotate(q, v), 1e-14);
        let e = &a["euler"];
        let got = [
            e["roll"].as_f64().unwrap(),
            e["pitch"].as_f64().unwrap(),
            e["yaw"].as_f64().unwrap(),
        ];
        close(&format!("{id} euler"), got, [roll, pitch, yaw], 1e-12);
        assert!(got[1].abs() <= std::f64::consts::FRAC_PI_2);
        close_m(
            &format!("{id} Rz(yaw) Ry(pitch) Rx(roll) of the answer"),
            matmul(matmul(rz(got[2]), ry(got[1])), rx(got[0])),
            m,
            1e-12,
        );
        close(&id, nums::<3>(&a["angular_velocity"]), w, 0.0);
    }
    // Pitch stays in [−π/2, π/2] for a rotation beyond it: 2 rad about y.
    d.put(
        "beyond",
        &json!({"initial_attitude": axis_angle([0.0, 1.0, 0.0], 2.0)}),
    )
    .await;
    let a = d.attitude("beyond").await;
    let e = &a["euler"];
    let got = [
        e["roll"].as_f64().unwrap(),
        e["pitch"].as_f64().unwrap(),
        e["yaw"].as_f64().unwrap(),
    ];
    close(
        "beyond pitch",
        [got[1]],
        [std::f64::consts::PI - 2.0],
        1e-12,
    );
    close_m(
        "beyond",
        matmul(matmul(rz(got[2]), ry(got[1])), rx(got[0])),
        mat(&a["matrix"]),
        1e-12,
    );
    // Gimbal lock (pitch = ±π/2): roll and yaw are not separable, but the
    // angles still give R back.
    for (k, (roll, pitch, yaw)) in [
        (0.3, std::f64::consts::FRAC_PI_2, 0.2),
        (-1.0, -std::f64::consts::FRAC_PI_2, 2.0),
    ]
    .into_iter()
    .enumerate()
    {
        let q = qmul(
            qmul(
                axis_angle([0.0, 0.0, 1.0], yaw),
                axis_angle([0.0, 1.0, 0.0], pitch),
            ),
            axis_angle([1.0, 0.0, 0.0], roll),
        );
        let id = format!("lock{k}");
        d.put(&id, &json!({"initial_attitude": q})).await;
        let a = d.attitude(&id).await;
        let e = &a["euler"];
        let got = [
            e["roll"].as_f64().unwrap(),
            e["pitch"].as_f64().unwrap(),
            e["yaw"].as_f64().unwrap(),
        ];
        close(&id, [got[1]], [pitch], 1e-7);
        assert!(got[1].abs() <= std::f64::consts::FRAC_PI_2, "{id}: {got:?}");
        close_m(
            &id,
            matmul(matmul(rz(got[2]), ry(got[1])), rx(got[0])),
            mat(&a["matrix"]),
            1e-12,
        );
        close_m(&id, mat(&a["matrix"]), matrix_of(q), 1e-15);
    }
}

#[tokio::test]
async fn time_queries_are_exact_at_samples_and_slerp_between() {
    let d = Daemon::new();
    d.put("s", &json!({"history_s": 0.05})).await;
    // Rate ramp so that consecutive attitudes differ in axis.
    let mut answers = Vec::new();
    let times: Vec<u64> = (0..30).map(|k| T0 + k * 7 * MS).collect();
    for (k, &t) in times.iter().enumerate() {
        let kf = k as f64;
        let w = [0.5 + 0.1 * kf, -0.3 * kf.sin(), 0.8];
        let r = d.post_ok("s", &[(t, w)]).await;
        answers.push((t, nums::<4>(&r["attitude"]), w));
    }
    let newest = *times.last().unwrap();
    // Exact at each kept sample time (the newest 50 ms: 8 samples at least).
    for &(t, q, w) in answers.iter().rev().take(8) {
        let a = d
            .get(&format!("/v1/streams/s/attitude?t_ns={t}"))
            .await
            .ok(200);
        assert_eq!(a["t_ns"], t);
        close(&format!("at {t}"), nums::<4>(&a["quaternion"]), q, 0.0);
        close_m(
            &format!("matrix at {t}"),
            mat(&a["matrix"]),
            matrix_of(q),
            1e-15,
        );
        close(
            &format!("rate at {t}"),
            nums::<3>(&a["angular_velocity"]),
            w,
            1e-15,
        );
    }
    // Between two samples: slerp.
    for (i, f) in [(25usize, 0.5), (27, 0.25), (28, 0.9)] {
        let (t_lo, q_lo, _) = answers[i];
        let (t_hi, q_hi, _) = answers[i + 1];
        let t = t_lo + ((t_hi - t_lo) as f64 * f) as u64;
        let f = (t - t_lo) as f64 / (t_hi - t_lo) as f64;
        let a = d
            .get(&format!("/v1/streams/s/attitude?t_ns={t}"))
            .await
            .ok(200);
        assert_eq!(a["t_ns"], t);
        let q = nums::<4>(&a["quaternion"]);
        close(&format!("slerp at {t}"), q, slerp(q_lo, q_hi, f), 1e-14);
        close_m(
            &format!("matrix at {t}"),
            mat(&a["matrix"]),
            matrix_of(q),
            1e-14,
        );
    }
    // The oldest time that history_s promises is inside the kept range.
    let edge = newest - 50 * MS;
    d.get(&format!("/v1/streams/s/attitude?t_ns={edge}"))
        .await
        .ok(200);
    // Outside: 422 with the range.
    for t in [newest + 1, T0, 0, u64::MAX, edge - 8 * MS] {
        let r = d.get(&format!("/v1/streams/s/attitude?t_ns={t}")).await;
        let p = r.problem(422);
        let range = &p["range"];
        let (lo, hi) = (
            range["oldest_t_ns"].as_u64().expect("oldest_t_ns"),
            range["newest_t_ns"].as_u64().expect("newest_t_ns"),
        );
        assert_eq!(hi, newest, "{p}");
        assert!(lo <= edge && lo > T0, "{p}");
        assert!(t < lo || t > hi, "{p}");
    }
    // Malformed queries: 400.
    for q in [
        "t_ns=abc",
        "t_ns=-1",
        "t_ns=1.5",
        "t_ns=18446744073709551616",
        "t_ns=1&t_ns=2",
    ] {
        d.get(&format!("/v1/streams/s/attitude?{q}"))
            .await
            .problem(400);
    }
    // No sample yet: 422 for any time.
    d.put("empty", &json!({})).await;
    d.get("/v1/streams/empty/attitude?t_ns=5")
        .await
        .problem(422);
    d.get("/v1/streams/nope/attitude?t_ns=5").await.problem(404);
}

// ---------------------------------------------------------------------------
// Forces
// ---------------------------------------------------------------------------

#[tokio::test]
async fn fictitious_forces_on_a_rate_ramp() {
    let d = Daemon::new();
    let m = 2.5;
    let r = [0.3, -0.2, 0.5];
    let v = [0.1, 0.4, -0.3];
    let q0 = qnorm([0.3, -0.1, 0.5, 0.8]);
    d.put(
        "f",
        &json!({"initial_attitude": q0, "body": {"mass": m, "point": r, "point_velocity": v}}),
    )
    .await;
    // Before any sample: ω = α = 0, so every force is zero.
    let f = d.get("/v1/streams/f/forces").await.ok(200);
    assert_eq!(f["t_ns"], Value::Null);
    for frame in ["body", "world"] {
        for k in ["centrifugal", "coriolis", "euler", "total"] {
            close(k, nums::<3>(&f[frame][k]), [0.0; 3], 0.0);
        }
    }
    // ω(t) = ω0 + a·t, 100 Hz.
    let w0 = [0.1, 0.2, -0.3];
    let acc = [0.5, -0.3, 0.2];
    let rate = |t: f64| add3(w0, scale3(t, acc));
    // One sample: α is zero until there are two.
    d.post_ok("f", &[(T0, rate(0.0))]).await;
    let f = d.get("/v1/streams/f/forces").await.ok(200);
    close(
        "α after one sample",
        nums::<3>(&f["angular_acceleration"]),
        [0.0; 3],
        0.0,
    );
    let samples: Batch = (1..=50)
        .map(|k| (T0 + k * 10 * MS, rate(k as f64 * 0.01)))
        .collect();
    d.post_ok("f", &samples).await;
    let f = d.get("/v1/streams/f/forces").await.ok(200);
    let att = d.attitude("f").await;
    let w = rate(0.5);
    assert_eq!(f["t_ns"], T0 + 500 * MS);
    assert_eq!(f["mass"], m);
    close("point", nums::<3>(&f["point"]), r, 0.0);
    close("point_velocity", nums::<3>(&f["point_velocity"]), v, 0.0);
    close("ω", nums::<3>(&f["angular_velocity"]), w, 1e-15);
    close("α", nums::<3>(&f["angular_acceleration"]), acc, 1e-9);
    let centrifugal = scale3(-m, cross(w, cross(w, r)));
    let coriolis = scale3(-2.0 * m, cross(w, v));
    let euler = scale3(-m, cross(acc, r));
    let total = add3(add3(centrifugal, coriolis), euler);
    let body = &f["body"];
    close(
        "centrifugal",
        nums::<3>(&body["centrifugal"]),
        centrifugal,
        1e-14,
    );
    close("coriolis", nums::<3>(&body["coriolis"]), coriolis, 1e-14);
    close("euler", nums::<3>(&body["euler"]), euler, 1e-8);
    close("total", nums::<3>(&body["total"]), total, 1e-8);
    let rm = matrix_of(nums::<4>(&att["quaternion"]));
    close_m("R", mat(&att["matrix"]), rm, 1e-15);
    for (k, want) in [
        ("centrifugal", centrifugal),
        ("coriolis", coriolis),
        ("euler", euler),
        ("total", total),
    ] {
        close(
            &format!("world {k}"),
            nums::<3>(&f["world"][k]),
            matvec(rm, want),
            1e-8,
        );
    }
    // A new body applies at once; the rate and attitude stay.
    d.json(
        "PATCH",
        "/v1/streams/f/body",
        &json!({"mass": 1.0, "point_velocity": [0.0, 0.0, 0.0]}),
    )
    .await
    .ok(200);
    let g = d.get("/v1/streams/f/forces").await.ok(200);
    close(
        "coriolis at rest",
        nums::<3>(&g["body"]["coriolis"]),
        [0.0; 3],
        0.0,
    );
    close(
        "centrifugal for 1 kg",
        nums::<3>(&g["body"]["centrifugal"]),
        scale3(-1.0, cross(w, cross(w, r))),
        1e-14,
    );
    assert_eq!(d.attitude("f").await, att);
}

// ---------------------------------------------------------------------------
// Security
// ---------------------------------------------------------------------------

const READER: &str = "reader-secret-0123456789";
const WRITER: &str = "writer-secret-0123456789";
const ADMIN: &str = "admin-secret-0123456789";
const HASHED: &str = "hashed-reader-secret-0123456789";
const ALL: &str = "all-scopes-secret-0123456789";

fn auth_daemon() -> Daemon {
    use sha2::Digest;
    let digest = hex::encode(sha2::Sha256::digest(HASHED.as_bytes()));
    let toml = format!(
        "[[token]]\nname = \"r\"\ntoken = \"{READER}\"\nscopes = [\"read\"]\n\
         [[token]]\nname = \"w\"\ntoken = \"{WRITER}\"\nscopes = [\"write\"]\n\
         [[token]]\nname = \"a\"\ntoken = \"{ADMIN}\"\nscopes = [\"admin\"]\n\
         [[token]]\nname = \"h\"\nsha256 = \"{digest}\"\nscopes = [\"read\"]\n\
         [[token]]\nname = \"all\"\ntoken = \"{ALL}\"\nscopes = [\"read\", \"write\", \"admin\"]\n"
    );
    let mut config = orientd::Config::for_tests();
    config.auth = Some(orientd::auth::AuthTable::parse(&toml).expect("auth table"));
    Daemon::with(config)
}

#[tokio::test]
async fn auth_scopes_per_route() {
    let mut d = auth_daemon();
    d.token = Some(ALL.into());
    d.put("s", &json!({})).await;
    d.post_ok("s", &[(T0, [0.1, 0.0, 0.0])]).await;
    d.token = None;
    let sample = |t: u64| serde_json::to_vec(&samples_json(&[(t, [0.1, 0.0, 0.0])])).unwrap();
    let multi = |t: u64| {
        serde_json::to_vec(&json!({"batches": [{"stream": "s", "samples": samples_json(&[(t, [0.1, 0.0, 0.0])])["samples"]}]})).unwrap()
    };
    let routes: Vec<AuthCase> = vec![
        ("GET", "/healthz", None, vec![], None),
        ("GET", "/readyz", None, vec![], None),
        ("GET", "/metrics", None, vec![], Some("read")),
        ("GET", "/v1/streams", None, vec![], Some("read")),
        ("GET", "/v1/streams/s", None, vec![], Some("read")),
        ("GET", "/v1/streams/s/attitude", None, vec![], Some("read")),
        (
            "GET",
            "/v1/streams/s/attitude?t_ns=1000000000",
            None,
            vec![],
            Some("read"),
        ),
        ("GET", "/v1/streams/s/forces", None, vec![], Some("read")),
        ("GET", "/v1/streams/s/ws", None, vec![], Some("read")),
        ("GET", "/v1/streams/nope", None, vec![], Some("read")),
        ("GET", "/", None, vec![], None),
        ("GET", "/dashboard/app.js", None, vec![], None),
        ("GET", "/v1/dashboard/streams", None, vec![], Some("read")),
        ("GET", "/v1/dashboard/health", None, vec![], Some("read")),
        (
            "POST",
            "/v1/streams/s/samples",
            Some(JSON),
            sample(T0 + MS),
            Some("write"),
        ),
        (
            "POST",
            "/v1/samples",
            Some(JSON),
            multi(T0 + 2 * MS),
            Some("write"),
        ),
        (
            "POST",
            "/v1/streams/nope/samples",
            Some(JSON),
            sample(T0),
            Some("write"),
        ),
        (
            "PUT",
            "/v1/streams/t",
            Some(JSON),
            b"{}".to_vec(),
            Some("admin"),
        ),
        (
            "PATCH",
            "/v1/streams/s/body",
            Some(JSON),
            br#"{"mass":2}"#.to_vec(),
            Some("admin"),
        ),
        ("DELETE", "/v1/streams/t", None, vec![], Some("admin")),
    ];
    let tokens: [(Option<&str>, Option<&str>); 8] = [
        (None, None),
        (Some("not-a-token"), None),
        (Some(""), None),
        (Some(READER), Some("read")),
        (Some(HASHED), Some("read")),
        (Some(WRITER), Some("write")),
        (Some(ADMIN), Some("admin")),
        (Some(&HASHED[..HASHED.len() - 1]), None),
    ];
    for (method, path, ct, body, scope) in &routes {
        for (token, has) in &tokens {
            d.token = token.map(str::to_string);
            let before = observe_all(&d).await;
            let r = d.call(method, path, *ct, body.clone()).await;
            let want = match (scope, token, has) {
                (None, _, _) => None,
                (Some(_), None, _) | (Some(_), Some(_), None) => Some(401),
                (Some(s), Some(_), Some(h)) if s != h => Some(403),
                _ => None,
            };
            match want {
                Some(status) => {
                    let p = r.problem(status);
                    if status == 401 {
                        let www = r
                            .headers
                            .get("www-authenticate")
                            .map(|v| v.to_str().unwrap());
                        assert_eq!(www, Some("Bearer"), "{method} {path}");
                    }
                    assert!(p["detail"].is_string());
                    let after = observe_all(&d).await;
                    assert_eq!(
                        after, before,
                        "{method} {path} with {token:?} changed state"
                    );
                }
                None => {
                    assert!(
                        r.status != 401 && r.status != 403,
                        "{method} {path} with {token:?}: {} {}",
                        r.status,
                        r.text()
                    );
                }
            }
        }
    }
    // What the allowed calls did: t created then deleted, s got 2 samples
    // and a new mass.
    d.token = Some(READER.into());
    let desc = d.describe("s").await;
    assert_eq!(desc["counters"]["accepted"], 3, "{desc}");
    assert_eq!(desc["config"]["body"]["mass"], 2.0);
    d.get("/v1/streams/t").await.problem(404);
    // The scheme is case-insensitive and may be followed by several spaces
    // (RFC 9110 §11.1, RFC 6750 §2.1).
    for ok in [format!("bearer {READER}"), format!("BEARER  {READER}")] {
        let req = axum::http::Request::builder()
            .uri("/v1/streams")
            .header("authorization", ok.clone())
            .body(Body::empty())
            .unwrap();
        assert_eq!(d.send(req).await.status, 200, "{ok}");
    }
    // A token is matched whole, and case matters in the secret.
    for bad in [
        format!("Bearer {READER}x"),
        format!("Bearer {READER} x"),
        format!("bearer{READER}"),
        READER.to_string(),
        format!("Basic {READER}"),
        format!("Bearer {}", READER.to_uppercase()),
    ] {
        let req = axum::http::Request::builder()
            .uri("/v1/streams")
            .header("authorization", bad.clone())
            .body(Body::empty())
            .unwrap();
        d.send(req).await.problem(401);
    }
}

/// Every stream's observable state, read with the all-scopes token.
async fn observe_all(d: &Daemon) -> Vec<Observed> {
    let peek = d.as_token(Some(ALL));
    let list = peek.get("/v1/streams").await.ok(200);
    let mut out = Vec::new();
    for s in list["streams"].as_array().unwrap() {
        out.push(peek.observe(s["id"].as_str().unwrap()).await);
    }
    out
}

// ---------------------------------------------------------------------------
// Metrics, health, routing errors
// ---------------------------------------------------------------------------

fn metric(text: &str, name_and_labels: &str) -> Option<f64> {
    text.lines()
        .find_map(|l| l.strip_prefix(name_and_labels)?.strip_prefix(' '))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
}

#[tokio::test]
async fn metrics_count_accepted_and_rejected_by_reason() {
    let d = Daemon::new();
    d.put("s", &json!({"max_rate": 1.0})).await;
    d.post_ok("s", &[(10, [0.1; 3]), (20, [0.1; 3]), (30, [0.1; 3])])
        .await;
    d.post_pb("s", vec![40, 50], vec![0.1; 6]).await.ok(200);
    d.post("s", &[(60, [0.0; 3]), (55, [0.0; 3])])
        .await
        .problem(409);
    d.post("s", &[(60, [2.0, 0.0, 0.0])]).await.problem(422);
    d.post_pb("s", vec![60], vec![f64::NAN, 0.0, 0.0])
        .await
        .problem(422);
    d.call("POST", "/v1/streams/s/samples", Some(JSON), "{")
        .await
        .problem(400);
    d.call("POST", "/v1/streams/s/samples", Some("text/csv"), "1,2")
        .await
        .problem(415);
    d.post("nope", &[(1, [0.0; 3])]).await.problem(404);
    let r = d.get("/metrics").await;
    assert_eq!(r.status, 200);
    let ct = r.content_type().to_string();
    assert!(
        ct.starts_with("text/plain") || ct.starts_with("application/openmetrics-text"),
        "{ct}"
    );
    let text = r.text();
    assert_eq!(
        metric(&text, r#"orientd_samples_accepted_total{transport="http"}"#),
        Some(5.0),
        "{text}"
    );
    for (reason, n) in [
        ("out_of_order", Some(2.0)),
        ("rate_limit", Some(1.0)),
        ("non_finite", Some(1.0)),
        ("malformed", None),
        ("content_type", None),
        ("unknown_stream", None),
    ] {
        let got = metric(
            &text,
            &format!(r#"orientd_samples_rejected_total{{transport="http",reason="{reason}"}}"#),
        );
        match n {
            Some(n) => assert_eq!(got, Some(n), "{reason}: {text}"),
            None => assert!(got.is_some_and(|v| v >= 1.0), "{reason}: {text}"),
        }
    }
    assert_eq!(metric(&text, "orientd_streams"), Some(1.0), "{text}");
    // Health.
    let r = d.get("/healthz").await;
    assert_eq!(r.status, 200);
    let r = d.get("/readyz").await;
    assert_eq!(r.status, 200);
}

#[tokio::test]
async fn unknown_routes_and_wrong_methods_are_problems() {
    let d = Daemon::new();
    d.put("s", &json!({})).await;
    let cases = [
        ("GET", "/index.html", 404),
        ("POST", "/", 405),
        ("GET", "/dashboard", 404),
        ("GET", "/dashboard/vendor/three.core.js", 404),
        ("GET", "/nope", 404),
        ("GET", "/v1", 404),
        ("GET", "/v2/streams", 404),
        ("GET", "/v1/streams/s/nope", 404),
        ("GET", "/v1/streams/s/attitude/x", 404),
        ("GET", "/v1/streams/s/body", 405),
        ("POST", "/v1/streams", 405),
        ("DELETE", "/v1/streams", 405),
        ("POST", "/v1/streams/s", 405),
        ("GET", "/v1/samples", 405),
        ("PUT", "/v1/samples", 405),
        ("GET", "/v1/streams/s/samples", 405),
        ("PUT", "/v1/streams/s/attitude", 405),
        ("POST", "/v1/streams/s/forces", 405),
        ("DELETE", "/v1/streams/s/ws", 405),
        ("POST", "/healthz", 405),
        ("DELETE", "/metrics", 405),
        ("PUT", "/v1/streams/s/body", 405),
    ];
    let before = d.observe("s").await;
    for (method, path, status) in cases {
        let r = d.call(method, path, Some(JSON), "{}").await;
        assert_eq!(r.status, status, "{method} {path}: {}", r.text());
        check_problem_doc(&r);
        if status == 405 {
            assert!(
                r.headers.get("allow").is_some(),
                "{method} {path}: 405 without Allow"
            );
        }
    }
    assert_eq!(d.observe("s").await, before);
}

// ---------------------------------------------------------------------------
// Regressions
// ---------------------------------------------------------------------------

/// serde reads a struct from a JSON array (fields by position): `PUT []` reset
/// a stream to the defaults and `[[t, [x, y, z]]]` was taken as samples.
#[tokio::test]
async fn regression_array_bodies_are_not_read_as_objects() {
    let d = Daemon::new();
    d.put("s", &json!({"integrator": "exp", "max_rate": 5.0}))
        .await;
    d.post_ok("s", &[(T0, [0.1, 0.0, 0.0]), (T0 + MS, [0.1, 0.0, 0.0])])
        .await;
    let before = d.observe("s").await;
    let cases = [
        ("PUT", "/v1/streams/s", "[]"),
        ("PUT", "/v1/streams/s", r#"[[0,0,1,0],"world"]"#),
        ("PUT", "/v1/streams/s", r#"{"body":[9.0]}"#),
        ("PATCH", "/v1/streams/s/body", "[9.0]"),
        (
            "POST",
            "/v1/streams/s/samples",
            r#"[[[2000000000,[0,0,0]]]]"#,
        ),
        (
            "POST",
            "/v1/streams/s/samples",
            r#"{"samples":[[2000000000,[0,0,0]]]}"#,
        ),
        (
            "POST",
            "/v1/samples",
            r#"{"batches":[["s",[{"t_ns":2000000000,"gyro":[0,0,0]}]]]}"#,
        ),
        ("POST", "/v1/samples", r#"[[{"stream":"s","samples":[]}]]"#),
    ];
    for (method, path, body) in cases {
        let r = d.call(method, path, Some(JSON), body).await;
        assert_eq!(r.status, 400, "{method} {path} {body}: {}", r.text());
        check_problem_doc(&r);
        assert_eq!(d.observe("s").await, before, "{method} {path} {body}");
    }
}
