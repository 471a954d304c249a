//! The live rig and the log of wingers.
//!
//! [`LogWriter`] records every message of a run into one MCAP file (zstd
//! chunks, written on its own thread behind a bounded queue); [`LogReader`]
//! streams them back in log-time order, typed, in bounded memory, reading a
//! truncated or damaged file up to what is intact; [`recover`] rewrites such
//! a file into a complete, indexed one. Camera frames are stored as
//! `foxglove.RawImage` so Foxglove and Lichtblick show the video; every other
//! family is JSON with a JSON Schema per channel.
//!
//! ```
//! use pipeline::{Message, Tick, TimeNs};
//! use recorder::{LogEntry, LogMeta, LogReader, LogWriter, ReadOptions, WriterOptions};
//!
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("run.mcap");
//! let writer = LogWriter::create(&path, &LogMeta::new("0.1.0", "abc", 7), WriterOptions::default()).unwrap();
//! for tick_seq in 0..3 {
//!     let now_ns = TimeNs::from_millis(33 * tick_seq as i64);
//!     writer.write(LogEntry::at(now_ns, Message::Tick(Tick { tick_seq, now_ns }))).unwrap();
//! }
//! let report = writer.finish().unwrap();
//! assert_eq!(report.messages(), 3);
//!
//! let reader = LogReader::open(&path, ReadOptions::default()).unwrap();
//! assert_eq!(reader.meta().unwrap().seed, 7);
//! let ticks: Vec<_> = reader.map(|e| e.unwrap().receive_ns).collect();
//! assert_eq!(ticks, [TimeNs(0), TimeNs::from_millis(33), TimeNs::from_millis(66)]);
//! ```
#![deny(missing_docs)]

pub mod bench;
pub mod calibration;
pub mod camera;
mod error;
pub mod live;
mod log;
pub mod pipeline_bench;
pub mod planner_bench;
pub mod play;
pub mod radio;
pub mod sample;
pub mod sim;
pub mod viz;

pub use error::RecorderError;
/// Topic names, schemas and channel metadata of each message family.
pub use log::topics;
pub use log::{
    Block, BlockKind, ChannelInfo, Cut, LOG_FORMAT_VERSION, LogEntry, LogIndex, LogMeta, LogReader, LogWriter,
    RawMessage, ReadOptions, ReadStats, RecoverReport, ScanEnd, SchemaInfo, Undecoded, WriteReport, WriterOptions,
    encode_payload, recover, thread_cpu_ns,
};
