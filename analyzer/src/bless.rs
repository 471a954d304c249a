//! `wingers check --bless`: a golden log played again from its own metadata
//! (preset, seed, teams, vision, light, duration) with this build, written
//! beside it and renamed over it, so a failure never loses the old log; and
//! what changed, message by message, for the commit message.

use crate::diff::{At, Pairing, Side, Tolerances, TopicCheck};
use crate::{AnalyzerError, check::describe};
use pipeline::{Team, TimeNs};
use recorder::play::{Match, MatchSetup};
use recorder::sim::{LightScenario, OpponentStyle, Preset, TeamControl};
use recorder::{LOG_FORMAT_VERSION, LogMeta, LogReader, LogWriter, ReadOptions};
use std::fmt;
use std::path::{Path, PathBuf};

/// One log re-recorded.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct BlessReport {
    /// The log.
    pub log: String,
    /// Why it was left alone (not a match of our pipeline), if it was.
    pub skipped: Option<String>,
    /// Old against new, every topic but `/timing`, in name order.
    pub topics: Vec<TopicCheck>,
    /// Match time played, seconds.
    pub match_s: f64,
}

impl BlessReport {
    /// Messages that changed, were removed or were added, all topics.
    pub fn changed(&self) -> u64 {
        self.topics.iter().map(|t| t.differing + t.missing + t.extra).sum()
    }
}

impl fmt::Display for BlessReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(reason) = &self.skipped {
            return writeln!(f, "{}: left alone, {reason}", self.log);
        }
        let changed = self.changed();
        if changed == 0 {
            return writeln!(f, "{}: re-recorded ({:.1} s of match), no message changed", self.log, self.match_s);
        }
        writeln!(f, "{}: re-recorded ({:.1} s of match), {changed} messages changed:", self.log, self.match_s)?;
        for t in self.topics.iter().filter(|t| !t.identical()) {
            write!(f, "  {}: {} of {} changed", t.topic, t.differing, t.compared)?;
            if t.missing > 0 {
                write!(f, ", {} fewer", t.missing)?;
            }
            if t.extra > 0 {
                write!(f, ", {} more", t.extra)?;
            }
            match &t.first {
                Some(d) => writeln!(f, "; first: {}", describe(d))?,
                None => writeln!(f)?,
            }
        }
        Ok(())
    }
}

/// How a match was made, as `wingers sim match` writes it into the metadata.
struct Recipe {
    preset: Preset,
    seed: u64,
    /// `None`: our pipeline plays the team.
    blue: Option<OpponentStyle>,
    yellow: Option<OpponentStyle>,
    rendered: bool,
    scenario: LightScenario,
    stability: bool,
    truth_per_frame: bool,
    frame_drop: f64,
    /// `None`: the whole match.
    duration: Option<TimeNs>,
}

impl Recipe {
    fn from_meta(path: &str, meta: &LogMeta) -> Result<Recipe, AnalyzerError> {
        let bad = |reason: String| AnalyzerError::Metadata { path: path.to_owned(), reason };
        let get = |key: &str| {
            meta.extra.get(key).map(String::as_str).ok_or_else(|| {
                bad(format!(
                    "extra.{key} is missing, so the match cannot be played again; record it anew with `wingers sim match` \
                     (the command it was made with is in logs/README.md)"
                ))
            })
        };
        let team = |key: &str| -> Result<Option<OpponentStyle>, AnalyzerError> {
            match get(key)? {
                "wingers" => Ok(None),
                style => style.parse().map(Some).map_err(|e| bad(format!("extra.{key}: {e}"))),
            }
        };
        let flag = |key: &str| get(key)?.parse::<bool>().map_err(|e| bad(format!("extra.{key}: {e}")));
        let preset = Preset::from_toml(&meta.config_toml, &format!("{path}: metadata config"))?;
        let duration = match meta.extra.get("duration_ns") {
            Some(text) => Some(TimeNs(text.parse().map_err(|e| bad(format!("extra.duration_ns: {e}")))?)),
            None => None,
        };
        Ok(Recipe {
            preset,
            seed: meta.seed,
            blue: team("blue")?,
            yellow: team("yellow")?,
            rendered: get("vision")? == "rendered",
            scenario: get("scenario")?.parse().map_err(|e| bad(format!("extra.scenario: {e}")))?,
            stability: flag("stability")?,
            truth_per_frame: flag("truth_per_frame")?,
            frame_drop: get("frame_drop")?.parse().map_err(|e| bad(format!("extra.frame_drop: {e}")))?,
            duration,
        })
    }

    /// The match as `wingers sim match` sets it up from the same options.
    fn setup(&self) -> MatchSetup {
        let (our_team, opponent) = match (self.blue, self.yellow) {
            (None, Some(style)) => (Some(Team::Blue), style),
            (Some(style), None) => (Some(Team::Yellow), style),
            _ => (None, OpponentStyle::Balanced),
        };
        let mut setup = MatchSetup::new(self.preset.clone(), self.seed, our_team.unwrap_or(Team::Blue), opponent);
        setup.our_team = our_team;
        let control = |t: Option<OpponentStyle>| t.map(TeamControl::Builtin).unwrap_or(TeamControl::External);
        setup.sim.blue = control(self.blue);
        setup.sim.yellow = control(self.yellow);
        setup.sim.stability = self.stability;
        setup.sim.truth_per_frame = self.truth_per_frame;
        setup.sim.frame_drop = self.frame_drop;
        if self.rendered {
            setup.sim.vision = None;
            setup.sim.frames = Some(self.scenario);
        }
        setup
    }
}

/// Plays the match a log was made from again with this build and puts the new log in its place.
/// `progress` is told each further stretch of match time played, nanoseconds.
pub fn bless_log(
    path: &Path,
    program_version: &str,
    git_commit: &str,
    progress: &(dyn Fn(i64) + Sync),
) -> Result<BlessReport, AnalyzerError> {
    let name = path.display().to_string();
    let reader = LogReader::open(path, ReadOptions::default())?;
    let mut report = BlessReport { log: name.clone(), ..BlessReport::default() };
    let old_meta = match crate::check::recorded(&name, reader.meta()) {
        Ok(Ok(r)) => r.meta,
        Ok(Err(reason)) => {
            report.skipped = Some(reason);
            return Ok(report);
        }
        // An older format is what blessing is for: the metadata is still read.
        Err(AnalyzerError::FormatVersion { found, .. }) if found < LOG_FORMAT_VERSION => {
            reader.meta().cloned().expect("a format version was read from it")
        }
        Err(e) => return Err(e),
    };
    drop(reader);
    let recipe = Recipe::from_meta(&name, &old_meta)?;
    let setup = recipe.setup();
    let mut meta = old_meta.clone();
    meta.format_version = LOG_FORMAT_VERSION;
    meta.program_version = program_version.to_owned();
    meta.git_commit = git_commit.to_owned();
    meta.extra.insert(
        "pipeline_config".into(),
        serde_json::to_string(&setup.pipeline).map_err(|e| AnalyzerError::Metadata {
            path: name.clone(),
            reason: format!("cannot write the pipeline configuration: {e}"),
        })?,
    );
    if recipe.rendered {
        let calibration = recorder::play::match_calibration(&recipe.preset, recipe.seed);
        meta.calibration_toml = toml::to_string(&calibration).map_err(|e| AnalyzerError::Metadata {
            path: name.clone(),
            reason: format!("cannot write the calibration: {e}"),
        })?;
    }
    let temp = temp_beside(path);
    let played = record(&temp, &meta, setup, recipe.duration, progress)
        .and_then(|match_s| Ok((match_s, diff_logs(path, &temp)?)));
    let (match_s, topics) = match played {
        Ok(done) => done,
        Err(e) => {
            // The old log is untouched; only the half-made new one goes.
            let _ = std::fs::remove_file(&temp);
            return Err(e);
        }
    };
    std::fs::rename(&temp, path).map_err(|e| AnalyzerError::Write {
        path: name.clone(),
        reason: format!("cannot move the new log {} over it: {e}", temp.display()),
    })?;
    report.topics = topics;
    report.match_s = match_s;
    Ok(report)
}

fn temp_beside(path: &Path) -> PathBuf {
    let file = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "log.mcap".into());
    path.with_file_name(format!(".{file}.bless-tmp"))
}

fn record(
    out: &Path,
    meta: &LogMeta,
    setup: MatchSetup,
    duration: Option<TimeNs>,
    progress: &(dyn Fn(i64) + Sync),
) -> Result<f64, AnalyzerError> {
    let writer = LogWriter::create(out, meta, recorder::WriterOptions::default())?;
    let mut game = Match::new(setup)?;
    let until = duration.unwrap_or(TimeNs::from_secs(1_000_000));
    let mut sink = |entry| writer.write(entry);
    while game.now() < until && !game.finished() {
        let before = game.now();
        game.run_until((before + TimeNs::from_secs(1)).min(until), &mut sink)?;
        progress((game.now() - before).0);
    }
    writer.finish()?;
    Ok(game.now().as_secs_f64())
}

/// Every message of two logs paired per topic in order and compared exactly, `/timing` left out.
pub fn diff_logs(old: &Path, new: &Path) -> Result<Vec<TopicCheck>, AnalyzerError> {
    let tolerances = Tolerances::default();
    let mut pairing = Pairing::new(&tolerances);
    let open = |p: &Path| LogReader::open(p, ReadOptions::default()).map(Iterator::peekable);
    let (mut a, mut b) = (open(old)?, open(new)?);
    // The last tick seen in each log, to place the messages a tick makes.
    let mut last_tick = [None, None];
    // Both streams advance together by receive time, so only what is out of step is held.
    loop {
        let ta = a.peek().map(|e| e.as_ref().map(|e| e.receive_ns).unwrap_or(TimeNs::ZERO));
        let tb = b.peek().map(|e| e.as_ref().map(|e| e.receive_ns).unwrap_or(TimeNs::ZERO));
        let from_old = match (ta, tb) {
            (None, None) => break,
            (Some(x), Some(y)) => x <= y,
            (some, _) => some.is_some(),
        };
        let entry = if from_old { a.next() } else { b.next() }.expect("peeked")?;
        if matches!(entry.message, pipeline::Message::Timing(_)) {
            continue;
        }
        let topic = recorder::topics::topic_of(&entry.message);
        let side_tick = &mut last_tick[usize::from(!from_old)];
        let at = match &entry.message {
            pipeline::Message::CameraFrame(f) => At::Frame(f.frame_seq),
            pipeline::Message::Detections(d) => At::Frame(d.frame_seq),
            pipeline::Message::Tick(t) => {
                *side_tick = Some(t.tick_seq);
                At::Tick(t.tick_seq)
            }
            _ => side_tick.map_or(At::BeforeFirstTick, At::AfterTick),
        };
        let side = Side { receive_ns: entry.receive_ns, at, message: entry.message };
        if from_old { pairing.old(&topic, side) } else { pairing.new_message(&topic, side) }
    }
    Ok(pairing.finish())
}
