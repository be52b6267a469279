//! The benchmark baseline: a trivial axum server that parses the same JSON or
//! protobuf sample bodies as orientd and discards them (no engine, no state).
//! `BENCHMARKS.md` compares orientd against it in the same run.
//! Run: `cargo run --release -p orientd --example baseline_server -- 127.0.0.1:0`.

use axum::Router;
use axum::body::Bytes;
use axum::extract::DefaultBodyLimit;
use axum::http::{HeaderMap, StatusCode, header};
use axum::routing::{post, put};
use orient_wire::json::SamplesRequest;
use orient_wire::pb;
use prost::Message;
use std::io::Write;

async fn samples(headers: HeaderMap, body: Bytes) -> Result<String, StatusCode> {
    let pb = headers
        .get(header::CONTENT_TYPE)
        .is_some_and(|v| v.as_bytes().starts_with(b"application/x-protobuf"));
    let n = if pb {
        let b = pb::SampleBatch::decode(body).map_err(|_| StatusCode::BAD_REQUEST)?;
        let v = orient_wire::samples_from_pb(&b).map_err(|_| StatusCode::BAD_REQUEST)?;
        std::hint::black_box(&v);
        v.len()
    } else {
        let r: SamplesRequest =
            serde_json::from_slice(&body).map_err(|_| StatusCode::BAD_REQUEST)?;
        std::hint::black_box(&r);
        r.samples.len()
    };
    Ok(format!("{{\"accepted\":{n}}}"))
}

async fn create() -> (StatusCode, &'static str) {
    (StatusCode::CREATED, "{}")
}

#[tokio::main]
async fn main() -> std::io::Result<()> {
    let addr = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "127.0.0.1:0".into());
    let app = Router::new()
        .route("/v1/streams/{id}", put(create))
        .route("/v1/streams/{id}/samples", post(samples))
        .layer(DefaultBodyLimit::max(8 * 1024 * 1024));
    let listener = tokio::net::TcpListener::bind(&addr).await?;
    writeln!(
        std::io::stdout(),
        "listening on http://{}",
        listener.local_addr()?
    )?;
    std::io::stdout().flush()?;
    axum::serve(listener, app).await
}
