//! Everything wingers does offline over stored logs.
//!
//! [`log_info`] summarises a log (topics, schemas, counts, rates, duration,
//! compression, latency, damage) and [`export`] turns one topic into JSON
//! lines or CSV that a spreadsheet or pandas reads. Both stream through the
//! `recorder` reader, so a log of any length is read in bounded memory, and
//! both report damage instead of stopping at it. [`check_log`] re-runs the
//! pipeline over a match's recorded inputs and compares every output with the
//! recorded one; [`bless_log`] plays a golden match again after an intended change.
//! [`learn`] fits the behaviour-success policy over match logs and measures it.
//! [`report`] draws one HTML page of plots over one or more logs.
//!
//! ```
//! use pipeline::{Message, Tick, TimeNs};
//! use recorder::{LogEntry, LogMeta, LogWriter, WriterOptions};
//!
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("run.mcap");
//! let writer = LogWriter::create(&path, &LogMeta::new("0.1.0", "abc", 1), WriterOptions::default()).unwrap();
//! for tick_seq in 0..31 {
//!     let now_ns = TimeNs::from_millis(100 * tick_seq as i64);
//!     writer.write(LogEntry::at(now_ns, Message::Tick(Tick { tick_seq, now_ns }))).unwrap();
//! }
//! writer.finish().unwrap();
//!
//! let info = analyzer::log_info(&path, |_, _| {}).unwrap();
//! let ticks = info.topics.iter().find(|t| t.topic == "/tick").unwrap();
//! assert_eq!(ticks.messages, 31);
//! assert!((ticks.rate_hz - 10.0).abs() < 1e-9);
//!
//! let mut csv = Vec::new();
//! analyzer::export(&path, "/tick", analyzer::ExportFormat::Csv, &Default::default(), &mut csv).unwrap();
//! assert!(String::from_utf8(csv).unwrap().starts_with("receive_ns,capture_ns,tick_seq,now_ns\n0,0,0,0\n"));
//! ```
#![deny(missing_docs)]

mod bless;
mod check;
mod diff;
mod error;
mod export;
mod info;
pub mod learn;
mod replay;
mod report;

pub use bless::{BlessReport, bless_log, diff_logs};
pub use check::{CheckOptions, CheckReport, StageCpu, check_log, check_logs, log_span_ns, median, parse_config_edit};
pub use diff::{Divergence, FieldDiff, Tolerances, TopicCheck, family_key, first_difference};
pub use error::AnalyzerError;
pub use export::{ExportFormat, ExportOptions, ExportReport, export};
pub use info::{LatencySummary, LogInfo, TopicInfo, log_info};
pub use replay::{ReplayOptions, ReplayReport, replay};
pub use report::{ReportSummary, ReportedLog, report};
