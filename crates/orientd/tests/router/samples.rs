//! Samples: JSON and protobuf answers, body and batch limits.

use crate::common::*;
use axum::body::Body;
use serde_json::{Value, json};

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
