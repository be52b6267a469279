//! Regressions.

use crate::common::*;
use serde_json::json;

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
