//! The reachable-set search over the edge formulation (see the module docs).

use std::collections::BTreeMap;

use crate::plan::{Belief, Plan, Step};
use crate::world::World;

use super::region::{Region, REGION_TOL};
use crate::geometry::Vec2;

/// Moves since the last scan, per scan count: a set of the search holds the means reached
/// after `m` moves with `scans` scans, the last one `since` moves ago (with no scan yet,
/// `since` = m and the clock started at the belief's τ₀).
type SetKey = (usize, usize);

/// Where a piece came from, to read the plan back.
#[derive(Debug, Clone)]
enum Origin {
    Start,
    /// One move from piece `parent` of set (scans, since − 1) of the previous layer, every
    /// obstacle it had to decide kept clear by the edge given, (obstacle, edge).
    Move {
        parent: usize,
        edges: Vec<(usize, usize)>,
    },
    /// A scan at the points of piece `parent` of set (scans − 1, `since`) of this layer.
    Scan {
        since: usize,
        parent: usize,
    },
}

#[derive(Debug, Clone)]
struct Piece {
    region: Region,
    origin: Origin,
    /// Set when pieces of one set whose union is convex were merged into this one: each
    /// part's region and origin (the plan is read back through the part that holds its
    /// point). Empty for a piece with one origin.
    parts: Vec<(Region, Origin)>,
    /// False once another piece is known to dominate it. Dominated pieces stay in place
    /// (their children refer to them by index) but are neither expanded nor a goal.
    alive: bool,
    /// The region's bounding box and area, for the containment tests.
    lo: Vec2,
    hi: Vec2,
    area: f64,
}

impl Piece {
    fn new(region: Region, origin: Origin) -> Piece {
        let (lo, hi) = region.bounds();
        let area = region.area();
        Piece {
            region,
            origin,
            parts: Vec::new(),
            alive: true,
            lo,
            hi,
            area,
        }
    }

    /// Absorbs `other` into this piece as `union` (their convex union).
    fn absorb(&mut self, other: Piece, union: Region) {
        if self.parts.is_empty() {
            self.parts.push((self.region.clone(), self.origin.clone()));
        }
        if other.parts.is_empty() {
            self.parts.push((other.region, other.origin));
        } else {
            self.parts.extend(other.parts);
        }
        let (lo, hi) = union.bounds();
        self.area = union.area();
        self.lo = lo;
        self.hi = hi;
        self.region = union;
    }

    /// The origin to read the plan back through at point `q` of the piece.
    fn origin_at(&self, q: Vec2) -> &Origin {
        if self.parts.is_empty() {
            return &self.origin;
        }
        let best = self
            .parts
            .iter()
            .max_by(|a, b| a.0.depth(q).total_cmp(&b.0.depth(q)))
            .expect("parts");
        &best.1
    }

    /// Whether this piece holds `other`.
    fn holds(&self, other: &Piece) -> bool {
        self.area >= other.area - 1e-12
            && boxed(self.lo, self.hi, other.lo, other.hi)
            && self.region.contains(&other.region)
    }
}

/// The pieces of every set of one layer (a move count).
type Layer = BTreeMap<SetKey, Vec<Piece>>;

/// What the search did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ReachStats {
    /// Pieces made (the work measure that `piece_limit` bounds).
    pub pieces: usize,
    /// Most pieces kept in one layer.
    pub widest_layer: usize,
    /// Layers (move counts) searched.
    pub layers: usize,
    /// Wall time of the search, s (filled in by the caller).
    pub wall_time: f64,
}

/// How a search ended.
#[derive(Debug, Clone)]
pub enum ReachOutcome {
    /// Finished: `plan` is a plan strictly cheaper than the incumbent with the fewest
    /// moves-and-scans cost of the formulation; `None` means that no plan within the
    /// horizon beats the incumbent (without one: that there is no plan at all).
    Finished { plan: Option<Plan>, stats: ReachStats },
    /// The piece limit (or the wall-clock safety net) was reached first; nothing is proved.
    OutOfWork { stats: ReachStats },
}

/// The formulation's data, in the search's terms.
struct Problem<'a> {
    world: &'a World,
    belief: Belief,
    horizon: usize,
    kappa: f64,
    /// Edges of each inflated obstacle: (outward unit normal, offset); a mean p clears the
    /// edge by margin m when normal·p − offset ≥ m.
    obstacles: Vec<Vec<(Vec2, f64)>>,
    /// The bounds (grown to hold the start) as inward half-planes.
    bounds: Vec<(Vec2, f64)>,
    /// The goal set's position part, the L1 ball of radius ε_g, as inward half-planes.
    goal_planes: Vec<(Vec2, f64)>,
    /// One move's displacements D: the speed polygon times Δt.
    moves: Region,
    /// −D: the starts one move before a point q are q ⊕ (−D).
    backwards: Region,
    /// goal ⊕ k·(−moves) as inward half-planes, k = 0..=horizon: the means from which the
    /// goal set is within k moves (obstacles aside).
    within: Vec<Vec<(Vec2, f64)>>,
    piece_limit: usize,
    /// The wall-clock safety net: past it the search stops as out of work.
    deadline: Option<std::time::Instant>,
}

impl Problem<'_> {
    fn tau(&self, key: SetKey) -> f64 {
        let dt = self.world.planner.step_time;
        if key.0 == 0 {
            self.belief.time_since_scan + key.1 as f64 * dt
        } else {
            key.1 as f64 * dt
        }
    }

    fn margin(&self, tau: f64) -> f64 {
        self.kappa * self.world.planner.uncertainty.sigma(tau)
    }

    /// Whether σ(τ) meets the goal set's bound.
    fn sigma_in_goal(&self, tau: f64) -> bool {
        let cfg = &self.world.planner;
        let u = cfg.uncertainty;
        u.sigma_rate * tau + u.jump(tau) <= cfg.goal_sigma - u.sigma_scan + REGION_TOL
    }

    /// Moves a mean of set `key` after `m` moves may still make so that the plan can beat
    /// `best` and fit in the horizon, or `None` when none can.
    fn moves_allowed(&self, m: usize, key: SetKey, best: f64) -> Option<usize> {
        let cfg = &self.world.planner;
        let scans = key.0 + usize::from(!self.sigma_in_goal(self.tau(key)));
        let by_horizon = self.horizon.checked_sub(m + scans)?;
        if best.is_infinite() {
            return Some(by_horizon);
        }
        let budget = best - 1e-9 - m as f64 * cfg.step_time - scans as f64 * cfg.scan_time;
        if budget < 0.0 {
            return None;
        }
        Some(((budget / cfg.step_time + 1e-9).floor() as usize).min(by_horizon))
    }

    fn cost(&self, m: usize, scans: usize) -> f64 {
        let cfg = &self.world.planner;
        m as f64 * cfg.step_time + scans as f64 * cfg.scan_time
    }

    /// Whether the point clears every obstacle by `margin` through some edge.
    fn clear(&self, p: Vec2, margin: f64) -> bool {
        self.obstacles
            .iter()
            .all(|edges| edges.iter().any(|&(n, b)| n.dot(p) - b >= margin - REGION_TOL))
    }

    /// The pieces one move from `piece` (of set `key`) reaches, each within `allowed` moves
    /// of the goal set, with the edge chosen for every obstacle that had to be decided.
    fn successors(&self, piece: &Region, key: SetKey, allowed: usize) -> Vec<(Region, Vec<(usize, usize)>)> {
        let (ma, mb) = (
            self.margin(self.tau(key)),
            self.margin(self.tau(key) + self.world.planner.step_time),
        );
        let mut frame: Vec<(Vec2, f64)> = self.bounds.clone();
        frame.extend_from_slice(&self.within[allowed]);
        let Some(reach) = piece.minkowski(&self.moves).clip_all(&frame) else {
            return Vec::new();
        };
        // Obstacles to decide: no single edge clears the piece by ma and the whole reach by mb.
        let mut choices: Vec<(usize, Vec<usize>)> = Vec::new();
        for (o, edges) in self.obstacles.iter().enumerate() {
            let settled = edges
                .iter()
                .any(|&(n, b)| piece.min_along(n) - b >= ma - REGION_TOL && reach.min_along(n) - b >= mb - REGION_TOL);
            if settled {
                continue;
            }
            let usable: Vec<usize> = edges
                .iter()
                .enumerate()
                .filter(|&(_, &(n, b))| {
                    piece.max_along(n) - b >= ma - REGION_TOL && reach.max_along(n) - b >= mb - REGION_TOL
                })
                .map(|(i, _)| i)
                .collect();
            if usable.is_empty() {
                return Vec::new();
            }
            choices.push((o, usable));
        }
        let mut out = Vec::new();
        let mut chosen = Vec::with_capacity(choices.len());
        self.branch(piece, &reach, &frame, &choices, &mut chosen, ma, mb, &mut out);
        out
    }

    /// Depth-first over the obstacles to decide: one edge each, the start part and the
    /// reach cut by it, empty branches dropped.
    #[allow(clippy::too_many_arguments)]
    fn branch(
        &self,
        start: &Region,
        reach: &Region,
        frame: &[(Vec2, f64)],
        choices: &[(usize, Vec<usize>)],
        chosen: &mut Vec<(usize, usize)>,
        ma: f64,
        mb: f64,
        out: &mut Vec<(Region, Vec<(usize, usize)>)>,
    ) {
        let Some(((o, usable), rest)) = choices.split_first() else {
            // Every choice made: the move's ends are each cut by the chosen edges.
            let mut planes = frame.to_vec();
            planes.extend(chosen.iter().map(|&(o, i)| {
                let (n, b) = self.obstacles[o][i];
                (n, b + mb)
            }));
            if let Some(r) = start.minkowski(&self.moves).clip_all(&planes) {
                out.push((r, chosen.clone()));
            }
            return;
        };
        for &i in usable {
            let (n, b) = self.obstacles[*o][i];
            let (Some(s), Some(r)) = (start.clip(n, b + ma), reach.clip(n, b + mb)) else {
                continue;
            };
            chosen.push((*o, i));
            self.branch(&s, &r, frame, rest, chosen, ma, mb, out);
            chosen.pop();
        }
    }
}

/// Marks dead the pieces of `set` that another live piece of it contains (the larger
/// ones are kept first), and merges a piece into a kept one when their union is convex
/// (exact: the union is the same set of means). Runs before any piece of the set has
/// children, so merging moves no index a child refers to.
fn prune_within(set: &mut [Piece]) {
    let mut order: Vec<usize> = (0..set.len()).filter(|&i| set[i].alive).collect();
    order.sort_by(|&a, &b| set[b].area.total_cmp(&set[a].area).then(a.cmp(&b)));
    let mut kept: Vec<usize> = Vec::new();
    for i in order {
        if kept.iter().any(|&k| set[k].holds(&set[i])) {
            set[i].alive = false;
            continue;
        }
        let merge = kept.iter().find_map(|&k| {
            let (a, b) = (&set[k], &set[i]);
            let overlap = a.lo.x <= b.hi.x && b.lo.x <= a.hi.x && a.lo.y <= b.hi.y && b.lo.y <= a.hi.y;
            overlap
                .then(|| a.region.union_if_convex(&b.region).map(|u| (k, u)))
                .flatten()
        });
        match merge {
            Some((k, union)) => {
                // A dead placeholder keeps the indices (nothing refers to it yet).
                let lo = set[i].lo;
                let absorbed = std::mem::replace(&mut set[i], Piece::new(Region::point(lo), Origin::Start));
                set[i].alive = false;
                set[k].absorb(absorbed, union);
            }
            None => kept.push(i),
        }
    }
}

/// Whether the box klo..khi holds the box lo..hi (a cheap test before `contains`).
fn boxed(klo: Vec2, khi: Vec2, lo: Vec2, hi: Vec2) -> bool {
    klo.x <= lo.x + REGION_TOL && klo.y <= lo.y + REGION_TOL && khi.x >= hi.x - REGION_TOL && khi.y >= hi.y - REGION_TOL
}

/// Marks dead the pieces that a live piece of a dominating set of the same layer
/// contains: no more scans and no later clock, so every continuation of the dominated
/// piece is open to the other at no more cost.
fn prune_across(layer: &mut Layer, problem: &Problem) {
    // Every live piece, the larger first: only a piece at least as large can hold another.
    let mut all: Vec<(SetKey, f64, usize, &Piece)> = layer
        .iter()
        .flat_map(|(&k, set)| {
            let tau = problem.tau(k);
            set.iter()
                .enumerate()
                .filter(|(_, p)| p.alive)
                .map(move |(i, p)| (k, tau, i, p))
        })
        .collect();
    all.sort_by(|a, b| b.3.area.total_cmp(&a.3.area).then((a.0, a.2).cmp(&(b.0, b.2))));
    let mut dead: Vec<(SetKey, usize)> = Vec::new();
    let mut kept: Vec<(SetKey, f64, &Piece)> = Vec::new();
    for &(key, tau, i, p) in &all {
        let dominated = kept
            .iter()
            .any(|&(k, t, q)| k != key && k.0 <= key.0 && t <= tau + 1e-12 && q.holds(p));
        if dominated {
            dead.push((key, i));
        } else {
            kept.push((key, tau, p));
        }
    }
    for (k, i) in dead {
        if let Some(set) = layer.get_mut(&k) {
            set[i].alive = false;
        }
    }
}

/// What a search is asked: from `belief`, horizon `horizon` (the MILP's N: moves plus
/// scans), κ = `kappa`, a plan strictly cheaper than `incumbent` (a cost in s, ∞ for
/// none), within `piece_limit` pieces and, as a safety net, before `deadline`.
#[derive(Debug, Clone, Copy)]
pub struct ReachQuery<'a> {
    pub belief: &'a Belief,
    pub horizon: usize,
    pub kappa: f64,
    pub incumbent: f64,
    pub piece_limit: usize,
    pub deadline: Option<std::time::Instant>,
}

/// Runs the search `query` asks for in `world`.
pub fn reach_search(world: &World, query: ReachQuery) -> ReachOutcome {
    let ReachQuery {
        belief,
        horizon,
        kappa,
        incumbent,
        piece_limit,
        deadline,
    } = query;
    let cfg = &world.planner;
    // The rows cⱼ·u ≤ v·cos(π/n) times Δt: the regular n-gon of circumradius L with its
    // vertices between the cⱼ.
    let moves = Region::regular(cfg.speed_polygon_sides, cfg.step_length());
    let eg = cfg.goal_tolerance;
    let g = world.goal;
    let goal = Region::hull(&[
        g + Vec2::new(eg, 0.0),
        g + Vec2::new(0.0, eg),
        g + Vec2::new(-eg, 0.0),
        g + Vec2::new(0.0, -eg),
    ])
    .expect("four points");
    let (lo, hi) = world.bounds.grown_to(belief.position);
    let bounds = vec![
        (Vec2::new(1.0, 0.0), lo.x),
        (Vec2::new(0.0, 1.0), lo.y),
        (Vec2::new(-1.0, 0.0), -hi.x),
        (Vec2::new(0.0, -1.0), -hi.y),
    ];
    // A move adds d ∈ D, so the means within k moves of the goal are goal ⊕ k·(−D) (the
    // same set for an even number of sides, not for an odd one).
    let backwards = moves.scaled(-1.0);
    let within = (0..=horizon).map(|k| goal_plus(&goal, &backwards, k)).collect();
    let goal_planes = goal.inward_planes();
    let obstacles = world
        .inflated_polygons()
        .iter()
        .map(|p| p.edges().iter().map(|e| (e.normal, e.offset)).collect())
        .collect();
    let problem = Problem {
        world,
        belief: *belief,
        horizon,
        kappa,
        obstacles,
        bounds,
        goal_planes,
        moves,
        backwards,
        within,
        piece_limit,
        deadline,
    };
    problem.run(incumbent)
}

/// goal ⊕ k·`step` as inward half-planes.
fn goal_plus(goal: &Region, step: &Region, k: usize) -> Vec<(Vec2, f64)> {
    goal.minkowski(&step.scaled(k as f64)).inward_planes()
}

impl Problem<'_> {
    fn run(&self, incumbent: f64) -> ReachOutcome {
        let mut stats = ReachStats::default();
        let mut best = incumbent;
        // (layer, set, piece, the goal point in it)
        let mut best_at: Option<(usize, SetKey, usize, Vec2)> = None;
        let mut layers: Vec<Layer> = Vec::new();
        let start = self.belief.position;
        let mut first = Layer::new();
        if self.clear(start, self.margin(self.belief.time_since_scan)) {
            first.insert((0, 0), vec![Piece::new(Region::point(start), Origin::Start)]);
        }
        layers.push(first);
        for m in 0.. {
            // Scans within layer m, scan count by scan count.
            let mut layer = std::mem::take(&mut layers[m]);
            // A scan adds a set of s + 1 scans from the sets of s scans.
            let most_scans = layer.keys().map(|k| k.0).max().unwrap_or(0);
            for s in 0..=most_scans {
                let key = (s + 1, 0);
                let Some(allowed) = self.moves_allowed(m, key, best) else {
                    continue;
                };
                let mut scanned: Vec<Piece> = Vec::new();
                for (&(ks, since), pieces) in layer.range((s, 0)..=(s, usize::MAX)) {
                    debug_assert_eq!(ks, s);
                    // A scan right after a scan changes nothing.
                    if s > 0 && since == 0 {
                        continue;
                    }
                    for (parent, p) in pieces.iter().enumerate().filter(|(_, p)| p.alive) {
                        if let Some(region) = p.region.clip_all(&self.within[allowed]) {
                            scanned.push(Piece::new(region, Origin::Scan { since, parent }));
                        }
                    }
                }
                stats.pieces += scanned.len();
                if !scanned.is_empty() {
                    let mut set = layer.remove(&key).unwrap_or_default();
                    set.extend(scanned);
                    prune_within(&mut set);
                    layer.insert(key, set);
                }
            }
            prune_across(&mut layer, self);
            // The goal set: σ within its bound and a mean in the L1 ball.
            for (&key, pieces) in &layer {
                let cost = self.cost(m, key.0);
                if cost >= best - 1e-9 || !self.sigma_in_goal(self.tau(key)) {
                    continue;
                }
                if let Some((i, r)) = pieces
                    .iter()
                    .enumerate()
                    .filter(|(_, p)| p.alive)
                    .find_map(|(i, p)| p.region.clip_all(&self.goal_planes).map(|r| (i, r)))
                {
                    best = cost;
                    best_at = Some((m, key, i, r.centre()));
                }
            }
            let live: usize = layer.values().map(|s| s.iter().filter(|p| p.alive).count()).sum();
            stats.widest_layer = stats.widest_layer.max(live);
            // One move from every piece.
            let mut next = Layer::new();
            for (&key, pieces) in &layer {
                let key_next = (key.0, key.1 + 1);
                let Some(allowed) = self.moves_allowed(m + 1, key_next, best) else {
                    continue;
                };
                let mut made = Vec::new();
                for (parent, p) in pieces.iter().enumerate().filter(|(_, p)| p.alive) {
                    for (region, edges) in self.successors(&p.region, key, allowed) {
                        made.push(Piece::new(region, Origin::Move { parent, edges }));
                    }
                }
                stats.pieces += made.len();
                if !made.is_empty() {
                    prune_within(&mut made);
                    next.insert(key_next, made);
                }
                if stats.pieces > self.piece_limit || self.deadline.is_some_and(|d| std::time::Instant::now() > d) {
                    stats.layers = m + 1;
                    return ReachOutcome::OutOfWork { stats };
                }
            }
            layers[m] = layer;
            stats.layers = m + 1;
            if next.is_empty() {
                break;
            }
            prune_across(&mut next, self);
            layers.push(next);
        }
        let plan = best_at.map(|(m, key, i, q)| self.read_plan(&layers, m, key, i, q, best));
        match plan {
            Some(None) => ReachOutcome::OutOfWork { stats },
            Some(Some(p)) => ReachOutcome::Finished { plan: Some(p), stats },
            None => ReachOutcome::Finished { plan: None, stats },
        }
    }

    /// Reads the plan that ends at `q` in piece `i` of set `key` of layer `m`, backwards:
    /// each move's start is a point of its parent piece, inside the chosen edges, from which
    /// one move reaches the point after it. `None` if a step finds no such point (rounding).
    fn read_plan(&self, layers: &[Layer], m: usize, key: SetKey, i: usize, q: Vec2, cost: f64) -> Option<Plan> {
        let cfg = &self.world.planner;
        let (mut m, mut key, mut i, mut q) = (m, key, i, q);
        let mut steps = Vec::new();
        loop {
            let piece = &layers[m].get(&key)?[i];
            match piece.origin_at(q) {
                Origin::Start => break,
                Origin::Scan { since, parent } => {
                    steps.push(Step::Scan);
                    key = (key.0 - 1, *since);
                    i = *parent;
                }
                Origin::Move { parent, edges } => {
                    let from = (key.0, key.1 - 1);
                    let tau = self.tau(from);
                    let ma = self.margin(tau);
                    let mut planes: Vec<(Vec2, f64)> = edges
                        .iter()
                        .map(|&(o, e)| {
                            let (n, b) = self.obstacles[o][e];
                            (n, b + ma)
                        })
                        .collect();
                    // The starts p with q − p ∈ D: q ⊕ (−D).
                    planes.extend(self.backwards.translated(q).inward_planes());
                    let p = layers[m - 1].get(&from)?[*parent].region.clip_all(&planes)?.centre();
                    steps.push(Step::Move {
                        to: q,
                        sigma: cfg.uncertainty.sigma(tau + cfg.step_time),
                    });
                    q = p;
                    m -= 1;
                    key = from;
                    i = *parent;
                }
            }
        }
        steps.reverse();
        let plan = Plan::timed(self.belief, steps, self.horizon, cfg);
        debug_assert!((plan.objective - cost).abs() < 1e-6);
        Some(plan)
    }
}
