//! `wingers replay`: a stored match streamed to rerun through the same mapping as live play
//! ([`recorder::viz::Viz`]), paced at its own speed, faster, or as fast as the viewer takes it.
//! A second log (`check --write`'s new outputs) can go beside the first, under its own entities.

use crate::AnalyzerError;
use pipeline::TimeNs;
use recorder::topics::camera_of_topic;
use recorder::viz::{RerunTarget, Viz, VizSetup};
use recorder::{LogEntry, LogReader, ReadOptions, RecorderError};
use std::collections::BTreeSet;
use std::iter::Peekable;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// What to replay and how fast.
#[derive(Debug, Clone, Default)]
pub struct ReplayOptions {
    /// From this log time on.
    pub from_ns: Option<TimeNs>,
    /// Up to this log time.
    pub to_ns: Option<TimeNs>,
    /// Match seconds per wall second; `None`: as fast as the viewer takes it.
    pub speed: Option<f64>,
    /// Only these topics (exact names, as `wingers log info` lists them); empty for all.
    pub topics: Vec<String>,
    /// A second log shown beside the first, under the entity prefix `beside/`.
    pub beside: Option<PathBuf>,
}

/// What a replay sent.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct ReplayReport {
    /// The log replayed.
    pub log: String,
    /// Where the stream went.
    pub target: String,
    /// Entries sent from the log (and from the log beside it).
    pub entries: u64,
    /// Entries sent from the log beside it.
    pub beside_entries: u64,
    /// The log time span replayed, seconds.
    pub match_time_s: f64,
    /// Wall time taken, seconds.
    pub wall_s: f64,
    /// Damage met on the way (the replay goes on past it).
    pub warnings: Vec<String>,
}

type Reader = Peekable<LogReader<std::io::BufReader<std::fs::File>>>;

fn open(path: &Path, options: &ReplayOptions) -> Result<(Reader, VizSetup), AnalyzerError> {
    let probe = LogReader::open(path, ReadOptions::default())?;
    let known: BTreeSet<String> = probe.index().channels.values().map(|c| c.topic.clone()).collect();
    for topic in &options.topics {
        if !known.contains(topic) {
            return Err(AnalyzerError::NoSuchTopic {
                path: path.display().to_string(),
                topic: topic.clone(),
                known: known.iter().cloned().collect::<Vec<_>>().join(", "),
            });
        }
    }
    let mut setup = probe.meta().map(VizSetup::from_meta).unwrap_or_default();
    if setup.camera_ids.is_empty() {
        setup.camera_ids =
            known.iter().filter_map(|t| camera_of_topic(t)).collect::<BTreeSet<_>>().into_iter().collect();
    }
    let topics = (!options.topics.is_empty()).then(|| options.topics.iter().cloned().collect());
    let reader = LogReader::open(path, ReadOptions { topics, start_ns: options.from_ns, end_ns: options.to_ns })?;
    Ok((reader.peekable(), setup))
}

/// Streams `log` to `target` (resolved against the log when `auto`).
pub fn replay(log: &Path, target: &RerunTarget, options: &ReplayOptions) -> Result<ReplayReport, AnalyzerError> {
    if let Some(speed) = options.speed
        && !(speed.is_finite() && speed > 0.0)
    {
        return Err(AnalyzerError::Metadata {
            path: log.display().to_string(),
            reason: format!("--speed {speed}: give a positive factor, e.g. 1 or 4, or --max"),
        });
    }
    let target = target.resolve(log);
    let (mut main, setup) = open(log, options)?;
    let name = log.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "replay".into());
    let Some(mut viz) = Viz::open(&target, &name, setup)? else {
        return Err(AnalyzerError::Metadata {
            path: log.display().to_string(),
            reason: "--rerun off leaves a replay nowhere to go: give spawn, connect or save=FILE.rrd".into(),
        });
    };
    let mut beside = match &options.beside {
        Some(path) => {
            let (reader, setup) = open(path, options)?;
            Some((reader, viz.beside("beside", setup)?))
        }
        None => None,
    };
    let mut report = ReplayReport { log: log.display().to_string(), target: target.to_string(), ..Default::default() };
    let wall = Instant::now();
    let mut first_ns: Option<TimeNs> = None;
    let mut last_ns = TimeNs::ZERO;
    let warn = |e: RecorderError, report: &mut ReplayReport| -> Result<(), AnalyzerError> {
        match e {
            // A damaged message is reported and passed over, as everywhere else a log is read.
            e @ RecorderError::Decode { .. } => {
                report.warnings.push(e.to_string());
                Ok(())
            }
            e => Err(e.into()),
        }
    };
    loop {
        // The next entry of either log, in log time; the main log first on a tie.
        let main_ns = peek_ns(&mut main);
        let beside_ns = beside.as_mut().and_then(|(r, _)| peek_ns(r));
        let from_beside = match (main_ns, beside_ns) {
            (None, None) => break,
            (Some(a), Some(b)) => b < a,
            (None, Some(_)) => true,
            (Some(_), None) => false,
        };
        let item = if from_beside { beside.as_mut().and_then(|(r, _)| r.next()) } else { main.next() };
        let entry: LogEntry = match item {
            Some(Ok(entry)) => entry,
            Some(Err(e)) => {
                warn(e, &mut report)?;
                continue;
            }
            None => continue,
        };
        let first = *first_ns.get_or_insert(entry.receive_ns);
        last_ns = last_ns.max(entry.receive_ns);
        if let Some(speed) = options.speed {
            let due = Duration::from_secs_f64(((entry.receive_ns - first).as_secs_f64() / speed).max(0.0));
            if let Some(wait) = due.checked_sub(wall.elapsed()) {
                std::thread::sleep(wait);
            }
        }
        if from_beside {
            if let Some((_, v)) = beside.as_mut() {
                v.log(&entry)?;
                report.beside_entries += 1;
            }
        } else {
            viz.log(&entry)?;
        }
        report.entries += 1;
    }
    if let Some((_, v)) = beside {
        v.finish()?;
    }
    viz.finish()?;
    report.match_time_s = first_ns.map_or(0.0, |f| (last_ns - f).as_secs_f64());
    report.wall_s = wall.elapsed().as_secs_f64();
    Ok(report)
}

fn peek_ns(reader: &mut Reader) -> Option<TimeNs> {
    match reader.peek()? {
        Ok(entry) => Some(entry.receive_ns),
        // An error is taken in turn, straight away.
        Err(_) => Some(TimeNs(i64::MIN)),
    }
}
