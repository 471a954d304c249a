//! ERRT and the plain RRT it is compared with.

use super::scene::{Scene, point_segment_distance_sq, segment_distance_sq};
use super::tree::{SearchParams, Tree, search};
use super::{ErrtConfig, Plan, PlanRequest, distance_sq, point};
use crate::{FieldGeometry, Point2Mm, SeededRng};

/// The goal share of the plain RRT: the usual small bias, so it still ends.
const RRT_GOAL_PROBABILITY: f64 = 0.05;
/// Bisection steps when a corner is cut.
const CUT_STEPS: u32 = 6;
/// Passes of corner cutting; later passes gain little.
const CUT_PASSES: u32 = 3;
/// Corner cutting stops adding points at this many.
const MAX_SMOOTH_POINTS: usize = 24;

/// The start and goal a search may use: both free, with the way out of an obstacle when the
/// start is inside one.
struct Ends {
    /// The robot's position as given.
    start: Point2Mm,
    /// Where the search starts: the start, or the free point nearest it.
    free_start: Point2Mm,
    /// The goal, or the free point nearest it.
    goal: Point2Mm,
    goal_moved: bool,
}

impl Ends {
    fn of(scene: &Scene, req: &PlanRequest<'_>) -> Ends {
        let start = sanitise(req.start);
        let free_start = scene.nearest_free_point(start);
        let goal_in = sanitise(req.goal);
        let goal = scene.nearest_free_point(goal_in);
        Ends { start, free_start, goal, goal_moved: goal != goal_in }
    }

    /// Starts `out` with what comes before the free start: the start, when it is inside an obstacle.
    fn begin(&self, out: &mut Vec<Point2Mm>) {
        out.clear();
        if self.free_start != self.start {
            out.push(self.start);
        }
    }
}

/// A point with NaN or infinite coordinates becomes the centre spot: something must be returned,
/// and NaN must not reach a command.
fn sanitise(p: Point2Mm) -> Point2Mm {
    if p.x_mm.is_finite() && p.y_mm.is_finite() { p } else { point(0.0, 0.0) }
}

/// ERRT for one robot: keep one per robot, call [`ErrtPlanner::plan`] every tick.
///
/// Each plan tries, in order: the straight segment; the previous path, trimmed to where the robot
/// now is, if the goal moved less than [`ErrtConfig::reuse_goal_tolerance_mm`] and it is still free;
/// when one robot alone blocks the straight segment, one waypoint beside it; the way a search that
/// gave up found, trimmed the same way, for a few plans while its goal stays; a tree search whose
/// samples go to the goal, to cached waypoints of earlier paths, or anywhere (with
/// [`ErrtConfig::retry_iterations`] only, for a goal near one the last search gave up on), after which
/// the path's tree nodes join the cache and the path is smoothed. All buffers are kept, so a plan
/// allocates only the path it returns.
#[derive(Debug, Clone)]
pub struct ErrtPlanner {
    field: FieldGeometry,
    config: ErrtConfig,
    rng: SeededRng,
    scene: Scene,
    tree: Tree,
    cache: Vec<Point2Mm>,
    previous: Vec<Point2Mm>,
    previous_goal: Option<Point2Mm>,
    /// The goal the last search gave up on, if it did.
    failed_goal: Option<Point2Mm>,
    /// The way the last search that gave up found (smoothed, to the tree node nearest its goal) and
    /// the goal it was for, until a plan reaches its goal.
    toward_failed: Vec<Point2Mm>,
    toward_failed_goal: Option<Point2Mm>,
    /// Plans that followed `toward_failed` since the search that found it.
    toward_failed_plans: u32,
    raw: Vec<Point2Mm>,
    path: Vec<Point2Mm>,
}

/// A goal this near the one the last search gave up on is tried with [`ErrtConfig::retry_iterations`], millimetres.
const RETRY_GOAL_RADIUS_MM: f64 = 300.0;
/// Plans that follow the way a search that gave up found, while its goal stays, before the next search.
/// A goal out of reach for one tick mostly is for the next few: at a stop in the golden matches, 66
/// searches in a row failed for one blocking spot, squeezed between the ball's circle and our area.
const FOLLOW_FAILED_PLANS: u32 = 5;

impl ErrtPlanner {
    /// A planner on `field`; `seed` is the run's and `stream` the robot's id.
    pub fn new(field: FieldGeometry, config: ErrtConfig, seed: u64, stream: u64) -> ErrtPlanner {
        let scene = Scene::new(&field, &config, &PlanRequest::new(point(0.0, 0.0), point(0.0, 0.0), &[]));
        ErrtPlanner {
            field,
            cache: Vec::with_capacity(config.waypoint_cache_len),
            config,
            rng: SeededRng::new(seed, stream),
            scene,
            tree: Tree::default(),
            previous: Vec::new(),
            previous_goal: None,
            failed_goal: None,
            toward_failed: Vec::new(),
            toward_failed_goal: None,
            toward_failed_plans: 0,
            raw: Vec::new(),
            path: Vec::new(),
        }
    }

    /// The settings.
    pub fn config(&self) -> &ErrtConfig {
        &self.config
    }

    /// Waypoints cached from earlier plans (in slot order, not sorted).
    pub fn cached_waypoints_unsorted(&self) -> &[Point2Mm] {
        &self.cache
    }

    /// Forgets the previous path and the cache (e.g. after a restart of play).
    pub fn reset(&mut self) {
        self.cache.clear();
        self.previous.clear();
        self.previous_goal = None;
        self.failed_goal = None;
        self.toward_failed_goal = None;
    }

    /// Plans from `req.start` to `req.goal`.
    pub fn plan(&mut self, req: &PlanRequest<'_>) -> Plan {
        self.scene.rebuild(&self.field, &self.config, req);
        let ends = Ends::of(&self.scene, req);
        let mut plan = Plan {
            path: Vec::new(),
            reached_goal: true,
            goal_moved: ends.goal_moved,
            reused: false,
            detoured: false,
            iterations: 0,
        };
        ends.begin(&mut self.path);
        let prefix_len = self.path.len();
        if self.scene.segment_free(ends.free_start, ends.goal) {
            self.path.push(ends.free_start);
            self.path.push(ends.goal);
        } else if self.reuse(&ends) {
            plan.reused = true;
        } else if detour_into(&self.scene, ends.free_start, ends.goal, &mut self.raw) {
            plan.detoured = true;
            smooth_into(&self.scene, &self.raw, &mut self.path);
        } else if self.follow_failed(&ends) {
            plan.reused = true;
            plan.reached_goal = false;
        } else {
            let retrying = self
                .failed_goal
                .is_some_and(|g| distance_sq(g, ends.goal) <= RETRY_GOAL_RADIUS_MM * RETRY_GOAL_RADIUS_MM);
            let budget = self.config.max_iterations;
            let params = SearchParams {
                goal_probability: self.config.goal_probability,
                waypoint_probability: self.config.waypoint_probability,
                step_mm: self.config.step_mm,
                max_iterations: if retrying { self.config.retry_iterations.min(budget) } else { budget },
                greedy_goal: true,
            };
            let (reached, iterations) = search(
                &self.scene,
                &mut self.tree,
                &mut self.rng,
                ends.free_start,
                ends.goal,
                &params,
                &self.cache,
                &mut self.raw,
            );
            plan.reached_goal = reached;
            plan.iterations = iterations;
            smooth_into(&self.scene, &self.raw, &mut self.path);
            if reached {
                self.remember_waypoints();
            } else {
                self.toward_failed.clear();
                self.toward_failed.extend_from_slice(&self.path[prefix_len..]);
                self.toward_failed_goal = Some(ends.goal);
                self.toward_failed_plans = 0;
            }
        }
        if self.path.len() == 1 {
            self.path.push(self.path[0]); // no step possible: stay
        }
        if plan.reached_goal {
            self.toward_failed_goal = None; // whichever way it was reached
        }
        self.failed_goal = (!plan.reached_goal).then_some(ends.goal);
        self.previous.clear();
        self.previous_goal = None;
        if plan.reached_goal {
            self.previous.extend_from_slice(&self.path[prefix_len..]);
            self.previous_goal = Some(ends.goal);
        }
        plan.path = self.path.clone();
        plan
    }

    /// Puts the previous path, trimmed to the robot, into `self.path` when it may be kept.
    fn reuse(&mut self, ends: &Ends) -> bool {
        let Some(previous_goal) = self.previous_goal else { return false };
        let tol = self.config.reuse_goal_tolerance_mm;
        if self.previous.len() < 2 || distance_sq(previous_goal, ends.goal) > tol * tol {
            return false;
        }
        let tol = self.config.reuse_start_tolerance_mm;
        trimmed_into(&self.scene, &self.previous, ends.free_start, Some(ends.goal), tol, &mut self.path)
    }

    /// Puts the way the last search that gave up found, trimmed to the robot, into `self.path` when it
    /// may still be followed: for [`FOLLOW_FAILED_PLANS`] plans after that search, while the goal is
    /// within [`ErrtConfig::reuse_goal_tolerance_mm`] of that search's, the robot near the way, and the
    /// way free.
    fn follow_failed(&mut self, ends: &Ends) -> bool {
        let Some(goal) = self.toward_failed_goal else { return false };
        let tol = self.config.reuse_goal_tolerance_mm;
        if self.toward_failed_plans >= FOLLOW_FAILED_PLANS
            || self.toward_failed.len() < 2
            || distance_sq(goal, ends.goal) > tol * tol
        {
            return false;
        }
        let tol = self.config.reuse_start_tolerance_mm;
        let followed = trimmed_into(&self.scene, &self.toward_failed, ends.free_start, None, tol, &mut self.path);
        self.toward_failed_plans += u32::from(followed);
        followed
    }

    /// The tree nodes of the new path (before smoothing) go into the cache; a full cache replaces
    /// a random slot (as in the paper). Not the smoothed corners: those touch the clearance, so
    /// the first move of an obstacle puts them inside it.
    fn remember_waypoints(&mut self) {
        let capacity = self.config.waypoint_cache_len;
        if capacity == 0 {
            return;
        }
        for i in 1..self.raw.len().saturating_sub(1) {
            let p = self.raw[i];
            if self.cache.len() < capacity {
                self.cache.push(p);
            } else {
                let slot = (self.rng.next_u64() % capacity as u64) as usize;
                self.cache[slot] = p;
            }
        }
    }
}

/// How much further than the clearance a way round a robot first passes it, millimetres: the
/// corner cutting after it takes the path in to the clearance.
const DETOUR_SLACK_MM: f64 = 10.0;
/// Heights tried for the waypoint on each side, a quarter of the robot's reach apart.
const DETOUR_HEIGHTS: u32 = 12;

/// The way round when one robot alone (of the robots) is in the way of the straight segment from
/// `start` to `goal`: one waypoint beside it, on the side it sticks out of the less first, as low as
/// keeps both legs clear of it; written to `out` as `[start, waypoint, goal]` if both legs are free
/// of everything. Most blocked segments in a match are blocked by one robot, and a scan of the
/// robots and a few distance checks answer them where a tree search took 30 to 150 extensions.
fn detour_into(scene: &Scene, start: Point2Mm, goal: Point2Mm, out: &mut Vec<Point2Mm>) -> bool {
    let (dx, dy) = (goal.x_mm - start.x_mm, goal.y_mm - start.y_mm);
    let len = libm::sqrt(dx * dx + dy * dy);
    if len < 1e-6 {
        return false;
    }
    let (ux, uy) = (dx / len, dy / len);
    // Across the segment and along it, from the start.
    let across = |p: Point2Mm| (p.x_mm - start.x_mm) * -uy + (p.y_mm - start.y_mm) * ux;
    let along = |p: Point2Mm| (p.x_mm - start.x_mm) * ux + (p.y_mm - start.y_mm) * uy;
    let Some(c) = scene.lone_blocker(start, goal) else { return false };
    let at = (0.5 * (along(c.a) + along(c.b))).clamp(0.0, len);
    let waypoint = |h: f64| point(start.x_mm + ux * at - uy * h, start.y_mm + uy * at + ux * h);
    let reach = c.radius_mm + DETOUR_SLACK_MM;
    let clear = |w: Point2Mm| {
        segment_distance_sq(start, w, c.a, c.b) >= reach * reach
            && segment_distance_sq(w, goal, c.a, c.b) >= reach * reach
    };
    // From just past the robot's edge on that side (its swept axis, grown by the reach) outwards.
    let height = |edge: f64, side: f64| {
        (0..DETOUR_HEIGHTS).map(|k| edge + side * reach * (1.0 + 0.25 * f64::from(k))).find(|h| clear(waypoint(*h)))
    };
    let (high, low) = (across(c.a).max(across(c.b)), across(c.a).min(across(c.b)));
    let mut tries = [height(high, 1.0), height(low, -1.0)];
    if tries[0].map_or(f64::INFINITY, f64::abs) > tries[1].map_or(f64::INFINITY, f64::abs) {
        tries.swap(0, 1);
    }
    for h in tries.into_iter().flatten() {
        let w = waypoint(h);
        if scene.segment_free(start, w) && scene.segment_free(w, goal) {
            out.clear();
            out.extend_from_slice(&[start, w, goal]);
            return true;
        }
    }
    false
}

/// Appends `way` (two points or more) to `path` from where the robot at `start` is on it (within
/// `tolerance_mm`), its last point replaced by `end` if one is given, and keeps it if it is free.
fn trimmed_into(
    scene: &Scene,
    way: &[Point2Mm],
    start: Point2Mm,
    end: Option<Point2Mm>,
    tolerance_mm: f64,
    path: &mut Vec<Point2Mm>,
) -> bool {
    let Some(at) = nearest_segment(way, start, tolerance_mm) else { return false };
    let keep_from = path.len();
    path.push(start);
    match end {
        Some(end) => {
            path.extend_from_slice(&way[at + 1..way.len() - 1]);
            path.push(end);
        }
        None => path.extend_from_slice(&way[at + 1..]),
    }
    if !scene.path_free(&path[keep_from..]) {
        path.truncate(keep_from);
        return false;
    }
    true
}

/// The segment of `path` that `p` is on: the nearest one (the latest on ties, the robot moves
/// forward), if it is within `tolerance_mm`.
fn nearest_segment(path: &[Point2Mm], p: Point2Mm, tolerance_mm: f64) -> Option<usize> {
    let mut best = (f64::INFINITY, 0);
    for (i, w) in path.windows(2).enumerate() {
        let d = point_segment_distance_sq(p, w[0], w[1]);
        if d <= best.0 {
            best = (d, i);
        }
    }
    (best.0 <= tolerance_mm * tolerance_mm).then_some(best.1)
}

/// The plain RRT, for comparison: uniform samples with the usual 5 % at the goal, fixed steps,
/// no cache, no reuse, no smoothing.
#[derive(Debug, Clone)]
pub struct RrtPlanner {
    field: FieldGeometry,
    config: ErrtConfig,
    rng: SeededRng,
    scene: Scene,
    tree: Tree,
    raw: Vec<Point2Mm>,
}

impl RrtPlanner {
    /// A planner on `field`; of `config` it uses the clearance, horizon, step and iteration limit.
    pub fn new(field: FieldGeometry, config: ErrtConfig, seed: u64, stream: u64) -> RrtPlanner {
        let scene = Scene::new(&field, &config, &PlanRequest::new(point(0.0, 0.0), point(0.0, 0.0), &[]));
        RrtPlanner { field, config, rng: SeededRng::new(seed, stream), scene, tree: Tree::default(), raw: Vec::new() }
    }

    /// Plans from `req.start` to `req.goal`.
    pub fn plan(&mut self, req: &PlanRequest<'_>) -> Plan {
        self.scene.rebuild(&self.field, &self.config, req);
        let ends = Ends::of(&self.scene, req);
        let params = SearchParams {
            goal_probability: RRT_GOAL_PROBABILITY,
            waypoint_probability: 0.0,
            step_mm: self.config.step_mm,
            max_iterations: self.config.max_iterations,
            greedy_goal: false,
        };
        let (reached, iterations) =
            search(&self.scene, &mut self.tree, &mut self.rng, ends.free_start, ends.goal, &params, &[], &mut self.raw);
        let mut path = Vec::with_capacity(self.raw.len() + 2);
        ends.begin(&mut path);
        path.extend_from_slice(&self.raw);
        if path.len() == 1 {
            path.push(path[0]); // no step possible: stay
        }
        Plan { path, reached_goal: reached, goal_moved: ends.goal_moved, reused: false, detoured: false, iterations }
    }
}

/// Shortens a free path in `scene` without making any segment collide: greedy shortcutting
/// (skip each waypoint whose neighbours see each other), then corner cutting. Never longer than the input; the ends stay where they are.
pub fn smooth_path(scene: &Scene, path: &[Point2Mm]) -> Vec<Point2Mm> {
    let mut out = Vec::with_capacity(path.len());
    smooth_into(scene, path, &mut out);
    out
}

/// [`smooth_path`], appending to `out` (whose last point, if any, is a point before `path[0]` that
/// the result does not touch).
fn smooth_into(scene: &Scene, path: &[Point2Mm], out: &mut Vec<Point2Mm>) {
    let Some((&first, rest)) = path.split_first() else { return };
    let from = out.len();
    out.push(first);
    if rest.is_empty() {
        return;
    }
    // Greedy shortcut: from each kept point, skip ahead while the next-but-one is in sight.
    let mut anchor = first;
    for i in 0..rest.len() - 1 {
        if !scene.segment_free(anchor, rest[i + 1]) {
            out.push(rest[i]);
            anchor = rest[i];
        }
    }
    out.push(rest[rest.len() - 1]);
    // Corner cutting: b between a and c becomes b1 on a–b and b2 on b–c, as far from b as the
    // cut b1–b2 stays free. The legs a–b1 and b2–c lie on free segments, so one check per try,
    // and by the triangle inequality every cut shortens. Repeated, the path tightens around the
    // obstacles it bends at; a corner whose neighbours see each other goes.
    for _ in 0..CUT_PASSES {
        let mut i = from + 1;
        while i + 1 < out.len() {
            let (a, b, c) = (out[i - 1], out[i], out[i + 1]);
            if scene.segment_free(a, c) {
                out.remove(i);
                continue;
            }
            if out.len() - from >= MAX_SMOOTH_POINTS {
                i += 1;
                continue;
            }
            let at = |t: f64, to: Point2Mm| point(b.x_mm + (to.x_mm - b.x_mm) * t, b.y_mm + (to.y_mm - b.y_mm) * t);
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..CUT_STEPS {
                let t = 0.5 * (lo + hi);
                if scene.segment_free(at(t, a), at(t, c)) {
                    lo = t;
                } else {
                    hi = t;
                }
            }
            if lo > 0.0 {
                out[i] = at(lo, a);
                out.insert(i + 1, at(lo, c));
                i += 2;
            } else {
                i += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Side;
    use crate::planning::{DefenceAreas, Obstacle, distance_mm, optimal_path, path_length_mm};
    use proptest::prelude::*;

    fn scene_obstacles(rng: &mut SeededRng, count: usize) -> Vec<Obstacle> {
        (0..count)
            .map(|_| {
                let (speed, heading) = (rng.uniform(0.0, 2000.0), rng.uniform(0.0, std::f64::consts::TAU));
                Obstacle {
                    x_mm: rng.uniform(-4500.0, 4500.0),
                    y_mm: rng.uniform(-3000.0, 3000.0),
                    vx_mm_per_s: speed * libm::cos(heading),
                    vy_mm_per_s: speed * libm::sin(heading),
                    radius_mm: 90.0,
                }
            })
            .collect()
    }

    fn field_point(rng: &mut SeededRng) -> Point2Mm {
        point(rng.uniform(-4500.0, 4500.0), rng.uniform(-3000.0, 3000.0))
    }

    /// The part of a plan that must be free: all of it, or all after the way out of an obstacle.
    fn must_be_free<'p>(scene: &Scene, start: Point2Mm, path: &'p [Point2Mm]) -> &'p [Point2Mm] {
        if scene.point_free(start) { path } else { &path[1..] }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]

        /// Over random scenes of 11 moving robots, every segment ERRT and RRT return keeps the
        /// clearance (outside an escape from a start inside an obstacle), starts at the start,
        /// and a path that reached the goal ends there.
        #[test]
        fn paths_keep_clearance(seed in any::<u64>(), defence in 0u8..3) {
            let mut rng = SeededRng::new(seed, 99);
            let obstacles = scene_obstacles(&mut rng, 11);
            let mut req = PlanRequest::new(field_point(&mut rng), field_point(&mut rng), &obstacles);
            req.defence_areas = [DefenceAreas::Enter, DefenceAreas::AvoidBoth, DefenceAreas::AvoidOnly(crate::Side::Negative)][defence as usize];
            let field = FieldGeometry::division_b();
            let config = ErrtConfig::default();
            let scene = Scene::new(&field, &config, &req);
            let errt = ErrtPlanner::new(field.clone(), config.clone(), seed, 1).plan(&req);
            let rrt = RrtPlanner::new(field.clone(), config.clone(), seed, 1).plan(&req);
            for plan in [&errt, &rrt] {
                prop_assert!(plan.path.len() >= 2);
                prop_assert_eq!(plan.path[0], req.start);
                prop_assert!(plan.path.iter().all(|p| p.x_mm.is_finite() && p.y_mm.is_finite()));
                prop_assert!(scene.path_free(must_be_free(&scene, req.start, &plan.path)), "{:?}", plan);
                if plan.reached_goal {
                    prop_assert_eq!(*plan.path.last().unwrap(), scene.nearest_free_point(req.goal));
                }
            }
        }

        /// Smoothing keeps a free path free, never lengthens it and keeps both ends.
        #[test]
        fn smoothing_never_lengthens(seed in any::<u64>()) {
            let mut rng = SeededRng::new(seed, 98);
            let obstacles = scene_obstacles(&mut rng, 11);
            let req = PlanRequest::new(field_point(&mut rng), field_point(&mut rng), &obstacles);
            let field = FieldGeometry::division_b();
            let config = ErrtConfig::default();
            let scene = Scene::new(&field, &config, &req);
            let raw = RrtPlanner::new(field, config, seed, 2).plan(&req);
            let free = must_be_free(&scene, req.start, &raw.path);
            let smooth = smooth_path(&scene, free);
            prop_assert!(path_length_mm(&smooth) <= path_length_mm(free) + 1e-9);
            prop_assert!(scene.path_free(&smooth));
            prop_assert_eq!(smooth.first(), free.first());
            prop_assert_eq!(smooth.last(), free.last());
        }
    }

    /// The same seed and stream give the same plans for the same sequence of requests.
    #[test]
    fn same_seed_same_paths() {
        let field = FieldGeometry::division_b();
        let run = |seed| {
            let mut planner = ErrtPlanner::new(field.clone(), ErrtConfig::default(), seed, 4);
            let mut rng = SeededRng::new(11, 0);
            (0..50)
                .map(|_| {
                    let obstacles = scene_obstacles(&mut rng, 11);
                    let req = PlanRequest::new(field_point(&mut rng), field_point(&mut rng), &obstacles);
                    planner.plan(&req)
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(run(3), run(3));
    }

    /// A wall of robots between start and goal.
    fn wall() -> Vec<Obstacle> {
        (-3..=3)
            .map(|k| Obstacle {
                x_mm: 0.0,
                y_mm: 180.0 * k as f64,
                vx_mm_per_s: 0.0,
                vy_mm_per_s: 0.0,
                radius_mm: 90.0,
            })
            .collect()
    }

    /// A path is kept while free and the goal stays, and dropped once an obstacle blocks it or
    /// the goal moves.
    #[test]
    fn previous_path_is_reused_while_valid() {
        let field = FieldGeometry::division_b();
        let mut planner = ErrtPlanner::new(field.clone(), ErrtConfig::default(), 1, 0);
        let obstacles = wall();
        let (start, goal) = (point(-1500.0, 0.0), point(1500.0, 0.0));
        let first = planner.plan(&PlanRequest::new(start, goal, &obstacles));
        assert!(first.reached_goal && !first.reused && first.iterations > 0);
        // The robot moved 40 mm along its path.
        let (a, b) = (first.path[0], first.path[1]);
        let k = 40.0 / distance_mm(a, b);
        let moved = point(a.x_mm + (b.x_mm - a.x_mm) * k, a.y_mm + (b.y_mm - a.y_mm) * k);
        let second = planner.plan(&PlanRequest::new(moved, point(1510.0, 0.0), &obstacles));
        assert!(second.reused && second.reached_goal && second.iterations == 0, "{second:?}");
        assert_eq!(&second.path[1..second.path.len() - 1], &first.path[1..first.path.len() - 1]);
        // A robot steps onto the first corner.
        let mut blocked = obstacles.clone();
        blocked.push(Obstacle { x_mm: first.path[1].x_mm, y_mm: first.path[1].y_mm, ..obstacles[0] });
        let third = planner.plan(&PlanRequest::new(moved, goal, &blocked));
        assert!(!third.reused && third.reached_goal);
        let fourth = planner.plan(&PlanRequest::new(moved, point(1500.0, 900.0), &blocked));
        assert!(!fourth.reused, "the goal moved 900 mm");
    }

    /// Robots in a ring round `centre`, too close together for a robot to pass between them.
    fn ring(centre: Point2Mm) -> Vec<Obstacle> {
        (0..16)
            .map(|k| {
                let a = std::f64::consts::TAU * f64::from(k) / 16.0;
                Obstacle {
                    x_mm: centre.x_mm + 400.0 * libm::cos(a),
                    y_mm: centre.y_mm + 400.0 * libm::sin(a),
                    vx_mm_per_s: 0.0,
                    vy_mm_per_s: 0.0,
                    radius_mm: 90.0,
                }
            })
            .collect()
    }

    /// A goal walled in by robots takes the whole budget once; asked again (moved on), it gets the
    /// retry budget; once a goal has been reached, the whole budget again.
    #[test]
    fn a_goal_given_up_on_is_retried_with_a_smaller_budget() {
        let field = FieldGeometry::division_b();
        let config = ErrtConfig::default();
        let mut planner = ErrtPlanner::new(field, config.clone(), 3, 0);
        let centre = point(1500.0, 0.0);
        let ring = ring(centre);
        let start = point(-1500.0, 0.0);
        let first = planner.plan(&PlanRequest::new(start, centre, &ring));
        assert!(!first.reached_goal && first.iterations == config.max_iterations, "{first:?}");
        let again = planner.plan(&PlanRequest::new(start, point(1600.0, 0.0), &ring));
        assert!(!again.reached_goal && again.iterations == config.retry_iterations, "{again:?}");
        let reached = planner.plan(&PlanRequest::new(start, point(1500.0, 0.0), &wall()));
        assert!(reached.reached_goal && reached.iterations > 0, "{reached:?}");
        let back = planner.plan(&PlanRequest::new(start, centre, &ring));
        assert_eq!(back.iterations, config.max_iterations, "after a goal reached, the whole budget again");
    }

    /// The point `d_mm` along `path` (its end, past it).
    fn point_along(path: &[Point2Mm], d_mm: f64) -> Point2Mm {
        let mut left = d_mm;
        for w in path.windows(2) {
            let len = distance_mm(w[0], w[1]);
            if left <= len {
                let t = left / len;
                return point(w[0].x_mm + (w[1].x_mm - w[0].x_mm) * t, w[0].y_mm + (w[1].y_mm - w[0].y_mm) * t);
            }
            left -= len;
        }
        path[path.len() - 1]
    }

    /// Asked for a goal out of reach again and again, the planner follows the way its search found
    /// for a few plans, then searches again (with the retry budget); a goal that moved on is searched
    /// for at once.
    #[test]
    fn the_way_towards_a_goal_out_of_reach_is_followed_before_searching_again() {
        let field = FieldGeometry::division_b();
        let config = ErrtConfig::default();
        let mut planner = ErrtPlanner::new(field.clone(), config.clone(), 4, 0);
        let centre = point(1500.0, 0.0);
        let ring = ring(centre);
        let start = point(-1500.0, 0.0);
        let first = planner.plan(&PlanRequest::new(start, centre, &ring));
        assert!(!first.reached_goal && first.iterations == config.max_iterations, "{first:?}");
        let mut at = start;
        for k in 0..FOLLOW_FAILED_PLANS {
            // The robot moves on along the way, the goal jitters by a few millimetres (as a spot
            // worked out from tracked robots does).
            at = point_along(&first.path, 40.0 * f64::from(k + 1));
            let goal = point(centre.x_mm + f64::from(k % 2) * 3.0, centre.y_mm);
            let req = PlanRequest::new(at, goal, &ring);
            let follow = planner.plan(&req);
            assert!(follow.reused && !follow.reached_goal && follow.iterations == 0, "plan {k}: {follow:?}");
            assert_eq!(follow.path[0], at, "plan {k}");
            assert!(first.path.ends_with(&follow.path[1..]), "plan {k}: the rest of the way, {follow:?}");
            assert!(Scene::new(&field, &config, &req).path_free(&follow.path), "plan {k}");
        }
        let retry = planner.plan(&PlanRequest::new(at, centre, &ring));
        assert!(!retry.reused && retry.iterations == config.retry_iterations, "{retry:?}");
        let moved = planner.plan(&PlanRequest::new(at, point(1600.0, 0.0), &ring));
        assert!(!moved.reused && moved.iterations == config.retry_iterations, "{moved:?}");
        // A way that a robot now stands on is not followed.
        let mut blocked = ring.clone();
        let on_the_way = moved.path[moved.path.len() / 2];
        blocked.push(Obstacle { x_mm: on_the_way.x_mm, y_mm: on_the_way.y_mm, ..ring[0] });
        let around = planner.plan(&PlanRequest::new(at, point(1600.0, 0.0), &blocked));
        assert!(!around.reused && around.iterations > 0, "{around:?}");
        assert!(Scene::new(&field, &config, &PlanRequest::new(at, centre, &blocked)).path_free(&around.path));
    }

    /// A way a failed search found is given up as soon as the goal can be reached: round a lone robot
    /// at once, and after the goal was reached once, never followed again.
    #[test]
    fn a_failed_way_gives_way_to_a_goal_in_reach() {
        let field = FieldGeometry::division_b();
        let config = ErrtConfig::default();
        let centre = point(1500.0, 0.0);
        let start = point(-1500.0, 0.0);
        // The ring open but for the robot on the straight line (at angle π).
        let open: Vec<Obstacle> = ring(centre).into_iter().filter(|o| o.x_mm < 1200.0 && o.y_mm.abs() < 1.0).collect();
        assert_eq!(open.len(), 1);
        let mut planner = ErrtPlanner::new(field.clone(), config.clone(), 4, 0);
        assert!(!planner.plan(&PlanRequest::new(start, centre, &ring(centre))).reached_goal);
        let round = planner.plan(&PlanRequest::new(start, centre, &open));
        assert!(round.detoured && round.reached_goal, "{round:?}");
        let mut planner = ErrtPlanner::new(field, config, 4, 0);
        assert!(!planner.plan(&PlanRequest::new(start, centre, &ring(centre))).reached_goal);
        assert!(planner.plan(&PlanRequest::new(start, centre, &[])).reached_goal, "straight, once the ring is gone");
        let again = planner.plan(&PlanRequest::new(start, centre, &ring(centre)));
        assert!(!again.reused && again.iterations > 0, "the old way is not followed again: {again:?}");
    }

    /// One robot in the way of the straight line is passed by a way round it, without a tree search,
    /// within a few per cent of the shortest way, on whichever side it sticks out of the less; two
    /// robots in the way are left to the search.
    #[test]
    fn one_robot_in_the_way_is_passed_without_a_search() {
        let field = FieldGeometry::division_b();
        let config = ErrtConfig::default();
        let (start, goal) = (point(-1500.0, 0.0), point(1500.0, 0.0));
        // (y, vx, vy of the robot in the way; the side of the line the way round must keep to)
        let cases = [
            (60.0, 0.0, 0.0, -1.0),
            (-60.0, 0.0, 0.0, 1.0),
            (0.0, 0.0, 800.0, -1.0),
            (-150.0, 0.0, 0.0, 1.0),
            (40.0, 2000.0, 0.0, -1.0),
            (40.0, -2000.0, 0.0, -1.0),
        ];
        for (y_mm, vx_mm_per_s, vy_mm_per_s, side) in cases {
            let obstacles = [Obstacle { x_mm: 200.0, y_mm, vx_mm_per_s, vy_mm_per_s, radius_mm: 90.0 }];
            let req = PlanRequest::new(start, goal, &obstacles);
            let plan = ErrtPlanner::new(field.clone(), config.clone(), 6, 0).plan(&req);
            assert!(plan.detoured && plan.reached_goal && plan.iterations == 0, "{plan:?}");
            assert!(Scene::new(&field, &config, &req).path_free(&plan.path), "{plan:?}");
            let best = path_length_mm(&optimal_path(&field, &config, &req).unwrap());
            assert!(plan.length_mm() <= best * 1.02, "obstacle at y {y_mm}: {} against {best}", plan.length_mm());
            assert!(plan.path.iter().all(|p| p.y_mm * side >= 0.0), "obstacle at y {y_mm}: {:?}", plan.path);
        }
        let two = [
            Obstacle { x_mm: -300.0, y_mm: 0.0, vx_mm_per_s: 0.0, vy_mm_per_s: 0.0, radius_mm: 90.0 },
            Obstacle { x_mm: 300.0, y_mm: 100.0, vx_mm_per_s: 0.0, vy_mm_per_s: 0.0, radius_mm: 90.0 },
        ];
        let plan = ErrtPlanner::new(field.clone(), config.clone(), 6, 0).plan(&PlanRequest::new(start, goal, &two));
        assert!(!plan.detoured && plan.reached_goal && plan.iterations > 0, "{plan:?}");
        // A start inside another robot: out of it first, then round the one in the way.
        let pinned = [
            Obstacle { x_mm: -1550.0, y_mm: 0.0, vx_mm_per_s: 0.0, vy_mm_per_s: 0.0, radius_mm: 90.0 },
            Obstacle { x_mm: 200.0, y_mm: 60.0, vx_mm_per_s: 0.0, vy_mm_per_s: 0.0, radius_mm: 90.0 },
        ];
        let req = PlanRequest::new(start, goal, &pinned);
        let plan = ErrtPlanner::new(field.clone(), config.clone(), 6, 0).plan(&req);
        assert!(plan.detoured && plan.reached_goal, "{plan:?}");
        assert_eq!(plan.path[0], start);
        assert!(Scene::new(&field, &config, &req).path_free(&plan.path[1..]), "{plan:?}");
    }

    /// A start inside a robot first leaves it the shortest way; a goal inside one becomes the
    /// nearest free point; both inside, or inside a defence area, still give a free path, and
    /// NaN input gives no NaN.
    #[test]
    fn start_and_goal_inside_obstacles() {
        let field = FieldGeometry::division_b();
        let config = ErrtConfig::default();
        let obstacles = wall();
        let mut planner = ErrtPlanner::new(field.clone(), config.clone(), 2, 0);
        let req = PlanRequest::new(point(-50.0, 0.0), point(1500.0, 0.0), &obstacles);
        let scene = Scene::new(&field, &config, &req);
        let plan = planner.plan(&req);
        assert_eq!(plan.path[0], req.start);
        assert!((plan.path[1].x_mm + 201.0).abs() < 1e-6, "straight out backwards: {:?}", plan.path[1]);
        assert!(plan.reached_goal && scene.path_free(&plan.path[1..]));

        let req = PlanRequest::new(point(-1500.0, 0.0), point(30.0, 10.0), &obstacles);
        let plan = planner.plan(&req);
        let end = *plan.path.last().unwrap();
        assert!(plan.goal_moved && plan.reached_goal && scene.point_free(end));
        // Straight ahead through the wall is 171 mm; the notch between two robots is nearer.
        assert!(distance_mm(end, req.goal) <= 171.0 && end.x_mm > 0.0, "{end:?}");

        let req = PlanRequest::new(point(0.0, 100.0), point(-4300.0, 0.0), &obstacles);
        for plan in [planner.plan(&req), RrtPlanner::new(field.clone(), config.clone(), 2, 0).plan(&req)] {
            let scene = Scene::new(&field, &config, &req);
            assert!(plan.goal_moved && plan.reached_goal && scene.path_free(&plan.path[1..]), "{plan:?}");
        }

        let req = PlanRequest::new(point(f64::NAN, 0.0), point(1000.0, f64::INFINITY), &obstacles);
        let plan = planner.plan(&req);
        assert!(plan.path.iter().all(|p| p.x_mm.is_finite() && p.y_mm.is_finite()));
        let same = planner.plan(&PlanRequest::new(point(-900.0, 0.0), point(-900.0, 0.0), &obstacles));
        assert_eq!(same.path, vec![point(-900.0, 0.0); 2]);
        assert!(same.reached_goal);
    }

    /// Kept to a half, the path goes the long way round a wall whose short way crosses the
    /// halfway line; from a start in the other half it comes back no deeper than it started.
    #[test]
    fn a_path_kept_to_a_half_stays_in_it() {
        let field = FieldGeometry::division_b();
        let config = ErrtConfig::default();
        // Robots along y = 0 from x = -1600 to x = -100: the short way round is past x = +100.
        let wall: Vec<Obstacle> = (0..11)
            .map(|i| Obstacle {
                x_mm: -1600.0 + 150.0 * f64::from(i),
                y_mm: 0.0,
                vx_mm_per_s: 0.0,
                vy_mm_per_s: 0.0,
                radius_mm: 90.0,
            })
            .collect();
        let (start, goal) = (point(-300.0, -500.0), point(-300.0, 500.0));
        let shortest = optimal_path(&field, &config, &PlanRequest::new(start, goal, &wall)).unwrap();
        assert!(shortest.iter().any(|p| p.x_mm > 0.0), "the whole field: the short way, {shortest:?}");
        let req = PlanRequest { keep_to_half: Some(Side::Negative), ..PlanRequest::new(start, goal, &wall) };
        let scene = Scene::new(&field, &config, &req);
        for seed in 0..8 {
            let kept = ErrtPlanner::new(field.clone(), config.clone(), seed, 0).plan(&req);
            assert!(kept.reached_goal && kept.path.iter().all(|p| p.x_mm <= 0.0), "{:?}", kept.path);
            assert!(scene.path_free(&kept.path));
        }
        // From 30 mm over the line the short way is further over: the way back goes no deeper than
        // its start (and the slack), round the wall's other end.
        let over = PlanRequest::new(point(30.0, -500.0), goal, &wall);
        let free = ErrtPlanner::new(field.clone(), config.clone(), 1, 0).plan(&over);
        assert!(free.path.iter().any(|p| p.x_mm > 50.0), "without the half, the short way: {:?}", free.path);
        let over = PlanRequest { keep_to_half: Some(Side::Negative), ..over };
        for seed in 0..8 {
            let back = ErrtPlanner::new(field.clone(), config.clone(), seed, 0).plan(&over);
            assert!(back.reached_goal && back.path.iter().all(|p| p.x_mm <= 30.0 + 20.0), "{:?}", back.path);
        }
    }

    /// Around a wall of robots, ERRT's smoothed path is near the visibility-graph optimum and not
    /// shorter than it can be; plain RRT's is longer.
    #[test]
    fn errt_is_near_optimal_around_a_wall() {
        let field = FieldGeometry::division_b();
        let config = ErrtConfig::default();
        let obstacles = wall();
        let req = PlanRequest::new(point(-1500.0, 0.0), point(1500.0, 0.0), &obstacles);
        let best = path_length_mm(&optimal_path(&field, &config, &req).unwrap());
        let errt = ErrtPlanner::new(field.clone(), config.clone(), 5, 0).plan(&req).length_mm();
        let rrt = RrtPlanner::new(field.clone(), config.clone(), 5, 0).plan(&req).length_mm();
        assert!(errt >= best * 0.995 && errt <= best * 1.05, "errt {errt} optimal {best}");
        assert!(rrt > errt, "rrt {rrt} errt {errt}");
    }
}
