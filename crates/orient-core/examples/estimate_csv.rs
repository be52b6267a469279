//! Runs the estimator over one BROAD-style CSV (see `shared/data/README.md`).
//!
//! `cargo run --release -p orient-core --example estimate_csv -- KIND FILE [--out]`
//! with KIND `gyro` | `gyro-bias` | `imu` | `marg` (default parameters,
//! `rate_sample: mean`, `coning`; `--instant` for `rate_sample: instant`,
//! `--exp` for the `exp` integrator): prints BROAD's figures and the NEES, or
//! with `--out` one line per sample `qx,qy,qz,qw` (for `bench/estimation/`),
//! or with `--trace` one line per sample
//! `qx,qy,qz,qw,rest,mag_disturbed,heading_var` (for looking into a trial).

use orient_core::{EstimatorConfig, EstimatorKind};
use orient_testkit::broad;
use std::io::Write;

fn config(kind: &str) -> Result<EstimatorConfig, String> {
    let (kind, estimate_bias) = match kind {
        "gyro" => (EstimatorKind::Gyro, false),
        "gyro-bias" => (EstimatorKind::Gyro, true),
        "imu" => (EstimatorKind::Imu, true),
        "marg" => (EstimatorKind::Marg, true),
        other => return Err(format!("unknown kind {other}")),
    };
    Ok(broad::default_config(kind, estimate_bias))
}

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(kind), Some(path)) = (args.first(), args.get(1)) else {
        return Err("usage: estimate_csv KIND FILE [--out]".into());
    };
    let trial = broad::load(std::path::Path::new(path))?;
    let mut cfg = config(kind)?;
    if args.iter().any(|a| a == "--instant") {
        cfg.rate_sample = orient_core::RateSample::Instant;
    }
    if args.iter().any(|a| a == "--exp") {
        cfg.propagator.integrator = orient_core::Integrator::Exp;
    }
    if args.iter().any(|a| a == "--stats") {
        let mut e = orient_core::Estimator::new(cfg);
        let (mut rest, mut dist, mut n) = (0, 0, 0);
        for s in &trial.samples {
            let _ = e.step(s);
            let v = e.view();
            rest += usize::from(v.rest);
            dist += usize::from(v.mag_disturbed);
            n += 1;
        }
        let v = e.view();
        println!(
            "{}: rest {:.1} %, mag disturbed {:.1} %, final bias {:?} sigma {:?}",
            trial.name,
            100.0 * rest as f64 / n as f64,
            100.0 * dist as f64 / n as f64,
            v.gyro_bias,
            v.gyro_bias_sigma
        );
        return Ok(());
    }
    if args.iter().any(|a| a == "--trace") {
        return trace(&trial, cfg);
    }
    let (qs, covs) = broad::run(&trial, cfg);
    if args.iter().any(|a| a == "--out") {
        let mut out = std::io::BufWriter::new(std::io::stdout().lock());
        for q in &qs {
            let c = q.coords;
            writeln!(out, "{:.17e},{:.17e},{:.17e},{:.17e}", c.x, c.y, c.z, c.w)
                .map_err(|e| e.to_string())?;
        }
        return Ok(());
    }
    let align = if kind == "marg" {
        broad::Align::None
    } else {
        broad::Align::HeadingAtStart
    };
    let e = broad::errors(&trial, &qs, &covs, align);
    println!(
        "{:40} total {:6.3}  heading {:6.3}  incl {:6.3}  nees {:6.2} (incl {:.2}, heading {:.2})",
        trial.name,
        e.total_deg,
        e.heading_deg,
        e.inclination_deg,
        e.nees,
        e.nees_inclination,
        e.nees_heading
    );
    Ok(())
}

/// `--trace`: per sample the attitude, the rest and disturbance flags, the
/// heading variance and the inclination variance per axis (rad²).
fn trace(trial: &broad::Trial, cfg: EstimatorConfig) -> Result<(), String> {
    let mut e = orient_core::Estimator::new(cfg);
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    for s in &trial.samples {
        let _ = e.step(s);
        let v = e.view();
        let c = e.attitude().coords;
        let hv = v.orientation_covariance.map_or(f64::NAN, |m| m[8]);
        let iv = v.orientation_covariance.map_or(f64::NAN, |m| m[0]);
        writeln!(
            out,
            "{:.17e},{:.17e},{:.17e},{:.17e},{},{},{:.6e},{:.6e}",
            c.x,
            c.y,
            c.z,
            c.w,
            u8::from(v.rest),
            u8::from(v.mag_disturbed),
            hv,
            iv
        )
        .map_err(|e| e.to_string())?;
    }
    Ok(())
}
