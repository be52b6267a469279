//! The durability driver: connects the engine to the store according to
//! `--durability` (none, snapshot, sync).

use crate::config::{Config, Durability};
use crate::error::ApiError;
use crate::metrics::Metrics;
use orient_engine::Engine;
use std::sync::Arc;

/// The durability driver.
pub struct Persistence {
    mode: Durability,
}

impl Persistence {
    /// Opens the store (if any) and loads persisted streams into `engine`.
    pub fn open(
        config: &Config,
        _engine: Arc<Engine>,
        _metrics: Arc<Metrics>,
    ) -> anyhow::Result<Self> {
        if config.durability != Durability::None {
            anyhow::bail!(
                "durability {:?} is not implemented yet: use --durability none",
                config.durability
            );
        }
        Ok(Self {
            mode: config.durability,
        })
    }

    /// Called after a stream changed; in sync mode waits for the commit.
    pub async fn after_write(&self, _id: &str) -> Result<(), ApiError> {
        match self.mode {
            Durability::None | Durability::Snapshot => Ok(()),
            Durability::Sync => Err(ApiError::Unavailable(
                "sync durability is not implemented".into(),
            )),
        }
    }

    /// Called after a stream was deleted.
    pub async fn after_delete(&self) -> Result<(), ApiError> {
        Ok(())
    }

    /// Final flush at shutdown.
    pub fn shutdown(&self) -> anyhow::Result<()> {
        Ok(())
    }
}
