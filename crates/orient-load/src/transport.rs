//! Talking to the daemon: [`Transport`] sends sample batches (HTTP, or shared
//! memory through [`crate::shm::ShmClient`]), [`Control`] does everything else
//! over HTTP (health, stream create/delete, attitude reads, `/metrics`).
//!
//! The sender loop, bookkeeping and verification only see [`BatchOutcome`]; an
//! shm result's status is mapped to the HTTP status it stands for (409, 422, …).

use std::time::Duration;

use orient_wire::json::{
    AttitudeDoc, IngestResponse, Problem, SampleJson, SamplesRequest, StreamConfigRequest,
    StreamDescription,
};
use orient_wire::{Sample, pb};
use prost::Message;
use reqwest::StatusCode;
use reqwest::header::{AUTHORIZATION, CONTENT_TYPE, HeaderMap, HeaderValue};

use crate::LoadError;
use crate::config::{Config, Encoding};

/// What became of one batch.
#[derive(Debug, Clone, PartialEq)]
pub enum BatchOutcome {
    /// 200: the daemon applied the batch.
    Accepted(IngestResponse),
    /// The daemon refused the batch (nothing of it was applied).
    Rejected {
        /// HTTP status.
        status: u16,
        /// The problem document's `detail` (or the body text).
        detail: String,
    },
    /// No answer (timeout, connection reset): the batch may or may not have been
    /// applied; the caller finds out by reading the stream.
    Unknown {
        /// What went wrong.
        error: String,
    },
}

/// A short reason name for a rejection status, as in the report.
pub fn reason(status: u16) -> &'static str {
    match status {
        400 => "malformed",
        401 => "unauthenticated",
        403 => "forbidden",
        404 => "unknown_stream",
        409 => "out_of_order",
        413 => "too_large",
        415 => "content_type",
        422 => "unprocessable",
        429 => "too_many_requests",
        500..=599 => "server_error",
        _ => "other",
    }
}

/// How sample batches travel. One value per sender task; each owns its
/// connection(s), so `--connections K` means K transports.
#[derive(Debug, Clone)]
pub enum Transport {
    /// `POST /v1/streams/{id}/samples` over one keep-alive HTTP/1.1 connection.
    Http(HttpTransport),
    /// Shared memory: one client thread shared by all sender tasks.
    Shm(std::sync::Arc<crate::shm::ShmClient>),
}

impl Transport {
    /// The transport `config` asks for, with its own connection.
    /// `shm`: the shared client, required for `--transport shm`.
    pub fn new(
        config: &Config,
        shm: Option<&std::sync::Arc<crate::shm::ShmClient>>,
    ) -> Result<Self, LoadError> {
        match (config.transport, shm) {
            (crate::config::TransportKind::Http, _) => Ok(Self::Http(HttpTransport::new(config)?)),
            (crate::config::TransportKind::Shm, Some(c)) => Ok(Self::Shm(c.clone())),
            (crate::config::TransportKind::Shm, None) => Err(LoadError::Daemon {
                what: "--transport shm".into(),
                detail: "no shared-memory client".into(),
            }),
        }
    }

    /// Sends one batch to stream `id` and waits for its outcome.
    pub async fn send_batch(&self, id: &str, batch: &[Sample]) -> BatchOutcome {
        match self {
            Self::Http(h) => h.send_batch(id, batch).await,
            Self::Shm(c) => c.send_batch(id, batch).await,
        }
    }
}

/// The HTTP sample transport.
#[derive(Debug, Clone)]
pub struct HttpTransport {
    client: reqwest::Client,
    url: String,
    encoding: Encoding,
}

fn client(config: &Config, idle_per_host: usize) -> Result<reqwest::Client, LoadError> {
    let mut headers = HeaderMap::new();
    if let Some(t) = &config.token {
        let mut v = HeaderValue::from_str(&format!("Bearer {t}")).map_err(|_| {
            LoadError::Config(crate::config::ConfigError::Invalid {
                flag: "--token",
                detail: "contains characters not allowed in an HTTP header".into(),
            })
        })?;
        v.set_sensitive(true);
        headers.insert(AUTHORIZATION, v);
    }
    reqwest::Client::builder()
        .default_headers(headers)
        .timeout(config.timeout)
        .connect_timeout(Duration::from_secs(5).min(config.timeout))
        .pool_max_idle_per_host(idle_per_host)
        .pool_idle_timeout(None)
        .tcp_nodelay(true)
        .build()
        .map_err(|e| LoadError::Daemon {
            what: "building the HTTP client".into(),
            detail: e.to_string(),
        })
}

impl HttpTransport {
    /// A transport with one keep-alive connection.
    pub fn new(config: &Config) -> Result<Self, LoadError> {
        Ok(Self {
            client: client(config, 1)?,
            url: config.url.clone(),
            encoding: config.encoding,
        })
    }

    async fn send_batch(&self, id: &str, batch: &[Sample]) -> BatchOutcome {
        let (ct, body) = match self.encoding {
            Encoding::Json => {
                let req = SamplesRequest {
                    samples: batch.iter().map(|&s| SampleJson::from(s)).collect(),
                };
                match serde_json::to_vec(&req) {
                    Ok(b) => (orient_wire::json::CONTENT_TYPE, b),
                    Err(e) => {
                        return BatchOutcome::Unknown {
                            error: format!("encoding: {e}"),
                        };
                    }
                }
            }
            Encoding::Protobuf => (
                pb::CONTENT_TYPE,
                orient_wire::samples_to_pb(batch).encode_to_vec(),
            ),
        };
        let r = self
            .client
            .post(format!("{}/v1/streams/{id}/samples", self.url))
            .header(CONTENT_TYPE, ct)
            .body(body)
            .send()
            .await;
        let r = match r {
            Ok(r) => r,
            Err(e) => {
                return BatchOutcome::Unknown {
                    error: error_kind(&e),
                };
            }
        };
        let status = r.status();
        let bytes = match r.bytes().await {
            Ok(b) => b,
            Err(e) => {
                return BatchOutcome::Unknown {
                    error: error_kind(&e),
                };
            }
        };
        if status == StatusCode::OK {
            match serde_json::from_slice::<IngestResponse>(&bytes) {
                Ok(ok) => BatchOutcome::Accepted(ok),
                // A 200 we cannot read: applied, but we cannot check what.
                Err(e) => BatchOutcome::Unknown {
                    error: format!("unreadable 200 answer: {e}"),
                },
            }
        } else {
            BatchOutcome::Rejected {
                status: status.as_u16(),
                detail: problem_detail(&bytes),
            }
        }
    }
}

/// A transport error's kind, for the rejection tally (`timeout`, `connect`, …).
fn error_kind(e: &reqwest::Error) -> String {
    let kind = if e.is_timeout() {
        "timeout"
    } else if e.is_connect() {
        "connect"
    } else if e.is_body() || e.is_decode() {
        "body"
    } else {
        "io"
    };
    format!("{kind}: {e}")
}

fn problem_detail(bytes: &[u8]) -> String {
    match serde_json::from_slice::<Problem>(bytes) {
        Ok(p) if !p.detail.is_empty() => p.detail,
        Ok(p) => p.title,
        Err(_) => String::from_utf8_lossy(bytes).chars().take(200).collect(),
    }
}

/// The failure a non-2xx answer with this status and body stands for.
fn refused(status: u16, body: &[u8]) -> HttpFailure {
    HttpFailure {
        status,
        detail: problem_detail(body),
    }
}

/// `Ok` for a 2xx answer, else the failure it stands for (its body read
/// best-effort for the problem's detail).
async fn success(r: reqwest::Response) -> Result<(), HttpFailure> {
    if r.status().is_success() {
        return Ok(());
    }
    let status = r.status().as_u16();
    Err(refused(status, &r.bytes().await.unwrap_or_default()))
}

/// Control requests over HTTP (shared by all tasks; a small connection pool).
#[derive(Debug, Clone)]
pub struct Control {
    client: reqwest::Client,
    url: String,
}

/// A non-2xx answer to a control request.
#[derive(Debug, Clone)]
pub struct HttpFailure {
    /// Status (0: no answer at all).
    pub status: u16,
    /// Problem detail or transport error.
    pub detail: String,
}

impl HttpFailure {
    fn transport(e: &reqwest::Error) -> Self {
        Self {
            status: 0,
            detail: error_kind(e),
        }
    }
}

impl Control {
    /// A control client for `config`.
    pub fn new(config: &Config) -> Result<Self, LoadError> {
        Ok(Self {
            client: client(config, 8)?,
            url: config.url.clone(),
        })
    }

    /// A client with its own single connection (for a freshness reader).
    pub fn dedicated(config: &Config) -> Result<Self, LoadError> {
        Ok(Self {
            client: client(config, 1)?,
            url: config.url.clone(),
        })
    }

    /// The base URL.
    pub fn url(&self) -> &str {
        &self.url
    }

    async fn get_bytes(&self, path: &str) -> Result<Vec<u8>, HttpFailure> {
        let r = self
            .client
            .get(format!("{}{path}", self.url))
            .send()
            .await
            .map_err(|e| HttpFailure::transport(&e))?;
        let status = r.status();
        let b = r.bytes().await.map_err(|e| HttpFailure::transport(&e))?;
        if status.is_success() {
            Ok(b.to_vec())
        } else {
            Err(refused(status.as_u16(), &b))
        }
    }

    async fn get_json<T: serde::de::DeserializeOwned>(&self, path: &str) -> Result<T, HttpFailure> {
        let b = self.get_bytes(path).await?;
        serde_json::from_slice(&b).map_err(|e| HttpFailure {
            status: 200,
            detail: format!("unreadable answer to GET {path}: {e}"),
        })
    }

    /// `GET /healthz` (always open).
    pub async fn health(&self) -> Result<(), HttpFailure> {
        self.get_bytes("/healthz").await.map(|_| ())
    }

    /// `GET /v1/streams/{id}/attitude`.
    pub async fn attitude(&self, id: &str) -> Result<AttitudeDoc, HttpFailure> {
        self.get_json(&format!("/v1/streams/{id}/attitude")).await
    }

    /// `GET /v1/streams/{id}`.
    pub async fn stream(&self, id: &str) -> Result<StreamDescription, HttpFailure> {
        self.get_json(&format!("/v1/streams/{id}")).await
    }

    /// `GET /v1/streams` (only the status matters: it checks `read` access).
    pub async fn list(&self) -> Result<(), HttpFailure> {
        self.get_bytes("/v1/streams").await.map(|_| ())
    }

    /// `GET /metrics`, as text.
    pub async fn metrics(&self) -> Result<String, HttpFailure> {
        let b = self.get_bytes("/metrics").await?;
        Ok(String::from_utf8_lossy(&b).into_owned())
    }

    /// `PUT /v1/streams/{id}`: the description and whether it was created (201).
    pub async fn put_stream(
        &self,
        id: &str,
        req: &StreamConfigRequest,
    ) -> Result<(StreamDescription, bool), HttpFailure> {
        let r = self
            .client
            .put(format!("{}/v1/streams/{id}", self.url))
            .json(req)
            .send()
            .await
            .map_err(|e| HttpFailure::transport(&e))?;
        let status = r.status();
        let b = r.bytes().await.map_err(|e| HttpFailure::transport(&e))?;
        if !status.is_success() {
            return Err(refused(status.as_u16(), &b));
        }
        let d = serde_json::from_slice(&b).map_err(|e| HttpFailure {
            status: status.as_u16(),
            detail: format!("unreadable stream description: {e}"),
        })?;
        Ok((d, status == StatusCode::CREATED))
    }

    /// `DELETE /v1/streams/{id}`.
    pub async fn delete_stream(&self, id: &str) -> Result<(), HttpFailure> {
        let r = self
            .client
            .delete(format!("{}/v1/streams/{id}", self.url))
            .send()
            .await
            .map_err(|e| HttpFailure::transport(&e))?;
        success(r).await
    }
}
