//! The exact shortest path, for evaluation: a visibility graph over the obstacles and A*.
//!
//! Each swept disc (a capsule) is replaced by the circumscribed polygon of 32 sides per full turn,
//! pushed out by a hair so its edges clear the capsule; its length overshoots the capsule's outline
//! by 1/cos(π/32) − 1 < 0.5 %, so the path found is within 0.5 % of the true optimum (and may use
//! gaps a polygon would close, being checked against the capsules themselves). Rectangles keep
//! their corners. In a convex room with convex obstacles a shortest path bends only at obstacle
//! corners, and only where it is tangent to the obstacle, which prunes almost every edge.

use super::scene::Scene;
use super::{ErrtConfig, PlanRequest, distance_mm, point};
use crate::{FieldGeometry, Point2Mm};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Polygon sides per full turn around a swept disc.
const SIDES: usize = 32;
/// How far polygon corners sit beyond the obstacle they stand for, millimetres.
const PAD_MM: f64 = 0.01;
const NONE: u32 = u32::MAX;

#[derive(Debug, Clone, Copy)]
struct Vertex {
    p: Point2Mm,
    /// Neighbouring corners on its polygon (for the tangency test); none for start and goal.
    around: Option<(Point2Mm, Point2Mm)>,
}

/// The shortest free path for `req` in the same space the planners see (same clearance, sweep,
/// areas and walls, and the same handling of a start or goal inside an obstacle), or `None` when
/// the goal cannot be reached. Pure and deterministic.
pub fn optimal_path(field: &FieldGeometry, config: &ErrtConfig, req: &PlanRequest<'_>) -> Option<Vec<Point2Mm>> {
    let scene = Scene::new(field, config, req);
    let start = req.start;
    if !(start.x_mm.is_finite() && start.y_mm.is_finite() && req.goal.x_mm.is_finite() && req.goal.y_mm.is_finite()) {
        return None;
    }
    let free_start = scene.nearest_free_point(start);
    let goal = scene.nearest_free_point(req.goal);
    let mut prefix = Vec::new();
    if free_start != start {
        prefix.push(start);
    }
    let mut vertices = vec![Vertex { p: free_start, around: None }, Vertex { p: goal, around: None }];
    let cos_half = libm::cos(std::f64::consts::PI / SIDES as f64);
    for c in &scene.capsules {
        let r_mm = (c.radius_mm + PAD_MM) / cos_half;
        let (ax, ay) = (c.b.x_mm - c.a.x_mm, c.b.y_mm - c.a.y_mm);
        let axis_rad = if ax == 0.0 && ay == 0.0 { 0.0 } else { libm::atan2(ay, ax) };
        // Corner k points at axis + (k + ½)·2π/n: never square to the axis, so each corner
        // belongs to exactly one end of the capsule (the Minkowski sum of polygon and axis).
        let corners: Vec<Point2Mm> = (0..SIDES)
            .map(|k| {
                let from_axis_rad = (k as f64 + 0.5) * std::f64::consts::TAU / SIDES as f64;
                let angle_rad = axis_rad + from_axis_rad;
                let end = if libm::cos(from_axis_rad) > 0.0 { c.b } else { c.a };
                let (s, c) = libm::sincos(angle_rad);
                point(end.x_mm + r_mm * c, end.y_mm + r_mm * s)
            })
            .collect();
        push_polygon(&scene, &corners, &mut vertices);
    }
    for r in &scene.rects {
        let corners = [
            point(r.min_x_mm - PAD_MM, r.min_y_mm - PAD_MM),
            point(r.max_x_mm + PAD_MM, r.min_y_mm - PAD_MM),
            point(r.max_x_mm + PAD_MM, r.max_y_mm + PAD_MM),
            point(r.min_x_mm - PAD_MM, r.max_y_mm + PAD_MM),
        ];
        push_polygon(&scene, &corners, &mut vertices);
    }
    let found = a_star(&scene, &vertices)?;
    prefix.extend(found);
    if prefix.len() == 1 {
        prefix.push(prefix[0]);
    }
    Some(prefix)
}

/// Adds the corners of a convex polygon (in order around it) that are free.
fn push_polygon(scene: &Scene, corners: &[Point2Mm], vertices: &mut Vec<Vertex>) {
    let n = corners.len();
    for i in 0..n {
        let p = corners[i];
        if scene.point_free(p) {
            vertices.push(Vertex { p, around: Some((corners[(i + n - 1) % n], corners[(i + 1) % n])) });
        }
    }
}

/// Whether the line through `u` and the corner `v` only touches `v`'s polygon (both polygon
/// neighbours of `v` on one side of it): a shortest path never bends at a corner otherwise.
fn tangent_at(v: &Vertex, u: Point2Mm) -> bool {
    let Some((prev, next)) = v.around else { return true };
    let (dx, dy) = (v.p.x_mm - u.x_mm, v.p.y_mm - u.y_mm);
    let side = |q: Point2Mm| dx * (q.y_mm - v.p.y_mm) - dy * (q.x_mm - v.p.x_mm);
    side(prev) * side(next) >= 0.0
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Open {
    estimate_mm: f64,
    vertex: u32,
}

impl Eq for Open {}

impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        // Least estimate first out of the max-heap; the index breaks ties deterministically.
        other.estimate_mm.total_cmp(&self.estimate_mm).then(other.vertex.cmp(&self.vertex))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// A* from vertex 0 to vertex 1 with the straight-line distance as the (consistent) heuristic.
fn a_star(scene: &Scene, vertices: &[Vertex]) -> Option<Vec<Point2Mm>> {
    let n = vertices.len();
    let goal = vertices[1].p;
    let mut cost_mm = vec![f64::INFINITY; n];
    let mut parent = vec![NONE; n];
    let mut closed = vec![false; n];
    let mut open = BinaryHeap::new();
    cost_mm[0] = 0.0;
    open.push(Open { estimate_mm: distance_mm(vertices[0].p, goal), vertex: 0 });
    while let Some(Open { vertex, .. }) = open.pop() {
        let u = vertex as usize;
        if closed[u] {
            continue;
        }
        closed[u] = true;
        if u == 1 {
            let mut path = Vec::new();
            let mut at = 1u32;
            while at != NONE {
                path.push(vertices[at as usize].p);
                at = parent[at as usize];
            }
            path.reverse();
            return Some(path);
        }
        let up = vertices[u].p;
        for v in 0..n {
            if closed[v] || v == u {
                continue;
            }
            let vv = &vertices[v];
            let through_mm = cost_mm[u] + distance_mm(up, vv.p);
            if through_mm >= cost_mm[v] {
                continue;
            }
            if !(tangent_at(vv, up) && tangent_at(&vertices[u], vv.p) && scene.segment_free(up, vv.p)) {
                continue;
            }
            cost_mm[v] = through_mm;
            parent[v] = u as u32;
            open.push(Open { estimate_mm: through_mm + distance_mm(vv.p, goal), vertex: v as u32 });
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planning::{DefenceAreas, Obstacle, path_length_mm};

    /// Around one standing disc the length matches the exact tangent–arc–tangent length within
    /// the polygon's 0.5 %, and never falls below it.
    #[test]
    fn around_one_disc_matches_the_exact_length() {
        let field = FieldGeometry::division_b();
        let config = ErrtConfig::default();
        let one = [Obstacle { x_mm: 0.0, y_mm: 0.0, vx_mm_per_s: 0.0, vy_mm_per_s: 0.0, radius_mm: 90.0 }];
        let mut req = PlanRequest::new(point(-1000.0, 0.0), point(1000.0, 0.0), &one);
        req.defence_areas = DefenceAreas::Enter;
        let path = optimal_path(&field, &config, &req).unwrap();
        let (d, r) = (1000.0f64, 200.0f64);
        let tangent = libm::sqrt(d * d - r * r);
        let arc = r * (std::f64::consts::PI - 2.0 * libm::acos(r / d));
        let exact = 2.0 * tangent + arc;
        let found = path_length_mm(&path);
        assert!(found >= exact - 1e-6 && found <= exact * 1.005, "found {found} exact {exact}");
        assert!(Scene::new(&field, &config, &req).path_free(&path));
    }

    /// A free line is its own optimum; a goal walled in by robots and the wall has none.
    #[test]
    fn straight_and_unreachable() {
        let field = FieldGeometry::division_b();
        let config = ErrtConfig::default();
        let req = PlanRequest::new(point(-1000.0, 500.0), point(1000.0, -500.0), &[]);
        assert_eq!(optimal_path(&field, &config, &req).unwrap(), vec![req.start, req.goal]);
        let ring: Vec<Obstacle> = (0..24)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 24.0;
                Obstacle {
                    x_mm: 600.0 * libm::cos(a),
                    y_mm: 600.0 * libm::sin(a),
                    vx_mm_per_s: 0.0,
                    vy_mm_per_s: 0.0,
                    radius_mm: 90.0,
                }
            })
            .collect();
        let req = PlanRequest::new(point(-2000.0, 0.0), point(0.0, 0.0), &ring);
        assert_eq!(optimal_path(&field, &config, &req), None);
    }
}
