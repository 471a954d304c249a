//! `wingers bench planner`: ERRT and plain RRT against the exact optimum on random scenes.
//!
//! Each scenario is drawn from its own generator (the run's seed, stream = scenario number):
//! 11 robots anywhere inside the field lines of the Division B field, each moving at up to
//! 2 m/s in any direction, and a start and goal inside the field lines that are free (both
//! defence areas are avoided). A query is feasible when the visibility graph finds a path.
//!
//! Three planners are timed on every scene, one plan each, each planner fresh:
//! - **ERRT warm**: first planned (untimed) on the scene one 60 Hz tick earlier: robots moved
//!   back along their velocity with a few millimetres of noise, start and goal a few
//!   centimetres off. The timed plan then meets a filled waypoint cache and a previous path,
//!   as it does every tick in a match.
//! - **ERRT cold**: the first plan of a new planner (empty cache, nothing to reuse).
//! - **RRT**: the plain RRT.
//!
//! Success is a path that reaches the goal and keeps the clearance everywhere. Path length is
//! divided by the optimum's (which is itself within 0.5 % above the true optimum, so a ratio
//! can dip just below 1).

use pipeline::planning::{
    DefenceAreas, ErrtConfig, ErrtPlanner, Obstacle, Plan, PlanRequest, RrtPlanner, Scene, optimal_path, path_length_mm,
};
use pipeline::{FieldGeometry, Point2Mm, SeededRng};
use serde::Serialize;
use std::time::Instant;

/// What to measure.
#[derive(Debug, Clone)]
pub struct PlannerBenchSpec {
    /// Random scenes.
    pub scenarios: u32,
    /// Seed of the scenes and the planners.
    pub seed: u64,
    /// Moving robots per scene.
    pub obstacles: usize,
    /// Top speed of a robot, millimetres per second.
    pub max_obstacle_speed_mm_per_s: f64,
}

impl Default for PlannerBenchSpec {
    fn default() -> Self {
        PlannerBenchSpec { scenarios: 10_000, seed: 1, obstacles: 11, max_obstacle_speed_mm_per_s: 2000.0 }
    }
}

/// One planner's figures.
#[derive(Debug, Clone, Serialize)]
pub struct PlannerFigures {
    /// Which planner.
    pub planner: String,
    /// Median wall time per plan over all scenes, microseconds.
    pub median_us: f64,
    /// 99th percentile of the time per plan, microseconds.
    pub p99_us: f64,
    /// Longest plan, microseconds.
    pub max_us: f64,
    /// Share of feasible scenes with a path that reaches the goal and keeps the clearance.
    pub success_rate: f64,
    /// Paths that touched an obstacle (must be zero).
    pub colliding_paths: u32,
    /// Median of path length over the optimal length, successful feasible scenes.
    pub median_length_ratio: f64,
    /// 95th percentile of the same ratio.
    pub p95_length_ratio: f64,
    /// Share of plans that kept the previous path.
    pub reused_share: f64,
    /// Median tree extensions per plan.
    pub median_iterations: f64,
    /// Median time on the feasible scenes whose optimum is not a straight line, microseconds.
    pub blocked_median_us: f64,
    /// 99th percentile of the same, microseconds.
    pub blocked_p99_us: f64,
    /// Median length ratio on the same scenes (successful ones).
    pub blocked_median_length_ratio: f64,
    /// 95th percentile of that ratio.
    pub blocked_p95_length_ratio: f64,
}

/// The whole run.
#[derive(Debug, Clone, Serialize)]
pub struct PlannerBenchReport {
    /// Scenes drawn.
    pub scenarios: u32,
    /// Scenes with a path (by the visibility graph).
    pub feasible: u32,
    /// Share of feasible scenes whose optimum is the straight segment.
    pub straight_share: f64,
    /// Seed.
    pub seed: u64,
    /// Moving robots per scene.
    pub obstacles: usize,
    /// Top robot speed, millimetres per second.
    pub max_obstacle_speed_mm_per_s: f64,
    /// ERRT with a cache and a previous path from the tick before.
    pub errt_warm: PlannerFigures,
    /// ERRT's first plan.
    pub errt_cold: PlannerFigures,
    /// Plain RRT.
    pub rrt: PlannerFigures,
    /// Median time of the visibility graph, microseconds (the reference, not a planner).
    pub optimal_median_us: f64,
}

/// One planner's raw results, gathered per scene.
#[derive(Default)]
struct Tally {
    times_us: Vec<f64>,
    ratios: Vec<f64>,
    blocked_times_us: Vec<f64>,
    blocked_ratios: Vec<f64>,
    iterations: Vec<f64>,
    successes: u32,
    collisions: u32,
    reused: u32,
}

impl Tally {
    /// One plan; `optimal` is the optimum's length and whether it is bent (None: infeasible).
    fn add(&mut self, plan: &Plan, time_us: f64, scene: &Scene, optimal: Option<(f64, bool)>) {
        self.times_us.push(time_us);
        let blocked = optimal.is_some_and(|(_, bent)| bent);
        if blocked {
            self.blocked_times_us.push(time_us);
        }
        self.iterations.push(f64::from(plan.iterations));
        self.reused += u32::from(plan.reused);
        let free = scene.path_free(&plan.path);
        self.collisions += u32::from(!free);
        if let Some((optimal_mm, _)) = optimal
            && plan.reached_goal
            && free
        {
            self.successes += 1;
            if optimal_mm > 1.0 {
                let ratio = plan.length_mm() / optimal_mm;
                self.ratios.push(ratio);
                if blocked {
                    self.blocked_ratios.push(ratio);
                }
            }
        }
    }

    fn figures(mut self, planner: &str, feasible: u32) -> PlannerFigures {
        let plans = self.times_us.len().max(1) as f64;
        PlannerFigures {
            planner: planner.to_owned(),
            median_us: quantile(&mut self.times_us, 0.5),
            p99_us: quantile(&mut self.times_us, 0.99),
            max_us: quantile(&mut self.times_us, 1.0),
            success_rate: f64::from(self.successes) / f64::from(feasible.max(1)),
            colliding_paths: self.collisions,
            median_length_ratio: quantile(&mut self.ratios, 0.5),
            p95_length_ratio: quantile(&mut self.ratios, 0.95),
            reused_share: f64::from(self.reused) / plans,
            median_iterations: quantile(&mut self.iterations, 0.5),
            blocked_median_us: quantile(&mut self.blocked_times_us, 0.5),
            blocked_p99_us: quantile(&mut self.blocked_times_us, 0.99),
            blocked_median_length_ratio: quantile(&mut self.blocked_ratios, 0.5),
            blocked_p95_length_ratio: quantile(&mut self.blocked_ratios, 0.95),
        }
    }
}

/// The nearest-rank quantile (0 for no values).
fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let rank = (q * v.len() as f64).ceil() as usize;
    v[rank.clamp(1, v.len()) - 1]
}

/// One random scene: robots, a free start and a free goal.
struct Scenario {
    obstacles: Vec<Obstacle>,
    start: Point2Mm,
    goal: Point2Mm,
}

fn scenario(spec: &PlannerBenchSpec, field: &FieldGeometry, config: &ErrtConfig, index: u32) -> Scenario {
    let mut rng = SeededRng::new(spec.seed, u64::from(index));
    let (hx, hy) = (field.half_length_mm(), field.half_width_mm());
    let obstacles = (0..spec.obstacles)
        .map(|_| {
            let speed = rng.uniform(0.0, spec.max_obstacle_speed_mm_per_s);
            let heading_rad = rng.uniform(0.0, std::f64::consts::TAU);
            Obstacle {
                x_mm: rng.uniform(-hx, hx),
                y_mm: rng.uniform(-hy, hy),
                vx_mm_per_s: speed * libm::cos(heading_rad),
                vy_mm_per_s: speed * libm::sin(heading_rad),
                radius_mm: 90.0,
            }
        })
        .collect::<Vec<_>>();
    let scene = Scene::new(
        field,
        config,
        &PlanRequest::new(Point2Mm { x_mm: 0.0, y_mm: 0.0 }, Point2Mm { x_mm: 0.0, y_mm: 0.0 }, &obstacles),
    );
    let mut free_point = || {
        let mut p = Point2Mm { x_mm: 0.0, y_mm: 0.0 };
        for _ in 0..1000 {
            p = Point2Mm { x_mm: rng.uniform(-hx, hx), y_mm: rng.uniform(-hy, hy) };
            if scene.point_free(p) {
                break;
            }
        }
        p
    };
    let (start, goal) = (free_point(), free_point());
    Scenario { obstacles, start, goal }
}

/// The same scene one 60 Hz tick earlier, seen with a little noise.
fn tick_before(s: &Scenario, rng: &mut SeededRng) -> Scenario {
    const TICK_S: f64 = 1.0 / 60.0;
    let obstacles = s
        .obstacles
        .iter()
        .map(|o| Obstacle {
            x_mm: o.x_mm - o.vx_mm_per_s * TICK_S + rng.gaussian(3.0),
            y_mm: o.y_mm - o.vy_mm_per_s * TICK_S + rng.gaussian(3.0),
            ..*o
        })
        .collect();
    let mut nudge = |p: Point2Mm, sigma_mm: f64| Point2Mm {
        x_mm: p.x_mm + rng.gaussian(sigma_mm),
        y_mm: p.y_mm + rng.gaussian(sigma_mm),
    };
    Scenario { obstacles, start: nudge(s.start, 20.0), goal: nudge(s.goal, 10.0) }
}

fn request(s: &Scenario) -> PlanRequest<'_> {
    PlanRequest {
        start: s.start,
        goal: s.goal,
        obstacles: &s.obstacles,
        defence_areas: DefenceAreas::AvoidBoth,
        keep_to_half: None,
    }
}

fn timed<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let started = Instant::now();
    let out = f();
    (out, started.elapsed().as_secs_f64() * 1e6)
}

/// Runs the benchmark on one thread; `progress(done, total)` is called every hundred scenes.
pub fn bench_planner(spec: &PlannerBenchSpec, mut progress: impl FnMut(u64, u64)) -> PlannerBenchReport {
    let field = FieldGeometry::division_b();
    let config = ErrtConfig::default();
    let (mut warm, mut cold, mut rrt) = (Tally::default(), Tally::default(), Tally::default());
    let mut optimal_us = Vec::with_capacity(spec.scenarios as usize);
    let (mut feasible, mut straight) = (0u32, 0u32);
    for index in 0..spec.scenarios {
        let now = scenario(spec, &field, &config, index);
        let req = request(&now);
        let scene = Scene::new(&field, &config, &req);
        let (optimal, us) = timed(|| optimal_path(&field, &config, &req));
        optimal_us.push(us);
        let optimal_mm = optimal.as_ref().map(|p| (path_length_mm(p), p.len() > 2));
        if let Some(path) = &optimal {
            feasible += 1;
            straight += u32::from(path.len() == 2);
        }
        // Every planner of this scene draws from the scene's own stream of the run's seed.
        let robot_stream = u64::from(index);
        let mut perturb = SeededRng::new(spec.seed ^ 0x5eed, robot_stream);
        let before = tick_before(&now, &mut perturb);

        let mut planner = ErrtPlanner::new(field.clone(), config.clone(), spec.seed, robot_stream);
        planner.plan(&request(&before));
        let (plan, us) = timed(|| planner.plan(&req));
        warm.add(&plan, us, &scene, optimal_mm);

        let mut planner = ErrtPlanner::new(field.clone(), config.clone(), spec.seed, robot_stream);
        let (plan, us) = timed(|| planner.plan(&req));
        cold.add(&plan, us, &scene, optimal_mm);

        let mut planner = RrtPlanner::new(field.clone(), config.clone(), spec.seed, robot_stream);
        let (plan, us) = timed(|| planner.plan(&req));
        rrt.add(&plan, us, &scene, optimal_mm);

        if (index + 1) % 100 == 0 || index + 1 == spec.scenarios {
            progress(u64::from(index + 1), u64::from(spec.scenarios));
        }
    }
    PlannerBenchReport {
        scenarios: spec.scenarios,
        feasible,
        straight_share: f64::from(straight) / f64::from(feasible.max(1)),
        seed: spec.seed,
        obstacles: spec.obstacles,
        max_obstacle_speed_mm_per_s: spec.max_obstacle_speed_mm_per_s,
        errt_warm: warm.figures("ERRT warm", feasible),
        errt_cold: cold.figures("ERRT cold", feasible),
        rrt: rrt.figures("RRT", feasible),
        optimal_median_us: quantile(&mut optimal_us, 0.5),
    }
}

impl std::fmt::Display for PlannerBenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "planner bench: {} scenes on the Division B field, {} robots moving at up to {:.1} m/s, seed {}; {} feasible ({:.1} % of those in a straight line)",
            self.scenarios,
            self.obstacles,
            self.max_obstacle_speed_mm_per_s / 1000.0,
            self.seed,
            self.feasible,
            100.0 * self.straight_share
        )?;
        writeln!(
            f,
            "  {:10} {:>10} {:>9} {:>9} {:>9} {:>10} {:>9} {:>8} {:>10} {:>10}",
            "planner",
            "median µs",
            "p99 µs",
            "max µs",
            "success",
            "collisions",
            "length×",
            "p95 ×",
            "reused",
            "iterations"
        )?;
        for p in [&self.errt_warm, &self.errt_cold, &self.rrt] {
            writeln!(
                f,
                "  {:10} {:>10.1} {:>9.1} {:>9.0} {:>8.2}% {:>10} {:>9.3} {:>8.3} {:>9.1}% {:>10.0}",
                p.planner,
                p.median_us,
                p.p99_us,
                p.max_us,
                100.0 * p.success_rate,
                p.colliding_paths,
                p.median_length_ratio,
                p.p95_length_ratio,
                100.0 * p.reused_share,
                p.median_iterations
            )?;
        }
        writeln!(f, "  the {:.1} % of feasible scenes not in a straight line:", 100.0 * (1.0 - self.straight_share))?;
        for p in [&self.errt_warm, &self.errt_cold, &self.rrt] {
            writeln!(
                f,
                "  {:10} {:>10.1} {:>9.1} {:>9} {:>9} {:>10} {:>9.3} {:>8.3}",
                p.planner,
                p.blocked_median_us,
                p.blocked_p99_us,
                "",
                "",
                "",
                p.blocked_median_length_ratio,
                p.blocked_p95_length_ratio
            )?;
        }
        writeln!(f, "  visibility graph (optimum): median {:.1} µs", self.optimal_median_us)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A short run gives sane figures: every feasible scene mostly solved, no collisions, ratios ≥ ~1.
    #[test]
    fn short_run_is_sane() {
        let report = bench_planner(&PlannerBenchSpec { scenarios: 30, ..Default::default() }, |_, _| {});
        assert_eq!(report.scenarios, 30);
        assert!(report.feasible >= 25, "{report}");
        for p in [&report.errt_warm, &report.errt_cold, &report.rrt] {
            assert_eq!(p.colliding_paths, 0, "{report}");
            assert!(p.success_rate > 0.9 && p.median_length_ratio >= 0.99, "{report}");
        }
    }
}
