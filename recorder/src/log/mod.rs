//! The match log: one MCAP file per run (design §3).

mod block;
mod codec;
mod mcap_out;
pub mod meta;
mod reader;
mod records;
mod recover;
pub mod scan;
pub mod topics;
mod writer;

pub use meta::{LOG_FORMAT_VERSION, LogMeta};
pub use reader::{LogReader, RawMessage, ReadOptions, ReadStats, Undecoded};
pub use recover::{Cut, RecoverReport, recover};
pub use scan::{Block, BlockKind, ChannelInfo, LogIndex, ScanEnd, SchemaInfo};
pub use writer::{LogEntry, LogWriter, WriteReport, WriterOptions, thread_cpu_ns};

/// Encodes a message's payload as the log stores it (for baselines and tools).
pub fn encode_payload(message: pipeline::Message, out: &mut Vec<u8>) -> Result<(), String> {
    codec::encode(message, out)
}
