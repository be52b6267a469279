//! orientd: the daemon around the engine — HTTP adapter (axum), WebSocket
//! push, auth, metrics, and the durability driver.
//!
//! Key design decision: this crate translates and schedules, it does not
//! compute. Every rule about streams and samples lives in `orient-engine`;
//! handlers parse bytes into engine calls and engine results into the
//! contract's documents. The binary (`src/main.rs`) only parses the config,
//! binds, prints the `listening on` line and calls [`App::serve`].

pub mod app;
pub mod auth;
pub mod config;
pub mod convert;
pub mod dashboard;
pub mod error;
pub mod foxglove;
pub mod http;
pub mod live;
pub mod metrics;
pub mod panic;
pub mod persist;
pub mod record;
pub mod ws;

pub use app::{App, AppState};
pub use config::{Config, Durability, RawConfig};
