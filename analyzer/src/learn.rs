//! `wingers learn`: behaviour success fitted offline over match logs.
//!
//! Each log is replayed through the pipeline's own
//! [`ExperienceTracker`] (referee, world and decision messages in log
//! order, exactly as the AI sees them online): every decision epoch, the
//! split of the robots it chose and the attack's play (passing or direct),
//! the situation (offence, defence or a contested ball; the ball's third;
//! leading, level or trailing) and the discounted outcomes within the
//! horizon (goals, shots on goal, possession won or lost). The epochs of all
//! logs, read in parallel, are pooled per opponent style and per arm (the
//! split's and the play's) and situation into Beta–Bernoulli posteriors
//! (each epoch's reward a fractional trial) from a Beta prior, with their
//! means, spreads and 95 % intervals. The [`PolicyFile`] is versioned JSON
//! that says which logs it came from; [`PolicyFile::policy_for`] turns it
//! into the [`Policy`] the AI plays with.
//!
//! [`eval`] plays learned against unlearned on the same seeds and draws the
//! learning curve.

pub mod eval;
pub mod stats;

use crate::AnalyzerError;
use pipeline::ai::{BetaPosterior, CreditConfig, Epoch, ExperienceTracker, GameTracker, Policy, Sampling};
use pipeline::{Message, PipelineConfig, Team, TimeNs, WorldState};
use rayon::prelude::*;
use recorder::{LogReader, ReadOptions};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The policy file's format name.
pub const POLICY_FORMAT: &str = "wingers-policy";
/// The policy file's version.
pub const POLICY_VERSION: u32 = 1;
/// The table pooled over every opponent.
pub const ALL_OPPONENTS: &str = "all";

/// How to fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnOptions {
    /// The Beta prior of every arm.
    pub prior: BetaPosterior,
    /// How outcomes are credited to epochs.
    pub credit: CreditConfig,
    /// At most this much evidence per arm goes into the AI's prior (more is scaled down, keeping the
    /// mean), so online updates during a match can still move it.
    pub prior_cap: f64,
    /// Evidence an arm needs before the AI uses it.
    pub min_evidence: f64,
    /// How strongly the AI follows the draws (see [`Policy::gain`]).
    pub gain: f64,
}

impl Default for LearnOptions {
    fn default() -> LearnOptions {
        let p = Policy::default();
        LearnOptions { prior: p.prior, credit: p.credit, prior_cap: 400.0, min_evidence: p.min_evidence, gain: p.gain }
    }
}

/// One log's part in a fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SourceLog {
    /// The path as given.
    pub path: String,
    /// The match seed.
    pub seed: u64,
    /// The opponent's style (`unknown` when the metadata does not say).
    pub opponent: String,
    /// Our team.
    pub our_team: String,
    /// The git commit of the program that played it.
    pub git_commit: String,
    /// Match time covered, seconds.
    pub match_s: f64,
    /// Decision epochs found.
    pub epochs: usize,
    /// Final score, ours.
    pub goals_for: u32,
    /// Final score, theirs.
    pub goals_against: u32,
}

/// What one log taught.
#[derive(Debug, Clone, PartialEq)]
pub struct LogExperience {
    /// The log.
    pub source: SourceLog,
    /// Its epochs, in start order.
    pub epochs: Vec<Epoch>,
}

/// One arm in one situation: its posterior and what went into it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmStats {
    /// Posterior alpha (prior included).
    pub alpha: f64,
    /// Posterior beta (prior included).
    pub beta: f64,
    /// Epochs seen.
    pub epochs: u64,
    /// Evidence (the epochs' weights: the share of their horizon watched).
    pub evidence: f64,
    /// Posterior mean.
    pub mean: f64,
    /// Posterior standard deviation.
    pub sd: f64,
    /// 95 % equal-tailed credible interval.
    pub ci95: (f64, f64),
    /// Outcomes within the epochs' horizons, by kind.
    pub outcomes: BTreeMap<String, u64>,
}

/// The learnt policy as a file: readable JSON, versioned, with its sources.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyFile {
    /// Always [`POLICY_FORMAT`].
    pub format: String,
    /// [`POLICY_VERSION`] when written.
    pub version: u32,
    /// The wingers version that fitted it.
    pub program_version: String,
    /// Its git commit.
    pub git_commit: String,
    /// How it was fitted.
    pub options: LearnOptions,
    /// The logs it came from, in the order given.
    pub sources: Vec<SourceLog>,
    /// Posteriors per opponent style (and [`ALL_OPPONENTS`], pooled), then per arm key
    /// (`attack_3/offence_middle_level`, `play_direct/offence_middle_level`).
    pub tables: BTreeMap<String, BTreeMap<String, ArmStats>>,
}

impl PolicyFile {
    /// The AI's policy against `opponent`: that opponent's table if the file has one, the pooled one
    /// otherwise, each arm's evidence capped at `options.prior_cap`.
    pub fn policy_for(&self, opponent: Option<&str>) -> Policy {
        let name = opponent.filter(|o| self.tables.contains_key(*o)).unwrap_or(ALL_OPPONENTS);
        let prior = self.options.prior;
        let prior_n = prior.alpha + prior.beta;
        let mut arms = BTreeMap::new();
        for (key, s) in self.tables.get(name).into_iter().flatten() {
            let n = s.alpha + s.beta - prior_n;
            let scale = if n > self.options.prior_cap && n > 0.0 { self.options.prior_cap / n } else { 1.0 };
            let alpha = prior.alpha + (s.alpha - prior.alpha) * scale;
            let beta = prior.beta + (s.beta - prior.beta) * scale;
            arms.insert(key.clone(), BetaPosterior::new(alpha, beta));
        }
        Policy {
            arms,
            prior,
            min_evidence: self.options.min_evidence,
            gain: self.options.gain,
            sampling: Sampling::Thompson,
            credit: self.options.credit.clone(),
            source: format!("{} table of {} logs", name, self.sources.len()),
            ..Policy::default()
        }
    }

    /// Reads and checks a policy file.
    pub fn read(path: &Path) -> Result<PolicyFile, AnalyzerError> {
        let bad = |reason: String| AnalyzerError::Policy { path: path.display().to_string(), reason };
        let text = std::fs::read_to_string(path).map_err(|e| bad(format!("cannot read it: {e}")))?;
        let value: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| bad(format!("not JSON ({e}); write one with `wingers learn`")))?;
        if value.get("format").and_then(|f| f.as_str()) != Some(POLICY_FORMAT) {
            return Err(bad(format!("not a {POLICY_FORMAT} file; write one with `wingers learn LOG... --out FILE`")));
        }
        let version = value.get("version").and_then(|v| v.as_u64()).unwrap_or(0);
        if version != u64::from(POLICY_VERSION) {
            return Err(bad(format!(
                "policy file version {version}, this build reads {POLICY_VERSION}; fit it again with `wingers learn`"
            )));
        }
        serde_json::from_value(value).map_err(|e| bad(format!("does not fit this build's policy file ({e})")))
    }

    /// Writes it as pretty JSON.
    pub fn write(&self, path: &Path) -> Result<(), AnalyzerError> {
        let bad = |reason: String| AnalyzerError::Policy { path: path.display().to_string(), reason };
        let text = serde_json::to_string_pretty(self).map_err(|e| bad(format!("cannot encode it: {e}")))?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| bad(format!("cannot create {}: {e}", dir.display())))?;
        }
        std::fs::write(path, text + "\n").map_err(|e| bad(format!("cannot write it: {e}")))
    }
}

/// The epochs of one log, replayed through the tracker the AI uses online.
pub fn log_experience(path: &Path, credit: &CreditConfig) -> Result<LogExperience, AnalyzerError> {
    let name = path.display().to_string();
    let topics: BTreeSet<String> = ["/referee", "/world", "/ai/decision"].iter().map(|t| t.to_string()).collect();
    let reader = LogReader::open(path, ReadOptions { topics: Some(topics), ..ReadOptions::default() })?;
    let bad = |reason: String| AnalyzerError::Metadata { path: name.clone(), reason };
    let meta = reader.meta().cloned().ok_or_else(|| bad("it has no wingers metadata record".into()))?;
    let config_text = meta.extra.get("pipeline_config").ok_or_else(|| {
        bad("not a match of our pipeline (no pipeline_config in its metadata); record one with `wingers sim match`"
            .into())
    })?;
    let config: PipelineConfig = serde_json::from_str(config_text)
        .map_err(|e| bad(format!("extra.pipeline_config does not fit this build ({e}); re-record the match")))?;
    let our_team = config.ai.our_team;
    let opponent = match our_team {
        Team::Blue => meta.extra.get("yellow"),
        Team::Yellow => meta.extra.get("blue"),
    }
    .cloned()
    .unwrap_or_else(|| "unknown".into());
    let mut game = GameTracker::new(our_team, config.ai.first_half_side);
    let mut tracker = ExperienceTracker::new(credit.clone(), our_team);
    let mut world: Option<WorldState> = None;
    let mut epochs = Vec::new();
    let (mut first_ns, mut last_ns) = (None, TimeNs::ZERO);
    for entry in reader {
        let entry = entry?;
        first_ns.get_or_insert(entry.receive_ns);
        last_ns = last_ns.max(entry.receive_ns);
        match entry.message {
            Message::Referee(u) => {
                game.on_referee(&u);
                tracker.on_referee(&u);
            }
            Message::World(w) => world = Some(w),
            Message::Decision(d) => {
                // The AI sees the tick's world before it decides, as here.
                if let Some(w) = world.take().filter(|w| w.now_ns == d.now_ns) {
                    tracker.on_world(&w, game.our_side(), &config.ai.field);
                }
                tracker.on_decision(&d);
                epochs.extend(tracker.take_closed());
            }
            _ => {}
        }
    }
    epochs.extend(tracker.finish(last_ns));
    let (goals_for, goals_against) = tracker.score();
    Ok(LogExperience {
        source: SourceLog {
            path: name,
            seed: meta.seed,
            opponent,
            our_team: format!("{our_team:?}").to_lowercase(),
            git_commit: meta.git_commit.clone(),
            match_s: (last_ns - first_ns.unwrap_or(TimeNs::ZERO)).as_secs_f64(),
            epochs: epochs.len(),
            goals_for,
            goals_against,
        },
        epochs,
    })
}

/// Fits a policy over `logs`, read in parallel; `progress(done, total)` after each log.
/// `program_version` and `git_commit` name the build, for the file.
pub fn learn(
    logs: &[PathBuf],
    options: &LearnOptions,
    program_version: &str,
    git_commit: &str,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<PolicyFile, AnalyzerError> {
    if logs.is_empty() {
        return Err(AnalyzerError::Policy { path: "(no logs)".into(), reason: "give at least one match log".into() });
    }
    let experience = read_experience(logs, &options.credit, progress)?;
    Ok(fit(&experience, options, program_version, git_commit))
}

/// Every log's experience, read in parallel, in the order given; `progress(done, total)` after each log.
pub fn read_experience(
    logs: &[PathBuf],
    credit: &CreditConfig,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<LogExperience>, AnalyzerError> {
    let done = std::sync::atomic::AtomicUsize::new(0);
    logs.par_iter()
        .map(|path| {
            let e = log_experience(path, credit);
            progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1, logs.len());
            e
        })
        .collect()
}

/// The first `n` logs of each opponent in `experience`, in their order: a learning curve's training set.
pub fn first_per_opponent(experience: &[LogExperience], n: usize) -> Vec<LogExperience> {
    let mut taken: BTreeMap<&str, usize> = BTreeMap::new();
    let mut out = Vec::new();
    for e in experience {
        let k = taken.entry(e.source.opponent.as_str()).or_default();
        if *k < n {
            *k += 1;
            out.push(e.clone());
        }
    }
    out
}

/// The posteriors from logs' experience (in the order given, so the sums are the same on every run).
pub fn fit(
    experience: &[LogExperience],
    options: &LearnOptions,
    program_version: &str,
    git_commit: &str,
) -> PolicyFile {
    #[derive(Default)]
    struct Acc {
        post: Option<BetaPosterior>,
        epochs: u64,
        evidence: f64,
        outcomes: BTreeMap<String, u64>,
    }
    let mut tables: BTreeMap<String, BTreeMap<String, Acc>> = BTreeMap::new();
    for log in experience {
        for e in &log.epochs {
            for key in e.keys() {
                for table in [ALL_OPPONENTS, log.source.opponent.as_str()] {
                    let acc = tables.entry(table.to_owned()).or_default().entry(key.clone()).or_default();
                    let post = acc.post.unwrap_or(options.prior);
                    acc.post = Some(post.updated(e.reward(), e.watched));
                    acc.epochs += 1;
                    acc.evidence += e.watched;
                    for (o, n) in &e.outcomes {
                        *acc.outcomes.entry(o.name().to_owned()).or_default() += u64::from(*n);
                    }
                }
            }
        }
    }
    let tables = tables
        .into_iter()
        .map(|(name, arms)| {
            let arms = arms
                .into_iter()
                .map(|(key, acc)| {
                    let p = acc.post.unwrap_or(options.prior);
                    let stats = ArmStats {
                        alpha: p.alpha,
                        beta: p.beta,
                        epochs: acc.epochs,
                        evidence: acc.evidence,
                        mean: p.mean(),
                        sd: p.sd(),
                        ci95: (
                            stats::beta_quantile(p.alpha, p.beta, 0.025),
                            stats::beta_quantile(p.alpha, p.beta, 0.975),
                        ),
                        outcomes: acc.outcomes,
                    };
                    (key, stats)
                })
                .collect();
            (name, arms)
        })
        .collect();
    PolicyFile {
        format: POLICY_FORMAT.into(),
        version: POLICY_VERSION,
        program_version: program_version.into(),
        git_commit: git_commit.into(),
        options: options.clone(),
        sources: experience.iter().map(|e| e.source.clone()).collect(),
        tables,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pipeline::ai::Outcome;

    fn epoch(attackers: usize, situation: &str, credit: f64, watched: f64) -> Epoch {
        let mut outcomes = BTreeMap::new();
        if credit > 0.0 {
            outcomes.insert(Outcome::GoalFor, 1);
        }
        Epoch { start_ns: TimeNs::ZERO, attackers, play: None, situation: situation.into(), credit, outcomes, watched }
    }

    fn log(opponent: &str, epochs: Vec<Epoch>) -> LogExperience {
        LogExperience {
            source: SourceLog {
                path: format!("{opponent}.mcap"),
                seed: 1,
                opponent: opponent.into(),
                our_team: "blue".into(),
                git_commit: "abc".into(),
                match_s: 60.0,
                epochs: epochs.len(),
                goals_for: 0,
                goals_against: 0,
            },
            epochs,
        }
    }

    /// Known counts give the known posterior: from Beta(1, 1), three full successes and one failure
    /// (credit +1 and -1) give Beta(4, 2); a half-watched neutral epoch adds a quarter to each.
    #[test]
    fn known_counts_give_known_posteriors() {
        let s = "offence_middle_level";
        let epochs = vec![epoch(2, s, 1.0, 1.0), epoch(2, s, 1.0, 1.0), epoch(2, s, 1.0, 1.0), epoch(2, s, -1.0, 1.0)];
        let mut other = epochs.clone();
        other.push(epoch(2, s, 0.0, 0.5));
        let file = fit(&[log("aggressive", epochs), log("defensive", other)], &LearnOptions::default(), "0", "x");
        let a = &file.tables["aggressive"]["attack_2/offence_middle_level"];
        assert_eq!((a.alpha, a.beta, a.epochs), (4.0, 2.0, 4));
        assert!((a.mean - 2.0 / 3.0).abs() < 1e-12);
        assert!((a.sd - (8.0f64 / (36.0 * 7.0)).sqrt()).abs() < 1e-12);
        assert!(a.ci95.0 < a.mean && a.mean < a.ci95.1);
        // Beta(4, 2): the 2.5 % quantile is 0.2835 (tables).
        assert!((a.ci95.0 - 0.2835).abs() < 1e-3, "{:?}", a.ci95);
        let d = &file.tables["defensive"]["attack_2/offence_middle_level"];
        assert_eq!((d.alpha, d.beta), (4.25, 2.25));
        let all = &file.tables[ALL_OPPONENTS]["attack_2/offence_middle_level"];
        assert_eq!((all.alpha, all.beta, all.epochs), (7.25, 3.25, 9));
        assert_eq!(all.outcomes["goal_for"], 6);
    }

    /// The AI's policy takes the opponent's table, or the pooled one, with the evidence capped.
    #[test]
    fn policy_for_an_opponent_caps_the_evidence() {
        let s = "defence_own_third_level";
        let many: Vec<Epoch> = (0..1000).map(|i| epoch(1, s, if i % 4 == 0 { -1.0 } else { 1.0 }, 1.0)).collect();
        let options = LearnOptions { prior_cap: 100.0, ..LearnOptions::default() };
        let file = fit(&[log("aggressive", many)], &options, "0", "x");
        let p = file.policy_for(Some("aggressive"));
        let arm = p.arms["attack_1/defence_own_third_level"];
        assert!((arm.alpha + arm.beta - 102.0).abs() < 1e-9, "{arm:?}");
        assert!((arm.mean() - file.tables["aggressive"]["attack_1/defence_own_third_level"].mean).abs() < 0.01);
        assert!(file.policy_for(Some("balanced")).source.starts_with("all table"));
        assert!(p.adaptive() && !p.online);
    }
}
