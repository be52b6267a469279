//! The shape check of the small JSON request bodies: a JSON object wherever
//! the contract writes one, and nothing else.
//!
//! serde's derived `Deserialize` for a struct also accepts a JSON *array*,
//! reading the fields by position, so the derived DTOs alone would take `[]` as
//! a `PUT` body (a reset of the stream to every default). The contract calls
//! that the wrong shape (400), and a bad request must not change any state. So
//! for configuration and body patches the shape is checked on a
//! [`serde_json::Value`], then the bytes are read with the DTO (which keeps its
//! checks: unknown and duplicate members are errors). Sample bodies (large)
//! are read by the strict one-pass visitors of `orient_wire::strict`.

use serde_json::Value;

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
