//! MCTS with double progressive widening (Couëtoux et al. 2011) over Gaussian beliefs
//! (mean, time since scan). Moves are deterministic in belief space (the mean moves, σ
//! grows); a Scan's outcome is the measured position, sampled from the prior belief, so
//! the tree widens over sampled post-scan beliefs. Actions are widened in the order of
//! the roadmap's cost-to-go. Costs are seconds; a leaf's value is the roadmap estimate.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::config::{PlannerConfig, PomdpSettings};
use crate::geometry::{ConvexPolygon, Vec2};
use crate::verify::segment_margin;
use crate::world::World;

use super::roadmap::Roadmap;

/// Cost of a belief from which the goal cannot be reached, s.
pub const DEAD_END: f64 = 1.0e5;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Drive by this displacement in one step.
    Move(Vec2),
    Scan,
}

#[derive(Debug, Clone)]
struct Edge {
    action: Action,
    visits: u32,
    total: f64,
    /// (child node, times reached).
    children: Vec<(usize, u32)>,
}

#[derive(Debug, Clone)]
struct Node {
    mean: Vec2,
    tau: f64,
    visits: u32,
    /// Feasible actions, most promising first (filled on the first visit).
    candidates: Option<Vec<Action>>,
    edges: Vec<Edge>,
}

/// One search tree, built per planning call.
pub struct Search<'a> {
    world: &'a World,
    cfg: &'a PlannerConfig,
    settings: PomdpSettings,
    roadmap: &'a Roadmap,
    polygons: Vec<ConvexPolygon>,
    kappa: f64,
    bounds: (Vec2, Vec2),
    nodes: Vec<Node>,
    rng: ChaCha8Rng,
}

impl<'a> Search<'a> {
    pub fn new(world: &'a World, roadmap: &'a Roadmap, kappa: f64, root: Vec2, tau: f64) -> Self {
        let cfg = &world.planner;
        let settings = cfg.pomdp;
        // The stream depends on the seed and the root belief only.
        let seed = settings.seed ^ root.x.to_bits().rotate_left(17) ^ root.y.to_bits().rotate_left(41) ^ tau.to_bits();
        Search {
            world,
            cfg,
            settings,
            roadmap,
            polygons: world.inflated_polygons(),
            kappa,
            bounds: world.bounds.grown_to(root),
            nodes: vec![Node {
                mean: root,
                tau,
                visits: 0,
                candidates: None,
                edges: Vec::new(),
            }],
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    fn sigma(&self, tau: f64) -> f64 {
        self.cfg.uncertainty.sigma(tau)
    }

    pub fn in_goal(&self, mean: Vec2, tau: f64) -> bool {
        (mean - self.world.goal).l1() <= self.cfg.goal_tolerance && self.sigma(tau) <= self.cfg.goal_sigma
    }

    /// The roadmap's estimate of the cost to reach the goal set, s.
    pub fn value(&self, mean: Vec2, tau: f64) -> f64 {
        let d = self.roadmap.distance(mean);
        if !d.is_finite() {
            return DEAD_END;
        }
        let drive = d / self.cfg.max_speed;
        let scan = if self.sigma(tau + drive) > self.cfg.goal_sigma {
            self.cfg.scan_time
        } else {
            0.0
        };
        drive + scan
    }

    /// The roadmap's path length from `p` to the goal, m.
    pub fn distance(&self, p: Vec2) -> f64 {
        self.roadmap.distance(p)
    }

    /// Whether driving from `mean` to `to` in one step meets every chance constraint.
    pub fn move_feasible(&self, mean: Vec2, tau: f64, to: Vec2) -> bool {
        let (lo, hi) = self.bounds;
        if to.x < lo.x || to.y < lo.y || to.x > hi.x || to.y > hi.y {
            return false;
        }
        let (sa, sb) = (self.sigma(tau), self.sigma(tau + self.cfg.step_time));
        self.polygons
            .iter()
            .all(|p| segment_margin(p, mean, to, sa, sb, self.kappa) >= 0.0)
    }

    /// The feasible moves from a belief: 8 directions at full step length, and straight to
    /// the goal when it is within one step.
    pub fn moves(&self, mean: Vec2, tau: f64) -> Vec<Vec2> {
        let l = self.cfg.step_length();
        let mut out: Vec<Vec2> = (0..8)
            .map(|k| {
                let a = k as f64 * std::f64::consts::FRAC_PI_4;
                Vec2::new(a.cos(), a.sin()) * l
            })
            .collect();
        let to_goal = self.world.goal - mean;
        if to_goal.norm() <= l && to_goal.norm() > 1e-9 {
            out.push(to_goal);
        }
        out.retain(|&d| self.move_feasible(mean, tau, mean + d));
        out
    }

    fn candidates(&self, mean: Vec2, tau: f64) -> Vec<Action> {
        let mut scored: Vec<(f64, Action)> = self
            .moves(mean, tau)
            .into_iter()
            .map(|d| {
                (
                    self.cfg.step_time + self.value(mean + d, tau + self.cfg.step_time),
                    Action::Move(d),
                )
            })
            .collect();
        if tau > 0.0 {
            scored.push((self.cfg.scan_time + self.value(mean, 0.0), Action::Scan));
        }
        scored.sort_by(|a, b| a.0.total_cmp(&b.0));
        scored.into_iter().map(|(_, a)| a).collect()
    }

    fn new_node(&mut self, mean: Vec2, tau: f64) -> usize {
        self.nodes.push(Node {
            mean,
            tau,
            visits: 0,
            candidates: None,
            edges: Vec::new(),
        });
        self.nodes.len() - 1
    }

    /// One simulation from node `id` at `depth`; returns its cost, s.
    pub fn simulate(&mut self, id: usize, depth: usize) -> f64 {
        let (mean, tau) = (self.nodes[id].mean, self.nodes[id].tau);
        if self.in_goal(mean, tau) {
            return 0.0;
        }
        if depth >= self.settings.depth {
            return self.value(mean, tau);
        }
        if self.nodes[id].candidates.is_none() {
            let c = self.candidates(mean, tau);
            self.nodes[id].candidates = Some(c);
        }
        self.nodes[id].visits += 1;
        let visits = self.nodes[id].visits;
        // Action progressive widening.
        let allowed = (self.settings.action_k * (visits as f64).powf(self.settings.action_alpha)).ceil() as usize;
        {
            let node = &mut self.nodes[id];
            let cands = node.candidates.as_ref().unwrap();
            while node.edges.len() < allowed.min(cands.len()) {
                let action = cands[node.edges.len()];
                node.edges.push(Edge {
                    action,
                    visits: 0,
                    total: 0.0,
                    children: Vec::new(),
                });
            }
        }
        if self.nodes[id].edges.is_empty() {
            return DEAD_END;
        }
        // UCB for costs: the smallest mean cost minus the exploration bonus.
        let c = self.settings.exploration;
        let ln_n = (visits as f64).ln().max(0.0);
        let e = {
            let edges = &self.nodes[id].edges;
            match edges.iter().position(|e| e.visits == 0) {
                Some(i) => i,
                None => {
                    let score = |e: &Edge| e.total / e.visits as f64 - c * (ln_n / e.visits as f64).sqrt();
                    (0..edges.len())
                        .min_by(|&a, &b| score(&edges[a]).total_cmp(&score(&edges[b])))
                        .unwrap()
                }
            }
        };
        let action = self.nodes[id].edges[e].action;
        let (cost, child) = match action {
            Action::Move(d) => {
                let child = match self.nodes[id].edges[e].children.first() {
                    Some(&(c, _)) => c,
                    None => {
                        let c = self.new_node(mean + d, tau + self.cfg.step_time);
                        self.nodes[id].edges[e].children.push((c, 0));
                        c
                    }
                };
                (self.cfg.step_time, child)
            }
            Action::Scan => {
                // State progressive widening over sampled scan fixes.
                let n = self.nodes[id].edges[e].visits as f64 + 1.0;
                let room = (self.settings.state_k * n.powf(self.settings.state_alpha)).ceil() as usize;
                let child = if self.nodes[id].edges[e].children.len() < room {
                    let s = self.sigma(tau);
                    let nx: f64 = StandardNormal.sample(&mut self.rng);
                    let ny: f64 = StandardNormal.sample(&mut self.rng);
                    let c = self.new_node(mean + Vec2::new(nx, ny) * s, 0.0);
                    self.nodes[id].edges[e].children.push((c, 0));
                    c
                } else {
                    let children = &self.nodes[id].edges[e].children;
                    let total: u32 = children.iter().map(|c| c.1.max(1)).sum();
                    let mut pick = self.rng.gen_range(0..total);
                    let mut chosen = children[0].0;
                    for &(c, k) in children {
                        let k = k.max(1);
                        if pick < k {
                            chosen = c;
                            break;
                        }
                        pick -= k;
                    }
                    chosen
                };
                (self.cfg.scan_time, child)
            }
        };
        let total = cost + self.simulate(child, depth + 1);
        let edge = &mut self.nodes[id].edges[e];
        edge.visits += 1;
        edge.total += total;
        if let Some(entry) = edge.children.iter_mut().find(|c| c.0 == child) {
            entry.1 += 1;
        }
        total
    }

    /// The most visited action at node `id`, its child reached most often, the action's
    /// mean cost and its visits.
    pub fn best(&self, id: usize) -> Option<(Action, usize, f64, u32)> {
        let edges = &self.nodes[id].edges;
        let e = edges
            .iter()
            .filter(|e| e.visits > 0)
            .max_by(|a, b| a.visits.cmp(&b.visits).then(b.total.total_cmp(&a.total)))?;
        let child = e.children.iter().max_by_key(|c| c.1).map(|c| c.0)?;
        Some((e.action, child, e.total / e.visits as f64, e.visits))
    }

    pub fn belief(&self, id: usize) -> (Vec2, f64) {
        (self.nodes[id].mean, self.nodes[id].tau)
    }

    pub fn nodes(&self) -> usize {
        self.nodes.len()
    }
}
