//! Proof of the fictitious-force formulas (`forces.rs`, the corrected section 6): a free particle simulated in the inertial frame, differentiated in a rotating body frame, must satisfy `m a_rel = fictitious_forces(...).total`; the specification's section-6 form must not.
//!
//! Set-up: the body frame's origin is fixed at the world origin and its
//! attitude `q(t)` (body → world) is analytic, with a closed-form body rate
//! `ω(t)` and angular acceleration `α(t) = ω̇(t)` that is not zero. A free
//! particle moves uniformly in the world, `x(t) = x0 + v0 t`; its body
//! coordinates are `r(t) = R(t)ᵀ x(t)`. The relative velocity and acceleration
//! `ṙ`, `r̈` come from 8th-order central differences of `r(t)` (h = 5 ms, error
//! ≈ 1e-11 relative), and the check is
//! `|m r̈ − total| ≤ 1e-9 · (|centrifugal| + |Coriolis| + |Euler| + m|r̈|)`
//! (achieved: below 1e-11). The same check run with the specification's
//! eq. 6.8 (`+ω×v + ω×(ω×p)`: no factor 2, no Euler term, `+` signs) misses by
//! at least 5e-3 (over 10⁶ times the tolerance), with `v` either the relative
//! or the inertial velocity.

use nalgebra::{Matrix3, SVector};
use orient_core::quat::{Quat, Vec3, conj, mul, normalize, quat, vector_part};
use orient_core::rotation::{from_rotation_vector, rotate, to_matrix};
use orient_core::{Forces, fictitious_forces};
use orient_testkit::*;
use proptest::prelude::*;
use std::f64::consts::PI;

/// Relative tolerance of the physics check (see the module docs).
const REL_TOL: f64 = 1e-9;

/// An attitude trajectory with its closed-form body rate and acceleration.
trait Motion {
    /// Attitude at `t` (body → world), unit norm.
    fn q(&self, t: f64) -> Quat;
    /// Body rate ω(t), body coordinates, rad/s.
    fn omega(&self, t: f64) -> Vec3;
    /// Body angular acceleration α(t) = ω̇(t), body coordinates, rad/s².
    fn alpha(&self, t: f64) -> Vec3;
}

/// The coning motion of `orient_testkit::motion`: `Rz(Ωt) Rx(β) Rz(−Ωt)`.
struct Coning {
    om: f64,
    beta: f64,
}

impl Motion for Coning {
    fn q(&self, t: f64) -> Quat {
        coning_attitude(self.om, self.beta, t)
    }
    fn omega(&self, t: f64) -> Vec3 {
        coning_body_rate(self.om, self.beta, t)
    }
    fn alpha(&self, t: f64) -> Vec3 {
        // d/dt of Ω (−sinβ sinΩt, sinβ cosΩt, cosβ − 1).
        let (sb, _) = self.beta.sin_cos();
        let (st, ct) = (self.om * t).sin_cos();
        Vec3::new(-sb * ct, -sb * st, 0.0) * (self.om * self.om)
    }
}

/// A rotation about a fixed unit axis `n` by the angle
/// `θ(t) = θ0 + w0 t + ½ a t² + c sin(λ t)`: spin-up plus a wobble in rate.
struct AxisSpin {
    n: Vec3,
    theta0: f64,
    w0: f64,
    a: f64,
    c: f64,
    lambda: f64,
}

impl AxisSpin {
    fn theta(&self, t: f64) -> f64 {
        self.theta0 + self.w0 * t + 0.5 * self.a * t * t + self.c * (self.lambda * t).sin()
    }
    fn theta_dot(&self, t: f64) -> f64 {
        self.w0 + self.a * t + self.c * self.lambda * (self.lambda * t).cos()
    }
    fn theta_ddot(&self, t: f64) -> f64 {
        self.a - self.c * self.lambda * self.lambda * (self.lambda * t).sin()
    }
}

impl Motion for AxisSpin {
    fn q(&self, t: f64) -> Quat {
        from_rotation_vector(&(self.n * self.theta(t)))
    }
    fn omega(&self, t: f64) -> Vec3 {
        self.n * self.theta_dot(t)
    }
    fn alpha(&self, t: f64) -> Vec3 {
        self.n * self.theta_ddot(t)
    }
}

/// `q(t) = A(t) ⊗ B(t)`. With `q* q̇ = B* (A* Ȧ) B + B* Ḃ`:
/// `ω = R_Bᵀ ω_A + ω_B` and, since `d/dt R_Bᵀ u = −ω_B × R_Bᵀ u + R_Bᵀ u̇`,
/// `α = R_Bᵀ α_A − ω_B × (R_Bᵀ ω_A) + α_B`.
struct Product<A, B>(A, B);

impl<A: Motion, B: Motion> Motion for Product<A, B> {
    fn q(&self, t: f64) -> Quat {
        mul(&self.0.q(t), &self.1.q(t))
    }
    fn omega(&self, t: f64) -> Vec3 {
        rotate(&conj(&self.1.q(t)), &self.0.omega(t)) + self.1.omega(t)
    }
    fn alpha(&self, t: f64) -> Vec3 {
        let bt = conj(&self.1.q(t));
        let wa_in_b = rotate(&bt, &self.0.omega(t));
        rotate(&bt, &self.0.alpha(t)) - self.1.omega(t).cross(&wa_in_b) + self.1.alpha(t)
    }
}

/// Coning at 1 turn/s, 10°, with a spin-up-and-wobble about a tilted axis on top.
fn tumbling() -> Product<Coning, AxisSpin> {
    Product(
        Coning {
            om: 2.0 * PI,
            beta: 10f64.to_radians(),
        },
        AxisSpin {
            n: Vec3::new(0.3, -0.5, 0.8).normalize(),
            theta0: 0.4,
            w0: 1.3,
            a: 0.7,
            c: 0.5,
            lambda: 3.0,
        },
    )
}

/// A pure spin-up about z from rest: ω = (0, 0, a t), α = (0, 0, a).
fn spin_up() -> AxisSpin {
    AxisSpin {
        n: Vec3::z(),
        theta0: 0.0,
        w0: 0.0,
        a: 2.0,
        c: 0.0,
        lambda: 0.0,
    }
}

/// 8th-order central differences: `(f', f'')` at `t` with step `h`, for any
/// vector-valued `f` (3-vectors, quaternion coordinates).
fn derivatives<const N: usize>(
    f: impl Fn(f64) -> SVector<f64, N>,
    t: f64,
    h: f64,
) -> (SVector<f64, N>, SVector<f64, N>) {
    const D1: [f64; 4] = [4.0 / 5.0, -1.0 / 5.0, 4.0 / 105.0, -1.0 / 280.0];
    const D2: [f64; 4] = [8.0 / 5.0, -1.0 / 5.0, 8.0 / 315.0, -1.0 / 560.0];
    const D2_CENTRE: f64 = -205.0 / 72.0;
    let f0 = f(t);
    let mut d1 = SVector::<f64, N>::zeros();
    let mut d2 = f0 * D2_CENTRE;
    for (k, (c1, c2)) in D1.iter().zip(D2.iter()).enumerate() {
        let s = (k + 1) as f64 * h;
        let (p, m) = (f(t + s), f(t - s));
        d1 += (p - m) * *c1;
        d2 += (p + m) * *c2;
    }
    (d1 / h, d2 / (h * h))
}

/// Finite-difference step, s: small enough for (Ωh)⁸ truncation, large enough
/// that rounding (ε|r|/h²) stays far below the tolerance.
const H: f64 = 5e-3;

/// The kinematic state of the free particle seen from the body at time `t`.
struct Observed {
    omega: Vec3,
    alpha: Vec3,
    /// Body coordinates r, m.
    r: Vec3,
    /// ṙ (relative velocity), m/s.
    v_rel: Vec3,
    /// r̈ (relative acceleration), m/s².
    a_rel: Vec3,
    /// The inertial velocity v0 in body coordinates (the specification's v_N).
    v_inertial_body: Vec3,
}

fn observe(motion: &impl Motion, x0: Vec3, v0: Vec3, t: f64) -> Observed {
    let r_of = |s: f64| rotate(&conj(&motion.q(s)), &(x0 + v0 * s));
    let (v_rel, a_rel) = derivatives(r_of, t, H);
    Observed {
        omega: motion.omega(t),
        alpha: motion.alpha(t),
        r: r_of(t),
        v_rel,
        a_rel,
        v_inertial_body: rotate(&conj(&motion.q(t)), &v0),
    }
}

/// `|m a_rel − predicted| / scale`, with `scale` the sum of the magnitudes of
/// the corrected terms and of `m a_rel`.
fn mismatch(m: f64, o: &Observed, predicted: &Vec3) -> f64 {
    let f = fictitious_forces(m, &o.omega, &o.alpha, &o.r, &o.v_rel);
    let scale = f.centrifugal.norm() + f.coriolis.norm() + f.euler.norm() + (o.a_rel * m).norm();
    (o.a_rel * m - predicted).norm() / scale
}

/// The specification's eq. 6.8 as written (f/m = ω×v + ω×(ω×p)), with v
/// either the relative or the inertial velocity in body coordinates.
///
/// (With the inertial velocity `v_N = v_rel + ω×r` the true law reads
/// `a_rel = +ω×(ω×r) − 2ω×v_N − α×r`, so eq. 6.8 is then off by
/// `3ω×v_N + α×r`: least wrong for a particle nearly at rest in the world seen
/// from a fast spin, which is why the smallest miss is ~0.5 %, not 50 %.)
fn spec_section_6(m: f64, o: &Observed, v: &Vec3) -> Vec3 {
    (o.omega.cross(v) + o.omega.cross(&o.omega.cross(&o.r))) * m
}

const TIMES: [f64; 6] = [0.0, 0.137, 0.5, 1.01, 2.75, 7.77];

/// How far the specification's form must miss (10⁶ × the tolerance the
/// corrected form meets): a clear failure, not a rounding-level one.
const SPEC_MIN_MISS: f64 = 1e-3;

/// Runs the free-particle check for one motion; returns the corrected form's
/// worst mismatch and the specification's form's smallest one.
fn check_free_particle(name: &str, motion: &impl Motion, x0: Vec3, v0: Vec3, m: f64) -> (f64, f64) {
    let mut worst: f64 = 0.0;
    let mut spec_best = f64::INFINITY;
    for &t in &TIMES {
        let o = observe(motion, x0, v0, t);
        let f = fictitious_forces(m, &o.omega, &o.alpha, &o.r, &o.v_rel);
        let e = mismatch(m, &o, &f.total);
        assert!(
            e <= REL_TOL,
            "{name} t={t}: m a_rel = {:?}, forces total = {:?}, relative mismatch {e:e}",
            o.a_rel * m,
            f.total
        );
        worst = worst.max(e);
        // The specification's form fails the same check, with either velocity.
        for (which, v) in [("relative", o.v_rel), ("inertial", o.v_inertial_body)] {
            let e = mismatch(m, &o, &spec_section_6(m, &o, &v));
            spec_best = spec_best.min(e);
            assert!(
                e > SPEC_MIN_MISS,
                "{name} t={t}: the spec's eq. 6.8 with the {which} velocity should fail, mismatch {e:e}"
            );
        }
    }
    (worst, spec_best)
}

/// Checks a motion's closed-form ω = 2 vec(q* q̇) and α = ω̇ against finite
/// differences of its attitude and of its rate.
fn check_rates(name: &str, motion: &impl Motion) {
    for &t in &TIMES {
        let (q, w, a) = (motion.q(t), motion.omega(t), motion.alpha(t));
        let (q_dot, _) = derivatives(|s| motion.q(s).coords, t, H);
        let w_num = vector_part(&mul(&conj(&q), &Quat::from(q_dot))) * 2.0;
        assert!(
            (w_num - w).norm() <= 1e-9 * (1.0 + w.norm()),
            "{name} t={t}: ω closed {w:?} vs numeric {w_num:?}"
        );
        let (a_num, _) = derivatives(|s| motion.omega(s), t, H);
        assert!(
            (a_num - a).norm() <= 1e-9 * (1.0 + a.norm()),
            "{name} t={t}: α closed {a:?} vs numeric {a_num:?}"
        );
    }
}

#[test]
fn closed_form_rates_match_the_attitude() {
    check_rates("tumbling", &tumbling());
    check_rates("spin-up", &spin_up());
    // The tumbling motion really has a (varying) angular acceleration.
    let m = tumbling();
    assert!(m.alpha(0.5).norm() > 1.0);
    assert!((m.alpha(0.5) - m.alpha(1.01)).norm() > 1.0);
}

#[test]
fn free_particle_obeys_the_corrected_forces_while_tumbling() {
    let (worst, spec) = check_free_particle(
        "tumbling",
        &tumbling(),
        Vec3::new(1.5, -0.7, 2.0),
        Vec3::new(-0.4, 0.9, 0.3),
        2.5,
    );
    // The achieved accuracy, for `--nocapture` readers (it is far below REL_TOL).
    println!("tumbling: corrected form off by ≤ {worst:e}, spec's form by ≥ {spec:e}");
}

#[test]
fn free_particle_obeys_the_corrected_forces_during_spin_up() {
    let (worst, spec) = check_free_particle(
        "spin-up",
        &spin_up(),
        Vec3::new(2.0, 0.5, -1.0),
        Vec3::new(0.3, -0.2, 0.6),
        0.8,
    );
    println!("spin-up: corrected form off by ≤ {worst:e}, spec's form by ≥ {spec:e}");
}

#[test]
fn each_correction_is_needed() {
    // Dropping any one ingredient of the corrected form breaks the check:
    // the factor 2 on Coriolis, the Euler term, or the minus signs.
    let motion = tumbling();
    let (x0, v0, m) = (Vec3::new(1.5, -0.7, 2.0), Vec3::new(-0.4, 0.9, 0.3), 2.5);
    for &t in &TIMES[1..] {
        let o = observe(&motion, x0, v0, t);
        let f = fictitious_forces(m, &o.omega, &o.alpha, &o.r, &o.v_rel);
        let variants = [
            (
                "Coriolis without factor 2",
                f.centrifugal + f.coriolis * 0.5 + f.euler,
            ),
            ("no Euler term", f.centrifugal + f.coriolis),
            ("+ signs", -f.total),
        ];
        for (what, wrong) in variants {
            let e = mismatch(m, &o, &wrong);
            assert!(e > 1e-3, "t={t}: {what} should fail, mismatch {e:e}");
        }
    }
}

#[test]
fn particle_at_rest_in_the_world_seen_from_a_spinning_body() {
    // x(t) = x0 fixed, body spinning at constant ω about z: in the body the
    // particle circles backwards with a_rel = −ω²r (centripetal overall), which
    // is centrifugal (+m ω² r) plus Coriolis (−2 m ω × v_rel = −2 m ω² r).
    let w = 1.7;
    let motion = AxisSpin {
        n: Vec3::z(),
        theta0: 0.0,
        w0: w,
        a: 0.0,
        c: 0.0,
        lambda: 0.0,
    };
    let x0 = Vec3::new(2.0, 0.0, 0.0);
    let m = 1.5;
    for &t in &TIMES {
        let o = observe(&motion, x0, Vec3::zeros(), t);
        let f = fictitious_forces(m, &o.omega, &o.alpha, &o.r, &o.v_rel);
        assert!(
            (o.a_rel + o.r * (w * w)).norm() < 1e-9,
            "t={t}: a_rel = −ω² r"
        );
        assert!((f.centrifugal - o.r * (m * w * w)).norm() < 1e-9);
        assert!((f.coriolis + o.r * (2.0 * m * w * w)).norm() < 1e-9);
        assert_eq!(f.euler, Vec3::zeros());
        assert!((f.total - o.a_rel * m).norm() < 1e-9);
    }
}

// ------------------------------------------------ each term by hand

#[test]
fn centrifugal_points_outward_with_magnitude_m_omega_squared_r() {
    // Spin ω about z, point on the x axis at distance r: ω × (ω × r) = −ω² r x̂,
    // so −m ω × (ω × r) = +m ω² r x̂ (outward).
    let (m, w, r) = (2.0, 3.0, 0.5);
    let f = fictitious_forces(
        m,
        &Vec3::new(0.0, 0.0, w),
        &Vec3::zeros(),
        &Vec3::new(r, 0.0, 0.0),
        &Vec3::zeros(),
    );
    assert_eq!(f.centrifugal, Vec3::new(m * w * w * r, 0.0, 0.0));
    assert_eq!(f.coriolis, Vec3::zeros());
    assert_eq!(f.euler, Vec3::zeros());
    assert_eq!(f.total, f.centrifugal);
    // On the spin axis there is none; it depends only on the distance from the axis.
    let on_axis = fictitious_forces(
        m,
        &Vec3::new(0.0, 0.0, w),
        &Vec3::zeros(),
        &Vec3::new(0.0, 0.0, 4.0),
        &Vec3::zeros(),
    );
    assert_eq!(on_axis.centrifugal, Vec3::zeros());
    let lifted = fictitious_forces(
        m,
        &Vec3::new(0.0, 0.0, w),
        &Vec3::zeros(),
        &Vec3::new(r, 0.0, 4.0),
        &Vec3::zeros(),
    );
    assert_eq!(lifted.centrifugal, f.centrifugal);
}

#[test]
fn coriolis_for_radial_velocity() {
    // Spin ω about z (counter-clockwise), point moving outward along x at u:
    // ω × v = ω u ŷ, so −2 m ω × v = −2 m ω u ŷ (deflected clockwise).
    let (m, w, u) = (1.5, 2.0, 0.25);
    let f = fictitious_forces(
        m,
        &Vec3::new(0.0, 0.0, w),
        &Vec3::zeros(),
        &Vec3::zeros(),
        &Vec3::new(u, 0.0, 0.0),
    );
    assert_eq!(f.coriolis, Vec3::new(0.0, -2.0 * m * w * u, 0.0));
    assert_eq!(f.centrifugal, Vec3::zeros());
    assert_eq!(f.euler, Vec3::zeros());
    // Velocity along the spin axis feels no Coriolis force.
    let axial = fictitious_forces(
        m,
        &Vec3::new(0.0, 0.0, w),
        &Vec3::zeros(),
        &Vec3::zeros(),
        &Vec3::new(0.0, 0.0, u),
    );
    assert_eq!(axial.coriolis, Vec3::zeros());
}

#[test]
fn euler_force_for_spin_up() {
    // Spin-up α about z, point on the x axis at r: α × r = α r ŷ, so the Euler
    // force −m α r ŷ opposes the direction the body accelerates in.
    let (m, a, r) = (3.0, 4.0, 0.5);
    let f = fictitious_forces(
        m,
        &Vec3::zeros(),
        &Vec3::new(0.0, 0.0, a),
        &Vec3::new(r, 0.0, 0.0),
        &Vec3::zeros(),
    );
    assert_eq!(f.euler, Vec3::new(0.0, -m * a * r, 0.0));
    assert_eq!(f.centrifugal, Vec3::zeros());
    assert_eq!(f.coriolis, Vec3::zeros());
    assert_eq!(f.total, f.euler);
}

#[test]
fn all_three_terms_add_up() {
    // ω = (0,0,2), α = (0,0,1), r = (1,0,0), v = (0,1,0), m = 2:
    // centrifugal = (8,0,0), Coriolis = −4 (ω × v) = −4 (−2,0,0) = (8,0,0),
    // Euler = −2 (α × r) = −2 (0,1,0) = (0,−2,0); total (16,−2,0).
    let f = fictitious_forces(
        2.0,
        &Vec3::new(0.0, 0.0, 2.0),
        &Vec3::new(0.0, 0.0, 1.0),
        &Vec3::new(1.0, 0.0, 0.0),
        &Vec3::new(0.0, 1.0, 0.0),
    );
    assert_eq!(f.centrifugal, Vec3::new(8.0, 0.0, 0.0));
    assert_eq!(f.coriolis, Vec3::new(8.0, 0.0, 0.0));
    assert_eq!(f.euler, Vec3::new(0.0, -2.0, 0.0));
    assert_eq!(f.total, Vec3::new(16.0, -2.0, 0.0));
    // No rotation, no fictitious force.
    let none = fictitious_forces(
        2.0,
        &Vec3::zeros(),
        &Vec3::zeros(),
        &Vec3::new(1.0, 2.0, 3.0),
        &Vec3::new(4.0, 5.0, 6.0),
    );
    assert_eq!(none.total, Vec3::zeros());
}

#[test]
fn map_rotates_each_term() {
    // A quarter turn about z maps x → y, y → −x.
    let f = fictitious_forces(
        2.0,
        &Vec3::new(0.0, 0.0, 2.0),
        &Vec3::new(0.0, 0.0, 1.0),
        &Vec3::new(1.0, 0.0, 0.0),
        &Vec3::new(0.0, 1.0, 0.0),
    );
    let r = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    let w = f.map(|v| r * v);
    assert_eq!(w.centrifugal, Vec3::new(0.0, 8.0, 0.0));
    assert_eq!(w.coriolis, Vec3::new(0.0, 8.0, 0.0));
    assert_eq!(w.euler, Vec3::new(2.0, 0.0, 0.0));
    assert_eq!(w.total, Vec3::new(2.0, 16.0, 0.0));
}

// ------------------------------------------------ properties

fn comp() -> impl Strategy<Value = f64> {
    -10.0f64..10.0
}

prop_compose! {
    fn vec3()(x in comp(), y in comp(), z in comp()) -> Vec3 { Vec3::new(x, y, z) }
}

fn unit_quat() -> impl Strategy<Value = Quat> {
    (comp(), comp(), comp(), comp()).prop_filter_map("norm > 0.1", |(x, y, z, w)| {
        let q = quat(x, y, z, w);
        if q.norm() > 0.1 { normalize(&q) } else { None }
    })
}

proptest! {
    #![proptest_config(ProptestConfig { failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn map_with_a_rotation_matrix_rotates_each_term(
        q in unit_quat(), w in vec3(), a in vec3(), r in vec3(), v in vec3(), m in 0.01f64..100.0
    ) {
        let f = fictitious_forces(m, &w, &a, &r, &v);
        let rm = to_matrix(&q);
        let g: Forces = f.map(|x| rm * x);
        let tol = |x: &Vec3| 1e-13 * x.norm().max(1.0);
        for (got, body) in [(g.centrifugal, f.centrifugal), (g.coriolis, f.coriolis), (g.euler, f.euler), (g.total, f.total)] {
            prop_assert!((got - rm * body).norm() <= tol(&body));
            prop_assert!((got.norm() - body.norm()).abs() <= tol(&body), "a rotation keeps the magnitude");
        }
        // Frame independence (cross products commute with proper rotations):
        // the world-frame terms are the formulas applied to world-frame inputs.
        let world = fictitious_forces(m, &(rm * w), &(rm * a), &(rm * r), &(rm * v));
        let scale = m * (w.norm() * w.norm() * r.norm() + 2.0 * w.norm() * v.norm() + a.norm() * r.norm());
        for (got, want) in [(g.centrifugal, world.centrifugal), (g.coriolis, world.coriolis), (g.euler, world.euler), (g.total, world.total)] {
            prop_assert!((got - want).norm() <= 1e-13 * scale.max(1.0));
        }
    }

    #[test]
    fn terms_are_the_formulas(w in vec3(), a in vec3(), r in vec3(), v in vec3(), m in 0.01f64..100.0) {
        let f = fictitious_forces(m, &w, &a, &r, &v);
        prop_assert_eq!(f.centrifugal, -m * w.cross(&w.cross(&r)));
        prop_assert_eq!(f.coriolis, -2.0 * m * w.cross(&v));
        prop_assert_eq!(f.euler, -m * a.cross(&r));
        prop_assert_eq!(f.total, f.centrifugal + f.coriolis + f.euler);
        // Physical sanity: the centrifugal force points away from the spin
        // axis (it does no negative work on outward motion), Coriolis does no work.
        prop_assert!(f.centrifugal.dot(&r) >= -1e-12 * f.centrifugal.norm() * r.norm());
        prop_assert!(f.coriolis.dot(&v).abs() <= 1e-12 * f.coriolis.norm() * v.norm() + 1e-300);
        prop_assert!(f.coriolis.dot(&w).abs() <= 1e-12 * f.coriolis.norm() * w.norm() + 1e-300);
    }
}
