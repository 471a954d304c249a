//! Bounds-checked parsing of the MCAP records a reader needs.
//!
//! Every length in a record is checked against the bytes that are really
//! there before anything is allocated: a corrupt or hostile file claiming a
//! 2 GB string gets an error, not an allocation (the `mcap` crate's own
//! parser allocates first, which fuzzing found).

use super::scan::{ChannelInfo, SchemaInfo};

/// The record opcodes of the MCAP specification that wingers reads or writes.
pub(crate) mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const STATISTICS: u8 = 0x0b;
    pub const METADATA: u8 = 0x0c;
    pub const METADATA_INDEX: u8 = 0x0d;
    pub const SUMMARY_OFFSET: u8 = 0x0e;
    pub const DATA_END: u8 = 0x0f;
}

/// The 8 bytes that open and close every MCAP file.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
use std::collections::BTreeMap;

/// A read position in one record body.
pub(crate) struct Fields<'a> {
    buf: &'a [u8],
    at: usize,
}

impl<'a> Fields<'a> {
    pub(crate) fn new(buf: &'a [u8]) -> Fields<'a> {
        Fields { buf, at: 0 }
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let end =
            self.at.checked_add(n).filter(|&e| e <= self.buf.len()).ok_or_else(|| {
                format!("{what} needs {n} bytes at byte {} of a {}-byte record", self.at, self.buf.len())
            })?;
        let out = &self.buf[self.at..end];
        self.at = end;
        Ok(out)
    }

    pub(crate) fn u16(&mut self, what: &str) -> Result<u16, String> {
        Ok(u16::from_le_bytes(self.take(2, what)?.try_into().unwrap_or_default()))
    }

    pub(crate) fn u32(&mut self, what: &str) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.take(4, what)?.try_into().unwrap_or_default()))
    }

    pub(crate) fn u64(&mut self, what: &str) -> Result<u64, String> {
        Ok(u64::from_le_bytes(self.take(8, what)?.try_into().unwrap_or_default()))
    }

    pub(crate) fn str(&mut self, what: &str) -> Result<String, String> {
        let len = self.u32(what)? as usize;
        let bytes = self.take(len, what)?;
        String::from_utf8(bytes.to_vec()).map_err(|_| format!("{what} is not UTF-8"))
    }

    pub(crate) fn bytes32(&mut self, what: &str) -> Result<&'a [u8], String> {
        let len = self.u32(what)? as usize;
        self.take(len, what)
    }

    pub(crate) fn bytes64(&mut self, what: &str) -> Result<&'a [u8], String> {
        let len = usize::try_from(self.u64(what)?).map_err(|_| format!("{what} is too long"))?;
        self.take(len, what)
    }

    pub(crate) fn string_map(&mut self, what: &str) -> Result<BTreeMap<String, String>, String> {
        let mut inner = Fields::new(self.bytes32(what)?);
        let mut map = BTreeMap::new();
        while inner.at < inner.buf.len() {
            let k = inner.str(what)?;
            let v = inner.str(what)?;
            map.insert(k, v);
        }
        Ok(map)
    }

    pub(crate) fn rest(&mut self) -> &'a [u8] {
        let out = &self.buf[self.at..];
        self.at = self.buf.len();
        out
    }
}

/// Header: profile and library.
pub(crate) fn header(body: &[u8]) -> Result<(String, String), String> {
    let mut f = Fields::new(body);
    Ok((f.str("header profile")?, f.str("header library")?))
}

/// Schema record.
pub(crate) fn schema(body: &[u8]) -> Result<SchemaInfo, String> {
    let mut f = Fields::new(body);
    Ok(SchemaInfo {
        schema_id: f.u16("schema id")?,
        name: f.str("schema name")?,
        encoding: f.str("schema encoding")?,
        data: f.bytes32("schema data")?.to_vec(),
    })
}

/// Channel record.
pub(crate) fn channel(body: &[u8]) -> Result<ChannelInfo, String> {
    let mut f = Fields::new(body);
    Ok(ChannelInfo {
        channel_id: f.u16("channel id")?,
        schema_id: f.u16("channel schema id")?,
        topic: f.str("channel topic")?,
        message_encoding: f.str("channel message encoding")?,
        metadata: f.string_map("channel metadata")?,
    })
}

/// Metadata record: name and map.
pub(crate) fn metadata(body: &[u8]) -> Result<(String, BTreeMap<String, String>), String> {
    let mut f = Fields::new(body);
    Ok((f.str("metadata name")?, f.string_map("metadata map")?))
}

/// The fixed part of a message record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct MessageHeader {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time_ns: u64,
    pub publish_time_ns: u64,
}

/// Message record: header and payload.
pub(crate) fn message(body: &[u8]) -> Result<(MessageHeader, &[u8]), String> {
    let mut f = Fields::new(body);
    let header = MessageHeader {
        channel_id: f.u16("message channel id")?,
        sequence: f.u32("message sequence")?,
        log_time_ns: f.u64("message log time")?,
        publish_time_ns: f.u64("message publish time")?,
    };
    Ok((header, f.rest()))
}

/// The fields of a chunk record that loading it needs, and its records.
pub(crate) struct ChunkRecord<'a> {
    pub uncompressed_size: u64,
    pub uncompressed_crc: u32,
    pub compression: String,
    pub records: &'a [u8],
}

/// Chunk record; the records must fill the rest of the body exactly.
pub(crate) fn chunk(body: &[u8]) -> Result<ChunkRecord<'_>, String> {
    let mut f = Fields::new(body);
    // The time range was read by the scan already.
    f.u64("chunk start time")?;
    f.u64("chunk end time")?;
    let out = ChunkRecord {
        uncompressed_size: f.u64("chunk uncompressed size")?,
        uncompressed_crc: f.u32("chunk CRC")?,
        compression: f.str("chunk compression")?,
        records: f.bytes64("chunk records")?,
    };
    if !f.rest().is_empty() {
        return Err("bytes after the chunk's records".into());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression (found by fuzzing): a metadata record whose string claims
    /// 2.6 GB made the `mcap` parser allocate it. Here it is an error.
    #[test]
    fn huge_claimed_string_is_an_error_not_an_allocation() {
        let mut body = Vec::new();
        body.extend_from_slice(&4u32.to_le_bytes());
        body.extend_from_slice(b"name");
        body.extend_from_slice(&2_675_754_289u32.to_le_bytes());
        body.extend_from_slice(b"tiny");
        let err = metadata(&body).unwrap_err();
        assert!(err.contains("needs 2675754289 bytes"), "{err}");
    }

    #[test]
    fn records_parse_and_reject_short_bodies() {
        let mut body = Vec::new();
        body.extend_from_slice(&7u16.to_le_bytes());
        body.extend_from_slice(&3u32.to_le_bytes());
        body.extend_from_slice(&10u64.to_le_bytes());
        body.extend_from_slice(&9u64.to_le_bytes());
        body.extend_from_slice(b"payload");
        let (h, data) = message(&body).unwrap();
        assert_eq!((h.channel_id, h.sequence, h.log_time_ns, h.publish_time_ns, data), (7, 3, 10, 9, &b"payload"[..]));
        assert!(message(&body[..10]).unwrap_err().contains("message log time"));
        assert!(chunk(&body).is_err());
    }
}
