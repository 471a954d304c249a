//! `wingers log info`: what is in a log, and how healthy it is.

use crate::AnalyzerError;
use pipeline::Message;
use recorder::{BlockKind, LogMeta, LogReader, ReadOptions, ScanEnd};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// One topic's summary.
#[derive(Debug, Clone, Serialize)]
pub struct TopicInfo {
    /// Topic name.
    pub topic: String,
    /// Schema name.
    pub schema: String,
    /// Schema encoding (`jsonschema`, `protobuf`).
    pub schema_encoding: String,
    /// Message encoding (`json`, `protobuf`).
    pub message_encoding: String,
    /// The family version on the channel, if any.
    pub version: Option<String>,
    /// Messages read.
    pub messages: u64,
    /// Payload bytes read.
    pub payload_bytes: u64,
    /// First log time, ns.
    pub first_ns: u64,
    /// Last log time, ns.
    pub last_ns: u64,
    /// Messages per second between the first and last.
    pub rate_hz: f64,
}

/// Median and tail of one latency stage from the timing topic.
#[derive(Debug, Clone, Serialize)]
pub struct LatencySummary {
    /// Stage name.
    pub stage: String,
    /// Samples.
    pub samples: u64,
    /// Median, milliseconds.
    pub median_ms: f64,
    /// 99th percentile, milliseconds.
    pub p99_ms: f64,
    /// Largest, milliseconds.
    pub max_ms: f64,
}

/// What `log info` reports.
#[derive(Debug, Clone, Serialize)]
pub struct LogInfo {
    /// The file.
    pub path: String,
    /// File size in bytes.
    pub file_bytes: u64,
    /// Whether the file ends with its footer.
    pub complete: bool,
    /// How the file ends, in words.
    pub ending: String,
    /// Header profile and library.
    pub profile: String,
    /// The library that wrote it.
    pub library: String,
    /// Log format version, wingers version, commit and seed (wingers logs only).
    pub format_version: Option<u32>,
    /// Program version.
    pub program_version: Option<String>,
    /// Git commit.
    pub git_commit: Option<String>,
    /// Seed.
    pub seed: Option<u64>,
    /// First log time, ns.
    pub start_ns: u64,
    /// Last log time, ns.
    pub end_ns: u64,
    /// End minus start, seconds.
    pub duration_s: f64,
    /// Messages read.
    pub messages: u64,
    /// Chunks in the file.
    pub chunks: u64,
    /// Compressed chunk bytes.
    pub compressed_bytes: u64,
    /// Uncompressed chunk bytes.
    pub uncompressed_bytes: u64,
    /// Uncompressed over compressed.
    pub compression_ratio: f64,
    /// Per topic, sorted by topic.
    pub topics: Vec<TopicInfo>,
    /// Latency stages found in `/timing`, sorted by stage.
    pub latency: Vec<LatencySummary>,
    /// Everything wrong with the file.
    pub warnings: Vec<String>,
}

/// Reads the whole log once and summarises it. `progress(done, total)` counts bytes.
pub fn log_info(path: impl AsRef<Path>, mut progress: impl FnMut(u64, u64)) -> Result<LogInfo, AnalyzerError> {
    let path_text = path.as_ref().display().to_string();
    let mut reader = LogReader::open(path.as_ref(), ReadOptions::default())?;
    let index = reader.index().clone();
    let meta: Option<LogMeta> = reader.meta().cloned();
    let (mut compressed, mut uncompressed, mut chunks) = (0u64, 0u64, 0u64);
    for b in &index.blocks {
        if let BlockKind::Chunk { compressed_bytes, uncompressed_bytes, .. } = &b.kind {
            compressed += compressed_bytes;
            uncompressed += uncompressed_bytes;
            chunks += 1;
        }
    }
    struct Acc {
        messages: u64,
        bytes: u64,
        first: u64,
        last: u64,
    }
    let mut per_channel: BTreeMap<u16, Acc> = BTreeMap::new();
    let mut latencies: BTreeMap<String, Vec<i64>> = BTreeMap::new();
    let mut messages = 0u64;
    let mut decode_warnings = Vec::new();
    while let Some(raw) = reader.next_raw() {
        let raw = raw?;
        messages += 1;
        if messages.is_multiple_of(4096) {
            progress(raw.block_offset, index.file_len);
        }
        let acc = per_channel.entry(raw.channel.channel_id).or_insert(Acc {
            messages: 0,
            bytes: 0,
            first: raw.log_time_ns,
            last: raw.log_time_ns,
        });
        acc.messages += 1;
        acc.bytes += raw.data.len() as u64;
        acc.first = acc.first.min(raw.log_time_ns);
        acc.last = acc.last.max(raw.log_time_ns);
        if raw.channel.topic == "/timing" {
            match reader.decode(raw) {
                Ok(Some(entry)) => {
                    if let Message::Timing(t) = entry.message {
                        for s in t.stages {
                            latencies.entry(s.stage).or_default().push(s.duration_ns.0);
                        }
                    }
                }
                Ok(None) => {}
                Err(e) => decode_warnings.push(e.to_string()),
            }
        }
    }
    progress(index.file_len, index.file_len);

    let mut topics: Vec<TopicInfo> = per_channel
        .iter()
        .filter_map(|(id, acc)| {
            let channel = reader.channels().get(id)?;
            let schema = reader.schemas().get(&channel.schema_id);
            let span_s = (acc.last - acc.first) as f64 * 1e-9;
            Some(TopicInfo {
                topic: channel.topic.clone(),
                schema: schema.map(|s| s.name.clone()).unwrap_or_default(),
                schema_encoding: schema.map(|s| s.encoding.clone()).unwrap_or_default(),
                message_encoding: channel.message_encoding.clone(),
                version: channel.metadata.get(recorder::topics::VERSION_KEY).cloned(),
                messages: acc.messages,
                payload_bytes: acc.bytes,
                first_ns: acc.first,
                last_ns: acc.last,
                rate_hz: if span_s > 0.0 { (acc.messages - 1) as f64 / span_s } else { 0.0 },
            })
        })
        .collect();
    topics.sort_by(|a, b| a.topic.cmp(&b.topic));
    let start_ns = per_channel.values().map(|a| a.first).min().unwrap_or(0);
    let end_ns = per_channel.values().map(|a| a.last).max().unwrap_or(0);
    let latency = latencies
        .into_iter()
        .map(|(stage, mut v)| {
            v.sort_unstable();
            let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize] as f64 * 1e-6;
            LatencySummary { stage, samples: v.len() as u64, median_ms: at(0.5), p99_ms: at(0.99), max_ms: at(1.0) }
        })
        .collect();
    let mut warnings: Vec<String> = reader.warnings().iter().map(|w| w.to_string()).collect();
    warnings.extend(decode_warnings);
    let ending = match &index.end {
        ScanEnd::Complete => "complete (footer and summary present)".to_owned(),
        ScanEnd::MissingEndMagic => "footer present, closing magic missing".to_owned(),
        ScanEnd::Truncated { offset, reason } => format!("truncated at byte {offset}: {reason}"),
    };
    Ok(LogInfo {
        path: path_text,
        file_bytes: index.file_len,
        complete: index.is_complete(),
        ending,
        profile: index.profile.clone(),
        library: index.library.clone(),
        format_version: meta.as_ref().map(|m| m.format_version),
        program_version: meta.as_ref().map(|m| m.program_version.clone()),
        git_commit: meta.as_ref().map(|m| m.git_commit.clone()),
        seed: meta.as_ref().map(|m| m.seed),
        start_ns,
        end_ns,
        duration_s: (end_ns - start_ns) as f64 * 1e-9,
        messages,
        chunks,
        compressed_bytes: compressed,
        uncompressed_bytes: uncompressed,
        compression_ratio: if compressed > 0 { uncompressed as f64 / compressed as f64 } else { 1.0 },
        topics,
        latency,
        warnings,
    })
}

impl std::fmt::Display for LogInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mib = |b: u64| b as f64 / (1 << 20) as f64;
        writeln!(f, "file:        {} ({:.2} MiB)", self.path, mib(self.file_bytes))?;
        writeln!(f, "state:       {}", self.ending)?;
        writeln!(f, "written by:  {} (profile {:?})", self.library, self.profile)?;
        if let (Some(v), Some(p), Some(c), Some(s)) =
            (self.format_version, &self.program_version, &self.git_commit, self.seed)
        {
            writeln!(f, "wingers:     format {v}, version {p}, commit {c}, seed {s}")?;
        }
        writeln!(
            f,
            "time:        {:.3} s, from {:.3} s to {:.3} s",
            self.duration_s,
            self.start_ns as f64 * 1e-9,
            self.end_ns as f64 * 1e-9
        )?;
        writeln!(
            f,
            "chunks:      {} ({:.2} MiB -> {:.2} MiB, ratio {:.2})",
            self.chunks,
            mib(self.uncompressed_bytes),
            mib(self.compressed_bytes),
            self.compression_ratio
        )?;
        writeln!(f, "messages:    {}", self.messages)?;
        let width = self.topics.iter().map(|t| t.topic.len()).max().unwrap_or(5).max(5);
        writeln!(f, "\n  {:width$}  {:>9}  {:>9}  {:>10}  schema", "topic", "messages", "rate Hz", "MiB")?;
        for t in &self.topics {
            let version = t.version.as_deref().map(|v| format!(" v{v}")).unwrap_or_default();
            writeln!(
                f,
                "  {:width$}  {:>9}  {:>9.2}  {:>10.3}  {} ({}, {}){version}",
                t.topic,
                t.messages,
                t.rate_hz,
                mib(t.payload_bytes),
                t.schema,
                t.schema_encoding,
                t.message_encoding
            )?;
        }
        if !self.latency.is_empty() {
            writeln!(
                f,
                "\n  {:24}  {:>8}  {:>10}  {:>10}  {:>10}",
                "latency stage", "samples", "median ms", "p99 ms", "max ms"
            )?;
            for l in &self.latency {
                writeln!(
                    f,
                    "  {:24}  {:>8}  {:>10.3}  {:>10.3}  {:>10.3}",
                    l.stage, l.samples, l.median_ms, l.p99_ms, l.max_ms
                )?;
            }
        }
        if !self.warnings.is_empty() {
            writeln!(f, "\nwarnings:")?;
            for w in &self.warnings {
                writeln!(f, "  - {w}")?;
            }
        }
        Ok(())
    }
}
