//! The streaming reader: typed messages in log-time order, in bounded memory.
//!
//! Blocks are loaded in order of the earliest time they claim; a message is
//! released only once no unloaded block can hold an earlier one. Memory is
//! then bounded by the blocks whose time ranges overlap, a handful of 1 MiB
//! chunks for a wingers log. Damage is not fatal: a corrupt chunk, a
//! truncated tail or a message that does not decode becomes a warning, and
//! reading goes on with the rest.

use super::block::{BufferPool, Item, load_block, parse_block, read_block};
use super::codec;
use super::meta::{LogMeta, METADATA_NAME};
use super::scan::{BlockKind, ChannelInfo, LogIndex, ScanEnd, SchemaInfo, scan};
use super::topics::VERSION_KEY;
use super::writer::LogEntry;
use crate::RecorderError;
use foxglove::bytes::Bytes;
use pipeline::{Family, TimeNs};
use std::cmp::{Ordering, Reverse};
use std::collections::{BTreeMap, BTreeSet, BinaryHeap};
use std::fs::File;
use std::io::{BufReader, Read, Seek};
use std::path::Path;
use std::sync::Arc;

/// Which messages to read.
#[derive(Debug, Clone, Default)]
pub struct ReadOptions {
    /// Only these topics; `None` for all.
    pub topics: Option<BTreeSet<String>>,
    /// Only messages logged at or after this time.
    pub start_ns: Option<TimeNs>,
    /// Only messages logged before this time.
    pub end_ns: Option<TimeNs>,
}

impl ReadOptions {
    fn wants_time(&self, log_time: u64) -> bool {
        self.start_ns.is_none_or(|s| log_time >= s.as_mcap_ns())
            && self.end_ns.is_none_or(|e| log_time < e.as_mcap_ns())
    }

    fn wants_range(&self, start: u64, end: u64) -> bool {
        self.start_ns.is_none_or(|s| end >= s.as_mcap_ns()) && self.end_ns.is_none_or(|e| start < e.as_mcap_ns())
    }

    fn wants_topic(&self, topic: &str) -> bool {
        self.topics.as_ref().is_none_or(|t| t.contains(topic))
    }
}

/// A message as stored, before it is decoded.
#[derive(Debug, Clone)]
pub struct RawMessage {
    /// Its channel.
    pub channel: Arc<ChannelInfo>,
    /// The channel's schema, if it has one.
    pub schema: Option<Arc<SchemaInfo>>,
    /// MCAP sequence (frame number for camera frames).
    pub sequence: u32,
    /// Receive time.
    pub log_time_ns: u64,
    /// Capture time.
    pub publish_time_ns: u64,
    /// The payload, a view into the chunk it came in.
    pub data: Bytes,
    /// Offset of the chunk or record that held it.
    pub block_offset: u64,
}

/// Counts of what a reader has seen so far.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ReadStats {
    /// Blocks loaded and intact.
    pub blocks_read: u64,
    /// Blocks skipped as corrupt.
    pub blocks_corrupt: u64,
    /// Messages handed out.
    pub messages: u64,
    /// Messages skipped (undecodable, unknown channel or schema).
    pub messages_skipped: u64,
    /// Most messages held at once while merging blocks: what bounds memory.
    pub peak_pending: u64,
}

struct Pending {
    log_time_ns: u64,
    rank: usize,
    item_seq: usize,
    channel_id: u16,
    sequence: u32,
    publish_time_ns: u64,
    data: Bytes,
    block_offset: u64,
}

impl Pending {
    fn key(&self) -> (u64, usize, usize) {
        (self.log_time_ns, self.rank, self.item_seq)
    }
}

impl PartialEq for Pending {
    fn eq(&self, other: &Self) -> bool {
        self.key() == other.key()
    }
}
impl Eq for Pending {}
impl PartialOrd for Pending {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Pending {
    fn cmp(&self, other: &Self) -> Ordering {
        self.key().cmp(&other.key())
    }
}

/// Chunks of at least this many compressed bytes are decompressed ahead, on a thread of their own.
const AHEAD_MIN_BYTES: u64 = 256 << 10;

/// How many chunks are decompressed ahead at most: two keep both cores of a small machine busy.
const AHEAD_CHUNKS: usize = 2;

/// The next chunk, read from the file and being decompressed on a thread of its own.
enum Ahead {
    Running(std::thread::JoinHandle<Result<Vec<Item>, RecorderError>>),
    Ready(Result<Vec<Item>, RecorderError>),
}

/// Reads a log's messages in log-time order.
///
/// As an iterator it yields typed [`LogEntry`]s; `Err` items are messages
/// that could not be decoded, and iteration may go on past them. Chunks that
/// could not be read at all are in [`LogReader::warnings`].
pub struct LogReader<R> {
    src: R,
    path: String,
    index: LogIndex,
    meta: Option<LogMeta>,
    options: ReadOptions,
    schemas: BTreeMap<u16, Arc<SchemaInfo>>,
    channels: BTreeMap<u16, Arc<ChannelInfo>>,
    order: Vec<usize>,
    next_rank: usize,
    heap: BinaryHeap<Reverse<Pending>>,
    warnings: Vec<RecorderError>,
    warned_channels: BTreeSet<u16>,
    stats: ReadStats,
    failed: bool,
    /// Blocks loaded ahead, by rank, in rank order (see [`LogReader::load_ahead`]).
    ahead: std::collections::VecDeque<(usize, Ahead)>,
    /// Buffers of the chunks read, back when their messages are dropped.
    pool: BufferPool,
}

impl LogReader<BufReader<File>> {
    /// Opens a log file.
    pub fn open(path: impl AsRef<Path>, options: ReadOptions) -> Result<Self, RecorderError> {
        let path = path.as_ref();
        let name = path.display().to_string();
        let file = File::open(path).map_err(|e| RecorderError::io(&name, "open", e))?;
        // A small buffer: the scan seeks once per chunk, and each seek discards it.
        LogReader::new(BufReader::with_capacity(16 << 10, file), &name, options)
    }
}

impl<R: Read + Seek> LogReader<R> {
    /// Reads a log from any seekable source; `name` names it in errors.
    pub fn new(mut src: R, name: &str, options: ReadOptions) -> Result<Self, RecorderError> {
        let index = scan(&mut src, name)?;
        let meta = match index.metadata.iter().find(|m| m.name == METADATA_NAME) {
            Some(m) => Some(LogMeta::from_map(name, &m.metadata)?),
            None => None,
        };
        let mut order: Vec<usize> = (0..index.blocks.len())
            .filter(|&i| options.wants_range(index.blocks[i].start_ns, index.blocks[i].end_ns))
            .collect();
        order.sort_by_key(|&i| (index.blocks[i].start_ns, index.blocks[i].offset));
        let mut warnings = Vec::new();
        if let ScanEnd::Truncated { offset, reason } = &index.end {
            warnings.push(RecorderError::Truncated {
                chunks_before: index.blocks.len(),
                path: name.to_owned(),
                offset: *offset,
                file_len: index.file_len,
                reason: reason.clone(),
            });
        }
        Ok(LogReader {
            src,
            path: name.to_owned(),
            schemas: index.schemas.clone(),
            channels: index.channels.clone(),
            index,
            meta,
            options,
            order,
            next_rank: 0,
            heap: BinaryHeap::new(),
            warnings,
            warned_channels: BTreeSet::new(),
            stats: ReadStats::default(),
            failed: false,
            ahead: std::collections::VecDeque::new(),
            pool: BufferPool::default(),
        })
    }

    /// The file's structure as scanned.
    pub fn index(&self) -> &LogIndex {
        &self.index
    }

    /// The run's metadata, if the log has a `wingers` record.
    pub fn meta(&self) -> Option<&LogMeta> {
        self.meta.as_ref()
    }

    /// Damage found so far: truncation, corrupt chunks, skipped topics.
    pub fn warnings(&self) -> &[RecorderError] {
        &self.warnings
    }

    /// What has been read so far.
    pub fn stats(&self) -> &ReadStats {
        &self.stats
    }

    /// Channels known so far (all of them once reading is done), by id.
    pub fn channels(&self) -> &BTreeMap<u16, Arc<ChannelInfo>> {
        &self.channels
    }

    /// Schemas known so far, by id.
    pub fn schemas(&self) -> &BTreeMap<u16, Arc<SchemaInfo>> {
        &self.schemas
    }

    fn load_next_block(&mut self) -> Result<(), RecorderError> {
        let rank = self.next_rank;
        self.next_rank += 1;
        let block = &self.index.blocks[self.order[rank]];
        let block_offset = block.offset;
        let loaded = match self.ahead.front() {
            Some((ahead_rank, _)) if *ahead_rank == rank => match self.ahead.pop_front().map(|(_, a)| a) {
                Some(Ahead::Running(job)) => job.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic)),
                Some(Ahead::Ready(loaded)) => loaded,
                None => unreachable!("the front was just seen"),
            },
            _ => load_block(&mut self.src, &self.path, block, &self.pool),
        };
        // Keep the next AHEAD_CHUNKS chunks decompressing (or stop at the first that is not worth it).
        let mut next = self.ahead.back().map_or(rank + 1, |(r, _)| r + 1);
        while next <= rank + AHEAD_CHUNKS && self.load_ahead(next) {
            next += 1;
        }
        let items = match loaded {
            Ok(items) => items,
            Err(e @ (RecorderError::CorruptChunk { .. } | RecorderError::BadRecord { .. })) => {
                self.stats.blocks_corrupt += 1;
                self.warnings.push(e);
                return Ok(());
            }
            Err(e) => return Err(e),
        };
        self.stats.blocks_read += 1;
        for (item_seq, item) in items.into_iter().enumerate() {
            match item {
                Item::Schema(s) => {
                    self.schemas.insert(s.schema_id, s);
                }
                Item::Channel(c) => {
                    self.channels.insert(c.channel_id, c);
                }
                Item::Message { header, data } => {
                    if !self.options.wants_time(header.log_time_ns) {
                        continue;
                    }
                    if let Some(c) = self.channels.get(&header.channel_id)
                        && !self.options.wants_topic(&c.topic)
                    {
                        continue;
                    }
                    self.heap.push(Reverse(Pending {
                        log_time_ns: header.log_time_ns,
                        rank,
                        item_seq,
                        channel_id: header.channel_id,
                        sequence: header.sequence,
                        publish_time_ns: header.publish_time_ns,
                        data,
                        block_offset,
                    }));
                }
            }
        }
        Ok(())
    }

    /// Reads the chunk of rank `rank` and starts its decompression on another thread, so that it runs
    /// while the messages before it are handed out: a log of camera frames is mostly zstd work. Every
    /// block in `order` is loaded in turn, so this reads nothing that would not be read, holds
    /// [`AHEAD_CHUNKS`] chunks more at most, and its errors come out when the chunk's turn comes, as
    /// they would.
    /// Whether it did.
    fn load_ahead(&mut self, rank: usize) -> bool {
        let Some(&i) = self.order.get(rank) else { return false };
        let block = &self.index.blocks[i];
        // Only where the decompression outweighs handing the chunk to a thread and waiting for it to be
        // scheduled: a chunk of camera frames, not the small chunks of a detection-level log.
        if !matches!(block.kind, BlockKind::Chunk { compressed_bytes, .. } if compressed_bytes >= AHEAD_MIN_BYTES) {
            return false;
        }
        let ahead = match read_block(&mut self.src, &self.path, block, &self.pool) {
            Ok(record) => {
                let (path, block, pool) = (self.path.clone(), block.clone(), self.pool.clone());
                let job = std::thread::Builder::new()
                    .name("log-chunk".into())
                    .spawn(move || parse_block(record, &path, &block, &pool));
                match job {
                    Ok(job) => Ahead::Running(job),
                    // No thread to be had: the chunk is loaded when its turn comes, here.
                    Err(_) => return false,
                }
            }
            Err(e) => Ahead::Ready(Err(e)),
        };
        self.ahead.push_back((rank, ahead));
        true
    }

    /// The next message in log-time order, undecoded.
    pub fn next_raw(&mut self) -> Option<Result<RawMessage, RecorderError>> {
        if self.failed {
            return None;
        }
        loop {
            while self.next_rank < self.order.len()
                && self
                    .heap
                    .peek()
                    .is_none_or(|Reverse(p)| self.index.blocks[self.order[self.next_rank]].start_ns <= p.log_time_ns)
            {
                if let Err(e) = self.load_next_block() {
                    self.failed = true;
                    return Some(Err(e));
                }
            }
            self.stats.peak_pending = self.stats.peak_pending.max(self.heap.len() as u64);
            let Reverse(p) = self.heap.pop()?;
            // Writers put channel records ahead of their messages, outside chunks,
            // so a channel still unknown here was lost with damaged data.
            let Some(channel) = self.channels.get(&p.channel_id).cloned() else {
                self.stats.messages_skipped += 1;
                if self.warned_channels.insert(p.channel_id) {
                    self.warnings.push(RecorderError::UnknownChannel {
                        path: self.path.clone(),
                        offset: p.block_offset,
                        channel_id: p.channel_id,
                    });
                }
                continue;
            };
            if !self.options.wants_topic(&channel.topic) {
                continue;
            }
            self.stats.messages += 1;
            return Some(Ok(RawMessage {
                schema: self.schemas.get(&channel.schema_id).cloned(),
                channel,
                sequence: p.sequence,
                log_time_ns: p.log_time_ns,
                publish_time_ns: p.publish_time_ns,
                data: p.data,
                block_offset: p.block_offset,
            }));
        }
    }

    /// Decodes a raw message into a typed entry. `Ok(None)` for topics whose
    /// schema is not a wingers family (warned about once per topic).
    pub fn decode(&mut self, raw: RawMessage) -> Result<Option<LogEntry>, RecorderError> {
        let Some(undecoded) = self.decode_later(raw) else { return Ok(None) };
        let entry = undecoded.decode();
        if entry.is_err() {
            self.stats.messages_skipped += 1;
        }
        entry.map(Some)
    }

    /// [`LogReader::decode`] up to the payload: the schema and version are checked (with the same
    /// warnings and skips), the payload is decoded when [`Undecoded::decode`] is called, which gives
    /// what `decode` would have given. For a reader that may not need every payload decoded.
    pub fn decode_later(&mut self, raw: RawMessage) -> Option<Undecoded> {
        let schema_name = raw.schema.as_ref().map(|s| s.name.as_str()).unwrap_or("");
        let Some(family) = Family::from_schema_name(schema_name) else {
            if self.warned_channels.insert(raw.channel.channel_id) {
                self.warnings.push(RecorderError::UnknownSchema {
                    path: self.path.clone(),
                    topic: raw.channel.topic.clone(),
                    schema: schema_name.to_owned(),
                });
            }
            self.stats.messages_skipped += 1;
            return None;
        };
        // Frames use foxglove's schema, which carries no wingers version.
        if family != Family::CameraFrame {
            let found = raw.channel.metadata.get(VERSION_KEY).map(String::as_str).unwrap_or("none");
            if found != family.version().to_string() {
                if self.warned_channels.insert(raw.channel.channel_id) {
                    self.warnings.push(RecorderError::TopicVersion {
                        path: self.path.clone(),
                        topic: raw.channel.topic.clone(),
                        schema: schema_name.to_owned(),
                        found: found.to_owned(),
                        supported: family.version(),
                    });
                }
                self.stats.messages_skipped += 1;
                return None;
            }
        }
        Some(Undecoded { family, raw, path: self.path.clone() })
    }
}

/// A message whose schema and version a reader has checked, its payload not decoded yet
/// ([`LogReader::decode_later`]).
#[derive(Debug, Clone)]
pub struct Undecoded {
    family: Family,
    raw: RawMessage,
    path: String,
}

impl Undecoded {
    /// The message family its schema names.
    pub fn family(&self) -> Family {
        self.family
    }

    /// The payload as stored.
    pub fn payload(&self) -> &[u8] {
        &self.raw.data
    }

    /// Receive time.
    pub fn receive_ns(&self) -> TimeNs {
        TimeNs::from_mcap_ns(self.raw.log_time_ns)
    }

    /// The payload decoded, as [`LogReader::decode`] gives it (a payload that does not decode is not
    /// counted in the reader's statistics then).
    pub fn decode(self) -> Result<LogEntry, RecorderError> {
        let raw = self.raw;
        match codec::decode(self.family, &raw.channel.topic, raw.sequence, raw.publish_time_ns, raw.data) {
            Ok(message) => Ok(LogEntry {
                receive_ns: TimeNs::from_mcap_ns(raw.log_time_ns),
                capture_ns: TimeNs::from_mcap_ns(raw.publish_time_ns),
                message,
            }),
            Err(reason) => Err(RecorderError::Decode {
                path: self.path,
                topic: raw.channel.topic.clone(),
                log_time_ns: raw.log_time_ns,
                offset: raw.block_offset,
                reason,
            }),
        }
    }
}

impl<R: Read + Seek> Iterator for LogReader<R> {
    type Item = Result<LogEntry, RecorderError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let raw = match self.next_raw()? {
                Ok(raw) => raw,
                Err(e) => return Some(Err(e)),
            };
            match self.decode(raw) {
                Ok(Some(entry)) => return Some(Ok(entry)),
                Ok(None) => continue,
                Err(e) => return Some(Err(e)),
            }
        }
    }
}
