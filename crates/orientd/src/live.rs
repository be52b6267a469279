//! The live topics that Foxglove and recordings share: their names, schemas
//! and how a stream's attitude becomes each message.
//!
//! Per stream `{id}`: `/orientd/{id}/transform` (`foxglove.FrameTransform`,
//! protobuf, parent frame `world`, child frame `{id}`) and
//! `/orientd/{id}/attitude` (the attitude document of
//! `GET /v1/streams/{id}/attitude`, JSON). Recordings add
//! `/orientd/{id}/samples` (`orientd.v1.SampleBatch`, protobuf).

use crate::convert::attitude_doc;
use foxglove::Encode;
use foxglove::messages::{FrameTransform, Quaternion, Timestamp, Vector3};
use orient_engine::AttitudeView;

/// The parent frame of every transform (the contract's world frame).
pub const WORLD_FRAME: &str = "world";

/// Schema name of the attitude topic.
pub const ATTITUDE_SCHEMA: &str = "orientd.v1.AttitudeDocument";

/// JSON Schema of the attitude topic. The document's one definition is
/// `AttitudeDoc` in `proto/openapi.yaml`; this only names it, so that
/// Foxglove's panels read the fields from the messages themselves.
pub const ATTITUDE_JSON_SCHEMA: &str = r#"{"title":"orientd attitude document","description":"The document of GET /v1/streams/{id}/attitude (proto/openapi.yaml, AttitudeDoc): t_ns, quaternion [x,y,z,w], matrix, euler {roll,pitch,yaw} rad, angular_velocity rad/s, samples.","type":"object"}"#;

/// The topic of a stream's transform.
#[must_use]
pub fn transform_topic(id: &str) -> String {
    format!("/orientd/{id}/transform")
}

/// The topic of a stream's attitude document.
#[must_use]
pub fn attitude_topic(id: &str) -> String {
    format!("/orientd/{id}/attitude")
}

/// The topic of a stream's recorded sample batches.
#[must_use]
pub fn samples_topic(id: &str) -> String {
    format!("/orientd/{id}/samples")
}

/// The stream id of one of the topics above (`None` for any other topic).
#[must_use]
pub fn stream_of_topic(topic: &str) -> Option<&str> {
    let rest = topic.strip_prefix("/orientd/")?;
    let (id, kind) = rest.rsplit_once('/')?;
    matches!(kind, "transform" | "attitude" | "samples").then_some(id)
}

/// The transform schema as the SDK defines it: (name, encoding, data).
#[must_use]
pub fn transform_schema() -> foxglove::Schema {
    FrameTransform::get_schema().unwrap_or_else(|| {
        // The SDK always has one for its well-known types.
        foxglove::Schema::new("foxglove.FrameTransform", "protobuf", Vec::new())
    })
}

/// The attitude topic's schema.
#[must_use]
pub fn attitude_schema() -> foxglove::Schema {
    foxglove::Schema::new(
        ATTITUDE_SCHEMA,
        "jsonschema",
        ATTITUDE_JSON_SCHEMA.as_bytes().to_vec(),
    )
}

/// A timestamp from a sample time (any epoch, as the stream's clock says).
fn timestamp(t_ns: u64) -> Timestamp {
    Timestamp::new(
        u32::try_from(t_ns / 1_000_000_000).unwrap_or(u32::MAX),
        (t_ns % 1_000_000_000) as u32,
    )
}

/// The stream's attitude as a `foxglove.FrameTransform`, protobuf-encoded.
#[must_use]
pub fn transform_message(id: &str, a: &AttitudeView) -> Vec<u8> {
    let [x, y, z, w] = orient_core::quat::to_xyzw(&a.attitude);
    let msg = FrameTransform {
        timestamp: a.t_ns.map(timestamp),
        parent_frame_id: WORLD_FRAME.to_string(),
        child_frame_id: id.to_string(),
        translation: Some(Vector3 {
            x: 0.0,
            y: 0.0,
            z: 0.0,
        }),
        rotation: Some(Quaternion { x, y, z, w }),
    };
    let mut buf = Vec::with_capacity(msg.encoded_len().unwrap_or(128));
    // Encoding into a growable Vec cannot run out of space.
    let _ = msg.encode(&mut buf);
    buf
}

/// The stream's attitude document, JSON.
#[must_use]
pub fn attitude_message(a: &AttitudeView) -> Vec<u8> {
    serde_json::to_vec(&attitude_doc(a)).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_name_their_stream() {
        assert_eq!(stream_of_topic(&transform_topic("a.b")), Some("a.b"));
        assert_eq!(stream_of_topic(&attitude_topic("x_1")), Some("x_1"));
        assert_eq!(stream_of_topic(&samples_topic("s")), Some("s"));
        assert_eq!(stream_of_topic("/orientd/s/other"), None);
        assert_eq!(stream_of_topic("/tf"), None);
    }

    #[test]
    fn transform_schema_is_the_sdks_protobuf() {
        let s = transform_schema();
        assert_eq!(s.name, "foxglove.FrameTransform");
        assert_eq!(s.encoding, "protobuf");
        assert!(!s.data.is_empty());
    }

    #[test]
    fn timestamps_split_seconds_and_nanoseconds() {
        let t = timestamp(3_000_000_007);
        assert_eq!((t.sec(), t.nsec()), (3, 7));
    }
}
