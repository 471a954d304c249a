//! The learning loop end to end through the libraries: short detection-level
//! matches recorded to logs, `learn` over them into a policy file that reads
//! back, the policy played (Thompson draws and online updates) twice with the
//! same outputs, and its log re-run identical by `check`, since the draws and
//! the online posteriors are pipeline state fed only by recorded inputs; the
//! same for a match that explores every split.
//! The binary's `wingers learn` is run in `tests/cli.rs`.

use analyzer::learn::{LearnOptions, PolicyFile, learn};
use analyzer::{CheckOptions, check_log};
use pipeline::ai::{ArmChoice, Play, Policy};
use pipeline::{Message, Team, TimeNs};
use recorder::play::{Match, MatchSetup};
use recorder::sim::{OpponentStyle, Preset};
use recorder::{LogEntry, LogMeta, LogWriter, WriterOptions};
use std::path::{Path, PathBuf};

const MATCH: TimeNs = TimeNs::from_secs(15);

fn setup(seed: u64, opponent: OpponentStyle, policy: Option<&Policy>) -> MatchSetup {
    let mut setup = MatchSetup::new(Preset::load("div-b").unwrap(), seed, Team::Blue, opponent);
    if let Some(p) = policy {
        setup.pipeline.ai.policy = p.clone();
    }
    setup
}

/// Records a match with the metadata `sim match` writes for a detection-level match of ours as blue.
fn record(path: &Path, seed: u64, opponent: OpponentStyle, policy: Option<&Policy>) {
    let setup = setup(seed, opponent, policy);
    let mut meta = LogMeta::new("0.0.0", "test", seed);
    meta.config_toml = toml::to_string(&setup.sim.preset).unwrap();
    let style = format!("{opponent:?}").to_lowercase();
    for (k, v) in [("blue", "wingers"), ("yellow", style.as_str()), ("vision", "detections"), ("our_team", "blue")] {
        meta.extra.insert(k.into(), v.into());
    }
    meta.extra.insert("pipeline_config".into(), serde_json::to_string(&setup.pipeline).unwrap());
    let writer = LogWriter::create(path, &meta, WriterOptions::default()).unwrap();
    let mut game = Match::new(setup).unwrap();
    game.run_until(MATCH, &mut |e| writer.write(e)).unwrap();
    writer.finish().unwrap();
}

/// Every message of a match, unrecorded.
fn messages(seed: u64, policy: &Policy) -> Vec<LogEntry> {
    let mut game = Match::new(setup(seed, OpponentStyle::Aggressive, Some(policy))).unwrap();
    let mut out = Vec::new();
    game.run_until(MATCH, &mut |e| {
        out.push(e);
        Ok::<(), ()>(())
    })
    .unwrap();
    out
}

fn decisions(entries: &[LogEntry]) -> Vec<String> {
    entries
        .iter()
        .filter_map(|e| match &e.message {
            Message::Decision(d) => Some(d.root.children.get(1).map(|c| c.reason.clone()).unwrap_or_default()),
            _ => None,
        })
        .collect()
}

#[test]
fn learn_fits_logs_and_a_learnt_policy_replays_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let logs: Vec<PathBuf> = [(1, OpponentStyle::Aggressive), (2, OpponentStyle::Defensive)]
        .iter()
        .map(|&(seed, style)| {
            let path = dir.path().join(format!("train-{seed}.mcap"));
            record(&path, seed, style, None);
            path
        })
        .collect();
    let seen = std::sync::atomic::AtomicUsize::new(0);
    let options = LearnOptions { min_evidence: 1.0, ..LearnOptions::default() };
    let file = learn(&logs, &options, "0.0.0", "test", &|done, total| {
        assert!(done <= total && total == 2);
        seen.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    })
    .unwrap();
    assert_eq!(seen.into_inner(), 2);
    assert_eq!(file.sources.len(), 2);
    assert_eq!(file.sources[0].opponent, "aggressive");
    assert_eq!(file.sources[1].opponent, "defensive");
    // A decision epoch a second of running play: some in 15 s of match.
    let epochs: usize = file.sources.iter().map(|s| s.epochs).sum();
    assert!(epochs >= 8, "{:?}", file.sources);
    // Each epoch is a trial for its split's arm and for its play's.
    let all = &file.tables["all"];
    let family = |prefix: &str| all.iter().filter(|(k, _)| k.starts_with(prefix)).map(|(_, a)| a.epochs).sum::<u64>();
    assert_eq!(family("attack_") as usize, epochs);
    assert_eq!(family("play_") as usize, epochs);
    for (key, a) in all {
        assert!((key.starts_with("attack_") || key.starts_with("play_")) && key.contains('/'), "{key}");
        assert!(a.ci95.0 <= a.mean && a.mean <= a.ci95.1 && a.sd > 0.0, "{key}: {a:?}");
    }
    let path = dir.path().join("policy.json");
    file.write(&path).unwrap();
    let back = PolicyFile::read(&path).unwrap();
    assert_eq!(back, file);
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("\"format\": \"wingers-policy\"") && text.contains("train-1.mcap"));

    // Thompson draws and online updates, from the pipeline's seed: the same match twice is the same.
    // Fifteen seconds of play rarely tries two splits in one situation, and a draw counts only against
    // another split's, so every split gets a posterior in every situation seen, the more attackers the
    // better, for the policy to have something to choose by.
    let mut policy = back.policy_for(Some("aggressive"));
    let situations: std::collections::BTreeSet<String> =
        file.tables["all"].keys().filter_map(|k| k.split_once('/')).map(|(_, s)| s.to_owned()).collect();
    for s in &situations {
        for k in 1..=5usize {
            let key = format!("attack_{k}/{s}");
            policy.arms.entry(key).or_insert(pipeline::ai::BetaPosterior::new(10.0 * k as f64, 60.0 - 10.0 * k as f64));
        }
        // Direct play the better, so the replay below covers a play the plain team never makes.
        policy.arms.insert(format!("play_passing/{s}"), pipeline::ai::BetaPosterior::new(20.0, 40.0));
        policy.arms.insert(format!("play_direct/{s}"), pipeline::ai::BetaPosterior::new(40.0, 20.0));
    }
    policy.online = true;
    let (a, b) = (messages(7, &policy), messages(7, &policy));
    assert!(a == b, "the same match with the same policy differs");
    // And the policy is used: the splits differ from the unlearned team's somewhere, and it plays direct.
    let plain = messages(7, &Policy::default());
    assert!(decisions(&a) != decisions(&plain), "the policy changed no split");
    let direct = |entries: &[LogEntry]| {
        entries.iter().any(|e| match &e.message {
            Message::Decision(d) => ArmChoice::from_decision(d).is_some_and(|c| c.play == Some(Play::Direct)),
            _ => false,
        })
    };
    assert!(direct(&a) && !direct(&plain), "the policy's play was not played");

    // A log played with the policy re-runs identical from its own metadata.
    let played = dir.path().join("played.mcap");
    record(&played, 7, OpponentStyle::Aggressive, Some(&policy));
    let report = check_log(&played, &CheckOptions::default(), &|_| {}).unwrap();
    assert!(report.identical(), "{report}");
}

#[test]
fn a_policy_file_of_another_kind_is_refused_with_what_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("p.json");
    std::fs::write(&path, "{\"format\": \"something\"}").unwrap();
    let e = PolicyFile::read(&path).unwrap_err().to_string();
    assert!(e.contains("wingers learn"), "{e}");
    std::fs::write(&path, "{\"format\": \"wingers-policy\", \"version\": 99}").unwrap();
    let e = PolicyFile::read(&path).unwrap_err().to_string();
    assert!(e.contains("version 99"), "{e}");
}

/// Exploring from no experience at all, the team tries splits the plain team does not, and the match
/// re-runs identical: the draws of unseen splits come from the pipeline's seed too.
#[test]
fn an_exploring_match_tries_other_splits_and_replays_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let policy = Policy { explore: true, ..Policy::default() };
    let explored = messages(11, &policy);
    assert!(decisions(&explored) != decisions(&messages(11, &Policy::default())), "exploring changed no split");
    let played = dir.path().join("explored.mcap");
    record(&played, 11, OpponentStyle::Aggressive, Some(&policy));
    let report = check_log(&played, &CheckOptions::default(), &|_| {}).unwrap();
    assert!(report.identical(), "{report}");
}
