//! The dashboard's routes through the router: the page and its files open
//! (also with auth on) with their media types and the CSP and nosniff
//! headers; the stream page (filter, paging, arrival age) and the health
//! document behind `read`; the WebSocket token taken from the `bearer.`
//! subprotocol on upgrade requests only.

use crate::common::*;
use axum::body::Body;
use axum::http::Request;
use serde_json::json;

const READER: &str = "reader-secret-0123456789";
const WRITER: &str = "writer-secret-0123456789";

fn auth_daemon() -> Daemon {
    let mut config = orientd::Config::for_tests();
    config.auth = Some(
        orientd::auth::AuthTable::parse(&format!(
            "[[token]]\nname = \"r\"\ntoken = \"{READER}\"\nscopes = [\"read\"]\n\
             [[token]]\nname = \"w\"\ntoken = \"{WRITER}\"\nscopes = [\"write\", \"admin\"]\n"
        ))
        .unwrap(),
    );
    Daemon::with(config)
}

#[track_caller]
fn assert_hardened(r: &Reply, what: &str) {
    let h = |n: &str| r.headers.get(n).map(|v| v.to_str().unwrap().to_string());
    assert_eq!(
        h("x-content-type-options").as_deref(),
        Some("nosniff"),
        "{what}"
    );
    let csp = h("content-security-policy").unwrap_or_default();
    assert!(csp.contains("script-src 'self'"), "{what}: {csp}");
    assert!(csp.contains("default-src 'none'"), "{what}: {csp}");
    assert!(
        !csp.contains("unsafe-inline") && !csp.contains("unsafe-eval"),
        "{what}: {csp}"
    );
}

#[tokio::test]
async fn the_page_and_its_files_are_open_typed_and_hardened() {
    for d in [Daemon::new(), auth_daemon()] {
        let page = d.get("/").await;
        assert_eq!(page.status, 200);
        assert_eq!(page.content_type(), "text/html; charset=utf-8");
        assert_hardened(&page, "/");
        let html = page.text();
        // No inline script: every <script> has a src from the daemon.
        for tag in html.split("<script").skip(1) {
            let open = &tag[..tag.find('>').unwrap()];
            assert!(
                open.contains("src=\"/dashboard/"),
                "inline or foreign script: {open}"
            );
        }
        assert!(
            !html.contains("http://") && !html.contains("https://"),
            "no foreign URLs"
        );
        for (file, ct) in [
            ("app.js", "text/javascript; charset=utf-8"),
            ("api.js", "text/javascript; charset=utf-8"),
            ("scene.js", "text/javascript; charset=utf-8"),
            ("plots.js", "text/javascript; charset=utf-8"),
            ("three.module.js", "text/javascript; charset=utf-8"),
            ("three.core.js", "text/javascript; charset=utf-8"),
            ("OrbitControls.js", "text/javascript; charset=utf-8"),
            ("uPlot.esm.js", "text/javascript; charset=utf-8"),
            ("style.css", "text/css; charset=utf-8"),
            ("uPlot.min.css", "text/css; charset=utf-8"),
            ("favicon.svg", "image/svg+xml"),
            ("LICENSE.three", "text/plain; charset=utf-8"),
            ("LICENSE.uplot", "text/plain; charset=utf-8"),
        ] {
            let r = d.get(&format!("/dashboard/{file}")).await;
            assert_eq!(r.status, 200, "{file}");
            assert_eq!(r.content_type(), ct, "{file}");
            assert!(!r.body.is_empty(), "{file}");
            assert_hardened(&r, file);
        }
        // Every file the page names is served.
        for part in html.split("\"/dashboard/").skip(1) {
            let name = &part[..part.find('"').unwrap()];
            assert_eq!(
                d.get(&format!("/dashboard/{name}")).await.status,
                200,
                "{name}"
            );
        }
        let missing = d.get("/dashboard/nope.js").await;
        missing.problem(404);
        assert_hardened(&missing, "404");
        assert_eq!(d.get("/dashboard/../Cargo.toml").await.status, 404);
    }
}

#[tokio::test]
async fn the_licences_of_the_vendored_libraries_are_served() {
    let d = Daemon::new();
    for f in ["LICENSE.three", "LICENSE.uplot"] {
        assert!(
            d.get(&format!("/dashboard/{f}"))
                .await
                .text()
                .contains("MIT"),
            "{f}"
        );
    }
    let versions = d.get("/dashboard/VERSIONS").await.text();
    assert!(
        versions.contains("three ") && versions.contains("uplot "),
        "{versions}"
    );
}

#[tokio::test]
async fn the_stream_page_filters_pages_and_tells_the_arrival_age() {
    let d = Daemon::new();
    for id in ["robot-b", "robot-a", "Crane-1", "rig"] {
        d.put(id, &json!({"integrator": "exp"})).await;
    }
    d.post_ok("robot-a", &[(5, [0.0, 0.0, 1.0]), (7, [0.0, 0.0, 1.0])])
        .await;
    let page = d.get("/v1/dashboard/streams").await;
    assert_hardened(&page, "streams");
    let page = page.ok(200);
    assert_eq!(page["total"], 4);
    assert_eq!(page["matched"], 4);
    assert_eq!(page["offset"], 0);
    assert_eq!(page["limit"], 50);
    let ids: Vec<&str> = page["streams"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["id"].as_str().unwrap())
        .collect();
    assert_eq!(ids, ["Crane-1", "rig", "robot-a", "robot-b"]);
    // Each row is the stream's description plus t_ns and age_s.
    let a = &page["streams"][2];
    let mut desc = a.clone();
    let o = desc.as_object_mut().unwrap();
    assert_eq!(o.remove("t_ns"), Some(json!(7)));
    let age = o.remove("age_s").unwrap().as_f64().expect("age of robot-a");
    assert!((0.0..60.0).contains(&age), "{age}");
    assert_eq!(desc, d.describe("robot-a").await);
    assert_eq!(page["streams"][3]["age_s"], json!(null), "no sample yet");
    assert_eq!(page["streams"][3]["t_ns"], json!(null));
    // Filter (ASCII case-insensitive substring) and paging.
    let p = d
        .get("/v1/dashboard/streams?filter=ROBOT&offset=1&limit=1")
        .await
        .ok(200);
    assert_eq!(
        (p["total"].as_u64(), p["matched"].as_u64()),
        (Some(4), Some(2))
    );
    assert_eq!(p["streams"].as_array().unwrap().len(), 1);
    assert_eq!(p["streams"][0]["id"], "robot-b");
    let p = d.get("/v1/dashboard/streams?filter=crane").await.ok(200);
    assert_eq!(p["streams"][0]["id"], "Crane-1");
    let p = d.get("/v1/dashboard/streams?offset=10").await.ok(200);
    assert_eq!(p["streams"], json!([]));
    assert_eq!(p["matched"], 4);
    // A replace forgets the arrival; a body patch (no new sample) keeps it.
    d.json("PATCH", "/v1/streams/robot-a/body", &json!({"mass": 2.0}))
        .await
        .ok(200);
    let p = d.get("/v1/dashboard/streams?filter=robot-a").await.ok(200);
    assert!(p["streams"][0]["age_s"].as_f64().is_some(), "{p}");
    d.put("robot-a", &json!({})).await;
    let p = d.get("/v1/dashboard/streams?filter=robot-a").await.ok(200);
    assert_eq!(p["streams"][0]["age_s"], json!(null), "{p}");
    // Bad parameters are 400 problems.
    for bad in [
        "limit=0",
        "limit=501",
        "limit=x",
        "offset=-1",
        "unknown=1",
        &format!("filter={}", "a".repeat(129)),
    ] {
        d.get(&format!("/v1/dashboard/streams?{bad}"))
            .await
            .problem(400);
    }
}

#[tokio::test]
async fn health_tells_uptime_durability_and_the_ingest_counters() {
    let d = Daemon::new();
    d.put("s", &json!({})).await;
    d.post_ok("s", &[(1, [0.0; 3]), (2, [0.0; 3]), (3, [0.0; 3])])
        .await;
    let r = d.get("/v1/dashboard/health").await;
    assert_hardened(&r, "health");
    let h = r.ok(200);
    assert_eq!(h["durability"], "none");
    assert_eq!(h["auth"], false);
    assert_eq!(h["shm"], false);
    assert_eq!(h["streams"], 1);
    assert_eq!(h["samples_accepted"], json!({"http": 3, "shm": 0}));
    assert_eq!(h["ws_clients"], 0);
    assert_eq!(h["persist_errors"], 0);
    assert_eq!(h["snapshot_interval_ms"], 100);
    assert!(h["uptime_s"].as_f64().is_some_and(|u| u >= 0.0), "{h}");
    assert!(h["version"].is_string());
}

#[tokio::test]
async fn with_auth_the_documents_need_read_and_the_page_does_not() {
    let mut d = auth_daemon();
    for path in ["/v1/dashboard/streams", "/v1/dashboard/health"] {
        d.token = None;
        d.get(path).await.problem(401);
        d.token = Some("wrong-token-0123456789".into());
        d.get(path).await.problem(401);
        d.token = Some(WRITER.into());
        d.get(path).await.problem(403);
        d.token = Some(READER.into());
        d.get(path).await.ok(200);
    }
    d.token = Some(READER.into());
    assert_eq!(d.get("/v1/dashboard/health").await.json()["auth"], true);
}

fn ws_request(path: &str, upgrade: bool, protocols: &str) -> Request<Body> {
    let mut b = Request::builder()
        .uri(path)
        .header("sec-websocket-protocol", protocols);
    if upgrade {
        b = b
            .header("connection", "upgrade")
            .header("upgrade", "websocket")
            .header("sec-websocket-version", "13")
            .header("sec-websocket-key", "dGhlIHNhbXBsZSBub25jZQ==");
    }
    b.body(Body::empty()).unwrap()
}

#[tokio::test]
async fn the_bearer_subprotocol_authorises_websocket_upgrades_only() {
    let d = auth_daemon();
    d.as_token(Some(WRITER)).put("s", &json!({})).await;
    let ws = "/v1/streams/s/ws";
    // Refused before the upgrade: 401 without or with an unknown token, 403
    // without `read`.
    for (offer, status) in [
        ("orientd.v1".to_string(), 401),
        (format!("orientd.v1, bearer.{READER}0"), 401),
        (format!("orientd.v1, bearer.{WRITER}"), 403),
    ] {
        d.send(ws_request(ws, true, &offer)).await.problem(status);
    }
    // The reader's token passes auth (without a real connection the upgrade
    // itself cannot happen: 400 from the handler, not 401/403).
    let r = d
        .send(ws_request(
            ws,
            true,
            &format!("orientd.v1, bearer.{READER}"),
        ))
        .await;
    assert!(
        r.status != 401 && r.status != 403,
        "{} {}",
        r.status,
        r.text()
    );
    // An `Authorization` header, when present, is the one checked.
    let mut req = ws_request(ws, true, &format!("orientd.v1, bearer.{READER}"));
    req.headers_mut().insert(
        "authorization",
        "Bearer nope-nope-nope-nope".parse().unwrap(),
    );
    d.send(req).await.problem(401);
    // Not an upgrade: the subprotocol header carries no token.
    for path in ["/v1/streams", "/v1/dashboard/health", ws] {
        d.send(ws_request(
            path,
            false,
            &format!("orientd.v1, bearer.{READER}"),
        ))
        .await
        .problem(401);
    }
}
