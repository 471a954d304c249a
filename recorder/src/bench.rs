//! `wingers bench recorder`: how fast the log takes a match's worth of data.
//!
//! Three writers take the same pre-built stream (2 cameras × 60 fps frames
//! plus every structured family at match rate) into real files, in turn,
//! several times: the wingers writer (its thread, queue, encoding and
//! channel handling included), the bare `mcap` writer with the same options
//! on the same encoded payloads, and a plain buffered `std::fs::File`
//! writing the payloads uncompressed. Files are written without fsync, so
//! the figures are of the writers, not of the disk.

use crate::sample::{SampleSpec, SampleStream};
use crate::{LogEntry, LogMeta, LogWriter, RecorderError, WriterOptions, encode_payload, topics};
use pipeline::{Message, TimeNs};
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::time::Instant;

/// What to measure.
#[derive(Debug, Clone)]
pub struct RecorderBenchSpec {
    /// Seconds of match per repetition.
    pub seconds: u32,
    /// Repetitions of each writer; medians are reported.
    pub repetitions: u32,
    /// Frame width.
    pub width_px: u32,
    /// Frame height.
    pub height_px: u32,
    /// Writer settings (the bare writer uses the same).
    pub writer: WriterOptions,
}

impl Default for RecorderBenchSpec {
    fn default() -> Self {
        RecorderBenchSpec {
            seconds: 4,
            repetitions: 5,
            width_px: 640,
            height_px: 480,
            writer: WriterOptions::default(),
        }
    }
}

/// One writer's medians.
#[derive(Debug, Clone, Serialize)]
pub struct WriterFigures {
    /// Median wall time per repetition, seconds.
    pub median_s: f64,
    /// Frame pixel bytes per second at the median, MB/s (10^6 bytes).
    pub frame_mb_per_s: f64,
    /// All payload bytes per second at the median, MB/s.
    pub payload_mb_per_s: f64,
    /// File size, bytes.
    pub file_bytes: u64,
    /// Median CPU time of the writing thread over wall time (1.0 = one core busy).
    pub writer_cpu_share: f64,
    /// Median CPU time of every thread the writer uses (writing, compressing, file) over wall time.
    pub total_cpu_share: f64,
}

/// The benchmark's result.
#[derive(Debug, Clone, Serialize)]
pub struct RecorderBenchReport {
    /// Frames per repetition.
    pub frames: u64,
    /// Messages per repetition.
    pub messages: u64,
    /// Frame pixel bytes per repetition.
    pub frame_bytes: u64,
    /// Payload bytes per repetition.
    pub payload_bytes: u64,
    /// Repetitions.
    pub repetitions: u32,
    /// zstd level used.
    pub zstd_level: i32,
    /// Our writer's zstd level for chunks mostly of frames (stored raw where zstd saves under 3 %).
    pub frame_zstd_level: i32,
    /// Compression workers (zstd threads for the bare writer).
    pub compression_workers: usize,
    /// The wingers writer.
    pub wingers: WriterFigures,
    /// The bare mcap writer, same options.
    pub bare_mcap: WriterFigures,
    /// Plain file, uncompressed.
    pub plain_file: WriterFigures,
    /// wingers throughput over the bare writer's.
    pub ratio_vs_bare_mcap: f64,
    /// wingers throughput over the plain file's.
    pub ratio_vs_plain_file: f64,
    /// Payload bytes over wingers file bytes.
    pub compression_ratio: f64,
    /// Messages `try_write` would have dropped (the bench uses blocking writes).
    pub dropped: u64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Runs the benchmark, writing its files into `dir`. `progress(done, total)` counts runs.
pub fn bench_recorder(
    spec: &RecorderBenchSpec,
    dir: &Path,
    mut progress: impl FnMut(u64, u64),
) -> Result<RecorderBenchReport, RecorderError> {
    if spec.repetitions == 0 || spec.seconds == 0 {
        return Err(RecorderError::Config {
            path: "bench recorder".into(),
            reason: "give at least one second and one repetition".into(),
        });
    }
    spec.writer.validate("bench recorder")?;
    let stream: Vec<LogEntry> = SampleStream::new(SampleSpec {
        width_px: spec.width_px,
        height_px: spec.height_px,
        duration: Some(TimeNs::from_secs(i64::from(spec.seconds))),
        ..Default::default()
    })
    .collect();
    let frames = stream.iter().filter(|e| matches!(e.message, Message::CameraFrame(_))).count() as u64;
    let frame_bytes: u64 = stream
        .iter()
        .map(|e| match &e.message {
            Message::CameraFrame(f) => f.data.len() as u64,
            _ => 0,
        })
        .sum();
    // Encoded payloads for the two baselines, made once, outside any timing.
    let mut encoded: Vec<(String, u64, u64, u32, Vec<u8>)> = Vec::with_capacity(stream.len());
    for e in &stream {
        let mut buf = Vec::new();
        let sequence = match &e.message {
            Message::CameraFrame(f) => f.frame_seq,
            _ => 0,
        };
        encode_payload(e.message.clone(), &mut buf).map_err(|reason| RecorderError::BadRecord {
            path: "bench".into(),
            offset: 0,
            reason,
        })?;
        encoded.push((
            topics::topic_of(&e.message),
            e.receive_ns.as_mcap_ns(),
            e.capture_ns.as_mcap_ns(),
            sequence,
            buf,
        ));
    }
    let payload_bytes: u64 = encoded.iter().map(|e| e.4.len() as u64).sum();

    let total = u64::from(spec.repetitions) * 3;
    let mut done = 0;
    let (mut w_s, mut w_cpu, mut w_all, mut b_s, mut b_cpu, mut p_s, mut p_cpu) =
        (vec![], vec![], vec![], vec![], vec![], vec![], vec![]);
    let (mut w_bytes, mut b_bytes, mut p_bytes, mut dropped) = (0, 0, 0, 0);
    let options = WriterOptions { sync_on_finish: false, ..spec.writer.clone() };
    for rep in 0..spec.repetitions {
        // wingers writer.
        let input = stream.clone();
        let path = dir.join(format!("wingers-{rep}.mcap"));
        let start = Instant::now();
        let writer = LogWriter::create(&path, &LogMeta::new(env!("CARGO_PKG_VERSION"), "bench", 0), options.clone())?;
        for e in input {
            writer.write(e)?;
        }
        let report = writer.finish()?;
        let secs = start.elapsed().as_secs_f64();
        w_s.push(secs);
        w_cpu.push(report.writer_cpu_ns as f64 * 1e-9 / secs);
        w_all.push((report.writer_cpu_ns + report.helper_cpu_ns) as f64 * 1e-9 / secs);
        w_bytes = report.file_bytes;
        dropped += report.dropped;
        std::fs::remove_file(&path).ok();
        done += 1;
        progress(done, total);

        // Bare mcap writer, same options, same payloads, on this thread.
        let path = dir.join(format!("bare-{rep}.mcap"));
        let mcap_err = |source| RecorderError::Mcap { path: path.display().to_string(), source };
        let start = Instant::now();
        let cpu0 = crate::thread_cpu_ns();
        let file =
            std::fs::File::create(&path).map_err(|e| RecorderError::io(&path.display().to_string(), "create", e))?;
        let mut w = options.mcap_options().create(BufWriter::with_capacity(4 << 20, file)).map_err(mcap_err)?;
        let mut channels: BTreeMap<&str, u16> = BTreeMap::new();
        let mut seq: u32 = 0;
        for (topic, log_time, publish_time, sequence, data) in &encoded {
            let channel_id = match channels.get(topic.as_str()) {
                Some(&id) => id,
                None => {
                    let schema = w.add_schema(topic, "jsonschema", b"{}").map_err(mcap_err)?;
                    let id = w.add_channel(schema, topic, "json", &BTreeMap::new()).map_err(mcap_err)?;
                    channels.insert(topic, id);
                    id
                }
            };
            seq = seq.wrapping_add(1);
            let header = mcap::records::MessageHeader {
                channel_id,
                sequence: if *sequence == 0 { seq } else { *sequence },
                log_time: *log_time,
                publish_time: *publish_time,
            };
            w.write_to_known_channel(&header, data).map_err(mcap_err)?;
        }
        w.finish().map_err(mcap_err)?;
        let file = w
            .into_inner()
            .into_inner()
            .map_err(|e| RecorderError::io(&path.display().to_string(), "flush", e.into_error()))?;
        let secs = start.elapsed().as_secs_f64();
        b_cpu.push((crate::thread_cpu_ns() - cpu0) as f64 * 1e-9 / secs);
        b_s.push(secs);
        b_bytes = file.metadata().map(|m| m.len()).unwrap_or(0);
        drop(file);
        std::fs::remove_file(&path).ok();
        done += 1;
        progress(done, total);

        // Plain file, uncompressed payloads.
        let path = dir.join(format!("plain-{rep}.bin"));
        let start = Instant::now();
        let cpu0 = crate::thread_cpu_ns();
        let file =
            std::fs::File::create(&path).map_err(|e| RecorderError::io(&path.display().to_string(), "create", e))?;
        let mut out = BufWriter::with_capacity(4 << 20, file);
        for (_, _, _, _, data) in &encoded {
            out.write_all(data).map_err(|e| RecorderError::io(&path.display().to_string(), "write", e))?;
        }
        let file =
            out.into_inner().map_err(|e| RecorderError::io(&path.display().to_string(), "flush", e.into_error()))?;
        let secs = start.elapsed().as_secs_f64();
        p_cpu.push((crate::thread_cpu_ns() - cpu0) as f64 * 1e-9 / secs);
        p_s.push(secs);
        p_bytes = file.metadata().map(|m| m.len()).unwrap_or(0);
        drop(file);
        std::fs::remove_file(&path).ok();
        done += 1;
        progress(done, total);
    }
    let figures = |secs: Vec<f64>, cpu: Vec<f64>, all: Vec<f64>, file_bytes: u64| {
        let median_s = median(secs);
        WriterFigures {
            median_s,
            frame_mb_per_s: frame_bytes as f64 / median_s / 1e6,
            payload_mb_per_s: payload_bytes as f64 / median_s / 1e6,
            file_bytes,
            writer_cpu_share: median(cpu),
            total_cpu_share: median(all),
        }
    };
    let wingers = figures(w_s, w_cpu, w_all, w_bytes);
    // The bare writer's zstd threads are not visible from here: its total is its own thread.
    let bare_mcap = figures(b_s, b_cpu.clone(), b_cpu, b_bytes);
    let plain_file = figures(p_s, p_cpu.clone(), p_cpu, p_bytes);
    Ok(RecorderBenchReport {
        frames,
        messages: stream.len() as u64,
        frame_bytes,
        payload_bytes,
        repetitions: spec.repetitions,
        zstd_level: options.zstd_level,
        frame_zstd_level: options.frame_zstd_level,
        compression_workers: options.compression_workers,
        ratio_vs_bare_mcap: bare_mcap.median_s / wingers.median_s,
        ratio_vs_plain_file: plain_file.median_s / wingers.median_s,
        compression_ratio: payload_bytes as f64 / w_bytes.max(1) as f64,
        wingers,
        bare_mcap,
        plain_file,
        dropped,
    })
}

impl std::fmt::Display for RecorderBenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "recorder bench: {} messages per run ({} frames, {:.1} MB of pixels, {:.1} MB payload), {} runs each, zstd level {} (ours: {} for frame chunks), {} compression threads",
            self.messages,
            self.frames,
            self.frame_bytes as f64 / 1e6,
            self.payload_bytes as f64 / 1e6,
            self.repetitions,
            self.zstd_level,
            self.frame_zstd_level,
            self.compression_workers
        )?;
        writeln!(
            f,
            "  {:12} {:>10} {:>12} {:>12} {:>10} {:>11} {:>10}",
            "writer", "median s", "frames MB/s", "payload MB/s", "file MB", "thread cpu", "all cpu"
        )?;
        for (name, w) in [("wingers", &self.wingers), ("bare mcap", &self.bare_mcap), ("plain file", &self.plain_file)]
        {
            writeln!(
                f,
                "  {:12} {:>10.4} {:>12.1} {:>12.1} {:>10.1} {:>11.2} {:>10.2}",
                name,
                w.median_s,
                w.frame_mb_per_s,
                w.payload_mb_per_s,
                w.file_bytes as f64 / 1e6,
                w.writer_cpu_share,
                w.total_cpu_share
            )?;
        }
        writeln!(
            f,
            "  wingers / bare mcap: {:.3}x   wingers / plain file: {:.3}x   compression ratio {:.2}   drops {}",
            self.ratio_vs_bare_mcap, self.ratio_vs_plain_file, self.compression_ratio, self.dropped
        )
    }
}
