//! Stream ids (1–128 chars of `[A-Za-z0-9._-]`) and their shared-memory keys.

use crate::error::ConfigError;
use std::fmt;
use std::sync::Arc;

/// The characters of a stream id, `[A-Za-z0-9._-]` (names that iceoryx2 and
/// the file system take as they are; the shared-memory prefixes use them too).
#[must_use]
pub fn is_id_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-')
}

/// A validated stream id: 1–128 characters of `[A-Za-z0-9._-]`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct StreamId(Arc<str>);

impl StreamId {
    /// The longest id accepted, in bytes (= characters, ids are ASCII).
    pub const MAX_LEN: usize = 128;

    /// Validates `s` as a stream id.
    pub fn parse(s: &str) -> Result<Self, ConfigError> {
        if s.is_empty() || s.len() > Self::MAX_LEN {
            return Err(ConfigError::InvalidId {
                reason: format!("length {} is outside 1..=128", s.chars().count()),
            });
        }
        if let Some((i, c)) = s.char_indices().find(|&(_, c)| !is_id_char(c)) {
            return Err(ConfigError::InvalidId {
                reason: format!("character {c:?} at byte {i} is not in [A-Za-z0-9._-]"),
            });
        }
        Ok(Self(Arc::from(s)))
    }

    /// The id as a string slice.
    #[must_use]
    pub fn as_str(&self) -> &str {
        &self.0
    }

    pub(crate) fn arc(&self) -> &Arc<str> {
        &self.0
    }
}

impl fmt::Display for StreamId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// The shared-memory key of a stream id: FNV-1a (64 bit) of the id's bytes,
/// followed by `salt` as 8 little-endian bytes when `salt > 0`.
/// Deterministic: an id has the same key across restarts and after a delete
/// and re-create. The engine uses `salt = 0` only and refuses to create an id
/// whose key another live stream has ([`crate::CreateError::KeyTaken`]);
/// salted keys exist only in state persisted by older versions (the key is
/// persisted with the stream and kept).
#[must_use]
pub fn shm_key_for(id: &str, salt: u64) -> u64 {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    let mut h = OFFSET;
    let salt_bytes = salt.to_le_bytes();
    let extra: &[u8] = if salt == 0 { &[] } else { &salt_bytes };
    for &b in id.as_bytes().iter().chain(extra) {
        h ^= u64::from(b);
        h = h.wrapping_mul(PRIME);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids() {
        assert!(StreamId::parse("robot-7.imu_0").is_ok());
        assert!(StreamId::parse(&"a".repeat(128)).is_ok());
        assert!(StreamId::parse(&"a".repeat(129)).is_err());
        assert!(StreamId::parse("").is_err());
        for bad in ["a b", "a/b", "ä", "a%20", "a\0"] {
            assert!(StreamId::parse(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn fnv1a_known_values() {
        // Published FNV-1a 64 test vectors.
        assert_eq!(shm_key_for("", 0), 0xcbf2_9ce4_8422_2325);
        assert_eq!(shm_key_for("a", 0), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(shm_key_for("foobar", 0), 0x8594_4171_f739_67e8);
        assert_ne!(shm_key_for("a", 1), shm_key_for("a", 0));
    }
}
