//! Streams: PUT, GET, list, DELETE, PATCH; ids and configuration errors.

use crate::common::*;
use axum::body::Body;
use serde_json::{Value, json};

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
