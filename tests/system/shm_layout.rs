//! The #[repr(C)] payloads of orient-wire match `proto/orientd_shm.h`: every
//! documented size, alignment and field offset in the header's `_Static_assert`s,
//! and the type names, are checked against the Rust side; the header itself is
//! compiled by the C compiler so the documented values are also C's.

use orient_wire::shm::{
    ATTITUDE_TYPE_NAME, Attitude, ESTIMATED_ATTITUDE_TYPE_NAME, EstimatedAttitude,
    GYRO_BATCH_HEADER_TYPE_NAME, GYRO_SAMPLE_TYPE_NAME, GyroBatchHeader, GyroSample,
    INGEST_RESULT_TYPE_NAME, IngestResult, SENSOR_SAMPLE_TYPE_NAME, SensorSample,
};
use std::collections::HashMap;
use std::mem::{align_of, offset_of, size_of};

fn header() -> String {
    let p = concat!(env!("CARGO_MANIFEST_DIR"), "/../proto/orientd_shm.h");
    std::fs::read_to_string(p).expect("proto/orientd_shm.h")
}

/// `(kind, struct, field) -> value` for every `_Static_assert` line, where kind
/// is `sizeof`, `_Alignof` or `offsetof`.
fn documented() -> HashMap<(String, String, String), usize> {
    let mut m = HashMap::new();
    for line in header().lines() {
        let Some(rest) = line.trim().strip_prefix("_Static_assert(") else {
            continue;
        };
        let (expr, _) = rest.split_once(',').unwrap_or((rest, ""));
        // `offsetof(a, b) == N`: the first comma is inside the call.
        let expr = if expr.starts_with("offsetof") {
            rest.split_once(')')
                .map(|(a, b)| format!("{a}){}", b.split(',').next().unwrap()))
                .unwrap()
        } else {
            expr.to_string()
        };
        let (call, value) = expr.split_once("==").expect("== in _Static_assert");
        let value: usize = value.trim().parse().expect("a number");
        let (kind, args) = call.trim().split_once('(').expect("a call");
        let args = args.trim_end_matches(')');
        let (ty, field) = match args.split_once(',') {
            Some((t, f)) => (t.trim().to_string(), f.trim().to_string()),
            None => (args.trim().to_string(), String::new()),
        };
        m.insert((kind.to_string(), ty, field), value);
    }
    m
}

macro_rules! check_struct {
    ($doc:expr, $seen:expr, $c:literal, $t:ty, [$($f:ident),*]) => {{
        let mut get = |kind: &str, field: &str| {
            $seen.push((kind.to_string(), $c.to_string(), field.to_string()));
            *$doc
                .get(&(kind.to_string(), $c.to_string(), field.to_string()))
                .unwrap_or_else(|| panic!("header documents no {kind}({}, {field})", $c))
        };
        assert_eq!(size_of::<$t>(), get("sizeof", ""), "sizeof {}", $c);
        assert_eq!(align_of::<$t>(), get("_Alignof", ""), "_Alignof {}", $c);
        $(
            assert_eq!(offset_of!($t, $f), get("offsetof", stringify!($f)),
                "offsetof({}, {})", $c, stringify!($f));
        )*
    }};
}

#[test]
fn rust_payloads_match_the_documented_layout() {
    let doc = documented();
    let mut seen = Vec::new();
    check_struct!(doc, seen, "orientd_gyro_sample", GyroSample, [t_ns, gyro]);
    check_struct!(
        doc,
        seen,
        "orientd_sensor_sample",
        SensorSample,
        [t_ns, flags, reserved, gyro, acc, mag]
    );
    check_struct!(
        doc,
        seen,
        "orientd_gyro_batch_header",
        GyroBatchHeader,
        [shm_key, batch_seq]
    );
    check_struct!(
        doc,
        seen,
        "orientd_ingest_result",
        IngestResult,
        [shm_key, batch_seq, accepted, t_ns, status, index]
    );
    check_struct!(
        doc,
        seen,
        "orientd_attitude",
        Attitude,
        [
            shm_key,
            t_ns,
            samples,
            flags,
            reserved,
            quaternion,
            matrix,
            angular_velocity,
            angular_acceleration,
            centrifugal,
            coriolis,
            euler,
            total
        ]
    );
    check_struct!(
        doc,
        seen,
        "orientd_estimated_attitude",
        EstimatedAttitude,
        [
            attitude,
            flags,
            reserved,
            gyro_bias,
            gyro_bias_sigma,
            orientation_covariance
        ]
    );
    // Every documented value was checked (none is stale), and no payload has padding.
    assert_eq!(
        seen.len(),
        doc.len(),
        "header documents values the test does not check"
    );
    assert_eq!(size_of::<Attitude>(), 3 * 8 + 2 * 4 + (4 + 9 + 3 * 6) * 8);
    assert_eq!(size_of::<SensorSample>(), 8 + 2 * 4 + 9 * 8);
    assert_eq!(
        size_of::<EstimatedAttitude>(),
        size_of::<Attitude>() + 2 * 4 + (3 + 1 + 9) * 8
    );
}

#[test]
fn type_names_match_the_header() {
    let h = header();
    for (define, value) in [
        ("ORIENTD_GYRO_SAMPLE_TYPE_NAME", GYRO_SAMPLE_TYPE_NAME),
        (
            "ORIENTD_GYRO_BATCH_HEADER_TYPE_NAME",
            GYRO_BATCH_HEADER_TYPE_NAME,
        ),
        ("ORIENTD_INGEST_RESULT_TYPE_NAME", INGEST_RESULT_TYPE_NAME),
        ("ORIENTD_ATTITUDE_TYPE_NAME", ATTITUDE_TYPE_NAME),
        ("ORIENTD_SENSOR_SAMPLE_TYPE_NAME", SENSOR_SAMPLE_TYPE_NAME),
        (
            "ORIENTD_ESTIMATED_ATTITUDE_TYPE_NAME",
            ESTIMATED_ATTITUDE_TYPE_NAME,
        ),
    ] {
        assert!(
            h.contains(&format!("#define {define} \"{value}\"")),
            "{define} is not {value:?} in the header"
        );
    }
    let names = type_names();
    assert_eq!(
        names,
        [
            GYRO_SAMPLE_TYPE_NAME,
            GYRO_BATCH_HEADER_TYPE_NAME,
            INGEST_RESULT_TYPE_NAME,
            ATTITUDE_TYPE_NAME,
            SENSOR_SAMPLE_TYPE_NAME,
            ESTIMATED_ATTITUDE_TYPE_NAME
        ]
    );
}

// Reading the type name iceoryx2 announces is an `unsafe fn` of ZeroCopySend
// (it must not be called on types whose name is not unique); this test only
// reads it for comparison.
#[allow(unsafe_code)]
fn type_names() -> [&'static str; 6] {
    use iceoryx2::prelude::ZeroCopySend;
    // SAFETY: type_name has no preconditions beyond the trait's; it returns
    // the `#[type_name]` literal.
    unsafe {
        [
            GyroSample::type_name(),
            GyroBatchHeader::type_name(),
            IngestResult::type_name(),
            Attitude::type_name(),
            SensorSample::type_name(),
            EstimatedAttitude::type_name(),
        ]
    }
}

#[test]
fn header_compiles_as_c11_with_its_asserts() {
    let p = concat!(env!("CARGO_MANIFEST_DIR"), "/../proto/orientd_shm.h");
    let out = std::process::Command::new("cc")
        .args([
            "-std=c11",
            "-Wall",
            "-Wextra",
            "-Wpadded",
            "-Werror",
            "-fsyntax-only",
            "-x",
            "c",
            p,
        ])
        .output();
    match out {
        Ok(o) => assert!(
            o.status.success(),
            "cc rejected the header:\n{}",
            String::from_utf8_lossy(&o.stderr)
        ),
        Err(e) if std::env::var_os("CI").is_none() => {
            eprintln!("SKIPPED: no C compiler (cc: {e}); set CI to make this fail");
        }
        Err(e) => panic!("CI is set but cc cannot run: {e}"),
    }
}
