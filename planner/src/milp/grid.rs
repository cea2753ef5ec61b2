//! The grid machinery of the relaxations: cells, exact Euclidean distance transforms,
//! the per-call setting (clearances, goal cells, κ) and one blind leg followed step by step.

use crate::geometry::{ConvexPolygon, Vec2};
use crate::plan::Belief;
use crate::risk::RiskAllocation;
use crate::world::World;

/// Finest cell size used, m.
const FINEST_RESOLUTION: f64 = 0.03;

/// Regular grid over a box, row-major.
pub(super) struct CellGrid {
    pub(super) lo: Vec2,
    pub(super) h: f64,
    pub(super) nx: usize,
    pub(super) ny: usize,
}

impl CellGrid {
    pub(super) fn centre(&self, c: usize) -> Vec2 {
        Vec2::new(
            self.lo.x + ((c % self.nx) as f64 + 0.5) * self.h,
            self.lo.y + ((c / self.nx) as f64 + 0.5) * self.h,
        )
    }
    pub(super) fn cell_of(&self, p: Vec2) -> usize {
        let i = (((p.x - self.lo.x) / self.h).floor().max(0.0) as usize).min(self.nx - 1);
        let j = (((p.y - self.lo.y) / self.h).floor().max(0.0) as usize).min(self.ny - 1);
        j * self.nx + i
    }
    pub(super) fn cells(&self) -> usize {
        self.nx * self.ny
    }
    /// Column and row ranges (i0, j0, i1, j1) of the cells whose centres may lie in the
    /// box `lo..hi` (rounded outwards), or `None` if it misses the grid.
    pub(super) fn index_box(&self, lo: Vec2, hi: Vec2) -> Option<(usize, usize, usize, usize)> {
        let to_index = |v: f64, origin: f64| (v - origin) / self.h - 0.5;
        let (fi0, fj0) = (to_index(lo.x, self.lo.x).floor(), to_index(lo.y, self.lo.y).floor());
        let (fi1, fj1) = (to_index(hi.x, self.lo.x).ceil(), to_index(hi.y, self.lo.y).ceil());
        if fi1 < 0.0 || fj1 < 0.0 || fi0 > (self.nx - 1) as f64 || fj0 > (self.ny - 1) as f64 {
            return None;
        }
        let clamp = |v: f64, count: usize| (v.max(0.0) as usize).min(count - 1);
        Some((
            clamp(fi0, self.nx),
            clamp(fj0, self.ny),
            clamp(fi1, self.nx),
            clamp(fj1, self.ny),
        ))
    }
}

/// Squared Euclidean distance transform (Felzenszwalb–Huttenlocher) of `set` on the grid,
/// in cell units²: for every cell the squared distance between its centre and the nearest
/// centre of a cell in `set` (∞ when `set` is empty).
pub(super) fn squared_distance_transform(grid: &CellGrid, set: &[bool]) -> Vec<f64> {
    let (nx, ny) = (grid.nx, grid.ny);
    let mut columns = vec![f64::INFINITY; nx * ny];
    let mut f = vec![0.0; nx.max(ny)];
    let mut d = vec![0.0; nx.max(ny)];
    let mut v = vec![0usize; nx.max(ny)];
    let mut z = vec![0.0; nx.max(ny) + 1];
    // Along y for every column, then along x for every row.
    for i in 0..nx {
        for j in 0..ny {
            f[j] = if set[j * nx + i] { 0.0 } else { f64::INFINITY };
        }
        lower_envelope(&f[..ny], &mut d[..ny], &mut v, &mut z);
        for j in 0..ny {
            columns[j * nx + i] = d[j];
        }
    }
    let mut out = vec![f64::INFINITY; nx * ny];
    for j in 0..ny {
        f[..nx].copy_from_slice(&columns[j * nx..(j + 1) * nx]);
        lower_envelope(&f[..nx], &mut d[..nx], &mut v, &mut z);
        out[j * nx..(j + 1) * nx].copy_from_slice(&d[..nx]);
    }
    out
}

/// One-dimensional squared distance transform: d[q] = min_p (q − p)² + f[p].
fn lower_envelope(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    let Some(first) = (0..n).find(|&q| f[q].is_finite()) else {
        d.iter_mut().for_each(|x| *x = f64::INFINITY);
        return;
    };
    let mut k = 0;
    v[0] = first;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in first + 1..n {
        if !f[q].is_finite() {
            continue;
        }
        loop {
            let p = v[k];
            let s = ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64));
            // z[0] = −∞, so k never drops below 0.
            if s <= z[k] {
                k -= 1;
                continue;
            }
            k += 1;
            v[k] = q;
            z[k] = s;
            z[k + 1] = f64::INFINITY;
            break;
        }
    }
    let mut k = 0;
    for (q, dq) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        let dx = q as f64 - p as f64;
        *dq = dx * dx + f[p];
    }
}

/// The grid, the clearance of every cell centre and the cells that may hold a mean in the
/// goal set, for planning from `belief`.
pub(super) struct Setting {
    pub(super) grid: CellGrid,
    pub(super) rho: f64,
    pub(super) clearance: Vec<f64>,
    pub(super) goal: Vec<bool>,
    pub(super) kappa: f64,
    /// The obstacles, grown by the robot's radius.
    pub(super) polygons: Vec<ConvexPolygon>,
}

impl Setting {
    pub(super) fn new(world: &World, belief: &Belief, risk_horizon: usize, cells_per_side: usize) -> Self {
        let cfg = &world.planner;
        let polygons: Vec<ConvexPolygon> = world.inflated_polygons();
        let kappa = RiskAllocation::new(cfg, polygons.len(), risk_horizon).kappa;
        let (lo, hi) = world.bounds.grown_to(belief.position);
        let extent = (hi.x - lo.x).max(hi.y - lo.y);
        let h = (extent / cells_per_side.max(1) as f64).max(FINEST_RESOLUTION);
        let grid = CellGrid {
            lo,
            h,
            nx: (((hi.x - lo.x) / h).ceil() as usize).max(1),
            ny: (((hi.y - lo.y) / h).ceil() as usize).max(1),
        };
        let clearance = (0..grid.cells())
            .map(|c| crate::geometry::clearance(&polygons, grid.centre(c)))
            .collect();
        // Cells that may hold a mean inside the goal set (L1 ball of radius ε_g).
        let goal = (0..grid.cells())
            .map(|c| (grid.centre(c) - world.goal).l1() <= cfg.goal_tolerance + h)
            .collect();
        Self {
            rho: h * std::f64::consts::FRAC_1_SQRT_2,
            grid,
            clearance,
            goal,
            kappa,
            polygons,
        }
    }
}

/// The cells kept after each move of one leg, and their union.
pub(super) struct Leg {
    pub(super) fronts: Vec<Vec<bool>>,
    pub(super) reached: Vec<bool>,
}

/// Follows one blind leg from `sources` for at most `max_steps` moves of at most `step`
/// each. After k moves a cell is kept if
///
/// - its clearance is at least `required(k)` (a margin already lowered by ρ);
/// - it is within (k − j)·`step` + 2ρ of a cell kept after j moves, for every j in J(k)
///   (the previous move, 2ⁱ moves back, and the leg's start);
/// - segment rows: for every obstacle, some edge is cleared by `required(k)` at it and by
///   `required(k − 1)` at a cell kept after k − 1 moves within `step` + 2ρ (the MILP asks
///   one edge per obstacle to hold at both ends of every move, so a move cannot cut an
///   obstacle's corner: every nᵢ·p − bᵢ is 1-Lipschitz, so the plan's means pass);
/// - and `keep(k)` (a mask of cells known to be off every plan of interest, or `None`)
///   keeps it.
pub(super) fn follow_leg<'a>(
    set: &Setting,
    sources: &[bool],
    required: impl Fn(usize) -> f64,
    step: f64,
    max_steps: usize,
    keep: &dyn Fn(usize) -> Option<&'a [bool]>,
) -> Leg {
    let (grid, rho, clearance) = (&set.grid, set.rho, &set.clearance);
    let n = grid.cells();
    let kept = |k: usize, c: usize| keep(k).is_none_or(|m| m[c]);
    let start: Vec<bool> = (0..n)
        .map(|c| sources[c] && clearance[c] >= required(0) && kept(0, c))
        .collect();
    let mut reached = start.clone();
    let mut distances: Vec<Vec<f64>> = vec![squared_distance_transform(grid, &start)];
    let mut fronts = vec![start];
    let h2 = grid.h * grid.h;
    for k in 1..=max_steps {
        // Earlier steps to check against: the previous one, 2ⁱ back, and the leg's start.
        let mut checks: Vec<usize> = (0..)
            .map(|i| 1usize << i)
            .take_while(|&b| b <= k)
            .map(|b| k - b)
            .collect();
        if !checks.contains(&0) {
            checks.push(0);
        }
        let need = required(k);
        let mut front: Vec<bool> = (0..n)
            .map(|c| {
                clearance[c] >= need
                    && kept(k, c)
                    && checks.iter().all(|&j| {
                        let r = (k - j) as f64 * step + 2.0 * rho;
                        distances[j][c] * h2 <= r * r + 1e-12
                    })
            })
            .collect();
        segment_rows(
            set,
            &fronts[k - 1],
            &distances[k - 1],
            &mut front,
            required(k - 1),
            need,
            step,
        );
        if !front.iter().any(|&b| b) {
            break;
        }
        for (r, &f) in reached.iter_mut().zip(&front) {
            *r |= f;
        }
        distances.push(squared_distance_transform(grid, &front));
        fronts.push(front);
    }
    Leg { fronts, reached }
}

/// Drops from `front` (the cells after a move) those that share no edge with any cell of
/// `previous` within `step` + 2ρ, for some obstacle: the segment rows of the move.
/// `need_before` and `need_after` are the (ρ-lowered) margins at the two ends.
///
/// A cell at distance d from the nearest cell of `previous` (`previous_distance`, squared
/// cell units) that clears some edge by `need_after` and by `need_before` + d passes with
/// that nearest cell as witness (it clears the same edge by `need_before`); so does any
/// cell outside the obstacle grown by `need_before` + `step` + 2ρ. The others are checked
/// exactly: with a distance transform, per edge, of the previous cells that clear it, on a
/// window around them.
fn segment_rows(
    set: &Setting,
    previous: &[bool],
    previous_distance: &[f64],
    front: &mut [bool],
    need_before: f64,
    need_after: f64,
    step: f64,
) {
    let grid = &set.grid;
    let reach = step + 2.0 * set.rho;
    let pad = (reach / grid.h).ceil() as usize + 1;
    for poly in &set.polygons {
        let sure = (need_before + reach).max(need_after);
        let (lo, hi) = poly.offset(sure).aabb();
        let Some((i0, j0, i1, j1)) = grid.index_box(lo, hi) else {
            continue;
        };
        let doubtful: Vec<usize> = (j0..=j1)
            .flat_map(|j| (i0..=i1).map(move |i| j * grid.nx + i))
            .filter(|&c| {
                front[c] && {
                    let witness = need_before + previous_distance[c].sqrt() * grid.h;
                    poly.max_outside_distance(grid.centre(c)) < witness.max(need_after)
                }
            })
            .collect();
        if doubtful.is_empty() {
            continue;
        }
        // Window: the doubtful cells' box grown by the reach of one move.
        let (mut wi0, mut wj0, mut wi1, mut wj1) = (usize::MAX, usize::MAX, 0, 0);
        for &c in &doubtful {
            let (i, j) = (c % grid.nx, c / grid.nx);
            (wi0, wj0, wi1, wj1) = (wi0.min(i), wj0.min(j), wi1.max(i), wj1.max(j));
        }
        let (wi0, wj0) = (wi0.saturating_sub(pad), wj0.saturating_sub(pad));
        let (wi1, wj1) = ((wi1 + pad).min(grid.nx - 1), (wj1 + pad).min(grid.ny - 1));
        let window = CellGrid {
            lo: Vec2::new(grid.lo.x + wi0 as f64 * grid.h, grid.lo.y + wj0 as f64 * grid.h),
            h: grid.h,
            nx: wi1 - wi0 + 1,
            ny: wj1 - wj0 + 1,
        };
        let local = |c: usize| (c / grid.nx - wj0) * window.nx + (c % grid.nx - wi0);
        let mut passes = vec![false; doubtful.len()];
        for edge in poly.edges() {
            let clears = |c: usize, need: f64| edge.outside_distance(grid.centre(c)) >= need;
            let todo: Vec<usize> = (0..doubtful.len())
                .filter(|&d| !passes[d] && clears(doubtful[d], need_after))
                .collect();
            if todo.is_empty() {
                continue;
            }
            let sources: Vec<bool> = (0..window.cells())
                .map(|w| {
                    let c = (wj0 + w / window.nx) * grid.nx + wi0 + w % window.nx;
                    previous[c] && clears(c, need_before)
                })
                .collect();
            let d2 = squared_distance_transform(&window, &sources);
            for d in todo {
                passes[d] = d2[local(doubtful[d])] * grid.h * grid.h <= reach * reach + 1e-12;
            }
        }
        for (d, &c) in doubtful.iter().enumerate() {
            front[c] &= passes[d];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(nx: usize, ny: usize) -> CellGrid {
        CellGrid {
            lo: Vec2::new(0.0, 0.0),
            h: 1.0,
            nx,
            ny,
        }
    }

    /// One move from just right of a block's grown corner to just above it: both ends
    /// clear the block, but no single edge holds at both (the move cuts the corner), so
    /// the segment rows drop it; a move into the corner's wedge keeps an edge and stays.
    #[test]
    fn a_move_cannot_cut_a_corner() {
        let text = "name = \"corner\"\nstart = [-1.5, -1.5]\ngoal = [2.5, 2.5]\n\
                    bounds = { min = [-2.0, -2.0], max = [3.0, 3.0] }\n\
                    [[obstacles]]\nvertices = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]\n";
        let world = World::from_toml_str(text, "test").unwrap();
        let belief = Belief::scanned_at(world.start);
        let set = Setting::new(&world, &belief, 10, 250);
        let (_, corner) = set.polygons[0].aabb();
        let margin = 0.2;
        let need = margin - set.rho;
        let step = world.planner.step_length();
        let cell = |dx: f64, dy: f64| set.grid.cell_of(corner + Vec2::new(dx, dy));
        // Right of the grown corner (clears the right edge only) to above it (top only).
        let from = cell(margin + 0.04, -0.04);
        let (cut, wedge) = (cell(-0.04, margin + 0.04), cell(margin + 0.05, margin + 0.05));
        let mut sources = vec![false; set.grid.cells()];
        sources[from] = true;
        let leg = follow_leg(&set, &sources, |_| need, step, 1, &|_| None);
        let dist = |c: usize| (set.grid.centre(c) - set.grid.centre(from)).norm();
        assert!(
            dist(cut) < step && set.clearance[cut] >= need,
            "the cut move is short and clear"
        );
        assert!(!leg.fronts[1][cut], "the move across the corner is kept");
        assert!(
            dist(wedge) < step && leg.fronts[1][wedge],
            "the move into the wedge is dropped"
        );
    }

    #[test]
    fn distance_transform_matches_brute_force() {
        let g = grid(13, 9);
        let mut set = vec![false; g.cells()];
        for c in [3, 40, 41, 77, 100] {
            set[c] = true;
        }
        let d = squared_distance_transform(&g, &set);
        for (c, &dc) in d.iter().enumerate() {
            let brute = (0..g.cells())
                .filter(|&s| set[s])
                .map(|s| {
                    let (a, b) = (g.centre(c), g.centre(s));
                    (a - b).dot(a - b)
                })
                .fold(f64::INFINITY, f64::min);
            assert!((dc - brute).abs() < 1e-9, "cell {c}: {dc} vs {brute}");
        }
        assert!(squared_distance_transform(&g, &vec![false; g.cells()])
            .iter()
            .all(|x| x.is_infinite()));
    }
}
