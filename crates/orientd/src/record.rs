//! Recording (`--record DIR`): a [`Sink`] that hands every accepted batch to
//! a writer thread, which writes MCAP files (zstd-compressed chunks) into DIR,
//! rotated at a size limit and named by their start time.
//!
//! Design: the ingesting thread only copies the batch into a bounded queue
//! (bounded both in messages and in bytes) and returns; when the queue is
//! full the batch is dropped and counted (`orientd_record_dropped`), so a slow
//! disk never slows ingest nor grows memory. The writer ends the current chunk
//! at least every [`FLUSH_EVERY`], so a crash loses at most that much; a
//! rotated file is finished (summary and footer) before the next one begins.
//!
//! Topics per stream: `/orientd/{id}/samples` (each accepted batch as an
//! `orientd.v1.SampleBatch`, protobuf), and the two live topics of
//! [`crate::live`] at most once per `attitude_period` per stream (the newest
//! attitude is always written before a file closes). The samples channel's
//! metadata holds the stream's configuration (`orientd.config`, the JSON of the
//! description's `config`, as it was when the batch was accepted) and its
//! incarnation (`orientd.epoch`: a new number on every create and replace, so a
//! replaced stream gets a new channel), which is what `orient-load replay`
//! recreates. Both travel with every batch: no separate notice can be lost
//! when the writer is behind, and the writer never reads the engine.

use crate::live;
use mcap::records::MessageHeader;
use orient_engine::{AttitudeView, Batch, Sample, Sink, StreamConfig, Update};
use orient_wire::json::SampleJson;
use orient_wire::pb;
use parking_lot::Mutex;
use prometheus_client::metrics::counter::Counter;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TryRecvError, TrySendError};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// The writer ends its current chunk (making it readable after a crash) at
/// least this often.
pub const FLUSH_EVERY: Duration = Duration::from_secs(1);

/// How long the writer naps once it has drained its queue, before it waits
/// for the next job (see [`Writer::run`]): the attitude topics and the chunk
/// ends may come this much later than their period.
const NAP: Duration = Duration::from_millis(4);

/// Most jobs waiting for the writer.
const QUEUE_JOBS: usize = 8192;

/// Most sample bytes waiting for the writer (beyond it batches are dropped).
const QUEUE_BYTES: usize = 64 << 20;

/// zstd level of the chunks: -2, one of zstd's fast (negative) levels. The
/// writer shares the machine with ingest: at the default level (3) zstd
/// took 28 % of the daemon's CPU at full HTTP ingest, at level 1 it was
/// still three quarters of the writer's; -2 costs a sixth less than 1 for
/// files a sixth larger (BENCHMARKS.md §12).
const ZSTD_LEVEL: i32 = -2;

/// [`ZSTD_LEVEL`] as the `mcap` crate takes it. Its `compression_level` is a
/// `u32` that it hands to zstd `as i32` (mcap 0.26, `Cargo.lock` pins it), so
/// the two's-complement image of a negative level reaches zstd unchanged;
/// `zstd_level_reaches_the_chunks` checks that it does.
const MCAP_ZSTD_LEVEL: u32 = ZSTD_LEVEL as u32;

/// Uncompressed size at which a chunk is closed (at most an eighth of the
/// file limit, so files end close to it).
const CHUNK_BYTES: u64 = 1 << 20;

/// The validated `--record` settings.
#[derive(Debug, Clone)]
pub struct RecordConfig {
    /// Where the files go (created if absent).
    pub dir: PathBuf,
    /// A file is closed once it reaches this size, bytes.
    pub max_file_bytes: u64,
    /// Each stream's attitude topics are written at most once per period.
    pub attitude_period: Duration,
}

/// The recorder's counters (registered on `/metrics`).
#[derive(Debug, Clone, Default)]
pub struct RecordStats {
    /// Messages written.
    pub messages: Counter,
    /// Batches (or stream events) dropped because the writer was behind.
    pub dropped: Counter,
    /// Bytes written to files.
    pub bytes: Counter,
    /// Files begun.
    pub files: Counter,
    /// Write failures (each loses the job at hand; the file is reopened).
    pub errors: Counter,
}

/// An accepted batch on its way to the writer.
enum Payload {
    /// Its protobuf `SampleBatch` as received ([`Batch::encoded`]), written
    /// as it is: no copy of the samples, no second encoding.
    Encoded(Vec<u8>),
    /// The samples, which the writer encodes.
    Samples(Vec<Sample>),
}

impl Payload {
    fn of(batch: &Batch<'_>) -> Self {
        match batch.encoded {
            Some(bytes) => Self::Encoded(bytes.to_vec()),
            None => Self::Samples(batch.samples.to_vec()),
        }
    }

    /// What it holds, for the queue's byte bound.
    fn bytes(batch: &Batch<'_>) -> usize {
        match batch.encoded {
            Some(bytes) => bytes.len(),
            None => std::mem::size_of_val(batch.samples),
        }
    }
}

/// What the ingest side hands to the writer.
enum Job {
    /// An accepted batch and the attitude right after it.
    Batch {
        id: Arc<str>,
        /// The stream's incarnation and configuration when it was accepted.
        epoch: u64,
        config: StreamConfig,
        payload: Payload,
        attitude: AttitudeView,
        bytes: usize,
    },
    /// The stream was deleted (its pending attitude is written now; a lost
    /// notice only delays that to the next attitude period).
    Removed(Arc<str>),
    /// Close the file and stop.
    Stop,
}

/// The recording sink. Build with [`Recorder::new`], register as an engine
/// sink, then [`Recorder::start`].
pub struct Recorder {
    config: RecordConfig,
    tx: SyncSender<Job>,
    rx: Mutex<Option<Receiver<Job>>>,
    queued_bytes: Arc<AtomicUsize>,
    stats: RecordStats,
    thread: Mutex<Option<std::thread::JoinHandle<()>>>,
}

impl Recorder {
    /// A recorder that queues from now on and writes once started. Creates
    /// the directory, so a bad path fails at start-up.
    pub fn new(config: RecordConfig, stats: RecordStats) -> anyhow::Result<Arc<Self>> {
        std::fs::create_dir_all(&config.dir).map_err(|e| {
            anyhow::anyhow!(
                "cannot create the recording directory {}: {e}",
                config.dir.display()
            )
        })?;
        let (tx, rx) = std::sync::mpsc::sync_channel(QUEUE_JOBS);
        Ok(Arc::new(Self {
            config,
            tx,
            rx: Mutex::new(Some(rx)),
            queued_bytes: Arc::new(AtomicUsize::new(0)),
            stats,
            thread: Mutex::new(None),
        }))
    }

    /// Starts the writer thread (once).
    pub fn start(&self) -> anyhow::Result<()> {
        let Some(rx) = self.rx.lock().take() else {
            return Ok(());
        };
        let mut writer = Writer {
            config: self.config.clone(),
            stats: self.stats.clone(),
            queued_bytes: self.queued_bytes.clone(),
            file: None,
            streams: HashMap::new(),
            paused_until: None,
            scratch: Vec::new(),
        };
        let handle = std::thread::Builder::new()
            .name("orientd-record".into())
            .spawn(move || writer.run(&rx))?;
        *self.thread.lock() = Some(handle);
        Ok(())
    }

    /// Writes what is queued, closes the file and stops the writer.
    pub fn shutdown(&self) {
        // A blocking send: shutdown may wait for the writer, ingest never does.
        let _ = self.tx.send(Job::Stop);
        if let Some(h) = self.thread.lock().take() {
            let _ = h.join();
        }
    }

    fn offer(&self, job: Job) {
        match self.tx.try_send(job) {
            Ok(()) => {}
            Err(TrySendError::Full(job) | TrySendError::Disconnected(job)) => {
                if let Job::Batch { bytes, .. } = job {
                    self.queued_bytes.fetch_sub(bytes, Ordering::Relaxed);
                }
                self.stats.dropped.inc();
            }
        }
    }
}

impl Sink for Recorder {
    // A replace needs no notice of its own: the stream's next batch carries
    // its new epoch, which opens new channels.
    fn on_update(&self, _u: &Update<'_>) {}

    fn on_samples(&self, u: &Update<'_>, batch: &Batch<'_>) {
        let bytes = Payload::bytes(batch) + 256;
        if self.queued_bytes.fetch_add(bytes, Ordering::Relaxed) + bytes > QUEUE_BYTES {
            self.queued_bytes.fetch_sub(bytes, Ordering::Relaxed);
            self.stats.dropped.inc();
            return;
        }
        self.offer(Job::Batch {
            id: Arc::from(u.id),
            epoch: u.epoch,
            config: u.config,
            payload: Payload::of(batch),
            attitude: u.view,
            bytes,
        });
    }

    fn on_removed(&self, id: &str, _shm_key: u64) {
        self.offer(Job::Removed(Arc::from(id)));
    }
}

/// A `Write + Seek` that knows its position (the file's size so far).
struct Counted {
    inner: BufWriter<File>,
    /// Bytes handed to the file so far (shared with [`OpenFile::size`]).
    size: Arc<AtomicU64>,
    stats: RecordStats,
}

impl Write for Counted {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.size.fetch_add(n as u64, Ordering::Relaxed);
        self.stats.bytes.inc_by(n as u64);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

impl Seek for Counted {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        // The MCAP writer (seeking enabled) only seeks to learn its position,
        // so the count of written bytes stays the file's size.
        self.inner.seek(pos)
    }
}

/// The channels of one stream (one incarnation of its id) in the open file.
struct Channels {
    /// The incarnation they record ([`Update::epoch`]).
    epoch: u64,
    samples: u16,
    transform: u16,
    attitude: u16,
    /// When the attitude topics were last written (writer's clock).
    last_attitude: Option<Instant>,
    /// The newest attitude not yet written.
    pending: Option<AttitudeView>,
}

/// One open MCAP file.
struct OpenFile {
    path: PathBuf,
    size: Arc<AtomicU64>,
    mcap: mcap::Writer<Counted>,
    schemas: Schemas,
    sequence: u32,
    dirty: bool,
}

#[derive(Clone, Copy)]
struct Schemas {
    samples: u16,
    transform: u16,
    attitude: u16,
}

/// The writer thread's state.
struct Writer {
    config: RecordConfig,
    stats: RecordStats,
    queued_bytes: Arc<AtomicUsize>,
    file: Option<OpenFile>,
    /// Channels of the open file, by stream.
    streams: HashMap<Arc<str>, Channels>,
    /// After a failure, batches are dropped (and counted) until then, so a
    /// full disk costs one attempt and one log line a second.
    paused_until: Option<Instant>,
    /// The encoding of the batch being written (its allocation reused).
    scratch: Vec<u8>,
}

impl Writer {
    fn run(&mut self, rx: &Receiver<Job>) {
        let mut last_flush = Instant::now();
        let mut last_tick = Instant::now();
        loop {
            let job = match rx.try_recv() {
                Ok(job) => Ok(job),
                Err(TryRecvError::Disconnected) => break,
                Err(TryRecvError::Empty) => {
                    // Drained: the periodic work, then a nap before waiting.
                    // Under load the next jobs are queued by the time it
                    // ends, so the writer takes them without ever blocking,
                    // and an ingesting thread never has to wake it (a wake is
                    // a syscall on the ingest path). Idle, it blocks.
                    self.tick(&mut last_flush);
                    last_tick = Instant::now();
                    std::thread::sleep(NAP);
                    let wait = FLUSH_EVERY
                        .min(self.config.attitude_period)
                        .saturating_sub(last_flush.elapsed().min(FLUSH_EVERY));
                    rx.recv_timeout(wait.max(Duration::from_millis(1)))
                }
            };
            match job {
                Ok(Job::Batch {
                    id,
                    epoch,
                    config,
                    payload,
                    attitude,
                    bytes,
                }) => {
                    self.queued_bytes.fetch_sub(bytes, Ordering::Relaxed);
                    if self.paused_until.is_some_and(|t| Instant::now() < t) {
                        self.stats.dropped.inc();
                    } else if let Err(e) =
                        self.write_batch(&id, (epoch, &config), &payload, attitude)
                    {
                        self.failed(&e);
                    }
                }
                Ok(Job::Removed(id)) => {
                    if let Err(e) = self.write_pending(&id) {
                        self.failed(&e);
                    }
                    self.streams.remove(&id);
                }
                Ok(Job::Stop) | Err(RecvTimeoutError::Disconnected) => break,
                Err(RecvTimeoutError::Timeout) => {}
            }
            // A writer that is behind (its queue never empty) still does its
            // periodic work.
            if last_tick.elapsed() >= NAP {
                self.tick(&mut last_flush);
                last_tick = Instant::now();
            }
        }
        if let Err(e) = self.close() {
            self.failed(&e);
        }
    }

    /// The periodic work: the attitudes whose period has passed, and the
    /// chunk's end once [`FLUSH_EVERY`] has passed since the last.
    fn tick(&mut self, last_flush: &mut Instant) {
        if let Err(e) = self.write_due() {
            self.failed(&e);
        }
        if last_flush.elapsed() >= FLUSH_EVERY {
            *last_flush = Instant::now();
            if let Some(f) = self.file.as_mut().filter(|f| f.dirty) {
                f.dirty = false;
                if let Err(e) = f.mcap.flush() {
                    self.failed(&e.into());
                }
            }
        }
    }

    fn failed(&mut self, e: &anyhow::Error) {
        self.stats.errors.inc();
        tracing::error!(
            error = %e,
            "recording: write failed; dropping batches for a second, then a new file"
        );
        self.paused_until = Some(Instant::now() + Duration::from_secs(1));
        // Whatever state the file is in, stop writing to it (dropping the
        // writer tries to finish it).
        self.file = None;
        self.streams.clear();
    }

    /// The open file, opening a new one if needed.
    fn file(&mut self) -> anyhow::Result<&mut OpenFile> {
        if self.file.is_none() {
            self.streams.clear();
            let chunk = CHUNK_BYTES.min(self.config.max_file_bytes / 8).max(4096);
            self.file = Some(open_file(&self.config.dir, chunk, &self.stats)?);
            self.stats.files.inc();
        }
        Ok(self.file.as_mut().expect("opened above"))
    }

    /// The stream's channels for incarnation `epoch`: a batch of a newer
    /// (or any other) incarnation than the open channels' first writes their
    /// pending attitude and then opens new ones.
    fn channels(
        &mut self,
        id: &Arc<str>,
        (epoch, config): (u64, &StreamConfig),
    ) -> anyhow::Result<&mut Channels> {
        if self.streams.get(id).is_some_and(|c| c.epoch != epoch) {
            self.write_pending(id)?;
            self.streams.remove(id);
        }
        if !self.streams.contains_key(id) {
            let mut meta = BTreeMap::new();
            meta.insert("orientd.stream".to_string(), id.to_string());
            meta.insert("orientd.epoch".to_string(), epoch.to_string());
            meta.insert(
                "orientd.config".to_string(),
                serde_json::to_string(&crate::convert::config(config))?,
            );
            let f = self.file()?;
            let s = f.schemas;
            let none = BTreeMap::new();
            let ch = Channels {
                epoch,
                samples: f.mcap.add_channel(
                    s.samples,
                    &live::samples_topic(id),
                    "protobuf",
                    &meta,
                )?,
                transform: f.mcap.add_channel(
                    s.transform,
                    &live::transform_topic(id),
                    "protobuf",
                    &none,
                )?,
                attitude: f.mcap.add_channel(
                    s.attitude,
                    &live::attitude_topic(id),
                    "json",
                    &none,
                )?,
                last_attitude: None,
                pending: None,
            };
            self.streams.insert(id.clone(), ch);
        }
        Ok(self.streams.get_mut(id).expect("inserted above"))
    }

    fn write_batch(
        &mut self,
        id: &Arc<str>,
        incarnation: (u64, &StreamConfig),
        payload: &Payload,
        attitude: AttitudeView,
    ) -> anyhow::Result<()> {
        let channel = self.channels(id, incarnation)?.samples;
        let data = match payload {
            Payload::Encoded(bytes) => bytes,
            Payload::Samples(samples) => {
                self.scratch.clear();
                prost::Message::encode(&batch_pb(samples), &mut self.scratch)
                    .expect("a Vec grows to any message");
                &self.scratch
            }
        };
        let f = self.file.as_mut().expect("channels() opened it");
        write_message(f, channel, data, &self.stats)?;
        let ch = self.streams.get_mut(id).expect("channels() added it");
        ch.pending = Some(attitude);
        let due = ch
            .last_attitude
            .is_none_or(|t| t.elapsed() >= self.config.attitude_period);
        if due {
            self.write_pending(id)?;
        }
        self.rotate_if_full()
    }

    /// Writes the stream's newest unwritten attitude, if any.
    fn write_pending(&mut self, id: &str) -> anyhow::Result<()> {
        let Some(ch) = self.streams.get_mut(id) else {
            return Ok(());
        };
        let Some(a) = ch.pending.take() else {
            return Ok(());
        };
        ch.last_attitude = Some(Instant::now());
        let (transform, attitude) = (ch.transform, ch.attitude);
        let Some(f) = self.file.as_mut() else {
            return Ok(());
        };
        write_message(f, transform, &live::transform_message(id, &a), &self.stats)?;
        write_message(f, attitude, &live::attitude_message(&a), &self.stats)
    }

    /// Writes the pending attitudes whose period has passed.
    fn write_due(&mut self) -> anyhow::Result<()> {
        let period = self.config.attitude_period;
        let due: Vec<Arc<str>> = self
            .streams
            .iter()
            .filter(|(_, c)| {
                c.pending.is_some() && c.last_attitude.is_none_or(|t| t.elapsed() >= period)
            })
            .map(|(id, _)| id.clone())
            .collect();
        for id in due {
            self.write_pending(&id)?;
        }
        Ok(())
    }

    fn rotate_if_full(&mut self) -> anyhow::Result<()> {
        let full = self
            .file
            .as_ref()
            .is_some_and(|f| f.mcap_size() >= self.config.max_file_bytes);
        if full {
            self.close()?;
        }
        Ok(())
    }

    /// Writes every pending attitude and finishes the file.
    fn close(&mut self) -> anyhow::Result<()> {
        let ids: Vec<Arc<str>> = self.streams.keys().cloned().collect();
        for id in ids {
            self.write_pending(&id)?;
        }
        self.streams.clear();
        if let Some(mut f) = self.file.take() {
            f.mcap.finish()?;
            let mut inner = f.mcap.into_inner();
            inner.flush()?;
            inner.inner.get_ref().sync_all()?;
            tracing::info!(path = %f.path.display(), "recording: file closed");
        }
        Ok(())
    }
}

impl OpenFile {
    /// Bytes in the file so far (the chunk being built, at most
    /// [`CHUNK_BYTES`] before compression, is not counted yet).
    fn mcap_size(&self) -> u64 {
        self.size.load(Ordering::Relaxed)
    }
}

fn write_message(
    f: &mut OpenFile,
    channel_id: u16,
    data: &[u8],
    stats: &RecordStats,
) -> anyhow::Result<()> {
    let now = now_ns();
    f.mcap.write_to_known_channel(
        &MessageHeader {
            channel_id,
            sequence: f.sequence,
            log_time: now,
            publish_time: now,
        },
        data,
    )?;
    f.sequence = f.sequence.wrapping_add(1);
    f.dirty = true;
    stats.messages.inc();
    Ok(())
}

/// An accepted batch as the protobuf message (packed columns, with the
/// acc/mag columns of the samples that carry them).
fn batch_pb(samples: &[Sample]) -> pb::SampleBatch {
    let json: Vec<SampleJson> = samples.iter().map(crate::convert::sample_json).collect();
    orient_wire::samples::json_to_pb(&json)
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// Opens a new file named by the current UTC time (with a counter if that
/// name is taken) and writes its header and schemas.
fn open_file(dir: &Path, chunk_bytes: u64, stats: &RecordStats) -> anyhow::Result<OpenFile> {
    let stamp = utc_stamp(now_ns());
    let (path, file) = (0..1000)
        .find_map(|n| {
            let name = if n == 0 {
                format!("orientd-{stamp}.mcap")
            } else {
                format!("orientd-{stamp}-{n}.mcap")
            };
            let path = dir.join(name);
            match File::options().write(true).create_new(true).open(&path) {
                Ok(f) => Some(Ok((path, f))),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => None,
                Err(e) => Some(Err(e)),
            }
        })
        .unwrap_or_else(|| Err(std::io::Error::other("no free file name")))
        .map_err(|e| anyhow::anyhow!("cannot create a recording file in {}: {e}", dir.display()))?;
    let size = Arc::new(AtomicU64::new(0));
    let counted = Counted {
        inner: BufWriter::with_capacity(256 << 10, file),
        size: size.clone(),
        stats: stats.clone(),
    };
    let mut mcap = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_level(MCAP_ZSTD_LEVEL)
        // In the writer thread itself: the crate's default, one zstd worker
        // thread per physical core, competes with ingest on every core and
        // costs more CPU in all (BENCHMARKS.md §12).
        .compression_threads(0)
        .chunk_size(Some(chunk_bytes))
        .profile("")
        .library(concat!("orientd ", env!("CARGO_PKG_VERSION")))
        .create(counted)?;
    let t = live::transform_schema();
    let a = live::attitude_schema();
    let schemas = Schemas {
        samples: mcap.add_schema(
            "orientd.v1.SampleBatch",
            "protobuf",
            pb::FILE_DESCRIPTOR_SET,
        )?,
        transform: mcap.add_schema(&t.name, &t.encoding, &t.data)?,
        attitude: mcap.add_schema(&a.name, &a.encoding, &a.data)?,
    };
    tracing::info!(path = %path.display(), "recording: file opened");
    Ok(OpenFile {
        path,
        size,
        mcap,
        schemas,
        sequence: 0,
        dirty: false,
    })
}

/// `YYYYMMDDTHHMMSS.mmmZ` of a Unix time in ns.
fn utc_stamp(ns: u64) -> String {
    let secs = ns / 1_000_000_000;
    let ms = (ns / 1_000_000) % 1000;
    let (days, rem) = (secs / 86_400, secs % 86_400);
    let (h, m, s) = (rem / 3600, rem % 3600 / 60, rem % 60);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let mo = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(mo <= 2);
    format!("{y:04}{mo:02}{d:02}T{h:02}{m:02}{s:02}.{ms:03}Z")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_are_utc_calendar_times() {
        assert_eq!(utc_stamp(0), "19700101T000000.000Z");
        // 2026-12-15T20:21:09.123Z
        assert_eq!(utc_stamp(1_797_366_069_123_000_000), "20261215T202109.123Z");
        // A leap day: 2024-02-29T00:00:00Z.
        assert_eq!(utc_stamp(1_709_164_800_000_000_000), "20240229T000000.000Z");
    }
    /// A recorder writing into a fresh directory (small files are fine).
    fn recorder(dir: &Path) -> Arc<Recorder> {
        let r = Recorder::new(
            RecordConfig {
                dir: dir.to_path_buf(),
                max_file_bytes: 256 << 20,
                attitude_period: Duration::from_millis(20),
            },
            RecordStats::default(),
        )
        .expect("recorder");
        r.start().expect("start");
        r
    }

    fn update(epoch: u64, config: StreamConfig, t_ns: u64) -> Update<'static> {
        Update {
            id: "s",
            shm_key: 7,
            change: epoch * 100 + t_ns,
            epoch,
            config,
            view: AttitudeView {
                t_ns: Some(t_ns),
                attitude: orient_core::quat::quat(0.0, 0.0, 0.0, 1.0),
                body_rate: orient_core::Vec3::zeros(),
                body_angular_acceleration: orient_core::Vec3::zeros(),
                samples: 1,
                body: config.body,
                estimate: None,
            },
        }
    }

    fn sample(t_ns: u64) -> Sample {
        Sample {
            t_ns,
            gyro: [0.1, 0.0, 0.0],
            acc: None,
            mag: None,
        }
    }

    /// The bytes of the one file in `dir`.
    fn the_file(dir: &Path) -> Vec<u8> {
        let files: Vec<PathBuf> = std::fs::read_dir(dir)
            .expect("dir")
            .map(|e| e.expect("entry").path())
            .collect();
        assert_eq!(files.len(), 1, "{files:?}");
        std::fs::read(&files[0]).expect("read")
    }

    /// The data of every message on a samples topic of the one file in `dir`.
    fn samples_messages(dir: &Path) -> Vec<Vec<u8>> {
        let bytes = the_file(dir);
        mcap::MessageStream::new(&bytes)
            .expect("mcap")
            .map(|m| m.expect("message"))
            .filter(|m| m.channel.topic.ends_with("/samples"))
            .map(|m| m.data.to_vec())
            .collect()
    }

    #[test]
    fn a_batch_received_encoded_is_written_as_received_and_others_are_encoded() {
        let dir = tempfile::tempdir().expect("tempdir");
        let r = recorder(dir.path());
        let received = pb::SampleBatch {
            t_ns: vec![5, 6],
            gyro: vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6],
            ..Default::default()
        };
        let mut wire = prost::Message::encode_to_vec(&received);
        // A field this version does not know (field 15, varint 1) stays in.
        wire.extend([0x78, 0x01]);
        let samples = [5, 6].map(|t| Sample {
            t_ns: t,
            gyro: [0.0; 3],
            acc: None,
            mag: None,
        });
        let config = StreamConfig::default();
        r.on_samples(
            &update(1, config, 6),
            &Batch {
                samples: &samples,
                encoded: Some(&wire),
            },
        );
        r.on_samples(&update(1, config, 7), &Batch::of(&[sample(7)]));
        r.shutdown();
        let got = samples_messages(dir.path());
        assert_eq!(got.len(), 2);
        assert_eq!(
            got[0], wire,
            "the received bytes, not the samples re-encoded"
        );
        let second = <pb::SampleBatch as prost::Message>::decode(&got[1][..]).expect("batch");
        assert_eq!((second.t_ns, second.gyro), (vec![7], vec![0.1, 0.0, 0.0]));
    }

    #[test]
    fn zstd_level_reaches_the_chunks() {
        let dir = tempfile::tempdir().expect("tempdir");
        let r = recorder(dir.path());
        let config = StreamConfig::default();
        // Gyro rates like a slow wobble, sampled at 1 kHz: compressible, and
        // different enough between zstd's levels to tell them apart.
        for b in 0..200u64 {
            let samples: Vec<Sample> = (0..1000u64)
                .map(|i| {
                    let t = (b * 1000 + i) as f64 * 1e-3;
                    Sample {
                        t_ns: (b * 1000 + i) * 1_000_000,
                        gyro: [(t * 0.7).sin(), (t * 1.3).cos() * 0.5, 0.01],
                        acc: None,
                        mag: None,
                    }
                })
                .collect();
            let t = samples[999].t_ns;
            r.on_samples(&update(1, config, t), &Batch::of(&samples));
        }
        r.shutdown();
        let bytes = the_file(dir.path());
        let mut chunks = 0;
        for record in mcap::read::LinearReader::new(&bytes).expect("mcap") {
            let mcap::records::Record::Chunk { header, data } = record.expect("record") else {
                continue;
            };
            assert_eq!(header.compression, "zstd");
            let raw = zstd::decode_all(&data[..]).expect("a zstd frame");
            assert_eq!(raw.len() as u64, header.uncompressed_size);
            if raw.len() < 256 << 10 {
                continue; // the last, small chunk: too little to tell levels apart
            }
            let size = |level: i32| zstd::bulk::compress(&raw, level).expect("compress").len();
            let (ours, level_1) = (size(ZSTD_LEVEL), size(1));
            assert!(
                ours.abs_diff(data.len()) < level_1.abs_diff(data.len()),
                "chunk of {} bytes: {} at level {ZSTD_LEVEL} (expected), {} at level 1",
                data.len(),
                ours,
                level_1
            );
            chunks += 1;
        }
        assert!(chunks >= 2, "{chunks} full chunks");
    }

    /// The samples channels of the one file in `dir`: (epoch, integrator, t_ns of each message).
    fn samples_channels(dir: &Path) -> Vec<(String, String, Vec<u64>)> {
        let bytes = the_file(dir);
        let mut out: Vec<(u16, String, String, Vec<u64>)> = Vec::new();
        for m in mcap::MessageStream::new(&bytes).expect("mcap") {
            let m = m.expect("message");
            if !m.channel.topic.ends_with("/samples") {
                continue;
            }
            let t = <pb::SampleBatch as prost::Message>::decode(&m.data[..])
                .expect("batch")
                .t_ns;
            match out.iter_mut().find(|c| c.0 == m.channel.id) {
                Some(c) => c.3.extend(t),
                None => {
                    let meta = &m.channel.metadata;
                    let config: serde_json::Value =
                        serde_json::from_str(&meta["orientd.config"]).expect("config json");
                    out.push((
                        m.channel.id,
                        meta["orientd.epoch"].clone(),
                        config["integrator"]
                            .as_str()
                            .expect("integrator")
                            .to_string(),
                        t,
                    ));
                }
            }
        }
        out.into_iter().map(|(_, e, i, t)| (e, i, t)).collect()
    }

    #[test]
    fn a_replace_opens_new_channels_from_the_batch_alone() {
        // Only on_samples is called: the replace's own on_update (which a
        // full queue could have dropped) never reaches the recorder, yet the
        // new incarnation's batches get their own channel with their config.
        let dir = tempfile::tempdir().expect("tempdir");
        let r = recorder(dir.path());
        let exp = StreamConfig {
            integrator: orient_core::Integrator::Exp,
            ..StreamConfig::default()
        };
        let coning = StreamConfig {
            integrator: orient_core::Integrator::Coning,
            ..StreamConfig::default()
        };
        for t in [1, 2] {
            r.on_samples(&update(3, exp, t), &Batch::of(&[sample(t)]));
        }
        for t in [1, 2, 3] {
            r.on_samples(&update(9, coning, t), &Batch::of(&[sample(t)]));
        }
        r.shutdown();
        assert_eq!(
            samples_channels(dir.path()),
            vec![
                ("3".into(), "exp".into(), vec![1, 2]),
                ("9".into(), "coning".into(), vec![1, 2, 3]),
            ]
        );
    }
}
