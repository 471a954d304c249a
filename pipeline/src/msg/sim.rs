use crate::{Team, TimeNs};
use serde::{Deserialize, Serialize};

/// The simulator's ground truth at one physics instant (simulated runs only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct SimTruth {
    /// Simulation time.
    pub sim_ns: TimeNs,
    /// Every robot on the field, sorted by team then robot id.
    pub robots: Vec<RobotTruth>,
    /// The ball.
    pub ball: BallTruth,
}

/// A robot's true pose and motion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RobotTruth {
    /// Team.
    pub team: Team,
    /// Robot id.
    pub robot_id: u8,
    /// Field x, millimetres.
    pub x_mm: f64,
    /// Field y, millimetres.
    pub y_mm: f64,
    /// Heading, radians.
    pub heading_rad: f64,
    /// Velocity along x, millimetres per second.
    pub vx_mm_per_s: f64,
    /// Velocity along y, millimetres per second.
    pub vy_mm_per_s: f64,
    /// Turn rate, radians per second.
    pub omega_rad_per_s: f64,
    /// Cameras that see all of its markers, sorted.
    pub visible_to_cameras: Vec<u8>,
}

/// The ball's true state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct BallTruth {
    /// Field x, millimetres.
    pub x_mm: f64,
    /// Field y, millimetres.
    pub y_mm: f64,
    /// Height of the ball centre, millimetres.
    pub z_mm: f64,
    /// Velocity along x, millimetres per second.
    pub vx_mm_per_s: f64,
    /// Velocity along y, millimetres per second.
    pub vy_mm_per_s: f64,
    /// Cameras that see it, sorted.
    pub visible_to_cameras: Vec<u8>,
}

/// Wall-clock measurements of the live loop. Never deterministic, never compared.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Timing {
    /// Wall-clock time of the measurement.
    pub wall_ns: TimeNs,
    /// Per-stage latencies for the frame or tick measured.
    pub stages: Vec<StageLatency>,
    /// Drop counters per sink since the start of the run.
    pub drops: Vec<DropCount>,
}

/// How long one stage took.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct StageLatency {
    /// Stage name, for example `vision/0` or `capture_to_radio`.
    pub stage: String,
    /// Duration.
    pub duration_ns: TimeNs,
}

/// Messages a sink dropped because it fell behind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct DropCount {
    /// Sink name, for example `log` or `viewer`.
    pub sink: String,
    /// Messages dropped so far.
    pub dropped: u64,
}
