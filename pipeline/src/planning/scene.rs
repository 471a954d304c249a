//! The configuration space of one request: where the robot's centre may be.

use super::{DefenceAreas, ErrtConfig, PlanRequest, distance_sq, point};
use crate::{FieldGeometry, Point2Mm, Side};

/// Goal walls are this thick, millimetres (the rule book's 20 mm).
const GOAL_WALL_MM: f64 = 20.0;
/// How far a point pushed out of an obstacle lands beyond its edge, millimetres.
const ESCAPE_MM: f64 = 1.0;
/// How much wider a capsule's box is taken when it rules a point out, millimetres.
const BOX_SLACK_MM: f64 = 1e-3;
/// How much deeper into the other half than its start a path from over the halfway line may go,
/// millimetres: room to step round what is beside it on the way back.
const OVER_THE_LINE_SLACK_MM: f64 = 20.0;

/// A moving obstacle swept over the horizon and grown by the clearance: every point within
/// `radius_mm` of the segment `a`–`b` is blocked.
///
/// Sweeping (rather than checking where the obstacle is when the robot would arrive) keeps
/// the space static, so the planners, the smoother, reuse and the exact visibility graph all
/// see one and the same obstacle set; the robot's arrival time depends on a speed profile the
/// planner does not know, and the plan is redone every tick anyway, so only the next fraction
/// of a second matters and a short sweep covers it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Capsule {
    pub(crate) a: Point2Mm,
    pub(crate) b: Point2Mm,
    pub(crate) radius_mm: f64,
    radius_sq: f64,
    bbox: Rect,
}

/// An axis-aligned rectangle; as an obstacle its open interior is blocked.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Rect {
    pub(crate) min_x_mm: f64,
    pub(crate) min_y_mm: f64,
    pub(crate) max_x_mm: f64,
    pub(crate) max_y_mm: f64,
}

impl Rect {
    fn grown(&self, by_mm: f64) -> Rect {
        Rect {
            min_x_mm: self.min_x_mm - by_mm,
            min_y_mm: self.min_y_mm - by_mm,
            max_x_mm: self.max_x_mm + by_mm,
            max_y_mm: self.max_y_mm + by_mm,
        }
    }

    fn contains_closed(&self, p: Point2Mm) -> bool {
        (self.min_x_mm..=self.max_x_mm).contains(&p.x_mm) && (self.min_y_mm..=self.max_y_mm).contains(&p.y_mm)
    }

    fn contains_open(&self, p: Point2Mm) -> bool {
        p.x_mm > self.min_x_mm && p.x_mm < self.max_x_mm && p.y_mm > self.min_y_mm && p.y_mm < self.max_y_mm
    }

    fn overlaps(&self, o: &Rect) -> bool {
        self.min_x_mm <= o.max_x_mm
            && o.min_x_mm <= self.max_x_mm
            && self.min_y_mm <= o.max_y_mm
            && o.min_y_mm <= self.max_y_mm
    }

    /// Whether the segment passes through the open interior (touching an edge or corner is allowed).
    fn blocks_segment(&self, a: Point2Mm, b: Point2Mm) -> bool {
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let d = point(b.x_mm - a.x_mm, b.y_mm - a.y_mm);
        for (p, dp, lo, hi) in
            [(a.x_mm, d.x_mm, self.min_x_mm, self.max_x_mm), (a.y_mm, d.y_mm, self.min_y_mm, self.max_y_mm)]
        {
            if dp == 0.0 {
                if p <= lo || p >= hi {
                    return false;
                }
            } else {
                let (mut ta, mut tb) = ((lo - p) / dp, (hi - p) / dp);
                if ta > tb {
                    std::mem::swap(&mut ta, &mut tb);
                }
                t0 = t0.max(ta);
                t1 = t1.min(tb);
                if t0 > t1 {
                    return false;
                }
            }
        }
        // The clipped piece may lie on the boundary only; its midpoint tells.
        let tm = 0.5 * (t0 + t1);
        self.contains_open(point(a.x_mm + d.x_mm * tm, a.y_mm + d.y_mm * tm))
    }
}

/// Where the centre of one robot may be for one request: inside the walls less its radius,
/// outside every grown obstacle, goal and (as the request says) defence area.
#[derive(Debug, Clone)]
pub struct Scene {
    pub(crate) bounds: Rect,
    pub(crate) capsules: Vec<Capsule>,
    pub(crate) rects: Vec<Rect>,
}

impl Scene {
    /// The scene of `req` on `field` for a robot as `config` describes it.
    pub fn new(field: &FieldGeometry, config: &ErrtConfig, req: &PlanRequest<'_>) -> Scene {
        let mut scene = Scene {
            bounds: Rect { min_x_mm: 0.0, min_y_mm: 0.0, max_x_mm: 0.0, max_y_mm: 0.0 },
            capsules: Vec::new(),
            rects: Vec::new(),
        };
        scene.rebuild(field, config, req);
        scene
    }

    /// Refills this scene for another request, keeping its buffers.
    pub(crate) fn rebuild(&mut self, field: &FieldGeometry, config: &ErrtConfig, req: &PlanRequest<'_>) {
        let half_x = field.half_length_mm() + field.boundary_mm - config.robot_radius_mm;
        let half_y = field.half_width_mm() + field.boundary_mm - config.robot_radius_mm;
        self.bounds = Rect { min_x_mm: -half_x, min_y_mm: -half_y, max_x_mm: half_x, max_y_mm: half_y };
        self.capsules.clear();
        let horizon_s = finite_or(config.obstacle_horizon_s, 0.0).max(0.0);
        for o in req.obstacles {
            let (x, y) = (o.x_mm, o.y_mm);
            let radius_mm = finite_or(o.radius_mm, 0.0).max(0.0) + config.robot_radius_mm + config.margin_mm;
            if !(x.is_finite() && y.is_finite() && radius_mm > 0.0) {
                continue; // an obstacle nobody knows the place of cannot be avoided; NaN must not spread
            }
            let a = point(x, y);
            let b = point(x + finite_or(o.vx_mm_per_s, 0.0) * horizon_s, y + finite_or(o.vy_mm_per_s, 0.0) * horizon_s);
            let bbox = Rect {
                min_x_mm: a.x_mm.min(b.x_mm),
                min_y_mm: a.y_mm.min(b.y_mm),
                max_x_mm: a.x_mm.max(b.x_mm),
                max_y_mm: a.y_mm.max(b.y_mm),
            }
            .grown(radius_mm);
            self.capsules.push(Capsule { a, b, radius_mm, radius_sq: radius_mm * radius_mm, bbox });
        }
        self.rects.clear();
        let (hl, robot) = (field.half_length_mm(), config.robot_radius_mm);
        for side in [Side::Negative, Side::Positive] {
            // The goal box (walls included) is solid; the robot's edge may touch it.
            let (inner, outer) = (hl, hl + field.goal_depth_mm + GOAL_WALL_MM);
            let half_w = field.goal_width_mm / 2.0 + GOAL_WALL_MM;
            self.rects.push(side_rect(side, inner, outer, half_w).grown(robot));
            let avoid = match req.defence_areas {
                DefenceAreas::Enter => false,
                DefenceAreas::AvoidBoth => true,
                DefenceAreas::AvoidOnly(s) => s == side,
            };
            if avoid {
                let area = side_rect(side, hl - field.defence_depth_mm, hl, field.defence_width_mm / 2.0);
                self.rects.push(area.grown(robot + config.margin_mm));
            }
        }
        if let Some(own) = req.keep_to_half {
            // The other half, out to the walls: the centre may reach the halfway line, no further.
            // A start already over it (pushed there) may come back but go no deeper: planned as free
            // of the half, the way round an obstacle led through the other half for seconds.
            let over_mm = -req.start.x_mm * own.sign();
            let from_mm = if over_mm > 0.0 { over_mm + OVER_THE_LINE_SLACK_MM } else { 0.0 };
            let far_mm = self.bounds.max_x_mm + 1.0;
            let half_w = self.bounds.max_y_mm + 1.0;
            if from_mm < far_mm {
                self.rects.push(side_rect(own.opposite(), from_mm, far_mm, half_w));
            }
        }
    }

    /// Whether the robot's centre may be at `p`.
    pub fn point_free(&self, p: Point2Mm) -> bool {
        // Outside a capsule's box (grown by its radius) a point is further than the radius from
        // its axis, so the exact distance is needed only inside the box; the box is taken a
        // micrometre wider, so that rounding at its edge cannot decide otherwise than the distance.
        self.bounds.contains_closed(p)
            && self.capsules.iter().all(|c| {
                !c.bbox.grown(BOX_SLACK_MM).contains_open(p) || point_segment_distance_sq(p, c.a, c.b) >= c.radius_sq
            })
            && self.rects.iter().all(|r| !r.contains_open(p))
    }

    /// Whether the robot's centre may move along the segment from `a` to `b`.
    pub fn segment_free(&self, a: Point2Mm, b: Point2Mm) -> bool {
        if !(self.bounds.contains_closed(a) && self.bounds.contains_closed(b)) {
            return false; // the bounds are convex, so both ends inside is enough
        }
        let bbox = Rect {
            min_x_mm: a.x_mm.min(b.x_mm),
            min_y_mm: a.y_mm.min(b.y_mm),
            max_x_mm: a.x_mm.max(b.x_mm),
            max_y_mm: a.y_mm.max(b.y_mm),
        };
        for c in &self.capsules {
            if c.bbox.overlaps(&bbox) && segment_distance_sq(a, b, c.a, c.b) < c.radius_sq {
                return false;
            }
        }
        self.rects.iter().all(|r| !(r.overlaps(&bbox) && r.blocks_segment(a, b)))
    }

    /// The one robot whose capsule the segment from `a` to `b` passes through, if exactly one does
    /// (walls, goals and areas are not asked).
    pub(crate) fn lone_blocker(&self, a: Point2Mm, b: Point2Mm) -> Option<&Capsule> {
        let bbox = Rect {
            min_x_mm: a.x_mm.min(b.x_mm),
            min_y_mm: a.y_mm.min(b.y_mm),
            max_x_mm: a.x_mm.max(b.x_mm),
            max_y_mm: a.y_mm.max(b.y_mm),
        };
        let mut blocking = self
            .capsules
            .iter()
            .filter(|c| c.bbox.overlaps(&bbox) && segment_distance_sq(a, b, c.a, c.b) < c.radius_sq);
        let first = blocking.next()?;
        blocking.next().is_none().then_some(first)
    }

    /// Whether every segment of `path` is free (a path of one point: whether that point is).
    pub fn path_free(&self, path: &[Point2Mm]) -> bool {
        match path {
            [] => true,
            [p] => self.point_free(*p),
            _ => path.windows(2).all(|w| self.segment_free(w[0], w[1])),
        }
    }

    /// The free point nearest `p` (`p` itself when free). Deterministic: first the exact way out of
    /// each obstacle holding `p`, then rings of growing radius. A field with no free point at all
    /// gives `p` clamped into the walls.
    pub fn nearest_free_point(&self, p: Point2Mm) -> Point2Mm {
        let p = if p.x_mm.is_finite() && p.y_mm.is_finite() { p } else { point(0.0, 0.0) };
        if self.point_free(p) {
            return p;
        }
        let clamped = point(
            p.x_mm.clamp(self.bounds.min_x_mm, self.bounds.max_x_mm),
            p.y_mm.clamp(self.bounds.min_y_mm, self.bounds.max_y_mm),
        );
        let mut best: Option<(f64, Point2Mm)> = None;
        let mut consider = |q: Point2Mm| {
            let q = point(
                q.x_mm.clamp(self.bounds.min_x_mm, self.bounds.max_x_mm),
                q.y_mm.clamp(self.bounds.min_y_mm, self.bounds.max_y_mm),
            );
            let d = distance_sq(p, q);
            if best.is_none_or(|(bd, _)| d < bd) && self.point_free(q) {
                best = Some((d, q));
            }
        };
        consider(clamped);
        for c in &self.capsules {
            let (cx, cy) = closest_on_segment(clamped, c.a, c.b);
            let (mut dx, mut dy) = (clamped.x_mm - cx, clamped.y_mm - cy);
            // Only the obstacles holding the point: the way out of one further off leads towards it,
            // and taken as nearest it would send a robot wedged between two others across the field.
            if dx * dx + dy * dy >= c.radius_sq {
                continue;
            }
            let len = libm::sqrt(dx * dx + dy * dy);
            if len < 1e-9 {
                // On the axis: leave at right angles to it (or along x for a standing obstacle).
                let (ax, ay) = (c.b.x_mm - c.a.x_mm, c.b.y_mm - c.a.y_mm);
                let alen = libm::sqrt(ax * ax + ay * ay);
                (dx, dy) = if alen < 1e-9 { (1.0, 0.0) } else { (-ay / alen, ax / alen) };
                for s in [1.0, -1.0] {
                    consider(point(cx + s * dx * (c.radius_mm + ESCAPE_MM), cy + s * dy * (c.radius_mm + ESCAPE_MM)));
                }
            } else {
                let k = (c.radius_mm + ESCAPE_MM) / len;
                consider(point(cx + dx * k, cy + dy * k));
            }
        }
        for r in &self.rects {
            if r.contains_open(clamped) {
                consider(point(r.min_x_mm - ESCAPE_MM, clamped.y_mm));
                consider(point(r.max_x_mm + ESCAPE_MM, clamped.y_mm));
                consider(point(clamped.x_mm, r.min_y_mm - ESCAPE_MM));
                consider(point(clamped.x_mm, r.max_y_mm + ESCAPE_MM));
            }
        }
        if let Some((_, q)) = best {
            return q;
        }
        // Overlapping obstacles: search outwards, 25 mm rings, 64 directions each.
        for ring in 1..=400 {
            let r_mm = 25.0 * ring as f64;
            for &(cos, sin) in ring_directions() {
                let q = point(clamped.x_mm + r_mm * cos, clamped.y_mm + r_mm * sin);
                if self.point_free(q) {
                    return q;
                }
            }
        }
        clamped
    }
}

/// Directions of the ring search out of overlapping obstacles.
const RING_DIRECTIONS: usize = 64;

/// The cosine and sine of each ring direction, worked out once (`libm`, so the same everywhere).
fn ring_directions() -> &'static [(f64, f64); RING_DIRECTIONS] {
    static DIRECTIONS: std::sync::OnceLock<[(f64, f64); RING_DIRECTIONS]> = std::sync::OnceLock::new();
    DIRECTIONS.get_or_init(|| {
        std::array::from_fn(|k| {
            let angle_rad = std::f64::consts::TAU * k as f64 / RING_DIRECTIONS as f64;
            let (s, c) = libm::sincos(angle_rad);
            (c, s)
        })
    })
}

fn finite_or(x: f64, fallback: f64) -> f64 {
    if x.is_finite() { x } else { fallback }
}

/// The rectangle between `from_goal_line_mm`..`to_mm` (distances from the centre along x, on `side`)
/// and |y| ≤ `half_width_mm`.
fn side_rect(side: Side, from_mm: f64, to_mm: f64, half_width_mm: f64) -> Rect {
    let (x0, x1) = (side.sign() * from_mm, side.sign() * to_mm);
    Rect { min_x_mm: x0.min(x1), min_y_mm: -half_width_mm, max_x_mm: x0.max(x1), max_y_mm: half_width_mm }
}

fn closest_on_segment(p: Point2Mm, a: Point2Mm, b: Point2Mm) -> (f64, f64) {
    let (dx, dy) = (b.x_mm - a.x_mm, b.y_mm - a.y_mm);
    let len_sq = dx * dx + dy * dy;
    let t =
        if len_sq > 0.0 { (((p.x_mm - a.x_mm) * dx + (p.y_mm - a.y_mm) * dy) / len_sq).clamp(0.0, 1.0) } else { 0.0 };
    (a.x_mm + t * dx, a.y_mm + t * dy)
}

pub(crate) fn point_segment_distance_sq(p: Point2Mm, a: Point2Mm, b: Point2Mm) -> f64 {
    let (cx, cy) = closest_on_segment(p, a, b);
    let (ex, ey) = (p.x_mm - cx, p.y_mm - cy);
    ex * ex + ey * ey
}

/// Squared distance between segments `p1`–`q1` and `p2`–`q2` (Ericson, Real-Time Collision
/// Detection, 5.1.9), zero when they cross.
pub(crate) fn segment_distance_sq(p1: Point2Mm, q1: Point2Mm, p2: Point2Mm, q2: Point2Mm) -> f64 {
    const EPS: f64 = 1e-12;
    let (d1x, d1y) = (q1.x_mm - p1.x_mm, q1.y_mm - p1.y_mm);
    let (d2x, d2y) = (q2.x_mm - p2.x_mm, q2.y_mm - p2.y_mm);
    let (rx, ry) = (p1.x_mm - p2.x_mm, p1.y_mm - p2.y_mm);
    let a = d1x * d1x + d1y * d1y;
    let e = d2x * d2x + d2y * d2y;
    let f = d2x * rx + d2y * ry;
    let (s, t);
    if a <= EPS && e <= EPS {
        return rx * rx + ry * ry;
    }
    if a <= EPS {
        s = 0.0;
        t = (f / e).clamp(0.0, 1.0);
    } else {
        let c = d1x * rx + d1y * ry;
        if e <= EPS {
            t = 0.0;
            s = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = d1x * d2x + d1y * d2y;
            let denom = a * e - b * b;
            let s0 = if denom > EPS * a * e { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let t0 = (b * s0 + f) / e;
            if t0 < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t0 > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            } else {
                t = t0;
                s = s0;
            }
        }
    }
    let (ex, ey) = (p1.x_mm + d1x * s - (p2.x_mm + d2x * t), p1.y_mm + d1y * s - (p2.y_mm + d2y * t));
    ex * ex + ey * ey
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planning::Obstacle;

    fn still(x_mm: f64, y_mm: f64) -> Obstacle {
        Obstacle { x_mm, y_mm, vx_mm_per_s: 0.0, vy_mm_per_s: 0.0, radius_mm: 90.0 }
    }

    /// Segment distance agrees with dense sampling of both segments, crossing or not.
    #[test]
    fn segment_distance_matches_sampling() {
        let mut rng = crate::SeededRng::new(1, 0);
        for _ in 0..2000 {
            let mut p = || point(rng.uniform(-100.0, 100.0), rng.uniform(-100.0, 100.0));
            let (a, b, c, d) = (p(), p(), p(), p());
            let exact = libm::sqrt(segment_distance_sq(a, b, c, d));
            let mut sampled = f64::INFINITY;
            for i in 0..=200 {
                let q =
                    point(a.x_mm + (b.x_mm - a.x_mm) * i as f64 / 200.0, a.y_mm + (b.y_mm - a.y_mm) * i as f64 / 200.0);
                sampled = sampled.min(libm::sqrt(point_segment_distance_sq(q, c, d)));
            }
            assert!(exact <= sampled + 1e-9 && sampled - exact < 1.5, "exact {exact} sampled {sampled}");
        }
    }

    /// Moving obstacles block their sweep, defence areas block only when asked, walls bound the centre.
    #[test]
    fn sweep_areas_and_walls() {
        let field = FieldGeometry::division_b();
        let config = ErrtConfig::default();
        let moving = [Obstacle { vx_mm_per_s: 1000.0, ..still(0.0, 0.0) }];
        let mut req = PlanRequest::new(point(-2000.0, 0.0), point(2000.0, 0.0), &moving);
        let scene = Scene::new(&field, &config, &req);
        assert!(!scene.point_free(point(190.0, 0.0)) && !scene.point_free(point(390.0, 0.0)));
        assert!(scene.point_free(point(410.0, 0.0)) && scene.point_free(point(0.0, 201.0)));
        assert!(!scene.point_free(point(-4000.0, 0.0)), "own defence area");
        assert!(!scene.point_free(point(4600.0, 0.0)), "inside a goal");
        assert!(scene.point_free(point(4710.0, 3210.0)) && !scene.point_free(point(4711.0, 0.0)), "wall less radius");
        req.defence_areas = DefenceAreas::AvoidOnly(Side::Positive);
        let scene = Scene::new(&field, &config, &req);
        assert!(scene.point_free(point(-4000.0, 0.0)) && !scene.point_free(point(4000.0, 0.0)));
        assert!(!scene.segment_free(point(-500.0, 0.0), point(500.0, 0.0)));
        assert!(!scene.segment_free(point(3000.0, 0.0), point(4400.0, 100.0)));
        assert!(scene.segment_free(point(-500.0, 300.0), point(500.0, 300.0)));
    }

    /// The nearest free point leaves a single disc radially and escapes overlapping ones.
    #[test]
    fn nearest_free_point_escapes() {
        let field = FieldGeometry::division_b();
        let config = ErrtConfig::default();
        let one = [still(0.0, 0.0)];
        let req = PlanRequest::new(point(0.0, 0.0), point(1.0, 1.0), &one);
        let scene = Scene::new(&field, &config, &req);
        let q = scene.nearest_free_point(point(50.0, 0.0));
        assert!((q.x_mm - 201.0).abs() < 1e-9 && q.y_mm.abs() < 1e-9, "{q:?}");
        let q = scene.nearest_free_point(point(0.0, 0.0));
        assert!(scene.point_free(q) && (libm::hypot(q.x_mm, q.y_mm) - 201.0).abs() < 1e-9);
        let crowd = [still(0.0, 0.0), still(150.0, 0.0), still(75.0, 130.0), still(75.0, -130.0)];
        let req = PlanRequest::new(point(0.0, 0.0), point(1.0, 1.0), &crowd);
        let scene = Scene::new(&field, &config, &req);
        let q = scene.nearest_free_point(point(75.0, 0.0));
        assert!(scene.point_free(q) && q.x_mm.is_finite());
        let q = scene.nearest_free_point(point(f64::NAN, 9e9));
        assert!(scene.point_free(q));
        // Wedged between two robots, with a third standing off: out of the gap between the two,
        // not to the third's edge a metre and more away.
        let wedged = [still(160.0, -80.0), still(-70.0, -165.0), still(100.0, -1300.0)];
        let req = PlanRequest::new(point(0.0, 0.0), point(1.0, 1.0), &wedged);
        let scene = Scene::new(&field, &config, &req);
        let q = scene.nearest_free_point(point(0.0, 0.0));
        assert!(scene.point_free(q) && libm::hypot(q.x_mm, q.y_mm) < 250.0, "{q:?}");
    }
}
