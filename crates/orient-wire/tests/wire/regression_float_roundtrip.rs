//! Regression: JSON gyro rates must parse to exactly the f64 that was
//! written. serde_json's default float parser may be one ulp off; the
//! workspace enables its `float_roundtrip` feature, and this test (and the
//! HTTP conformance run, which compares attitudes bit for bit with a reference
//! engine) fails without it.

use orient_wire::json::SamplesRequest;

#[test]
fn json_rates_round_trip_bit_for_bit() {
    let mut x: u64 = 0x1234_5678_9abc_def0;
    let mut values = Vec::new();
    for _ in 0..20_000 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let v = f64::from_bits(x);
        if v.is_finite() {
            values.push(v);
        }
        values.push((x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0);
    }
    for chunk in values.chunks(3) {
        let g = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0.5),
            *chunk.get(2).unwrap_or(&0.25),
        ];
        let text = format!(
            r#"{{"samples":[{{"t_ns":1,"gyro":[{},{},{}]}}]}}"#,
            ryu_like(g[0]),
            ryu_like(g[1]),
            ryu_like(g[2])
        );
        let r: SamplesRequest = serde_json::from_str(&text).unwrap();
        for (got, want) in r.samples[0].gyro.iter().zip(g) {
            assert_eq!(got.to_bits(), want.to_bits(), "{text}");
        }
    }
}

/// The shortest representation that round-trips (what serde_json writes).
fn ryu_like(v: f64) -> String {
    serde_json::to_string(&v).unwrap()
}
