//! orient-load: a load-test harness that treats orientd as a black box.
//!
//! Key design decision: the harness knows the daemon only through its wire types
//! (`orient-wire`) and its documented HTTP API, so what it measures and verifies
//! is what any client would see. The one piece of the daemon's code it uses is
//! orient-core's integrator, as an *offline reference* for replayed recordings
//! (checking transport and bookkeeping); closed-form motions are checked against
//! truth computed without orient-core (checking the math). See [`verify`].
//!
//! Shape of a run ([`run`], one module per phase): check the daemon is
//! reachable and the token is accepted, scrape `/metrics`, create N streams
//! (`run.rs`), then K sender tasks (`sender.rs`: each with its own keep-alive
//! connection and one request in flight) send B-sample batches on schedule,
//! while freshness readers (`freshness.rs`) poll `GET attitude` of a few
//! streams and a progress bar (`progress.rs`) shows the rates; at the end
//! every stream's attitude and counters are read and compared with the
//! harness's ledger, `/metrics` is scraped again, and a [`Report`] is built.
//! Why a run cannot be carried out is a [`LoadError`] (`error.rs`).
//!
//! Transports: sample batches go through [`transport::Transport`]: HTTP, or
//! shared memory (`--transport shm`, [`shm`]), where batches are published on
//! the daemon's iceoryx2 gyro service, outcomes come from its results service,
//! and freshness is measured by one subscriber of the daemon's all-streams
//! attitude service instead of GET polls.
//! Control requests (create, read, metrics) are always HTTP.

pub mod cdr;
pub mod config;
mod error;
mod freshness;
pub mod motion;
pub mod plot;
mod progress;
pub mod replay;
pub mod report;
pub mod ros;
mod run;
pub mod scrape;
mod sender;
pub mod shm;
pub mod stats;
pub mod transport;
pub mod verify;

pub use config::{Args, Config, ConfigError};
pub use error::{LoadError, exit_code};
pub use report::Report;
pub use run::run;
pub use verify::WRONG_TRUTH_RAD;
