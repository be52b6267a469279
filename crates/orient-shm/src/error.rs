//! The adapter's errors: a bad configuration, or iceoryx2 refusing to create
//! something at start-up (everything later is counted and logged, not returned).

use thiserror::Error;

/// Why the shared-memory adapter could not be prepared or started.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum ShmError {
    /// A [`crate::ShmConfig`] field is out of range.
    #[error("invalid shared-memory configuration: {field} {problem}")]
    Config {
        /// The field's name.
        field: &'static str,
        /// What is wrong with it.
        problem: String,
    },
    /// iceoryx2 failed to create a node, service or port.
    #[error("iceoryx2 could not {what}: {detail}")]
    Iceoryx {
        /// What was being done ("open service orientd/v1/gyro", ...).
        what: String,
        /// iceoryx2's error.
        detail: String,
    },
    /// The adapter thread could not be spawned or died during start-up.
    #[error("the shared-memory thread failed: {0}")]
    Thread(String),
}

impl ShmError {
    pub(crate) fn iox(what: impl Into<String>, e: impl std::fmt::Debug) -> Self {
        ShmError::Iceoryx {
            what: what.into(),
            detail: format!("{e:?}"),
        }
    }
}
