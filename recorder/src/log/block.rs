//! Loading one block (chunk or loose message) into its records, checking
//! the chunk's CRC and decompressing it.

use super::records::{self, MessageHeader};
use super::scan::{Block, BlockKind, ChannelInfo, MAX_RECORD_BYTES, SchemaInfo};
use crate::RecorderError;
use foxglove::bytes::Bytes;
use std::io::{Read, Seek, SeekFrom};
use std::ops::Range;
use std::sync::Arc;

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

/// Reads the block's record from `src` and returns what it holds, in order.
/// A chunk that fails its CRC or does not decompress is a `CorruptChunk`.
pub(crate) fn load_block<R: Read + Seek>(src: &mut R, path: &str, block: &Block) -> Result<Vec<Item>, RecorderError> {
    let record = read_block(src, path, block)?;
    parse_block(&record, path, block)
}

/// Reads the block's record body from `src`: the part of [`load_block`] that needs the file.
pub(crate) fn read_block<R: Read + Seek>(src: &mut R, path: &str, block: &Block) -> Result<Vec<u8>, RecorderError> {
    let mut record = vec![0u8; block.body_len as usize];
    src.seek(SeekFrom::Start(block.offset + 9))
        .and_then(|_| src.read_exact(&mut record))
        .map_err(|e| RecorderError::io(path, format!("read the record at byte {} of", block.offset), e))?;
    Ok(record)
}

/// What a block's record body holds, in order: the part of [`load_block`] that needs only its bytes
/// (the CRC, zstd and the inner records), so it can run on another thread.
pub(crate) fn parse_block(record: &[u8], path: &str, block: &Block) -> Result<Vec<Item>, RecorderError> {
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
            let record = Bytes::copy_from_slice(record);
            push_record(&mut items, records::op::MESSAGE, &record, 0..record.len())
                .map_err(|reason| RecorderError::BadRecord { path: path.to_owned(), offset: block.offset, reason })?;
            Ok(items)
        }
        BlockKind::Chunk { .. } => {
            let header = records::chunk(record).map_err(|e| corrupt(format!("chunk header: {e}")))?;
            let data = header.records;
            if header.uncompressed_size > MAX_RECORD_BYTES {
                return Err(corrupt(format!("claims {} uncompressed bytes", header.uncompressed_size)));
            }
            let records = match header.compression.as_str() {
                "" => data.to_vec(),
                // A chunk of a sensible size is decompressed in one call straight into a buffer of the size
                // its header claims (reserved, not written, so a false claim costs no memory), which spares the
                // zeroing, regrowing and copying of a stream; a data block that would run past it fails.
                "zstd" if header.uncompressed_size <= BULK_MAX_BYTES => {
                    zstd::bulk::decompress(data, header.uncompressed_size as usize)
                        .map_err(|e| corrupt(format!("zstd: {e}")))?
                }
                // Streamed, so memory follows what the data really holds, not what the header claims.
                "zstd" => {
                    let mut out = Vec::new();
                    zstd::stream::read::Decoder::new(data)
                        .map(|d| d.take(header.uncompressed_size + 1))
                        .and_then(|mut d| d.read_to_end(&mut out))
                        .map_err(|e| corrupt(format!("zstd: {e}")))?;
                    out
                }
                other => {
                    return Err(corrupt(format!("compression {other:?} is not supported by wingers (it writes zstd)")));
                }
            };
            if records.len() as u64 != header.uncompressed_size {
                return Err(corrupt(format!(
                    "decompressed to {} bytes, the header says {}",
                    records.len(),
                    header.uncompressed_size
                )));
            }
            if header.uncompressed_crc != 0 {
                let calculated = crc32fast::hash(&records);
                if calculated != header.uncompressed_crc {
                    return Err(corrupt(format!(
                        "CRC mismatch: saved {:#010x}, calculated {calculated:#010x}",
                        header.uncompressed_crc
                    )));
                }
            }
            let records = Bytes::from(records);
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
