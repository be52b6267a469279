//! The BROAD recordings in `../shared/data/broad/` (CSV) and BROAD's error
//! metric (Laidig et al. 2021, `broad_utils.py`): error quaternion
//! `q_est ⊗ q_true⁻¹` in ENU; total, heading and inclination RMSE (degrees)
//! over the samples with `movement = 1` whose truth is known. Shared by the
//! accuracy test, the benches and the `estimate_csv` example (one definition).

use orient_core::integrate::PropagatorConfig;
use orient_core::quat::{Quat, Vec3, conj, mul, quat};
use orient_core::rotation::to_rotation_vector;
use orient_core::{
    Estimator, EstimatorConfig, EstimatorKind, GyroFrame, ImuSample, Integrator, RateSample,
};
use std::path::{Path, PathBuf};

/// One recording.
pub struct Trial {
    /// The file's stem.
    pub name: String,
    /// The sensor samples, in order.
    pub samples: Vec<ImuSample>,
    /// Motion-capture truth (IMU → ENU), `None` where the markers were hidden.
    pub truth: Vec<Option<Quat>>,
    /// BROAD's `movement` flag of each sample (the metric's samples).
    pub movement: Vec<bool>,
}

/// `../shared/data/broad` from the repository root (or `$ORIENTD_DATA_DIR/broad`,
/// for a checkout elsewhere, e.g. a git worktree), if present.
pub fn data_dir() -> Option<PathBuf> {
    let base = std::env::var_os("ORIENTD_DATA_DIR").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
        PathBuf::from,
    );
    let d = base.join("broad");
    d.is_dir().then_some(d)
}

/// All `*.csv` trials in `dir`, sorted by name.
pub fn trial_paths(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| rd.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    v.retain(|p| p.extension().is_some_and(|e| e == "csv"));
    v.sort();
    v
}

/// Reads a BROAD CSV (columns as in `shared/data/README.md`).
pub fn load(path: &Path) -> Result<Trial, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().ok_or("empty file")?.split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or(format!("no column {name}"))
    };
    let (t, gx, ax, mx, qx, mv) = (
        col("t_ns")?,
        col("gyr_x")?,
        col("acc_x")?,
        col("mag_x")?,
        col("gt_qx")?,
        col("movement")?,
    );
    let mut tr = Trial {
        name: path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        samples: Vec::new(),
        truth: Vec::new(),
        movement: Vec::new(),
    };
    for (i, line) in lines.enumerate() {
        let f: Vec<f64> = line
            .split(',')
            .map(|x| x.trim().parse::<f64>().unwrap_or(f64::NAN))
            .collect();
        if f.len() < header.len() {
            return Err(format!("line {}: {} fields", i + 2, f.len()));
        }
        let v = |c: usize| Vec3::new(f[c], f[c + 1], f[c + 2]);
        tr.samples.push(ImuSample {
            t_ns: f[t] as u64,
            gyro: v(gx),
            acc: Some(v(ax)),
            mag: Some(v(mx)),
        });
        let q = quat(f[qx], f[qx + 1], f[qx + 2], f[qx + 3]);
        tr.truth
            .push(q.coords.iter().all(|x| x.is_finite()).then_some(q));
        tr.movement.push(f[mv] == 1.0);
    }
    Ok(tr)
}

/// The configuration every evaluation uses: the stream defaults for `kind`
/// (`coning`, `rate_sample: mean`, body-frame gyro, no initial attitude, zero
/// start bias), a 1 s gap limit.
pub fn default_config(kind: EstimatorKind, estimate_bias: bool) -> EstimatorConfig {
    EstimatorConfig {
        kind,
        propagator: PropagatorConfig {
            integrator: Integrator::Coning,
            frame: GyroFrame::Body,
            max_gap_ns: 1_000_000_000,
        },
        rate_sample: RateSample::Mean,
        gyro_bias: Vec3::zeros(),
        estimate_bias,
        initial_attitude: None,
    }
}

/// The estimator's attitude and covariance after each sample.
pub fn run(trial: &Trial, config: EstimatorConfig) -> (Vec<Quat>, Vec<Option<[f64; 9]>>) {
    let mut e = Estimator::new(config);
    let mut qs = Vec::with_capacity(trial.samples.len());
    let mut covs = Vec::with_capacity(trial.samples.len());
    for s in &trial.samples {
        let _ = e.step(s);
        qs.push(e.attitude());
        covs.push(e.view().orientation_covariance);
    }
    (qs, covs)
}

/// BROAD's figures for one estimate, and the mean NEES where a covariance is given.
#[derive(Debug, Clone, Copy)]
pub struct Errors {
    /// Total error RMSE, degrees.
    pub total_deg: f64,
    /// Heading error RMSE, degrees.
    pub heading_deg: f64,
    /// Inclination error RMSE, degrees.
    pub inclination_deg: f64,
    /// Mean of `eᵀ P⁻¹ e` over the movement samples (e: rotation vector of
    /// `q_true ⊗ q⁻¹`, world frame); `NaN` without covariances.
    pub nees: f64,
    /// The same split into the inclination (world x, y) and heading (z) parts.
    pub nees_inclination: f64,
    /// See `nees_inclination`.
    pub nees_heading: f64,
}

/// How the estimate's world is aligned with the truth's before comparing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Align {
    /// As recorded (ENU both: `marg`).
    None,
    /// The heading offset at the first sample with a known truth removed
    /// (`imu`: its heading starts at 0 by definition).
    HeadingAtStart,
}

fn heading_offset(est: &Quat, truth: &Quat) -> Quat {
    // The rotation about world z that best maps the truth onto the estimate:
    // the heading part of q_est ⊗ q_true⁻¹.
    let d = mul(est, &conj(truth));
    let a = 2.0 * d.coords.z.atan2(d.coords.w);
    let (s, c) = (0.5 * a).sin_cos();
    quat(0.0, 0.0, s, c)
}

/// BROAD's metric (and NEES) of `est` against `trial`.
pub fn errors(trial: &Trial, est: &[Quat], cov: &[Option<[f64; 9]>], align: Align) -> Errors {
    let offset = match align {
        Align::None => quat(0.0, 0.0, 0.0, 1.0),
        Align::HeadingAtStart => trial
            .truth
            .iter()
            .zip(est)
            .find_map(|(t, e)| t.map(|t| heading_offset(e, &t)))
            .unwrap_or(quat(0.0, 0.0, 0.0, 1.0)),
    };
    let (mut n, mut st, mut sh, mut si) = (0usize, 0.0, 0.0, 0.0);
    let (mut nn, mut snees, mut sxy, mut sz) = (0usize, 0.0, 0.0, 0.0);
    for i in 0..est.len() {
        let Some(t) = trial.truth[i] else { continue };
        if !trial.movement[i] {
            continue;
        }
        let t = mul(&offset, &t);
        let d = mul(&est[i], &conj(&t));
        let (w, z) = (d.coords.w, d.coords.z);
        let total = 2.0 * w.abs().clamp(0.0, 1.0).acos();
        let heading = 2.0 * (z / w).abs().atan();
        let incl = 2.0 * (w * w + z * z).sqrt().clamp(0.0, 1.0).acos();
        n += 1;
        st += total * total;
        sh += heading * heading;
        si += incl * incl;
        if let Some(p) = cov[i] {
            let e = to_rotation_vector(&mul(&t, &conj(&est[i])));
            let m = nalgebra::Matrix3::from_row_slice(&p);
            if let Some(inv) = m.try_inverse() {
                snees += (e.transpose() * inv * e)[(0, 0)];
                sxy += e.x * e.x / p[0] + e.y * e.y / p[4];
                sz += e.z * e.z / p[8];
                nn += 1;
            }
        }
    }
    let rmse = |s: f64| (s / n as f64).sqrt().to_degrees();
    Errors {
        total_deg: rmse(st),
        heading_deg: rmse(sh),
        inclination_deg: rmse(si),
        nees: if nn > 0 { snees / nn as f64 } else { f64::NAN },
        nees_inclination: if nn > 0 { sxy / nn as f64 } else { f64::NAN },
        nees_heading: if nn > 0 { sz / nn as f64 } else { f64::NAN },
    }
}
