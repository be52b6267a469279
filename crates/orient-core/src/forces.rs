//! Fictitious forces on a point of a rotating body: the corrected form of the
//! specification's section 6.
//!
//! Let the body frame B rotate with angular velocity `ω` and angular
//! acceleration `α = ω̇` (both in body coordinates) relative to an inertial
//! frame N, with B's origin at rest in N. A point of mass `m` has body
//! coordinates `r` and velocity relative to the body `v = ṙ` (the derivative of
//! its body coordinates). The transport theorem applied twice gives its
//! inertial acceleration in body coordinates:
//! ```text
//! a_N = a_rel + 2 ω × v + α × r + ω × (ω × r)
//! ```
//! so Newton's law `m a_N = F` reads, in the body frame,
//! ```text
//! m a_rel = F − m ω × (ω × r) − 2 m ω × v − m α × r
//!             └ centrifugal ┘   └ Coriolis ┘  └ Euler ┘
//! ```
//! Where the specification goes wrong:
//! - eq. 6.4 has the transport theorem backwards: it is `v_N = v_B + ω × p`,
//!   i.e. `v_B = v_N − ω × p`, not `v_N + ω × p`;
//! - eq. 6.5 mixes inertial and relative quantities, misses the factor 2 on the
//!   Coriolis term (one `ω × v` from differentiating `v`, one from the position
//!   term) and misses the Euler term `α × r` altogether;
//! - eqs. 6.7–6.8 give the fictitious forces a `+` sign; they are the negatives
//!   of the acceleration terms: `f = −m (2 ω×v + α×r + ω×(ω×r))`.
//!
//! `tests/forces.rs` proves the corrected form by simulating a free particle
//! in the inertial frame and differentiating its body-frame trajectory.
//!
//! Not modelled (deliberately): acceleration of the body's origin itself; a
//! body whose origin accelerates adds `−m a_origin` (in body coordinates).

use crate::quat::Vec3;

/// The fictitious forces on one point, N, each in the same coordinates as the
/// inputs (body coordinates for body inputs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Forces {
    /// `−m ω × (ω × r)`.
    pub centrifugal: Vec3,
    /// `−2 m ω × v`.
    pub coriolis: Vec3,
    /// `−m α × r`.
    pub euler: Vec3,
    /// The sum of the three.
    pub total: Vec3,
}

impl Forces {
    /// Applies a linear map (e.g. the attitude's rotation matrix) to each force.
    #[must_use]
    pub fn map(&self, f: impl Fn(&Vec3) -> Vec3) -> Self {
        Self {
            centrifugal: f(&self.centrifugal),
            coriolis: f(&self.coriolis),
            euler: f(&self.euler),
            total: f(&self.total),
        }
    }
}

/// Fictitious forces on a point of mass `mass_kg` at body coordinates `r_m`
/// moving at `v_mps` relative to the body, for body rate `omega` (rad/s) and
/// its derivative `alpha` (rad/s²), all in body coordinates.
#[must_use]
pub fn fictitious_forces(
    mass_kg: f64,
    omega: &Vec3,
    alpha: &Vec3,
    r_m: &Vec3,
    v_mps: &Vec3,
) -> Forces {
    let centrifugal = -mass_kg * omega.cross(&omega.cross(r_m));
    let coriolis = -2.0 * mass_kg * omega.cross(v_mps);
    let euler = -mass_kg * alpha.cross(r_m);
    Forces {
        centrifugal,
        coriolis,
        euler,
        total: centrifugal + coriolis + euler,
    }
}
