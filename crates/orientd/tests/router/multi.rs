//! Multi-stream batches: each atomic, reported in order; request-level errors.

use crate::common::*;
use prost::Message;
use serde_json::{Value, json};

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
