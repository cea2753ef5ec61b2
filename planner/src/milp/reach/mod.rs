//! An exact solver of the edge formulation without branch-and-bound: a search over the
//! sets of means the formulation can reach (`solver.algorithm = "reach"`).
//!
//! The formulation's choices per step are few: move or scan, and for every obstacle near
//! the move the edge that clears both of its ends. Everything else is convex. So the set
//! of means a plan can be at after m moves and s scans, with its last scan j moves ago
//! (σ is then fixed), is a finite union of convex polygons ("pieces"), and it can be
//! computed exactly, layer by layer:
//!
//! - a move takes piece P to, for every choice e of one edge per obstacle to decide,
//!   ((P ∩ Fₑ(σⱼ)) ⊕ D) ∩ Fₑ(σⱼ₊₁) ∩ bounds, where D is the speed polygon times Δt and
//!   Fₑ(σ) the half-planes of the chosen edges pushed out by κσ (the MILP's rows: one edge
//!   clears both ends of the move). An obstacle one edge of which clears all of P by κσⱼ
//!   and all of P ⊕ D by κσⱼ₊₁ needs no choice; one with no edge that some point of each
//!   can clear ends the branch;
//! - a scan keeps the pieces and restarts the clock (one more scan);
//! - a mean in the goal's L1 ball with σ within its bound ends a plan of cost
//!   m·Δt + s·T_scan, the MILP's objective.
//!
//! Layers are searched by move count, so the first goal found with s scans has the fewest
//! moves for s; costlier scan counts are searched only while they can still beat the best
//! plan. Each piece is cut to the means from which the goal is still within the moves
//! that could beat the best plan (goal ⊕ k·(−D), exact: D is the move set) and within the
//! horizon N (moves + scans ≤ N, as in the MILP). Pieces inside another piece of a set
//! with no more scans and no later clock are dominated and dropped. The plan is read
//! backwards from the goal: each move's start is the centre of the parent piece cut by the
//! chosen edges and by the points one move from the next waypoint, so the plan has slack
//! where the pieces do.
//!
//! The result is the formulation's optimum: the property tests compare it with the plain
//! MILP on seeded random worlds, and the search certifies the plan against the MILP's rows
//! before returning it. The work is bounded by a piece limit (deterministic); when the
//! search runs out of it, the scan-staged MILP search takes over.

pub mod region;
pub mod search;

pub use search::{reach_search, ReachOutcome, ReachQuery, ReachStats};

#[cfg(test)]
mod tests;
