//! Loading one block (chunk or loose message) into its records, checking
//! the chunk's CRC and decompressing it.

use super::records::{self, MessageHeader};
use super::scan::{Block, BlockKind, ChannelInfo, MAX_RECORD_BYTES, SchemaInfo};
use crate::RecorderError;
use foxglove::bytes::Bytes;
use std::io::{Read, Seek, SeekFrom};
use std::ops::Range;
use std::sync::{Arc, Mutex};

/// One record found inside a block.
pub(crate) enum Item {
    Schema(Arc<SchemaInfo>),
    Channel(Arc<ChannelInfo>),
    /// A message, its payload a view into the chunk it came in (no copy per message).
    Message {
        header: MessageHeader,
        data: Bytes,
    },
}

/// Chunks claiming up to this many uncompressed bytes are decompressed in one call (a wingers chunk is
/// about 1 MiB); larger claims are streamed.
const BULK_MAX_BYTES: u64 = 64 << 20;

/// Buffers for block records, handed back when the last message viewing them is dropped, so that
/// reading a long log reuses memory already mapped instead of faulting in (and zeroing) fresh pages
/// for every chunk, which was most of the system time of reading a log of camera frames.
#[derive(Clone, Default)]
pub(crate) struct BufferPool(Arc<Mutex<Vec<Vec<u8>>>>);

/// Buffers a pool keeps at most: the chunks a reader and a check hold at once, with room to spare.
const POOL_KEEPS: usize = 24;

/// Larger buffers (a foreign log's huge chunk) are not kept.
const POOL_MAX_BUFFER_BYTES: usize = 16 << 20;

impl BufferPool {
    /// An empty buffer with room for `capacity` bytes.
    fn take(&self, capacity: usize) -> Vec<u8> {
        let mut buf = self.0.lock().ok().and_then(|mut kept| kept.pop()).unwrap_or_default();
        buf.clear();
        buf.reserve(capacity);
        buf
    }

    fn give(&self, buf: Vec<u8>) {
        if buf.capacity() > POOL_MAX_BUFFER_BYTES {
            return;
        }
        if let Ok(mut kept) = self.0.lock()
            && kept.len() < POOL_KEEPS
        {
            kept.push(buf);
        }
    }

    /// `buf` as shared bytes that come back to the pool when the last view of them is dropped.
    fn share(&self, buf: Vec<u8>) -> Bytes {
        Bytes::from_owner(Pooled { buf, pool: self.clone() })
    }
}

struct Pooled {
    buf: Vec<u8>,
    pool: BufferPool,
}

impl AsRef<[u8]> for Pooled {
    fn as_ref(&self) -> &[u8] {
        &self.buf
    }
}

impl Drop for Pooled {
    fn drop(&mut self) {
        self.pool.give(std::mem::take(&mut self.buf));
    }
}

/// Reads the block's record from `src` and returns what it holds, in order.
/// A chunk that fails its CRC or does not decompress is a `CorruptChunk`.
pub(crate) fn load_block<R: Read + Seek>(
    src: &mut R,
    path: &str,
    block: &Block,
    pool: &BufferPool,
) -> Result<Vec<Item>, RecorderError> {
    let record = read_block(src, path, block, pool)?;
    parse_block(record, path, block, pool)
}

/// Reads the block's record body from `src`: the part of [`load_block`] that needs the file.
pub(crate) fn read_block<R: Read + Seek>(
    src: &mut R,
    path: &str,
    block: &Block,
    pool: &BufferPool,
) -> Result<Vec<u8>, RecorderError> {
    let len = block.body_len as usize;
    // Read into the buffer's spare room: filling it with zeros first would only be overwritten.
    let mut record = pool.take(len);
    let at = |e| RecorderError::io(path, format!("read the record at byte {} of", block.offset), e);
    src.seek(SeekFrom::Start(block.offset + 9)).map_err(at)?;
    src.take(block.body_len).read_to_end(&mut record).map_err(at)?;
    if record.len() != len {
        return Err(at(std::io::ErrorKind::UnexpectedEof.into()));
    }
    Ok(record)
}

/// What a block's record body holds, in order: the part of [`load_block`] that needs only its bytes
/// (the CRC, zstd and the inner records), so it can run on another thread.
pub(crate) fn parse_block(
    record: Vec<u8>,
    path: &str,
    block: &Block,
    pool: &BufferPool,
) -> Result<Vec<Item>, RecorderError> {
    let corrupt = |reason: String| RecorderError::CorruptChunk {
        path: path.to_owned(),
        offset: block.offset,
        start_ns: block.start_ns,
        end_ns: block.end_ns,
        reason,
    };
    match &block.kind {
        BlockKind::Message => {
            let mut items = Vec::with_capacity(1);
            let record = pool.share(record);
            push_record(&mut items, records::op::MESSAGE, &record, 0..record.len())
                .map_err(|reason| RecorderError::BadRecord { path: path.to_owned(), offset: block.offset, reason })?;
            Ok(items)
        }
        BlockKind::Chunk { .. } => {
            let header = records::chunk(&record).map_err(|e| corrupt(format!("chunk header: {e}")))?;
            if header.uncompressed_size > MAX_RECORD_BYTES {
                return Err(corrupt(format!("claims {} uncompressed bytes", header.uncompressed_size)));
            }
            let (size, crc) = (header.uncompressed_size, header.uncompressed_crc);
            // The records are the end of the chunk record.
            let data_at = record.len() - header.records.len();
            let records = match header.compression.as_str() {
                // Stored as they are (camera frames that zstd would not shrink): a view, no copy.
                "" => pool.share(record).slice(data_at..),
                // A chunk of a sensible size is decompressed in one call straight into a buffer of the size
                // its header claims (reserved, not written, so a false claim costs no memory), which spares the
                // zeroing, regrowing and copying of a stream; a data block that would run past it fails.
                "zstd" if size <= BULK_MAX_BYTES => {
                    let mut out = pool.take(size as usize);
                    // Into the buffer's spare room (the free function would take its length, 0, as the room).
                    zstd::bulk::Decompressor::new()
                        .and_then(|mut d| d.decompress_to_buffer(&record[data_at..], &mut out))
                        .map_err(|e| corrupt(format!("zstd: {e}")))?;
                    pool.give(record);
                    pool.share(out)
                }
                // Streamed, so memory follows what the data really holds, not what the header claims.
                "zstd" => {
                    let mut out = Vec::new();
                    zstd::stream::read::Decoder::new(&record[data_at..])
                        .map(|d| d.take(size + 1))
                        .and_then(|mut d| d.read_to_end(&mut out))
                        .map_err(|e| corrupt(format!("zstd: {e}")))?;
                    Bytes::from(out)
                }
                other => {
                    return Err(corrupt(format!(
                        "compression {other:?} is not supported by wingers (it reads zstd and uncompressed chunks)"
                    )));
                }
            };
            if records.len() as u64 != size {
                return Err(corrupt(format!("decompressed to {} bytes, the header says {size}", records.len())));
            }
            if crc != 0 {
                let calculated = crc32fast::hash(&records);
                if calculated != crc {
                    return Err(corrupt(format!("CRC mismatch: saved {crc:#010x}, calculated {calculated:#010x}")));
                }
            }
            let mut items = Vec::new();
            let mut at = 0usize;
            while at < records.len() {
                if records.len() - at < 9 {
                    return Err(corrupt(format!("{} stray bytes at the end of the records", records.len() - at)));
                }
                let opcode = records[at];
                let len = u64::from_le_bytes(records[at + 1..at + 9].try_into().unwrap_or_default());
                let body_at = at + 9;
                let end = usize::try_from(len).ok().and_then(|l| body_at.checked_add(l));
                let Some(end) = end.filter(|&e| e <= records.len()) else {
                    return Err(corrupt(format!("a record inside claims {len} bytes past the chunk's end")));
                };
                push_record(&mut items, opcode, &records, body_at..end).map_err(corrupt)?;
                at = end;
            }
            Ok(items)
        }
    }
}

/// The record with `opcode` whose body is `records[body]`.
fn push_record(items: &mut Vec<Item>, opcode: u8, records: &Bytes, body: Range<usize>) -> Result<(), String> {
    let bytes = &records[body.clone()];
    // Schema, channel and message records matter to readers; indexes and the rest do not.
    match opcode {
        records::op::SCHEMA => items.push(Item::Schema(Arc::new(records::schema(bytes)?))),
        records::op::CHANNEL => items.push(Item::Channel(Arc::new(records::channel(bytes)?))),
        records::op::MESSAGE => {
            let (header, data) = records::message(bytes)?;
            // The payload is the end of the body.
            let data = records.slice(body.end - data.len()..body.end);
            items.push(Item::Message { header, data });
        }
        _ => {}
    }
    Ok(())
}
