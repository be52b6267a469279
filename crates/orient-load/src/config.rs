//! Configuration in two stages: [`Args`] is the command line as the user wrote it
//! (clap), [`Config`] is the validated run description that cannot hold a bad value.

use std::path::PathBuf;
use std::time::Duration;

use clap::{Parser, ValueEnum};
use orient_wire::json::Integrator;
use thiserror::Error;

use crate::motion::{Motion, Replay};

/// How sample batches reach the daemon.
///
/// Control requests (create, read, metrics) always use HTTP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TransportKind {
    /// `POST /v1/streams/{id}/samples`, one keep-alive connection per sender task.
    Http,
    /// iceoryx2 shared memory (proto/shm.md): batches published on
    /// `{prefix}/v1/gyro`, outcomes from `{prefix}/v1/gyro/results`.
    Shm,
}

/// Body encoding of sample batches on HTTP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    /// `application/json`: `{"samples": [{"t_ns", "gyro"}, ...]}`.
    Json,
    /// `application/x-protobuf`: the `SampleBatch` message of `proto/orient.proto`.
    Protobuf,
}

/// The simulated motion of every stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum MotionKind {
    /// Constant body rate (`--omega`, rad/s), a different axis per stream.
    Constant,
    /// Rate ramp about a fixed axis: `|ω|` a triangle wave between `omega` and
    /// `omega + 2 s·alpha` (slope ±alpha, turning every 2 s).
    Ramp,
    /// Coning: `q(t) = Rz(Ωt)·Rx(β)·Rz(−Ωt)` (`--omega` Ω, `--beta-deg` β).
    Coning,
    /// Replay of a recorded CSV (`--replay FILE`), looped as needed.
    Replay,
}

/// Integrator names as on the wire (`euler`, `exp`, `coning`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum IntegratorArg {
    /// First order, then renormalised.
    Euler,
    /// Exponential map of the newest rate.
    Exp,
    /// Higher-order with the coning correction (the daemon's default).
    Coning,
}

impl From<IntegratorArg> for Integrator {
    fn from(i: IntegratorArg) -> Self {
        match i {
            IntegratorArg::Euler => Integrator::Euler,
            IntegratorArg::Exp => Integrator::Exp,
            IntegratorArg::Coning => Integrator::Coning,
        }
    }
}

/// When the progress bar is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ProgressMode {
    /// Only when stderr is a terminal.
    Auto,
    /// Always (even when stderr is redirected).
    Always,
    /// Never.
    Never,
}

/// The subcommands (without one, `orient-load` runs a load test).
#[derive(Debug, Clone, clap::Subcommand)]
pub enum Command {
    /// Send the samples of an MCAP recording to a daemon and check the
    /// attitudes it answers against the recorded ones.
    Replay(crate::replay::ReplayArgs),
}

/// `orient-load`: drive a running orientd with a simulated fleet of gyro streams,
/// measure throughput, latency and freshness, and verify every stream's attitude.
///
/// Exit codes: 0 run passed; 1 correctness check failed; 2 bad arguments or
/// unreadable replay file; 3 daemon unreachable; 4 authentication or authorisation
/// refused; 5 a stream could not be created; 6 the report could not be written;
/// 7 another daemon or I/O error.
#[derive(Debug, Clone, Parser)]
#[command(
    name = "orient-load",
    version,
    about,
    long_about,
    args_conflicts_with_subcommands = true
)]
pub struct Args {
    /// `replay FILE.mcap`: send a recording (orientd's or a ROS 2 bag) to a
    /// daemon instead of a synthetic fleet (see `orient-load replay --help`).
    #[command(subcommand)]
    pub command: Option<Command>,

    /// Base URL of the daemon (http only).
    #[arg(long, default_value = "http://127.0.0.1:8080")]
    pub url: String,

    /// Bearer token sent with every request (needs `admin` to create streams,
    /// `write` for samples, `read` for attitude and /metrics). Also read from the
    /// environment variable ORIENT_LOAD_TOKEN.
    #[arg(long, env = "ORIENT_LOAD_TOKEN", hide_env_values = true)]
    pub token: Option<String>,

    /// Transport for sample batches (control requests always use HTTP).
    #[arg(long, value_enum, default_value = "http")]
    pub transport: TransportKind,

    /// Body encoding of sample batches on HTTP.
    #[arg(long, value_enum, default_value = "json")]
    pub encoding: Encoding,

    /// Shared memory: the daemon's service-name prefix (its --shm-prefix).
    /// Also read from ORIENTD_SHM_PREFIX.
    #[arg(long, env = "ORIENTD_SHM_PREFIX", default_value = "orientd")]
    pub shm_prefix: String,

    /// Shared memory: iceoryx2 root path (config global.root-path), when the
    /// daemon does not use iceoryx2's default. Also read from IOX2_ROOT.
    #[arg(long, env = "IOX2_ROOT", value_name = "DIR")]
    pub iox_root: Option<PathBuf>,

    /// Shared memory: iceoryx2 file prefix (config global.prefix), when the
    /// daemon does not use iceoryx2's default. Also read from IOX2_PREFIX.
    #[arg(long, env = "IOX2_PREFIX")]
    pub iox_prefix: Option<String>,

    /// Number of simulated streams (N).
    #[arg(long, default_value_t = 10)]
    pub streams: usize,

    /// Sample rate of each synthetic stream, Hz (R). A replayed CSV keeps its own
    /// timestamps; R then only sets the default pace.
    #[arg(long, default_value_t = 100.0)]
    pub rate_hz: f64,

    /// Samples per request (B).
    #[arg(long, default_value_t = 10)]
    pub batch: usize,

    /// Simulated motion.
    #[arg(long, value_enum, default_value = "coning")]
    pub motion: MotionKind,

    /// Rate magnitude, rad/s: the constant rate, the ramp's start, or the coning
    /// frequency Ω.
    #[arg(long, default_value_t = std::f64::consts::TAU)]
    pub omega: f64,

    /// Ramp: angular acceleration, rad/s² (the rate ramps up for 2 s, down for
    /// 2 s, and so on).
    #[arg(long, default_value_t = 0.5)]
    pub alpha: f64,

    /// Coning half-angle β, degrees.
    #[arg(long, default_value_t = 10.0)]
    pub beta_deg: f64,

    /// Clock jitter of synthetic timestamps, as a fraction of the nominal period
    /// (0.2 = ±20 %, uniformly distributed, deterministic per --seed).
    #[arg(long, default_value_t = 0.0)]
    pub jitter: f64,

    /// CSV to replay with `--motion replay`: a BROAD file (`t_ns,gyr_x,gyr_y,gyr_z,…`,
    /// rad/s) or the x-io recording (`Time (s)`, gyroscope in deg/s).
    #[arg(long)]
    pub replay: Option<PathBuf>,

    /// Wall-clock pace: `realtime` (each stream sends R samples/s), `max` (as fast
    /// as responses allow), or a total target in samples/s across all streams.
    #[arg(long, default_value = "realtime")]
    pub pace: String,

    /// Run for this many seconds of wall-clock time (default 10 unless --samples).
    #[arg(long)]
    pub duration_s: Option<f64>,

    /// Send this many samples per stream, then stop (with --duration-s: whichever
    /// comes first).
    #[arg(long)]
    pub samples: Option<u64>,

    /// Sender tasks, each with its own keep-alive connection; streams are
    /// partitioned among them, one request in flight per connection (K).
    #[arg(long, default_value_t = 4)]
    pub connections: usize,

    /// Streams watched by freshness readers (one polling task each; 0 = off).
    #[arg(long, default_value_t = 4)]
    pub freshness_streams: usize,

    /// Pause between a reader's GET attitude polls, ms (0 = back to back).
    #[arg(long, default_value_t = 1)]
    pub poll_interval_ms: u64,

    /// Prefix of stream ids (`PREFIX0`, `PREFIX1`, …); existing streams are replaced.
    #[arg(long, default_value = "load-")]
    pub stream_prefix: String,

    /// Integrator the harness assumes (for tolerances and its reference integration).
    #[arg(long, value_enum, default_value = "coning")]
    pub integrator: IntegratorArg,

    /// Integrator the harness configures on the daemon's streams (default: the same
    /// as --integrator). Setting it differently is a deliberate mismatch that the
    /// correctness check must catch.
    #[arg(long, value_enum)]
    pub daemon_integrator: Option<IntegratorArg>,

    /// `max_gap_s` configured on every stream, s.
    #[arg(long, default_value_t = 1.0)]
    pub max_gap_s: f64,

    /// Attitude tolerance against the closed-form truth, rad (default: derived per
    /// motion and integrator, see the README).
    #[arg(long)]
    pub tolerance_rad: Option<f64>,

    /// Every Nth batch of each stream is preceded by a deliberately invalid copy
    /// (a repeated t_ns, or a rate above max_rate) that the daemon must reject
    /// whole (0 = never).
    #[arg(long, default_value_t = 0)]
    pub inject_invalid_every: u64,

    /// Deliberately rotate the expected attitude by 0.01 rad, so the correctness
    /// check must fail (tests that a failing check is reported and exits 1).
    #[arg(long)]
    pub inject_wrong_truth: bool,

    /// Seed of the deterministic jitter generator.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,

    /// Per-request timeout, s.
    #[arg(long, default_value_t = 10.0)]
    pub timeout_s: f64,

    /// Write every figure of the report as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,

    /// Write a latency-over-time plot (SVG) to FILE.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,

    /// Progress bar on stderr.
    #[arg(long, value_enum, default_value = "auto")]
    pub progress: ProgressMode,

    /// Leave the streams on the daemon after the run (default: delete them).
    #[arg(long)]
    pub keep_streams: bool,

    /// Worker threads of the harness's async runtime (0 = one per CPU).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
}

/// The wall-clock pace of sending.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pace {
    /// A total target in samples/s over all streams.
    Target(f64),
    /// As fast as the responses come back.
    Max,
}

/// When a run stops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stop {
    /// Wall-clock limit.
    pub duration: Option<Duration>,
    /// Samples per stream.
    pub samples: Option<u64>,
}

/// A validated run description (see [`Args`] for the meaning of each field).
#[derive(Debug, Clone)]
pub struct Config {
    /// Base URL without a trailing slash.
    pub url: String,
    /// Bearer token.
    pub token: Option<String>,
    /// Sample transport.
    pub transport: TransportKind,
    /// Body encoding.
    pub encoding: Encoding,
    /// Where the daemon's shared-memory services are (`--transport shm`).
    pub shm: crate::shm::ShmSettings,
    /// N.
    pub streams: usize,
    /// R, Hz (> 0).
    pub rate_hz: f64,
    /// B (1 ..= 100 000).
    pub batch: usize,
    /// The motion, with its parameters (and the loaded recording for replay).
    pub motion: Motion,
    /// Wall-clock pace.
    pub pace: Pace,
    /// When to stop (at least one limit set).
    pub stop: Stop,
    /// K (≥ 1, ≤ N).
    pub connections: usize,
    /// Watched streams (≤ N).
    pub freshness_streams: usize,
    /// Between polls.
    pub poll_interval: Duration,
    /// Stream id prefix.
    pub stream_prefix: String,
    /// The harness's assumption.
    pub integrator: Integrator,
    /// What the daemon is told.
    pub daemon_integrator: Integrator,
    /// s.
    pub max_gap_s: f64,
    /// rad; `None`: derived.
    pub tolerance_rad: Option<f64>,
    /// 0 = never.
    pub inject_invalid_every: u64,
    /// Rotate the truth by [`crate::WRONG_TRUTH_RAD`].
    pub inject_wrong_truth: bool,
    /// Jitter as a fraction of the period, in [0, 0.5].
    pub jitter: f64,
    /// Jitter seed.
    pub seed: u64,
    /// Per request.
    pub timeout: Duration,
    /// Report output.
    pub json: Option<PathBuf>,
    /// Plot output.
    pub plot: Option<PathBuf>,
    /// Progress bar.
    pub progress: ProgressMode,
    /// Keep streams after the run.
    pub keep_streams: bool,
    /// Runtime workers (0 = per CPU).
    pub threads: usize,
}

/// A flag combination or value that cannot describe a run (exit code 2).
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// A value is out of its range.
    #[error("{flag}: {detail}")]
    Invalid {
        /// The flag, e.g. `--streams`.
        flag: &'static str,
        /// What is wrong.
        detail: String,
    },
    /// The replay file could not be read or parsed.
    #[error("--replay {path}: {error}")]
    Replay {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        #[source]
        error: crate::motion::CsvError,
    },
}

fn invalid(flag: &'static str, detail: impl Into<String>) -> ConfigError {
    ConfigError::Invalid {
        flag,
        detail: detail.into(),
    }
}

impl Args {
    /// Validates the arguments and loads the replay file, if any.
    pub fn validate(&self) -> Result<Config, ConfigError> {
        let url = self.url.trim_end_matches('/');
        self.check_numbers(url)?;
        let pace = self.pace()?;
        let duration = self.duration()?;
        if self.samples == Some(0) {
            return Err(invalid("--samples", "must be at least 1"));
        }
        let motion = self.motion()?;
        if self.replay.is_some() && self.motion != MotionKind::Replay {
            return Err(invalid("--replay", "only with --motion replay"));
        }
        // Ids are `PREFIX{i}`; the daemon checks the charset (a bad one is the
        // clear "cannot create stream" error, exit 5), we only check the length.
        let longest = format!("{}{}", self.stream_prefix, self.streams - 1);
        if longest.len() > 128 {
            return Err(invalid(
                "--stream-prefix",
                "stream ids would exceed 128 chars",
            ));
        }
        Ok(Config {
            url: url.to_string(),
            token: self.token.clone().filter(|t| !t.is_empty()),
            transport: self.transport,
            encoding: self.encoding,
            shm: crate::shm::ShmSettings {
                prefix: self.shm_prefix.clone(),
                iox_root: self.iox_root.clone().filter(|p| !p.as_os_str().is_empty()),
                iox_prefix: self.iox_prefix.clone().filter(|p| !p.is_empty()),
            },
            streams: self.streams,
            rate_hz: self.rate_hz,
            batch: self.batch,
            motion,
            pace,
            stop: Stop {
                duration,
                samples: self.samples,
            },
            connections: self.connections.min(self.streams),
            freshness_streams: self.freshness_streams.min(self.streams),
            poll_interval: Duration::from_millis(self.poll_interval_ms),
            stream_prefix: self.stream_prefix.clone(),
            integrator: self.integrator.into(),
            daemon_integrator: self.daemon_integrator.unwrap_or(self.integrator).into(),
            max_gap_s: self.max_gap_s,
            tolerance_rad: self.tolerance_rad,
            inject_invalid_every: self.inject_invalid_every,
            inject_wrong_truth: self.inject_wrong_truth,
            jitter: self.jitter,
            seed: self.seed,
            timeout: Duration::from_secs_f64(self.timeout_s),
            json: self.json.clone(),
            plot: self.plot.clone(),
            progress: self.progress,
            keep_streams: self.keep_streams,
            threads: self.threads,
        })
    }

    /// The flags that are checked on their own (`url`: `--url` without its
    /// trailing `/`; counts, ranges).
    fn check_numbers(&self, url: &str) -> Result<(), ConfigError> {
        if !url.starts_with("http://") {
            return Err(invalid(
                "--url",
                format!("{url:?} must start with http:// (this build has no TLS)"),
            ));
        }
        if self.streams == 0 {
            return Err(invalid("--streams", "must be at least 1"));
        }
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 1e6) {
            return Err(invalid("--rate-hz", "must be > 0 and <= 1e6"));
        }
        if self.batch == 0 || self.batch > orient_wire::MAX_BATCH_SAMPLES {
            return Err(invalid(
                "--batch",
                format!("must be 1 ..= {}", orient_wire::MAX_BATCH_SAMPLES),
            ));
        }
        if self.shm_prefix.is_empty() {
            return Err(invalid("--shm-prefix", "must not be empty"));
        }
        if self.connections == 0 {
            return Err(invalid("--connections", "must be at least 1"));
        }
        if !(0.0..=0.5).contains(&self.jitter) {
            return Err(invalid("--jitter", "must be in [0, 0.5]"));
        }
        if !(self.max_gap_s.is_finite() && self.max_gap_s > 0.0) {
            return Err(invalid("--max-gap-s", "must be > 0"));
        }
        if !(self.timeout_s.is_finite() && self.timeout_s > 0.0) {
            return Err(invalid("--timeout-s", "must be > 0"));
        }
        if let Some(t) = self.tolerance_rad
            && !(t.is_finite() && t > 0.0)
        {
            return Err(invalid("--tolerance-rad", "must be > 0"));
        }
        for (flag, v) in [
            ("--omega", self.omega),
            ("--alpha", self.alpha),
            ("--beta-deg", self.beta_deg),
        ] {
            if !v.is_finite() {
                return Err(invalid(flag, "must be a finite number"));
            }
        }
        Ok(())
    }

    /// `--pace`: realtime, max, or a target rate.
    fn pace(&self) -> Result<Pace, ConfigError> {
        Ok(match self.pace.as_str() {
            "realtime" => Pace::Target(self.rate_hz * self.streams as f64),
            "max" => Pace::Max,
            other => match other.parse::<f64>() {
                Ok(v) if v.is_finite() && v > 0.0 => Pace::Target(v),
                _ => {
                    return Err(invalid(
                        "--pace",
                        format!("{other:?}: use realtime, max, or samples/s > 0"),
                    ));
                }
            },
        })
    }

    /// `--duration-s` (10 s unless `--samples` bounds the run instead).
    fn duration(&self) -> Result<Option<Duration>, ConfigError> {
        Ok(match self.duration_s {
            Some(d) if !(d.is_finite() && d > 0.0) => {
                return Err(invalid("--duration-s", "must be > 0"));
            }
            Some(d) => Some(Duration::from_secs_f64(d)),
            None if self.samples.is_none() => Some(Duration::from_secs(10)),
            None => None,
        })
    }

    /// `--motion` with its parameters (`--replay FILE` is loaded here).
    fn motion(&self) -> Result<Motion, ConfigError> {
        Ok(match self.motion {
            MotionKind::Constant => Motion::Constant { omega: self.omega },
            MotionKind::Ramp => Motion::Ramp {
                omega0: self.omega,
                alpha: self.alpha,
            },
            MotionKind::Coning => Motion::Coning {
                omega: self.omega,
                beta: self.beta_deg.to_radians(),
            },
            MotionKind::Replay => {
                let Some(path) = &self.replay else {
                    return Err(invalid("--replay", "--motion replay needs --replay FILE"));
                };
                let r = Replay::load(path).map_err(|error| ConfigError::Replay {
                    path: path.clone(),
                    error,
                })?;
                Motion::Replay(std::sync::Arc::new(r))
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(args: &[&str]) -> Result<Config, ConfigError> {
        let mut v = vec!["orient-load"];
        v.extend_from_slice(args);
        Args::try_parse_from(v).expect("clap").validate()
    }

    #[test]
    fn defaults_are_a_ten_second_realtime_coning_run() {
        let c = parse(&[]).unwrap();
        assert_eq!(c.stop.duration, Some(Duration::from_secs(10)));
        assert_eq!(c.pace, Pace::Target(1000.0));
        assert_eq!(c.daemon_integrator, Integrator::Coning);
        assert!(matches!(c.motion, Motion::Coning { .. }));
    }

    #[test]
    fn samples_alone_means_no_duration_limit() {
        let c = parse(&["--samples", "50", "--pace", "max"]).unwrap();
        assert_eq!(c.stop.duration, None);
        assert_eq!(c.pace, Pace::Max);
    }

    #[test]
    fn bad_values_name_their_flag() {
        for (args, flag) in [
            (&["--streams", "0"][..], "--streams"),
            (&["--pace", "fast"], "--pace"),
            (&["--url", "https://x"], "--url"),
            (&["--motion", "replay"], "--replay"),
            (&["--jitter", "0.9"], "--jitter"),
            (&["--batch", "0"], "--batch"),
        ] {
            match parse(args) {
                Err(ConfigError::Invalid { flag: f, .. }) => assert_eq!(f, flag, "{args:?}"),
                other => panic!("{args:?}: {other:?}"),
            }
        }
    }

    #[test]
    fn a_missing_replay_file_is_a_replay_error() {
        let e = parse(&["--motion", "replay", "--replay", "/nonexistent/x.csv"]).unwrap_err();
        assert!(matches!(e, ConfigError::Replay { .. }), "{e}");
    }
}
