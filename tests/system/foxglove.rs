//! `--foxglove`: a client of the Foxglove WebSocket protocol, written here
//! against the protocol's published spec (subprotocol `foxglove.sdk.v1`: JSON
//! text frames `serverInfo`, `advertise`, `unadvertise`, `subscribe`; binary
//! `MessageData` frames: opcode 0x01, u32 subscription id, u64 log time, the
//! message), connects to the real binary, sees every stream's two channels
//! with their schemas, subscribes, and finds in the `foxglove.FrameTransform`
//! (protobuf, decoded with the schema's field numbers) and in the attitude
//! document the quaternion HTTP reports; streams created later are
//! advertised and deleted ones unadvertised.

use crate::support::Orientd;
use prost::Message as _;
use serde_json::{Value, json};
use std::collections::HashMap;
use std::net::TcpStream;
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::{self, Message, client::IntoClientRequest};

/// `foxglove.FrameTransform` as its schema defines it (field numbers).
#[derive(Clone, PartialEq, prost::Message)]
struct FrameTransform {
    #[prost(message, optional, tag = "1")]
    timestamp: Option<Time>,
    #[prost(string, tag = "2")]
    parent_frame_id: String,
    #[prost(string, tag = "3")]
    child_frame_id: String,
    #[prost(message, optional, tag = "4")]
    translation: Option<Vector3>,
    #[prost(message, optional, tag = "5")]
    rotation: Option<Quaternion>,
}

#[derive(Clone, PartialEq, prost::Message)]
struct Time {
    #[prost(int64, tag = "1")]
    seconds: i64,
    #[prost(int32, tag = "2")]
    nanos: i32,
}

#[derive(Clone, PartialEq, prost::Message)]
struct Vector3 {
    #[prost(double, tag = "1")]
    x: f64,
    #[prost(double, tag = "2")]
    y: f64,
    #[prost(double, tag = "3")]
    z: f64,
}

#[derive(Clone, PartialEq, prost::Message)]
struct Quaternion {
    #[prost(double, tag = "1")]
    x: f64,
    #[prost(double, tag = "2")]
    y: f64,
    #[prost(double, tag = "3")]
    z: f64,
    #[prost(double, tag = "4")]
    w: f64,
}

/// An advertised channel.
#[derive(Debug, Clone)]
struct Channel {
    id: u64,
    encoding: String,
    schema_name: String,
    schema_encoding: String,
    schema: String,
}

/// A data message received on a subscription.
struct Data {
    subscription: u32,
    payload: Vec<u8>,
}

struct Client {
    ws: tungstenite::WebSocket<TcpStream>,
    /// Advertised channels by topic.
    channels: HashMap<String, Channel>,
    /// Channel ids unadvertised so far.
    unadvertised: Vec<u64>,
    data: Vec<Data>,
    next_subscription: u32,
}

impl Client {
    fn connect(port: u16) -> Client {
        let stream = TcpStream::connect(("127.0.0.1", port)).expect("connect to the Foxglove port");
        let mut req = format!("ws://127.0.0.1:{port}/")
            .into_client_request()
            .expect("request");
        req.headers_mut().insert(
            "sec-websocket-protocol",
            "foxglove.sdk.v1".parse().expect("header"),
        );
        let (ws, resp) = tungstenite::client::client(req, stream).expect("WebSocket handshake");
        // Reads return now and then so that the test can check its deadline.
        ws.get_ref()
            .set_read_timeout(Some(Duration::from_millis(200)))
            .expect("read timeout");
        assert_eq!(
            resp.headers()
                .get("sec-websocket-protocol")
                .and_then(|v| v.to_str().ok()),
            Some("foxglove.sdk.v1")
        );
        Client {
            ws,
            channels: HashMap::new(),
            unadvertised: Vec::new(),
            data: Vec::new(),
            next_subscription: 1,
        }
    }

    /// Reads frames for up to `wait` (or until `done` holds).
    fn pump_until(&mut self, wait: Duration, mut done: impl FnMut(&Client) -> bool) -> bool {
        let deadline = Instant::now() + wait;
        while Instant::now() < deadline {
            if done(self) {
                return true;
            }
            match self.ws.read() {
                Ok(Message::Text(t)) => self.on_text(&t),
                Ok(Message::Binary(b)) => {
                    assert!(b.len() >= 13, "short binary frame");
                    if b[0] == 0x01 {
                        self.data.push(Data {
                            subscription: u32::from_le_bytes(b[1..5].try_into().unwrap()),
                            payload: b[13..].to_vec(),
                        });
                    }
                }
                Ok(_) => {}
                // A timed-out read, or one a signal interrupted (EINTR: a
                // socket read with a timeout is never restarted), read
                // nothing: read again.
                Err(tungstenite::Error::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock
                            | std::io::ErrorKind::TimedOut
                            | std::io::ErrorKind::Interrupted
                    ) => {}
                Err(e) => panic!("WebSocket read failed: {e}"),
            }
        }
        done(self)
    }

    fn on_text(&mut self, text: &str) {
        let v: Value = serde_json::from_str(text).expect("JSON text frame");
        match v["op"].as_str() {
            Some("advertise") => {
                for c in v["channels"].as_array().expect("channels") {
                    let s = |k: &str| c[k].as_str().unwrap_or_default().to_string();
                    self.channels.insert(
                        s("topic"),
                        Channel {
                            id: c["id"].as_u64().expect("channel id"),
                            encoding: s("encoding"),
                            schema_name: s("schemaName"),
                            schema_encoding: s("schemaEncoding"),
                            schema: s("schema"),
                        },
                    );
                }
            }
            Some("unadvertise") => {
                for id in v["channelIds"].as_array().expect("channelIds") {
                    let id = id.as_u64().expect("id");
                    self.unadvertised.push(id);
                    self.channels.retain(|_, c| c.id != id);
                }
            }
            _ => {}
        }
    }

    fn subscribe(&mut self, topic: &str) -> u32 {
        let id = self.next_subscription;
        self.next_subscription += 1;
        let channel = self.channels[topic].id;
        let msg = json!({"op": "subscribe", "subscriptions": [{"id": id, "channelId": channel}]});
        self.ws
            .send(Message::Text(msg.to_string().into()))
            .expect("send subscribe");
        id
    }

    /// The newest payload on subscription `sub` received so far.
    fn latest(&self, sub: u32) -> Option<&[u8]> {
        self.data
            .iter()
            .rev()
            .find(|d| d.subscription == sub)
            .map(|d| d.payload.as_slice())
    }
}

/// A TCP port that was free a moment ago.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
}

/// Standard base64 (the protocol's encoding of binary schemas).
fn base64(s: &str) -> Vec<u8> {
    let val = |c: u8| -> u32 {
        match c {
            b'A'..=b'Z' => u32::from(c - b'A'),
            b'a'..=b'z' => u32::from(c - b'a') + 26,
            b'0'..=b'9' => u32::from(c - b'0') + 52,
            b'+' => 62,
            b'/' => 63,
            _ => panic!("not base64: {c}"),
        }
    };
    let bytes: Vec<u8> = s.bytes().filter(|&c| c != b'=').collect();
    let mut out = Vec::new();
    for chunk in bytes.chunks(4) {
        let mut n = 0u32;
        for (i, &c) in chunk.iter().enumerate() {
            n |= val(c) << (18 - 6 * i);
        }
        out.extend_from_slice(&n.to_be_bytes()[1..chunk.len()]);
    }
    out
}

fn quaternion(t: &FrameTransform) -> [f64; 4] {
    let q = t.rotation.clone().expect("rotation");
    [q.x, q.y, q.z, q.w]
}

fn quat_of(v: &Value) -> [f64; 4] {
    let a = v.as_array().expect("quaternion array");
    [0, 1, 2, 3].map(|i| a[i].as_f64().expect("number"))
}

#[test]
fn foxglove_clients_see_each_stream_as_a_transform_and_an_attitude() {
    let dir = tempfile::tempdir().expect("tempdir");
    let port = free_port();
    let fox = format!("127.0.0.1:{port}");
    let mut d = Orientd::start(
        &dir.path().join("data"),
        &["--no-shm", "--durability", "none", "--foxglove", &fox],
    );
    let http = reqwest::blocking::Client::new();
    let base = d.base();
    for id in ["fx.one", "fx-two"] {
        let r = http
            .put(format!("{base}/v1/streams/{id}"))
            .json(&json!({"initial_attitude": [0.0, 0.0, 0.6, 0.8]}))
            .send()
            .expect("PUT");
        assert_eq!(r.status().as_u16(), 201);
    }
    let post = |id: &str, t0: u64| -> Value {
        let r = http
            .post(format!("{base}/v1/streams/{id}/samples"))
            .json(&json!({"samples": [
                {"t_ns": t0, "gyro": [0.3, -0.2, 0.5]},
                {"t_ns": t0 + 10_000_000, "gyro": [0.31, -0.2, 0.5]},
                {"t_ns": t0 + 20_000_000, "gyro": [0.32, -0.21, 0.49]}]}))
            .send()
            .expect("POST");
        assert_eq!(r.status().as_u16(), 200);
        r.json().expect("answer")
    };
    post("fx.one", 1_000_000_000);

    let mut c = Client::connect(port);
    let topics = [
        "/orientd/fx.one/transform",
        "/orientd/fx.one/attitude",
        "/orientd/fx-two/transform",
        "/orientd/fx-two/attitude",
    ];
    assert!(
        c.pump_until(Duration::from_secs(10), |c| topics
            .iter()
            .all(|t| c.channels.contains_key(*t))),
        "advertised: {:?}",
        c.channels.keys().collect::<Vec<_>>()
    );
    let tf = c.channels[topics[0]].clone();
    assert_eq!(
        (
            tf.encoding.as_str(),
            tf.schema_name.as_str(),
            tf.schema_encoding.as_str()
        ),
        ("protobuf", "foxglove.FrameTransform", "protobuf")
    );
    let fds = prost_types::FileDescriptorSet::decode(&base64(&tf.schema)[..])
        .expect("the schema is a FileDescriptorSet");
    assert!(
        fds.file.iter().any(|f| f.package() == "foxglove"
            && f.message_type.iter().any(|m| m.name() == "FrameTransform")),
        "FrameTransform is in the advertised schema"
    );
    let att = c.channels[topics[1]].clone();
    assert_eq!(
        (att.encoding.as_str(), att.schema_encoding.as_str()),
        ("json", "jsonschema")
    );
    serde_json::from_str::<Value>(&att.schema).expect("a JSON schema");

    // A new subscriber gets the latest value at once: the attitude HTTP reports.
    let http_doc: Value = http
        .get(format!("{base}/v1/streams/fx.one/attitude"))
        .send()
        .expect("GET")
        .json()
        .expect("json");
    let sub_tf = c.subscribe(topics[0]);
    let sub_att = c.subscribe(topics[1]);
    assert!(
        c.pump_until(Duration::from_secs(10), |c| c.latest(sub_tf).is_some()
            && c.latest(sub_att).is_some()),
        "the latest value after subscribing"
    );
    let t = FrameTransform::decode(c.latest(sub_tf).unwrap()).expect("FrameTransform");
    assert_eq!(t.parent_frame_id, "world");
    assert_eq!(t.child_frame_id, "fx.one");
    let tr = t.translation.clone().expect("translation");
    assert_eq!([tr.x, tr.y, tr.z], [0.0; 3]);
    assert_eq!(quaternion(&t), quat_of(&http_doc["quaternion"]));
    let doc: Value = serde_json::from_slice(c.latest(sub_att).unwrap()).expect("JSON document");
    assert_eq!(
        doc, http_doc,
        "the attitude topic carries the HTTP document"
    );

    // Later batches arrive as they are accepted.
    let answer = post("fx.one", 2_000_000_000);
    let want = quat_of(&answer["attitude"]);
    assert!(
        c.pump_until(Duration::from_secs(10), |c| c
            .latest(sub_tf)
            .and_then(|p| FrameTransform::decode(p).ok())
            .is_some_and(|t| quaternion(&t) == want)),
        "a transform with the POST's attitude {want:?}"
    );
    let t = FrameTransform::decode(c.latest(sub_tf).unwrap()).unwrap();
    let ts = t.timestamp.expect("timestamp");
    assert_eq!((ts.seconds, ts.nanos), (2, 20_000_000), "the sample time");

    // Streams created later appear; deleted ones disappear.
    let r = http
        .put(format!("{base}/v1/streams/fx3"))
        .json(&json!({}))
        .send()
        .expect("PUT");
    assert_eq!(r.status().as_u16(), 201);
    assert!(
        c.pump_until(Duration::from_secs(10), |c| c
            .channels
            .contains_key("/orientd/fx3/transform")),
        "a new stream is advertised"
    );
    let gone = [c.channels[topics[2]].id, c.channels[topics[3]].id];
    let r = http
        .delete(format!("{base}/v1/streams/fx-two"))
        .send()
        .expect("DELETE");
    assert_eq!(r.status().as_u16(), 204);
    assert!(
        c.pump_until(Duration::from_secs(10), |c| gone
            .iter()
            .all(|id| c.unadvertised.contains(id))),
        "the deleted stream's channels are unadvertised"
    );
    assert!(c.channels.contains_key(topics[0]), "others stay");
    assert!(d.sigterm().success());
}

#[test]
fn foxglove_on_a_non_loopback_address_needs_insecure() {
    let out = std::process::Command::new(crate::support::bin("orientd"))
        .args([
            "--no-shm",
            "--durability",
            "none",
            "--foxglove",
            "0.0.0.0:0",
        ])
        .output()
        .expect("run orientd");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--insecure"), "{err}");
    assert!(out.stdout.is_empty(), "it never listened");
}
