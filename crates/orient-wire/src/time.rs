//! Times (`t_ns`) as JSON bodies and query strings spell them.
//!
//! A `t_ns` is an unsigned 64-bit integer. JSON has one number type, and JSON
//! Schema calls `605.0` an integer as much as `605`; Python's `json.dumps`
//! writes a float-typed time that way, and JavaScript cannot tell them apart.
//! So a number with an integral value in `[0, 2^64)` is that integer (`605.0`,
//! `6.05e2` are 605); a fraction, a negative number or anything at or above
//! 2^64 is refused (400). The value is the float's own, exactly: beyond 2^53
//! write integers to be exact (a float that large was rounded by its writer).

use serde::de::{self, Deserializer, Visitor};
use std::fmt;

/// 2^64 as an f64 (exact).
const TWO_POW_64: f64 = 18_446_744_073_709_551_616.0;

/// The integer an integral float stands for, if it is one in `[0, 2^64)`.
#[must_use]
pub fn integral_u64(x: f64) -> Option<u64> {
    // `as` is exact here: x is integral and within range.
    (x.fract() == 0.0 && (0.0..TWO_POW_64).contains(&x)).then_some(x as u64)
}

/// `text`: also from a string (a query parameter's value), as in a query.
struct TNs {
    text: bool,
}

impl Visitor<'_> for TNs {
    type Value = u64;
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("an integer time in ns, 0 ..= 18446744073709551615 (605 or 605.0)")
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<u64, E> {
        Ok(v)
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<u64, E> {
        u64::try_from(v).map_err(|_| E::invalid_value(de::Unexpected::Signed(v), &self))
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<u64, E> {
        integral_u64(v).ok_or_else(|| E::invalid_value(de::Unexpected::Float(v), &self))
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<u64, E> {
        if !self.text {
            return Err(E::invalid_type(de::Unexpected::Str(v), &self));
        }
        // Query strings: digits, or a decimal float with an integral value.
        v.parse::<u64>()
            .ok()
            .or_else(|| {
                let ok = !v.is_empty()
                    && v.bytes().all(|b| {
                        b.is_ascii_digit() || matches!(b, b'.' | b'e' | b'E' | b'+' | b'-')
                    });
                ok.then(|| v.parse::<f64>().ok().and_then(integral_u64))
                    .flatten()
            })
            .ok_or_else(|| E::invalid_value(de::Unexpected::Str(v), &self))
    }
}

/// Deserialises a `t_ns` from a JSON number (see the module docs).
pub fn de_t_ns<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
    d.deserialize_any(TNs { text: false })
}

/// Deserialises an optional `t_ns` from a query string's value (with
/// `#[serde(default)]`): `605` or `605.0`, as in a JSON body.
pub fn de_query_t_ns<'de, D: Deserializer<'de>>(d: D) -> Result<Option<u64>, D::Error> {
    d.deserialize_any(TNs { text: true }).map(Some)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Deserialize, Debug)]
    struct B {
        #[serde(deserialize_with = "de_t_ns")]
        t_ns: u64,
    }

    fn json(s: &str) -> Option<u64> {
        serde_json::from_str::<B>(&format!("{{\"t_ns\": {s}}}"))
            .ok()
            .map(|b| b.t_ns)
    }

    #[derive(serde::Deserialize, Debug)]
    struct Q {
        #[serde(default, deserialize_with = "de_query_t_ns")]
        t_ns: Option<u64>,
    }

    #[test]
    fn query_values_like_json_numbers() {
        let q = |s: &str| {
            serde_json::from_value::<Q>(serde_json::json!({ "t_ns": s }))
                .ok()
                .and_then(|q| q.t_ns)
        };
        assert_eq!(q("605"), Some(605));
        assert_eq!(q("605.0"), Some(605));
        assert_eq!(q("6.05e2"), Some(605));
        for bad in [
            "605.5",
            "-1",
            "",
            "inf",
            "NaN",
            "0x10",
            " 1",
            "18446744073709551616",
        ] {
            assert_eq!(q(bad), None, "{bad}");
        }
    }

    #[test]
    fn integral_numbers_are_times_fractions_and_negatives_are_not() {
        assert_eq!(json("605"), Some(605));
        assert_eq!(json("605.0"), Some(605));
        assert_eq!(json("6.05e2"), Some(605));
        assert_eq!(json("0.0"), Some(0));
        assert_eq!(json("-0.0"), Some(0));
        assert_eq!(json("18446744073709551615"), Some(u64::MAX));
        assert_eq!(json("1e19"), Some(10_000_000_000_000_000_000));
        for bad in [
            "605.5",
            "-1",
            "-1.0",
            "1.8446744073709552e19",
            "18446744073709551616",
            "5e-324",
            "\"605\"",
            "null",
            "true",
        ] {
            assert_eq!(json(bad), None, "{bad}");
        }
    }
}
