//! The plant interface: what executes a plan's steps and reports truth and estimate.
//! Point-mass and full-body plants implement it; the episode loop only sees this.

pub mod full_body;
pub mod noise;
pub mod point_mass;

use bliss_planner::serde_float;
use bliss_planner::{Plan, Vec2, World};
use serde::{Deserialize, Serialize};

/// A contact between the robot and an obstacle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Collision {
    /// Episode time, s.
    #[serde(with = "serde_float")]
    pub time: f64,
    /// Robot part that touched (`body` for the point mass, a link name for the full body).
    pub link: String,
    pub obstacle: String,
    /// True position of the contact (or of the robot), m.
    pub point: Vec2,
}

/// Result of executing one Move.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MoveResult {
    pub collisions: Vec<Collision>,
    /// Smallest distance between the robot's body and any obstacle during the move, m
    /// (∞ without obstacles; ≤ 0 in contact).
    pub min_clearance: f64,
    /// Largest distance between the estimated position and the planned path during the
    /// move (the controller's cross-track error, estimated frame), m; 0 for a plant that
    /// moves the estimate along the plan exactly.
    pub tracking_error: f64,
}

impl Default for MoveResult {
    fn default() -> Self {
        Self {
            collisions: Vec::new(),
            min_clearance: f64::INFINITY,
            tracking_error: 0.0,
        }
    }
}

/// Result of a Scan.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScanResult {
    /// The measured position (truth plus scan noise): the new estimate.
    pub measured: Vec2,
    /// Contacts made while scanning (raising and lowering the head), by the same rule as
    /// a Move's.
    pub collisions: Vec<Collision>,
    /// Smallest robot–obstacle distance during the scan, m (∞ without obstacles).
    pub min_clearance: f64,
}

/// How fast a physics plant ran.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PhysicsStats {
    /// Physics steps taken.
    pub steps: u64,
    /// Simulated time that was stepped, s (scan holds that are not stepped excluded).
    #[serde(with = "serde_float")]
    pub stepped_time: f64,
    /// Wall time spent stepping (physics, drive, controller, odometry, monitor), s.
    #[serde(with = "serde_float")]
    pub wall_time: f64,
}

impl PhysicsStats {
    /// Simulated seconds per wall second.
    pub fn real_time_factor(&self) -> f64 {
        self.stepped_time / self.wall_time.max(1e-12)
    }
}

/// A plant failure that makes the episode meaningless (e.g. a physics blow-up).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    #[error("simulation became unstable at t = {time:.2} s: {what}")]
    Unstable { time: f64, what: String },
    #[error("the robot cannot start here: {0}")]
    InvalidStart(String),
}

/// Something that carries out Move and Scan steps.
pub trait Plant {
    /// Short name for reports.
    fn name(&self) -> &'static str;
    /// Places the robot at the world's start (truth and estimate) with fresh noise drawn
    /// from `seed`.
    fn reset(&mut self, world: &World, seed: u64) -> Result<(), PlantError>;
    /// The collision rule, the same for every plant: the robot (its true shapes, or the
    /// point's true path) and an obstacle at a distance ≤ `distance` (m; 0 = touching or
    /// penetrating) is a collision; anything farther is a near miss, which only lowers the
    /// reported clearance. Set by the episode before `reset`.
    fn set_collision_distance(&mut self, distance: f64);
    /// Told each plan before its steps are executed (a tracking controller can look ahead;
    /// a logger can draw it). Default: ignored.
    fn observe_plan(&mut self, _plan: &Plan, _world: &World) {}
    /// Drives blind from the current estimate towards waypoint `to` (estimated frame) for
    /// `duration` seconds.
    fn execute_move(&mut self, to: Vec2, duration: f64) -> Result<MoveResult, PlantError>;
    /// Stops and scans for `duration` seconds; returns the measured position (truth plus
    /// scan noise, where the next move starts), which becomes the new estimate, and the
    /// contacts made meanwhile.
    fn execute_scan(&mut self, duration: f64) -> Result<ScanResult, PlantError>;
    /// Current estimated position (odometry).
    fn estimate(&self) -> Vec2;
    /// Current true position.
    fn truth(&self) -> Vec2;
    /// The estimated heading, rad from +x (None for a plant without one, such as a point).
    /// A refined plan's first step turns from it.
    fn heading(&self) -> Option<f64> {
        None
    }
    /// The true footprint of the robot's body, top view: one convex polygon per link
    /// (empty for a plant without a body, such as a point).
    fn outline(&self) -> Vec<Vec<Vec2>> {
        Vec::new()
    }
    /// The smallest turning radius the robot's body can follow, m (None: any path, as a
    /// point's). Plans are refined to it by default.
    fn turning_radius(&self) -> Option<f64> {
        None
    }
    /// The random inputs drawn so far this episode, per source (None for plants that do
    /// not list theirs).
    fn noise(&self) -> Option<noise::NoiseRecord> {
        None
    }
    /// Draws the random inputs of the episodes that follow from `tilt` (its mixture of
    /// the nominal and a shifted distribution, [`noise::NoiseTilt`]) and lists them in
    /// [`Plant::noise`]. Returns false, and changes nothing, for a plant that cannot (its
    /// draws are not all named standard normals) or when the tilt shifts a source the
    /// plant does not have.
    fn set_noise_tilt(&mut self, _tilt: &noise::NoiseTilt) -> bool {
        false
    }

    /// Physics speed so far this episode (None for plants without physics).
    fn physics_stats(&self) -> Option<PhysicsStats> {
        None
    }
}
