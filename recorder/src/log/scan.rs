//! A first pass over a log's top-level records: where every chunk is, what
//! time range it claims, and where the file stops being readable. It reads
//! record headers only and seeks over chunk bodies, so it costs a seek per
//! chunk, and it never trusts a length that runs past the end of the file.

use super::records;
use crate::RecorderError;
use std::collections::BTreeMap;
use std::io::{Read, Seek, SeekFrom};
use std::sync::Arc;

pub use super::records::MAGIC;
use super::records::op;

/// Records (and chunks, uncompressed) longer than this are taken as
/// corruption, never allocated. wingers chunks are about 1 MiB plus one
/// message; a 1920x1080 RGB frame is 6.2 MB.
pub(crate) const MAX_RECORD_BYTES: u64 = 256 << 20;

/// A schema as a log defines it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchemaInfo {
    /// Schema id within the file.
    pub schema_id: u16,
    /// Name, for example `wingers.WorldState`.
    pub name: String,
    /// `jsonschema`, `protobuf`, ...
    pub encoding: String,
    /// The schema itself.
    pub data: Vec<u8>,
}

/// A channel (topic) as a log defines it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// Channel id within the file.
    pub channel_id: u16,
    /// Schema id, 0 for none.
    pub schema_id: u16,
    /// Topic name.
    pub topic: String,
    /// `json`, `protobuf`, ...
    pub message_encoding: String,
    /// Channel metadata (wingers keeps the family version here).
    pub metadata: BTreeMap<String, String>,
}

/// A readable unit of the data section: a chunk, or a message outside chunks.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Block {
    /// Byte offset of the record's opcode.
    pub offset: u64,
    /// Length of the record body.
    pub body_len: u64,
    /// Earliest log time inside (0 for a chunk without messages).
    pub start_ns: u64,
    /// Latest log time inside.
    pub end_ns: u64,
    /// What kind of block.
    pub kind: BlockKind,
}

/// The kinds of [`Block`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BlockKind {
    /// A chunk of records, maybe compressed.
    Chunk {
        /// `zstd`, `lz4` or empty for none.
        compression: String,
        /// Compressed record bytes.
        compressed_bytes: u64,
        /// Uncompressed record bytes.
        uncompressed_bytes: u64,
    },
    /// A single message record outside any chunk.
    Message,
}

/// How the scan ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ScanEnd {
    /// Footer and closing magic found: the file is complete.
    Complete,
    /// Footer found but the closing magic is missing or wrong.
    MissingEndMagic,
    /// The file stops (or turns to garbage) at `offset`; everything before it is intact.
    Truncated {
        /// First byte that is not part of a complete record.
        offset: u64,
        /// What is wrong there.
        reason: String,
    },
}

/// Everything the scan learned about a log.
#[derive(Debug, Clone)]
pub struct LogIndex {
    /// File length in bytes.
    pub file_len: u64,
    /// Header profile.
    pub profile: String,
    /// Header library (the writer's name and version).
    pub library: String,
    /// Metadata records, in file order.
    pub metadata: Vec<mcap::records::Metadata>,
    /// Schemas found outside chunks (data or summary section).
    pub schemas: BTreeMap<u16, Arc<SchemaInfo>>,
    /// Channels found outside chunks (data or summary section).
    pub channels: BTreeMap<u16, Arc<ChannelInfo>>,
    /// Chunks and loose messages, in file order.
    pub blocks: Vec<Block>,
    /// Whether the data section was closed by a data-end record.
    pub data_end_seen: bool,
    /// End of the last complete record.
    pub valid_len: u64,
    /// How the scan ended.
    pub end: ScanEnd,
}

impl LogIndex {
    /// Whether the file was finished properly.
    pub fn is_complete(&self) -> bool {
        self.end == ScanEnd::Complete
    }
}

/// Bytes the scan reads at once: a chunk's header, and the message indexes after it, in one read.
const SCAN_WINDOW_BYTES: u64 = 16 << 10;

/// The file as the scan reads it: small reads at offsets, served from a window of the file read
/// once. A seek empties a `BufReader`, so without the window every record header (a chunk's three
/// header reads and each of its message indexes) cost a seek and a fresh read of its buffer.
struct Source<'a, R> {
    src: &'a mut R,
    path: &'a str,
    file_len: u64,
    window: Vec<u8>,
    window_at: u64,
}

impl<R: Read + Seek> Source<'_, R> {
    fn read_exact_at(&mut self, offset: u64, buf: &mut [u8]) -> Result<(), RecorderError> {
        let err = |e| RecorderError::io(self.path, format!("read byte {offset} of"), e);
        let len = buf.len() as u64;
        let in_window = |s: &Self| offset >= s.window_at && offset + len <= s.window_at + s.window.len() as u64;
        if !in_window(self) && len < SCAN_WINDOW_BYTES && offset < self.file_len {
            let fill = SCAN_WINDOW_BYTES.min(self.file_len - offset);
            self.window.clear();
            self.window_at = offset;
            self.src.seek(SeekFrom::Start(offset)).map_err(err)?;
            self.src.by_ref().take(fill).read_to_end(&mut self.window).map_err(err)?;
        }
        if in_window(self) {
            let from = (offset - self.window_at) as usize;
            buf.copy_from_slice(&self.window[from..from + buf.len()]);
            return Ok(());
        }
        self.src.seek(SeekFrom::Start(offset)).and_then(|_| self.src.read_exact(buf)).map_err(err)
    }

    fn read_vec_at(&mut self, offset: u64, len: u64) -> Result<Vec<u8>, RecorderError> {
        let mut buf = vec![0; len as usize];
        self.read_exact_at(offset, &mut buf)?;
        Ok(buf)
    }
}

/// Reads the top-level structure of a log.
pub fn scan<R: Read + Seek>(src: &mut R, path: &str) -> Result<LogIndex, RecorderError> {
    let file_len = src.seek(SeekFrom::End(0)).map_err(|e| RecorderError::io(path, "find the length of", e))?;
    let mut s = Source { src, path, file_len, window: Vec::new(), window_at: 0 };
    if file_len == 0 {
        return Err(RecorderError::Empty { path: path.to_owned() });
    }
    let mut magic = [0u8; 8];
    let head_len = file_len.min(8) as usize;
    s.read_exact_at(0, &mut magic[..head_len])?;
    if head_len < 8 || &magic != MAGIC {
        if head_len < 8 && magic[..head_len] == MAGIC[..head_len] {
            return Err(RecorderError::TruncatedHeader {
                path: path.to_owned(),
                offset: 0,
                file_len,
                what: "opening magic",
            });
        }
        let found = magic[..head_len].iter().map(|b| format!("{b:02x}")).collect::<Vec<_>>().join(" ");
        return Err(RecorderError::NotMcap { path: path.to_owned(), found });
    }

    let mut index = LogIndex {
        file_len,
        profile: String::new(),
        library: String::new(),
        metadata: Vec::new(),
        schemas: BTreeMap::new(),
        channels: BTreeMap::new(),
        blocks: Vec::new(),
        data_end_seen: false,
        valid_len: 8,
        end: ScanEnd::Truncated { offset: 8, reason: "no records".into() },
    };

    let header_cut =
        |offset: u64| RecorderError::TruncatedHeader { path: path.to_owned(), offset, file_len, what: "header record" };
    let mut offset = 8u64;
    let mut first = true;
    loop {
        if offset + 9 > file_len {
            let reason = if offset == file_len {
                "the file ends without a footer".to_owned()
            } else {
                format!("{} stray bytes where a record should start", file_len - offset)
            };
            if first {
                return Err(header_cut(offset));
            }
            index.end = ScanEnd::Truncated { offset, reason };
            break;
        }
        let mut head = [0u8; 9];
        s.read_exact_at(offset, &mut head)?;
        let opcode = head[0];
        let body_len = u64::from_le_bytes(head[1..9].try_into().unwrap_or_default());
        let body_at = offset + 9;
        let fits = body_len <= MAX_RECORD_BYTES && body_at.checked_add(body_len).is_some_and(|end| end <= file_len);
        if first && opcode != op::HEADER {
            return Err(RecorderError::BadRecord {
                path: path.to_owned(),
                offset,
                reason: format!("the first record has opcode {opcode:#04x}, an MCAP file starts with a header (0x01)"),
            });
        }
        if !fits {
            if first {
                return Err(header_cut(offset));
            }
            let reason = if body_len > MAX_RECORD_BYTES {
                format!("a record (opcode {opcode:#04x}) claims {body_len} bytes, more than any wingers log holds")
            } else {
                format!("a record (opcode {opcode:#04x}) needs {body_len} bytes, {} are left", file_len - body_at)
            };
            index.end = ScanEnd::Truncated { offset, reason };
            break;
        }
        let next = body_at + body_len;
        let bad = |reason: String| RecorderError::BadRecord { path: path.to_owned(), offset, reason };
        match opcode {
            op::CHUNK => match chunk_block(&mut s, offset, body_len) {
                Ok(block) => index.blocks.push(block),
                Err(reason) => {
                    // A chunk whose header is garbage: stop here, as a reader of a damaged file must.
                    index.end = ScanEnd::Truncated { offset, reason };
                    break;
                }
            },
            op::MESSAGE => {
                if body_len < 22 {
                    index.end =
                        ScanEnd::Truncated { offset, reason: "a message record shorter than its header".into() };
                    break;
                }
                let mut h = [0u8; 22];
                s.read_exact_at(body_at, &mut h)?;
                let log_time = u64::from_le_bytes(h[6..14].try_into().unwrap_or_default());
                index.blocks.push(Block {
                    offset,
                    body_len,
                    start_ns: log_time,
                    end_ns: log_time,
                    kind: BlockKind::Message,
                });
            }
            op::HEADER | op::SCHEMA | op::CHANNEL | op::METADATA => {
                let body = s.read_vec_at(body_at, body_len)?;
                let parsed = match opcode {
                    op::HEADER => records::header(&body).map(|(profile, library)| {
                        index.profile = profile;
                        index.library = library;
                    }),
                    op::SCHEMA => records::schema(&body).map(|schema| {
                        index.schemas.insert(schema.schema_id, Arc::new(schema));
                    }),
                    op::CHANNEL => records::channel(&body).map(|channel| {
                        index.channels.insert(channel.channel_id, Arc::new(channel));
                    }),
                    _ => records::metadata(&body).map(|(name, metadata)| {
                        index.metadata.push(mcap::records::Metadata { name, metadata });
                    }),
                };
                match parsed {
                    Ok(()) => {}
                    Err(e) if first => return Err(bad(format!("header record: {e}"))),
                    Err(e) => {
                        index.end = ScanEnd::Truncated { offset, reason: format!("unparseable record: {e}") };
                        break;
                    }
                }
            }
            op::DATA_END => index.data_end_seen = true,
            op::FOOTER => {
                index.valid_len = next;
                let mut tail = [0u8; 8];
                let has_magic = next + 8 <= file_len && {
                    s.read_exact_at(next, &mut tail)?;
                    &tail == MAGIC
                };
                index.end = if has_magic { ScanEnd::Complete } else { ScanEnd::MissingEndMagic };
                if has_magic {
                    index.valid_len = next + 8;
                }
                break;
            }
            // Indexes, statistics, attachments and summary offsets are rebuilt, never trusted.
            _ => {}
        }
        first = false;
        index.valid_len = next;
        offset = next;
    }
    Ok(index)
}

fn chunk_block<R: Read + Seek>(s: &mut Source<'_, R>, offset: u64, body_len: u64) -> Result<Block, String> {
    const FIXED: u64 = 8 + 8 + 8 + 4 + 4;
    if body_len < FIXED + 8 {
        return Err(format!("a chunk record of {body_len} bytes is shorter than a chunk header"));
    }
    let mut fixed = [0u8; FIXED as usize];
    s.read_exact_at(offset + 9, &mut fixed).map_err(|e| e.to_string())?;
    let u64_at = |i: usize| u64::from_le_bytes(fixed[i..i + 8].try_into().unwrap_or_default());
    let start_ns = u64_at(0);
    let end_ns = u64_at(8);
    let uncompressed_bytes = u64_at(16);
    let name_len = u64::from(u32::from_le_bytes(fixed[28..32].try_into().unwrap_or_default()));
    if FIXED + name_len + 8 > body_len || name_len > 64 {
        return Err(format!("chunk header claims a {name_len}-byte compression name"));
    }
    let mut rest = vec![0u8; name_len as usize + 8];
    s.read_exact_at(offset + 9 + FIXED, &mut rest).map_err(|e| e.to_string())?;
    let compression = String::from_utf8_lossy(&rest[..name_len as usize]).into_owned();
    let records_len = u64::from_le_bytes(rest[name_len as usize..].try_into().unwrap_or_default());
    // Checked: a hostile length must not wrap around into a plausible one.
    if (FIXED + name_len + 8).checked_add(records_len) != Some(body_len) {
        return Err(format!("chunk claims {records_len} bytes of records in a {body_len}-byte record"));
    }
    if start_ns > end_ns {
        return Err(format!("chunk claims to start at {start_ns} ns after it ends at {end_ns} ns"));
    }
    Ok(Block {
        offset,
        body_len,
        start_ns,
        end_ns,
        kind: BlockKind::Chunk { compression, compressed_bytes: records_len, uncompressed_bytes },
    })
}
