//! The auto-referee: kick-offs, goals and the score, ball out of play and
//! free kicks, stop and halt, two halves. It speaks in `RefereeUpdate`s, the
//! messages a real referee source gives, and places the ball itself where a
//! human would (the simulator's stand-in for ball placement).

use super::geom::V2;
use super::physics::{Physics, PhysicsEvent};
use pipeline::{GameState, RefereeCommand, RefereeUpdate, Side, Team, TimeNs};

/// Seconds between a stop and the restart that follows it.
const STOP_S: f64 = 2.0;
/// Seconds a prepared restart may wait before play is forced on.
const RESTART_TIMEOUT_S: f64 = 10.0;
/// Seconds without the ball moving before play is restarted.
const STUCK_S: f64 = 15.0;
/// The robot id each team keeps in goal (the only one allowed to play the ball in its defence area).
pub const GOALIE_ID: u8 = 0;
/// Half time, seconds: long enough for the teams to change ends at the stop's speed (a real
/// break is minutes, with robots carried; here they drive).
const HALF_TIME_S: f64 = 15.0;
/// Time to get into kick-off positions (a 9 m field at 3 m/s, with margin).
const KICKOFF_PREP_S: f64 = 4.0;
/// How far a robot may nudge the ball off the centre spot before a kick-off without it being put back, millimetres.
const KICKOFF_SPOT_SLACK_MM: f64 = 100.0;

/// Which side a team defends in a half (blue defends negative x in the first half;
/// from half time on, the other).
pub fn defended_side(team: Team, stage: GameState) -> Side {
    let first = match team {
        Team::Blue => Side::Negative,
        Team::Yellow => Side::Positive,
    };
    if matches!(stage, GameState::HalfTime | GameState::SecondHalf) { first.opposite() } else { first }
}

fn other(team: Team) -> Team {
    match team {
        Team::Blue => Team::Yellow,
        Team::Yellow => Team::Blue,
    }
}

/// What play is doing, for the teams.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlayState {
    /// Everyone still.
    Halt,
    /// Keep away from the ball.
    Stop,
    /// Get into kick-off positions; `team` kicks off.
    PrepareKickoff(Team),
    /// `team` may take the kick-off now.
    Kickoff(Team),
    /// `team` takes a free kick; the others keep away.
    FreeKick(Team),
    /// The ball is in play.
    Running,
}

struct Pending {
    at_ns: TimeNs,
    command: RefereeCommand,
}

/// A pushing foul the referee called.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushingFoul {
    /// When.
    pub time_ns: TimeNs,
    /// The pushing robot's team.
    pub team: Team,
    /// The pushing robot.
    pub robot_id: u8,
    /// The robot it pushed.
    pub pushed_id: u8,
}

/// The referee's state.
pub struct AutoReferee {
    half_ns: TimeNs,
    stage: GameState,
    stage_start_ns: TimeNs,
    command: RefereeCommand,
    command_seq: u32,
    /// Blue goals.
    pub score_blue: u32,
    /// Yellow goals.
    pub score_yellow: u32,
    play: PlayState,
    pending: Vec<Pending>,
    restart_ball: V2,
    restart_since_ns: TimeNs,
    last_ball: V2,
    ball_still_since_ns: TimeNs,
    first_kickoff: Team,
    pushing_fouls: Vec<PushingFoul>,
}

impl AutoReferee {
    /// A referee for halves of `half_duration_s`; `first_kickoff` starts the match.
    pub fn new(half_duration_s: f64, first_kickoff: Team) -> AutoReferee {
        AutoReferee {
            half_ns: TimeNs((half_duration_s * 1e9) as i64),
            stage: GameState::PreGame,
            stage_start_ns: TimeNs::ZERO,
            command: RefereeCommand::Halt,
            command_seq: 0,
            score_blue: 0,
            score_yellow: 0,
            play: PlayState::Halt,
            pending: Vec::new(),
            restart_ball: V2::ZERO,
            restart_since_ns: TimeNs::ZERO,
            last_ball: V2::ZERO,
            ball_still_since_ns: TimeNs::ZERO,
            first_kickoff,
            pushing_fouls: Vec::new(),
        }
    }

    /// The match phase.
    pub fn stage(&self) -> GameState {
        self.stage
    }

    /// What play is doing.
    pub fn play(&self) -> PlayState {
        self.play
    }

    /// The pushing fouls called so far, in order.
    pub fn pushing_fouls(&self) -> &[PushingFoul] {
        &self.pushing_fouls
    }

    /// The last command given.
    pub fn command(&self) -> RefereeCommand {
        self.command
    }

    /// How many commands have been given (a command that leaves the play state as it was, such
    /// as the stop at half time after a stop, still counts).
    pub fn command_seq(&self) -> u32 {
        self.command_seq
    }

    fn issue(&mut self, now: TimeNs, command: RefereeCommand, placed: Option<V2>, out: &mut Vec<RefereeUpdate>) {
        self.command = command;
        self.command_seq += 1;
        self.play = match command {
            RefereeCommand::Halt | RefereeCommand::Timeout(_) => PlayState::Halt,
            RefereeCommand::Stop | RefereeCommand::Goal(_) => PlayState::Stop,
            RefereeCommand::PrepareKickoff(t) => PlayState::PrepareKickoff(t),
            RefereeCommand::PreparePenalty(t) => PlayState::FreeKick(t),
            RefereeCommand::NormalStart => match self.play {
                PlayState::PrepareKickoff(t) => PlayState::Kickoff(t),
                _ => PlayState::Running,
            },
            RefereeCommand::ForceStart => PlayState::Running,
            RefereeCommand::FreeKick(t) => PlayState::FreeKick(t),
        };
        if matches!(self.play, PlayState::Running | PlayState::Kickoff(_) | PlayState::FreeKick(_)) {
            self.last_ball = self.restart_ball;
            self.ball_still_since_ns = now;
        }
        let remaining = match self.stage {
            GameState::FirstHalf | GameState::SecondHalf => self.half_ns - (now - self.stage_start_ns),
            GameState::HalfTime => TimeNs((HALF_TIME_S * 1e9) as i64) - (now - self.stage_start_ns),
            _ => TimeNs::ZERO,
        };
        out.push(RefereeUpdate {
            command_seq: self.command_seq,
            command,
            stage: self.stage,
            stage_remaining_ns: TimeNs(remaining.0.max(0)),
            score_blue: self.score_blue,
            score_yellow: self.score_yellow,
            designated_position: placed.map(V2::point),
        });
    }

    fn schedule(&mut self, now: TimeNs, after_s: f64, command: RefereeCommand) {
        self.pending.push(Pending { at_ns: now + TimeNs((after_s * 1e9) as i64), command });
    }

    fn start_half(
        &mut self,
        now: TimeNs,
        stage: GameState,
        kickoff: Team,
        physics: &mut Physics,
        out: &mut Vec<RefereeUpdate>,
    ) {
        self.stage = stage;
        self.stage_start_ns = now;
        self.pending.clear();
        physics.place_ball(V2::ZERO);
        self.issue(now, RefereeCommand::PrepareKickoff(kickoff), Some(V2::ZERO), out);
        self.schedule(now, KICKOFF_PREP_S, RefereeCommand::NormalStart);
        self.restart_ball = V2::ZERO;
        self.restart_since_ns = now;
    }

    /// Advances to `now` after a physics step with `events`; returns the updates given.
    pub fn step(&mut self, now: TimeNs, physics: &mut Physics, events: &[PhysicsEvent], out: &mut Vec<RefereeUpdate>) {
        match self.stage {
            GameState::PreGame => {
                self.start_half(now, GameState::FirstHalf, self.first_kickoff, physics, out);
                return;
            }
            GameState::PostGame => return,
            GameState::HalfTime => {
                if now - self.stage_start_ns >= TimeNs((HALF_TIME_S * 1e9) as i64) {
                    self.start_half(now, GameState::SecondHalf, other(self.first_kickoff), physics, out);
                } else {
                    // The break ends in a kick-off, and the robots changing ends cross the spot. Left to
                    // roll, a ball knocked off came to rest in a goal mouth or by a goalie's new place.
                    keep_on_centre_spot(physics);
                }
                return;
            }
            GameState::FirstHalf | GameState::SecondHalf => {}
        }
        if now - self.stage_start_ns >= self.half_ns {
            let next = if self.stage == GameState::FirstHalf { GameState::HalfTime } else { GameState::PostGame };
            self.stage = next;
            self.stage_start_ns = now;
            self.pending.clear();
            if next == GameState::HalfTime {
                // Play stops but robots may move: the teams change ends before the second half.
                physics.place_ball(V2::ZERO);
                self.issue(now, RefereeCommand::Stop, Some(V2::ZERO), out);
            } else {
                self.issue(now, RefereeCommand::Halt, None, out);
            }
            return;
        }
        // Scheduled restarts.
        if let Some(i) = self.pending.iter().position(|p| p.at_ns <= now) {
            let p = self.pending.remove(i);
            if p.command == RefereeCommand::NormalStart && matches!(self.play, PlayState::PrepareKickoff(_)) {
                // Robots finding their places may have nudged it: a kick-off starts on the spot.
                physics.place_ball(V2::ZERO);
            }
            self.issue(now, p.command, None, out);
            self.restart_ball = physics.ball.pos;
            self.restart_since_ns = now;
        }
        let ball = physics.ball.pos;
        match self.play {
            PlayState::Kickoff(_) | PlayState::FreeKick(_) => {
                if physics.ball_in_goal() {
                    // Straight in from a restart (the rules say a kick-off cannot score directly).
                    let spot = restart_spot(physics, ball);
                    physics.place_ball(spot);
                }
                if ball.dist(self.restart_ball) > 50.0 {
                    self.play = PlayState::Running;
                    self.ball_still_since_ns = now;
                } else if now - self.restart_since_ns >= TimeNs((RESTART_TIMEOUT_S * 1e9) as i64) {
                    self.issue(now, RefereeCommand::ForceStart, None, out);
                }
            }
            PlayState::Running => {
                if let Some(side) = events.iter().find_map(|e| match e {
                    PhysicsEvent::Goal { side } => Some(*side),
                    _ => None,
                }) {
                    let scorer = if defended_side(Team::Blue, self.stage) == side { Team::Yellow } else { Team::Blue };
                    match scorer {
                        Team::Blue => self.score_blue += 1,
                        Team::Yellow => self.score_yellow += 1,
                    }
                    self.issue(now, RefereeCommand::Goal(scorer), None, out);
                    physics.place_ball(V2::ZERO);
                    self.issue(now, RefereeCommand::Stop, Some(V2::ZERO), out);
                    self.schedule(now, STOP_S, RefereeCommand::PrepareKickoff(other(scorer)));
                    self.schedule(now, STOP_S + KICKOFF_PREP_S, RefereeCommand::NormalStart);
                    return;
                }
                // Pushing an opponent more than 0.2 m stops play, and the side pushed takes a free kick.
                if let Some((team, robot_id, pushed_id)) = events.iter().find_map(|e| match e {
                    PhysicsEvent::Push { team, robot_id, pushed_id } => Some((*team, *robot_id, *pushed_id)),
                    _ => None,
                }) {
                    self.pushing_fouls.push(PushingFoul { time_ns: now, team, robot_id, pushed_id });
                    let spot = restart_spot(physics, ball);
                    physics.place_ball(spot);
                    self.issue(now, RefereeCommand::Stop, Some(spot), out);
                    self.schedule(now, STOP_S, RefereeCommand::FreeKick(other(team)));
                    return;
                }
                // The ball in a defence area may be played by that side's goalie (robot 0) only:
                // an attacker, or another defender, touching it there gives the other side a free kick.
                if let Some((team, robot_id)) = physics.ball.held_by.or_else(|| {
                    events.iter().find_map(|e| match e {
                        PhysicsEvent::Touch { team, robot_id } => Some((*team, *robot_id)),
                        _ => None,
                    })
                }) {
                    let own = defended_side(team, self.stage);
                    let in_own = physics.field.in_defence_area(own, ball.point());
                    let in_theirs = physics.field.in_defence_area(own.opposite(), ball.point());
                    if in_theirs || (in_own && robot_id != GOALIE_ID) {
                        let spot = restart_spot(physics, ball);
                        physics.place_ball(spot);
                        self.issue(now, RefereeCommand::Stop, Some(spot), out);
                        self.schedule(now, STOP_S, RefereeCommand::FreeKick(other(team)));
                        return;
                    }
                }
                // Over the goal line between the posts is a goal about to be counted, not out.
                let entering_goal =
                    ball.y.abs() < physics.field.goal_width_mm / 2.0 && ball.x.abs() > physics.field.half_length_mm();
                let out_of_play = !physics.field.contains(ball.point()) && !entering_goal;
                if out_of_play {
                    let last = physics.last_touch.map(|(t, _)| t).unwrap_or(Team::Blue);
                    let spot = restart_spot(physics, ball);
                    physics.place_ball(spot);
                    self.issue(now, RefereeCommand::Stop, Some(spot), out);
                    self.schedule(now, STOP_S, RefereeCommand::FreeKick(other(last)));
                    return;
                }
                if ball.dist(self.last_ball) > 100.0 {
                    self.last_ball = ball;
                    self.ball_still_since_ns = now;
                } else if now - self.ball_still_since_ns >= TimeNs((STUCK_S * 1e9) as i64) {
                    // Moved to where play can go on, in case it was stuck against a wall or net.
                    let spot = restart_spot(physics, ball);
                    physics.place_ball(spot);
                    self.issue(now, RefereeCommand::Stop, Some(spot), out);
                    self.schedule(now, STOP_S, RefereeCommand::ForceStart);
                    self.ball_still_since_ns = now;
                }
            }
            PlayState::Halt | PlayState::Stop | PlayState::PrepareKickoff(_) => {
                // No goal counts out of play: a ball pushed in is put back, and so is one pushed off
                // the field (a free kick cannot be taken from behind a goal) or, before a kick-off,
                // off the centre spot (it would roll into the robots keeping their distance).
                let pushed_in = events.iter().any(|e| matches!(e, PhysicsEvent::Goal { .. })) || physics.ball_in_goal();
                if matches!(self.play, PlayState::PrepareKickoff(_)) {
                    keep_on_centre_spot(physics);
                } else if pushed_in || !physics.field.contains(ball.point()) {
                    let spot = restart_spot(physics, ball);
                    physics.place_ball(spot);
                }
            }
        }
    }
}

/// Before a kick-off the ball belongs on the centre spot: one knocked off it (and so one pushed into
/// a goal or off the field) is put back.
fn keep_on_centre_spot(physics: &mut Physics) {
    if physics.ball.pos.norm() > KICKOFF_SPOT_SLACK_MM {
        physics.place_ball(V2::ZERO);
    }
}

/// How far inside the lines a restart is placed, millimetres.
const RESTART_INSIDE_MM: f64 = 200.0;
/// How far a restart is kept from either defence area, millimetres: a goalie anywhere in its
/// area keeps the 500 mm stop distance, and a defender has room to stand between the ball and
/// the area without touching it.
const RESTART_CLEAR_OF_DEFENCE_MM: f64 = 1000.0;

/// Where play restarts after the ball left the field at `exit`: the nearest spot
/// 200 mm inside the lines and 1 m clear of both defence areas.
fn restart_spot(physics: &Physics, exit: V2) -> V2 {
    let f = &physics.field;
    let (x_max, y_max) = (f.half_length_mm() - RESTART_INSIDE_MM, f.half_width_mm() - RESTART_INSIDE_MM);
    let inside = |p: V2| V2::new(p.x.clamp(-x_max, x_max), p.y.clamp(-y_max, y_max));
    let spot = inside(exit);
    let clear = |p: V2| {
        [Side::Negative, Side::Positive].iter().all(|&s| defence_gap_mm(f, s, p) >= RESTART_CLEAR_OF_DEFENCE_MM - 1e-6)
    };
    if clear(spot) {
        return spot;
    }
    let mut candidates = Vec::new();
    for side in [Side::Negative, Side::Positive] {
        let near = nearest_in_defence_area(f, side, spot);
        let away = spot - near;
        if away.norm() > 0.0 {
            candidates.push(near + away.unit() * RESTART_CLEAR_OF_DEFENCE_MM);
        }
        // Straight out of the area's front, or out past its side on the side the ball is.
        let front_x = side.sign() * (f.half_length_mm() - f.defence_depth_mm - RESTART_CLEAR_OF_DEFENCE_MM);
        candidates.push(V2::new(front_x, spot.y));
        let side_y = spot.y.signum() * (f.defence_width_mm / 2.0 + RESTART_CLEAR_OF_DEFENCE_MM);
        candidates.push(V2::new(spot.x, side_y));
    }
    candidates
        .into_iter()
        .map(inside)
        .filter(|&c| clear(c))
        .min_by(|a, b| a.dist(spot).total_cmp(&b.dist(spot)))
        // A field too small for any such spot restarts from the centre.
        .unwrap_or(V2::ZERO)
}

/// The point of the defence area on `side` nearest to `p`.
fn nearest_in_defence_area(f: &pipeline::FieldGeometry, side: Side, p: V2) -> V2 {
    let (goal_x, front_x) = (side.sign() * f.half_length_mm(), side.sign() * (f.half_length_mm() - f.defence_depth_mm));
    let half_w = f.defence_width_mm / 2.0;
    V2::new(p.x.clamp(goal_x.min(front_x), goal_x.max(front_x)), p.y.clamp(-half_w, half_w))
}

/// How far `p` is from the defence area on `side`, millimetres (0 inside it).
fn defence_gap_mm(f: &pipeline::FieldGeometry, side: Side, p: V2) -> f64 {
    p.dist(nearest_in_defence_area(f, side, p))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Preset;

    fn physics(preset: &str) -> Physics {
        let p = Preset::load(preset).unwrap();
        Physics::new(p.field, p.robot, p.ball, 1, 1)
    }

    /// A restart is 200 mm inside the lines and 1 m clear of both defence areas, at the nearest
    /// such spot; one far from the areas stays where the ball went out.
    #[test]
    fn restarts_are_placed_clear_of_the_defence_areas() {
        for preset in ["small-2005", "div-b"] {
            let p = physics(preset);
            let f = &p.field;
            let (hl, hw) = (f.half_length_mm(), f.half_width_mm());
            let exits = [
                V2::new(hl + 50.0, 516.0),
                V2::new(hl + 50.0, -10.0),
                V2::new(-hl - 20.0, 0.0),
                V2::new(hl - 100.0, hw + 80.0),
                V2::new(-hl + 300.0, -hw - 80.0),
                V2::new(0.0, hw + 100.0),
            ];
            for exit in exits {
                let spot = restart_spot(&p, exit);
                let (x_max, y_max) = (hl - RESTART_INSIDE_MM, hw - RESTART_INSIDE_MM);
                assert!(spot.x.abs() <= x_max + 1e-9 && spot.y.abs() <= y_max + 1e-9, "{preset} {exit:?} -> {spot:?}");
                for side in [Side::Negative, Side::Positive] {
                    let gap = defence_gap_mm(f, side, spot);
                    assert!(
                        gap >= RESTART_CLEAR_OF_DEFENCE_MM - 0.1,
                        "{preset} {exit:?} -> {spot:?}: {gap:.0} mm from the {side:?} area"
                    );
                }
            }
            // Along a touch line at the centre the ball is simply brought 200 mm in.
            assert_eq!(restart_spot(&p, V2::new(0.0, hw + 100.0)), V2::new(0.0, hw - RESTART_INSIDE_MM));
        }
        // Beside the goal on the small field, the nearest clear spot is along the touch line's strip,
        // 1 m out from the area's side, not 1 m in front of it.
        let p = physics("small-2005");
        let spot = restart_spot(&p, V2::new(2500.0, 516.0));
        assert_eq!(spot, V2::new(2250.0, 1500.0));
    }
}
