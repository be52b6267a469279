//! orient-core: the math of orientd, as pure functions over nalgebra types.
//!
//! Key design decision: this crate does no I/O, reads no clock, allocates
//! nothing on the hot path and knows nothing of serialisation. Time is always
//! an argument (`t_ns`, or `dt` in seconds), so every function here is
//! deterministic and testable with plain calls.
//!
//! Conventions (those of `shared/spec/quaternion-rotation.txt`, the ROS tf2 ones):
//! - a quaternion is `(x, y, z, w)`; nalgebra's [`nalgebra::Quaternion`] stores
//!   exactly that order in `coords`, and its product is the Hamilton product of
//!   the specification's eq. 1.3 (`ii = jj = kk = ijk = -1`);
//! - an attitude `q` maps body coordinates to world coordinates:
//!   `v_world = q ⊗ (v_body, 0) ⊗ q*`.
//!
//! Modules: [`quat`] (the ring and vector-space algebra of sections 1–4),
//! [`rotation`] (section 5: rotations, matrices, Euler angles, slerp, exp/log),
//! [`integrate`] (gyro propagation: `euler`, `exp`, `coning`),
//! [`forces`] (the corrected section 6: fictitious forces),
//! [`estimate`] (bias, accelerometer and magnetometer fusion, contract v1.1).

pub mod estimate;
pub mod forces;
pub mod integrate;
pub mod quat;
pub mod rotation;

pub use estimate::{
    EstimateView, Estimator, EstimatorConfig, EstimatorKind, EstimatorState, ImuSample, RateSample,
};
pub use forces::{Forces, fictitious_forces};
pub use integrate::{GyroFrame, Integrator, Propagator, StepOutcome};
pub use quat::{Quat, Vec3};
