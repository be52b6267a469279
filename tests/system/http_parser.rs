//! Issue #14 item 6: what the real binary answers to malformed requests on
//! the wire. Every answer must be an error status; those that reach our
//! router are problem+json, and the ones hyper's HTTP/1 parser answers by
//! itself (before any handler runs; hyper writes a status line and no body,
//! and offers no hook to write one) are exactly the cases listed in the
//! README's status section, kept here as `BARE`: if hyper starts answering
//! one of them with a body, or answers a case we route, this test fails and
//! the README list must change with it.

use crate::support::Orientd;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::Duration;

/// An answer on the wire: status, lower-cased headers, body.
struct Answer {
    status: u16,
    headers: Vec<(String, String)>,
    body: Vec<u8>,
}

impl Answer {
    fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }
}

/// Sends `raw` on a fresh connection and reads the first answer (the daemon
/// closes the connection after a parse error; `Connection: close` otherwise).
fn exchange(addr: &str, raw: &[u8]) -> Answer {
    let mut s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    // A peer may close before reading everything we send (431): ignore that.
    let _ = s.write_all(raw);
    let mut buf = Vec::new();
    let mut chunk = [0u8; 8192];
    loop {
        match s.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionReset => break,
            Err(e) => panic!(
                "reading the answer to {:?}: {e}",
                String::from_utf8_lossy(&raw[..raw.len().min(80)])
            ),
        }
        if let Some(a) = parse(&buf)
            && a.body.len()
                >= a.header("content-length")
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(usize::MAX)
        {
            return a;
        }
    }
    parse(&buf).unwrap_or_else(|| {
        panic!(
            "no HTTP answer to {:?}: {:?}",
            String::from_utf8_lossy(&raw[..raw.len().min(80)]),
            String::from_utf8_lossy(&buf)
        )
    })
}

fn parse(buf: &[u8]) -> Option<Answer> {
    let end = buf.windows(4).position(|w| w == b"\r\n\r\n")?;
    let head = std::str::from_utf8(&buf[..end]).ok()?;
    let mut lines = head.split("\r\n");
    let status = lines.next()?.split(' ').nth(1)?.parse().ok()?;
    let headers = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(k, v)| (k.trim().to_ascii_lowercase(), v.trim().to_string()))
        .collect();
    Some(Answer {
        status,
        headers,
        body: buf[end + 4..].to_vec(),
    })
}

/// Malformed requests hyper answers itself, bare: (name, request, status).
const BARE: &[(&str, &str, u16)] = &[
    ("bad request line", "GARBAGE\r\n\r\n", 400),
    ("no version", "GET /healthz\r\n\r\n", 400),
    (
        "unknown version",
        "GET /healthz HTTP/9.9\r\nHost: x\r\n\r\n",
        400,
    ),
    (
        "space in the target",
        "GET /a b HTTP/1.1\r\nHost: x\r\n\r\n",
        400,
    ),
    (
        "invalid header name",
        "GET /healthz HTTP/1.1\r\nHost: x\r\nBad Header: 1\r\n\r\n",
        400,
    ),
    (
        "header without colon",
        "GET /healthz HTTP/1.1\r\nHost: x\r\nNoColon\r\n\r\n",
        400,
    ),
    (
        "NUL in a header value",
        "GET /healthz HTTP/1.1\r\nHost: x\r\nX: a\0b\r\n\r\n",
        400,
    ),
    (
        "Content-Length not a number",
        "POST /v1/samples HTTP/1.1\r\nHost: x\r\nContent-Length: abc\r\n\r\n",
        400,
    ),
    (
        "negative Content-Length",
        "POST /v1/samples HTTP/1.1\r\nHost: x\r\nContent-Length: -1\r\n\r\n",
        400,
    ),
    (
        "two different Content-Lengths",
        "POST /v1/samples HTTP/1.1\r\nHost: x\r\nContent-Length: 1\r\nContent-Length: 2\r\n\r\nab",
        400,
    ),
    (
        "Transfer-Encoding: gzip",
        "POST /v1/samples HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: gzip\r\n\r\n",
        400,
    ),
    (
        "Transfer-Encoding: chunked, gzip",
        "POST /v1/samples HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked, gzip\r\n\r\n",
        400,
    ),
];

#[test]
fn malformed_requests_get_problem_json_or_a_documented_bare_answer() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = Orientd::start(&dir.path().join("data"), &["--no-shm"]);
    let addr = d.addr.clone();
    // Routed: problem+json with the status in the body.
    let routed: Vec<(&str, Vec<u8>, u16)> = vec![
        ("no route", b"GET /nope HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n".to_vec(), 404),
        ("method not allowed", b"DELETE /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n".to_vec(), 405),
        ("bad stream id", b"GET /v1/streams/a%20b HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n".to_vec(), 400),
        ("unknown stream", b"GET /v1/streams/none HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n".to_vec(), 404),
        (
            "Content-Length over the limit",
            b"POST /v1/samples HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 99999999999\r\nConnection: close\r\n\r\n".to_vec(),
            413,
        ),
        (
            "bad chunk size",
            b"POST /v1/samples HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\nConnection: close\r\n\r\nzz\r\n{}\r\n0\r\n\r\n".to_vec(),
            400,
        ),
        (
            "truncated JSON",
            b"POST /v1/samples HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nContent-Length: 1\r\nConnection: close\r\n\r\n{".to_vec(),
            400,
        ),
        (
            "unsupported content type",
            b"POST /v1/samples HTTP/1.1\r\nHost: x\r\nContent-Type: text/plain\r\nContent-Length: 2\r\nConnection: close\r\n\r\n{}".to_vec(),
            415,
        ),
    ];
    for (name, raw, status) in &routed {
        let a = exchange(&addr, raw);
        assert_eq!(
            a.status,
            *status,
            "{name}: {}",
            String::from_utf8_lossy(&a.body)
        );
        assert!(
            a.header("content-type")
                .is_some_and(|c| c.starts_with("application/problem+json")),
            "{name}: {:?}",
            a.headers
        );
        let p: serde_json::Value = serde_json::from_slice(&a.body).expect("problem JSON");
        assert_eq!(p["status"], *status, "{name}: {p}");
    }
    // hyper's own answers: the documented status, no body.
    let mut bare: Vec<(String, Vec<u8>, u16)> = BARE
        .iter()
        .map(|(n, r, s)| (n.to_string(), r.as_bytes().to_vec(), *s))
        .collect();
    let big = "a".repeat(500 * 1024);
    bare.push((
        "headers over 400 KiB".into(),
        format!("GET /healthz HTTP/1.1\r\nHost: x\r\nX-Big: {big}\r\n\r\n").into_bytes(),
        431,
    ));
    for (name, raw, status) in &bare {
        let a = exchange(&addr, raw);
        assert_eq!(a.status, *status, "{name}: {:?}", a.headers);
        assert!(
            a.body.is_empty() && a.header("content-type").is_none(),
            "{name}: hyper answered with a body now ({:?}, {:?}): route it and update README",
            a.headers,
            String::from_utf8_lossy(&a.body)
        );
    }
    // And the daemon is still there.
    let a = exchange(
        &addr,
        b"GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n",
    );
    assert_eq!(a.status, 200);
}
