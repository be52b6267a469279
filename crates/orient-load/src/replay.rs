//! `orient-load replay FILE.mcap`: sends the samples of an MCAP recording to
//! a daemon, one fresh stream per recorded stream (orientd's own recordings)
//! or per IMU topic (ROS 2 bags), and checks the attitudes it gets back
//! against those recorded.
//!
//! - orientd recordings (`--record`): each `/orientd/{id}/samples` channel
//!   carries the stream's configuration in its metadata; a new channel of the
//!   same stream (it was replaced) re-creates it. Every recorded batch is sent
//!   as it is (protobuf), and every recorded attitude (`/orientd/{id}/attitude`,
//!   written after the batch it follows) is compared with the daemon's answer
//!   to that batch: same `t_ns`, and the angle between the quaternions.
//! - ROS 2 bags: one stream per `sensor_msgs/msg/Imu` topic (CDR) → `t_ns`
//!   from `header.stamp`, gyro from `angular_velocity`, acc from
//!   `linear_acceleration`, and `sensor_msgs/msg/MagneticField` (tesla) from
//!   the topic that joins it as mag ([`crate::ros`] says which topic joins
//!   which, and how readings ride on samples); batches of `--batch` samples.
//!   A stamp not after the previous one of its topic is reported and skipped.
//!
//! The file is read as a stream (its summary, when it has one, for the list
//! of channels; then its messages in file order), so memory grows with the
//! largest chunk, not with the file. A file that ends early (the daemon was
//! killed) is replayed up to its last complete chunk, with a warning.

use crate::{cdr, ros};
use clap::ValueEnum;
use orient_wire::json::{IngestResponse, SampleJson, SamplesRequest};
use orient_wire::pb;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use thiserror::Error;

/// How fast to send.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ReplayPace {
    /// As recorded: each message at its log time after the first.
    Recorded,
    /// As fast as the daemon answers.
    Max,
}

/// `orient-load replay` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct ReplayArgs {
    /// The MCAP file: an orientd recording, or a ROS 2 bag with
    /// sensor_msgs/msg/Imu messages (CDR), and optionally
    /// sensor_msgs/msg/MagneticField messages (tesla) sent as the mag of the
    /// Imu topic of their namespace (or of the only Imu topic).
    pub file: PathBuf,
    /// Base URL of the daemon (http only).
    #[arg(long, default_value = "http://127.0.0.1:8080")]
    pub url: String,
    /// Bearer token (needs `admin` and `write`). Also ORIENT_LOAD_TOKEN.
    #[arg(long, env = "ORIENT_LOAD_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// Replay only this topic (repeatable): a ROS 2 Imu or MagneticField
    /// topic, or an orientd `/orientd/{id}/samples` topic. Default: every
    /// such topic.
    #[arg(long = "topic", value_name = "T")]
    pub topics: Vec<String>,
    /// The id of the stream to replay into (only when one stream or topic is
    /// replayed). Default: the recorded stream's id; for a ROS topic, its
    /// name with `/` as `.` (`/imu/data` → `imu.data`).
    #[arg(long, value_name = "ID")]
    pub stream: Option<String>,
    /// `recorded` keeps the recording's timing; `max` sends at once.
    #[arg(long, value_enum, default_value = "max")]
    pub pace: ReplayPace,
    /// ROS 2 bags: samples per POST.
    #[arg(long, default_value_t = 100)]
    pub batch: usize,
    /// ROS 2 bags: the stream configuration (a PUT body, JSON; default `{}`).
    #[arg(long, value_name = "JSON")]
    pub config: Option<String>,
    /// Largest angle between a recorded and a replayed attitude that still
    /// passes, rad (the same daemon version gives 0).
    #[arg(long, default_value_t = 1e-9)]
    pub tolerance_rad: f64,
    /// Also write the report as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
}

/// Why a replay could not run (each with its exit code).
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ReplayError {
    /// The file cannot be read or holds nothing to replay (exit 2).
    #[error("{0}")]
    File(String),
    /// Bad arguments (exit 2).
    #[error("{0}")]
    Args(String),
    /// The daemon cannot be reached or refused a request (exit 3).
    #[error("{0}")]
    Daemon(String),
    /// The report could not be written (exit 6).
    #[error("{0}")]
    Report(String),
}

impl ReplayError {
    /// The process exit code.
    #[must_use]
    pub fn exit_code(&self) -> u8 {
        match self {
            Self::File(_) | Self::Args(_) => 2,
            Self::Daemon(_) => 3,
            Self::Report(_) => 6,
        }
    }
}

/// The daemon's refusal of one batch (a 4xx other than 401 and 403): noted
/// in the stream's report and counted, and the replay goes on.
#[derive(Debug)]
struct Refused {
    status: reqwest::StatusCode,
    /// The answer's body (problem+json).
    body: String,
}

impl std::fmt::Display for Refused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.status, self.body)
    }
}

/// What happened to one replayed stream.
#[derive(Debug, Clone, Default, Serialize)]
pub struct StreamReport {
    /// The daemon stream written.
    pub stream: String,
    /// Where its samples came from (a topic).
    pub source: String,
    /// Times the stream was (re)created.
    pub creates: u64,
    /// Batches the daemon accepted.
    pub batches: u64,
    /// Samples the daemon accepted.
    pub samples: u64,
    /// Batches the daemon refused (with the first few reasons).
    pub rejected_batches: u64,
    /// Messages skipped: a stamp not after the previous one of its topic
    /// (ROS bags), or undecodable.
    pub skipped: u64,
    /// ROS bags: magnetometer readings sent (each on an Imu sample).
    pub mag_samples: u64,
    /// ROS bags: magnetometer readings dropped (a newer one rode on the same
    /// Imu sample, or no Imu sample came after it).
    pub mag_dropped: u64,
    /// The first few skips and refusals, explained.
    pub notes: Vec<String>,
    /// Recorded attitudes compared with the daemon's.
    pub attitudes_checked: u64,
    /// Recorded attitudes with no answer of the same `t_ns` to compare with
    /// (their batch was not recorded or not accepted).
    pub attitudes_unmatched: u64,
    /// Largest angle between a recorded and a replayed attitude, rad.
    pub max_difference_rad: f64,
    /// The daemon's last answer: `t_ns` and attitude `[x, y, z, w]`.
    pub last_t_ns: Option<u64>,
    /// See `last_t_ns`.
    pub last_attitude: Option<[f64; 4]>,
}

/// The whole replay's outcome.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ReplayReport {
    /// `orientd` or `ros2`.
    pub kind: String,
    /// Messages read from the file.
    pub messages: u64,
    /// Why the file ended early, if it did.
    pub truncated: Option<String>,
    /// About the file as a whole (e.g. a MagneticField topic not replayed).
    pub notes: Vec<String>,
    /// Per stream, by stream id.
    pub streams: BTreeMap<String, StreamReport>,
    /// Whether every batch was accepted and every checked attitude within the
    /// tolerance.
    pub passed: bool,
}

impl ReplayReport {
    /// A plain-text summary.
    #[must_use]
    pub fn table(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "replay of a {} recording: {} messages{}",
            self.kind,
            self.messages,
            self.truncated
                .as_ref()
                .map(|t| format!(" (file ends early: {t})"))
                .unwrap_or_default()
        );
        for n in &self.notes {
            let _ = writeln!(s, "{n}");
        }
        let _ = writeln!(
            s,
            "{:<24} {:>8} {:>10} {:>8} {:>8} {:>8} {:>10} {:>12}",
            "stream",
            "batches",
            "samples",
            "refused",
            "skipped",
            "checked",
            "unmatched",
            "max diff rad"
        );
        for r in self.streams.values() {
            let _ = writeln!(
                s,
                "{:<24} {:>8} {:>10} {:>8} {:>8} {:>8} {:>10} {:>12.3e}",
                r.stream,
                r.batches,
                r.samples,
                r.rejected_batches,
                r.skipped,
                r.attitudes_checked,
                r.attitudes_unmatched,
                r.max_difference_rad
            );
            if r.mag_samples + r.mag_dropped > 0 {
                let _ = writeln!(
                    s,
                    "  magnetometer readings: {} sent on Imu samples, {} dropped",
                    r.mag_samples, r.mag_dropped
                );
            }
            for n in &r.notes {
                let _ = writeln!(s, "  {n}");
            }
        }
        let _ = writeln!(s, "{}", if self.passed { "PASSED" } else { "FAILED" });
        s
    }
}

/// Keeps at most this many notes per stream.
const MAX_NOTES: usize = 10;

impl StreamReport {
    fn note(&mut self, n: String) {
        if self.notes.len() < MAX_NOTES {
            self.notes.push(n);
        }
    }
}

/// The daemon, over blocking HTTP.
struct Daemon {
    http: reqwest::blocking::Client,
    url: String,
    token: Option<String>,
}

impl Daemon {
    fn request(&self, method: reqwest::Method, path: &str) -> reqwest::blocking::RequestBuilder {
        let r = self.http.request(method, format!("{}{path}", self.url));
        match &self.token {
            Some(t) => r.bearer_auth(t),
            None => r,
        }
    }

    /// Creates (or resets) `id` with `config` (a PUT body).
    fn create(&self, id: &str, config: &str) -> Result<(), ReplayError> {
        let resp = self
            .request(reqwest::Method::PUT, &format!("/v1/streams/{id}"))
            .header("content-type", "application/json")
            .body(config.to_string())
            .send()
            .map_err(|e| ReplayError::Daemon(format!("PUT /v1/streams/{id}: {e}")))?;
        let status = resp.status();
        if status.is_success() {
            Ok(())
        } else {
            Err(ReplayError::Daemon(format!(
                "PUT /v1/streams/{id} answered {status}: {}",
                resp.text().unwrap_or_default()
            )))
        }
    }

    /// POSTs a batch; `Ok(Err(refused))` when the daemon refused it.
    fn post(
        &self,
        id: &str,
        content_type: &str,
        body: Vec<u8>,
    ) -> Result<Result<IngestResponse, Refused>, ReplayError> {
        let resp = self
            .request(reqwest::Method::POST, &format!("/v1/streams/{id}/samples"))
            .header("content-type", content_type)
            .body(body)
            .send()
            .map_err(|e| ReplayError::Daemon(format!("POST /v1/streams/{id}/samples: {e}")))?;
        let status = resp.status();
        let text = resp.text().unwrap_or_default();
        if status.is_success() {
            serde_json::from_str(&text).map(Ok).map_err(|e| {
                ReplayError::Daemon(format!("unexpected answer to a batch ({e}): {text}"))
            })
        } else if status.is_client_error() && status.as_u16() != 401 && status.as_u16() != 403 {
            Ok(Err(Refused { status, body: text }))
        } else {
            Err(ReplayError::Daemon(format!(
                "POST /v1/streams/{id}/samples answered {status}: {text}"
            )))
        }
    }
}

/// A ROS topic's name as a stream id: `/` becomes `.`, the leading one
/// dropped, anything outside `[A-Za-z0-9._-]` becomes `_`.
#[must_use]
pub fn stream_id_for_topic(topic: &str) -> String {
    let id: String = topic
        .trim_start_matches('/')
        .chars()
        .map(|c| match c {
            '/' => '.',
            c if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') => c,
            _ => '_',
        })
        .take(128)
        .collect();
    if id.is_empty() { "imu".into() } else { id }
}

/// What a channel is to the replay.
#[derive(Debug, Clone)]
enum Source {
    /// orientd samples of stream `id`, with its configuration.
    Samples { id: String, config: String },
    /// orientd attitude documents of stream `id`.
    Attitude { id: String },
    /// ROS 2 `sensor_msgs/msg/Imu`.
    Imu,
    /// ROS 2 `sensor_msgs/msg/MagneticField`.
    Mag,
    /// Anything else (including orientd transforms): ignored.
    Other,
}

fn classify(ch: &mcap::Channel<'_>) -> Source {
    let schema = ch.schema.as_ref().map(|s| s.name.as_str()).unwrap_or("");
    let stream = ch.metadata.get("orientd.stream").cloned();
    match (schema, ch.message_encoding.as_str()) {
        ("orientd.v1.SampleBatch", "protobuf") => Source::Samples {
            id: stream.unwrap_or_else(|| {
                stream_id_for_topic(
                    ch.topic
                        .strip_prefix("/orientd/")
                        .and_then(|t| t.strip_suffix("/samples"))
                        .unwrap_or(&ch.topic),
                )
            }),
            config: ch
                .metadata
                .get("orientd.config")
                .cloned()
                .unwrap_or_else(|| "{}".into()),
        },
        (_, "json") if ch.topic.starts_with("/orientd/") && ch.topic.ends_with("/attitude") => {
            Source::Attitude {
                id: ch.topic["/orientd/".len()..ch.topic.len() - "/attitude".len()].to_string(),
            }
        }
        (ros::IMU, "cdr") => Source::Imu,
        (ros::MAG, "cdr") => Source::Mag,
        _ => Source::Other,
    }
}

/// One replayed stream's running state.
struct Live {
    report: StreamReport,
    /// The channel (epoch) its samples came from last (orientd recordings).
    channel: Option<u16>,
    /// ROS: the samples being gathered.
    merge: ros::Merge,
}

impl Live {
    fn new(stream: String, source: String) -> Self {
        Self {
            report: StreamReport {
                stream,
                source,
                ..StreamReport::default()
            },
            channel: None,
            merge: ros::Merge::default(),
        }
    }

    fn answered(&mut self, answer: Result<IngestResponse, Refused>, samples: usize) {
        match answer {
            Ok(a) => {
                self.report.batches += 1;
                self.report.samples += a.accepted;
                self.report.last_t_ns = a.t_ns;
                self.report.last_attitude = Some(a.attitude);
            }
            Err(problem) => {
                self.report.rejected_batches += 1;
                self.report.note(format!(
                    "a batch of {samples} samples was refused: {problem}"
                ));
            }
        }
    }

    fn skipped(&mut self, note: String) {
        self.report.skipped += 1;
        self.report.note(note);
    }
}

/// A channel of the file.
type ChannelRef = std::sync::Arc<mcap::Channel<'static>>;

/// The channels of the file: from its summary, or (a file without one, e.g.
/// cut short) from a first pass over its messages. Reads the file as a
/// stream, never whole.
fn channels(path: &Path) -> Result<Vec<ChannelRef>, ReplayError> {
    if let Some(s) = summary(path)? {
        return Ok(s.channels.into_values().collect());
    }
    let mut seen: BTreeMap<u16, ChannelRef> = BTreeMap::new();
    for m in mcap::io::MessageReader::new(open(path)?).map_while(Result::ok) {
        seen.entry(m.channel.id).or_insert(m.channel);
    }
    Ok(seen.into_values().collect())
}

/// The file's summary section, if it has a readable one.
fn summary(path: &Path) -> Result<Option<mcap::Summary>, ReplayError> {
    use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};
    use std::io::{Read, Seek};
    let mut file = open(path)?;
    let size = file
        .get_ref()
        .metadata()
        .map_err(|e| ReplayError::File(format!("cannot read {}: {e}", path.display())))?
        .len();
    let mut reader =
        SummaryReader::new_with_options(SummaryReaderOptions::default().with_file_size(size));
    while let Some(event) = reader.next_event() {
        let step = match event {
            Ok(SummaryReadEvent::ReadRequest(n)) => {
                file.read(reader.insert(n)).map(|r| reader.notify_read(r))
            }
            Ok(SummaryReadEvent::SeekRequest(to)) => {
                file.seek(to).map(|pos| reader.notify_seeked(pos))
            }
            // No summary to be had (cut short, not MCAP): the caller reads on.
            Err(_) => return Ok(None),
        };
        if step.is_err() {
            return Ok(None);
        }
    }
    Ok(reader.finish())
}

fn open(path: &Path) -> Result<std::io::BufReader<std::fs::File>, ReplayError> {
    std::fs::File::open(path)
        .map(std::io::BufReader::new)
        .map_err(|e| ReplayError::File(format!("cannot read {}: {e}", path.display())))
}

/// A replay in progress.
struct Replay<'a> {
    args: &'a ReplayArgs,
    daemon: Daemon,
    /// The PUT body of streams made from ROS topics.
    ros_config: String,
    report: ReplayReport,
    live: HashMap<String, Live>,
    /// The daemon stream each recorded stream id or Imu topic replays into.
    sources: HashMap<String, String>,
    /// The Imu topic each MagneticField topic joins.
    mag_of: HashMap<String, String>,
    /// Whether orientd samples / ROS messages were replayed.
    kinds: (bool, bool),
}

/// Runs the replay.
pub fn run(args: &ReplayArgs) -> Result<ReplayReport, ReplayError> {
    if args.batch == 0 || args.batch > orient_wire::MAX_BATCH_SAMPLES {
        return Err(ReplayError::Args(format!(
            "--batch must be between 1 and {}",
            orient_wire::MAX_BATCH_SAMPLES
        )));
    }
    if args.tolerance_rad.is_nan() || args.tolerance_rad < 0.0 {
        return Err(ReplayError::Args("--tolerance-rad must be >= 0".into()));
    }
    let ros_config = args.config.clone().unwrap_or_else(|| "{}".into());
    serde_json::from_str::<serde_json::Value>(&ros_config)
        .map_err(|e| ReplayError::Args(format!("--config is not JSON: {e}")))?;
    let channels = channels(&args.file)?;
    let daemon = Daemon {
        http: reqwest::blocking::Client::builder()
            .timeout(Duration::from_secs(60))
            .build()
            .map_err(|e| ReplayError::Daemon(format!("HTTP client: {e}")))?,
        url: args.url.trim_end_matches('/').to_string(),
        token: args.token.clone(),
    };
    let mut r = Replay {
        args,
        daemon,
        ros_config,
        report: ReplayReport::default(),
        live: HashMap::new(),
        sources: HashMap::new(),
        mag_of: HashMap::new(),
        kinds: (false, false),
    };
    r.pair_topics(&channels);
    r.messages()?;
    r.finish()
}

impl Replay<'_> {
    fn wanted(&self, topic: &str) -> bool {
        self.args.topics.is_empty() || self.args.topics.iter().any(|t| t == topic)
    }

    /// Decides which Imu topic each wanted MagneticField topic joins.
    fn pair_topics(&mut self, channels: &[ChannelRef]) {
        let of_kind = |kind: fn(&Source) -> bool| {
            let mut t: Vec<&str> = channels
                .iter()
                .filter(|c| kind(&classify(c)) && self.wanted(&c.topic))
                .map(|c| c.topic.as_str())
                .collect();
            t.sort_unstable();
            t.dedup();
            t
        };
        let imu = of_kind(|s| matches!(s, Source::Imu));
        let mag = of_kind(|s| matches!(s, Source::Mag));
        let (pairs, notes) = ros::pair_mag_topics(&imu, &mag);
        self.mag_of = pairs;
        self.report.notes = notes;
    }

    /// Replays every message of the file, in file order, reading it as a
    /// stream (memory grows with the largest chunk, not the file).
    fn messages(&mut self) -> Result<(), ReplayError> {
        let started = Instant::now();
        let mut first_log_time: Option<u64> = None;
        for message in mcap::io::MessageReader::new(open(&self.args.file)?) {
            let message = match message {
                Ok(m) => m,
                Err(mcap::McapError::BadMagic) if self.report.messages == 0 => {
                    return Err(ReplayError::File(format!(
                        "{} is not an MCAP file",
                        self.args.file.display()
                    )));
                }
                Err(e) => {
                    self.report.truncated = Some(e.to_string());
                    break;
                }
            };
            self.report.messages += 1;
            let source = classify(&message.channel);
            let topic = message.channel.topic.as_str();
            let take = match &source {
                Source::Other => false,
                // An attitude topic goes with its stream's samples topic.
                Source::Attitude { id } => self.wanted(&format!("/orientd/{id}/samples")),
                Source::Mag => self.mag_of.contains_key(topic),
                Source::Samples { .. } | Source::Imu => self.wanted(topic),
            };
            if !take {
                continue;
            }
            if self.args.pace == ReplayPace::Recorded {
                let first = *first_log_time.get_or_insert(message.log_time);
                let due = Duration::from_nanos(message.log_time.saturating_sub(first));
                if let Some(wait) = due.checked_sub(started.elapsed()) {
                    std::thread::sleep(wait);
                }
            }
            match source {
                Source::Other => {}
                Source::Samples { id, config } => self.samples(&message, &id, &config)?,
                Source::Attitude { id } => {
                    if let Some(l) = self.sources.get(&id).and_then(|t| self.live.get_mut(t)) {
                        compare(l, &message.data);
                    }
                }
                Source::Imu => self.imu(topic, &message.data)?,
                Source::Mag => {
                    let imu_topic = self.mag_of[topic].clone();
                    self.mag(&imu_topic, &message.data)?;
                }
            }
        }
        Ok(())
    }

    /// An orientd batch: (re)creates its stream on a new channel, sends it.
    fn samples(
        &mut self,
        message: &mcap::Message<'_>,
        id: &str,
        config: &str,
    ) -> Result<(), ReplayError> {
        self.kinds.0 = true;
        let target = target_of(self.args, &mut self.sources, id, id)?;
        let l = self
            .live
            .entry(target.clone())
            .or_insert_with(|| Live::new(target.clone(), message.channel.topic.clone()));
        if l.channel != Some(message.channel.id) {
            self.daemon.create(&target, config)?;
            l.channel = Some(message.channel.id);
            l.report.creates += 1;
        }
        let n = match <pb::SampleBatch as prost::Message>::decode(&message.data[..]) {
            Ok(b) => b.len(),
            Err(e) => {
                l.skipped(format!("an undecodable batch: {e}"));
                return Ok(());
            }
        };
        let answer = self
            .daemon
            .post(&target, pb::CONTENT_TYPE, message.data.to_vec())?;
        l.answered(answer, n);
        Ok(())
    }

    /// The stream of the Imu topic `topic` (created on first use), and the
    /// daemon to send to it.
    fn ros_stream(&mut self, topic: &str) -> Result<(&Daemon, &mut Live), ReplayError> {
        self.kinds.1 = true;
        let target = target_of(
            self.args,
            &mut self.sources,
            topic,
            &stream_id_for_topic(topic),
        )?;
        let l = self
            .live
            .entry(target.clone())
            .or_insert_with(|| Live::new(target.clone(), topic.to_string()));
        if l.report.creates == 0 {
            self.daemon.create(&target, &self.ros_config)?;
            l.report.creates = 1;
        }
        Ok((&self.daemon, l))
    }

    fn imu(&mut self, topic: &str, data: &[u8]) -> Result<(), ReplayError> {
        let batch = self.args.batch;
        let (daemon, l) = self.ros_stream(topic)?;
        let taken = match cdr::imu(data) {
            Err(e) => Err(format!("an undecodable Imu message: {e}")),
            Ok(imu) => match imu.stamp.t_ns() {
                None => Err(format!(
                    "stamp {:?} is before the epoch: skipped",
                    imu.stamp
                )),
                Some(t) => l
                    .merge
                    .imu(t, imu.angular_velocity, imu.linear_acceleration),
            },
        };
        if let Err(note) = taken {
            l.skipped(note);
        }
        match l.merge.full_batch(batch) {
            Some(samples) => send_ros(daemon, l, samples),
            None => Ok(()),
        }
    }

    /// A MagneticField message, into the stream of `imu_topic`.
    fn mag(&mut self, imu_topic: &str, data: &[u8]) -> Result<(), ReplayError> {
        let (_, l) = self.ros_stream(imu_topic)?;
        let taken = match cdr::magnetic_field(data) {
            Err(e) => Err(format!("an undecodable MagneticField message: {e}")),
            Ok(m) => match m.stamp.t_ns() {
                None => Err(format!("stamp {:?} is before the epoch: skipped", m.stamp)),
                Some(t) => l.merge.mag(t, m.magnetic_field),
            },
        };
        if let Err(note) = taken {
            l.skipped(note);
        }
        Ok(())
    }

    /// Sends what waits, writes the report.
    fn finish(mut self) -> Result<ReplayReport, ReplayError> {
        for l in self.live.values_mut() {
            let rest = l.merge.rest();
            send_ros(&self.daemon, l, rest)?;
            l.report.mag_samples = l.merge.mag_sent;
            l.report.mag_dropped = l.merge.mag_dropped;
        }
        let args = self.args;
        let mut report = self.report;
        report.kind = match self.kinds {
            (true, false) => "orientd",
            (false, true) => "ros2",
            (true, true) => "mixed",
            (false, false) => {
                return Err(ReplayError::File(format!(
                    "{}: no orientd samples or sensor_msgs/msg/Imu messages{}",
                    args.file.display(),
                    if args.topics.is_empty() {
                        String::new()
                    } else {
                        format!(" on {}", args.topics.join(", "))
                    }
                )));
            }
        }
        .into();
        report.passed = self.live.values().all(|l| {
            l.report.rejected_batches == 0 && l.report.max_difference_rad <= args.tolerance_rad
        });
        report.streams = self.live.into_iter().map(|(k, l)| (k, l.report)).collect();
        if let Some(path) = &args.json {
            let text = serde_json::to_string_pretty(&report)
                .map_err(|e| ReplayError::Report(e.to_string()))?;
            std::fs::write(path, text).map_err(|e| {
                ReplayError::Report(format!("cannot write {}: {e}", path.display()))
            })?;
        }
        Ok(report)
    }
}

/// The daemon stream that the recorded `source` (a recorded stream id or a
/// ROS topic) replays into: `--stream`, or `default_id`. `--stream` names one
/// stream, so a second source is refused.
fn target_of(
    args: &ReplayArgs,
    sources: &mut HashMap<String, String>,
    source: &str,
    default_id: &str,
) -> Result<String, ReplayError> {
    let target = sources
        .entry(source.to_string())
        .or_insert_with(|| {
            args.stream
                .clone()
                .unwrap_or_else(|| default_id.to_string())
        })
        .clone();
    if args.stream.is_some() && sources.len() > 1 {
        let mut names: Vec<&String> = sources.keys().collect();
        names.sort();
        return Err(ReplayError::Args(format!(
            "--stream names one stream but the file has several sources ({names:?}): choose one with --topic"
        )));
    }
    Ok(target)
}

/// POSTs ROS samples (JSON) to the stream of `l`.
fn send_ros(daemon: &Daemon, l: &mut Live, samples: Vec<SampleJson>) -> Result<(), ReplayError> {
    if samples.is_empty() {
        return Ok(());
    }
    let n = samples.len();
    let body = serde_json::to_vec(&SamplesRequest { samples })
        .map_err(|e| ReplayError::Daemon(e.to_string()))?;
    let answer = daemon.post(&l.report.stream, "application/json", body)?;
    l.answered(answer, n);
    Ok(())
}

/// Compares a recorded attitude document with the daemon's last answer.
fn compare(l: &mut Live, doc: &[u8]) {
    #[derive(serde::Deserialize)]
    struct Recorded {
        t_ns: Option<u64>,
        quaternion: [f64; 4],
    }
    let Ok(rec) = serde_json::from_slice::<Recorded>(doc) else {
        l.report.skipped += 1;
        l.report.note("an unreadable attitude document".into());
        return;
    };
    match (rec.t_ns, l.report.last_t_ns, l.report.last_attitude) {
        (Some(t), Some(last), Some(q)) if t == last => {
            let a = orient_core::quat::from_xyzw(rec.quaternion);
            let b = orient_core::quat::from_xyzw(q);
            // Equal quaternions differ by nothing (angle_between's own
            // rounding would say ~1e-17).
            let d = if rec.quaternion == q {
                0.0
            } else {
                orient_core::rotation::angle_between(&a, &b)
            };
            l.report.attitudes_checked += 1;
            if d.is_nan() || d > l.report.max_difference_rad {
                l.report.max_difference_rad = if d.is_nan() { f64::INFINITY } else { d };
            }
        }
        _ => l.report.attitudes_unmatched += 1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(file: PathBuf) -> ReplayArgs {
        ReplayArgs {
            file,
            // Nothing listens there: these files fail before any request.
            url: "http://127.0.0.1:9".into(),
            token: None,
            topics: Vec::new(),
            stream: None,
            pace: ReplayPace::Max,
            batch: 100,
            config: None,
            tolerance_rad: 1e-9,
            json: None,
        }
    }

    #[test]
    fn a_file_that_is_not_mcap_or_absent_is_a_file_error() {
        let dir = tempfile::tempdir().unwrap();
        let csv = dir.path().join("x.mcap");
        std::fs::write(&csv, "t_ns,gyr_x,gyr_y,gyr_z\n0,0,0,0\n").unwrap();
        let e = run(&args(csv)).unwrap_err();
        assert!(e.to_string().contains("is not an MCAP file"), "{e}");
        assert_eq!(e.exit_code(), 2);
        let e = run(&args(dir.path().join("absent.mcap"))).unwrap_err();
        assert!(e.to_string().starts_with("cannot read "), "{e}");
        assert_eq!(e.exit_code(), 2);
    }

    #[test]
    fn topic_names_become_stream_ids() {
        assert_eq!(stream_id_for_topic("/imu/data"), "imu.data");
        assert_eq!(stream_id_for_topic("imu"), "imu");
        assert_eq!(stream_id_for_topic("/robot 1/imu:raw"), "robot_1.imu_raw");
        assert_eq!(stream_id_for_topic("/"), "imu");
    }
}
