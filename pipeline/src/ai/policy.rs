//! Learnt behaviour success: what a behaviour assignment led to, and how
//! that experience feeds back into the next assignment.
//!
//! A *decision epoch* starts once a second of running play: the split of
//! the field robots between attack and defence (the arm, `attack_K` for K
//! attackers) and the attack's play (the arm `play_passing` or
//! `play_direct`: passes to receivers, or shots and carries only), in the
//! situation they were chosen in (offence, defence or a contested ball; the
//! ball's third of the field; leading, level or trailing). Over the
//! following horizon the [`ExperienceTracker`] watches for outcomes (goals,
//! shots on goal, possession won or lost) and credits each to every open
//! epoch, discounted by the time since the epoch began; the epoch's reward in
//! [0, 1] is a fractional Bernoulli trial for each of its two arms, so both
//! families learn from every epoch.
//! The same tracker runs offline over logs (the learner in `analyzer`) and
//! online inside the AI, so both see the same epochs and rewards.
//!
//! A [`Policy`] carries Beta posteriors per arm and situation. The AI draws
//! a success rate from each posterior once an epoch (Thompson sampling from
//! a generator seeded by the pipeline's seed, so a replay draws the same
//! numbers) and scales each split's success estimate by its draw relative
//! to the other splits'; the play with the better draw is played (passing
//! until both plays have evidence enough). Arms that did well are chosen
//! more often, without losing the exploration the posterior's spread gives.
//! With `online` on, closed epochs update the posteriors during the match.
//! With `explore` on, arms with little or no experience draw from the prior
//! as well, so a split or play the heuristic never picks still gets tried in
//! training matches.
//!
//! ```
//! use pipeline::ai::BetaPosterior;
//!
//! let p = BetaPosterior::new(1.0, 1.0).updated(0.75, 4.0);
//! assert_eq!((p.alpha, p.beta), (4.0, 2.0));
//! assert!((p.mean() - 4.0 / 6.0).abs() < 1e-12);
//! ```

use crate::geom::Vec2;
use crate::{
    Decision, DecisionNode, FieldGeometry, Possession, RefereeUpdate, SeededRng, Side, Team, TimeNs, WorldState,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The generator stream of the policy's draws (apart from the planners').
const POLICY_STREAM: u64 = 0x5EED_B0DD;

/// A Beta distribution over an arm's success rate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BetaPosterior {
    /// Successes plus the prior's.
    pub alpha: f64,
    /// Failures plus the prior's.
    pub beta: f64,
}

impl BetaPosterior {
    /// Beta(`alpha`, `beta`); non-finite or non-positive parameters become 1.
    pub fn new(alpha: f64, beta: f64) -> BetaPosterior {
        let fix = |v: f64| if v.is_finite() && v > 0.0 { v } else { 1.0 };
        BetaPosterior { alpha: fix(alpha), beta: fix(beta) }
    }

    /// After a fractional Bernoulli trial: `reward` in [0, 1] with weight `weight`.
    pub fn updated(self, reward: f64, weight: f64) -> BetaPosterior {
        let r = if reward.is_finite() { reward.clamp(0.0, 1.0) } else { 0.5 };
        let w = if weight.is_finite() { weight.max(0.0) } else { 0.0 };
        BetaPosterior { alpha: self.alpha + w * r, beta: self.beta + w * (1.0 - r) }
    }

    /// The posterior mean.
    pub fn mean(&self) -> f64 {
        self.alpha / (self.alpha + self.beta)
    }

    /// The posterior standard deviation.
    pub fn sd(&self) -> f64 {
        let n = self.alpha + self.beta;
        libm::sqrt(self.alpha * self.beta / (n * n * (n + 1.0)))
    }

    /// A draw, from the gamma draws of Marsaglia and Tsang.
    pub fn sample(&self, rng: &mut SeededRng) -> f64 {
        let x = gamma(self.alpha, rng);
        let y = gamma(self.beta, rng);
        if x + y > 0.0 { x / (x + y) } else { self.mean() }
    }
}

/// A Gamma(`shape`, 1) draw (Marsaglia and Tsang, 2000; shapes below 1 boosted by a uniform power).
fn gamma(shape: f64, rng: &mut SeededRng) -> f64 {
    if shape < 1.0 {
        let u = 1.0 - rng.unit();
        return gamma(shape + 1.0, rng) * libm::pow(u, 1.0 / shape);
    }
    let d = shape - 1.0 / 3.0;
    let c = 1.0 / libm::sqrt(9.0 * d);
    // The acceptance rate is above 95 % for every shape; the bound only keeps a broken generator from looping.
    for _ in 0..1000 {
        let x = rng.normal();
        let v = 1.0 + c * x;
        if v <= 0.0 {
            continue;
        }
        let v = v * v * v;
        let u = 1.0 - rng.unit();
        if libm::log(u) < 0.5 * x * x + d - d * v + d * libm::log(v) {
            return d * v;
        }
    }
    shape
}

/// How outcomes are credited to the epochs before them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CreditConfig {
    /// Time between decision epochs in running play.
    pub epoch_interval_ns: TimeNs,
    /// How long after an epoch starts its outcomes count.
    pub horizon_ns: TimeNs,
    /// An outcome's credit halves with every this much time after the epoch started.
    pub half_life_ns: TimeNs,
    /// Value of our goal (a goal against counts the negative).
    pub goal: f64,
    /// Value of our shot on goal (theirs counts the negative).
    pub shot: f64,
    /// Value of winning the ball (losing it counts the negative).
    pub possession: f64,
    /// Slowest ball that counts as a shot, millimetres per second.
    pub shot_speed_mm_per_s: f64,
}

impl Default for CreditConfig {
    fn default() -> CreditConfig {
        CreditConfig {
            epoch_interval_ns: TimeNs::from_millis(1000),
            horizon_ns: TimeNs::from_millis(8000),
            half_life_ns: TimeNs::from_millis(3000),
            goal: 1.0,
            shot: 0.3,
            possession: 0.1,
            shot_speed_mm_per_s: 1500.0,
        }
    }
}

/// Something that happened that says how well we played.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// We scored.
    GoalFor,
    /// They scored.
    GoalAgainst,
    /// We kicked the ball towards their goal's mouth.
    ShotFor,
    /// They kicked it towards ours.
    ShotAgainst,
    /// We took the ball from them.
    PossessionWon,
    /// They took it from us.
    PossessionLost,
}

impl Outcome {
    /// Every outcome, in order.
    pub const ALL: [Outcome; 6] = [
        Outcome::GoalFor,
        Outcome::GoalAgainst,
        Outcome::ShotFor,
        Outcome::ShotAgainst,
        Outcome::PossessionWon,
        Outcome::PossessionLost,
    ];

    /// Its value under `credit`, before discounting.
    pub fn value(self, credit: &CreditConfig) -> f64 {
        match self {
            Outcome::GoalFor => credit.goal,
            Outcome::GoalAgainst => -credit.goal,
            Outcome::ShotFor => credit.shot,
            Outcome::ShotAgainst => -credit.shot,
            Outcome::PossessionWon => credit.possession,
            Outcome::PossessionLost => -credit.possession,
        }
    }

    /// Its name, as in the policy file.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::GoalFor => "goal_for",
            Outcome::GoalAgainst => "goal_against",
            Outcome::ShotFor => "shot_for",
            Outcome::ShotAgainst => "shot_against",
            Outcome::PossessionWon => "possession_won",
            Outcome::PossessionLost => "possession_lost",
        }
    }
}

/// How the attack plays the ball, the second family of arms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Play {
    /// The handler passes to a receiver when that is clearly better than its shot.
    Passing,
    /// The handler shoots or carries the ball forward; the other attackers support.
    Direct,
}

impl Play {
    /// Both plays, the default first.
    pub const ALL: [Play; 2] = [Play::Passing, Play::Direct];

    /// Its word in the attack's reason.
    pub fn word(self) -> &'static str {
        match self {
            Play::Passing => "passing",
            Play::Direct => "direct",
        }
    }

    /// Its arm's name: `play_passing` or `play_direct`.
    pub fn arm_name(self) -> String {
        format!("play_{}", self.word())
    }

    fn from_word(word: &str) -> Option<Play> {
        Play::ALL.into_iter().find(|p| p.word() == word)
    }
}

/// The arms and situation of one tick's split, read from its decision tree.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ArmChoice {
    /// Robots in the attack.
    pub attackers: usize,
    /// The attack's play (`None` in logs recorded before the AI wrote it).
    pub play: Option<Play>,
    /// The situation the split was weighed in: `offence|defence|contest` and the ball's zone, e.g. `offence_middle`.
    pub situation: String,
}

impl ArmChoice {
    /// The split of `decision`, if it holds one (only running play does). The AI writes the number of
    /// attackers first in the split's reason, and the play (`play direct`) and the situation last in the
    /// attack's; reading them back from the tree lets the learner use logs recorded before any policy
    /// existed.
    pub fn from_decision(decision: &Decision) -> Option<ArmChoice> {
        let split = find(&decision.root, "attack_defence")?;
        let attackers: usize = split.reason.split_whitespace().next()?.parse().ok()?;
        let attack = split.children.iter().find(|c| c.behaviour == "attack")?;
        let (before, situation) = attack.reason.rsplit_once("situation ")?;
        let situation = situation.trim();
        if situation.is_empty() || situation.contains(char::is_whitespace) {
            return None;
        }
        let play = before.split(';').find_map(|part| Play::from_word(part.trim().strip_prefix("play ")?));
        Some(ArmChoice { attackers, play, situation: situation.to_owned() })
    }
}

fn find<'a>(node: &'a DecisionNode, behaviour: &str) -> Option<&'a DecisionNode> {
    if node.behaviour == behaviour {
        return Some(node);
    }
    node.children.iter().find_map(|c| find(c, behaviour))
}

/// The arm's name for `attackers` robots in the attack.
pub fn arm_name(attackers: usize) -> String {
    format!("attack_{attackers}")
}

/// The score from our side: `leading`, `level` or `trailing`.
pub fn score_state(ours: u32, theirs: u32) -> &'static str {
    match ours.cmp(&theirs) {
        std::cmp::Ordering::Greater => "leading",
        std::cmp::Ordering::Equal => "level",
        std::cmp::Ordering::Less => "trailing",
    }
}

/// The key of a split's arm in a situation: `attack_3/offence_middle_level`.
pub fn arm_key(attackers: usize, situation: &str, score: &str) -> String {
    named_arm_key(&arm_name(attackers), situation, score)
}

/// The key of the arm named `arm` in a situation: `play_direct/offence_middle_level`.
pub fn named_arm_key(arm: &str, situation: &str, score: &str) -> String {
    format!("{arm}/{situation}_{score}")
}

/// One decision epoch and what followed it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Epoch {
    /// When it started.
    pub start_ns: TimeNs,
    /// Robots in the attack.
    pub attackers: usize,
    /// The attack's play, when the decision said.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub play: Option<Play>,
    /// The situation with the score, e.g. `offence_middle_level`.
    pub situation: String,
    /// Discounted sum of the outcomes' values.
    pub credit: f64,
    /// Outcomes within the horizon, by kind.
    pub outcomes: BTreeMap<Outcome, u32>,
    /// Share of the horizon the epoch was watched for (1 unless the log ended first).
    pub watched: f64,
}

impl Epoch {
    /// Its reward in [0, 1]: 0.5 for nothing, 1 for a goal of ours at once, 0 for one of theirs.
    pub fn reward(&self) -> f64 {
        let r = 0.5 + 0.5 * self.credit;
        if r.is_finite() { r.clamp(0.0, 1.0) } else { 0.5 }
    }

    /// The key of its split's arm and situation.
    pub fn key(&self) -> String {
        self.key_of(&arm_name(self.attackers))
    }

    /// The keys of every arm it is a trial for: its split's and, when known, its play's.
    pub fn keys(&self) -> Vec<String> {
        let mut keys = vec![self.key()];
        keys.extend(self.play.map(|p| self.key_of(&p.arm_name())));
        keys
    }

    fn key_of(&self, arm: &str) -> String {
        format!("{arm}/{}", self.situation)
    }
}

/// Decision epochs and their outcomes, fed the same inputs online (inside the AI) and offline
/// (from a log's referee, world and decision messages).
#[derive(Debug, Clone)]
pub struct ExperienceTracker {
    credit: CreditConfig,
    our_team: Team,
    score: Option<(u32, u32)>,
    pending: Vec<Outcome>,
    holder: Option<Team>,
    shot_running: bool,
    next_epoch_ns: Option<TimeNs>,
    open: Vec<Epoch>,
    closed: Vec<Epoch>,
}

impl ExperienceTracker {
    /// A tracker for `our_team`.
    pub fn new(credit: CreditConfig, our_team: Team) -> ExperienceTracker {
        ExperienceTracker {
            credit,
            our_team,
            score: None,
            pending: Vec::new(),
            holder: None,
            shot_running: false,
            next_epoch_ns: None,
            open: Vec::new(),
            closed: Vec::new(),
        }
    }

    /// The score from the referee, ours then theirs.
    pub fn score(&self) -> (u32, u32) {
        self.score.unwrap_or((0, 0))
    }

    /// A referee update: a goal shows as a rise of a score, credited at the next tick.
    pub fn on_referee(&mut self, update: &RefereeUpdate) {
        let now = match self.our_team {
            Team::Blue => (update.score_blue, update.score_yellow),
            Team::Yellow => (update.score_yellow, update.score_blue),
        };
        if let Some((ours, theirs)) = self.score {
            for _ in ours..now.0.max(ours) {
                self.pending.push(Outcome::GoalFor);
            }
            for _ in theirs..now.1.max(theirs) {
                self.pending.push(Outcome::GoalAgainst);
            }
        }
        self.score = Some(now);
    }

    /// A tick's world, before the AI decides: outcomes seen in it are credited, and epochs whose
    /// horizon has passed are closed. `own_side` is the side we defend now.
    pub fn on_world(&mut self, world: &WorldState, own_side: Side, field: &FieldGeometry) {
        let now = world.now_ns;
        let mut seen = std::mem::take(&mut self.pending);
        if let Possession::Robot { team, .. } = world.possession {
            match self.holder {
                Some(h) if h != team && team == self.our_team => seen.push(Outcome::PossessionWon),
                Some(h) if h != team => seen.push(Outcome::PossessionLost),
                _ => {}
            }
            self.holder = Some(team);
        }
        let shot = world.ball.as_ref().and_then(|b| {
            shot_towards(
                Vec2::new(b.x_mm, b.y_mm),
                Vec2::new(b.vx_mm_per_s, b.vy_mm_per_s),
                own_side,
                field,
                &self.credit,
            )
        });
        if let Some(ours) = shot
            && !self.shot_running
        {
            seen.push(if ours { Outcome::ShotFor } else { Outcome::ShotAgainst });
        }
        self.shot_running = shot.is_some();
        for outcome in seen {
            self.credit_all(now, outcome);
        }
        let horizon = self.credit.horizon_ns;
        let (done, open): (Vec<Epoch>, Vec<Epoch>) =
            std::mem::take(&mut self.open).into_iter().partition(|e| now - e.start_ns >= horizon);
        self.open = open;
        self.closed.extend(done);
    }

    fn credit_all(&mut self, now: TimeNs, outcome: Outcome) {
        let value = outcome.value(&self.credit);
        let half_life_s = self.credit.half_life_ns.as_secs_f64().max(1e-3);
        for e in &mut self.open {
            let age_s = (now - e.start_ns).as_secs_f64();
            if age_s < 0.0 || now - e.start_ns > self.credit.horizon_ns {
                continue;
            }
            e.credit += value * libm::exp2(-age_s / half_life_s);
            *e.outcomes.entry(outcome).or_default() += 1;
        }
    }

    /// A tick's decision: starts an epoch if one is due and the decision holds a split.
    pub fn on_decision(&mut self, decision: &Decision) {
        let now = decision.now_ns;
        if self.next_epoch_ns.is_some_and(|t| now < t) {
            return;
        }
        let Some(arm) = ArmChoice::from_decision(decision) else { return };
        let (ours, theirs) = self.score();
        self.open.push(Epoch {
            start_ns: now,
            attackers: arm.attackers,
            play: arm.play,
            situation: format!("{}_{}", arm.situation, score_state(ours, theirs)),
            credit: 0.0,
            outcomes: BTreeMap::new(),
            watched: 1.0,
        });
        self.next_epoch_ns = Some(now + self.credit.epoch_interval_ns);
    }

    /// Epochs whose horizon has passed since the last call, in start order.
    pub fn take_closed(&mut self) -> Vec<Epoch> {
        std::mem::take(&mut self.closed)
    }

    /// Closes every open epoch at `now` (the end of a log), each marked with the share of its horizon watched.
    pub fn finish(&mut self, now: TimeNs) -> Vec<Epoch> {
        let horizon_s = self.credit.horizon_ns.as_secs_f64().max(1e-9);
        for mut e in std::mem::take(&mut self.open) {
            e.watched = ((now - e.start_ns).as_secs_f64() / horizon_s).clamp(0.0, 1.0);
            self.closed.push(e);
        }
        self.take_closed()
    }
}

/// Whether the ball is a shot on a goal mouth: `Some(true)` on theirs, `Some(false)` on ours.
fn shot_towards(ball: Vec2, vel: Vec2, own_side: Side, field: &FieldGeometry, credit: &CreditConfig) -> Option<bool> {
    if !ball.is_finite() || !vel.is_finite() || vel.norm() < credit.shot_speed_mm_per_s {
        return None;
    }
    let hl = field.half_length_mm();
    // A positive x velocity heads for the goal at +x.
    let goal_x = if vel.x > 0.0 { hl } else { -hl };
    let dx = goal_x - ball.x;
    if dx * vel.x <= 0.0 || dx.abs() > field.length_mm * 0.6 {
        return None;
    }
    let y_at_line = ball.y + vel.y * dx / vel.x;
    if y_at_line.abs() > field.goal_width_mm / 2.0 + 100.0 {
        return None;
    }
    let theirs = goal_x * own_side.sign() < 0.0;
    Some(theirs)
}

/// How the draws from the posteriors are used.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sampling {
    /// A fresh draw per arm every epoch (Thompson sampling).
    #[default]
    Thompson,
    /// The posterior means (no exploration).
    Mean,
}

/// Learnt priors for the behaviours.
///
/// `factors` scale a behaviour's success estimate, per behaviour and situation
/// (missing entries are 1). `arms` are Beta posteriors of each split's reward in each situation;
/// with any of them (or `online`) the AI samples and adapts as the module page says. The default, no
/// factors and no arms, changes nothing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Policy {
    /// Keyed by `behaviour` or `behaviour/situation` (the more specific wins).
    pub factors: BTreeMap<String, f64>,
    /// Split posteriors keyed by [`arm_key`], e.g. `attack_3/offence_middle_level`.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub arms: BTreeMap<String, BetaPosterior>,
    /// The prior of an arm missing from `arms`.
    pub prior: BetaPosterior,
    /// Evidence (alpha + beta beyond the prior) an arm needs before its draw counts; below it the split's
    /// own estimate decides alone.
    pub min_evidence: f64,
    /// Exponent on the draw's ratio to the other splits' mean draw: how strongly experience moves the split.
    pub gain: f64,
    /// Thompson sampling or posterior means.
    pub sampling: Sampling,
    /// Update the posteriors from the epochs of the match being played.
    pub online: bool,
    /// Try every split: arms below `min_evidence`, and arms never seen, draw from their posterior or
    /// the prior too, so a split the heuristic never picks gets tried (for training rounds).
    pub explore: bool,
    /// Weight of one epoch in an online update.
    pub online_weight: f64,
    /// How outcomes are credited (online updates; the learner records the one it used).
    pub credit: CreditConfig,
    /// Where the posteriors came from (the policy file and the opponent chosen), for the log's metadata.
    #[serde(skip_serializing_if = "String::is_empty")]
    pub source: String,
}

impl Default for Policy {
    fn default() -> Policy {
        Policy {
            factors: BTreeMap::new(),
            arms: BTreeMap::new(),
            prior: BetaPosterior::new(1.0, 1.0),
            min_evidence: 20.0,
            gain: 4.0,
            sampling: Sampling::Thompson,
            online: false,
            explore: false,
            online_weight: 1.0,
            credit: CreditConfig::default(),
            source: String::new(),
        }
    }
}

impl Policy {
    /// The factor for `behaviour` in `situation`.
    pub fn factor(&self, behaviour: &str, situation: &str) -> f64 {
        let specific = format!("{behaviour}/{situation}");
        let f = self.factors.get(&specific).or_else(|| self.factors.get(behaviour)).copied().unwrap_or(1.0);
        if f.is_finite() { f.clamp(0.0, 4.0) } else { 1.0 }
    }

    /// Whether the policy learns or samples at all (otherwise the AI runs exactly as without one).
    pub fn adaptive(&self) -> bool {
        !self.arms.is_empty() || self.online || self.explore
    }
}

/// The draws of one epoch: a success rate per arm key, for the splits to be weighed by.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Draws {
    /// The score state the draws are looked up in.
    pub score: &'static str,
    /// Draws of the arms with evidence enough, by key.
    pub theta: BTreeMap<String, f64>,
    /// The policy's gain.
    pub gain: f64,
    /// When exploring: the epoch's seed for the draws of arms without a posterior, and the prior
    /// they are drawn from.
    pub explore: Option<(u64, BetaPosterior)>,
}

impl Draws {
    /// Factors for the splits `attackers` in `situation` (without the score): each draw over the mean
    /// draw of the splits that have one, to the gain; 1 for splits without (when exploring, every split
    /// has one: an unseen split draws from the prior).
    pub fn factors(&self, situation: &str, attackers: &[usize]) -> Vec<f64> {
        let arms: Vec<String> = attackers.iter().map(|&k| arm_name(k)).collect();
        self.arm_factors(situation, &arms)
    }

    /// The play to use in `situation` (without the score): the one with the larger factor, passing
    /// on a tie (as when either play has no draw).
    pub fn play(&self, situation: &str) -> Play {
        let arms: Vec<String> = Play::ALL.iter().map(|p| p.arm_name()).collect();
        let f = self.arm_factors(situation, &arms);
        if f[1] > f[0] { Play::Direct } else { Play::Passing }
    }

    /// Factors for the arms named `arms` (one family) in `situation`, as [`Draws::factors`] says.
    pub fn arm_factors(&self, situation: &str, arms: &[String]) -> Vec<f64> {
        let theta: Vec<Option<f64>> = arms
            .iter()
            .map(|arm| {
                let key = named_arm_key(arm, situation, self.score);
                self.theta.get(&key).copied().or_else(|| self.prior_draw(&key))
            })
            .collect();
        let known: Vec<f64> = theta.iter().flatten().copied().collect();
        if known.len() < 2 {
            return vec![1.0; arms.len()];
        }
        let mean = known.iter().sum::<f64>() / known.len() as f64;
        theta
            .iter()
            .map(|t| match t {
                Some(t) if mean > 0.0 => {
                    let f = libm::pow(t / mean, self.gain);
                    if f.is_finite() { f.clamp(0.05, 20.0) } else { 1.0 }
                }
                _ => 1.0,
            })
            .collect()
    }

    /// An unseen arm's draw from the prior when exploring: its own generator, seeded by the epoch and
    /// the key, so the draw does not depend on which other arms were asked for first.
    fn prior_draw(&self, key: &str) -> Option<f64> {
        let (seed, prior) = self.explore?;
        Some(prior.sample(&mut SeededRng::new(seed, fnv1a(key))))
    }
}

/// FNV-1a of `text`: a stable hash (std's hasher may change between releases).
fn fnv1a(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}

/// The AI's learning state: the posteriors as they stand, the generator, this epoch's draws and the
/// tracker of experience for online updates.
#[derive(Debug, Clone)]
pub struct Learner {
    policy: Policy,
    posteriors: BTreeMap<String, BetaPosterior>,
    rng: SeededRng,
    draws: Draws,
    next_draw_ns: Option<TimeNs>,
    tracker: ExperienceTracker,
    updates: u64,
}

impl Learner {
    /// A learner for `policy`, drawing from `seed`.
    pub fn new(policy: &Policy, our_team: Team, seed: u64) -> Learner {
        Learner {
            posteriors: policy.arms.clone(),
            rng: SeededRng::new(seed, POLICY_STREAM),
            draws: Draws { score: "level", theta: BTreeMap::new(), gain: policy.gain, explore: None },
            next_draw_ns: None,
            tracker: ExperienceTracker::new(policy.credit.clone(), our_team),
            updates: 0,
            policy: policy.clone(),
        }
    }

    /// A referee update.
    pub fn on_referee(&mut self, update: &RefereeUpdate) {
        self.tracker.on_referee(update);
    }

    /// Before the AI decides: online updates from the epochs just closed, and fresh draws when an epoch
    /// is due.
    pub fn before_decision(&mut self, world: &WorldState, own_side: Side, field: &FieldGeometry) {
        let now = world.now_ns;
        if self.policy.online {
            self.tracker.on_world(world, own_side, field);
            for e in self.tracker.take_closed() {
                for key in e.keys() {
                    let prior = self.posteriors.get(&key).copied().unwrap_or(self.policy.prior);
                    self.posteriors.insert(key, prior.updated(e.reward(), self.policy.online_weight));
                }
                self.updates += 1;
            }
        }
        let (ours, theirs) = self.tracker.score();
        self.draws.score = score_state(ours, theirs);
        if self.next_draw_ns.is_some_and(|t| now < t) {
            return;
        }
        self.next_draw_ns = Some(now + self.policy.credit.epoch_interval_ns);
        let prior_n = self.policy.prior.alpha + self.policy.prior.beta;
        let mut theta = BTreeMap::new();
        for (key, p) in &self.posteriors {
            if !self.policy.explore && p.alpha + p.beta - prior_n < self.policy.min_evidence {
                continue;
            }
            let t = match self.policy.sampling {
                Sampling::Thompson => p.sample(&mut self.rng),
                Sampling::Mean => p.mean(),
            };
            theta.insert(key.clone(), t);
        }
        self.draws.theta = theta;
        self.draws.explore = self.policy.explore.then(|| (self.rng.next_u64(), self.policy.prior));
    }

    /// After the AI decided: the decision may open an epoch.
    pub fn after_decision(&mut self, decision: &Decision) {
        if self.policy.online {
            self.tracker.on_decision(decision);
        }
    }

    /// This epoch's draws.
    pub fn draws(&self) -> &Draws {
        &self.draws
    }

    /// The posteriors as they stand (the policy's, updated online).
    pub fn posteriors(&self) -> &BTreeMap<String, BetaPosterior> {
        &self.posteriors
    }

    /// Online updates made so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Alternative, BallState, GameState, RefereeCommand};

    fn world(now_ms: i64, possession: Possession, ball: Option<(f64, f64, f64, f64)>) -> WorldState {
        WorldState {
            now_ns: TimeNs::from_millis(now_ms),
            robots: vec![],
            ball: ball.map(|(x, y, vx, vy)| BallState {
                x_mm: x,
                y_mm: y,
                vx_mm_per_s: vx,
                vy_mm_per_s: vy,
                position_sigma_mm: 1.0,
                age_ns: TimeNs::ZERO,
                seen_by_cameras: vec![0],
            }),
            possession,
            stale_camera_ids: vec![],
        }
    }

    fn decision(now_ms: i64, attackers: usize, situation: &str) -> Decision {
        let node = |behaviour: &str, reason: String, children: Vec<DecisionNode>| DecisionNode {
            behaviour: behaviour.into(),
            robot_ids: vec![],
            success_estimate: 0.5,
            reason,
            alternatives: Vec::<Alternative>::new(),
            children,
        };
        let attack = node(
            "attack",
            format!("handler 1 reaches the ball first with p 0.70; play direct; situation {situation}"),
            vec![],
        );
        let split =
            node("attack_defence", format!("{attackers} attacking, 2 defending scored 0.5 (offence)"), vec![attack]);
        Decision { now_ns: TimeNs::from_millis(now_ms), root: node("match", "running".into(), vec![split]) }
    }

    fn referee(blue: u32, yellow: u32) -> RefereeUpdate {
        RefereeUpdate {
            command_seq: blue + yellow,
            command: RefereeCommand::Stop,
            stage: GameState::FirstHalf,
            stage_remaining_ns: TimeNs::from_secs(100),
            score_blue: blue,
            score_yellow: yellow,
            designated_position: None,
        }
    }

    /// The arms and situation come back out of a decision tree as the AI writes it; a tree from
    /// before the play was written gives the split alone.
    #[test]
    fn arm_choice_reads_the_split_and_the_play() {
        let d = decision(0, 3, "offence_middle");
        let choice = ArmChoice { attackers: 3, play: Some(Play::Direct), situation: "offence_middle".into() };
        assert_eq!(ArmChoice::from_decision(&d), Some(choice.clone()));
        let mut old = d.clone();
        old.root.children[0].children[0].reason =
            "handler 1 reaches the ball first with p 0.70; situation offence_middle".into();
        assert_eq!(ArmChoice::from_decision(&old), Some(ArmChoice { play: None, ..choice }));
        let mut halted = d.clone();
        halted.root.children.clear();
        assert_eq!(ArmChoice::from_decision(&halted), None);
    }

    /// A goal of ours two seconds into an epoch is worth half the goal after a two-second half-life; the
    /// epoch closes when its horizon passes.
    #[test]
    fn credit_is_discounted_and_epochs_close_at_the_horizon() {
        let credit = CreditConfig { half_life_ns: TimeNs::from_millis(2000), ..CreditConfig::default() };
        let field = FieldGeometry::division_b();
        let mut t = ExperienceTracker::new(credit, Team::Blue);
        t.on_referee(&referee(0, 0));
        t.on_world(&world(0, Possession::Free, None), Side::Negative, &field);
        t.on_decision(&decision(0, 2, "offence_middle"));
        // Too soon for the next epoch.
        t.on_decision(&decision(500, 4, "offence_middle"));
        t.on_referee(&referee(1, 0));
        t.on_world(&world(2000, Possession::Free, None), Side::Negative, &field);
        assert!(t.take_closed().is_empty());
        t.on_world(&world(8000, Possession::Free, None), Side::Negative, &field);
        let closed = t.take_closed();
        assert_eq!(closed.len(), 1);
        let e = &closed[0];
        assert_eq!((e.attackers, e.situation.as_str()), (2, "offence_middle_level"));
        assert_eq!(e.keys(), ["attack_2/offence_middle_level", "play_direct/offence_middle_level"]);
        assert!((e.credit - 0.5).abs() < 1e-12, "{}", e.credit);
        assert!((e.reward() - 0.75).abs() < 1e-12);
        assert_eq!(e.outcomes[&Outcome::GoalFor], 1);
    }

    /// Possession changes and a shot on their goal are seen once each.
    #[test]
    fn possession_and_shots_are_outcomes() {
        let field = FieldGeometry::division_b();
        let mut t = ExperienceTracker::new(CreditConfig::default(), Team::Blue);
        let them = Possession::Robot { team: Team::Yellow, robot_id: 2 };
        let us = Possession::Robot { team: Team::Blue, robot_id: 1 };
        t.on_world(&world(0, them, None), Side::Negative, &field);
        t.on_decision(&decision(0, 1, "defence_own_third"));
        t.on_world(&world(100, us, None), Side::Negative, &field);
        // Blue defends negative x: a fast ball at +x towards the middle of the mouth is our shot, seen once.
        t.on_world(&world(200, Possession::Free, Some((2000.0, 0.0, 4000.0, 0.0))), Side::Negative, &field);
        t.on_world(&world(233, Possession::Free, Some((2130.0, 0.0, 3990.0, 0.0))), Side::Negative, &field);
        let e = t.finish(TimeNs::from_millis(4000));
        assert_eq!(e.len(), 1);
        assert_eq!(e[0].outcomes.get(&Outcome::PossessionWon), Some(&1));
        assert_eq!(e[0].outcomes.get(&Outcome::ShotFor), Some(&1));
        assert!((e[0].watched - 0.5).abs() < 1e-12);
    }

    /// Draws from a seeded generator repeat; their mean and spread follow the posterior.
    #[test]
    fn beta_draws_repeat_and_follow_the_posterior() {
        let p = BetaPosterior::new(30.0, 10.0);
        let draw = |seed| {
            let mut rng = SeededRng::new(seed, 1);
            (0..4000).map(|_| p.sample(&mut rng)).collect::<Vec<f64>>()
        };
        assert_eq!(draw(5), draw(5));
        let xs = draw(5);
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64).sqrt();
        assert!((mean - 0.75).abs() < 0.01, "{mean}");
        assert!((sd - p.sd()).abs() < 0.01, "{sd} vs {}", p.sd());
        let small = BetaPosterior::new(0.5, 0.5);
        let mut rng = SeededRng::new(1, 1);
        assert!((0..100).map(|_| small.sample(&mut rng)).all(|x| (0.0..=1.0).contains(&x)));
    }

    /// The better arm gets the larger factor; arms without a draw keep 1.
    #[test]
    fn draws_scale_the_better_split_up() {
        let mut theta = BTreeMap::new();
        theta.insert(arm_key(2, "offence_middle", "level"), 0.6);
        theta.insert(arm_key(3, "offence_middle", "level"), 0.4);
        let d = Draws { score: "level", theta, gain: 1.0, explore: None };
        let f = d.factors("offence_middle", &[1, 2, 3]);
        assert_eq!(f[0], 1.0);
        assert!((f[1] - 1.2).abs() < 1e-12 && (f[2] - 0.8).abs() < 1e-12, "{f:?}");
        assert_eq!(d.factors("defence_middle", &[1, 2, 3]), vec![1.0; 3]);
    }

    /// The play with the better draw is played; without draws for both, or on a tie, passing.
    #[test]
    fn the_play_follows_the_better_draw() {
        let draws = |passing: Option<f64>, direct: Option<f64>| {
            let mut theta = BTreeMap::new();
            for (play, t) in [(Play::Passing, passing), (Play::Direct, direct)] {
                if let Some(t) = t {
                    theta.insert(named_arm_key(&play.arm_name(), "offence_middle", "level"), t);
                }
            }
            Draws { score: "level", theta, gain: 4.0, explore: None }
        };
        assert_eq!(draws(Some(0.50), Some(0.52)).play("offence_middle"), Play::Direct);
        assert_eq!(draws(Some(0.52), Some(0.50)).play("offence_middle"), Play::Passing);
        assert_eq!(draws(Some(0.5), Some(0.5)).play("offence_middle"), Play::Passing);
        assert_eq!(draws(None, Some(0.9)).play("offence_middle"), Play::Passing);
        assert_eq!(draws(Some(0.50), Some(0.52)).play("defence_middle"), Play::Passing);
    }

    /// Exploring, every split gets a draw, an unseen one from the prior: the same for the same seed
    /// whatever else is asked, and without exploring an unseen split keeps 1.
    #[test]
    fn exploring_draws_every_split() {
        let policy = Policy { explore: true, ..Policy::default() };
        let f = FieldGeometry::division_b();
        let draws = |seed| {
            let mut learner = Learner::new(&policy, Team::Blue, seed);
            learner.before_decision(&world(0, Possession::Contested, None), Side::Negative, &f);
            learner.draws().clone()
        };
        let d = draws(3);
        let all = d.factors("offence_middle", &[1, 2, 3, 4]);
        assert!(all.iter().all(|x| *x != 1.0 && x.is_finite()), "{all:?}");
        assert_eq!(d.factors("offence_middle", &[3, 4]), d.factors("offence_middle", &[3, 4]));
        assert_eq!(draws(3).factors("offence_middle", &[2, 4]), draws(3).factors("offence_middle", &[2, 4]));
        assert_ne!(draws(4).factors("offence_middle", &[1, 2, 3, 4]), all);
        let theta_4 = d.prior_draw(&arm_key(4, "offence_middle", "level"));
        assert_eq!(theta_4, d.prior_draw(&arm_key(4, "offence_middle", "level")));
        let quiet = Draws { explore: None, ..d };
        assert_eq!(quiet.factors("offence_middle", &[1, 2]), vec![1.0; 2]);
    }
}
