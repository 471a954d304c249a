//! Planning: collision-free paths among moving robots, and the velocity that follows them.
//!
//! [`ErrtPlanner`] is the ERRT of Bruce & Veloso ("Real-Time Randomized Path
//! Planning for Robot Navigation", 2002): an RRT whose samples are drawn
//! towards the goal, towards waypoints of earlier plans (a cache), or
//! uniformly, with the previous path kept while it stays free and the goal
//! stays put, and every new path smoothed by greedy shortcutting. Before the
//! tree, two cheaper answers: one robot alone in the way of the straight line
//! is passed by one waypoint beside it, and the way a search that gave up
//! found towards a goal that stays is followed for a few plans. One
//! planner per robot, seeded by the caller (stream = robot id), so a run is
//! reproduced exactly. [`RrtPlanner`] is the plain RRT it improves on, and
//! [`optimal_path`] the exact shortest path (a visibility graph with A*)
//! that both are measured against. [`velocity_towards`] turns a path into a
//! field-frame velocity command under [`MotionLimits`].
//!
//! Obstacles are discs with a velocity. Each is swept over a short horizon
//! ([`ErrtConfig::obstacle_horizon_s`]) into a capsule grown by the clearance
//! (both radii plus a margin); a [`Scene`] holds those, the defence areas a
//! request must avoid, the goals and the field inside the walls.
//!
//! ```
//! use pipeline::planning::{ErrtConfig, ErrtPlanner, Obstacle, PlanRequest, Scene};
//! use pipeline::{FieldGeometry, Point2Mm};
//!
//! let field = FieldGeometry::division_b();
//! let obstacles = [Obstacle { x_mm: 0.0, y_mm: 0.0, vx_mm_per_s: 0.0, vy_mm_per_s: 500.0, radius_mm: 90.0 }];
//! let req = PlanRequest::new(Point2Mm { x_mm: -1500.0, y_mm: 0.0 }, Point2Mm { x_mm: 1500.0, y_mm: 0.0 }, &obstacles);
//! let mut planner = ErrtPlanner::new(field.clone(), ErrtConfig::default(), 7, 3);
//! let plan = planner.plan(&req);
//! assert!(plan.reached_goal);
//! let scene = Scene::new(&field, &ErrtConfig::default(), &req);
//! assert!(scene.path_free(&plan.path));
//! ```

mod errt;
mod motion;
mod optimal;
mod scene;
mod tree;

pub use errt::{ErrtPlanner, RrtPlanner, smooth_path};
pub use motion::{KeepOutBox, MotionLimits, brake_short_of, keep_off_robot, velocity_towards};
pub use optimal::optimal_path;
pub use scene::Scene;

use crate::{Point2Mm, Side};

/// A robot (or the ball) to keep clear of: a disc moving at constant velocity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    /// Centre x now, millimetres (field frame).
    pub x_mm: f64,
    /// Centre y now, millimetres.
    pub y_mm: f64,
    /// Velocity along x, millimetres per second.
    pub vx_mm_per_s: f64,
    /// Velocity along y, millimetres per second.
    pub vy_mm_per_s: f64,
    /// The obstacle's own radius, millimetres (90 for a Division B robot).
    pub radius_mm: f64,
}

/// Which defence areas a path must stay out of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DefenceAreas {
    /// Both may be entered (e.g. no game running).
    Enter,
    /// Neither may be entered (field players).
    AvoidBoth,
    /// Only the area on this side must be avoided (a goalie avoids the opponent's).
    AvoidOnly(Side),
}

/// One planning query: from the robot's position to a goal among obstacles.
#[derive(Debug, Clone, Copy)]
pub struct PlanRequest<'a> {
    /// Where the robot is.
    pub start: Point2Mm,
    /// Where it should go.
    pub goal: Point2Mm,
    /// Everything to keep clear of (other robots, our own included, and the ball if it matters).
    pub obstacles: &'a [Obstacle],
    /// Defence areas to avoid.
    pub defence_areas: DefenceAreas,
    /// The half the robot's centre must stay in (before a kick-off), or `None` for the whole field.
    /// From a start over the line the path may come back, but goes no more than 20 mm deeper.
    pub keep_to_half: Option<Side>,
}

impl<'a> PlanRequest<'a> {
    /// A request that avoids both defence areas and may use the whole field.
    pub fn new(start: Point2Mm, goal: Point2Mm, obstacles: &'a [Obstacle]) -> PlanRequest<'a> {
        PlanRequest { start, goal, obstacles, defence_areas: DefenceAreas::AvoidBoth, keep_to_half: None }
    }
}

/// The answer to a [`PlanRequest`].
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Waypoints from the start to the end point; at least two (equal when start and goal are).
    /// When the start lies inside an obstacle the second point is the nearest free point, which
    /// the first segment reaches by the shortest way out.
    pub path: Vec<Point2Mm>,
    /// Whether the path ends at the goal (or at the free point nearest it, see `goal_moved`).
    /// When false the path ends at the tree node closest to the goal, so the robot still gets closer.
    pub reached_goal: bool,
    /// Whether the goal was inside an obstacle and the path ends at the nearest free point instead.
    pub goal_moved: bool,
    /// Whether the previous path, or the way the last search that gave up found, was kept (trimmed
    /// to the start) instead of planning anew.
    pub reused: bool,
    /// Whether the path goes round the one robot in the way, without a tree search.
    pub detoured: bool,
    /// Tree extensions tried (0 for a straight line, a reused path or a way round one robot).
    pub iterations: u32,
}

impl Plan {
    /// Length of the path, millimetres.
    pub fn length_mm(&self) -> f64 {
        path_length_mm(&self.path)
    }
}

/// Planner settings shared by [`ErrtPlanner`], [`RrtPlanner`] and [`optimal_path`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ErrtConfig {
    /// Radius of the robot being planned for, millimetres.
    pub robot_radius_mm: f64,
    /// Extra distance kept from every obstacle and area, millimetres.
    pub margin_mm: f64,
    /// Obstacles are swept along their velocity over this time, seconds.
    pub obstacle_horizon_s: f64,
    /// Tree extension length, millimetres.
    pub step_mm: f64,
    /// Extensions tried before giving up with a partial path.
    pub max_iterations: u32,
    /// Extensions tried towards a goal near one the last search gave up on (ERRT only): a goal out of
    /// reach seldom comes within reach from one tick to the next, and the full budget spent on it
    /// every tick was most of the planning time in a match.
    pub retry_iterations: u32,
    /// Share of samples drawn at the goal.
    pub goal_probability: f64,
    /// Share of samples drawn at a cached waypoint (ERRT only).
    pub waypoint_probability: f64,
    /// Waypoints kept from earlier plans (ERRT only).
    pub waypoint_cache_len: usize,
    /// A previous path is kept while the goal moved less than this, millimetres (ERRT only).
    pub reuse_goal_tolerance_mm: f64,
    /// ... and while the robot is within this distance of it, millimetres (ERRT only).
    pub reuse_start_tolerance_mm: f64,
}

impl Default for ErrtConfig {
    fn default() -> Self {
        ErrtConfig {
            robot_radius_mm: 90.0,
            margin_mm: 20.0,
            obstacle_horizon_s: 0.2,
            step_mm: 300.0,
            max_iterations: 2000,
            retry_iterations: 250,
            goal_probability: 0.1,
            waypoint_probability: 0.5,
            waypoint_cache_len: 64,
            reuse_goal_tolerance_mm: 50.0,
            reuse_start_tolerance_mm: 150.0,
        }
    }
}

/// Length of a polyline, millimetres.
pub fn path_length_mm(path: &[Point2Mm]) -> f64 {
    path.windows(2).map(|w| distance_mm(w[0], w[1])).sum()
}

pub(crate) fn distance_mm(a: Point2Mm, b: Point2Mm) -> f64 {
    libm::sqrt(distance_sq(a, b))
}

pub(crate) fn distance_sq(a: Point2Mm, b: Point2Mm) -> f64 {
    let (dx, dy) = (b.x_mm - a.x_mm, b.y_mm - a.y_mm);
    dx * dx + dy * dy
}

pub(crate) fn point(x_mm: f64, y_mm: f64) -> Point2Mm {
    Point2Mm { x_mm, y_mm }
}
