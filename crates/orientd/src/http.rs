//! The HTTP adapter: axum routes that translate requests into engine calls
//! and engine results into the contract's documents, and nothing else.
//!
//! Bodies are read by hand (not by axum's `Json`/`Bytes` extractors) so that
//! every failure — size, content type, syntax, shape — becomes a precise
//! problem+json answer, and the size limit is enforced while streaming, before
//! the body is buffered whole.

use crate::app::AppState;
use crate::auth::{AuthDecision, Scope};
use crate::convert::{attitude_doc, description, forces_doc, history_doc, raw_body, raw_config};
use crate::error::ApiError;
use axum::body::{Body, Bytes};
use axum::extract::ws::WebSocketUpgrade;
use axum::extract::{FromRequestParts, Query, Request, State};
use axum::http::request::Parts;
use axum::http::{HeaderMap, Method, StatusCode, Uri, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post, put};
use axum::{Json, Router};
use orient_engine::{HISTORY_PAGE_LIMIT, PutOutcome, Sample, StreamId};
use orient_wire::json::{
    AttitudeQuery, BatchOutcome, BodyPatch, HistoryQuery, IngestResponse, MultiIngestResponse,
    MultiSamplesRequest, SamplesRequest, StreamConfigRequest, StreamList, WsQuery,
};
use orient_wire::pb;
use prost::Message;
use std::sync::Arc;
use std::time::Instant;

mod body;

/// The router over `state`, with auth, timeouts and problem+json fallbacks.
pub fn router(state: Arc<AppState>) -> Router {
    let api = Router::new()
        .route("/v1/streams", get(list_streams))
        .route(
            "/v1/streams/{id}",
            put(put_stream).get(get_stream).delete(delete_stream),
        )
        .route("/v1/streams/{id}/body", axum::routing::patch(patch_body))
        .route("/v1/streams/{id}/samples", post(post_samples))
        .route("/v1/samples", post(post_multi))
        .route("/v1/streams/{id}/attitude", get(get_attitude))
        .route("/v1/streams/{id}/forces", get(get_forces))
        .route("/v1/streams/{id}/history", get(get_history))
        .route("/v1/streams/{id}/ws", get(ws_attitude))
        .route("/metrics", get(metrics))
        .merge(crate::dashboard::api_routes())
        .route_layer(axum::middleware::from_fn_with_state(
            state.clone(),
            authorize,
        ));
    Router::new()
        .route("/healthz", get(healthz))
        .route("/readyz", get(readyz))
        .merge(crate::dashboard::page_routes())
        .merge(api)
        .fallback(no_route)
        .method_not_allowed_fallback(method_not_allowed)
        // Inside the counting layer, so a panic's 500 is counted too.
        .layer(crate::panic::layer())
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            count_and_time_out,
        ))
        .with_state(state)
}

/// The routes served, as `(method, path)` — kept next to [`router`] so the
/// OpenAPI test can check both against `proto/openapi.yaml`.
pub const ROUTES: &[(&str, &str)] = &[
    ("get", "/healthz"),
    ("get", "/readyz"),
    ("get", "/metrics"),
    ("get", "/v1/streams"),
    ("put", "/v1/streams/{id}"),
    ("get", "/v1/streams/{id}"),
    ("delete", "/v1/streams/{id}"),
    ("patch", "/v1/streams/{id}/body"),
    ("post", "/v1/streams/{id}/samples"),
    ("post", "/v1/samples"),
    ("get", "/v1/streams/{id}/attitude"),
    ("get", "/v1/streams/{id}/forces"),
    ("get", "/v1/streams/{id}/history"),
    ("get", "/v1/streams/{id}/ws"),
    ("get", "/"),
    ("get", "/dashboard/{file}"),
    ("get", "/v1/dashboard/streams"),
    ("get", "/v1/dashboard/health"),
];

async fn no_route(uri: Uri) -> ApiError {
    ApiError::NoRoute(uri.path().to_string())
}

async fn method_not_allowed() -> ApiError {
    ApiError::MethodNotAllowed
}

/// Counts responses by status and applies the per-request time limit (a
/// WebSocket's limit ends at its upgrade).
async fn count_and_time_out(State(st): State<Arc<AppState>>, req: Request, next: Next) -> Response {
    let r = match tokio::time::timeout(st.config.request_timeout, next.run(req)).await {
        Ok(r) => r,
        Err(_) => ApiError::Timeout.into_response(),
    };
    st.metrics
        .responses
        .get_or_create(&crate::metrics::StatusLabels {
            status: r.status().as_u16().to_string(),
        })
        .inc();
    r
}

/// Auth middleware: `read` for GET, `write` for samples, `admin` for the rest.
async fn authorize(State(st): State<Arc<AppState>>, req: Request, next: Next) -> Response {
    let Some(table) = &st.config.auth else {
        return next.run(req).await;
    };
    let scope = if req.method() == Method::GET || req.method() == Method::HEAD {
        Scope::Read
    } else if req.method() == Method::POST {
        Scope::Write
    } else {
        Scope::Admin
    };
    // A browser cannot set `Authorization` on a WebSocket: its handshake may
    // carry the token as the `bearer.TOKEN` subprotocol instead.
    let token = match req.headers().get(header::AUTHORIZATION) {
        Some(v) => crate::auth::bearer_token(v.as_bytes()),
        None if is_websocket_upgrade(req.headers()) => crate::auth::subprotocol_token(
            req.headers()
                .get_all(header::SEC_WEBSOCKET_PROTOCOL)
                .iter()
                .map(axum::http::HeaderValue::as_bytes),
        ),
        None => None,
    };
    match table.check_token(token, scope) {
        AuthDecision::Allow(_) => next.run(req).await,
        AuthDecision::Unauthenticated => ApiError::Unauthenticated.into_response(),
        AuthDecision::Forbidden(token) => ApiError::Forbidden {
            token,
            scope: match scope {
                Scope::Read => "read",
                Scope::Write => "write",
                Scope::Admin => "admin",
            },
        }
        .into_response(),
    }
}

/// Whether the request asks for a WebSocket (`Upgrade: websocket`).
fn is_websocket_upgrade(h: &HeaderMap) -> bool {
    h.get(header::UPGRADE)
        .is_some_and(|v| v.as_bytes().eq_ignore_ascii_case(b"websocket"))
}

/// A validated `{id}` path segment.
struct Id(StreamId);

impl<S: Send + Sync> FromRequestParts<S> for Id {
    type Rejection = ApiError;
    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, ApiError> {
        let axum::extract::Path(raw) =
            axum::extract::Path::<String>::from_request_parts(parts, state)
                .await
                .map_err(|e| ApiError::BadRequest(e.body_text()))?;
        StreamId::parse(&raw)
            .map(Id)
            .map_err(|e| ApiError::BadRequest(e.to_string()))
    }
}

/// The body's media type, from `Content-Type` (parameters ignored).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Media {
    Json,
    Protobuf,
}

fn media(headers: &HeaderMap) -> Result<Media, ApiError> {
    let Some(ct) = headers.get(header::CONTENT_TYPE) else {
        return Err(ApiError::UnsupportedMediaType(
            "missing Content-Type: use application/json or application/x-protobuf".into(),
        ));
    };
    let ct = ct
        .to_str()
        .unwrap_or("")
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    match ct.as_str() {
        "application/json" => Ok(Media::Json),
        "application/x-protobuf" | "application/protobuf" => Ok(Media::Protobuf),
        other => Err(ApiError::UnsupportedMediaType(format!(
            "Content-Type {other:?} is not supported: use application/json or application/x-protobuf"
        ))),
    }
}

/// Reads the body, refusing (413) as soon as it exceeds the limit — from
/// `Content-Length` before reading, or while streaming.
async fn read_body(st: &AppState, headers: &HeaderMap, body: Body) -> Result<Bytes, ApiError> {
    let limit = st.config.max_body_bytes;
    let too_large =
        || ApiError::TooLarge(format!("request body exceeds the limit of {limit} bytes"));
    if let Some(len) = headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok())
        && len > limit as u64
    {
        return Err(too_large());
    }
    axum::body::to_bytes(body, limit).await.map_err(|e| {
        let inner = e.into_inner();
        let is_limit =
            std::iter::successors(Some(&*inner as &(dyn std::error::Error + 'static)), |e| {
                e.source()
            })
            .any(|e| e.is::<http_body_util::LengthLimitError>());
        if is_limit {
            too_large()
        } else {
            ApiError::BadRequest(format!("reading the body failed: {inner}"))
        }
    })
}

/// A sample route's body (`POST /v1/streams/{id}/samples`, `POST
/// /v1/samples`): its media type checked first (415), then read within the
/// size limit (413). It never rejects by itself: the handler sees the
/// outcome and decides what a refusal costs (`post_samples` times and
/// counts it; `post_multi` answers it as it did before the extractor);
/// `started` is when the request reached the route.
struct SentBody {
    started: Instant,
    read: Result<(Media, Bytes), ApiError>,
}

impl axum::extract::FromRequest<Arc<AppState>> for SentBody {
    type Rejection = std::convert::Infallible;

    async fn from_request(req: Request, st: &Arc<AppState>) -> Result<Self, Self::Rejection> {
        let started = Instant::now();
        let (parts, body) = req.into_parts();
        let read = match media(&parts.headers) {
            Ok(m) => read_body(st, &parts.headers, body).await.map(|b| (m, b)),
            Err(e) => Err(e),
        };
        Ok(Self { started, read })
    }
}

/// A document route's body (`PUT /v1/streams/{id}`, `PATCH .../body`): read
/// within the size limit (413), with the headers for the media check the
/// route makes next.
struct DocBody {
    headers: HeaderMap,
    bytes: Bytes,
}

impl axum::extract::FromRequest<Arc<AppState>> for DocBody {
    type Rejection = ApiError;

    async fn from_request(req: Request, st: &Arc<AppState>) -> Result<Self, Self::Rejection> {
        let (parts, body) = req.into_parts();
        let bytes = read_body(st, &parts.headers, body).await?;
        Ok(Self {
            headers: parts.headers,
            bytes,
        })
    }
}

/// Parses a JSON body; a number too large for f64 (e.g. `1e999`, which would
/// be infinite) is a non-finite number: 422, as the contract says.
fn parse_json<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T, ApiError> {
    serde_json::from_slice(bytes).map_err(|e| {
        let msg = e.to_string();
        if msg.contains("number out of range") {
            ApiError::Unprocessable(format!("non-finite number in the body: {msg}"))
        } else {
            ApiError::BadRequest(format!("malformed JSON body: {msg}"))
        }
    })
}

/// Parses a JSON body that must be an object whose members named in
/// `objects` are objects too (see [`body`]: the derived DTOs alone would also
/// read a struct from an array). Sample bodies need no such check: their
/// readers in `orient_wire::strict` take objects only.
fn parse_object<T: serde::de::DeserializeOwned>(
    bytes: &[u8],
    what: &str,
    objects: &[&str],
) -> Result<T, ApiError> {
    let v: serde_json::Value = parse_json(bytes)?;
    body::check_objects(&v, what, objects).map_err(ApiError::BadRequest)?;
    parse_json(bytes)
}

/// A batch's samples as read; its length is the engine's to judge (an
/// oversized batch is rejected there with 413 and counted on its stream, as
/// over shared memory).
fn samples_from_pb(b: &pb::SampleBatch) -> Result<Vec<Sample>, ApiError> {
    let v =
        orient_wire::samples::json_from_pb(b).map_err(|e| ApiError::BadRequest(e.to_string()))?;
    Ok(crate::convert::samples(v))
}

/// A byte count as a gauge's value (saturating).
fn gauge(bytes: usize) -> i64 {
    i64::try_from(bytes).unwrap_or(i64::MAX)
}

async fn healthz() -> &'static str {
    "ok\n"
}

async fn readyz(State(st): State<Arc<AppState>>) -> Result<&'static str, ApiError> {
    if !st.is_ready() {
        return Err(ApiError::Unavailable("shutting down".into()));
    }
    match st.persist.write_failure() {
        None => Ok("ready\n"),
        Some(why) => Err(ApiError::Unavailable(format!(
            "serving from memory, state is not reaching the disk: {why}"
        ))),
    }
}

async fn metrics(State(st): State<Arc<AppState>>) -> Response {
    st.metrics.streams.set(st.engine.len() as i64);
    let m = &st.metrics;
    m.history_bytes.set(gauge(st.engine.history_bytes()));
    m.history_budget_bytes
        .set(gauge(st.engine.history_budget_bytes()));
    (
        [(
            header::CONTENT_TYPE,
            "application/openmetrics-text; version=1.0.0; charset=utf-8",
        )],
        st.metrics.render(),
    )
        .into_response()
}

async fn list_streams(State(st): State<Arc<AppState>>) -> Json<StreamList> {
    Json(StreamList {
        streams: st.engine.list().iter().map(description).collect(),
    })
}

async fn put_stream(
    State(st): State<Arc<AppState>>,
    Id(id): Id,
    DocBody { headers, bytes }: DocBody,
) -> Result<Response, ApiError> {
    let req: StreamConfigRequest = if bytes.iter().all(u8::is_ascii_whitespace) {
        StreamConfigRequest::default()
    } else {
        require_json(&headers, "stream configuration")?;
        parse_object(&bytes, "the stream configuration", &["body"])?
    };
    let (view, how) = st.engine.put(&id, &raw_config(&req))?;
    st.metrics.streams.set(st.engine.len() as i64);
    st.persist.after_write().await?;
    let status = match how {
        PutOutcome::Created => StatusCode::CREATED,
        PutOutcome::Replaced => StatusCode::OK,
    };
    Ok((status, Json(description(&view))).into_response())
}

async fn get_stream(State(st): State<Arc<AppState>>, Id(id): Id) -> Result<Response, ApiError> {
    Ok(Json(description(&st.engine.view(id.as_str())?)).into_response())
}

async fn delete_stream(
    State(st): State<Arc<AppState>>,
    Id(id): Id,
) -> Result<StatusCode, ApiError> {
    st.engine.delete(id.as_str())?;
    st.metrics.streams.set(st.engine.len() as i64);
    st.persist.after_write().await?;
    Ok(StatusCode::NO_CONTENT)
}

/// 415 unless the body is JSON: `{subject} must be application/json`.
fn require_json(headers: &HeaderMap, subject: &str) -> Result<(), ApiError> {
    if media(headers)? == Media::Json {
        Ok(())
    } else {
        Err(ApiError::UnsupportedMediaType(format!(
            "{subject} must be application/json"
        )))
    }
}

async fn patch_body(
    State(st): State<Arc<AppState>>,
    Id(id): Id,
    DocBody { headers, bytes }: DocBody,
) -> Result<Response, ApiError> {
    require_json(&headers, "the body patch")?;
    let patch: BodyPatch = parse_object(&bytes, "the body patch", &[])?;
    let view = st.engine.patch_body(id.as_str(), &raw_body(&patch))?;
    st.persist.after_write().await?;
    Ok(Json(description(&view)).into_response())
}

fn ingest_response(ok: &orient_engine::IngestOk) -> IngestResponse {
    IngestResponse {
        accepted: ok.accepted as u64,
        t_ns: ok.t_ns,
        attitude: orient_core::quat::to_xyzw(&ok.attitude),
    }
}

/// Applies one batch to one stream and counts the outcome.
/// `encoded`: the protobuf `SampleBatch` the samples were decoded from, if
/// they were (see [`orient_engine::Batch::encoded`]).
fn ingest_one(
    st: &AppState,
    id: &str,
    samples: &[Sample],
    encoded: Option<&[u8]>,
) -> Result<IngestResponse, ApiError> {
    match st.engine.ingest_encoded(id, samples, encoded) {
        Ok(ok) => {
            st.metrics.http_accepted(ok.accepted as u64);
            Ok(ingest_response(&ok))
        }
        Err(e) => {
            let e = ApiError::from(e);
            st.metrics
                .rejected("http", e.reason(), samples.len() as u64);
            Err(e)
        }
    }
}

async fn post_samples(
    State(st): State<Arc<AppState>>,
    Id(id): Id,
    SentBody { started, read }: SentBody,
) -> Result<Response, ApiError> {
    let result = async {
        let (m, bytes) = read?;
        let (samples, encoded) = match m {
            Media::Json => {
                let req: SamplesRequest = parse_json(&bytes)?;
                (crate::convert::samples(req.samples), None)
            }
            Media::Protobuf => {
                let batch = pb::SampleBatch::decode(&bytes[..])
                    .map_err(|e| ApiError::BadRequest(format!("malformed protobuf body: {e}")))?;
                // The body is the batch: a recording keeps it as it came.
                (samples_from_pb(&batch)?, Some(&bytes[..]))
            }
        };
        let resp = ingest_one(&st, id.as_str(), &samples, encoded)?;
        st.persist.after_write().await?;
        Ok::<_, ApiError>(resp)
    }
    .await;
    st.metrics
        .batch_latency
        .observe(started.elapsed().as_secs_f64());
    match result {
        Ok(r) => Ok(Json(r).into_response()),
        Err(e) => {
            if !matches!(e, ApiError::Ingest(_)) {
                st.metrics.rejected("http", e.reason(), 0);
            }
            Err(e)
        }
    }
}

/// The most batches one `POST /v1/samples` may carry. Each gets an outcome
/// in the answer (about 200 bytes for a rejected one), so this bounds the
/// answer and the work per request whatever the body: a 1 MB protobuf body
/// of 500,000 empty batches would otherwise answer 64 MB.
pub const MAX_BATCHES_PER_REQUEST: usize = 10_000;

fn check_batch_count(n: usize) -> Result<(), ApiError> {
    if n > MAX_BATCHES_PER_REQUEST {
        return Err(ApiError::TooLarge(format!(
            "more than {MAX_BATCHES_PER_REQUEST} batches in one request: \
             the limit is {MAX_BATCHES_PER_REQUEST} batches a request"
        )));
    }
    Ok(())
}

/// The number of `batches` (field 1) in a protobuf `MultiBatch`, read from
/// the wire without decoding them; stops counting past the limit.
fn pb_batch_count(mut buf: &[u8]) -> Result<usize, prost::DecodeError> {
    use prost::encoding::{DecodeContext, decode_key, skip_field};
    let mut n = 0usize;
    while !buf.is_empty() && n <= MAX_BATCHES_PER_REQUEST {
        let (tag, wire_type) = decode_key(&mut buf)?;
        if tag == 1 {
            n += 1;
        }
        skip_field(wire_type, tag, &mut buf, DecodeContext::default())?;
    }
    Ok(n)
}

async fn post_multi(
    State(st): State<Arc<AppState>>,
    SentBody { started, read }: SentBody,
) -> Result<Response, ApiError> {
    let (m, bytes) = read?;
    // Per batch: the stream id and its samples, or why it could not be read.
    let batches: Vec<(String, Result<Vec<Sample>, ApiError>)> = match m {
        Media::Json => {
            let req: MultiSamplesRequest = parse_json(&bytes)?;
            check_batch_count(req.batches.len())?;
            req.batches
                .into_iter()
                .map(|b| (b.stream, Ok(crate::convert::samples(b.samples))))
                .collect()
        }
        Media::Protobuf => {
            // Counted on the wire before decoding: an empty batch is 2 bytes
            // there and ~70 decoded, and each gets an outcome in the answer.
            let n = pb_batch_count(&bytes)
                .map_err(|e| ApiError::BadRequest(format!("malformed protobuf body: {e}")))?;
            check_batch_count(n)?;
            let req = pb::MultiBatch::decode(bytes)
                .map_err(|e| ApiError::BadRequest(format!("malformed protobuf body: {e}")))?;
            req.batches
                .iter()
                .map(|b| {
                    let empty = pb::SampleBatch::default();
                    (
                        b.stream.clone(),
                        samples_from_pb(b.batch.as_ref().unwrap_or(&empty)),
                    )
                })
                .collect()
        }
    };
    let total: usize = batches
        .iter()
        .map(|(_, s)| s.as_ref().map_or(0, Vec::len))
        // A batch over the limit fails on its own (the engine rejects it);
        // the request-wide limit counts the batches that could be applied.
        .filter(|&n| n <= st.engine.config().max_batch)
        .sum();
    if total > st.engine.config().max_batch {
        return Err(ApiError::TooLarge(format!(
            "{total} samples in one request exceed the limit of {}",
            st.engine.config().max_batch
        )));
    }
    let mut results = Vec::with_capacity(batches.len());
    let mut touched = false;
    for (stream, samples) in batches {
        let outcome = samples
            .and_then(|s| {
                StreamId::parse(&stream).map_err(|e| ApiError::BadRequest(e.to_string()))?;
                ingest_one(&st, &stream, &s, None)
            })
            .map_err(|e| e.problem());
        match outcome {
            Ok(r) => {
                touched = true;
                results.push(BatchOutcome::accepted(stream, r));
            }
            Err(p) => results.push(BatchOutcome::failed(stream, p)),
        }
    }
    if touched {
        // One commit round makes every stream this request changed durable.
        st.persist.after_write().await?;
    }
    st.metrics
        .batch_latency
        .observe(started.elapsed().as_secs_f64());
    Ok(Json(MultiIngestResponse { results }).into_response())
}

fn query<T: serde::de::DeserializeOwned>(uri: &Uri) -> Result<T, ApiError> {
    Query::<T>::try_from_uri(uri)
        .map(|Query(q)| q)
        .map_err(|e| ApiError::BadRequest(format!("bad query string: {}", e.body_text())))
}

async fn get_attitude(
    State(st): State<Arc<AppState>>,
    Id(id): Id,
    uri: Uri,
) -> Result<Response, ApiError> {
    let q: AttitudeQuery = query(&uri)?;
    let view = match q.t_ns {
        None => st.engine.attitude(id.as_str())?,
        Some(t) => st.engine.attitude_at(id.as_str(), t)?,
    };
    Ok(Json(attitude_doc(&view)).into_response())
}

/// `GET /v1/streams/{id}/history?from_t_ns=A&to_t_ns=B`: at most
/// [`HISTORY_PAGE_LIMIT`] entries, `next_t_ns` continues the listing.
async fn get_history(
    State(st): State<Arc<AppState>>,
    Id(id): Id,
    uri: Uri,
) -> Result<Response, ApiError> {
    let q: HistoryQuery = query(&uri)?;
    let page = st.engine.history(
        id.as_str(),
        q.from_t_ns.unwrap_or(0),
        q.to_t_ns.unwrap_or(u64::MAX),
        HISTORY_PAGE_LIMIT,
    )?;
    Ok(Json(history_doc(&page)).into_response())
}

async fn get_forces(State(st): State<Arc<AppState>>, Id(id): Id) -> Result<Response, ApiError> {
    Ok(Json(forces_doc(&st.engine.attitude(id.as_str())?)).into_response())
}

/// Largest `max_hz` a WebSocket client may ask for.
pub const MAX_WS_HZ: f64 = 1000.0;

async fn ws_attitude(
    State(st): State<Arc<AppState>>,
    Id(id): Id,
    uri: Uri,
    upgrade: Result<WebSocketUpgrade, axum::extract::ws::rejection::WebSocketUpgradeRejection>,
) -> Result<Response, ApiError> {
    let q: WsQuery = query(&uri)?;
    let hz = q.max_hz.unwrap_or(50.0);
    if !(hz.is_finite() && hz > 0.0 && hz <= MAX_WS_HZ) {
        return Err(ApiError::BadRequest(format!(
            "max_hz = {hz} must be > 0 and <= {MAX_WS_HZ}"
        )));
    }
    let upgrade = upgrade
        .map_err(|e| ApiError::BadRequest(format!("not a WebSocket upgrade: {}", e.body_text())))?
        // Selected when offered (never the `bearer.` one, which carries a secret).
        .protocols([crate::auth::WS_PROTOCOL]);
    let rx = st
        .hub
        .subscribe(id.as_str(), || st.engine.attitude(id.as_str()))?;
    let period = crate::ws::push_period(hz);
    let shutdown = st.shutdown_signal();
    let clients = st.metrics.ws_clients.clone();
    Ok(upgrade
        .on_upgrade(move |socket| crate::ws::serve_client(socket, rx, period, shutdown, clients)))
}
