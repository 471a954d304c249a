//! The log writer: MCAP with zstd chunks, on its own thread behind a bounded queue.
//!
//! Producers hand over whole messages (a frame's pixel buffer is moved, not
//! copied); the writer thread encodes them straight into the open chunk,
//! adds channels as topics first appear, and seals a chunk at least every
//! `flush_interval` of log time so that a crash loses at most that much.
//! Sealed chunks are compressed in parallel (see `mcap_out`). After a
//! failure it refuses writes.

use super::codec;
use super::mcap_out::{ChunkOptions, ChunkedWriter};
use super::meta::{LogMeta, METADATA_NAME};
use super::topics::{channel_metadata, fixed_topic, schema_def, topic_of};
use crate::RecorderError;
use crossbeam_channel::{Receiver, RecvTimeoutError, Sender, TrySendError, bounded};
use pipeline::{Family, Message, TimeNs};
use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// The MCAP header profile of wingers logs.
pub const PROFILE: &str = "wingers";
/// The MCAP header library of wingers logs.
pub const LIBRARY: &str = concat!("wingers-recorder ", env!("CARGO_PKG_VERSION"));

/// One message with the two times the log keeps for it.
#[derive(Debug, Clone, PartialEq)]
pub struct LogEntry {
    /// When the recorder received it (MCAP `log_time`).
    pub receive_ns: TimeNs,
    /// When it was captured or made (MCAP `publish_time`).
    pub capture_ns: TimeNs,
    /// The message.
    pub message: Message,
}

impl LogEntry {
    /// An entry received at the time it was made (ticks, pipeline outputs).
    pub fn at(time_ns: TimeNs, message: Message) -> LogEntry {
        LogEntry { receive_ns: time_ns, capture_ns: time_ns, message }
    }
}

/// How the writer writes.
#[derive(Debug, Clone)]
pub struct WriterOptions {
    /// Target uncompressed chunk size.
    pub chunk_bytes: u64,
    /// zstd level (1 is the fastest positive level).
    pub zstd_level: i32,
    /// zstd level of the chunks that are mostly camera frames. Frames with sensor noise shrink by a
    /// quarter at level 1, almost all of it from the entropy stage, whose decoding is most of what
    /// reading a log of frames costs; a negative level leaves that stage out.
    pub frame_zstd_level: i32,
    /// Threads compressing sealed chunks in parallel.
    pub compression_workers: usize,
    /// Messages the queue holds before `write` blocks and `try_write` drops.
    pub queue_depth: usize,
    /// Longest log time a chunk stays open, which bounds what a crash loses.
    pub flush_interval: TimeNs,
    /// Longest wall time a chunk stays open while no message arrives.
    pub idle_flush: Duration,
    /// fsync the file on finish (benchmarks turn it off to measure the writer, not the disk).
    pub sync_on_finish: bool,
}

impl Default for WriterOptions {
    fn default() -> Self {
        WriterOptions {
            chunk_bytes: 1 << 20,
            zstd_level: 1,
            frame_zstd_level: -1,
            compression_workers: 2,
            queue_depth: 128,
            flush_interval: TimeNs::from_millis(250),
            idle_flush: Duration::from_millis(250),
            sync_on_finish: true,
        }
    }
}

impl WriterOptions {
    /// Checks the settings are usable.
    pub fn validate(&self, path: &str) -> Result<(), RecorderError> {
        let bad = |reason: String| Err(RecorderError::Config { path: path.to_owned(), reason });
        if !(1 << 10..=64 << 20).contains(&self.chunk_bytes) {
            return bad(format!("chunk size {} bytes: give 1 KiB to 64 MiB", self.chunk_bytes));
        }
        if !(1..=64).contains(&self.compression_workers) {
            return bad(format!("{} compression threads: give 1 to 64", self.compression_workers));
        }
        if self.queue_depth == 0 {
            return bad("a queue depth of 0 would drop every message".into());
        }
        for (what, level) in [("zstd level", self.zstd_level), ("zstd level for frames", self.frame_zstd_level)] {
            if !(-7..=22).contains(&level) {
                return bad(format!("{what} {level}: give -7 to 22"));
            }
        }
        Ok(())
    }

    /// The `mcap` crate's options for the same settings: `recover` and the
    /// bare-writer baseline use them (zstd workers as zstd's own threads).
    pub fn mcap_options(&self) -> mcap::WriteOptions {
        mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(LIBRARY)
            .compression(Some(mcap::Compression::Zstd))
            // mcap takes the level as u32 and hands it to zstd as i32.
            .compression_level(self.zstd_level as u32)
            .compression_threads(self.compression_workers as u32)
            .chunk_size(Some(self.chunk_bytes))
    }
}

/// What a finished writer did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct WriteReport {
    /// Messages written, per topic (sorted by topic).
    pub messages_by_topic: BTreeMap<String, u64>,
    /// Payload bytes written, before compression.
    pub payload_bytes: u64,
    /// Camera frame pixel bytes written.
    pub frame_bytes: u64,
    /// Messages `try_write` dropped because the queue was full.
    pub dropped: u64,
    /// Messages left out because they could not be encoded (wrong frame size, NaN, ...).
    pub rejected: u64,
    /// Why, for the first few of them.
    pub rejected_reasons: Vec<String>,
    /// Length of the finished file.
    pub file_bytes: u64,
    /// CPU time the writer thread used (Linux; 0 elsewhere).
    pub writer_cpu_ns: u64,
    /// CPU time the compression and file threads used (Linux; 0 elsewhere).
    pub helper_cpu_ns: u64,
}

impl WriteReport {
    /// All messages written.
    pub fn messages(&self) -> u64 {
        self.messages_by_topic.values().sum()
    }
}

struct Shared {
    failure: Mutex<Option<String>>,
    failed: AtomicBool,
    dropped: AtomicU64,
}

/// An open log being written. Call [`LogWriter::finish`] to close it; a
/// writer dropped without it still closes the file properly.
pub struct LogWriter {
    path: String,
    tx: Option<Sender<LogEntry>>,
    thread: Option<JoinHandle<Result<WriteReport, RecorderError>>>,
    shared: Arc<Shared>,
}

impl LogWriter {
    /// Creates (or truncates) `path`, and its folder if need be, and starts the writer thread. The
    /// metadata record and the channels of every fixed topic are written at once.
    pub fn create(path: impl AsRef<Path>, meta: &LogMeta, options: WriterOptions) -> Result<LogWriter, RecorderError> {
        let path_buf: PathBuf = path.as_ref().to_owned();
        let name = path_buf.display().to_string();
        options.validate(&name)?;
        if let Some(parent) = path_buf.parent().filter(|p| !p.as_os_str().is_empty() && !p.exists()) {
            std::fs::create_dir_all(parent).map_err(|e| RecorderError::io(&name, "create the folder of", e))?;
        }
        let file = File::create(&path_buf).map_err(|e| RecorderError::io(&name, "create", e))?;
        let chunk_options = ChunkOptions {
            chunk_bytes: options.chunk_bytes,
            zstd_level: options.zstd_level,
            frame_zstd_level: options.frame_zstd_level,
            workers: options.compression_workers,
            profile: PROFILE.into(),
            library: LIBRARY.into(),
        };
        let mut mcap = ChunkedWriter::create(file, &name, chunk_options)?;
        mcap.write_metadata(METADATA_NAME, &meta.to_map())?;
        let mut state = WriterState {
            path: name.clone(),
            mcap,
            channels: BTreeMap::new(),
            sequences: BTreeMap::new(),
            report: WriteReport::default(),
            chunk_open_since: None,
            flush_interval: options.flush_interval,
            sync_on_finish: options.sync_on_finish,
        };
        // Fixed topics up front, so every log lists them even before their first message.
        for family in Family::ALL {
            if !matches!(family, Family::CameraFrame | Family::Detections) {
                state.channel_for(family, None)?;
            }
        }

        let shared =
            Arc::new(Shared { failure: Mutex::new(None), failed: AtomicBool::new(false), dropped: AtomicU64::new(0) });
        let (tx, rx) = bounded(options.queue_depth.max(1));
        let thread_shared = Arc::clone(&shared);
        let idle = options.idle_flush;
        let thread = std::thread::Builder::new()
            .name("log-writer".into())
            .spawn(move || state.run(rx, idle, &thread_shared))
            .map_err(|e| RecorderError::io(&name, "start the writer thread for", e))?;
        Ok(LogWriter { path: name, tx: Some(tx), thread: Some(thread), shared })
    }

    /// The file being written.
    pub fn path(&self) -> &str {
        &self.path
    }

    fn refuse_if_failed(&self) -> Result<(), RecorderError> {
        if self.shared.failed.load(Ordering::Acquire) {
            let reason = self.shared.failure.lock().map(|f| f.clone().unwrap_or_default()).unwrap_or_default();
            return Err(RecorderError::WriterFailed { path: self.path.clone(), reason });
        }
        Ok(())
    }

    /// Queues a message, waiting while the queue is full (lockstep runs, tools).
    pub fn write(&self, entry: LogEntry) -> Result<(), RecorderError> {
        self.refuse_if_failed()?;
        let tx = self.tx.as_ref().ok_or_else(|| self.gone())?;
        tx.send(entry).map_err(|_| self.gone())
    }

    /// Queues a message if there is room; otherwise drops it, counts the drop
    /// and returns `Ok(false)`. The live loop uses this so it never waits on disk.
    pub fn try_write(&self, entry: LogEntry) -> Result<bool, RecorderError> {
        self.refuse_if_failed()?;
        let tx = self.tx.as_ref().ok_or_else(|| self.gone())?;
        match tx.try_send(entry) {
            Ok(()) => Ok(true),
            Err(TrySendError::Full(_)) => {
                self.shared.dropped.fetch_add(1, Ordering::Relaxed);
                Ok(false)
            }
            Err(TrySendError::Disconnected(_)) => Err(self.gone()),
        }
    }

    /// Messages dropped so far by `try_write`.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    fn gone(&self) -> RecorderError {
        let reason = self
            .shared
            .failure
            .lock()
            .ok()
            .and_then(|f| f.clone())
            .unwrap_or_else(|| "the writer thread stopped".into());
        RecorderError::WriterFailed { path: self.path.clone(), reason }
    }

    /// Writes everything queued, the summary and the footer, and closes the file.
    pub fn finish(mut self) -> Result<WriteReport, RecorderError> {
        self.close()
    }

    fn close(&mut self) -> Result<WriteReport, RecorderError> {
        drop(self.tx.take());
        let thread = self.thread.take().ok_or_else(|| self.gone())?;
        let mut report = thread.join().map_err(|_| RecorderError::WriterFailed {
            path: self.path.clone(),
            reason: "the writer thread panicked".into(),
        })??;
        report.dropped = self.dropped();
        Ok(report)
    }
}

impl Drop for LogWriter {
    fn drop(&mut self) {
        if self.thread.is_some() {
            // Closing here keeps what was recorded; the error has no one to go to.
            let _ = self.close();
        }
    }
}

struct WriterState {
    path: String,
    mcap: ChunkedWriter<File>,
    channels: BTreeMap<(Family, Option<u8>), (u16, String)>,
    sequences: BTreeMap<u16, u32>,
    report: WriteReport,
    chunk_open_since: Option<TimeNs>,
    flush_interval: TimeNs,
    sync_on_finish: bool,
}

impl WriterState {
    fn channel_for(&mut self, family: Family, camera_id: Option<u8>) -> Result<(u16, String), RecorderError> {
        if let Some(found) = self.channels.get(&(family, camera_id)) {
            return Ok(found.clone());
        }
        let def = schema_def(family);
        let schema_id = self.mcap.add_schema(family.schema_name(), def.schema_encoding, &def.schema_data)?;
        let topic = match (family, camera_id) {
            (Family::CameraFrame, Some(id)) => format!("/camera/{id}/image"),
            (Family::Detections, Some(id)) => format!("/camera/{id}/detections"),
            _ => fixed_topic(family).to_owned(),
        };
        let channel_id =
            self.mcap.add_channel(schema_id, &topic, def.message_encoding, &channel_metadata(family, camera_id))?;
        if family == Family::CameraFrame {
            self.mcap.carries_frames(channel_id);
        }
        self.channels.insert((family, camera_id), (channel_id, topic.clone()));
        Ok((channel_id, topic))
    }

    fn write(&mut self, entry: LogEntry) -> Result<(), RecorderError> {
        let family = entry.message.family();
        let (channel_id, topic) = self.channel_for(family, entry.message.camera_id())?;
        debug_assert_eq!(topic, topic_of(&entry.message));
        let sequence = match &entry.message {
            Message::CameraFrame(f) => f.frame_seq,
            _ => {
                let next = self.sequences.entry(channel_id).or_insert(0);
                *next = next.wrapping_add(1);
                *next
            }
        };
        let frame_bytes = match &entry.message {
            Message::CameraFrame(f) => f.data.len() as u64,
            _ => 0,
        };
        let log_time = entry.receive_ns.as_mcap_ns();
        let publish_time = entry.capture_ns.as_mcap_ns();
        let message = entry.message;
        let written =
            self.mcap.write_message(channel_id, sequence, log_time, publish_time, |buf| codec::encode(message, buf))?;
        let payload_len = match written {
            Ok(len) => len,
            Err(reason) => {
                // One bad message (a short frame from a driver, a NaN) is left out and
                // reported; the rest of the run is still recorded.
                self.report.rejected += 1;
                if self.report.rejected_reasons.len() < 16 {
                    self.report.rejected_reasons.push(format!("{topic} at {log_time} ns: {reason}"));
                }
                return Ok(());
            }
        };
        self.report.payload_bytes += payload_len;
        self.report.frame_bytes += frame_bytes;
        *self.report.messages_by_topic.entry(topic).or_insert(0) += 1;

        if !self.mcap.has_open_chunk() {
            // Sealed because it was full: the next chunk's clock starts with its first message.
            self.chunk_open_since = None;
            return Ok(());
        }
        let since = *self.chunk_open_since.get_or_insert(entry.receive_ns);
        if entry.receive_ns - since >= self.flush_interval {
            self.flush()?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), RecorderError> {
        self.chunk_open_since = None;
        self.mcap.seal()
    }

    fn run(mut self, rx: Receiver<LogEntry>, idle: Duration, shared: &Shared) -> Result<WriteReport, RecorderError> {
        let cpu_start = thread_cpu_ns();
        let mut first_error: Option<RecorderError> = None;
        loop {
            let entry = match rx.recv_timeout(idle) {
                Ok(entry) => entry,
                Err(RecvTimeoutError::Timeout) => {
                    if first_error.is_none()
                        && self.chunk_open_since.is_some()
                        && let Err(e) = self.flush()
                    {
                        fail(shared, &e);
                        first_error = Some(e);
                    }
                    continue;
                }
                Err(RecvTimeoutError::Disconnected) => break,
            };
            if first_error.is_some() {
                // Keep draining so producers never block on a dead writer.
                continue;
            }
            if let Err(e) = self.write(entry) {
                fail(shared, &e);
                first_error = Some(e);
            }
        }
        if let Some(e) = first_error {
            return Err(e);
        }
        let mut report = std::mem::take(&mut self.report);
        let (file, file_bytes, helper_cpu_ns) = self.mcap.finish()?;
        report.helper_cpu_ns = helper_cpu_ns;
        if self.sync_on_finish {
            file.sync_data().map_err(|e| RecorderError::io(&self.path, "sync", e))?;
        }
        report.file_bytes = file_bytes;
        report.writer_cpu_ns = thread_cpu_ns().saturating_sub(cpu_start);
        Ok(report)
    }
}

fn fail(shared: &Shared, e: &RecorderError) {
    if let Ok(mut f) = shared.failure.lock() {
        f.get_or_insert_with(|| e.to_string());
    }
    shared.failed.store(true, Ordering::Release);
}

/// CPU time of the calling thread, from `/proc/thread-self/schedstat` (Linux).
pub fn thread_cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .unwrap_or(0)
}
