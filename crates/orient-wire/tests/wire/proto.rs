//! Protobuf: encode/decode round trips, the column shape check, conversions to
//! the JSON DTOs, and a drift test pinning the schema of `proto/orient.proto`.

use orient_wire::{
    NonFinite, ShapeError,
    json::{AttitudeDoc, Euler, MultiSamplesRequest, SampleJson, SamplesRequest, StreamSamples},
    pb, samples_from_pb, samples_iter, samples_to_pb,
};
use prost::Message;
use prost_types::{
    FileDescriptorSet,
    field_descriptor_proto::{Label, Type},
};

fn batch3() -> pb::SampleBatch {
    pb::SampleBatch {
        t_ns: vec![10, 20, 30],
        gyro: vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0],
        ..Default::default()
    }
}

#[test]
fn sample_batch_round_trips_through_bytes() {
    let batch = batch3();
    let bytes = batch.encode_to_vec();
    let back = pb::SampleBatch::decode(bytes.as_slice()).expect("decodes");
    assert_eq!(back, batch);
    assert_eq!(
        samples_from_pb(&back),
        Ok(vec![
            (10, [1.0, 2.0, 3.0]),
            (20, [4.0, 5.0, 6.0]),
            (30, [7.0, 8.0, 9.0])
        ])
    );
    assert_eq!(
        samples_to_pb(&samples_from_pb(&back).expect("shape")),
        batch
    );
    assert_eq!(samples_iter(&back).expect("shape").len(), 3);
}

#[test]
fn columns_are_packed_on_the_wire() {
    // t_ns = [1, 2]: tag 1, wire type 2 (length-delimited), 2 bytes, varints 1 and 2;
    // gyro = [0.0]: tag 2, wire type 2, 8 bytes of little-endian f64.
    let bytes = pb::SampleBatch {
        t_ns: vec![1, 2],
        gyro: vec![0.0],
        ..Default::default()
    }
    .encode_to_vec();
    assert_eq!(bytes, [0x0a, 2, 1, 2, 0x12, 8, 0, 0, 0, 0, 0, 0, 0, 0]);
    // A decoder also accepts the unpacked form (proto3 requires it).
    let unpacked = [0x08, 7, 0x08, 8];
    assert_eq!(
        pb::SampleBatch::decode(&unpacked[..])
            .expect("decodes")
            .t_ns,
        [7, 8]
    );
}

#[test]
fn mismatched_columns_are_a_shape_error() {
    for (t_ns, gyro) in [(1usize, 2usize), (1, 4), (2, 3), (0, 3), (3, 0)] {
        let batch = pb::SampleBatch {
            t_ns: (0..t_ns as u64).collect(),
            gyro: vec![0.0; gyro],
            ..Default::default()
        };
        let expected = ShapeError::GyroLength { t_ns, gyro };
        assert_eq!(samples_from_pb(&batch), Err(expected.clone()));
        assert!(samples_iter(&batch).is_err());
        assert_eq!(SamplesRequest::from_pb(&batch), Err(expected));
    }
    let err = ShapeError::GyroLength { t_ns: 2, gyro: 5 };
    assert_eq!(
        err.to_string(),
        "gyro has 5 values but 2 t_ns entries need exactly 6 (x, y, z per sample)"
    );
    assert_eq!(samples_from_pb(&pb::SampleBatch::default()), Ok(vec![]));
}

#[test]
fn garbage_bytes_do_not_decode() {
    assert!(pb::SampleBatch::decode(&[0x0a, 200][..]).is_err());
    assert!(pb::MultiBatch::decode(&[0xff, 0xff, 0xff][..]).is_err());
}

#[test]
fn non_finite_rates_survive_protobuf_and_are_caught() {
    let mut batch = batch3();
    batch.gyro[7] = f64::NAN;
    let back = pb::SampleBatch::decode(batch.encode_to_vec().as_slice()).expect("decodes");
    assert!(back.gyro[7].is_nan());
    assert_eq!(back.all_finite(), Err(NonFinite::in_sample(2, "gyro[1]")));
    assert_eq!(batch3().all_finite(), Ok(()));
}

#[test]
fn json_and_protobuf_requests_convert_both_ways() {
    let req = SamplesRequest {
        samples: vec![
            SampleJson {
                t_ns: 1,
                gyro: [0.1, 0.2, 0.3],
                acc: None,
                mag: None,
            },
            SampleJson {
                t_ns: 2,
                gyro: [0.0; 3],
                acc: None,
                mag: None,
            },
        ],
    };
    let pb = req.to_pb();
    assert_eq!(pb.len(), 2);
    assert_eq!(SamplesRequest::from_pb(&pb), Ok(req.clone()));

    let multi = MultiSamplesRequest {
        batches: vec![
            StreamSamples {
                stream: "a".into(),
                samples: req.samples.clone(),
            },
            StreamSamples {
                stream: "b".into(),
                samples: vec![],
            },
        ],
    };
    let bytes = multi.to_pb().encode_to_vec();
    let decoded = pb::MultiBatch::decode(bytes.as_slice()).expect("decodes");
    assert_eq!(MultiSamplesRequest::from_pb(&decoded), Ok(multi));

    // An absent batch is an empty one; a bad batch names its index.
    let holes = pb::MultiBatch {
        batches: vec![
            pb::StreamBatch {
                stream: "a".into(),
                batch: None,
            },
            pb::StreamBatch {
                stream: "b".into(),
                batch: Some(pb::SampleBatch {
                    t_ns: vec![1],
                    gyro: vec![],
                    ..Default::default()
                }),
            },
        ],
    };
    assert_eq!(
        StreamSamples::from_pb(&holes.batches[0]).map(|s| s.samples.len()),
        Ok(0)
    );
    assert_eq!(
        MultiSamplesRequest::from_pb(&holes),
        Err((1, ShapeError::GyroLength { t_ns: 1, gyro: 0 }))
    );
}

#[test]
fn attitude_converts_both_ways() {
    let doc = AttitudeDoc {
        t_ns: Some(42),
        quaternion: [0.0, 0.0, 0.5f64.sqrt(), 0.5f64.sqrt()],
        matrix: [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
        euler: Euler {
            roll: 0.0,
            pitch: 0.0,
            yaw: std::f64::consts::FRAC_PI_2,
        },
        angular_velocity: [0.0, 0.0, 1.0],
        samples: 9,
        gyro_bias: Some([0.01, -0.02, 0.03]),
        gyro_bias_sigma: Some(1e-3),
        rest: Some(true),
        mag_disturbed: Some(false),
        orientation_covariance: Some([1e-4, 0.0, 0.0, 0.0, 1e-4, 0.0, 0.0, 0.0, 4e-4]),
    };
    let msg = pb::Attitude::from(&doc);
    assert_eq!(
        msg.matrix,
        [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        "row-major"
    );
    let back = pb::Attitude::decode(msg.encode_to_vec().as_slice()).expect("decodes");
    assert_eq!(AttitudeDoc::try_from(&back), Ok(doc));

    // `t_ns` absent (before the first sample) stays absent, not 0.
    let none = pb::Attitude {
        t_ns: None,
        ..msg.clone()
    };
    let back = pb::Attitude::decode(none.encode_to_vec().as_slice()).expect("decodes");
    assert_eq!(back.t_ns, None);
    let zero = pb::Attitude {
        t_ns: Some(0),
        ..msg.clone()
    };
    let back = pb::Attitude::decode(zero.encode_to_vec().as_slice()).expect("decodes");
    assert_eq!(back.t_ns, Some(0));

    let short = pb::Attitude {
        quaternion: vec![0.0, 0.0, 1.0],
        ..msg
    };
    assert_eq!(
        AttitudeDoc::try_from(&short),
        Err(ShapeError::Length {
            field: "quaternion",
            expected: 4,
            found: 3
        })
    );
}

/// `(name, number, type, label)` of one field.
type FieldSpec = (&'static str, i32, Type, Label);

/// The schema this crate and its clients rely on. Changing a field number or type
/// breaks every deployed client: this test must fail first.
const SCHEMA: [(&str, &[FieldSpec]); 4] = [
    (
        "SampleBatch",
        &[
            ("t_ns", 1, Type::Uint64, Label::Repeated),
            ("gyro", 2, Type::Double, Label::Repeated),
            ("acc", 3, Type::Double, Label::Repeated),
            ("acc_index", 4, Type::Uint32, Label::Repeated),
            ("mag", 5, Type::Double, Label::Repeated),
            ("mag_index", 6, Type::Uint32, Label::Repeated),
        ],
    ),
    (
        "StreamBatch",
        &[
            ("stream", 1, Type::String, Label::Optional),
            ("batch", 2, Type::Message, Label::Optional),
        ],
    ),
    (
        "MultiBatch",
        &[("batches", 1, Type::Message, Label::Repeated)],
    ),
    (
        "Attitude",
        &[
            ("t_ns", 1, Type::Uint64, Label::Optional),
            ("quaternion", 2, Type::Double, Label::Repeated),
            ("matrix", 3, Type::Double, Label::Repeated),
            ("roll", 4, Type::Double, Label::Optional),
            ("pitch", 5, Type::Double, Label::Optional),
            ("yaw", 6, Type::Double, Label::Optional),
            ("angular_velocity", 7, Type::Double, Label::Repeated),
            ("samples", 8, Type::Uint64, Label::Optional),
            ("gyro_bias", 9, Type::Double, Label::Repeated),
            ("gyro_bias_sigma", 10, Type::Double, Label::Optional),
            ("rest", 11, Type::Bool, Label::Optional),
            ("mag_disturbed", 12, Type::Bool, Label::Optional),
            ("orientation_covariance", 13, Type::Double, Label::Repeated),
        ],
    ),
];

#[test]
fn proto_schema_has_not_drifted() {
    let fds = FileDescriptorSet::decode(pb::FILE_DESCRIPTOR_SET).expect("descriptor decodes");
    let file = fds
        .file
        .iter()
        .find(|f| f.name() == "orient.proto")
        .expect("orient.proto is in the descriptor set");
    assert_eq!(file.package(), "orientd.v1");
    assert_eq!(file.syntax(), "proto3");

    let names: Vec<&str> = file.message_type.iter().map(|m| m.name()).collect();
    assert_eq!(names, SCHEMA.map(|(n, _)| n), "message set changed");

    for (message, fields) in SCHEMA {
        let m = file
            .message_type
            .iter()
            .find(|m| m.name() == message)
            .expect("message present");
        let actual: Vec<(&str, i32, Type, Label)> = m
            .field
            .iter()
            .map(|f| (f.name(), f.number(), f.r#type(), f.label()))
            .collect();
        assert_eq!(actual, fields, "{message} fields changed");
        // Repeated scalars must stay packed (proto3 default; no `packed = false`).
        for f in &m.field {
            if f.label() == Label::Repeated && f.r#type() != Type::Message {
                assert_ne!(
                    f.options.as_ref().and_then(|o| o.packed),
                    Some(false),
                    "{message}.{}",
                    f.name()
                );
            }
        }
    }

    // `Attitude.t_ns` and the v1.1 scalars have explicit presence (proto3
    // `optional`), the rest do not.
    let attitude = file
        .message_type
        .iter()
        .find(|m| m.name() == "Attitude")
        .expect("Attitude");
    let t_ns = &attitude.field[0];
    assert_eq!(t_ns.proto3_optional, Some(true));
    let batch = &file
        .message_type
        .iter()
        .find(|m| m.name() == "StreamBatch")
        .expect("StreamBatch")
        .field[1];
    assert_eq!(batch.type_name(), ".orientd.v1.SampleBatch");
}

/// v1.1: `acc`/`mag` columns, whole (no index) or partial (with an index),
/// round-trip through bytes; bad lengths and indexes are shape errors.
#[test]
fn acc_and_mag_columns_round_trip_and_are_checked() {
    use orient_wire::samples::{json_from_pb, json_to_pb};
    let mut s: Vec<SampleJson> = (0..4)
        .map(|k| SampleJson::gyro(10 * (k + 1), [k as f64, 0.0, 0.0]))
        .collect();
    for x in &mut s {
        x.acc = Some([0.0, 0.0, 9.81]);
    }
    s[1].mag = Some([20.0, 0.0, -40.0]);
    s[3].mag = Some([21.0, 1.0, -41.0]);
    let pb = json_to_pb(&s);
    assert!(pb.acc_index.is_empty(), "every sample has acc: no index");
    assert_eq!(pb.acc.len(), 12);
    assert_eq!(pb.mag_index, [1, 3]);
    let bytes = pb.encode_to_vec();
    let back = pb::SampleBatch::decode(bytes.as_slice()).expect("decodes");
    assert_eq!(json_from_pb(&back), Ok(s.clone()));
    assert_eq!(
        SamplesRequest::from_pb(&back).map(|r| r.samples),
        Ok(s.clone())
    );
    // A v1 batch (gyro only) reads as gyro-only samples.
    let v1 = pb::SampleBatch {
        t_ns: vec![1],
        gyro: vec![0.0; 3],
        ..Default::default()
    };
    assert_eq!(json_from_pb(&v1), Ok(vec![SampleJson::gyro(1, [0.0; 3])]));

    let bad = |edit: fn(&mut pb::SampleBatch)| {
        let mut b = pb.clone();
        edit(&mut b);
        json_from_pb(&b).expect_err("a shape error")
    };
    assert!(matches!(
        bad(|b| b.acc.truncate(11)),
        ShapeError::ColumnLength { field: "acc", .. }
    ));
    assert!(matches!(
        bad(|b| b.mag.push(1.0)),
        ShapeError::ColumnLength { field: "mag", .. }
    ));
    assert!(matches!(
        bad(|b| b.mag_index = vec![3, 1]),
        ShapeError::BadIndex {
            field: "mag_index",
            position: 1,
            ..
        }
    ));
    assert!(matches!(
        bad(|b| b.mag_index = vec![1, 1]),
        ShapeError::BadIndex {
            field: "mag_index",
            ..
        }
    ));
    assert!(matches!(
        bad(|b| b.mag_index = vec![1, 4]),
        ShapeError::BadIndex {
            field: "mag_index",
            value: 4,
            ..
        }
    ));
    assert!(matches!(
        bad(|b| b.acc_index = vec![0]),
        ShapeError::ColumnLength { field: "acc", .. }
    ));
}
