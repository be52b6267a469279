//! `GET /v1/streams/{id}/ws` against the real server on `127.0.0.1:0`
//! (`App::serve`): the current document on connect, pushes after a POST, the
//! `max_hz` ceiling, handshake errors as problem+json, closing on delete and
//! on shutdown (and `serve` returning).
//!
//! Writes go through the same app's router (`App::router`, same state); the
//! WebSockets go through the socket.

use crate::common::*;
use futures_util::{SinkExt, StreamExt};
use serde_json::{Value, json};
use std::net::SocketAddr;
use std::time::{Duration, Instant};
use tokio::net::TcpStream;
use tokio::sync::oneshot;
use tokio::task::JoinHandle;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::{self, Message};
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};

type Ws = WebSocketStream<MaybeTlsStream<TcpStream>>;

/// A liveness bound for waits that must end (never a speed assertion).
const PATIENCE: Duration = Duration::from_secs(20);

struct Server {
    addr: SocketAddr,
    d: Daemon,
    stop: Option<oneshot::Sender<()>>,
    serving: JoinHandle<anyhow::Result<()>>,
}

async fn start(config: orientd::Config) -> Server {
    let app = orientd::App::build(config).expect("build");
    let d = Daemon::from_router(app.router());
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .expect("bind");
    let addr = listener.local_addr().unwrap();
    let (stop, stopped) = oneshot::channel::<()>();
    let serving = tokio::spawn(app.serve(listener, async move {
        let _ = stopped.await;
    }));
    Server {
        addr,
        d,
        stop: Some(stop),
        serving,
    }
}

impl Server {
    async fn connect(&self, path_and_query: &str) -> Result<Ws, tungstenite::Error> {
        self.connect_with(path_and_query, None).await
    }

    async fn connect_with(
        &self,
        path_and_query: &str,
        token: Option<&str>,
    ) -> Result<Ws, tungstenite::Error> {
        let mut req = format!("ws://{}{path_and_query}", self.addr)
            .into_client_request()
            .unwrap();
        if let Some(t) = token {
            req.headers_mut()
                .insert("authorization", format!("Bearer {t}").parse().unwrap());
        }
        let (ws, resp) = tokio::time::timeout(PATIENCE, tokio_tungstenite::connect_async(req))
            .await
            .expect("handshake did not finish")?;
        assert_eq!(resp.status(), 101);
        Ok(ws)
    }

    async fn shutdown(mut self) -> anyhow::Result<()> {
        let _ = self.stop.take().unwrap().send(());
        tokio::time::timeout(PATIENCE, self.serving)
            .await
            .expect("serve did not return after shutdown")
            .expect("serve task")
    }
}

/// The next message: an attitude document, `Err(close)` for a close or the
/// end of the stream.
async fn next_doc(ws: &mut Ws) -> Result<Value, Option<u16>> {
    loop {
        let m = tokio::time::timeout(PATIENCE, ws.next())
            .await
            .expect("no message");
        match m {
            None => return Err(None),
            Some(Err(_)) => return Err(None),
            Some(Ok(Message::Text(t))) => {
                return Ok(serde_json::from_str(t.as_str()).expect("JSON document"));
            }
            Some(Ok(Message::Close(c))) => return Err(Some(c.map_or(1005, |c| c.code.into()))),
            Some(Ok(Message::Ping(_) | Message::Pong(_))) => {}
            Some(Ok(other)) => panic!("unexpected message {other:?}"),
        }
    }
}

/// The handshake failed with an HTTP answer: its status and problem body.
fn refused(e: tungstenite::Error) -> (u16, Value) {
    match e {
        tungstenite::Error::Http(resp) => {
            let ct = resp
                .headers()
                .get("content-type")
                .and_then(|v| v.to_str().ok())
                .unwrap_or("")
                .to_string();
            assert!(ct.starts_with(PROBLEM), "content type {ct:?}");
            let body: Value = serde_json::from_slice(resp.body().as_deref().unwrap_or(b"null"))
                .expect("problem JSON");
            assert_eq!(body["status"], resp.status().as_u16(), "{body}");
            assert!(
                body["title"].is_string() && body["detail"].is_string() && body["type"].is_string()
            );
            (resp.status().as_u16(), body)
        }
        other => panic!("expected an HTTP refusal, got {other}"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_current_document_on_connect_then_one_per_update() {
    let s = start(orientd::Config::for_tests()).await;
    s.d.put("s", &json!({"integrator": "exp"})).await;
    // Before any sample: the initial document.
    let mut ws = s.connect("/v1/streams/s/ws").await.unwrap();
    let first = next_doc(&mut ws).await.unwrap();
    assert_eq!(first, s.d.attitude("s").await);
    assert_eq!(first["t_ns"], Value::Null);
    drop(ws);

    let w = [0.0, 0.0, 1.0];
    s.d.post_ok("s", &[(1_000_000, w), (11_000_000, w)]).await;
    let mut ws = s.connect("/v1/streams/s/ws?max_hz=1000").await.unwrap();
    let doc = next_doc(&mut ws).await.unwrap();
    assert_eq!(doc, s.d.attitude("s").await, "the current document");
    assert_eq!(doc["samples"], 2);
    // Each POST is pushed (one at a time, waiting for each push).
    for k in 3..=6u64 {
        s.d.post_ok("s", &[(k * 10_000_000, w)]).await;
        let doc = next_doc(&mut ws).await.unwrap();
        assert_eq!(doc["samples"], k, "{doc}");
        assert_eq!(doc["t_ns"], k * 10_000_000);
        assert_eq!(doc, s.d.attitude("s").await);
    }
    // A second watcher gets the same documents.
    let mut ws2 = s.connect("/v1/streams/s/ws").await.unwrap();
    assert_eq!(next_doc(&mut ws2).await.unwrap(), s.d.attitude("s").await);
    s.d.post_ok("s", &[(70_000_000, w)]).await;
    let a = next_doc(&mut ws).await.unwrap();
    let b = next_doc(&mut ws2).await.unwrap();
    assert_eq!(a, b);
    assert_eq!(a["samples"], 7);
    // The client may talk (pings are answered, text is ignored).
    ws.send(Message::Ping(b"hi".to_vec().into())).await.unwrap();
    ws.send(Message::Text("hello".into())).await.unwrap();
    s.d.post_ok("s", &[(80_000_000, w)]).await;
    assert_eq!(next_doc(&mut ws).await.unwrap()["samples"], 8);
    ws.close(None).await.unwrap();
    s.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn max_hz_caps_the_push_rate() {
    let s = start(orientd::Config::for_tests()).await;
    s.d.put("s", &json!({})).await;
    let hz = 5.0;
    let mut ws = s
        .connect(&format!("/v1/streams/s/ws?max_hz={hz}"))
        .await
        .unwrap();
    // A second client at the default rate (50 Hz).
    let mut dflt = s.connect("/v1/streams/s/ws").await.unwrap();
    let opened = Instant::now();
    next_doc(&mut ws).await.unwrap();
    next_doc(&mut dflt).await.unwrap();
    // It counts until it has seen the newest document (`target`, set once
    // posting is over).
    let (target, mut target_rx) = tokio::sync::watch::channel(u64::MAX);
    let counter = tokio::spawn(async move {
        let mut n = 1usize;
        let mut last = 0;
        loop {
            tokio::select! {
                doc = next_doc(&mut dflt) => {
                    n += 1;
                    last = doc.expect("open until the newest document")["samples"].as_u64().unwrap();
                }
                _ = target_rx.changed() => {}
            }
            if last >= *target_rx.borrow() {
                return (n, last, opened.elapsed().as_secs_f64());
            }
        }
    });
    // Post as fast as the router takes them, for a window, while counting.
    let d = s.d.as_token(None);
    let window = Duration::from_millis(1200);
    let poster = tokio::spawn(async move {
        let mut k = 0u64;
        let start = Instant::now();
        while start.elapsed() < window || k < 300 {
            k += 1;
            d.post_ok("s", &[(k * 1_000_000, [0.0, 0.0, 0.1])]).await;
            tokio::task::yield_now().await;
        }
        k
    });
    let mut received = Vec::new();
    while !poster.is_finished() {
        if let Ok(m) = tokio::time::timeout(Duration::from_millis(50), next_doc(&mut ws)).await {
            received.push(m.unwrap());
        }
    }
    let posted = poster.await.unwrap();
    let elapsed = opened.elapsed().as_secs_f64();
    // At most one per period after the first, plus generous slack.
    let bound = 1 + (elapsed * hz).ceil() as usize + 2;
    assert!(
        received.len() <= bound,
        "{} pushes in {elapsed:.2} s at max_hz = {hz} (bound {bound}); {posted} batches posted",
        received.len()
    );
    // Documents only move forward, and the newest one arrives in the end.
    let counts: Vec<u64> = received
        .iter()
        .map(|d| d["samples"].as_u64().unwrap())
        .collect();
    assert!(counts.windows(2).all(|w| w[0] < w[1]), "{counts:?}");
    let mut last = counts.last().copied().unwrap_or(0);
    while last < posted {
        last = next_doc(&mut ws).await.unwrap()["samples"]
            .as_u64()
            .unwrap();
    }
    assert_eq!(last, posted);
    // The default-rate client: at most 50 a second.
    target.send(posted).unwrap();
    let (n, last, elapsed) = counter.await.unwrap();
    let bound = 1 + (elapsed * 50.0).ceil() as usize + 2;
    assert!(
        n <= bound,
        "{n} pushes in {elapsed:.2} s at the default 50 Hz (bound {bound})"
    );
    assert_eq!(
        last, posted,
        "the default-rate client saw the newest document"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn handshake_errors_are_problems() {
    let s = start(orientd::Config::for_tests()).await;
    s.d.put("s", &json!({})).await;
    for q in [
        "max_hz=0",
        "max_hz=-1",
        "max_hz=abc",
        "max_hz=NaN",
        "max_hz=inf",
        "max_hz=1e9",
        "max_hz=",
    ] {
        let e = s
            .connect(&format!("/v1/streams/s/ws?{q}"))
            .await
            .unwrap_err();
        let (status, p) = refused(e);
        assert_eq!(status, 400, "{q}: {p}");
    }
    let (status, _) = refused(s.connect("/v1/streams/nope/ws").await.unwrap_err());
    assert_eq!(status, 404);
    let (status, _) = refused(s.connect("/v1/streams/a%20b/ws").await.unwrap_err());
    assert_eq!(status, 400);
    // Fractional rates are fine.
    let mut ws = s.connect("/v1/streams/s/ws?max_hz=0.5").await.unwrap();
    next_doc(&mut ws).await.unwrap();
    s.shutdown().await.unwrap();
}

/// The value of `orientd_ws_clients` on `/metrics`.
async fn ws_clients(d: &Daemon) -> i64 {
    let text = d.get("/metrics").await.text();
    text.lines()
        .find_map(|l| l.strip_prefix("orientd_ws_clients "))
        .unwrap_or_else(|| panic!("no orientd_ws_clients in {text}"))
        .trim()
        .parse()
        .unwrap()
}

/// Waits (with patience) until `orientd_ws_clients` is `want`.
async fn ws_clients_become(d: &Daemon, want: i64) {
    let start = Instant::now();
    loop {
        let n = ws_clients(d).await;
        if n == want {
            return;
        }
        assert!(
            start.elapsed() < PATIENCE,
            "orientd_ws_clients stays {n}, not {want}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// Issue #14 items 1 and 2: `max_hz=1e-300` panicked before the upgrade
/// (empty reply) and `1e-19` in the pacing loop, which also left
/// `orientd_ws_clients` up for good. Every rate in (0, 1000] is served: the
/// current document on connect, then (for a period beyond any clock) nothing
/// more, a close at once on delete, and the gauge back at zero.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tiny_max_hz_neither_panics_nor_leaks_the_client_gauge() {
    let s = start(orientd::Config::for_tests()).await;
    s.d.put("s", &json!({})).await;
    let mut clients = Vec::new();
    for q in [
        "1e-300",
        "1e-19",
        "4.9e-324",
        "2.2250738585072014e-308",
        "1000",
    ] {
        let mut ws = s
            .connect(&format!("/v1/streams/s/ws?max_hz={q}"))
            .await
            .unwrap_or_else(|e| panic!("max_hz={q}: {e}"));
        assert_eq!(next_doc(&mut ws).await.unwrap()["samples"], 0, "{q}");
        clients.push((q, ws));
    }
    ws_clients_become(&s.d, 5).await;
    s.d.post_ok("s", &[(5, [0.0; 3]), (6, [0.0; 3])]).await;
    // The 1000 Hz client gets the update; the others are done after one.
    let (_, fast) = clients.last_mut().unwrap();
    assert_eq!(next_doc(fast).await.unwrap()["samples"], 2);
    for (q, ws) in &mut clients[..4] {
        let m = tokio::time::timeout(Duration::from_millis(300), next_doc(ws)).await;
        assert!(m.is_err(), "max_hz={q}: a second document {m:?}");
    }
    let r = s.d.call("DELETE", "/v1/streams/s", None, "").await;
    assert_eq!(r.status, 204);
    for (q, ws) in &mut clients {
        assert_eq!(
            next_doc(ws).await,
            Err(Some(1001)),
            "max_hz={q}: closed on delete"
        );
    }
    ws_clients_become(&s.d, 0).await;
    s.shutdown().await.unwrap();
}

/// A client leaving (without a close frame) or the daemon shutting down
/// takes it off `orientd_ws_clients` too.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ws_clients_gauge_counts_connected_clients_only() {
    let s = start(orientd::Config::for_tests()).await;
    s.d.put("s", &json!({})).await;
    let mut a = s.connect("/v1/streams/s/ws").await.unwrap();
    let mut b = s.connect("/v1/streams/s/ws?max_hz=0.001").await.unwrap();
    next_doc(&mut a).await.unwrap();
    next_doc(&mut b).await.unwrap();
    ws_clients_become(&s.d, 2).await;
    drop(a);
    ws_clients_become(&s.d, 1).await;
    let d = s.d.as_token(None);
    s.shutdown().await.unwrap();
    ws_clients_become(&d, 0).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_ws_needs_the_read_scope_when_auth_is_on() {
    let mut config = orientd::Config::for_tests();
    config.auth = Some(
        orientd::auth::AuthTable::parse(
            "[[token]]\nname = \"r\"\ntoken = \"reader-secret-0123456789\"\nscopes = [\"read\"]\n\
             [[token]]\nname = \"a\"\ntoken = \"admin-secret-0123456789\"\nscopes = [\"admin\", \"write\"]\n",
        )
        .unwrap(),
    );
    let s = start(config).await;
    s.d.as_token(Some("admin-secret-0123456789"))
        .put("s", &json!({}))
        .await;
    let (status, _) = refused(s.connect("/v1/streams/s/ws").await.unwrap_err());
    assert_eq!(status, 401);
    let e = s
        .connect_with("/v1/streams/s/ws", Some("admin-secret-0123456789"))
        .await
        .unwrap_err();
    assert_eq!(refused(e).0, 403);
    let mut ws = s
        .connect_with("/v1/streams/s/ws", Some("reader-secret-0123456789"))
        .await
        .unwrap();
    next_doc(&mut ws).await.unwrap();
    s.shutdown().await.unwrap();
}

/// Handshakes offering `protocols` as `Sec-WebSocket-Protocol` (and no
/// `Authorization`): the socket and the protocol the server selected.
async fn connect_offering(
    s: &Server,
    path: &str,
    protocols: &str,
) -> Result<(Ws, Option<String>), tungstenite::Error> {
    let mut req = format!("ws://{}{path}", s.addr)
        .into_client_request()
        .unwrap();
    req.headers_mut()
        .insert("sec-websocket-protocol", protocols.parse().unwrap());
    let (ws, resp) = tokio::time::timeout(PATIENCE, tokio_tungstenite::connect_async(req))
        .await
        .expect("handshake did not finish")?;
    assert_eq!(resp.status(), 101);
    let selected = resp
        .headers()
        .get_all("sec-websocket-protocol")
        .iter()
        .map(|v| v.to_str().unwrap().to_string())
        .collect::<Vec<_>>();
    assert!(selected.len() <= 1, "{selected:?}");
    Ok((ws, selected.into_iter().next()))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn browsers_send_the_token_as_the_bearer_subprotocol_and_get_orientd_v1() {
    const READ: &str = "reader-secret-0123456789";
    const ADMIN: &str = "admin-secret-0123456789";
    let mut config = orientd::Config::for_tests();
    config.auth = Some(
        orientd::auth::AuthTable::parse(&format!(
            "[[token]]\nname = \"r\"\ntoken = \"{READ}\"\nscopes = [\"read\"]\n\
             [[token]]\nname = \"a\"\ntoken = \"{ADMIN}\"\nscopes = [\"admin\", \"write\"]\n"
        ))
        .unwrap(),
    );
    let s = start(config).await;
    s.d.as_token(Some(ADMIN)).put("s", &json!({})).await;
    s.d.as_token(Some(ADMIN))
        .post_ok("s", &[(5, [0.0, 0.0, 1.0])])
        .await;
    // Accepted: orientd.v1 selected, never the token; documents follow.
    let (mut ws, selected) = connect_offering(
        &s,
        "/v1/streams/s/ws",
        &format!("orientd.v1, bearer.{READ}"),
    )
    .await
    .unwrap();
    assert_eq!(selected.as_deref(), Some("orientd.v1"));
    assert_eq!(next_doc(&mut ws).await.unwrap()["samples"], 1);
    // Refused as with headers: no token, an unknown one, one without `read`.
    for (offer, status) in [
        ("orientd.v1".to_string(), 401),
        (format!("orientd.v1, bearer.{READ}x"), 401),
        ("orientd.v1, bearer.".to_string(), 401),
        (format!("orientd.v1, bearer.{ADMIN}"), 403),
    ] {
        let e = connect_offering(&s, "/v1/streams/s/ws", &offer)
            .await
            .map(|_| ())
            .unwrap_err();
        assert_eq!(refused(e).0, status, "{offer}");
    }
    // Without auth, offering orientd.v1 still selects it; offering nothing selects nothing.
    s.shutdown().await.unwrap();
    let open = start(orientd::Config::for_tests()).await;
    open.d.put("s", &json!({})).await;
    let (_, selected) = connect_offering(&open, "/v1/streams/s/ws", "orientd.v1")
        .await
        .unwrap();
    assert_eq!(selected.as_deref(), Some("orientd.v1"));
    let mut ws = open.connect("/v1/streams/s/ws").await.unwrap();
    next_doc(&mut ws).await.unwrap();
    open.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn deleting_the_stream_closes_the_socket() {
    let s = start(orientd::Config::for_tests()).await;
    s.d.put("s", &json!({})).await;
    let mut a = s.connect("/v1/streams/s/ws").await.unwrap();
    let mut b = s.connect("/v1/streams/s/ws?max_hz=1").await.unwrap();
    next_doc(&mut a).await.unwrap();
    next_doc(&mut b).await.unwrap();
    let r = s.d.call("DELETE", "/v1/streams/s", None, "").await;
    assert_eq!(r.status, 204);
    for ws in [&mut a, &mut b] {
        let end = next_doc(ws).await;
        assert!(end.is_err(), "a document after delete: {end:?}");
    }
    // A stream created again under the same id is a new one to watch.
    s.d.put("s", &json!({})).await;
    let mut c = s.connect("/v1/streams/s/ws").await.unwrap();
    assert_eq!(next_doc(&mut c).await.unwrap()["samples"], 0);
    // Replacing it (PUT) is an update, not a close.
    s.d.post_ok("s", &[(5, [0.0; 3])]).await;
    assert_eq!(next_doc(&mut c).await.unwrap()["samples"], 1);
    s.d.put("s", &json!({})).await;
    assert_eq!(next_doc(&mut c).await.unwrap()["samples"], 0);
    s.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shutdown_closes_sockets_and_serve_returns() {
    let s = start(orientd::Config::for_tests()).await;
    s.d.put("s", &json!({})).await;
    s.d.put("t", &json!({})).await;
    let mut a = s.connect("/v1/streams/s/ws").await.unwrap();
    let mut b = s.connect("/v1/streams/t/ws?max_hz=2").await.unwrap();
    next_doc(&mut a).await.unwrap();
    next_doc(&mut b).await.unwrap();
    let addr = s.addr;
    let d = s.d.as_token(None);
    assert_eq!(d.get("/readyz").await.status, 200);
    s.shutdown().await.expect("serve returns Ok");
    // Not ready any more (the state outlives the server).
    d.get("/readyz").await.problem(503);
    for ws in [&mut a, &mut b] {
        let end = next_doc(ws).await;
        assert!(end.is_err(), "a document after shutdown: {end:?}");
    }
    // Nobody listens any more.
    assert!(TcpStream::connect(addr).await.is_err());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idle_connections_and_non_reading_websockets_do_not_block_ingest() {
    let s = start(orientd::Config::for_tests()).await;
    s.d.put("busy", &json!({})).await;
    // 200 connections that never send a byte, and 50 WebSocket clients at
    // 1 kHz that never read (their pushes pile up in socket buffers, or their
    // push tasks wait): ingest must not wait for any of them.
    let mut idle = Vec::new();
    for _ in 0..200 {
        idle.push(TcpStream::connect(s.addr).await.expect("connect"));
    }
    let mut not_reading = Vec::new();
    for _ in 0..50 {
        not_reading.push(
            s.connect("/v1/streams/busy/ws?max_hz=1000")
                .await
                .expect("ws"),
        );
    }
    // Ingest over the socket, like any client: every batch is answered.
    let http = reqwest::Client::new();
    let url = format!("http://{}/v1/streams/busy/samples", s.addr);
    for b in 0..500u64 {
        let samples: Vec<(u64, [f64; 3])> = (0..100)
            .map(|k| ((b * 100 + k) * 1_000_000, [0.1, -0.2, 0.3]))
            .collect();
        let r = tokio::time::timeout(
            PATIENCE,
            http.post(&url).json(&samples_json(&samples)).send(),
        )
        .await
        .expect("a batch was not answered")
        .expect("post");
        assert_eq!(r.status(), 200, "batch {b}");
    }
    let a = s.d.attitude("busy").await;
    assert_eq!(a["samples"], 50_000);
    // A reader that does read gets the newest state at once.
    let mut fresh = s.connect("/v1/streams/busy/ws").await.expect("ws");
    let doc = tokio::time::timeout(PATIENCE, next_doc(&mut fresh))
        .await
        .expect("no document")
        .expect("doc");
    assert_eq!(doc["samples"], 50_000);
    drop((idle, not_reading, fresh));
    s.shutdown().await.expect("serve");
}
