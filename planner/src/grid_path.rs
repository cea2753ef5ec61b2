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

/// A regular grid over the map bounds; cells are indexed row-major.
#[derive(Debug, Clone, Copy)]
pub struct Grid {
    lo: Vec2,
    resolution: f64,
    nx: usize,
    ny: usize,
}

impl Grid {
    pub fn new(bounds: &Bounds, resolution: f64) -> Self {
        let (lo, hi) = (bounds.lo(), bounds.hi());
        let nx = (((hi.x - lo.x) / resolution).ceil() as usize).max(1);
        let ny = (((hi.y - lo.y) / resolution).ceil() as usize).max(1);
        Self { lo, resolution, nx, ny }
    }
    /// Cells per row.
    pub fn columns(&self) -> usize {
        self.nx
    }
    pub fn cells(&self) -> usize {
        self.nx * self.ny
    }
    pub fn center(&self, c: usize) -> Vec2 {
        let r = self.resolution;
        Vec2::new(
            self.lo.x + ((c % self.nx) as f64 + 0.5) * r,
            self.lo.y + ((c / self.nx) as f64 + 0.5) * r,
        )
    }
    /// The cell containing `p` (clamped to the grid).
    pub fn cell_of(&self, p: Vec2) -> usize {
        let r = self.resolution;
        let i = (((p.x - self.lo.x) / r).floor().max(0.0) as usize).min(self.nx - 1);
        let j = (((p.y - self.lo.y) / r).floor().max(0.0) as usize).min(self.ny - 1);
        j * self.nx + i
    }

    /// The 8 neighbours of `cell` inside the grid: (neighbour, step length, and for a
    /// diagonal step the two side cells it passes between).
    pub(crate) fn neighbours(&self, cell: usize) -> impl Iterator<Item = (usize, f64, Option<(usize, usize)>)> + '_ {
        let (ci, cj) = ((cell % self.nx) as i64, (cell / self.nx) as i64);
        [(-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)]
            .into_iter()
            .filter_map(move |(di, dj)| {
                let (ni, nj) = (ci + di, cj + dj);
                if ni < 0 || nj < 0 || ni >= self.nx as i64 || nj >= self.ny as i64 {
                    return None;
                }
                let next = nj as usize * self.nx + ni as usize;
                if di != 0 && dj != 0 {
                    let sides = (cj as usize * self.nx + ni as usize, nj as usize * self.nx + ci as usize);
                    Some((next, std::f64::consts::SQRT_2 * self.resolution, Some(sides)))
                } else {
                    Some((next, self.resolution, None))
                }
            })
    }

    /// 8-connected A* from the cell of `start` to the cell of `goal`. `enter(cell, cost)`
    /// says whether a cell may be entered with path length `cost` (the start cell is
    /// always allowed); a diagonal move also needs both side cells enterable. Returns the
    /// polyline start, cell centres…, goal.
    pub fn astar(&self, start: Vec2, goal: Vec2, enter: impl Fn(usize, f64) -> bool) -> Option<Vec<Vec2>> {
        let (s, g) = (self.cell_of(start), self.cell_of(goal));
        let n = self.cells();
        let mut best = vec![f64::INFINITY; n];
        let mut parent = vec![usize::MAX; n];
        let mut closed = vec![false; n];
        let mut heap = BinaryHeap::new();
        best[s] = (self.center(s) - start).norm();
        heap.push(Open {
            f: best[s] + (self.center(s) - goal).norm(),
            cell: s,
        });
        while let Some(Open { cell, .. }) = heap.pop() {
            if std::mem::replace(&mut closed[cell], true) {
                continue;
            }
            if cell == g {
                break;
            }
            for (next, step, sides) in self.neighbours(cell) {
                let cost = best[cell] + step;
                if cost >= best[next] || !(next == g || enter(next, cost)) {
                    continue;
                }
                if let Some((side_a, side_b)) = sides {
                    if !(enter(side_a, cost) && enter(side_b, cost)) {
                        continue;
                    }
                }
                best[next] = cost;
                parent[next] = cell;
                heap.push(Open {
                    f: cost + (self.center(next) - goal).norm(),
                    cell: next,
                });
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
        let mut raw = vec![start];
        if cells.len() > 2 {
            raw.extend(cells[1..cells.len() - 1].iter().map(|&c| self.center(c)));
        }
        raw.push(goal);
        Some(raw)
    }
}

impl Grid {
    /// Path length from every cell to the cell of `goal` over 8-connected enterable cells
    /// (Dijkstra; ∞ where unreachable). `enter(cell)` says whether a cell may be crossed;
    /// the goal cell always may. Diagonal steps need both side cells enterable.
    pub fn distance_field(&self, goal: Vec2, enter: impl Fn(usize) -> bool) -> Vec<f64> {
        let g = self.cell_of(goal);
        let n = self.cells();
        let mut dist = vec![f64::INFINITY; n];
        let mut heap = BinaryHeap::new();
        dist[g] = (self.center(g) - goal).norm();
        heap.push(Open { f: dist[g], cell: g });
        while let Some(Open { f, cell }) = heap.pop() {
            if f > dist[cell] {
                continue;
            }
            for (next, step, sides) in self.neighbours(cell) {
                if !enter(next) || sides.is_some_and(|(a, b)| !(enter(a) && enter(b))) {
                    continue;
                }
                let d = f + step;
                if d < dist[next] {
                    dist[next] = d;
                    heap.push(Open { f: d, cell: next });
                }
            }
        }
        dist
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
    let grid = Grid::new(bounds, resolution);
    let free: Vec<bool> = (0..grid.cells())
        .map(|c| obstacles.iter().all(|o| o.max_outside_distance(grid.center(c)) >= 0.0))
        .collect();
    let start_cell = grid.cell_of(start);
    let raw = grid.astar(start, goal, |c, _| free[c] || c == start_cell)?;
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
            std::slice::from_ref(&block),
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
