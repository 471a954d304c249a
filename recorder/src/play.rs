//! Playing a match: our [`Pipeline`] against the simulator's built-in team,
//! every input and output recorded.
//!
//! The loop is lockstep: the simulator steps its 1 ms physics; at every
//! command interval the pipeline ticks with the simulation time as `now`,
//! and its radio packet goes to our robots' firmware through the
//! simulator's radio. Everything the pipeline consumes (detections or
//! frames, referee updates, ticks) and everything it makes (detections from
//! frames, world, decision, commands, radio) goes to the sink in the order
//! it happened, so the log re-runs exactly.

use crate::sim::{OpponentStyle, Preset, SimConfig, Simulation, TeamControl, auto_calibration};
use crate::{LogEntry, RecorderError};
use pipeline::vision::{BlobMode, ColourCalibration, Vision};
use pipeline::{Message, Pipeline, PipelineConfig, Team, Tick, TimeNs};

/// Who plays whom, and how the cameras deliver.
#[derive(Debug, Clone)]
pub struct MatchSetup {
    /// The simulated world; the team we play is switched to external control.
    pub sim: SimConfig,
    /// The team our pipeline plays (`None`: both teams built in).
    pub our_team: Option<Team>,
    /// How the pipeline plays.
    pub pipeline: PipelineConfig,
}

impl MatchSetup {
    /// Our pipeline as `our_team` against the built-in `opponent` on `preset`, detection-level vision.
    pub fn new(preset: Preset, seed: u64, our_team: Team, opponent: OpponentStyle) -> MatchSetup {
        let mut sim = SimConfig::new(preset, seed);
        match our_team {
            Team::Blue => (sim.blue, sim.yellow) = (TeamControl::External, TeamControl::Builtin(opponent)),
            Team::Yellow => (sim.blue, sim.yellow) = (TeamControl::Builtin(opponent), TeamControl::External),
        }
        let pipeline = pipeline_config(&sim.preset, our_team, seed);
        MatchSetup { sim, our_team: Some(our_team), pipeline }
    }
}

/// The pipeline's configuration for our team on a simulator preset.
pub fn pipeline_config(preset: &Preset, our_team: Team, seed: u64) -> PipelineConfig {
    let mut config = PipelineConfig::new(our_team, preset.field.clone(), seed);
    let r = &preset.robot;
    config.ai.robot = pipeline::ai::RobotGeometry {
        radius_mm: r.radius_mm,
        front_mm: r.front_mm,
        ball_radius_mm: preset.ball.radius_mm,
        max_speed_mm_per_s: r.max_speed_mm_per_s,
        max_accel_mm_per_s2: r.max_accel_mm_per_s2,
        max_kick_mm_per_s: r.max_kick_mm_per_s,
    };
    config.ai.ball_roll_decel_mm_per_s2 = preset.ball.roll_decel_mm_per_s2;
    config.ai.goalie_id = 0;
    config.motion.max_speed_mm_per_s = r.max_speed_mm_per_s;
    config.motion.max_accel_mm_per_s2 = r.max_accel_mm_per_s2 * 0.85;
    config.max_omega_rad_per_s = r.max_omega_rad_per_s * 0.8;
    config.max_alpha_rad_per_s2 = r.max_alpha_rad_per_s2 * 0.8;
    config.planner.robot_radius_mm = r.radius_mm;
    config.world.robot.radius_mm = r.radius_mm;
    config.world.robot.front_mm = r.front_mm;
    config.world.robot.max_speed_mm_per_s = r.max_speed_mm_per_s;
    config.world.robot.max_accel_mm_per_s2 = r.max_accel_mm_per_s2;
    config.world.robot.max_omega_rad_per_s = r.max_omega_rad_per_s;
    config.world.robot.max_alpha_rad_per_s2 = r.max_alpha_rad_per_s2;
    config
}

/// `config` with the settings of a TOML file laid over it (`--config`): any subset of the pipeline's
/// configuration, tables for its parts, e.g. `[ai]` `hysteresis = 0.1`. A key the configuration does
/// not have is refused, naming it.
pub fn overlay_config(config: &PipelineConfig, path: &std::path::Path) -> Result<PipelineConfig, RecorderError> {
    let source = path.display().to_string();
    let bad = |reason: String| RecorderError::Config { path: source.clone(), reason };
    let text = std::fs::read_to_string(path).map_err(|e| RecorderError::io(&source, "read", e))?;
    let overlay: serde_json::Value = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
    let mut merged = serde_json::to_value(config).map_err(|e| bad(e.to_string()))?;
    overlay_value(&mut merged, &overlay, "").map_err(bad)?;
    serde_json::from_value(merged).map_err(|e| bad(format!("{e}; the fields are those `wingers check --set` takes")))
}

fn overlay_value(into: &mut serde_json::Value, over: &serde_json::Value, at: &str) -> Result<(), String> {
    match (into, over) {
        (serde_json::Value::Object(into), serde_json::Value::Object(over)) => {
            for (key, value) in over {
                let path = if at.is_empty() { key.clone() } else { format!("{at}.{key}") };
                let Some(slot) = into.get_mut(key) else {
                    let known: Vec<&str> = into.keys().map(String::as_str).collect();
                    return Err(format!("{path}: no such setting; here there are {}", known.join(", ")));
                };
                overlay_value(slot, value, &path)?;
            }
            Ok(())
        }
        (into, over) => {
            *into = over.clone();
            Ok(())
        }
    }
}

/// The colour calibration a rendered match's vision starts from: voted from the simulator's truth.
pub fn match_calibration(preset: &Preset, seed: u64) -> ColourCalibration {
    auto_calibration(preset, &crate::sim::LightScenario::ALL, 3, seed)
}

/// The vision of a rendered match: `calibration` on the preset's cameras, adaptive blobs.
/// `wingers check` rebuilds it from a log's metadata with this same function.
pub fn match_vision(preset: &Preset, calibration: &ColourCalibration) -> Result<Vision, RecorderError> {
    let cameras = preset.cameras.iter().map(crate::sim::CameraMount::model).collect();
    let mut vision = Vision::new(calibration, cameras, preset.pattern.clone())
        .map_err(|reason| RecorderError::Config { path: "colour calibration".into(), reason })?;
    vision.mode = BlobMode::Adaptive;
    Ok(vision)
}

/// How a match ended.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct MatchResult {
    /// The seed the match was played from: `wingers sim match --seed` plays it again, the same.
    pub seed: u64,
    /// Match time played, seconds.
    pub match_time_s: f64,
    /// Blue's goals.
    pub score_blue: u32,
    /// Yellow's goals.
    pub score_yellow: u32,
    /// Our goals (0 when no team is ours).
    pub goals_for: u32,
    /// Their goals.
    pub goals_against: u32,
    /// Ticks the pipeline ran.
    pub ticks: u64,
    /// Radio commands sent (both teams) and lost on the way.
    pub radio_sent: u64,
    /// Radio commands lost.
    pub radio_lost: u64,
    /// Frames the pipeline could not use.
    pub vision_errors: u64,
    /// Radio packets our robots could not decode.
    pub radio_errors: u64,
    /// Match time of our first kick, seconds.
    pub first_shot_s: Option<f64>,
    /// Rule violations by our team, by kind (each counted once per robot per occurrence).
    pub violations: std::collections::BTreeMap<String, u64>,
    /// Of those, the ones by a robot that a robot of the other team drove into within the last
    /// [`SHOVED_RECENTLY_S`] (a referee would have called that push first).
    pub violations_after_shove: std::collections::BTreeMap<String, u64>,
    /// The first violations, with when and who, for finding out why.
    pub violation_events: Vec<ViolationEvent>,
    /// Pushing fouls the referee called on the other team.
    pub their_pushing_fouls: u64,
}

/// One rule violation by one of our robots.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ViolationEvent {
    /// Match time, seconds.
    pub time_s: f64,
    /// Which rule.
    pub kind: String,
    /// The robot.
    pub robot_id: u8,
    /// Where it was, millimetres.
    pub x_mm: f64,
    /// Where it was, millimetres.
    pub y_mm: f64,
    /// Seconds since a robot of the other team last drove into it, if that was within the last 5 s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shoved_s_ago: Option<f64>,
}

/// How recently a robot must have been driven into for its violation to count as after a shove, seconds.
pub const SHOVED_RECENTLY_S: f64 = 0.5;
/// How long after a shove a listed violation still says when it was, seconds.
const SHOVE_LISTED_S: f64 = 5.0;

/// Violations listed with time and place (the counts go on regardless).
const VIOLATION_EVENTS_KEPT: usize = 50;

impl MatchResult {
    /// Every violation, all kinds together.
    pub fn total_violations(&self) -> u64 {
        self.violations.values().sum()
    }
}

/// Grace after a referee command before the rules it brings are checked (robots need time to comply).
const COMPLY_S: f64 = 2.0;

/// The play state, the referee command that brought it, and since when: the grace for the rule checks.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Grace {
    play: crate::sim::PlayState,
    command_seq: u32,
    since: TimeNs,
}

impl Grace {
    /// Takes the state at `now`; returns the play state before it. Every command brings its own
    /// grace, not only a change of play: the stop at half time after a stop moves the ball to the
    /// centre spot, and robots need the time to clear it as after any other stop.
    fn note(&mut self, play: crate::sim::PlayState, command_seq: u32, now: TimeNs) -> crate::sim::PlayState {
        let previous = self.play;
        if play != previous || command_seq != self.command_seq {
            *self = Grace { play, command_seq, since: now };
        }
        previous
    }

    /// Whether the grace is over at `now`.
    fn settled(&self, now: TimeNs) -> bool {
        (now - self.since).as_secs_f64() > COMPLY_S
    }
}

/// A match being played step by step.
pub struct Match {
    sim: Simulation,
    pipeline: Option<Pipeline>,
    our_team: Option<Team>,
    interval: TimeNs,
    next_tick: TimeNs,
    tick_seq: u64,
    batch: Vec<LogEntry>,
    result: MatchResult,
    /// The grace for the rule checks.
    grace: Grace,
    /// Our goalie, the one robot the defence-area rule allows on the ball there.
    goalie_id: u8,
    /// Violations in progress, so one lasting many ticks counts once.
    violating: std::collections::BTreeSet<(&'static str, u8)>,
    /// The referee's pushing fouls already counted.
    pushing_seen: usize,
}

impl Match {
    /// Sets up the simulator and, for rendered frames, vision calibrated from the simulator's truth.
    pub fn new(setup: MatchSetup) -> Result<Match, RecorderError> {
        let rendered = setup.sim.frames.is_some();
        let preset = setup.sim.preset.clone();
        let seed = setup.sim.seed;
        let sim = Simulation::new(setup.sim);
        let pipeline = match setup.our_team {
            None => None,
            Some(_) if rendered => {
                let vision = match_vision(&preset, &match_calibration(&preset, seed))?;
                Some(Pipeline::with_vision(setup.pipeline.clone(), vision))
            }
            Some(_) => Some(Pipeline::new(setup.pipeline.clone())),
        };
        Ok(Match {
            sim,
            pipeline,
            our_team: setup.our_team,
            interval: setup.pipeline.command_interval_ns,
            next_tick: TimeNs::ZERO,
            tick_seq: 0,
            batch: Vec::new(),
            result: MatchResult { seed, ..MatchResult::default() },
            grace: Grace { play: crate::sim::PlayState::Halt, command_seq: 0, since: TimeNs::ZERO },
            goalie_id: setup.pipeline.ai.goalie_id,
            violating: std::collections::BTreeSet::new(),
            pushing_seen: 0,
        })
    }

    /// Simulation time.
    pub fn now(&self) -> TimeNs {
        self.sim.now()
    }

    /// Whether the match is over.
    pub fn finished(&self) -> bool {
        self.sim.finished()
    }

    /// The simulator (for its referee and radio counts).
    pub fn sim(&self) -> &Simulation {
        &self.sim
    }

    /// Plays until `until` or the end of the match, handing every message to `sink` in order.
    pub fn run_until<E>(&mut self, until: TimeNs, sink: &mut impl FnMut(LogEntry) -> Result<(), E>) -> Result<(), E> {
        while self.sim.now() < until && !self.sim.finished() {
            if self.sim.now() >= self.next_tick {
                self.tick(sink)?;
            }
            self.sim.step(&mut self.batch);
            for entry in std::mem::take(&mut self.batch) {
                self.feed(entry, sink)?;
            }
        }
        Ok(())
    }

    fn tick<E>(&mut self, sink: &mut impl FnMut(LogEntry) -> Result<(), E>) -> Result<(), E> {
        let now_ns = self.sim.now();
        self.next_tick = self.next_tick + self.interval;
        let (Some(pipeline), Some(team)) = (self.pipeline.as_mut(), self.our_team) else { return Ok(()) };
        let tick = Tick { tick_seq: self.tick_seq, now_ns };
        self.tick_seq += 1;
        self.result.ticks += 1;
        let out = pipeline.tick(&tick);
        self.check_rules(team);
        // The packet came from our own encoder; one the robots cannot read is counted, not fatal.
        if self.sim.send_radio(team, &out.radio.bytes).is_err() {
            self.result.radio_errors += 1;
        }
        if self.result.first_shot_s.is_none() && out.commands.commands.iter().any(|c| c.kick_mm_per_s > 0.0) {
            self.result.first_shot_s = Some(now_ns.as_secs_f64());
        }
        sink(LogEntry::at(now_ns, Message::Tick(tick)))?;
        sink(LogEntry::at(now_ns, Message::World(out.world)))?;
        sink(LogEntry::at(now_ns, Message::Decision(out.decision)))?;
        sink(LogEntry::at(now_ns, Message::Commands(out.commands)))?;
        sink(LogEntry::at(now_ns, Message::Radio(out.radio)))
    }

    fn feed<E>(&mut self, entry: LogEntry, sink: &mut impl FnMut(LogEntry) -> Result<(), E>) -> Result<(), E> {
        let Some(pipeline) = self.pipeline.as_mut() else { return sink(entry) };
        match &entry.message {
            Message::Detections(d) => pipeline.on_detections(d),
            Message::Referee(u) => pipeline.on_referee(u),
            Message::CameraFrame(frame) => {
                let made = pipeline.on_frame(frame);
                let (receive_ns, capture_ns) = (entry.receive_ns, entry.capture_ns);
                sink(entry)?;
                return match made {
                    Ok(d) => sink(LogEntry { receive_ns, capture_ns, message: Message::Detections(d) }),
                    Err(_) => {
                        self.result.vision_errors += 1;
                        Ok(())
                    }
                };
            }
            _ => {}
        }
        sink(entry)
    }

    /// Counts our robots breaking the rules the referee enforces: distance
    /// to the ball and speed when play is stopped or the other side restarts,
    /// field players on the ball in a defence area, our half before a kick-off, and the pushing fouls
    /// the referee calls on us.
    fn check_rules(&mut self, team: Team) {
        use crate::sim::PlayState;
        let now = self.sim.now();
        let play = self.sim.referee.play();
        let previous = self.grace.note(play, self.sim.referee.command_seq(), now);
        // The kick-off may be taken: from now the ball is the kicker's, and everyone must be home.
        let kickoff_starts = matches!(play, PlayState::Kickoff(_)) && matches!(previous, PlayState::PrepareKickoff(_));
        let settled = self.grace.settled(now);
        let physics = &self.sim.physics;
        let f = &physics.field;
        let own = crate::sim::defended_side(team, self.sim.referee.stage());
        let ball = physics.ball.pos;
        let goalie_id = self.goalie_id;
        let mut now_violating = std::collections::BTreeSet::new();
        for r in physics.robots.iter().filter(|r| r.team == team && r.active) {
            let keep_away = match play {
                PlayState::Stop => true,
                // The side taking a kick-off or free kick may come to the ball.
                PlayState::PrepareKickoff(t) | PlayState::FreeKick(t) | PlayState::Kickoff(t) => t != team,
                _ => false,
            };
            if settled && keep_away && r.pos.dist(ball) < 500.0 - 50.0 {
                now_violating.insert(("ball_distance", r.robot_id));
            }
            if settled && play == PlayState::Stop && r.vel.norm() > 1500.0 + 100.0 {
                now_violating.insert(("stop_speed", r.robot_id));
            }
            // The rule is about the ball: a field player touching it while partly inside
            // either defence area (being pushed into one is not a foul).
            let on_ball = physics.ball.held_by == Some((team, r.robot_id))
                || (physics.last_touch == Some((team, r.robot_id))
                    && r.pos.dist(ball) < physics.robot_spec.radius_mm + physics.ball_spec.radius_mm + 10.0);
            if r.robot_id != goalie_id
                && on_ball
                && matches!(play, PlayState::Running | PlayState::FreeKick(_) | PlayState::Kickoff(_))
            {
                let partly_inside =
                    |side: pipeline::Side| f.near_defence_area(side, r.pos.point(), physics.robot_spec.radius_mm);
                if partly_inside(own) || partly_inside(own.opposite()) {
                    now_violating.insert(("defence_area_touch", r.robot_id));
                }
            }
            if kickoff_starts && r.pos.x * own.sign() < -physics.robot_spec.radius_mm {
                now_violating.insert(("kickoff_half", r.robot_id));
            }
        }
        let mut new: Vec<(&'static str, u8)> = now_violating.difference(&self.violating).copied().collect();
        // A pushing foul is called once, by the referee, as it happens.
        let fouls = self.sim.referee.pushing_fouls();
        new.extend(fouls[self.pushing_seen..].iter().filter(|f| f.team == team).map(|f| ("pushing", f.robot_id)));
        self.pushing_seen = fouls.len();
        for (kind, robot_id) in new {
            self.note_violation(team, kind, robot_id);
        }
        self.violating = now_violating;
    }

    /// Counts one violation of `kind` by our robot `robot_id`, and lists it while the list has room.
    fn note_violation(&mut self, team: Team, kind: &'static str, robot_id: u8) {
        let now = self.sim.now();
        *self.result.violations.entry(kind.to_string()).or_default() += 1;
        let robot = self.sim.physics.robots.iter().find(|r| r.team == team && r.robot_id == robot_id);
        if robot.is_some_and(|r| r.shoved_s_ago <= SHOVED_RECENTLY_S) {
            *self.result.violations_after_shove.entry(kind.to_string()).or_default() += 1;
        }
        if self.result.violation_events.len() < VIOLATION_EVENTS_KEPT
            && let Some(r) = robot
        {
            self.result.violation_events.push(ViolationEvent {
                time_s: now.as_secs_f64(),
                kind: kind.to_string(),
                robot_id,
                x_mm: r.pos.x,
                y_mm: r.pos.y,
                shoved_s_ago: (r.shoved_s_ago <= SHOVE_LISTED_S).then_some(r.shoved_s_ago),
            });
        }
    }

    /// The result so far.
    pub fn result(&self) -> MatchResult {
        let mut r = self.result.clone();
        r.match_time_s = self.sim.now().as_secs_f64();
        r.score_blue = self.sim.referee.score_blue;
        r.score_yellow = self.sim.referee.score_yellow;
        (r.goals_for, r.goals_against) = match self.our_team {
            Some(Team::Blue) => (r.score_blue, r.score_yellow),
            Some(Team::Yellow) => (r.score_yellow, r.score_blue),
            None => (0, 0),
        };
        r.their_pushing_fouls =
            self.sim.referee.pushing_fouls().iter().filter(|f| Some(f.team) != self.our_team).count() as u64;
        r.radio_sent = self.sim.radio_sent;
        r.radio_lost = self.sim.radio_lost;
        r
    }
}

/// Plays one whole match (or until `until`) without recording it.
pub fn play_unrecorded(setup: MatchSetup, until: Option<TimeNs>) -> Result<MatchResult, RecorderError> {
    let mut game = Match::new(setup)?;
    let until = until.unwrap_or(TimeNs::from_secs(1_000_000));
    game.run_until(until, &mut |_entry| Ok::<(), RecorderError>(()))?;
    Ok(game.result())
}

/// A tournament's summary: our results over many matches.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TournamentSummary {
    /// Matches played.
    pub matches: usize,
    /// Won, drawn, lost.
    pub wins: usize,
    /// Drawn.
    pub draws: usize,
    /// Lost.
    pub losses: usize,
    /// Share of matches won.
    pub win_rate: f64,
    /// 95 % Wilson interval of the win rate.
    pub win_rate_ci95: (f64, f64),
    /// Mean goals for per match.
    pub goals_for_mean: f64,
    /// Mean goals against per match.
    pub goals_against_mean: f64,
    /// Mean goal difference and its 95 % interval (normal approximation).
    pub goal_difference_mean: f64,
    /// 95 % interval of the mean goal difference.
    pub goal_difference_ci95: (f64, f64),
    /// Rule violations, all matches, by kind.
    pub violations: std::collections::BTreeMap<String, u64>,
    /// Of those, the ones just after a robot of the other team drove into ours, by kind.
    pub violations_after_shove: std::collections::BTreeMap<String, u64>,
    /// Rule violations per match, all kinds.
    pub violations_per_match: f64,
    /// Exact 95 % interval of the violations per match (Garwood's, the count taken as Poisson): a
    /// rare kind of foul varies so much between runs of a few hundred matches that two counts are
    /// told apart only where their intervals are.
    pub violations_per_match_ci95: (f64, f64),
    /// Median match time of our first kick, seconds.
    pub first_shot_median_s: Option<f64>,
    /// Pushing fouls called on the other team, all matches.
    pub their_pushing_fouls: u64,
}

/// Summarises match results.
pub fn summarise(results: &[MatchResult]) -> TournamentSummary {
    let n = results.len();
    let wins = results.iter().filter(|r| r.goals_for > r.goals_against).count();
    let draws = results.iter().filter(|r| r.goals_for == r.goals_against).count();
    let nf = n.max(1) as f64;
    let p = wins as f64 / nf;
    // Wilson score interval at z = 1.96.
    let z = 1.96f64;
    let denom = 1.0 + z * z / nf;
    let centre = (p + z * z / (2.0 * nf)) / denom;
    let half = z * (p * (1.0 - p) / nf + z * z / (4.0 * nf * nf)).sqrt() / denom;
    let diffs: Vec<f64> = results.iter().map(|r| f64::from(r.goals_for) - f64::from(r.goals_against)).collect();
    let mean = diffs.iter().sum::<f64>() / nf;
    let var = if n > 1 { diffs.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (nf - 1.0) } else { 0.0 };
    let se = (var / nf).sqrt();
    let total = |by_kind: fn(&MatchResult) -> &std::collections::BTreeMap<String, u64>| {
        let mut all = std::collections::BTreeMap::new();
        for r in results {
            for (k, v) in by_kind(r) {
                *all.entry(k.clone()).or_default() += v;
            }
        }
        all
    };
    let violations = total(|r| &r.violations);
    let violations_after_shove = total(|r| &r.violations_after_shove);
    let count: u64 = violations.values().sum();
    let (low, high) = poisson_ci95(count);
    let mut shots: Vec<f64> = results.iter().filter_map(|r| r.first_shot_s).collect();
    shots.sort_by(f64::total_cmp);
    TournamentSummary {
        matches: n,
        wins,
        draws,
        losses: n - wins - draws,
        win_rate: p,
        win_rate_ci95: ((centre - half).max(0.0), (centre + half).min(1.0)),
        goals_for_mean: results.iter().map(|r| f64::from(r.goals_for)).sum::<f64>() / nf,
        goals_against_mean: results.iter().map(|r| f64::from(r.goals_against)).sum::<f64>() / nf,
        goal_difference_mean: mean,
        goal_difference_ci95: (mean - 1.96 * se, mean + 1.96 * se),
        violations,
        violations_after_shove,
        violations_per_match: count as f64 / nf,
        violations_per_match_ci95: (low / nf, high / nf),
        first_shot_median_s: shots.get(shots.len() / 2).copied(),
        their_pushing_fouls: results.iter().map(|r| r.their_pushing_fouls).sum(),
    }
}

/// The exact (Garwood) 95 % interval of a Poisson mean from one count: the means under which a
/// count this high, and one this low, each has a chance of 2.5 %.
fn poisson_ci95(count: u64) -> (f64, f64) {
    // P(X <= k) for X ~ Poisson(mean), its terms summed in logs: e^-mean alone underflows past a
    // mean of about 745, which a tournament with behaviours switched off can reach.
    let cdf = |k: u64, mean: f64| -> f64 {
        if mean <= 0.0 {
            return 1.0;
        }
        let mut log_term = -mean;
        let mut log_terms = vec![log_term];
        for i in 1..=k {
            log_term += (mean / i as f64).ln();
            log_terms.push(log_term);
        }
        let top = log_terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (top.exp() * log_terms.iter().map(|t| (t - top).exp()).sum::<f64>()).min(1.0)
    };
    // The mean at which P(X <= k) falls to `chance`, by bisection (it falls as the mean grows).
    let mean_where = |k: u64, chance: f64| {
        let (mut lo, mut hi) = (0.0f64, 10.0 + 4.0 * count as f64);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if cdf(k, mid) > chance {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    };
    // P(X >= count) = 2.5 % below, P(X <= count) = 2.5 % above.
    let low = if count == 0 { 0.0 } else { mean_where(count - 1, 0.975) };
    (low, mean_where(count, 0.025))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The interval of a Poisson count is the exact one the chi-square tables give (the Wilson–Hilferty
    /// approximation for a count of 1000), for large counts too.
    #[test]
    fn poisson_interval_matches_the_tables() {
        for (count, low, high) in
            [(0, 0.0, 3.689), (1, 0.0253, 5.572), (13, 6.922, 22.230), (26, 16.984, 38.097), (1000, 938.97, 1063.95)]
        {
            let (l, h) = poisson_ci95(count);
            let tolerance = if count > 100 { 0.1 } else { 2e-3 };
            assert!((l - low).abs() < tolerance && (h - high).abs() < tolerance, "{count}: {l} {h}");
        }
    }

    /// The tournament's counts add up each match's, those after a shove apart and among them.
    #[test]
    fn violations_after_a_shove_are_summed_apart() {
        let one = |all: u64, shoved: u64| MatchResult {
            violations: [("ball_distance".to_string(), all)].into(),
            violations_after_shove: if shoved > 0 { [("ball_distance".to_string(), shoved)].into() } else { [].into() },
            ..Default::default()
        };
        let s = summarise(&[one(3, 1), one(2, 0), one(4, 4)]);
        assert_eq!(s.violations["ball_distance"], 9);
        assert_eq!(s.violations_after_shove["ball_distance"], 5);
    }

    /// The rules are checked two seconds after a command, a command that leaves play as it was
    /// (a stop after a stop) included, and after a change of play that no command made.
    #[test]
    fn every_command_brings_its_own_grace() {
        use crate::sim::PlayState;
        let s = |secs: f64| TimeNs((secs * 1e9) as i64);
        let mut grace = Grace { play: PlayState::Halt, command_seq: 0, since: TimeNs::ZERO };
        assert_eq!(grace.note(PlayState::Stop, 1, s(10.0)), PlayState::Halt);
        assert!(!grace.settled(s(11.9)) && grace.settled(s(12.1)));
        assert_eq!(grace.note(PlayState::Stop, 1, s(12.1)), PlayState::Stop);
        assert!(grace.settled(s(12.1)), "the same command again: no new grace");
        grace.note(PlayState::Stop, 2, s(12.5));
        assert!(!grace.settled(s(14.0)) && grace.settled(s(14.6)));
        grace.note(PlayState::Running, 2, s(20.0));
        assert!(!grace.settled(s(21.0)), "a free kick taken is a change of play without a command");
    }

    #[test]
    fn a_config_file_overlays_the_settings_it_names_and_refuses_unknown_ones() {
        let preset = Preset::load("small-2005").unwrap();
        let base = pipeline_config(&preset, Team::Blue, 1);
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("team.toml");
        std::fs::write(&file, "[ai]\nhysteresis = 0.25\n").unwrap();
        let c = overlay_config(&base, &file).unwrap();
        assert_eq!(c.ai.hysteresis, 0.25);
        assert_eq!(serde_json::to_value(&c.planner).unwrap(), serde_json::to_value(&base.planner).unwrap());
        std::fs::write(&file, "[ai]\nhysterisis = 0.25\n").unwrap();
        let e = overlay_config(&base, &file).unwrap_err().to_string();
        assert!(e.contains("team.toml") && e.contains("ai.hysterisis: no such setting"), "{e}");
        assert!(e.contains("hysteresis"), "the known settings are listed: {e}");
    }
}
