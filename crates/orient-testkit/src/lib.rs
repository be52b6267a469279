//! Fixtures shared by orient-core's integration tests, benches and examples
//! (a dev-dependency only; one definition of each): analytic trajectories
//! with closed-form body rates, a deterministic PRNG and jittered sample
//! times ([`motion`]), and the BROAD recordings with BROAD's error metric
//! ([`broad`]).

pub mod broad;
pub mod motion;

pub use motion::*;
