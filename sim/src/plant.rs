//! The plant interface: what executes a plan's steps and reports truth and estimate.
//! Point-mass and full-body plants implement it; the episode loop only sees this.

use bliss_planner::{Vec2, World};
use serde::Serialize;

/// A contact between the robot and an obstacle.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Collision {
    /// Episode time, s.
    pub time: f64,
    /// Robot part that touched (`body` for the point mass, a link name for the full body).
    pub link: String,
    pub obstacle: String,
    /// True position of the contact (or of the robot), m.
    pub point: Vec2,
}

/// Result of executing one Move.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct MoveResult {
    pub collisions: Vec<Collision>,
}

/// A plant failure that makes the episode meaningless (e.g. a physics blow-up).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    #[error("simulation became unstable at t = {time:.2} s: {what}")]
    Unstable { time: f64, what: String },
}

/// Something that carries out Move and Scan steps.
pub trait Plant {
    /// Short name for reports.
    fn name(&self) -> &'static str;
    /// Places the robot at the world's start (truth and estimate) with fresh noise drawn
    /// from `seed`.
    fn reset(&mut self, world: &World, seed: u64);
    /// Drives blind from the current estimate towards waypoint `to` (estimated frame) for
    /// `duration` seconds.
    fn execute_move(&mut self, to: Vec2, duration: f64) -> Result<MoveResult, PlantError>;
    /// Stops and scans for `duration` seconds; returns the measured position (truth plus
    /// scan noise), which becomes the new estimate.
    fn execute_scan(&mut self, duration: f64) -> Result<Vec2, PlantError>;
    /// Current estimated position (odometry).
    fn estimate(&self) -> Vec2;
    /// Current true position.
    fn truth(&self) -> Vec2;
}
