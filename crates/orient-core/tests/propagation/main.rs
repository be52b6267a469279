//! orient-core's tests on trajectories, one test binary: the integrators'
//! accuracy against analytic answers (`integrators`), the fictitious-force
//! formulas against a simulated free particle (`forces`), and the estimator
//! built on the integrators (`estimator`: `gyro` bit for bit, bias,
//! `imu`/`marg`, BROAD accuracy). The quaternion and rotation laws are the
//! `laws` binary. The fixtures (trajectories, the BROAD reader and metric) are
//! the dev-only crate `orient-testkit`.

mod estimator;
mod forces;
mod integrators;
