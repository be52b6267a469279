//! Helpers shared by the orient-wire integration tests: JSON comparison that treats
//! `0` and `0.0` as the same number, and round-trip checks.

use serde::{Serialize, de::DeserializeOwned};
use serde_json::Value;

/// Asserts two JSON values are equal, comparing numbers by value (`0 == 0.0`).
pub fn assert_json_eq(actual: &Value, expected: &Value) {
    assert!(
        json_eq(actual, expected),
        "JSON differs:\n actual:   {actual}\n expected: {expected}"
    );
}

fn json_eq(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => match (x.as_u64(), y.as_u64()) {
            (Some(x), Some(y)) => x == y,
            _ => x.as_f64() == y.as_f64(),
        },
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(x, y)| json_eq(x, y))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len()
                && x.iter()
                    .all(|(k, v)| y.get(k).is_some_and(|w| json_eq(v, w)))
        }
        _ => a == b,
    }
}

/// Parses `json` as `T`, checks that writing it back gives the same document (up to
/// number formatting) and that reading that back gives the same value; returns it.
pub fn round_trip<T>(json: &str) -> T
where
    T: Serialize + DeserializeOwned + PartialEq + std::fmt::Debug,
{
    let value: T =
        serde_json::from_str(json).unwrap_or_else(|e| panic!("{json}\n does not parse: {e}"));
    let written = serde_json::to_string(&value).expect("serialises");
    let expected: Value = serde_json::from_str(json).expect("is JSON");
    assert_json_eq(
        &serde_json::from_str(&written).expect("writes JSON"),
        &expected,
    );
    let again: T = serde_json::from_str(&written).expect("reads back");
    assert_eq!(again, value);
    value
}

/// The error message serde_json gives when `json` does not parse as `T`.
pub fn parse_err<T: DeserializeOwned + std::fmt::Debug>(json: &str) -> String {
    match serde_json::from_str::<T>(json) {
        Ok(v) => panic!("{json}\n parsed as {v:?}, expected an error"),
        Err(e) => e.to_string(),
    }
}
