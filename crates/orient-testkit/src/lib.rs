//! Fixtures shared by the integration tests, benches and examples
//! (a dev-dependency only; one definition of each): analytic trajectories
//! with closed-form body rates, a deterministic PRNG and jittered sample
//! times ([`motion`]), and the BROAD recordings with BROAD's error metric
//! ([`broad`]); with feature `shm`, the shared-memory fixtures of
//! orient-shm's tests and bench and of the system tests ([`shm`]).

pub mod broad;
pub mod motion;
#[cfg(feature = "shm")]
pub mod shm;

pub use motion::*;
