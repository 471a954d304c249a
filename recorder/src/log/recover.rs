//! `log recover`: rewrite a truncated or damaged log into a valid, indexed one.

use super::block::{BufferPool, Item, load_block};
use super::scan::{ChannelInfo, ScanEnd, SchemaInfo, scan};
use super::writer::WriterOptions;
use crate::RecorderError;
use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::path::Path;
use std::sync::Arc;

/// Where a damaged input stops being readable.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Cut {
    /// First byte that is not part of a complete record.
    pub offset: u64,
    /// What is wrong there.
    pub reason: String,
}

/// What a recovery kept and what it could not.
#[derive(Debug, Default)]
pub struct RecoverReport {
    /// Chunks (and loose messages) copied.
    pub blocks_kept: u64,
    /// Chunks that were corrupt and left out.
    pub blocks_lost: u64,
    /// Messages copied, per topic.
    pub messages_by_topic: BTreeMap<String, u64>,
    /// Log time of the latest message kept.
    pub last_log_time_ns: Option<u64>,
    /// Where the input stopped being readable, if it did.
    pub cut: Option<Cut>,
    /// Input bytes after the cut that could not be used.
    pub bytes_lost: u64,
    /// Everything skipped, with where and why.
    pub warnings: Vec<RecorderError>,
}

impl RecoverReport {
    /// Messages copied.
    pub fn messages(&self) -> u64 {
        self.messages_by_topic.values().sum()
    }
}

/// Copies every intact chunk of `input` into a new, complete log at `output`,
/// keeping channel ids, sequences and times, and re-indexing it.
pub fn recover(
    input: impl AsRef<Path>,
    output: impl AsRef<Path>,
    mut progress: impl FnMut(u64, u64),
) -> Result<RecoverReport, RecorderError> {
    let in_name = input.as_ref().display().to_string();
    let out_name = output.as_ref().display().to_string();
    if let (Ok(a), Ok(b)) = (input.as_ref().canonicalize(), output.as_ref().canonicalize())
        && a == b
    {
        return Err(RecorderError::SameFile { path: in_name });
    }
    let file = File::open(&input).map_err(|e| RecorderError::io(&in_name, "open", e))?;
    let mut src = BufReader::with_capacity(1 << 20, file);
    let index = scan(&mut src, &in_name)?;

    let out = File::create(&output).map_err(|e| RecorderError::io(&out_name, "create", e))?;
    let mcap_err = |source| RecorderError::Mcap { path: out_name.clone(), source };
    let options = WriterOptions::default().mcap_options();
    let options = if index.profile.is_empty() { options } else { options.profile(index.profile.clone()) };
    let mut writer = options.create(BufWriter::with_capacity(4 << 20, out)).map_err(mcap_err)?;
    for m in &index.metadata {
        writer.write_metadata(m).map_err(mcap_err)?;
    }

    let mut report = RecoverReport::default();
    if let ScanEnd::Truncated { offset, reason } = &index.end {
        report.bytes_lost = index.file_len.saturating_sub(*offset);
        report.cut = Some(Cut { offset: *offset, reason: reason.clone() });
    }
    let mut schemas_known: BTreeSet<u16> = BTreeSet::new();
    let mut channels: BTreeMap<u16, String> = BTreeMap::new();
    for s in index.schemas.values() {
        add_schema(&mut writer, &mut schemas_known, s).map_err(mcap_err)?;
    }
    let mut pending: Vec<Arc<ChannelInfo>> = index.channels.values().cloned().collect();

    let total = index.blocks.len() as u64;
    let mut warned = BTreeSet::new();
    let pool = BufferPool::default();
    for (i, block) in index.blocks.iter().enumerate() {
        progress(i as u64, total);
        let items = match load_block(&mut src, &in_name, block, &pool) {
            Ok(items) => items,
            Err(e @ (RecorderError::CorruptChunk { .. } | RecorderError::BadRecord { .. })) => {
                report.blocks_lost += 1;
                report.warnings.push(e);
                continue;
            }
            Err(e) => return Err(e),
        };
        report.blocks_kept += 1;
        for item in items {
            match item {
                Item::Schema(s) => add_schema(&mut writer, &mut schemas_known, &s).map_err(mcap_err)?,
                Item::Channel(c) => pending.push(c),
                Item::Message { header, data } => {
                    if !channels.contains_key(&header.channel_id)
                        && let Some(at) = pending.iter().position(|c| c.channel_id == header.channel_id)
                    {
                        let c = pending.remove(at);
                        if c.schema_id == 0 || schemas_known.contains(&c.schema_id) {
                            writer
                                .add_channel_with_id(
                                    c.channel_id,
                                    c.schema_id,
                                    &c.topic,
                                    &c.message_encoding,
                                    &c.metadata,
                                )
                                .map_err(mcap_err)?;
                            channels.insert(c.channel_id, c.topic.clone());
                        }
                    }
                    let Some(topic) = channels.get(&header.channel_id) else {
                        if warned.insert(header.channel_id) {
                            report.warnings.push(RecorderError::UnknownChannel {
                                path: in_name.clone(),
                                offset: block.offset,
                                channel_id: header.channel_id,
                            });
                        }
                        continue;
                    };
                    let mcap_header = mcap::records::MessageHeader {
                        channel_id: header.channel_id,
                        sequence: header.sequence,
                        log_time: header.log_time_ns,
                        publish_time: header.publish_time_ns,
                    };
                    writer.write_to_known_channel(&mcap_header, &data).map_err(mcap_err)?;
                    *report.messages_by_topic.entry(topic.clone()).or_insert(0) += 1;
                    report.last_log_time_ns =
                        Some(report.last_log_time_ns.map_or(header.log_time_ns, |t| t.max(header.log_time_ns)));
                }
            }
        }
    }
    progress(total, total);
    writer.finish().map_err(mcap_err)?;
    let file = writer.into_inner().into_inner().map_err(|e| RecorderError::io(&out_name, "flush", e.into_error()))?;
    file.sync_data().map_err(|e| RecorderError::io(&out_name, "sync", e))?;
    Ok(report)
}

fn add_schema<W: std::io::Write + std::io::Seek>(
    writer: &mut mcap::Writer<W>,
    known: &mut BTreeSet<u16>,
    schema: &SchemaInfo,
) -> Result<(), mcap::McapError> {
    if schema.schema_id != 0 && known.insert(schema.schema_id) {
        writer.add_schema_with_id(schema.schema_id, &schema.name, &schema.encoding, &schema.data)?;
    }
    Ok(())
}
