//! Metrics, health, routing errors.

use crate::common::*;
use serde_json::json;

pub(crate) fn metric(text: &str, name_and_labels: &str) -> Option<f64> {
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
