//! `wingers check`: the deterministic re-run (design §4).
//!
//! A fresh [`Pipeline`] is built from a log's metadata (its configuration
//! and, for rendered frames, the colour calibration and cameras), fed the
//! recorded inputs in log order (camera frames or detections, referee
//! updates, ticks) and every output it makes is paired with the recorded
//! message of the same topic, in order, and compared decoded, field by
//! field. Simulator truth and timing are neither inputs nor compared.
//!
//! The order the pipeline saw is the order the log holds: the reader hands
//! out messages by receive time and, at equal receive times, in file order,
//! which is the order the match recorded them in (the inputs that arrived
//! during the millisecond ending at a tick, then the tick and its outputs).

use crate::diff::{At, Pairing, Side, Tolerances, TopicCheck};
use crate::{AnalyzerError, Divergence};
use pipeline::Family;
use pipeline::vision::Vision;
use pipeline::{Detections, Message, Pipeline, PipelineConfig, PipelineError, TimeNs};
use recorder::{LOG_FORMAT_VERSION, LogEntry, LogMeta, LogReader, LogWriter, ReadOptions, RecorderError, Undecoded};
use serde_json::Value;
use std::borrow::Cow;
use std::fmt;
use std::path::{Path, PathBuf};

/// How to check.
#[derive(Debug, Clone, Default)]
pub struct CheckOptions {
    /// Tolerances for named fields; everything else must be identical.
    pub tolerances: Tolerances,
    /// Pipeline configuration fields changed after the configuration is read
    /// from the log, as (dotted path, JSON value): what a change would do to
    /// a stored match, before making it in the code.
    pub config_edits: Vec<(String, Value)>,
    /// Write the inputs, the truth and the new outputs to this log.
    pub write: Option<PathBuf>,
}

/// Parses a configuration edit `FIELD=VALUE`, e.g. `ai.hysteresis=0.1`; the value is JSON (or else a string).
pub fn parse_config_edit(text: &str) -> Result<(String, Value), AnalyzerError> {
    let Some((field, value)) = text.split_once('=') else {
        return Err(AnalyzerError::BadConfigEdit {
            text: text.to_owned(),
            reason: "write it as FIELD=VALUE, e.g. ai.hysteresis=0.1".into(),
        });
    };
    let value = serde_json::from_str(value.trim()).unwrap_or_else(|_| Value::String(value.trim().to_owned()));
    Ok((field.trim().to_owned(), value))
}

/// One log checked.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct CheckReport {
    /// The log.
    pub log: String,
    /// Why the log was not checked (it holds no outputs of our pipeline), if it was not.
    pub skipped: Option<String>,
    /// Every output topic, in name order.
    pub topics: Vec<TopicCheck>,
    /// Output messages compared, all topics.
    pub compared: u64,
    /// Compared messages that differ.
    pub differing: u64,
    /// Recorded outputs the re-run did not make.
    pub missing: u64,
    /// Outputs the re-run made that the log does not hold.
    pub extra: u64,
    /// Inputs fed.
    pub inputs: u64,
    /// New outputs a log cannot hold (not finite), left out as the recorder leaves them out.
    pub unrecordable: u64,
    /// Frames the new pipeline's vision could not use.
    pub vision_errors: u64,
    /// Match time covered, seconds.
    pub match_s: f64,
    /// Wall time the check took, seconds.
    pub wall_s: f64,
    /// CPU time each stage took, seconds: what bounds the speed on a machine with few cores.
    pub cpu: StageCpu,
    /// The log the new outputs were written to.
    pub written: Option<String>,
    /// Damage the reader found and read past (the messages lost with it show up as missing).
    pub warnings: Vec<String>,
}

impl CheckReport {
    /// Whether the log was checked and every output agreed.
    pub fn identical(&self) -> bool {
        self.skipped.is_none() && self.differing == 0 && self.missing == 0 && self.extra == 0
    }

    /// The earliest divergence over all topics, with its topic.
    pub fn first_divergence(&self) -> Option<(&str, &Divergence)> {
        self.topics
            .iter()
            .filter_map(|t| t.first.as_ref().map(|d| (t.topic.as_str(), d)))
            .min_by_key(|(topic, d)| (d.receive_ns, made_rank(topic), *topic))
    }

    /// Match seconds checked per wall second.
    pub fn speed(&self) -> f64 {
        if self.wall_s > 0.0 { self.match_s / self.wall_s } else { 0.0 }
    }
}

/// CPU time each stage of a check took, seconds (each thread's own, from the kernel; zeros where the
/// system does not give it). The stages run on threads of their own, so on `n` cores a check can go no
/// faster than the match time over the larger of its busiest stage and the total shared out on `n`.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct StageCpu {
    /// Opening the log and building the pipeline from its metadata (for frames, the colour tables), before the rest.
    pub setup_s: f64,
    /// Reading the log: chunks loaded and decompressed, inputs decoded.
    pub read_s: f64,
    /// Vision on camera frames (zero for a detection-level log).
    pub vision_s: f64,
    /// The pipeline fed the inputs, its outputs handed on.
    pub pipeline_s: f64,
    /// Outputs encoded and compared with the recorded ones.
    pub compare_s: f64,
}

impl StageCpu {
    /// The whole check's CPU time, seconds.
    pub fn total_s(&self) -> f64 {
        self.setup_s + self.read_s + self.vision_s + self.pipeline_s + self.compare_s
    }

    /// Each stage's median over several runs of one log: a run slowed by other work on the host inflates
    /// all its stages, and the median leaves that run out.
    pub fn median(runs: &[StageCpu]) -> StageCpu {
        let of = |stage: fn(&StageCpu) -> f64| median(runs.iter().map(stage).collect());
        StageCpu {
            setup_s: of(|c| c.setup_s),
            read_s: of(|c| c.read_s),
            vision_s: of(|c| c.vision_s),
            pipeline_s: of(|c| c.pipeline_s),
            compare_s: of(|c| c.compare_s),
        }
    }

    /// The fastest a check of `match_s` of match with these stages could run on `cores` cores, match
    /// seconds per wall second; none without the figures.
    pub fn ceiling(&self, match_s: f64, cores: usize) -> Option<f64> {
        let busiest = [self.read_s, self.vision_s, self.pipeline_s, self.compare_s].into_iter().fold(0.0, f64::max);
        let floor_s = self.setup_s + busiest.max((self.total_s() - self.setup_s) / cores.max(1) as f64);
        (floor_s > 0.0).then(|| match_s / floor_s)
    }
}

/// The median of `values` (the mean of the middle two of an even count); 0 for none.
pub fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    let mid = values.len() / 2;
    match values.len() {
        0 => 0.0,
        n if n.is_multiple_of(2) => (values[mid - 1] + values[mid]) / 2.0,
        _ => values[mid],
    }
}

/// This thread's CPU time so far, nanoseconds: the first figure of Linux's `/proc/thread-self/schedstat`;
/// zero where there is none.
fn thread_cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|text| text.split_whitespace().next()?.parse().ok())
        .unwrap_or(0)
}

/// The CPU time this thread took since `start_ns` (from [`thread_cpu_ns`]), seconds.
fn cpu_s_since(start_ns: u64) -> f64 {
    thread_cpu_ns().saturating_sub(start_ns) as f64 * 1e-9
}

/// Runs `work` and says how much CPU time this thread took for it, seconds.
fn timed<T>(work: impl FnOnce() -> T) -> (T, f64) {
    let start = thread_cpu_ns();
    let out = work();
    (out, cpu_s_since(start))
}

/// Where a topic's messages are made in a tick's work (vision, world, AI, planning, radio), so that of two
/// divergences at one time the cause comes first.
fn made_rank(topic: &str) -> u8 {
    match topic {
        t if t.starts_with("/camera/") => 0,
        "/world" => 1,
        "/ai/decision" => 2,
        "/ai/commands" => 3,
        "/radio/tx" => 4,
        _ => 5,
    }
}

fn short(value: &Option<Value>) -> String {
    let Some(v) = value else { return "(absent)".into() };
    let text = v.to_string();
    match text.char_indices().nth(100) {
        Some((cut, _)) => format!("{}…", &text[..cut]),
        None => text,
    }
}

/// `commands[2].forward_mm_per_s at 4.033 s (tick 121): 1200.5 -> 1190.25`
pub(crate) fn describe(d: &Divergence) -> String {
    let when = format!("{:.3} s ({})", TimeNs(d.receive_ns).as_secs_f64(), d.at);
    match d.kind {
        "missing" => format!("at {when}: recorded, not made by the re-run: {}", short(&d.field.old)),
        "extra" => format!("at {when}: made by the re-run, not in the log: {}", short(&d.field.new)),
        _ => {
            let field = if d.field.path.is_empty() { "(whole message)" } else { &d.field.path };
            format!("{field} at {when}: {} -> {}", short(&d.field.old), short(&d.field.new))
        }
    }
}

impl fmt::Display for CheckReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(reason) = &self.skipped {
            return writeln!(f, "{}: skipped, {reason}", self.log);
        }
        let verdict = if self.identical() { "identical" } else { "DIFFERS" };
        writeln!(
            f,
            "{}: {verdict}: {} outputs compared, {} differ, {} missing, {} extra; {:.1} s of match in {:.3} s ({:.0} match s per wall s)",
            self.log,
            self.compared,
            self.differing,
            self.missing,
            self.extra,
            self.match_s,
            self.wall_s,
            self.speed()
        )?;
        if !self.identical() {
            if let Some((topic, d)) = self.first_divergence() {
                writeln!(f, "  first divergence: {topic} {}", describe(d))?;
            }
            writeln!(f, "  {:<22} {:>9} {:>8} {:>8} {:>6}  first", "topic", "compared", "differ", "missing", "extra")?;
            for t in &self.topics {
                let first = t.first.as_ref().map(describe).unwrap_or_default();
                writeln!(
                    f,
                    "  {:<22} {:>9} {:>8} {:>8} {:>6}  {first}",
                    t.topic, t.compared, t.differing, t.missing, t.extra
                )?;
            }
        }
        if self.unrecordable > 0 {
            writeln!(
                f,
                "  {} new outputs were not finite and left out, as the recorder leaves them out",
                self.unrecordable
            )?;
        }
        for w in &self.warnings {
            writeln!(f, "  warning: {w}")?;
        }
        if let Some(w) = &self.written {
            writeln!(f, "  new outputs written to {w}")?;
        }
        Ok(())
    }
}

/// What a log's metadata says about re-running its pipeline.
pub(crate) struct Recorded {
    pub(crate) meta: LogMeta,
    pub(crate) rendered: bool,
}

/// Reads the metadata a check needs; `Ok(None)` (with the reason) for a log our pipeline did not play.
pub(crate) fn recorded(path: &str, meta: Option<&LogMeta>) -> Result<Result<Recorded, String>, AnalyzerError> {
    let Some(meta) = meta else { return Ok(Err("it has no wingers metadata record".into())) };
    if meta.format_version != LOG_FORMAT_VERSION {
        return Err(AnalyzerError::FormatVersion {
            path: path.to_owned(),
            found: meta.format_version,
            supported: LOG_FORMAT_VERSION,
        });
    }
    if !meta.extra.contains_key("pipeline_config") {
        let made_by = meta.extra.get("command").map(|c| format!(" (made by `{c}`)")).unwrap_or_default();
        return Ok(Err(format!("not a match of our pipeline: its metadata has no pipeline_config{made_by}")));
    }
    let rendered = match meta.extra.get("vision").map(String::as_str) {
        // Frames in, vision on them: simulated renders or real cameras alike.
        Some("rendered") | Some("cameras") => true,
        Some("detections") => false,
        other => {
            return Err(AnalyzerError::Metadata {
                path: path.to_owned(),
                reason: format!(
                    "extra.vision is {}, not `detections` or `rendered`; re-record it with `wingers check --bless`",
                    other.map(|v| format!("{v:?}")).unwrap_or("missing".into())
                ),
            });
        }
    };
    Ok(Ok(Recorded { meta: meta.clone(), rendered }))
}

/// The pipeline a log was played with, rebuilt from its metadata, with `edits` applied to its configuration,
/// and for rendered frames its vision apart: check runs vision on a stage of its own and feeds the
/// pipeline the detections, which is what [`Pipeline::on_frame`] does in one call.
fn rebuild(path: &str, r: &Recorded, edits: &[(String, Value)]) -> Result<(Pipeline, Option<Vision>), AnalyzerError> {
    let bad = |reason: String| AnalyzerError::Metadata { path: path.to_owned(), reason };
    let text = &r.meta.extra["pipeline_config"];
    let mut value: Value =
        serde_json::from_str(text).map_err(|e| bad(format!("extra.pipeline_config is not JSON: {e}")))?;
    for (field, new) in edits {
        set_field(&mut value, field, new.clone())
            .map_err(|reason| AnalyzerError::BadConfigEdit { text: format!("{field}={new}"), reason })?;
    }
    let config: PipelineConfig = serde_json::from_value(value).map_err(|e| {
        if edits.is_empty() {
            bad(format!(
                "extra.pipeline_config does not fit this build's configuration ({e}); re-record it with `wingers check --bless`"
            ))
        } else {
            AnalyzerError::BadConfigEdit { text: format!("{edits:?}"), reason: e.to_string() }
        }
    })?;
    if !r.rendered {
        return Ok((Pipeline::new(config), None));
    }
    if r.meta.calibration_toml.trim().is_empty() {
        return Err(bad(
            "a rendered match without a colour calibration in its metadata; re-record it with `wingers check --bless`"
                .into(),
        ));
    }
    let preset = recorder::sim::Preset::from_toml(&r.meta.config_toml, &format!("{path}: metadata config"))?;
    let calibration = recorder::calibration::parse(&r.meta.calibration_toml, &format!("{path}: metadata calibration"))?;
    let vision = recorder::play::match_vision(&preset, &calibration)?;
    Ok((Pipeline::new(config), Some(vision)))
}

/// Sets a dotted field in a JSON object tree; the field must exist.
fn set_field(root: &mut Value, field: &str, new: Value) -> Result<(), String> {
    let mut at = root;
    let mut walked = String::new();
    for key in field.split('.') {
        let Value::Object(map) = at else { return Err(format!("`{walked}` is not a table of fields")) };
        if !map.contains_key(key) {
            let known: Vec<&str> = map.keys().map(String::as_str).collect();
            let place = if walked.is_empty() { "the configuration".to_owned() } else { format!("`{walked}`") };
            return Err(format!("{place} has no field `{key}`; it has: {}", known.join(", ")));
        }
        if !walked.is_empty() {
            walked.push('.');
        }
        walked.push_str(key);
        at = map.get_mut(key).expect("checked above");
    }
    *at = new;
    Ok(())
}

/// Where a log's messages begin and end, from its index (for progress), nanoseconds.
pub fn log_span_ns(path: &Path) -> Result<(i64, i64), AnalyzerError> {
    let reader = LogReader::open(path, ReadOptions::default())?;
    let blocks = reader.index().blocks.iter().filter(|b| b.end_ns > 0);
    let (start, end) = blocks.fold((u64::MAX, 0), |(s, e), b| (s.min(b.start_ns), e.max(b.end_ns)));
    Ok(if start > end { (0, 0) } else { (TimeNs::from_mcap_ns(start).0, TimeNs::from_mcap_ns(end).0) })
}

/// Re-runs the pipeline over one log and compares its outputs with the recorded ones.
/// `progress` is told each further stretch of match time covered, nanoseconds, about once a match second.
pub fn check_log(
    path: &Path,
    options: &CheckOptions,
    progress: &(dyn Fn(i64) + Sync),
) -> Result<CheckReport, AnalyzerError> {
    let wall = std::time::Instant::now();
    let setup_start = thread_cpu_ns();
    let name = path.display().to_string();
    let reader = match LogReader::open(path, ReadOptions::default()) {
        Err(RecorderError::FormatVersion { found, supported, .. }) => {
            return Err(AnalyzerError::FormatVersion { path: name, found, supported });
        }
        other => other?,
    };
    let mut report = CheckReport { log: name.clone(), ..CheckReport::default() };
    let r = match recorded(&name, reader.meta())? {
        Ok(r) => r,
        Err(reason) => {
            report.skipped = Some(reason);
            return Ok(report);
        }
    };
    let (mut pipeline, vision) = rebuild(&name, &r, &options.config_edits)?;
    let writer = match &options.write {
        Some(out) => {
            let mut meta = r.meta.clone();
            meta.extra.insert("checked_from".into(), name.clone());
            Some(LogWriter::create(out, &meta, recorder::WriterOptions::default())?)
        }
        None => None,
    };
    let write = |entry: &LogEntry| -> Result<(), AnalyzerError> {
        match &writer {
            Some(w) => Ok(w.write(entry.clone())?),
            None => Ok(()),
        }
    };
    let (mut first_ns, mut last_ns, mut reported_ns) = (None, TimeNs::ZERO, TimeNs::ZERO);
    let mut last_tick_seq = None;
    let new_output = |events: &mut Vec<Event>, entry: LogEntry, at: At| {
        write(&entry)?;
        let topic = topic_of(&entry.message);
        events.push(Event::New(topic, Side { receive_ns: entry.receive_ns, at, message: entry.message }));
        Ok::<(), AnalyzerError>(())
    };
    // Reading and decoding run on their own thread, a few hundred messages ahead of the pipeline, and
    // vision on frames on another: each frame's detections depend on the frame alone, so the stage that
    // finds them can run ahead of the pipeline, which takes them in log order as it would from on_frame.
    let keep_truth = writer.is_some();
    let (batches, read) = std::sync::mpsc::sync_channel(4);
    // The comparison runs on a thread of its own too, fed the new and the recorded outputs in the
    // order the pipeline meets them, a batch of input at a time.
    let (events_out, events_in) = std::sync::mpsc::sync_channel::<Vec<Event>>(4);
    let tolerances = &options.tolerances;
    report.cpu.setup_s = cpu_s_since(setup_start);
    // Vision's share threads come and go with each batch, so they add their time up here (nanoseconds).
    let vision_ns = std::sync::atomic::AtomicU64::new(0);
    let vision_ns = &vision_ns;
    let (warnings, pairing) = std::thread::scope(|scope| -> Result<(Vec<String>, Pairing), AnalyzerError> {
        let ahead = scope.spawn(move || timed(|| read_ahead(reader, keep_truth, batches)));
        let compare = scope.spawn(move || timed(|| compare_all(tolerances, events_in)));
        let receive = match vision {
            Some(vision) => {
                let (seen, receive) = std::sync::mpsc::sync_channel(4);
                scope.spawn(move || see_ahead(&vision, read, seen, vision_ns));
                receive
            }
            None => read,
        };
        let mut events: Vec<Event> = Vec::new();
        let feed = || -> Result<(), AnalyzerError> {
            for batch in receive {
                for (item, seen) in batch {
                    let entry = match item? {
                        Item::Entry(entry) => entry,
                        Item::Output(recorded) => {
                            let receive_ns = recorded.receive_ns();
                            let at = last_tick_seq.map_or(At::BeforeFirstTick, At::Tick);
                            events.push(Event::OldUndecoded(
                                recorder::topics::fixed_topic(recorded.family()),
                                at,
                                recorded,
                            ));
                            let first = *first_ns.get_or_insert(receive_ns);
                            last_ns = last_ns.max(receive_ns);
                            if (last_ns - first - reported_ns).0 >= 1_000_000_000 {
                                progress((last_ns - first - reported_ns).0);
                                reported_ns = last_ns - first;
                            }
                            continue;
                        }
                    };
                    let first = *first_ns.get_or_insert(entry.receive_ns);
                    last_ns = last_ns.max(entry.receive_ns);
                    if (last_ns - first - reported_ns).0 >= 1_000_000_000 {
                        progress((last_ns - first - reported_ns).0);
                        reported_ns = last_ns - first;
                    }
                    let (receive_ns, capture_ns) = (entry.receive_ns, entry.capture_ns);
                    match &entry.message {
                        Message::Tick(tick) => {
                            report.inputs += 1;
                            write(&entry)?;
                            last_tick_seq = Some(tick.tick_seq);
                            let out = pipeline.tick(tick);
                            let at = At::Tick(tick.tick_seq);
                            for message in [
                                Message::World(out.world),
                                Message::Decision(out.decision),
                                Message::Commands(out.commands),
                                Message::Radio(out.radio),
                            ] {
                                new_output(&mut events, LogEntry::at(receive_ns, message), at)?;
                            }
                        }
                        Message::Referee(update) => {
                            report.inputs += 1;
                            pipeline.on_referee(update);
                            write(&entry)?;
                        }
                        Message::CameraFrame(frame) => {
                            report.inputs += 1;
                            let made = match seen {
                                Some(made) => {
                                    if let Ok(d) = &made {
                                        pipeline.on_detections(d);
                                    }
                                    made
                                }
                                None => pipeline.on_frame(frame),
                            };
                            let at = At::Frame(frame.frame_seq);
                            write(&entry)?;
                            match made {
                                Ok(d) => {
                                    let entry = LogEntry { receive_ns, capture_ns, message: Message::Detections(d) };
                                    new_output(&mut events, entry, at)?;
                                }
                                Err(_) => report.vision_errors += 1,
                            }
                        }
                        Message::Detections(d) if !r.rendered => {
                            report.inputs += 1;
                            pipeline.on_detections(d);
                            write(&entry)?;
                        }
                        Message::Detections(d) => {
                            let topic = topic_of(&entry.message);
                            let at = At::Frame(d.frame_seq);
                            events.push(Event::Old(topic, Side { receive_ns, at, message: entry.message }));
                        }
                        Message::World(_) | Message::Decision(_) | Message::Commands(_) | Message::Radio(_) => {
                            let topic = topic_of(&entry.message);
                            let at = last_tick_seq.map_or(At::BeforeFirstTick, At::Tick);
                            events.push(Event::Old(topic, Side { receive_ns, at, message: entry.message }));
                        }
                        Message::SimTruth(_) => write(&entry)?,
                        Message::Timing(_) => {}
                    }
                }
                // A closed channel means the comparison stopped at an error, which it returns below.
                if !events.is_empty() && events_out.send(std::mem::take(&mut events)).is_err() {
                    return Ok(());
                }
            }
            Ok(())
        };
        let (fed, pipeline_s) = timed(feed);
        report.cpu.pipeline_s = pipeline_s;
        // What was made before an error still goes to the comparison: an error it finds there came first.
        if !events.is_empty() {
            let _ = events_out.send(events);
        }
        drop(events_out);
        let (compared, compare_s) = compare.join().expect("the comparison does not panic");
        report.cpu.compare_s = compare_s;
        let pairing = compared?;
        fed?;
        let (warnings, read_s) = ahead.join().unwrap_or_default();
        report.cpu.read_s = read_s;
        Ok((warnings, pairing))
    })?;
    report.warnings = warnings;
    report.cpu.vision_s = vision_ns.load(std::sync::atomic::Ordering::Relaxed) as f64 * 1e-9;
    if let Some(w) = writer {
        w.finish()?;
        report.written = options.write.as_ref().map(|p| p.display().to_string());
    }
    report.unrecordable = pairing.unrecordable();
    report.topics = pairing.finish();
    for t in &report.topics {
        report.compared += t.compared;
        report.differing += t.differing;
        report.missing += t.missing;
        report.extra += t.extra;
    }
    let covered = last_ns - first_ns.unwrap_or(last_ns);
    report.match_s = covered.as_secs_f64();
    progress((covered - reported_ns).0);
    report.wall_s = wall.elapsed().as_secs_f64();
    Ok(report)
}

/// What the comparison is handed, in order: new outputs and recorded ones, decoded or not yet.
enum Event {
    New(Cow<'static, str>, Side),
    Old(Cow<'static, str>, Side),
    OldUndecoded(&'static str, At, Undecoded),
}

/// A message's topic, made up only for a camera's.
fn topic_of(message: &Message) -> Cow<'static, str> {
    match message.camera_id() {
        Some(_) => Cow::Owned(recorder::topics::topic_of(message)),
        None => Cow::Borrowed(recorder::topics::fixed_topic(message.family())),
    }
}

/// Pairs and compares the outputs as they come; stops at a recorded output that does not decode.
fn compare_all(
    tolerances: &Tolerances,
    events: std::sync::mpsc::Receiver<Vec<Event>>,
) -> Result<Pairing<'_>, AnalyzerError> {
    let mut pairing = Pairing::new(tolerances);
    for batch in events {
        for event in batch {
            match event {
                Event::New(topic, side) => pairing.new_message(&topic, side),
                Event::Old(topic, side) => pairing.old(&topic, side),
                Event::OldUndecoded(topic, at, recorded) => pairing.old_undecoded(topic, at, recorded)?,
            }
        }
    }
    Ok(pairing)
}

/// Messages in a batch handed from the reading thread to the pipeline.
const BATCH: usize = 256;

/// Payload bytes after which a batch goes out before it is full, so that the batches in flight hold a
/// few dozen camera frames, not hundreds.
const BATCH_BYTES: usize = 8 << 20;

/// A message read and decoded, and for a camera frame the detections vision found in it, once found.
type Fed = (Result<Item, RecorderError>, Option<Result<Detections, PipelineError>>);

/// A message read: decoded, or a recorded output left undecoded for the comparison, which decodes
/// it only if the new output does not encode to the same bytes.
enum Item {
    Entry(LogEntry),
    Output(Undecoded),
}

/// The families a check compares and never feeds: their payloads are left for the comparison.
fn compared_only(family: Family) -> bool {
    matches!(family, Family::World | Family::Decision | Family::Commands | Family::Radio)
}

/// Reads and decodes a log into `out` in batches; truth and timing are left undecoded unless `keep_truth`.
/// Returns the reader's warnings (damage it read past).
fn read_ahead<R: std::io::Read + std::io::Seek>(
    mut reader: LogReader<R>,
    keep_truth: bool,
    out: std::sync::mpsc::SyncSender<Vec<Fed>>,
) -> Vec<String> {
    let mut batch = Vec::with_capacity(BATCH);
    let mut batch_bytes = 0;
    while let Some(raw) = reader.next_raw() {
        let item = match raw {
            Ok(raw) if !keep_truth && matches!(raw.channel.topic.as_str(), "/sim/truth" | "/timing") => continue,
            Ok(raw) => match reader.decode_later(raw) {
                // When the check writes a new log, everything is decoded here as it is read, so that a
                // payload that does not decode stops the writing at the message it stopped at before.
                Some(recorded) if !keep_truth && compared_only(recorded.family()) => Ok(Item::Output(recorded)),
                Some(recorded) => recorded.decode().map(Item::Entry),
                None => continue,
            },
            Err(e) => Err(e),
        };
        if let Ok(Item::Entry(LogEntry { message: Message::CameraFrame(frame), .. })) = &item {
            batch_bytes += frame.data.len();
        }
        batch.push((item, None));
        // A closed channel means the check stopped early; reading stops with it.
        if batch.len() == BATCH || batch_bytes >= BATCH_BYTES {
            batch_bytes = 0;
            if out.send(std::mem::replace(&mut batch, Vec::with_capacity(BATCH))).is_err() {
                return Vec::new();
            }
        }
    }
    let _ = out.send(batch);
    reader.warnings().iter().map(ToString::to_string).collect()
}

/// Runs vision on the camera frames of each batch from `read` and passes the batch on to `out`. A
/// batch's frames are shared out among a few threads: each frame's detections depend on it alone and
/// land in its own slot, so the thread count changes nothing but the speed. The threads last one
/// batch (a pool's idle workers would spin on the cores the reader and the pipeline need).
/// Each thread's CPU time is added to `cpu_ns`.
fn see_ahead(
    vision: &Vision,
    read: std::sync::mpsc::Receiver<Vec<Fed>>,
    out: std::sync::mpsc::SyncSender<Vec<Fed>>,
    cpu_ns: &std::sync::atomic::AtomicU64,
) {
    let start = thread_cpu_ns();
    let add_since = |start_ns: u64| {
        cpu_ns.fetch_add(thread_cpu_ns().saturating_sub(start_ns), std::sync::atomic::Ordering::Relaxed);
    };
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).min(VISION_THREADS);
    for mut batch in read {
        let mut frames: Vec<&mut Fed> = batch.iter_mut().filter(|(entry, _)| frame_of(entry).is_some()).collect();
        let per_thread = frames.len().div_ceil(threads).max(1);
        std::thread::scope(|scope| {
            let mut shares = frames.chunks_mut(per_thread);
            let here = shares.next();
            for share in shares {
                scope.spawn(move || {
                    see(vision, share);
                    add_since(0);
                });
            }
            if let Some(share) = here {
                see(vision, share);
            }
        });
        // A closed channel means the check stopped early.
        if out.send(batch).is_err() {
            break;
        }
    }
    add_since(start);
}

/// Threads vision runs on at most in a check.
const VISION_THREADS: usize = 4;

/// The camera frame an entry read from the log holds, if it holds one.
fn frame_of(entry: &Result<Item, RecorderError>) -> Option<&pipeline::CameraFrame> {
    match entry {
        Ok(Item::Entry(LogEntry { message: Message::CameraFrame(frame), .. })) => Some(frame),
        _ => None,
    }
}

/// Vision on each frame of `share`, its detections put beside it.
fn see(vision: &Vision, share: &mut [&mut Fed]) {
    for (entry, seen) in share.iter_mut().map(|fed| &mut **fed) {
        if let Some(frame) = frame_of(entry) {
            *seen = Some(vision.process(frame));
        }
    }
}

/// Checks several logs in parallel (one log per task); results in the order of `paths`.
pub fn check_logs(
    paths: &[PathBuf],
    options: &CheckOptions,
    progress: &(dyn Fn(i64) + Sync),
) -> Vec<Result<CheckReport, AnalyzerError>> {
    use rayon::prelude::*;
    paths.par_iter().map(|p| check_log(p, options, progress)).collect()
}

#[cfg(test)]
mod tests {
    use super::StageCpu;

    #[test]
    fn the_ceiling_is_the_busiest_stage_or_the_work_shared_out_after_the_setup() {
        let cpu = StageCpu { setup_s: 0.5, read_s: 1.0, vision_s: 0.0, pipeline_s: 3.0, compare_s: 1.0 };
        // One core does everything in turn; two cannot beat the pipeline's 3 s; four neither.
        assert_eq!(cpu.ceiling(11.0, 1), Some(2.0));
        assert_eq!(cpu.ceiling(7.0, 2), Some(2.0));
        assert_eq!(cpu.ceiling(7.0, 4), Some(2.0));
        // Work spread evenly: the cores share it.
        let even = StageCpu { setup_s: 0.0, read_s: 1.0, vision_s: 1.0, pipeline_s: 1.0, compare_s: 1.0 };
        assert_eq!(even.ceiling(4.0, 2), Some(2.0));
        assert_eq!(StageCpu::default().ceiling(4.0, 2), None);
    }

    #[test]
    fn the_median_of_runs_is_taken_stage_by_stage() {
        let run = |read_s, pipeline_s| StageCpu { read_s, pipeline_s, ..StageCpu::default() };
        let m = StageCpu::median(&[run(1.0, 9.0), run(3.0, 2.0), run(2.0, 4.0)]);
        assert_eq!((m.read_s, m.pipeline_s), (2.0, 4.0));
        assert_eq!(super::median(vec![4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(super::median(Vec::new()), 0.0);
    }
}
