use crate::{Point2Mm, TimeNs};
use serde::{Deserialize, Serialize};

/// The behaviour tree chosen at one tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Decision {
    /// The tick time.
    pub now_ns: TimeNs,
    /// The root behaviour, which holds every robot under our control.
    pub root: DecisionNode,
}

/// One behaviour in the tree and the robots it was given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct DecisionNode {
    /// Behaviour name, for example `attack` or `goalie`.
    pub behaviour: String,
    /// Robot ids assigned to it, sorted.
    pub robot_ids: Vec<u8>,
    /// Its success estimate in [0, 1] for this assignment.
    pub success_estimate: f64,
    /// Why it won over the alternatives.
    pub reason: String,
    /// The alternatives weighed, best first.
    pub alternatives: Vec<Alternative>,
    /// Sub-behaviours it handed robots to.
    pub children: Vec<DecisionNode>,
}

/// An assignment that was weighed and not chosen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Alternative {
    /// Behaviour name.
    pub behaviour: String,
    /// Robot ids it would have taken, sorted.
    pub robot_ids: Vec<u8>,
    /// Its success estimate in [0, 1].
    pub success_estimate: f64,
}

/// Every robot command issued at one tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RobotCommands {
    /// The tick time.
    pub now_ns: TimeNs,
    /// One per robot, sorted by robot id.
    pub commands: Vec<RobotCommand>,
}

/// What one of our robots is told to do, and the path it follows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RobotCommand {
    /// Robot id.
    pub robot_id: u8,
    /// Velocity along the robot's forward axis, millimetres per second.
    pub forward_mm_per_s: f64,
    /// Velocity along the robot's left axis, millimetres per second.
    pub left_mm_per_s: f64,
    /// Turn rate, radians per second.
    pub omega_rad_per_s: f64,
    /// Kick speed, millimetres per second; zero for no kick.
    pub kick_mm_per_s: f64,
    /// Dribbler on.
    pub dribble: bool,
    /// Planned path in the field frame, from the robot to the goal point.
    pub path: Vec<Point2Mm>,
}
