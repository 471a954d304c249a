use crate::{Team, TimeNs};
use serde::{Deserialize, Serialize};

/// The filtered and predicted world at one tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct WorldState {
    /// The tick time everything is predicted to.
    pub now_ns: TimeNs,
    /// Tracked robots, sorted by team then robot id.
    pub robots: Vec<RobotState>,
    /// The ball, if tracked.
    pub ball: Option<BallState>,
    /// Who is estimated to have the ball.
    pub possession: Possession,
    /// Cameras that have sent no frame for longer than the stale time, sorted (the world goes on
    /// with the others). Absent in logs written before it existed, which read as none.
    #[serde(default)]
    pub stale_camera_ids: Vec<u8>,
}

/// A tracked robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RobotState {
    /// Team.
    pub team: Team,
    /// Robot id.
    pub robot_id: u8,
    /// Field x, millimetres.
    pub x_mm: f64,
    /// Field y, millimetres.
    pub y_mm: f64,
    /// Heading, radians in (-π, π].
    pub heading_rad: f64,
    /// Velocity along x, millimetres per second.
    pub vx_mm_per_s: f64,
    /// Velocity along y, millimetres per second.
    pub vy_mm_per_s: f64,
    /// Turn rate, radians per second.
    pub omega_rad_per_s: f64,
    /// One-sigma position uncertainty, millimetres.
    pub position_sigma_mm: f64,
    /// One-sigma heading uncertainty, radians.
    pub heading_sigma_rad: f64,
    /// Time since the last detection that updated this track.
    pub age_ns: TimeNs,
    /// Cameras that saw it in its last update, sorted.
    pub seen_by_cameras: Vec<u8>,
    /// One of our robots out of every camera's view for longer than the track timeout: where it
    /// is and how it moves are dead reckoning from the commands sent since it was last seen
    /// (`age_ns` ago). Absent (false) for every tracked robot, and in logs written before it existed.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub unseen: bool,
}

/// The tracked ball.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct BallState {
    /// Field x, millimetres.
    pub x_mm: f64,
    /// Field y, millimetres.
    pub y_mm: f64,
    /// Velocity along x, millimetres per second.
    pub vx_mm_per_s: f64,
    /// Velocity along y, millimetres per second.
    pub vy_mm_per_s: f64,
    /// One-sigma position uncertainty, millimetres.
    pub position_sigma_mm: f64,
    /// Time since the last detection that updated it.
    pub age_ns: TimeNs,
    /// Cameras that saw it in its last update, sorted.
    pub seen_by_cameras: Vec<u8>,
}

/// Who is estimated to control the ball.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case", tag = "holder")]
pub enum Possession {
    /// Nobody is near enough.
    Free,
    /// A robot of a team has it.
    Robot {
        /// The robot's team.
        team: Team,
        /// The robot's id.
        robot_id: u8,
    },
    /// Two robots of opposite teams are on it.
    Contested,
}
