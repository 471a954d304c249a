use crate::{Team, TimeNs};
use serde::{Deserialize, Serialize};

/// A referee command, as a real referee box or the simulator's auto-referee gives it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case", tag = "command", content = "team")]
pub enum RefereeCommand {
    /// Every robot stops at once.
    Halt,
    /// Play stopped: robots keep their distance from the ball.
    Stop,
    /// The prepared restart may be taken.
    NormalStart,
    /// Play resumes without a restart.
    ForceStart,
    /// Prepare a kick-off for a team.
    PrepareKickoff(Team),
    /// Prepare a penalty kick for a team.
    PreparePenalty(Team),
    /// A free kick for a team.
    FreeKick(Team),
    /// A team takes a timeout.
    Timeout(Team),
    /// A team scored.
    Goal(Team),
}

/// The coarse phase of the match.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum GameState {
    /// Before the match.
    PreGame,
    /// First half.
    FirstHalf,
    /// Half time.
    HalfTime,
    /// Second half.
    SecondHalf,
    /// After the match.
    PostGame,
}

/// A referee command with the score and match clock at the time it was given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RefereeUpdate {
    /// Increments with every command from the same source.
    pub command_seq: u32,
    /// The command.
    pub command: RefereeCommand,
    /// The phase of the match.
    pub stage: GameState,
    /// Time left in the stage.
    pub stage_remaining_ns: TimeNs,
    /// Blue team's goals.
    pub score_blue: u32,
    /// Yellow team's goals.
    pub score_yellow: u32,
    /// For free kicks and the like: where play restarts.
    pub designated_position: Option<crate::Point2Mm>,
}

/// One step of the pipeline's control loop: the time it treats as now.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Tick {
    /// Counts ticks from the start of the run.
    pub tick_seq: u64,
    /// The pipeline's now, to which the world is predicted.
    pub now_ns: TimeNs,
}
