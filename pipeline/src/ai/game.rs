//! What the referee allows right now, from the referee's commands and the
//! ball: the phase of play every behaviour is chosen for.

use crate::geom::Vec2;
use crate::{GameState, RefereeCommand, RefereeUpdate, Side, Team};

/// Ball travel after a restart that puts the ball in play (rules: 50 mm).
const IN_PLAY_AFTER_MM: f64 = 50.0;
/// Below this speed a ball away from its restart spot lies there (put down or nudged before the
/// restart) rather than having been played, millimetres per second.
const PLAYED_BALL_MM_PER_S: f64 = 150.0;
/// A placement this close to the centre spot is for a kick-off, millimetres.
const CENTRE_SPOT_MM: f64 = 50.0;

/// The phase of play, from our team's point of view.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Every robot still.
    Halt,
    /// Play stopped: keep away from the ball, slowly.
    Stop,
    /// Getting into kick-off positions; `ours` says who kicks.
    PrepareKickoff {
        /// We take the kick-off.
        ours: bool,
    },
    /// The kick-off may be taken.
    Kickoff {
        /// We take it.
        ours: bool,
    },
    /// A free kick is to be taken.
    FreeKick {
        /// We take it.
        ours: bool,
    },
    /// Getting ready for a penalty kick.
    PreparePenalty {
        /// We take it.
        ours: bool,
    },
    /// The penalty may be taken.
    Penalty {
        /// We take it.
        ours: bool,
    },
    /// The ball is in play.
    Running,
}

impl Phase {
    /// A short name, as the decision log shows it.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Halt => "halt",
            Phase::Stop => "stop",
            Phase::PrepareKickoff { ours: true } => "prepare_kickoff_ours",
            Phase::PrepareKickoff { ours: false } => "prepare_kickoff_theirs",
            Phase::Kickoff { ours: true } => "kickoff_ours",
            Phase::Kickoff { ours: false } => "kickoff_theirs",
            Phase::FreeKick { ours: true } => "free_kick_ours",
            Phase::FreeKick { ours: false } => "free_kick_theirs",
            Phase::PreparePenalty { ours: true } => "prepare_penalty_ours",
            Phase::PreparePenalty { ours: false } => "prepare_penalty_theirs",
            Phase::Penalty { ours: true } => "penalty_ours",
            Phase::Penalty { ours: false } => "penalty_theirs",
            Phase::Running => "running",
        }
    }
}

/// Follows the referee and the ball to know the phase, the stage and the score.
#[derive(Debug, Clone)]
pub struct GameTracker {
    our_team: Team,
    first_half_side: Side,
    phase: Phase,
    stage: GameState,
    /// Where the ball was when a restart was allowed; play runs once it leaves.
    restart_ball: Option<Vec2>,
    /// Where the referee put the ball for that restart: play runs once the ball has left both.
    restart_spot: Option<Vec2>,
    /// The tracked ball has lain still or reached the restart spot since the restart was allowed.
    restart_settled: bool,
    /// The stop is before a kick-off (after a goal, at half time): robots go home during it.
    /// Only a goal or a stop sets it, and every other command clears it.
    kickoff_next: bool,
    /// Where the referee last placed the ball, until a restart uses it.
    placed_ball: Option<Vec2>,
    /// The last command's sequence number: a referee repeats its command in every packet.
    last_command_seq: Option<u32>,
    /// Our goals.
    pub score_ours: u32,
    /// Goals against.
    pub score_theirs: u32,
}

impl GameTracker {
    /// Before any command: halted, before the match.
    pub fn new(our_team: Team, first_half_side: Side) -> GameTracker {
        GameTracker {
            our_team,
            first_half_side,
            phase: Phase::Halt,
            stage: GameState::PreGame,
            restart_ball: None,
            restart_spot: None,
            restart_settled: false,
            kickoff_next: false,
            placed_ball: None,
            last_command_seq: None,
            score_ours: 0,
            score_theirs: 0,
        }
    }

    /// The phase now.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Whether the present stop ends in a kick-off: after a goal, at half time, or with the
    /// ball put on the centre spot.
    pub fn kickoff_next(&self) -> bool {
        self.kickoff_next
    }

    /// The stage of the match.
    pub fn stage(&self) -> GameState {
        self.stage
    }

    /// The side whose goal we defend now (from half time on, the second half's).
    pub fn our_side(&self) -> Side {
        if matches!(self.stage, GameState::HalfTime | GameState::SecondHalf) {
            self.first_half_side.opposite()
        } else {
            self.first_half_side
        }
    }

    /// Takes a referee command.
    pub fn on_referee(&mut self, update: &RefereeUpdate) {
        self.stage = update.stage;
        let repeated = self.last_command_seq == Some(update.command_seq);
        self.last_command_seq = Some(update.command_seq);
        let (ours, theirs) = match self.our_team {
            Team::Blue => (update.score_blue, update.score_yellow),
            Team::Yellow => (update.score_yellow, update.score_blue),
        };
        (self.score_ours, self.score_theirs) = (ours, theirs);
        if repeated {
            return;
        }
        let us = |t: Team| t == self.our_team;
        self.phase = match update.command {
            RefereeCommand::Halt | RefereeCommand::Timeout(_) => Phase::Halt,
            RefereeCommand::Stop | RefereeCommand::Goal(_) => Phase::Stop,
            RefereeCommand::PrepareKickoff(t) => Phase::PrepareKickoff { ours: us(t) },
            RefereeCommand::PreparePenalty(t) => Phase::PreparePenalty { ours: us(t) },
            RefereeCommand::FreeKick(t) => Phase::FreeKick { ours: us(t) },
            RefereeCommand::ForceStart => Phase::Running,
            RefereeCommand::NormalStart => match self.phase {
                Phase::PrepareKickoff { ours } => Phase::Kickoff { ours },
                Phase::PreparePenalty { ours } => Phase::Penalty { ours },
                _ => Phase::Running,
            },
        };
        if let Some(p) = update.designated_position {
            self.placed_ball = Some(Vec2::from(p));
        }
        let centre_placed = update.designated_position.is_some_and(|p| Vec2::from(p).norm() <= CENTRE_SPOT_MM);
        self.kickoff_next = match update.command {
            RefereeCommand::Goal(_) => true,
            // The stop that follows a goal keeps what the goal said.
            RefereeCommand::Stop => self.kickoff_next || update.stage == GameState::HalfTime || centre_placed,
            _ => false,
        };
        // The restart is measured from where the referee put the ball: the tracked ball may
        // still be catching up with a placement. Without a placement, from the next tick's ball.
        self.restart_spot = match update.command {
            RefereeCommand::NormalStart | RefereeCommand::FreeKick(_) => self.placed_ball.take(),
            _ => None,
        };
        self.restart_ball = self.restart_spot;
        self.restart_settled = false;
    }

    /// Takes the ball's position and speed at a tick: a taken restart turns into play.
    ///
    /// A ball that lies still away from the restart spot was moved before the restart (a robot
    /// nudged it during the stop), and the referee restarts from where it lies: it becomes the
    /// spot to leave, so play is not taken to run before the restart is taken.
    pub fn on_ball(&mut self, ball: Option<Vec2>, speed_mm_per_s: f64) {
        if !matches!(self.phase, Phase::Kickoff { .. } | Phase::FreeKick { .. } | Phase::Penalty { .. }) {
            return;
        }
        let Some(ball) = ball else { return };
        // A ball that rolls on far from the spot has not been put there yet, or the track has not
        // caught up with the placement: it is where the ball was, not a restart taken.
        if !self.restart_settled {
            let at_spot = self.restart_spot.is_some_and(|s| s.dist(ball) <= IN_PLAY_AFTER_MM);
            if !(at_spot || speed_mm_per_s < PLAYED_BALL_MM_PER_S) {
                return;
            }
            self.restart_settled = true;
        }
        let Some(at) = self.restart_ball else {
            self.restart_ball = Some(ball);
            return;
        };
        let left = |spot: Option<Vec2>| spot.is_none_or(|s| s.dist(ball) > IN_PLAY_AFTER_MM);
        if at.dist(ball) > IN_PLAY_AFTER_MM {
            if speed_mm_per_s < PLAYED_BALL_MM_PER_S {
                self.restart_ball = Some(ball);
            } else if left(self.restart_spot) {
                self.phase = Phase::Running;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::TimeNs;

    fn update(command: RefereeCommand, stage: GameState) -> RefereeUpdate {
        static SEQ: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(1);
        RefereeUpdate {
            command_seq: SEQ.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            command,
            stage,
            stage_remaining_ns: TimeNs::ZERO,
            score_blue: 2,
            score_yellow: 1,
            designated_position: None,
        }
    }

    /// A kick-off runs prepare → start → play once the ball has moved; sides swap at half time.
    #[test]
    fn kickoff_sequence_and_sides() {
        let mut g = GameTracker::new(Team::Yellow, Side::Positive);
        g.on_referee(&update(RefereeCommand::PrepareKickoff(Team::Blue), GameState::FirstHalf));
        assert_eq!(g.phase(), Phase::PrepareKickoff { ours: false });
        g.on_referee(&update(RefereeCommand::NormalStart, GameState::FirstHalf));
        assert_eq!(g.phase(), Phase::Kickoff { ours: false });
        g.on_ball(Some(Vec2::ZERO), 0.0);
        g.on_ball(Some(Vec2::new(30.0, 0.0)), 900.0);
        assert_eq!(g.phase(), Phase::Kickoff { ours: false }, "30 mm is not yet in play");
        g.on_ball(Some(Vec2::new(80.0, 0.0)), 900.0);
        assert_eq!(g.phase(), Phase::Running);
        assert_eq!((g.score_ours, g.score_theirs), (1, 2));
        assert_eq!(g.our_side(), Side::Positive);
        g.on_referee(&update(RefereeCommand::Halt, GameState::SecondHalf));
        assert_eq!(g.our_side(), Side::Negative);
    }

    /// A referee repeats its last command in every packet: a repeated start does not skip the kick-off.
    #[test]
    fn a_repeated_command_changes_nothing() {
        let mut g = GameTracker::new(Team::Blue, Side::Negative);
        g.on_referee(&update(RefereeCommand::PrepareKickoff(Team::Blue), GameState::FirstHalf));
        let start = update(RefereeCommand::NormalStart, GameState::FirstHalf);
        g.on_referee(&start);
        g.on_referee(&start);
        assert_eq!(g.phase(), Phase::Kickoff { ours: true });
    }

    /// A ball nudged during the stop lies away from where the referee put it: play runs only once
    /// it is played from where it lies, not at once.
    #[test]
    fn a_ball_lying_off_its_spot_is_not_in_play() {
        let mut g = GameTracker::new(Team::Blue, Side::Negative);
        let mut stop = update(RefereeCommand::Stop, GameState::FirstHalf);
        stop.designated_position = Some(crate::Point2Mm { x_mm: 3300.0, y_mm: -600.0 });
        g.on_referee(&stop);
        g.on_referee(&update(RefereeCommand::FreeKick(Team::Yellow), GameState::FirstHalf));
        let lying = Vec2::new(3560.0, -290.0);
        for _ in 0..5 {
            g.on_ball(Some(lying), 10.0);
        }
        assert_eq!(g.phase(), Phase::FreeKick { ours: false });
        g.on_ball(Some(lying + Vec2::new(-80.0, 0.0)), 2000.0);
        assert_eq!(g.phase(), Phase::Running);
    }

    /// A tracked ball still rolling where it was when the referee put it on the centre spot is not
    /// a kick-off taken: play runs once the ball is on the spot and leaves it.
    #[test]
    fn a_ball_rolling_before_the_placement_is_not_in_play() {
        let mut g = GameTracker::new(Team::Blue, Side::Negative);
        let mut stop = update(RefereeCommand::Stop, GameState::FirstHalf);
        stop.designated_position = Some(crate::Point2Mm { x_mm: 0.0, y_mm: 0.0 });
        g.on_referee(&stop);
        g.on_referee(&update(RefereeCommand::PrepareKickoff(Team::Yellow), GameState::FirstHalf));
        g.on_referee(&update(RefereeCommand::NormalStart, GameState::FirstHalf));
        for k in 0..5 {
            g.on_ball(Some(Vec2::new(-2500.0 - 40.0 * f64::from(k), -600.0)), 1300.0);
        }
        assert_eq!(g.phase(), Phase::Kickoff { ours: false });
        g.on_ball(Some(Vec2::new(1.0, -1.0)), 20.0);
        assert_eq!(g.phase(), Phase::Kickoff { ours: false });
        g.on_ball(Some(Vec2::new(90.0, 0.0)), 1500.0);
        assert_eq!(g.phase(), Phase::Running);
    }

    /// The stop after a goal and the one at half time end in a kick-off; a stop for a free kick does not.
    #[test]
    fn the_stop_knows_a_kickoff_follows() {
        let mut g = GameTracker::new(Team::Blue, Side::Negative);
        g.on_referee(&update(RefereeCommand::Goal(Team::Blue), GameState::FirstHalf));
        g.on_referee(&update(RefereeCommand::Stop, GameState::FirstHalf));
        assert!(g.kickoff_next());
        g.on_referee(&update(RefereeCommand::PrepareKickoff(Team::Yellow), GameState::FirstHalf));
        assert!(!g.kickoff_next(), "the kick-off itself is no longer a stop");
        g.on_referee(&update(RefereeCommand::ForceStart, GameState::FirstHalf));
        let mut free_kick_stop = update(RefereeCommand::Stop, GameState::FirstHalf);
        free_kick_stop.designated_position = Some(crate::Point2Mm { x_mm: 2000.0, y_mm: 2800.0 });
        g.on_referee(&free_kick_stop);
        assert!(!g.kickoff_next());
        g.on_referee(&update(RefereeCommand::Stop, GameState::HalfTime));
        assert!(g.kickoff_next());
    }
}
