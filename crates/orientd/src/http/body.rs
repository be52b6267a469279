//! Strict readers of the JSON request bodies: a JSON object wherever the
//! contract writes one, and nothing else.
//!
//! serde's derived `Deserialize` for a struct also accepts a JSON *array*,
//! reading the fields by position, so the derived DTOs alone would take `[]` as
//! a `PUT` body (a reset of the stream to every default) and
//! `{"samples": [[5, [0, 0, 0]]]}` as a sample. The contract calls those the
//! wrong shape (400), and a bad request must not change any state. So:
//!
//! - samples (large bodies): hand-written visitors that accept maps only and
//!   build the engine's samples in one pass, without an intermediate DTO;
//! - configuration and body patches (small bodies): the shape is checked on a
//!   [`serde_json::Value`], then the bytes are read with the DTO (which keeps
//!   its checks: unknown and duplicate members are errors).

use orient_engine::Sample;
use serde::Deserialize;
use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde_json::Value;
use std::fmt;

/// `{"samples": [{"t_ns": u64, "gyro": [x, y, z]}, ...]}`.
pub(crate) struct SamplesBody(pub Vec<Sample>);

/// `{"batches": [{"stream": "id", "samples": [...]}, ...]}`: `(stream, samples)`.
pub(crate) struct MultiBody(pub Vec<(String, Vec<Sample>)>);

/// One sample, from an object only.
struct StrictSample(Sample);

/// One batch of a multi-stream request, from an object only.
struct StrictBatch(String, Vec<Sample>);

#[derive(Deserialize)]
#[serde(field_identifier)]
enum SampleField {
    #[serde(rename = "t_ns")]
    TNs,
    #[serde(rename = "gyro")]
    Gyro,
}

#[derive(Deserialize)]
#[serde(field_identifier)]
enum SamplesField {
    #[serde(rename = "samples")]
    Samples,
}

#[derive(Deserialize)]
#[serde(field_identifier)]
enum MultiField {
    #[serde(rename = "batches")]
    Batches,
}

#[derive(Deserialize)]
#[serde(field_identifier)]
enum BatchField {
    #[serde(rename = "stream")]
    Stream,
    #[serde(rename = "samples")]
    Samples,
}

/// Reads `Some(value)` into `slot`, refusing a second occurrence.
fn once<'de, A: MapAccess<'de>, T: Deserialize<'de>>(
    map: &mut A,
    slot: &mut Option<T>,
    name: &'static str,
) -> Result<(), A::Error> {
    if slot.is_some() {
        return Err(de::Error::duplicate_field(name));
    }
    *slot = Some(map.next_value()?);
    Ok(())
}

fn samples_of(v: Vec<StrictSample>) -> Vec<Sample> {
    v.into_iter().map(|s| s.0).collect()
}

impl<'de> Deserialize<'de> for StrictSample {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = StrictSample;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(r#"a sample object {"t_ns": u64, "gyro": [x, y, z]}"#)
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<StrictSample, A::Error> {
                let (mut t_ns, mut gyro) = (None, None);
                while let Some(k) = map.next_key()? {
                    match k {
                        SampleField::TNs => once(&mut map, &mut t_ns, "t_ns")?,
                        SampleField::Gyro => once(&mut map, &mut gyro, "gyro")?,
                    }
                }
                Ok(StrictSample(Sample {
                    t_ns: t_ns.ok_or_else(|| de::Error::missing_field("t_ns"))?,
                    gyro: gyro.ok_or_else(|| de::Error::missing_field("gyro"))?,
                }))
            }
        }
        d.deserialize_map(V)
    }
}

impl<'de> Deserialize<'de> for SamplesBody {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = SamplesBody;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(r#"an object {"samples": [...]}"#)
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<SamplesBody, A::Error> {
                let mut samples: Option<Vec<StrictSample>> = None;
                while let Some(SamplesField::Samples) = map.next_key()? {
                    once(&mut map, &mut samples, "samples")?;
                }
                let s = samples.ok_or_else(|| de::Error::missing_field("samples"))?;
                Ok(SamplesBody(samples_of(s)))
            }
        }
        d.deserialize_map(V)
    }
}

impl<'de> Deserialize<'de> for StrictBatch {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = StrictBatch;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(r#"a batch object {"stream": "id", "samples": [...]}"#)
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<StrictBatch, A::Error> {
                let mut stream: Option<String> = None;
                let mut samples: Option<Vec<StrictSample>> = None;
                while let Some(k) = map.next_key()? {
                    match k {
                        BatchField::Stream => once(&mut map, &mut stream, "stream")?,
                        BatchField::Samples => once(&mut map, &mut samples, "samples")?,
                    }
                }
                Ok(StrictBatch(
                    stream.ok_or_else(|| de::Error::missing_field("stream"))?,
                    samples_of(samples.ok_or_else(|| de::Error::missing_field("samples"))?),
                ))
            }
        }
        d.deserialize_map(V)
    }
}

impl<'de> Deserialize<'de> for MultiBody {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = MultiBody;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(r#"an object {"batches": [...]}"#)
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<MultiBody, A::Error> {
                let mut batches: Option<Vec<StrictBatch>> = None;
                while let Some(MultiField::Batches) = map.next_key()? {
                    once(&mut map, &mut batches, "batches")?;
                }
                let b = batches.ok_or_else(|| de::Error::missing_field("batches"))?;
                Ok(MultiBody(b.into_iter().map(|b| (b.0, b.1)).collect()))
            }
        }
        d.deserialize_map(V)
    }
}

/// Checks that `v` is an object and that each member named in `objects`, when
/// present and not `null`, is an object too.
pub(crate) fn check_objects(v: &Value, what: &str, objects: &[&str]) -> Result<(), String> {
    let Some(map) = v.as_object() else {
        return Err(format!("{what} must be a JSON object, not {}", kind(v)));
    };
    for name in objects {
        match map.get(*name) {
            None | Some(Value::Null | Value::Object(_)) => {}
            Some(other) => {
                return Err(format!(
                    "{what}: `{name}` must be a JSON object, not {}",
                    kind(other)
                ));
            }
        }
    }
    Ok(())
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}
