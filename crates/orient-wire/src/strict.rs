//! The one reader of the JSON sample bodies: strict, one-pass visitors for
//! [`SampleJson`], [`SamplesRequest`], [`StreamSamples`] and
//! [`MultiSamplesRequest`], used by the daemon, the load harness and the
//! examples alike.
//!
//! Why by hand: serde's derived `Deserialize` for a struct also accepts a JSON
//! *array*, reading the fields by position, so a derived reader would take
//! `{"samples": [[5, [0, 0, 0]]]}` as a sample. The contract calls that the
//! wrong shape (400), so these visitors accept maps only. Unknown and repeated
//! members are errors; `"acc": null` / `"mag": null` read as absent; a vector
//! with other than 3 numbers is an error (serde's "invalid length").

use std::fmt;

use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::{Deserialize, de::SeqAccess};

use crate::json::{MultiSamplesRequest, SampleJson, SamplesRequest, StreamSamples};

#[derive(Deserialize)]
#[serde(field_identifier)]
enum SampleField {
    #[serde(rename = "t_ns")]
    TNs,
    #[serde(rename = "gyro")]
    Gyro,
    #[serde(rename = "acc")]
    Acc,
    #[serde(rename = "mag")]
    Mag,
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

/// A sample's `t_ns`: an integer, or a number with an integral value
/// (`605.0`; see [`crate::time`]).
struct TNs(u64);

impl<'de> Deserialize<'de> for TNs {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        crate::time::de_t_ns(d).map(TNs)
    }
}

impl<'de> Deserialize<'de> for SampleJson {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = SampleJson;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(
                    r#"a sample object {"t_ns": u64, "gyro": [x, y, z]} (optional "acc", "mag")"#,
                )
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<SampleJson, A::Error> {
                // `acc`/`mag`: the outer Option is "seen", the inner one `null`.
                let (mut t_ns, mut gyro) = (None, None);
                let (mut acc, mut mag): (Option<Option<_>>, Option<Option<_>>) = (None, None);
                while let Some(k) = map.next_key()? {
                    match k {
                        SampleField::TNs => once(&mut map, &mut t_ns, "t_ns")?,
                        SampleField::Gyro => once(&mut map, &mut gyro, "gyro")?,
                        SampleField::Acc => once(&mut map, &mut acc, "acc")?,
                        SampleField::Mag => once(&mut map, &mut mag, "mag")?,
                    }
                }
                let t_ns: Option<TNs> = t_ns;
                Ok(SampleJson {
                    t_ns: t_ns.ok_or_else(|| de::Error::missing_field("t_ns"))?.0,
                    gyro: gyro.ok_or_else(|| de::Error::missing_field("gyro"))?,
                    acc: acc.flatten(),
                    mag: mag.flatten(),
                })
            }
        }
        d.deserialize_map(V)
    }
}

/// A JSON array of sample objects, read element by element into one `Vec`.
struct SampleList(Vec<SampleJson>);

impl<'de> Deserialize<'de> for SampleList {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = SampleList;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("an array of sample objects")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<SampleList, A::Error> {
                // The size hint is untrusted: cap the first allocation.
                let mut v = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(4096));
                while let Some(s) = seq.next_element::<SampleJson>()? {
                    v.push(s);
                }
                Ok(SampleList(v))
            }
        }
        d.deserialize_seq(V)
    }
}

impl<'de> Deserialize<'de> for SamplesRequest {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = SamplesRequest;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(r#"an object {"samples": [...]}"#)
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<SamplesRequest, A::Error> {
                let mut samples: Option<SampleList> = None;
                while let Some(SamplesField::Samples) = map.next_key()? {
                    once(&mut map, &mut samples, "samples")?;
                }
                let s = samples.ok_or_else(|| de::Error::missing_field("samples"))?;
                Ok(SamplesRequest { samples: s.0 })
            }
        }
        d.deserialize_map(V)
    }
}

impl<'de> Deserialize<'de> for StreamSamples {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = StreamSamples;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(r#"a batch object {"stream": "id", "samples": [...]}"#)
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<StreamSamples, A::Error> {
                let mut stream: Option<String> = None;
                let mut samples: Option<SampleList> = None;
                while let Some(k) = map.next_key()? {
                    match k {
                        BatchField::Stream => once(&mut map, &mut stream, "stream")?,
                        BatchField::Samples => once(&mut map, &mut samples, "samples")?,
                    }
                }
                Ok(StreamSamples {
                    stream: stream.ok_or_else(|| de::Error::missing_field("stream"))?,
                    samples: samples
                        .ok_or_else(|| de::Error::missing_field("samples"))?
                        .0,
                })
            }
        }
        d.deserialize_map(V)
    }
}

impl<'de> Deserialize<'de> for MultiSamplesRequest {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = MultiSamplesRequest;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(r#"an object {"batches": [...]}"#)
            }
            fn visit_map<A: MapAccess<'de>>(
                self,
                mut map: A,
            ) -> Result<MultiSamplesRequest, A::Error> {
                let mut batches: Option<Vec<StreamSamples>> = None;
                while let Some(MultiField::Batches) = map.next_key()? {
                    once(&mut map, &mut batches, "batches")?;
                }
                Ok(MultiSamplesRequest {
                    batches: batches.ok_or_else(|| de::Error::missing_field("batches"))?,
                })
            }
        }
        d.deserialize_map(V)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(s: &str) -> Result<SampleJson, String> {
        serde_json::from_str(s).map_err(|e| e.to_string())
    }

    #[test]
    fn objects_only_and_exact_members() {
        assert_eq!(
            sample(r#"{"t_ns": 5, "gyro": [1, 2, 3]}"#),
            Ok(SampleJson::gyro(5, [1.0, 2.0, 3.0]))
        );
        let full = sample(r#"{"mag": [7, 8, 9], "t_ns": 5, "acc": [4, 5, 6], "gyro": [1, 2, 3]}"#)
            .unwrap();
        assert_eq!(full.acc, Some([4.0, 5.0, 6.0]));
        assert_eq!(full.mag, Some([7.0, 8.0, 9.0]));
        let nulls = sample(r#"{"t_ns": 5, "gyro": [1, 2, 3], "acc": null, "mag": null}"#).unwrap();
        assert_eq!(nulls, SampleJson::gyro(5, [1.0, 2.0, 3.0]));
        for bad in [
            r#"[5, [1, 2, 3]]"#,
            r#"{"t_ns": 5, "gyro": [1, 2, 3], "acc": [1, 2]}"#,
            r#"{"t_ns": 5, "gyro": [1, 2, 3], "mag": [1, 2, 3, 4]}"#,
            r#"{"t_ns": 5, "gyro": [1, 2, 3], "acc": null, "acc": [1, 2, 3]}"#,
            r#"{"t_ns": 5, "gyro": [1, 2, 3], "acc": "x"}"#,
            r#"{"t_ns": 5, "gyro": [1, 2, 3], "accel": [1, 2, 3]}"#,
            r#"{"t_ns": 5}"#,
        ] {
            assert!(sample(bad).is_err(), "{bad} must be refused");
        }
    }

    #[test]
    fn bodies_are_objects_too() {
        let r: SamplesRequest = serde_json::from_str(
            r#"{"samples": [{"t_ns": 1, "gyro": [0, 0, 0], "acc": [0, 0, 9.81]}]}"#,
        )
        .unwrap();
        assert_eq!(r.samples[0].acc, Some([0.0, 0.0, 9.81]));
        assert!(serde_json::from_str::<SamplesRequest>(r#"[[]]"#).is_err());
        assert!(
            serde_json::from_str::<SamplesRequest>(r#"{"samples": [[1, [0, 0, 0]]]}"#).is_err()
        );
        let m: MultiSamplesRequest = serde_json::from_str(
            r#"{"batches": [{"stream": "a", "samples": [{"t_ns": 1, "gyro": [0, 0, 0], "mag": [1, 0, 0]}]}]}"#,
        )
        .unwrap();
        assert_eq!(m.batches[0].samples[0].mag, Some([1.0, 0.0, 0.0]));
        assert!(
            serde_json::from_str::<MultiSamplesRequest>(r#"{"batches": [["a", []]]}"#).is_err()
        );
    }
}
