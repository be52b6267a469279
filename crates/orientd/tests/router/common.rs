//! Shared helpers of the HTTP tests: a socket-less client over the real
//! router, problem+json checks, state observation, and the contract's
//! quaternion conventions on plain arrays to compute expected answers with
//! (written here from the contract, except the Hamilton product, which is
//! orient-core's `quat::mul`, checked against the specification's laws and
//! nalgebra by orient-core's `laws` tests).

use axum::Router;
use axum::body::{Body, Bytes};
use axum::http::{HeaderMap, Method, Request, StatusCode, header};
use serde_json::Value;
use tower::ServiceExt;

/// A sample time most tests start at (1 s).
pub const T0: u64 = 1_000_000_000;
/// One millisecond in ns.
pub const MS: u64 = 1_000_000;

/// Samples as `(t_ns, gyro)`.
pub type Batch = Vec<(u64, [f64; 3])>;

/// A protobuf `SampleBatch` body.
pub fn pb_batch(t_ns: Vec<u64>, gyro: Vec<f64>) -> Vec<u8> {
    use prost::Message;
    orient_wire::pb::SampleBatch {
        t_ns,
        gyro,
        ..Default::default()
    }
    .encode_to_vec()
}

/// Media types.
pub const JSON: &str = "application/json";
/// Protobuf bodies.
pub const PB: &str = "application/x-protobuf";
/// Problem documents.
pub const PROBLEM: &str = "application/problem+json";

/// A daemon driven without a socket.
pub struct Daemon {
    router: Router,
    /// The bearer token sent with every request (if any).
    pub token: Option<String>,
}

/// One answer.
#[derive(Debug, Clone)]
pub struct Reply {
    /// Status.
    pub status: StatusCode,
    /// Headers.
    pub headers: HeaderMap,
    /// Body bytes.
    pub body: Bytes,
}

impl Reply {
    /// The body as JSON (panics with the body text if it is not JSON).
    #[track_caller]
    pub fn json(&self) -> Value {
        serde_json::from_slice(&self.body).unwrap_or_else(|e| {
            panic!(
                "status {}: body is not JSON ({e}): {:?}",
                self.status,
                String::from_utf8_lossy(&self.body)
            )
        })
    }

    /// The body as text.
    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.body).into_owned()
    }

    /// The Content-Type header ("" if absent).
    pub fn content_type(&self) -> &str {
        self.headers
            .get(header::CONTENT_TYPE)
            .and_then(|v| v.to_str().ok())
            .unwrap_or("")
    }

    /// Asserts the status, and that the answer is 2xx JSON; returns the body.
    #[track_caller]
    pub fn ok(&self, status: u16) -> Value {
        assert_eq!(self.status.as_u16(), status, "body: {}", self.text());
        assert!(
            self.content_type().starts_with(JSON),
            "content type {:?}",
            self.content_type()
        );
        self.json()
    }

    /// Asserts that this is a problem+json answer with `status`; returns it.
    #[track_caller]
    pub fn problem(&self, status: u16) -> Value {
        assert_eq!(self.status.as_u16(), status, "body: {}", self.text());
        check_problem_doc(self)
    }
}

/// Asserts that `r` is an RFC 9457 problem document matching its status.
#[track_caller]
pub fn check_problem_doc(r: &Reply) -> Value {
    assert!(
        r.content_type().starts_with(PROBLEM),
        "{}: content type {:?}, body {}",
        r.status,
        r.content_type(),
        r.text()
    );
    let p = r.json();
    assert!(p["type"].is_string(), "type: {p}");
    assert!(
        p["title"].as_str().is_some_and(|t| !t.is_empty()),
        "title: {p}"
    );
    assert_eq!(
        p["status"].as_u64(),
        Some(u64::from(r.status.as_u16())),
        "{p}"
    );
    assert!(
        p["detail"].as_str().is_some_and(|t| !t.is_empty()),
        "detail: {p}"
    );
    p
}

/// One rejected sample request: content type, body, status, `index` in the
/// problem (if the contract's "which sample" applies).
pub struct Reject {
    /// What the case is (for messages).
    pub what: &'static str,
    /// The content type sent.
    pub ct: Option<&'static str>,
    /// The body sent.
    pub body: Vec<u8>,
    /// The status expected.
    pub status: u16,
    /// The problem's `index` expected.
    pub index: Option<u64>,
}

/// Sends each rejection to stream `id` and checks status, problem body and
/// that the stream (and the list of streams) is exactly as before.
pub async fn check_rejections(d: &Daemon, id: &str, cases: &[Reject]) {
    for c in cases {
        let before = d.observe(id).await;
        let r = d
            .call(
                "POST",
                &format!("/v1/streams/{id}/samples"),
                c.ct,
                c.body.clone(),
            )
            .await;
        assert_eq!(r.status, c.status, "{}: {}", c.what, r.text());
        let p = check_problem_doc(&r);
        if let Some(i) = c.index {
            assert_eq!(p["index"], i, "{}: {p}", c.what);
        }
        assert_eq!(d.observe(id).await, before, "{} changed the state", c.what);
    }
}

/// What a test compares before and after a rejected request: the attitude
/// document and the description without its rejection counters (rejections
/// are counted per stream and reason, by contract; they are not state).
#[derive(Debug, Clone, PartialEq)]
pub struct Observed {
    /// `GET /v1/streams/{id}/attitude`.
    pub attitude: Value,
    /// `GET /v1/streams/{id}` without `counters.rejected`.
    pub description: Value,
    /// `GET /v1/streams` ids.
    pub ids: Vec<String>,
}

impl Daemon {
    /// A memory-only daemon with the test defaults.
    pub fn new() -> Self {
        Self::with(orientd::Config::for_tests())
    }

    /// A daemon with `config`.
    pub fn with(config: orientd::Config) -> Self {
        let app = orientd::App::build(config).expect("build app");
        Self {
            router: app.router(),
            token: None,
        }
    }

    /// A client of an already built router (e.g. of an app about to serve).
    pub fn from_router(router: Router) -> Self {
        Self {
            router,
            token: None,
        }
    }

    /// The same daemon, sending `token` with every request.
    pub fn as_token(&self, token: Option<&str>) -> Daemon {
        Daemon {
            router: self.router.clone(),
            token: token.map(str::to_string),
        }
    }

    /// Sends a request as it is (the token is not added).
    pub async fn send(&self, req: Request<Body>) -> Reply {
        let resp = self
            .router
            .clone()
            .oneshot(req)
            .await
            .expect("router is infallible");
        let (parts, body) = resp.into_parts();
        let body = axum::body::to_bytes(body, usize::MAX)
            .await
            .expect("read response body");
        Reply {
            status: parts.status,
            headers: parts.headers,
            body,
        }
    }

    /// Sends `method path` with an optional content type and a body.
    pub async fn call(
        &self,
        method: &str,
        path: &str,
        content_type: Option<&str>,
        body: impl Into<Body>,
    ) -> Reply {
        let mut b = Request::builder()
            .method(Method::from_bytes(method.as_bytes()).expect("method"))
            .uri(path);
        if let Some(ct) = content_type {
            b = b.header(header::CONTENT_TYPE, ct);
        }
        if let Some(t) = &self.token {
            b = b.header(header::AUTHORIZATION, format!("Bearer {t}"));
        }
        self.send(b.body(body.into()).expect("request")).await
    }

    /// GET.
    pub async fn get(&self, path: &str) -> Reply {
        self.call("GET", path, None, Body::empty()).await
    }

    /// A JSON body.
    pub async fn json(&self, method: &str, path: &str, v: &Value) -> Reply {
        self.call(method, path, Some(JSON), serde_json::to_vec(v).unwrap())
            .await
    }

    /// `PUT /v1/streams/{id}` with a JSON config; asserts 200 or 201.
    pub async fn put(&self, id: &str, config: &Value) -> Value {
        let r = self.json("PUT", &format!("/v1/streams/{id}"), config).await;
        assert!(
            r.status == StatusCode::CREATED || r.status == StatusCode::OK,
            "PUT {id}: {} {}",
            r.status,
            r.text()
        );
        r.json()
    }

    /// Posts JSON samples `(t_ns, gyro)`; returns the answer.
    pub async fn post(&self, id: &str, samples: &[(u64, [f64; 3])]) -> Reply {
        self.json(
            "POST",
            &format!("/v1/streams/{id}/samples"),
            &samples_json(samples),
        )
        .await
    }

    /// Posts JSON samples and asserts 200; returns the answer.
    pub async fn post_ok(&self, id: &str, samples: &[(u64, [f64; 3])]) -> Value {
        self.post(id, samples).await.ok(200)
    }

    /// Posts protobuf samples.
    pub async fn post_pb(&self, id: &str, t_ns: Vec<u64>, gyro: Vec<f64>) -> Reply {
        let body = pb_batch(t_ns, gyro);
        self.call("POST", &format!("/v1/streams/{id}/samples"), Some(PB), body)
            .await
    }

    /// The attitude document (asserts 200).
    pub async fn attitude(&self, id: &str) -> Value {
        self.get(&format!("/v1/streams/{id}/attitude"))
            .await
            .ok(200)
    }

    /// The description (asserts 200).
    pub async fn describe(&self, id: &str) -> Value {
        self.get(&format!("/v1/streams/{id}")).await.ok(200)
    }

    /// Everything a rejected request must leave as it was.
    pub async fn observe(&self, id: &str) -> Observed {
        let attitude = self.attitude(id).await;
        let mut description = self.describe(id).await;
        description["counters"]
            .as_object_mut()
            .expect("counters")
            .remove("rejected");
        let list = self.get("/v1/streams").await.ok(200);
        let ids = list["streams"]
            .as_array()
            .expect("streams")
            .iter()
            .map(|s| s["id"].as_str().expect("id").to_string())
            .collect();
        Observed {
            attitude,
            description,
            ids,
        }
    }
}

/// `{"samples": [...]}`.
pub fn samples_json(samples: &[(u64, [f64; 3])]) -> Value {
    serde_json::json!({
        "samples": samples
            .iter()
            .map(|(t, g)| serde_json::json!({"t_ns": t, "gyro": g}))
            .collect::<Vec<_>>()
    })
}

/// An array of numbers from JSON.
#[track_caller]
pub fn nums<const N: usize>(v: &Value) -> [f64; N] {
    let a = v.as_array().unwrap_or_else(|| panic!("not an array: {v}"));
    assert_eq!(a.len(), N, "{v}");
    std::array::from_fn(|i| a[i].as_f64().unwrap_or_else(|| panic!("not a number: {v}")))
}

/// A 3×3 matrix from JSON rows.
#[track_caller]
pub fn mat(v: &Value) -> [[f64; 3]; 3] {
    let rows: [Value; 3] = std::array::from_fn(|i| v[i].clone());
    assert_eq!(v.as_array().map(Vec::len), Some(3), "{v}");
    rows.map(|r| nums::<3>(&r))
}

/// Asserts `|a − b|∞ ≤ tol`.
#[track_caller]
pub fn close<const N: usize>(what: &str, a: [f64; N], b: [f64; N], tol: f64) {
    let err = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(
        err <= tol,
        "{what}: {a:?} vs {b:?} (error {err:e} > {tol:e})"
    );
}

/// Asserts two matrices agree to `tol`.
#[track_caller]
pub fn close_m(what: &str, a: [[f64; 3]; 3], b: [[f64; 3]; 3], tol: f64) {
    for i in 0..3 {
        close(&format!("{what} row {i}"), a[i], b[i], tol);
    }
}

// ---------------------------------------------------------------------------
// The contract's conventions, implemented independently with plain arrays.
// Quaternions are [x, y, z, w]; Hamilton product (ii = jj = kk = ijk = −1).
// ---------------------------------------------------------------------------

/// Hamilton product `a ⊗ b` (orient-core's).
pub fn qmul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    use orient_core::quat::{mul, quat};
    let p = mul(&quat(a[0], a[1], a[2], a[3]), &quat(b[0], b[1], b[2], b[3]));
    [p.coords.x, p.coords.y, p.coords.z, p.coords.w]
}

/// Conjugate.
pub fn qconj(q: [f64; 4]) -> [f64; 4] {
    [-q[0], -q[1], -q[2], q[3]]
}

/// Unit quaternion of the same direction.
pub fn qnorm(q: [f64; 4]) -> [f64; 4] {
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    q.map(|x| x / n)
}

/// Rotation by `angle` rad about the unit `axis`.
pub fn axis_angle(axis: [f64; 3], angle: f64) -> [f64; 4] {
    let (s, c) = (0.5 * angle).sin_cos();
    [axis[0] * s, axis[1] * s, axis[2] * s, c]
}

/// `exp(½ (φ, 0))`: the rotation by the rotation vector `φ`.
pub fn rotvec(phi: [f64; 3]) -> [f64; 4] {
    let a = norm3(phi);
    if a == 0.0 {
        return [0.0, 0.0, 0.0, 1.0];
    }
    axis_angle(phi.map(|x| x / a), a)
}

/// `q ⊗ (v, 0) ⊗ q*`, the vector part.
pub fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let r = qmul(qmul(q, [v[0], v[1], v[2], 0.0]), qconj(q));
    [r[0], r[1], r[2]]
}

/// The matrix `R` of `q` (columns = images of the basis, `v_world = R v_body`).
pub fn matrix_of(q: [f64; 4]) -> [[f64; 3]; 3] {
    let cols = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]].map(|e| rotate(q, e));
    std::array::from_fn(|i| std::array::from_fn(|j| cols[j][i]))
}

/// `a · b` of 3×3 matrices.
pub fn matmul(a: [[f64; 3]; 3], b: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

/// `m · v`.
pub fn matvec(m: [[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| (0..3).map(|k| m[i][k] * v[k]).sum())
}

/// Elementary rotation about x.
pub fn rx(a: f64) -> [[f64; 3]; 3] {
    let (s, c) = a.sin_cos();
    [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
}

/// Elementary rotation about y.
pub fn ry(a: f64) -> [[f64; 3]; 3] {
    let (s, c) = a.sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}

/// Elementary rotation about z.
pub fn rz(a: f64) -> [[f64; 3]; 3] {
    let (s, c) = a.sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

/// Cross product.
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `s · v`.
pub fn scale3(s: f64, v: [f64; 3]) -> [f64; 3] {
    v.map(|x| s * x)
}

/// `a + b`.
pub fn add3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// Euclidean norm.
pub fn norm3(v: [f64; 3]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Spherical interpolation from `a` (f = 0) to `b` (f = 1) on the short arc.
pub fn slerp(a: [f64; 4], b: [f64; 4], f: f64) -> [f64; 4] {
    let mut d: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
    let b = if d < 0.0 {
        d = -d;
        b.map(|x| -x)
    } else {
        b
    };
    let th = d.min(1.0).acos();
    if th < 1e-12 {
        return a;
    }
    let (ka, kb) = (((1.0 - f) * th).sin() / th.sin(), (f * th).sin() / th.sin());
    qnorm(std::array::from_fn(|i| ka * a[i] + kb * b[i]))
}
