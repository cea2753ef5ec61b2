//! Shortest paths among convex obstacles: 8-connected A* on an occupancy grid, then
//! line-of-sight shortcutting with exact segment tests. Used by the two-stage baseline and
//! to size the MILP's automatic horizon.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use crate::geometry::{ConvexPolygon, Vec2};
use crate::world::Bounds;

/// A collision-free polyline from start to goal.
#[derive(Debug, Clone, PartialEq)]
pub struct GridPath {
    pub points: Vec<Vec2>,
}

impl GridPath {
    pub fn length(&self) -> f64 {
        self.points.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
    }

    /// Points every `spacing` metres along the path (first = start, last = goal).
    pub fn resample(&self, spacing: f64) -> Vec<Vec2> {
        let mut out = vec![self.points[0]];
        let mut carried = 0.0; // distance walked since the last emitted point
        for w in self.points.windows(2) {
            let seg = (w[1] - w[0]).norm();
            let mut s = spacing - carried;
            while s < seg - 1e-9 {
                out.push(w[0].lerp(w[1], s / seg));
                s += spacing;
            }
            carried = seg - (s - spacing);
        }
        let last = *self.points.last().expect("non-empty path");
        if (*out.last().unwrap() - last).norm() > 1e-9 {
            out.push(last);
        }
        out
    }
}

fn segment_free(obstacles: &[ConvexPolygon], a: Vec2, b: Vec2) -> bool {
    obstacles.iter().all(|o| !o.segment_enters(a, b, 1e-9))
}

#[derive(Copy, Clone, PartialEq)]
struct Open {
    f: f64,
    cell: usize,
}
impl Eq for Open {}
impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        // Min-heap on f; ties broken by cell index for determinism.
        other.f.total_cmp(&self.f).then_with(|| other.cell.cmp(&self.cell))
    }
}
impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// Shortest path from `start` to `goal` avoiding `obstacles` (already grown by whatever
/// margin the caller wants) inside `bounds`, or `None` when none exists at this
/// `resolution`. The start and goal cells are always allowed, so a start that sits inside
/// a margin can still leave it.
pub fn shortest_path(
    obstacles: &[ConvexPolygon],
    bounds: &Bounds,
    start: Vec2,
    goal: Vec2,
    resolution: f64,
) -> Option<GridPath> {
    if segment_free(obstacles, start, goal) {
        return Some(GridPath {
            points: vec![start, goal],
        });
    }
    let lo = bounds.lo();
    let hi = bounds.hi();
    let nx = (((hi.x - lo.x) / resolution).ceil() as usize).max(1);
    let ny = (((hi.y - lo.y) / resolution).ceil() as usize).max(1);
    let center = |c: usize| {
        Vec2::new(
            lo.x + ((c % nx) as f64 + 0.5) * resolution,
            lo.y + ((c / nx) as f64 + 0.5) * resolution,
        )
    };
    let cell_of = |p: Vec2| {
        let i = (((p.x - lo.x) / resolution).floor().max(0.0) as usize).min(nx - 1);
        let j = (((p.y - lo.y) / resolution).floor().max(0.0) as usize).min(ny - 1);
        j * nx + i
    };
    let (s, g) = (cell_of(start), cell_of(goal));
    let blocked: Vec<bool> = (0..nx * ny)
        .map(|c| c != s && c != g && obstacles.iter().any(|o| o.max_outside_distance(center(c)) < 0.0))
        .collect();

    let mut best = vec![f64::INFINITY; nx * ny];
    let mut parent = vec![usize::MAX; nx * ny];
    let mut heap = BinaryHeap::new();
    best[s] = 0.0;
    heap.push(Open {
        f: (center(s) - goal).norm(),
        cell: s,
    });
    while let Some(Open { cell, .. }) = heap.pop() {
        if cell == g {
            break;
        }
        let (ci, cj) = ((cell % nx) as i64, (cell / nx) as i64);
        for (di, dj) in [(-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)] {
            let (ni, nj) = (ci + di, cj + dj);
            if ni < 0 || nj < 0 || ni >= nx as i64 || nj >= ny as i64 {
                continue;
            }
            let next = nj as usize * nx + ni as usize;
            if blocked[next] {
                continue;
            }
            if di != 0 && dj != 0 {
                let side_a = cj as usize * nx + ni as usize;
                let side_b = nj as usize * nx + ci as usize;
                if blocked[side_a] || blocked[side_b] {
                    continue;
                }
            }
            let step = if di != 0 && dj != 0 {
                std::f64::consts::SQRT_2
            } else {
                1.0
            } * resolution;
            let cost = best[cell] + step;
            if cost < best[next] {
                best[next] = cost;
                parent[next] = cell;
                heap.push(Open {
                    f: cost + (center(next) - goal).norm(),
                    cell: next,
                });
            }
        }
    }
    if !best[g].is_finite() {
        return None;
    }
    let mut cells = vec![g];
    while *cells.last().unwrap() != s {
        cells.push(parent[*cells.last().unwrap()]);
    }
    cells.reverse();
    let mut raw: Vec<Vec2> = vec![start];
    if cells.len() > 2 {
        raw.extend(cells[1..cells.len() - 1].iter().map(|&c| center(c)));
    }
    raw.push(goal);
    Some(GridPath {
        points: shortcut(obstacles, &raw),
    })
}

/// Greedy line-of-sight shortcutting: from each kept point jump to the farthest later
/// point that is visible.
fn shortcut(obstacles: &[ConvexPolygon], raw: &[Vec2]) -> Vec<Vec2> {
    let mut out = vec![raw[0]];
    let mut i = 0;
    while i + 1 < raw.len() {
        let mut j = raw.len() - 1;
        while j > i + 1 && !segment_free(obstacles, raw[i], raw[j]) {
            j -= 1;
        }
        out.push(raw[j]);
        i = j;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bounds() -> Bounds {
        Bounds {
            min: [-1.0, -1.0],
            max: [11.0, 11.0],
        }
    }

    #[test]
    fn open_world_is_a_straight_line() {
        let p = shortest_path(&[], &bounds(), Vec2::new(0.0, 0.0), Vec2::new(10.0, 10.0), 0.1).unwrap();
        assert!((p.length() - 200f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn path_around_a_block_is_near_the_true_shortest() {
        let block = ConvexPolygon::new(&[
            Vec2::new(3.5, 3.5),
            Vec2::new(6.5, 3.5),
            Vec2::new(6.5, 6.5),
            Vec2::new(3.5, 6.5),
        ])
        .unwrap();
        let p = shortest_path(
            &[block.clone()],
            &bounds(),
            Vec2::new(0.0, 0.0),
            Vec2::new(10.0, 10.0),
            0.1,
        )
        .unwrap();
        // True shortest: via the corner (3.5, 6.5): |(3.5, 6.5)| + |(6.5, 3.5)|.
        let exact = 2.0 * (3.5f64.hypot(6.5));
        assert!(
            p.length() >= exact - 1e-9 && p.length() < exact + 0.15,
            "{} vs {exact}",
            p.length()
        );
        for w in p.points.windows(2) {
            assert!(!block.segment_enters(w[0], w[1], 1e-9));
        }
    }

    #[test]
    fn walled_off_goal_has_no_path() {
        let wall = ConvexPolygon::new(&[
            Vec2::new(-1.0, 4.0),
            Vec2::new(11.0, 4.0),
            Vec2::new(11.0, 5.0),
            Vec2::new(-1.0, 5.0),
        ])
        .unwrap();
        assert!(shortest_path(&[wall], &bounds(), Vec2::new(0.0, 0.0), Vec2::new(10.0, 10.0), 0.1).is_none());
    }

    #[test]
    fn resample_spacing() {
        let p = GridPath {
            points: vec![Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.2)],
        };
        let r = p.resample(0.5);
        assert_eq!(r.len(), 6); // 0, .5, 1, (1,.5), (1,1), (1,1.2)
        for w in r.windows(2) {
            assert!((w[1] - w[0]).norm() <= 0.5 + 1e-12);
        }
    }
}
