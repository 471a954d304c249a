//! The search tree shared by ERRT and plain RRT: nodes in one vector that is also a 2-d tree
//! for nearest-neighbour queries (insertion order is random, so it stays shallow), and the
//! extend loop.

use super::scene::Scene;
use super::{distance_mm, distance_sq, point};
use crate::{Point2Mm, SeededRng};

const NONE: u32 = u32::MAX;

#[derive(Debug, Clone, Copy)]
struct Node {
    p: Point2Mm,
    parent: u32,
    /// 2-d tree children: below and above the split of this node's depth (x at even depths).
    kd_low: u32,
    kd_high: u32,
    depth: u32,
}

/// A tree of free points rooted at the start; kept between plans for its buffer.
#[derive(Debug, Clone, Default)]
pub(crate) struct Tree {
    nodes: Vec<Node>,
    /// The nearest-neighbour search's pending subtrees, kept for its buffer.
    pending: Vec<(u32, f64)>,
}

impl Tree {
    fn clear(&mut self) {
        self.nodes.clear();
    }

    fn push(&mut self, p: Point2Mm, parent: u32) -> u32 {
        let index = self.nodes.len() as u32;
        let mut depth = 0;
        if !self.nodes.is_empty() {
            let mut at = 0usize;
            loop {
                let n = &self.nodes[at];
                let high = if n.depth.is_multiple_of(2) { p.x_mm >= n.p.x_mm } else { p.y_mm >= n.p.y_mm };
                let child = if high { n.kd_high } else { n.kd_low };
                if child == NONE {
                    let n = &mut self.nodes[at];
                    if high {
                        n.kd_high = index;
                    } else {
                        n.kd_low = index;
                    }
                    depth = n.depth + 1;
                    break;
                }
                at = child as usize;
            }
        }
        self.nodes.push(Node { p, parent, kd_low: NONE, kd_high: NONE, depth });
        index
    }

    /// The node nearest `q` (the tree is never empty when asked); of equally near nodes the
    /// first in the visiting order below.
    ///
    /// Depth first, the side of each split that holds `q` before the other, which is entered
    /// only if the split line is nearer than the best node once the near side is done. The
    /// pending far sides wait on a stack instead of the call stack: each carries its split
    /// distance, tested when it comes off, after everything below the near side.
    fn nearest(&mut self, q: Point2Mm) -> u32 {
        let mut best = (0u32, f64::INFINITY);
        let pending = &mut self.pending;
        pending.clear();
        pending.push((0, f64::NEG_INFINITY));
        while let Some((start, bound)) = pending.pop() {
            // Not `>=`: a NaN bound (a NaN query) must skip the subtree, as it did.
            let mut at = if bound < best.1 { start } else { NONE };
            while at != NONE {
                let n = &self.nodes[at as usize];
                let d = distance_sq(n.p, q);
                if d < best.1 {
                    best = (at, d);
                }
                let diff = if n.depth.is_multiple_of(2) { q.x_mm - n.p.x_mm } else { q.y_mm - n.p.y_mm };
                let (near, far) = if diff >= 0.0 { (n.kd_high, n.kd_low) } else { (n.kd_low, n.kd_high) };
                // A far side already beyond the best would be skipped when it comes off: the best only
                // gets nearer.
                if far != NONE && diff * diff < best.1 {
                    pending.push((far, diff * diff));
                }
                at = near;
            }
        }
        best.0
    }

    /// The points from the root to `index`, appended to `out` in that order.
    fn path_to(&self, index: u32, out: &mut Vec<Point2Mm>) {
        let from = out.len();
        let mut at = index;
        while at != NONE {
            let n = &self.nodes[at as usize];
            out.push(n.p);
            at = n.parent;
        }
        out[from..].reverse();
    }
}

/// How a search draws its targets and grows.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SearchParams {
    pub(crate) goal_probability: f64,
    pub(crate) waypoint_probability: f64,
    pub(crate) step_mm: f64,
    pub(crate) max_iterations: u32,
    /// Towards the goal, keep extending while free (one draw may then cross open ground).
    pub(crate) greedy_goal: bool,
}

/// Grows a tree from `start` (free) towards `goal` (free) and writes the path found, or the path
/// to the node nearest the goal, into `out`. Returns whether the goal was reached and the
/// extensions tried.
#[allow(clippy::too_many_arguments)]
pub(crate) fn search(
    scene: &Scene,
    tree: &mut Tree,
    rng: &mut SeededRng,
    start: Point2Mm,
    goal: Point2Mm,
    params: &SearchParams,
    waypoints: &[Point2Mm],
    out: &mut Vec<Point2Mm>,
) -> (bool, u32) {
    tree.clear();
    tree.push(start, NONE);
    let step_mm = params.step_mm.max(1.0);
    let mut closest = (0u32, distance_sq(start, goal));
    let b = scene.bounds;
    let mut iterations = 0;
    let mut reached = None;
    'outer: while iterations < params.max_iterations {
        iterations += 1;
        let r = rng.unit();
        let towards_goal = r < params.goal_probability;
        let target = if towards_goal {
            goal
        } else if r < params.goal_probability + params.waypoint_probability && !waypoints.is_empty() {
            waypoints[(rng.next_u64() % waypoints.len() as u64) as usize]
        } else {
            point(rng.uniform(b.min_x_mm, b.max_x_mm), rng.uniform(b.min_y_mm, b.max_y_mm))
        };
        let mut from = tree.nearest(target);
        loop {
            let p = tree.nodes[from as usize].p;
            let d = distance_mm(p, target);
            if d < 1e-6 {
                break;
            }
            let next = if d <= step_mm {
                target
            } else {
                let k = step_mm / d;
                point(p.x_mm + (target.x_mm - p.x_mm) * k, p.y_mm + (target.y_mm - p.y_mm) * k)
            };
            if !scene.segment_free(p, next) {
                break;
            }
            from = tree.push(next, from);
            let to_goal = distance_sq(next, goal);
            if to_goal < closest.1 {
                closest = (from, to_goal);
            }
            if to_goal < 1e-12 {
                reached = Some(from);
                break 'outer;
            }
            // Within a step of the goal and in sight of it: done, whatever the sample was.
            if to_goal <= step_mm * step_mm && scene.segment_free(next, goal) {
                reached = Some(tree.push(goal, from));
                break 'outer;
            }
            if !(towards_goal && params.greedy_goal) || next == target {
                break;
            }
        }
    }
    out.clear();
    match reached {
        Some(index) => {
            tree.path_to(index, out);
            (true, iterations)
        }
        None => {
            tree.path_to(closest.0, out);
            (false, iterations)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The recursive search the stack-based one replaced, as the reference for its visiting order.
    fn nearest_recursive(tree: &Tree, at: u32, q: Point2Mm, best: &mut (u32, f64)) {
        let n = &tree.nodes[at as usize];
        let d = distance_sq(n.p, q);
        if d < best.1 {
            *best = (at, d);
        }
        let diff = if n.depth.is_multiple_of(2) { q.x_mm - n.p.x_mm } else { q.y_mm - n.p.y_mm };
        let (near, far) = if diff >= 0.0 { (n.kd_high, n.kd_low) } else { (n.kd_low, n.kd_high) };
        if near != NONE {
            nearest_recursive(tree, near, q, best);
        }
        if far != NONE && diff * diff < best.1 {
            nearest_recursive(tree, far, q, best);
        }
    }

    /// On a grid, where many nodes are equally near, the search picks the very node the
    /// recursive search picked: plans depend on which.
    #[test]
    fn nearest_breaks_ties_as_the_recursive_search() {
        let mut rng = SeededRng::new(6, 0);
        let mut tree = Tree::default();
        let grid = |rng: &mut SeededRng| (rng.uniform(-10.0, 10.0) as i32 as f64) * 100.0;
        for i in 0..400u32 {
            tree.push(point(grid(&mut rng), grid(&mut rng)), i.saturating_sub(1));
        }
        for _ in 0..2000 {
            let q = point(grid(&mut rng) + 50.0, grid(&mut rng) + 50.0);
            let mut best = (0u32, f64::INFINITY);
            nearest_recursive(&tree, 0, q, &mut best);
            assert_eq!(tree.nearest(q), best.0);
        }
    }

    /// The 2-d tree finds the same nearest node as a scan over all nodes.
    #[test]
    fn nearest_matches_a_scan() {
        let mut rng = SeededRng::new(5, 0);
        let mut tree = Tree::default();
        for i in 0..500u32 {
            tree.push(point(rng.uniform(-5000.0, 5000.0), rng.uniform(-3000.0, 3000.0)), i.saturating_sub(1));
        }
        for _ in 0..500 {
            let q = point(rng.uniform(-6000.0, 6000.0), rng.uniform(-4000.0, 4000.0));
            let by_scan = tree.nodes.iter().map(|n| distance_sq(n.p, q)).fold(f64::INFINITY, f64::min);
            let nearest = tree.nearest(q) as usize;
            assert_eq!(distance_sq(tree.nodes[nearest].p, q), by_scan);
        }
    }
}
