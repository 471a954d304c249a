//! A chunked MCAP writer that compresses chunks in parallel.
//!
//! The `mcap` crate compresses each chunk on the thread that writes it, so
//! one core's zstd speed caps the log. Here the writer thread only appends
//! records to an open chunk; sealed chunks go to a pool of zstd workers,
//! and a sink thread puts the compressed chunks back in order, writes each
//! with its message indexes in one system call, and writes the summary at
//! the end. The bytes are the same whatever the thread timing: chunk order
//! is the sealing order. Records follow the MCAP specification; the
//! library's own reader and Python's `mcap` read them back in the tests.

use crate::RecorderError;
use crossbeam_channel::{Receiver, Sender, bounded};
use std::collections::BTreeMap;
use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use super::records::{MAGIC, op};

/// Little-endian record encoding helpers.
struct Rec<'a>(&'a mut Vec<u8>);

impl Rec<'_> {
    fn u8(&mut self, v: u8) -> &mut Self {
        self.0.push(v);
        self
    }
    fn u16(&mut self, v: u16) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u32(&mut self, v: u32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u64(&mut self, v: u64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn str(&mut self, s: &str) -> &mut Self {
        self.u32(s.len() as u32);
        self.0.extend_from_slice(s.as_bytes());
        self
    }
    fn bytes32(&mut self, b: &[u8]) -> &mut Self {
        self.u32(b.len() as u32);
        self.0.extend_from_slice(b);
        self
    }
    fn string_map(&mut self, map: &BTreeMap<String, String>) -> &mut Self {
        let len: usize = map.iter().map(|(k, v)| 8 + k.len() + v.len()).sum();
        self.u32(len as u32);
        for (k, v) in map {
            self.str(k).str(v);
        }
        self
    }
    /// Opens a record; returns where its length goes.
    fn open(&mut self, opcode: u8) -> usize {
        self.u8(opcode).u64(0);
        self.0.len()
    }
    /// Closes the record opened at `body_at`.
    fn close(&mut self, body_at: usize) {
        let len = (self.0.len() - body_at) as u64;
        self.0[body_at - 8..body_at].copy_from_slice(&len.to_le_bytes());
    }
}

fn record(out: &mut Vec<u8>, opcode: u8, body: impl FnOnce(&mut Rec<'_>)) {
    let mut r = Rec(out);
    let at = r.open(opcode);
    body(&mut r);
    r.close(at);
}

/// An open chunk: its uncompressed records and what indexes it needs.
struct OpenChunk {
    records: Vec<u8>,
    start_ns: u64,
    end_ns: u64,
    messages: u64,
    /// Payload bytes of camera frames among `records`.
    frame_bytes: u64,
    /// Per channel: (log time, offset of the message record in `records`).
    index: BTreeMap<u16, Vec<(u64, u64)>>,
}

struct SealedChunk {
    seq: u64,
    chunk: OpenChunk,
}

struct ChunkIndexEntry {
    start_ns: u64,
    end_ns: u64,
    offset: u64,
    length: u64,
    index_offsets: BTreeMap<u16, u64>,
    index_length: u64,
    compression: &'static str,
    compressed: u64,
    uncompressed: u64,
}

enum SinkItem {
    /// A finished chunk record followed by its message index records.
    Chunk { seq: u64, bytes: Vec<u8>, entry: ChunkIndexEntry, recycled: Vec<u8> },
    /// A record written between chunks (metadata).
    Loose { seq: u64, bytes: Vec<u8>, metadata_name: Option<String> },
    /// The summary section, written after everything before `seq`.
    Finish { seq: u64, summary: Box<SummaryParts> },
}

struct SummaryParts {
    schemas: Vec<u8>,
    channels: Vec<u8>,
    stats: Statistics,
}

#[derive(Default, Clone)]
struct Statistics {
    messages: u64,
    schemas: u16,
    channels: u32,
    metadata: u32,
    chunks: u32,
    start_ns: u64,
    end_ns: u64,
    per_channel: BTreeMap<u16, u64>,
}

/// What the file thread hands back: the output, its length and its own CPU time.
type Finished<W> = (W, u64, u64);

/// How the writer compresses.
#[derive(Debug, Clone)]
pub(crate) struct ChunkOptions {
    pub chunk_bytes: u64,
    pub zstd_level: i32,
    /// The level for chunks that are mostly camera frames.
    pub frame_zstd_level: i32,
    pub workers: usize,
    pub profile: String,
    pub library: String,
}

struct Failure {
    failed: AtomicBool,
    first: Mutex<Option<String>>,
}

impl Failure {
    fn set(&self, reason: String) {
        if let Ok(mut f) = self.first.lock() {
            f.get_or_insert(reason);
        }
        self.failed.store(true, Ordering::Release);
    }
}

/// The writer-thread side of the chunked writer.
pub(crate) struct ChunkedWriter<W: Write + Send + 'static> {
    path: String,
    options: ChunkOptions,
    open: Option<OpenChunk>,
    next_seq: u64,
    schemas: BTreeMap<u16, Vec<u8>>,
    channels: BTreeMap<u16, Vec<u8>>,
    /// Channels whose payloads are camera frames.
    frame_channels: std::collections::BTreeSet<u16>,
    stats: Statistics,
    to_workers: Option<Sender<SealedChunk>>,
    to_sink: Sender<SinkItem>,
    recycle: Receiver<Vec<u8>>,
    permits: Receiver<()>,
    workers: Vec<JoinHandle<u64>>,
    sink: Option<JoinHandle<Result<Finished<W>, String>>>,
    failure: Arc<Failure>,
}

impl<W: Write + Send + 'static> ChunkedWriter<W> {
    /// Starts a file: magic and header go out at once.
    pub(crate) fn create(mut file: W, path: &str, options: ChunkOptions) -> Result<ChunkedWriter<W>, RecorderError> {
        let mut head = MAGIC.to_vec();
        record(&mut head, op::HEADER, |r| {
            r.str(&options.profile).str(&options.library);
        });
        file.write_all(&head).map_err(|e| RecorderError::io(path, "write the header of", e))?;

        let failure = Arc::new(Failure { failed: AtomicBool::new(false), first: Mutex::new(None) });
        let workers_n = options.workers.max(1);
        let (to_workers, worker_rx) = bounded::<SealedChunk>(workers_n * 2);
        let (to_sink, sink_rx) = bounded::<SinkItem>(workers_n * 2 + 4);
        let (recycle_tx, recycle) = bounded::<Vec<u8>>(workers_n * 2 + 4);
        // Items in flight between sealing and the disk; the sink hands each permit back.
        let in_flight = workers_n * 2 + 4;
        let (permit_tx, permits) = bounded::<()>(in_flight);
        for _ in 0..in_flight {
            let _ = permit_tx.send(());
        }
        let mut workers = Vec::new();
        for i in 0..workers_n {
            let rx = worker_rx.clone();
            let tx = to_sink.clone();
            let levels = Levels { other: options.zstd_level, frames: options.frame_zstd_level };
            let failure = Arc::clone(&failure);
            let worker = std::thread::Builder::new()
                .name(format!("log-zstd-{i}"))
                .spawn(move || {
                    let cpu = super::writer::thread_cpu_ns();
                    let _guard = PanicGuard(&failure, "a compression thread");
                    compress_worker(rx, tx, levels, &failure);
                    super::writer::thread_cpu_ns().saturating_sub(cpu)
                })
                .map_err(|e| RecorderError::io(path, "start a compression thread for", e))?;
            workers.push(worker);
        }
        let sink_failure = Arc::clone(&failure);
        let start_offset = head.len() as u64;
        let sink = std::thread::Builder::new()
            .name("log-sink".into())
            .spawn(move || {
                let cpu = super::writer::thread_cpu_ns();
                let _guard = PanicGuard(&sink_failure, "the file thread");
                let (file, len) = sink(file, start_offset, sink_rx, recycle_tx, permit_tx, &sink_failure)?;
                Ok((file, len, super::writer::thread_cpu_ns().saturating_sub(cpu)))
            })
            .map_err(|e| RecorderError::io(path, "start the file thread for", e))?;
        Ok(ChunkedWriter {
            path: path.to_owned(),
            options,
            open: None,
            next_seq: 0,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            frame_channels: Default::default(),
            stats: Statistics::default(),
            to_workers: Some(to_workers),
            to_sink,
            recycle,
            permits,
            workers,
            sink: Some(sink),
            failure,
        })
    }

    fn failed(&self) -> Option<RecorderError> {
        if !self.failure.failed.load(Ordering::Acquire) {
            return None;
        }
        let reason = self.failure.first.lock().ok().and_then(|f| f.clone()).unwrap_or_default();
        Some(RecorderError::WriterFailed { path: self.path.clone(), reason })
    }

    fn chunk(&mut self) -> &mut OpenChunk {
        let recycle = &self.recycle;
        let bytes = self.options.chunk_bytes as usize;
        self.open.get_or_insert_with(|| {
            let mut records = recycle.try_recv().unwrap_or_default();
            records.clear();
            records.reserve(bytes + bytes / 2);
            OpenChunk { records, start_ns: 0, end_ns: 0, messages: 0, frame_bytes: 0, index: BTreeMap::new() }
        })
    }

    /// Adds a schema with the next free id. Its record goes out between
    /// chunks, ahead of the chunk that first uses it, so a reader of a
    /// truncated file knows every schema and channel before any message.
    pub(crate) fn add_schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> Result<u16, RecorderError> {
        let id = self.schemas.len() as u16 + 1;
        let mut rec = Vec::new();
        record(&mut rec, op::SCHEMA, |r| {
            r.u16(id).str(name).str(encoding).bytes32(data);
        });
        self.send_loose(rec.clone(), None)?;
        self.schemas.insert(id, rec);
        self.stats.schemas += 1;
        Ok(id)
    }

    /// Adds a channel with the next free id; its record goes out like a schema's.
    pub(crate) fn add_channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<u16, RecorderError> {
        let id = self.channels.len() as u16;
        let mut rec = Vec::new();
        record(&mut rec, op::CHANNEL, |r| {
            r.u16(id).u16(schema_id).str(topic).str(encoding).string_map(metadata);
        });
        self.send_loose(rec.clone(), None)?;
        self.channels.insert(id, rec);
        self.stats.channels += 1;
        Ok(id)
    }

    fn send_loose(&mut self, bytes: Vec<u8>, metadata_name: Option<String>) -> Result<(), RecorderError> {
        self.take_permit()?;
        let seq = self.next_seq;
        self.next_seq += 1;
        self.to_sink
            .send(SinkItem::Loose { seq, bytes, metadata_name })
            .map_err(|_| self.failed().unwrap_or_else(|| self.gone()))
    }

    /// Waits for room in the pipeline of chunks between here and the disk,
    /// so a slow worker or disk holds back the writer instead of filling memory.
    fn take_permit(&self) -> Result<(), RecorderError> {
        loop {
            match self.permits.recv_timeout(std::time::Duration::from_millis(100)) {
                Ok(()) => return Ok(()),
                Err(_) => {
                    if let Some(e) = self.failed() {
                        return Err(e);
                    }
                }
            }
        }
    }

    /// Marks a channel as one of camera frames, which the chunks mostly of them are compressed for.
    pub(crate) fn carries_frames(&mut self, channel_id: u16) {
        self.frame_channels.insert(channel_id);
    }

    /// Whether a chunk is open (has records not yet sealed).
    pub(crate) fn has_open_chunk(&self) -> bool {
        self.open.is_some()
    }

    /// Appends a message; `payload` writes its bytes straight into the chunk.
    pub(crate) fn write_message<E>(
        &mut self,
        channel_id: u16,
        sequence: u32,
        log_time_ns: u64,
        publish_time_ns: u64,
        payload: impl FnOnce(&mut Vec<u8>) -> Result<(), E>,
    ) -> Result<Result<u64, E>, RecorderError> {
        if let Some(e) = self.failed() {
            return Err(e);
        }
        let is_frame = self.frame_channels.contains(&channel_id);
        let chunk = self.chunk();
        let offset = chunk.records.len();
        let mut r = Rec(&mut chunk.records);
        let at = r.open(op::MESSAGE);
        r.u16(channel_id).u32(sequence).u64(log_time_ns).u64(publish_time_ns);
        let payload_at = chunk.records.len();
        if let Err(e) = payload(&mut chunk.records) {
            chunk.records.truncate(offset);
            return Ok(Err(e));
        }
        let payload_len = (chunk.records.len() - payload_at) as u64;
        Rec(&mut chunk.records).close(at);
        if chunk.messages == 0 {
            chunk.start_ns = log_time_ns;
            chunk.end_ns = log_time_ns;
        }
        chunk.start_ns = chunk.start_ns.min(log_time_ns);
        chunk.end_ns = chunk.end_ns.max(log_time_ns);
        chunk.messages += 1;
        if is_frame {
            chunk.frame_bytes += payload_len;
        }
        chunk.index.entry(channel_id).or_default().push((log_time_ns, offset as u64));
        let full = chunk.records.len() as u64 >= self.options.chunk_bytes;
        let s = &mut self.stats;
        if s.messages == 0 {
            s.start_ns = log_time_ns;
            s.end_ns = log_time_ns;
        }
        s.messages += 1;
        s.start_ns = s.start_ns.min(log_time_ns);
        s.end_ns = s.end_ns.max(log_time_ns);
        *s.per_channel.entry(channel_id).or_insert(0) += 1;
        if full {
            self.seal()?;
        }
        Ok(Ok(payload_len))
    }

    /// Closes the open chunk (if any) and sends it to be compressed.
    pub(crate) fn seal(&mut self) -> Result<(), RecorderError> {
        let Some(chunk) = self.open.take() else { return Ok(()) };
        if chunk.records.is_empty() {
            return Ok(());
        }
        self.take_permit()?;
        let seq = self.next_seq;
        self.next_seq += 1;
        self.stats.chunks += 1;
        let sent = self.to_workers.as_ref().is_some_and(|tx| tx.send(SealedChunk { seq, chunk }).is_ok());
        if !sent {
            return Err(self.failed().unwrap_or_else(|| self.gone()));
        }
        Ok(())
    }

    fn gone(&self) -> RecorderError {
        RecorderError::WriterFailed { path: self.path.clone(), reason: "the compression threads stopped".into() }
    }

    /// Writes a metadata record after everything written so far.
    pub(crate) fn write_metadata(&mut self, name: &str, map: &BTreeMap<String, String>) -> Result<(), RecorderError> {
        self.seal()?;
        let mut bytes = Vec::new();
        record(&mut bytes, op::METADATA, |r| {
            r.str(name).string_map(map);
        });
        self.stats.metadata += 1;
        self.send_loose(bytes, Some(name.to_owned()))
    }

    /// Seals the last chunk, waits for every thread and writes the summary and
    /// footer. Returns the file, its length and the CPU time of the helper threads.
    pub(crate) fn finish(mut self) -> Result<Finished<W>, RecorderError> {
        self.seal()?;
        let mut schemas = Vec::new();
        for rec in self.schemas.values() {
            schemas.extend_from_slice(rec);
        }
        let mut channels = Vec::new();
        for rec in self.channels.values() {
            channels.extend_from_slice(rec);
        }
        let summary = Box::new(SummaryParts { schemas, channels, stats: self.stats.clone() });
        drop(self.to_workers.take());
        let mut helper_cpu_ns = 0;
        for w in self.workers.drain(..) {
            match w.join() {
                Ok(cpu_ns) => helper_cpu_ns += cpu_ns,
                Err(_) => self.failure.set("a compression thread panicked".into()),
            }
        }
        let sent = self.to_sink.send(SinkItem::Finish { seq: self.next_seq, summary });
        let sink = self.sink.take().ok_or_else(|| self.gone())?;
        drop(std::mem::replace(&mut self.to_sink, bounded(1).0));
        let result = sink.join().map_err(|_| RecorderError::WriterFailed {
            path: self.path.clone(),
            reason: "the file thread panicked".into(),
        })?;
        if sent.is_err() && result.is_ok() {
            return Err(self.gone());
        }
        let (file, len, sink_cpu_ns) =
            result.map_err(|reason| RecorderError::WriterFailed { path: self.path.clone(), reason })?;
        Ok((file, len, helper_cpu_ns + sink_cpu_ns))
    }
}

impl<W: Write + Send + 'static> Drop for ChunkedWriter<W> {
    fn drop(&mut self) {
        // Unfinished (an error path): let every thread write what it has and stop;
        // the file keeps the chunks that reached the sink, as after a crash.
        drop(self.to_workers.take());
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
        drop(std::mem::replace(&mut self.to_sink, bounded(1).0));
        if let Some(sink) = self.sink.take() {
            let _ = sink.join();
        }
    }
}

/// Marks the writer failed if the thread holding it panics, so nobody waits
/// for a chunk that will never come.
struct PanicGuard<'a>(&'a Failure, &'static str);

impl Drop for PanicGuard<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.set(format!("{} panicked", self.1));
        }
    }
}

/// A chunk mostly of frames that zstd leaves at this share of its size or more is stored uncompressed.
const RAW_ABOVE_PERCENT: u64 = 97;

/// The zstd levels of the two kinds of chunk.
#[derive(Clone, Copy)]
struct Levels {
    other: i32,
    frames: i32,
}

fn compress_worker(rx: Receiver<SealedChunk>, tx: Sender<SinkItem>, levels: Levels, failure: &Failure) {
    let compressors = zstd::bulk::Compressor::new(levels.other).and_then(|other| {
        let frames = zstd::bulk::Compressor::new(levels.frames)?;
        Ok([other, frames])
    });
    let mut compressors = match compressors {
        Ok(c) => c,
        Err(e) => {
            failure.set(format!("zstd: {e}"));
            return;
        }
    };
    for SealedChunk { seq, chunk } in rx {
        let crc = crc32fast::hash(&chunk.records);
        // Pixels with sensor noise gain little from zstd's entropy stage, and decoding it is most of
        // what reading them back costs; a chunk mostly of frames gets the level made for them.
        let mostly_frames = chunk.frame_bytes * 2 >= chunk.records.len() as u64;
        let compressed = match compressors[usize::from(mostly_frames)].compress(&chunk.records) {
            Ok(c) => c,
            Err(e) => {
                failure.set(format!("zstd: {e}"));
                return;
            }
        };
        // Where zstd saves next to nothing (noisy pixels), the records are stored as they are, which a
        // reader takes in place instead of copying them out of zstd's raw blocks.
        let stored_raw =
            mostly_frames && compressed.len() as u64 * 100 >= chunk.records.len() as u64 * RAW_ABOVE_PERCENT;
        let (compression, data) = if stored_raw { ("", &chunk.records[..]) } else { ("zstd", &compressed[..]) };
        let mut bytes = Vec::with_capacity(data.len() + 128);
        record(&mut bytes, op::CHUNK, |r| {
            r.u64(chunk.start_ns)
                .u64(chunk.end_ns)
                .u64(chunk.records.len() as u64)
                .u32(crc)
                .str(compression)
                .u64(data.len() as u64);
            r.0.extend_from_slice(data);
        });
        let chunk_length = bytes.len() as u64;
        // Message index records follow the chunk; offsets are fixed up by the sink.
        let mut index_offsets = BTreeMap::new();
        for (channel_id, entries) in &chunk.index {
            index_offsets.insert(*channel_id, bytes.len() as u64);
            record(&mut bytes, op::MESSAGE_INDEX, |r| {
                r.u16(*channel_id).u32((entries.len() * 16) as u32);
                for (t, o) in entries {
                    r.u64(*t).u64(*o);
                }
            });
        }
        let entry = ChunkIndexEntry {
            start_ns: chunk.start_ns,
            end_ns: chunk.end_ns,
            offset: 0,
            length: chunk_length,
            index_length: bytes.len() as u64 - chunk_length,
            index_offsets,
            compression,
            compressed: data.len() as u64,
            uncompressed: chunk.records.len() as u64,
        };
        if tx.send(SinkItem::Chunk { seq, bytes, entry, recycled: chunk.records }).is_err() {
            return;
        }
    }
}

fn sink<W: Write>(
    mut file: W,
    mut offset: u64,
    rx: Receiver<SinkItem>,
    recycle: Sender<Vec<u8>>,
    permits: Sender<()>,
    failure: &Failure,
) -> Result<(W, u64), String> {
    let mut waiting: BTreeMap<u64, SinkItem> = BTreeMap::new();
    let mut next = 0u64;
    let mut chunk_index: Vec<ChunkIndexEntry> = Vec::new();
    let mut metadata_index: Vec<(u64, u64, String)> = Vec::new();
    let fail = |reason: String| {
        failure.set(reason.clone());
        reason
    };
    for item in rx {
        let seq = match &item {
            SinkItem::Chunk { seq, .. } | SinkItem::Loose { seq, .. } | SinkItem::Finish { seq, .. } => *seq,
        };
        waiting.insert(seq, item);
        while let Some(item) = waiting.remove(&next) {
            next += 1;
            if !matches!(item, SinkItem::Finish { .. }) {
                let _ = permits.try_send(());
            }
            match item {
                SinkItem::Chunk { bytes, mut entry, recycled, .. } => {
                    file.write_all(&bytes).map_err(|e| fail(format!("writing a chunk at byte {offset}: {e}")))?;
                    entry.offset = offset;
                    for o in entry.index_offsets.values_mut() {
                        *o += offset;
                    }
                    offset += bytes.len() as u64;
                    chunk_index.push(entry);
                    let _ = recycle.try_send(recycled);
                }
                SinkItem::Loose { bytes, metadata_name, .. } => {
                    file.write_all(&bytes).map_err(|e| fail(format!("writing a record at byte {offset}: {e}")))?;
                    if let Some(name) = metadata_name {
                        metadata_index.push((offset, bytes.len() as u64, name));
                    }
                    offset += bytes.len() as u64;
                }
                SinkItem::Finish { summary, .. } => {
                    let tail = summary_and_footer(offset, &summary, &chunk_index, &metadata_index);
                    file.write_all(&tail)
                        .and_then(|()| file.flush())
                        .map_err(|e| fail(format!("writing the summary at byte {offset}: {e}")))?;
                    offset += tail.len() as u64;
                    return Ok((file, offset));
                }
            }
        }
    }
    Err(failure.first.lock().ok().and_then(|f| f.clone()).unwrap_or_else(|| "the log was not finished".into()))
}

fn summary_and_footer(
    data_end_at: u64,
    parts: &SummaryParts,
    chunks: &[ChunkIndexEntry],
    metadata: &[(u64, u64, String)],
) -> Vec<u8> {
    let mut out = Vec::new();
    record(&mut out, op::DATA_END, |r| {
        r.u32(0);
    });
    let summary_start = data_end_at + out.len() as u64;
    let mut groups: Vec<(u8, u64, u64)> = Vec::new();
    let mut group = |out: &mut Vec<u8>, opcode: u8, write: &dyn Fn(&mut Vec<u8>)| {
        let start = out.len();
        write(out);
        if out.len() > start {
            groups.push((opcode, data_end_at + start as u64, (out.len() - start) as u64));
        }
    };
    group(&mut out, op::SCHEMA, &|o| o.extend_from_slice(&parts.schemas));
    group(&mut out, op::CHANNEL, &|o| o.extend_from_slice(&parts.channels));
    group(&mut out, op::STATISTICS, &|o| {
        let s = &parts.stats;
        record(o, op::STATISTICS, |r| {
            r.u64(s.messages)
                .u16(s.schemas)
                .u32(s.channels)
                .u32(0)
                .u32(s.metadata)
                .u32(s.chunks)
                .u64(s.start_ns)
                .u64(s.end_ns)
                .u32((s.per_channel.len() * 10) as u32);
            for (c, n) in &s.per_channel {
                r.u16(*c).u64(*n);
            }
        });
    });
    group(&mut out, op::CHUNK_INDEX, &|o| {
        for c in chunks {
            record(o, op::CHUNK_INDEX, |r| {
                r.u64(c.start_ns).u64(c.end_ns).u64(c.offset).u64(c.length).u32((c.index_offsets.len() * 10) as u32);
                for (ch, off) in &c.index_offsets {
                    r.u16(*ch).u64(*off);
                }
                r.u64(c.index_length).str(c.compression).u64(c.compressed).u64(c.uncompressed);
            });
        }
    });
    group(&mut out, op::METADATA_INDEX, &|o| {
        for (offset, length, name) in metadata {
            record(o, op::METADATA_INDEX, |r| {
                r.u64(*offset).u64(*length).str(name);
            });
        }
    });
    let summary_offset_start = data_end_at + out.len() as u64;
    for (opcode, start, length) in &groups {
        record(&mut out, op::SUMMARY_OFFSET, |r| {
            r.u8(*opcode).u64(*start).u64(*length);
        });
    }
    let summary_start = if groups.is_empty() { 0 } else { summary_start };
    record(&mut out, op::FOOTER, |r| {
        r.u64(summary_start).u64(summary_offset_start).u32(0);
    });
    out.extend_from_slice(MAGIC);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Accepts `left` bytes, then fails as a full disk does.
    struct FillsUp {
        left: usize,
    }

    impl Write for FillsUp {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            if buf.len() > self.left {
                return Err(std::io::Error::from_raw_os_error(28)); // ENOSPC
            }
            self.left -= buf.len();
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    fn options() -> ChunkOptions {
        ChunkOptions {
            chunk_bytes: 4096,
            zstd_level: 1,
            frame_zstd_level: -1,
            workers: 2,
            profile: "t".into(),
            library: "t".into(),
        }
    }

    #[test]
    fn a_full_disk_fails_the_writer_and_later_writes_are_refused() {
        let mut w = ChunkedWriter::create(FillsUp { left: 20_000 }, "full.mcap", options()).unwrap();
        let schema = w.add_schema("s", "jsonschema", b"{}").unwrap();
        let channel = w.add_channel(schema, "/t", "json", &BTreeMap::new()).unwrap();
        let noise: Vec<u8> = (0..3000u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8).collect();
        let refused = (0..10_000u64).find_map(|i| {
            w.write_message(channel, 0, i, i, |b| {
                b.extend_from_slice(&noise);
                Ok::<(), ()>(())
            })
            .err()
        });
        let err = refused.expect("writes are refused after the disk filled").to_string();
        assert!(err.contains("full.mcap") && err.contains("No space left"), "{err}");
        assert!(w.finish().is_err());
    }

    #[test]
    fn empty_writer_finishes_with_summary_and_footer() {
        let w = ChunkedWriter::create(Vec::new(), "mem.mcap", options()).unwrap();
        let (bytes, len, _) = w.finish().unwrap();
        assert_eq!(bytes.len() as u64, len);
        assert!(bytes.ends_with(MAGIC) && bytes.starts_with(MAGIC));
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert_eq!(summary.stats.unwrap().message_count, 0);
    }
}
