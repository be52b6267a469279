//! Configuration in two stages: [`RawConfig`] (flags and the `--config` TOML
//! file, as the user wrote them) and [`Config`] (validated: every value usable).
//!
//! Precedence: a flag given on the command line beats the TOML file, which
//! beats the embedded defaults. The TOML keys are the flag names with `_` for
//! `-` (`listen`, `data_dir`, `durability`, `snapshot_interval_ms`,
//! `auth_file`, `no_shm`, `insecure`, ...).

use crate::auth::AuthTable;
use anyhow::{Context, bail};
use clap::Parser;
use orient_engine::EngineConfig;
use serde::Deserialize;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

/// How sample effects reach the disk.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Durability {
    /// Memory only.
    None,
    /// Dirty streams are written at least every `snapshot_interval`.
    Snapshot,
    /// A sample POST is answered only after its effect is committed.
    Sync,
}

/// Whether the shared-memory services are opened.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shm {
    /// Open the iceoryx2 services.
    Enabled,
    /// `--no-shm`.
    Disabled,
}

/// The flags, exactly as on the command line (all optional, so that the TOML
/// file and defaults can fill in what is absent).
#[derive(Debug, Clone, Default, Parser, Deserialize)]
#[command(
    name = "orientd",
    version,
    about = "orientd: gyro streams in, exact attitudes out"
)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    /// TOML file with any of these settings (flags given here win).
    #[arg(long, value_name = "FILE")]
    #[serde(skip)]
    pub config: Option<PathBuf>,
    /// Address to listen on (default 127.0.0.1:8080; port 0 picks a free port).
    #[arg(long, value_name = "ADDR")]
    pub listen: Option<SocketAddr>,
    /// Where state survives restarts (default ./data).
    #[arg(long, value_name = "DIR")]
    pub data_dir: Option<PathBuf>,
    /// none | snapshot | sync (default snapshot).
    #[arg(long, value_enum)]
    pub durability: Option<Durability>,
    /// Snapshot period in ms (default 100).
    #[arg(long, value_name = "N")]
    pub snapshot_interval_ms: Option<u64>,
    /// TOML file of bearer tokens and scopes; without it the API is open.
    #[arg(long, value_name = "FILE")]
    pub auth_file: Option<PathBuf>,
    /// Allow an open API on a non-loopback address.
    #[arg(long)]
    #[serde(default)]
    pub insecure: bool,
    /// Do not open the shared-memory services.
    #[arg(long)]
    #[serde(default)]
    pub no_shm: bool,
    /// Largest request body in bytes (default 8 MiB).
    #[arg(long, value_name = "BYTES")]
    pub max_body_bytes: Option<usize>,
    /// Time limit for one HTTP request, ms (default 30000).
    #[arg(long, value_name = "MS")]
    pub request_timeout_ms: Option<u64>,
    /// Most streams held at once (default 1000000).
    #[arg(long, value_name = "N")]
    pub max_streams: Option<usize>,
    /// Global budget for all streams' kept history, MiB (default: a quarter
    /// of the memory the process may use: RAM or its cgroup's limit). A new
    /// stream is refused (507) while the history fills it; a stream whose
    /// history the budget cannot grow keeps less (its oldest samples go).
    #[arg(long, value_name = "MIB")]
    pub max_history_mb: Option<u64>,
    /// iceoryx2 service-name prefix (default "orientd"), so that several
    /// daemons (or tests) on one host do not share services.
    #[arg(long, value_name = "PREFIX")]
    pub shm_prefix: Option<String>,
    /// iceoryx2 root path for its runtime files (default iceoryx2's own,
    /// /tmp/iceoryx2/); shared-memory clients must use the same.
    #[arg(long, value_name = "DIR")]
    pub shm_iox_root: Option<PathBuf>,
    /// iceoryx2 file prefix, also naming the /dev/shm files (default
    /// iceoryx2's own, iox2_); shared-memory clients must use the same.
    #[arg(long, value_name = "PREFIX")]
    pub shm_iox_prefix: Option<String>,
    /// Most streams with a shared-memory attitude service of their own
    /// (default 4096, lowered to what the open-file limit allows); every
    /// stream is also on the one all-streams attitudes service.
    #[arg(long, value_name = "N")]
    pub shm_max_stream_services: Option<usize>,
    /// Log filter, tracing's EnvFilter syntax (default "info"; RUST_LOG wins).
    #[arg(long, value_name = "FILTER")]
    pub log: Option<String>,
    /// Serve the Foxglove WebSocket protocol on ADDR (e.g. 127.0.0.1:8765;
    /// off by default). It has no authentication: a non-loopback address
    /// needs --insecure.
    #[arg(long, value_name = "ADDR")]
    pub foxglove: Option<SocketAddr>,
    /// Most messages per second on each Foxglove channel, and of each
    /// stream's attitude topics in recordings (default 50).
    #[arg(long, value_name = "HZ")]
    pub foxglove_max_hz: Option<f64>,
    /// Record every accepted sample batch and the attitudes as MCAP files
    /// in DIR (off by default).
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// Size at which a recording file is closed and the next one begun, MiB
    /// (default 256).
    #[arg(long, value_name = "MIB")]
    pub record_max_mb: Option<u64>,
}

/// The validated configuration.
#[derive(Debug, Clone)]
pub struct Config {
    /// Listen address.
    pub listen: SocketAddr,
    /// Data directory.
    pub data_dir: PathBuf,
    /// Durability mode.
    pub durability: Durability,
    /// Snapshot period (≥ 1 ms).
    pub snapshot_interval: Duration,
    /// Tokens, if auth is on.
    pub auth: Option<AuthTable>,
    /// Shared memory on or off.
    pub shm: Shm,
    /// iceoryx2 service-name prefix.
    pub shm_prefix: String,
    /// iceoryx2 root path (None: iceoryx2's default).
    pub shm_iox_root: Option<PathBuf>,
    /// iceoryx2 file prefix (None: iceoryx2's default).
    pub shm_iox_prefix: Option<String>,
    /// Most per-stream attitude services.
    pub shm_max_stream_services: usize,
    /// Largest request body, bytes.
    pub max_body_bytes: usize,
    /// Per-request time limit.
    pub request_timeout: Duration,
    /// Most streams.
    pub max_streams: usize,
    /// The global budget for kept history, bytes.
    pub max_history_bytes: usize,
    /// Log filter.
    pub log: String,
    /// The Foxglove live server, if on.
    pub foxglove: Option<crate::foxglove::FoxgloveConfig>,
    /// Recording, if on.
    pub record: Option<crate::record::RecordConfig>,
}

impl RawConfig {
    /// Merges `self` (flags) over the TOML file named by `--config`, if any.
    pub fn with_file(self) -> anyhow::Result<Self> {
        let Some(path) = &self.config else {
            return Ok(self);
        };
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading config file {}", path.display()))?;
        let file: RawConfig = toml::from_str(&text)
            .with_context(|| format!("parsing config file {}", path.display()))?;
        Ok(Self {
            config: self.config.clone(),
            listen: self.listen.or(file.listen),
            data_dir: self.data_dir.or(file.data_dir),
            durability: self.durability.or(file.durability),
            snapshot_interval_ms: self.snapshot_interval_ms.or(file.snapshot_interval_ms),
            auth_file: self.auth_file.or(file.auth_file),
            insecure: self.insecure || file.insecure,
            no_shm: self.no_shm || file.no_shm,
            max_body_bytes: self.max_body_bytes.or(file.max_body_bytes),
            request_timeout_ms: self.request_timeout_ms.or(file.request_timeout_ms),
            max_streams: self.max_streams.or(file.max_streams),
            max_history_mb: self.max_history_mb.or(file.max_history_mb),
            shm_prefix: self.shm_prefix.or(file.shm_prefix),
            shm_iox_root: self.shm_iox_root.or(file.shm_iox_root),
            shm_iox_prefix: self.shm_iox_prefix.or(file.shm_iox_prefix),
            shm_max_stream_services: self
                .shm_max_stream_services
                .or(file.shm_max_stream_services),
            log: self.log.or(file.log),
            foxglove: self.foxglove.or(file.foxglove),
            foxglove_max_hz: self.foxglove_max_hz.or(file.foxglove_max_hz),
            record: self.record.or(file.record),
            record_max_mb: self.record_max_mb.or(file.record_max_mb),
        })
    }

    /// Validates, filling in defaults.
    pub fn validate(self) -> anyhow::Result<Config> {
        let raw = self.with_file()?;
        let listen = raw
            .listen
            .unwrap_or_else(|| SocketAddr::from(([127, 0, 0, 1], 8080)));
        let auth = match &raw.auth_file {
            Some(p) => Some(AuthTable::load(p)?),
            None => None,
        };
        if auth.is_none() && !listen.ip().is_loopback() && !raw.insecure {
            bail!(
                "refusing to serve an open API on non-loopback address {listen}: give --auth-file FILE, \
                 or --insecure to accept the risk"
            );
        }
        let interval = raw.snapshot_interval_ms.unwrap_or(100);
        if interval == 0 {
            bail!("--snapshot-interval-ms must be at least 1");
        }
        let max_body_bytes = raw
            .max_body_bytes
            .unwrap_or(orient_wire::DEFAULT_MAX_BODY_BYTES);
        if max_body_bytes < 1024 {
            bail!("--max-body-bytes must be at least 1024");
        }
        let timeout = raw.request_timeout_ms.unwrap_or(30_000);
        if timeout == 0 {
            bail!("--request-timeout-ms must be at least 1");
        }
        let shm_prefix = raw.shm_prefix.unwrap_or_else(|| "orientd".to_string());
        if !is_name(&shm_prefix, 64) {
            bail!("--shm-prefix must be 1-64 characters of [A-Za-z0-9._-]");
        }
        if let Some(root) = &raw.shm_iox_root
            && !root.is_absolute()
        {
            bail!("--shm-iox-root must be an absolute path");
        }
        if let Some(p) = &raw.shm_iox_prefix
            && !is_name(p, 32)
        {
            bail!("--shm-iox-prefix must be 1-32 characters of [A-Za-z0-9._-]");
        }
        let shm_max_stream_services = raw
            .shm_max_stream_services
            .unwrap_or(orient_shm::ShmConfig::default().max_attitude_services);
        if shm_max_stream_services > 1 << 20 {
            bail!("--shm-max-stream-services must be at most 1048576");
        }
        let live_hz = raw.foxglove_max_hz.unwrap_or(50.0);
        if !(live_hz.is_finite() && live_hz > 0.0 && live_hz <= 1000.0) {
            bail!("--foxglove-max-hz must be > 0 and at most 1000");
        }
        let live_period = Duration::from_secs_f64(1.0 / live_hz);
        if let Some(addr) = raw.foxglove
            && !addr.ip().is_loopback()
            && !raw.insecure
        {
            bail!(
                "refusing to serve Foxglove (which has no authentication) on non-loopback address \
                 {addr}: use a loopback address, or --insecure to accept the risk"
            );
        }
        let max_history_bytes = match raw.max_history_mb {
            None => default_history_budget(),
            Some(mb) if (1..=MAX_HISTORY_MB).contains(&mb) => (mb << 20) as usize,
            Some(_) => bail!("--max-history-mb must be between 1 and {MAX_HISTORY_MB}"),
        };
        let record_max_mb = raw.record_max_mb.unwrap_or(256);
        if !(1..=1 << 20).contains(&record_max_mb) {
            bail!("--record-max-mb must be between 1 and 1048576");
        }
        Ok(Config {
            foxglove: raw.foxglove.map(|addr| crate::foxglove::FoxgloveConfig {
                addr,
                period: live_period,
            }),
            record: raw.record.map(|dir| crate::record::RecordConfig {
                dir,
                max_file_bytes: record_max_mb << 20,
                attitude_period: live_period,
            }),
            listen,
            data_dir: raw.data_dir.unwrap_or_else(|| PathBuf::from("./data")),
            durability: raw.durability.unwrap_or(Durability::Snapshot),
            snapshot_interval: Duration::from_millis(interval),
            auth,
            shm: if raw.no_shm {
                Shm::Disabled
            } else {
                Shm::Enabled
            },
            shm_prefix,
            shm_iox_root: raw.shm_iox_root,
            shm_iox_prefix: raw.shm_iox_prefix,
            shm_max_stream_services,
            max_body_bytes,
            request_timeout: Duration::from_millis(timeout),
            max_streams: raw
                .max_streams
                .unwrap_or(EngineConfig::default().max_streams)
                .max(1),
            max_history_bytes,
            log: raw.log.unwrap_or_else(|| "info".to_string()),
        })
    }
}

/// The largest `--max-history-mb` (16 TiB; it must fit a byte count).
const MAX_HISTORY_MB: u64 = 1 << 24;

/// The default history budget: a quarter of what the process may use, the
/// smaller of the RAM (`MemTotal` in `/proc/meminfo`) and its cgroup v2
/// limit (`/sys/fs/cgroup/memory.max`); 1 GiB when neither can be read.
fn default_history_budget() -> usize {
    let ram = std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| {
        let kib = t.lines().find_map(|l| l.strip_prefix("MemTotal:"))?;
        kib.trim().trim_end_matches("kB").trim().parse::<u64>().ok()
    });
    let cgroup = std::fs::read_to_string("/sys/fs/cgroup/memory.max")
        .ok()
        .and_then(|t| t.trim().parse::<u64>().ok());
    let bytes = match (ram.map(|k| k.saturating_mul(1024)), cgroup) {
        (Some(r), Some(c)) => r.min(c),
        (Some(x), None) | (None, Some(x)) => x,
        (None, None) => 4 << 30,
    };
    usize::try_from(bytes / 4)
        .unwrap_or(usize::MAX)
        .max(1 << 20)
}

/// 1 to `max` characters of `[A-Za-z0-9._-]` (names that iceoryx2 and the
/// file system take as they are).
fn is_name(s: &str, max: usize) -> bool {
    !s.is_empty() && s.len() <= max && s.chars().all(orient_engine::is_id_char)
}

impl Config {
    /// The embedded defaults with memory-only durability and no shared memory,
    /// for tests and embedding.
    #[must_use]
    pub fn for_tests() -> Self {
        Config {
            listen: SocketAddr::from(([127, 0, 0, 1], 0)),
            data_dir: PathBuf::from("./data"),
            durability: Durability::None,
            snapshot_interval: Duration::from_millis(100),
            auth: None,
            shm: Shm::Disabled,
            shm_prefix: "orientd-test".into(),
            shm_iox_root: None,
            shm_iox_prefix: None,
            shm_max_stream_services: orient_shm::ShmConfig::default().max_attitude_services,
            max_body_bytes: orient_wire::DEFAULT_MAX_BODY_BYTES,
            request_timeout: Duration::from_secs(30),
            max_streams: EngineConfig::default().max_streams,
            max_history_bytes: 1 << 30,
            log: "warn".into(),
            foxglove: None,
            record: None,
        }
    }
}
