//! A robot: its URDF model and its parameter file, loaded and validated together.

pub mod error;
pub mod ground_drift;
pub mod model;
pub mod params;
mod urdf;

use std::path::{Path, PathBuf};

use bliss_planner::PlannerConfig;

pub use error::{RobotError, RobotErrorKind};
pub use model::{BodyModel, BodyShape, JointAxisModel, JunctionModel, RobotModel, ShapeKind};
pub use params::RobotParams;

/// The default robot file, relative to the repository root.
pub const DEFAULT_ROBOT: &str = "robots/eels.toml";

/// The default robot's parameter file, built into the binary (so that `sim` runs from any
/// folder without `--robot`).
pub const BUNDLED_ROBOT_TOML: &str = include_str!("../../../robots/eels.toml");
/// The URDF the bundled parameter file names (`eels.urdf`), built in with it.
pub const BUNDLED_ROBOT_URDF: &str = include_str!("../../../robots/eels.urdf");
/// How the bundled robot is named in messages and results.
pub const BUNDLED_ROBOT_SOURCE: &str = "<bundled robots/eels.toml>";

/// A loaded robot.
#[derive(Debug, Clone)]
pub struct Robot {
    pub name: String,
    pub params: RobotParams,
    pub model: RobotModel,
    /// The parameter file it was loaded from (or `<memory>`).
    pub source: PathBuf,
}

impl Robot {
    /// Reads `robots/<name>.toml` and the URDF it names (relative to the TOML file).
    pub fn load(path: impl AsRef<Path>) -> Result<Robot, RobotError> {
        let path = path.as_ref();
        let label = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| RobotError {
            path: label.clone(),
            kind: RobotErrorKind::Io(e.to_string()),
        })?;
        let params = Self::parse(&text).map_err(|kind| RobotError { path: label, kind })?;
        let dir = path.parent().unwrap_or(Path::new("."));
        Self::from_params(params, dir, path)
    }

    /// The parameters of a robot file's text.
    fn parse(text: &str) -> Result<RobotParams, RobotErrorKind> {
        toml::from_str(text).map_err(|e| RobotErrorKind::Toml(e.to_string().trim_end().to_string()))
    }

    /// The default robot (`robots/eels.toml` and its URDF) as built into the binary.
    pub fn bundled() -> Result<Robot, RobotError> {
        let source = Path::new(BUNDLED_ROBOT_SOURCE);
        let err = |kind| RobotError {
            path: BUNDLED_ROBOT_SOURCE.to_string(),
            kind,
        };
        let params = Self::parse(BUNDLED_ROBOT_TOML).map_err(err)?;
        params.validate().map_err(err)?;
        let model = RobotModel::from_urdf_str(BUNDLED_ROBOT_URDF, params.scale, &params.sensor_link).map_err(err)?;
        Self::checked(params, model, source)
    }

    /// The robot of `path`, or the bundled default without one.
    pub fn load_or_bundled(path: Option<&Path>) -> Result<Robot, RobotError> {
        match path {
            Some(p) => Self::load(p),
            None => Self::bundled(),
        }
    }

    /// Builds a robot from parameters; the URDF path is resolved against `dir`.
    pub fn from_params(params: RobotParams, dir: &Path, source: &Path) -> Result<Robot, RobotError> {
        params.validate().map_err(|kind| RobotError {
            path: source.display().to_string(),
            kind,
        })?;
        let urdf = dir.join(&params.urdf);
        let model = RobotModel::load(&urdf, params.scale, &params.sensor_link)?;
        Self::checked(params, model, source)
    }

    /// This robot with other parameters, validated as a loaded file's are. The URDF model
    /// is kept when the parameters name the same URDF, scale and sensor link (so a variant
    /// of the built-in robot, which has no folder to read its URDF from, works too);
    /// otherwise the URDF is read again beside the robot's parameter file.
    pub fn with_params(&self, params: RobotParams) -> Result<Robot, RobotError> {
        let same_model = params.urdf == self.params.urdf
            && params.scale == self.params.scale
            && params.sensor_link == self.params.sensor_link;
        if !same_model {
            let dir = self.source.parent().unwrap_or(Path::new("."));
            return Self::from_params(params, dir, &self.source);
        }
        params.validate().map_err(|kind| RobotError {
            path: self.source.display().to_string(),
            kind,
        })?;
        Self::checked(params, self.model.clone(), &self.source)
    }

    /// The robot of checked parameters and their model, once they agree.
    fn checked(mut params: RobotParams, model: RobotModel, source: &Path) -> Result<Robot, RobotError> {
        // The table's entry for the robot's own calibration ground is the robot's own
        // [odometry] and [planner], whatever the file says there (one value, not two that
        // can drift apart when either is recalibrated).
        let own = ground_drift::GroundCalibration::of(&params.odometry, params.planner.sigma_rate, 0.0);
        if let Some(table) = &mut params.ground_drift {
            table.set_own_ground(own);
        }
        Self::check_scan(&params, &model)
            .and_then(|()| Self::check_drive_stiffness(&params, &model))
            .map_err(|kind| RobotError {
                path: source.display().to_string(),
                kind,
            })?;
        Ok(Robot {
            name: params.name.clone().unwrap_or_else(|| model.name.clone()),
            params,
            model,
            source: source.to_path_buf(),
        })
    }

    /// The explicit drive law (`full_body::drive`) is free of overshoot only while its
    /// stiffness × dt/m < 1 for every segment: the lateral gain k·dt/m, and the shear law's
    /// traction·N·L/(2K·v_ref)·dt/m with N the segment's weight at Earth's gravity (the
    /// mass cancels: traction·g·L/(2K·v_ref)·dt; a segment carrying more than its weight,
    /// or higher gravity, is stiffer). A law too stiff at `physics.dt` is refused (change
    /// the parameter or dt) rather than silently capped, so it means the same at every
    /// time step.
    fn check_drive_stiffness(params: &RobotParams, model: &RobotModel) -> Result<(), RobotErrorKind> {
        let lightest = model
            .bodies
            .iter()
            .map(|b| b.mass.mass() as f64)
            .fold(f64::INFINITY, f64::min);
        let dt = params.physics.dt;
        let d = &params.drive;
        let lateral = d.lateral_gain * dt / lightest;
        if lateral >= 1.0 {
            return Err(RobotErrorKind::Param {
                field: "drive.lateral_gain",
                value: format!("{} (gain·dt/m = {lateral:.2} for the lightest segment, {lightest:.3} kg, at dt = {dt} s)", d.lateral_gain),
                reason: "too stiff for the time step: the explicit law would overshoot (needs gain·dt/m < 1; lower the gain or physics.dt)",
            });
        }
        let longest = model.bodies.iter().map(|b| b.screw_length() as f64).fold(0.0, f64::max);
        let shear = d.traction * bliss_planner::world::DEFAULT_GRAVITY * longest
            / (2.0 * d.shear_modulus * d.slip_reference_speed)
            * dt;
        if shear >= 1.0 {
            return Err(RobotErrorKind::Param {
                field: "drive.shear_modulus",
                value: format!(
                    "{} (traction·g·L/(2K·v_ref)·dt = {shear:.2} for a {longest:.3} m screw at dt = {dt} s)",
                    d.shear_modulus
                ),
                reason: "too stiff for the time step: the explicit shear law would overshoot (needs < 1; raise shear_modulus or slip_reference_speed, or lower physics.dt)",
            });
        }
        Ok(())
    }

    fn check_scan(params: &RobotParams, model: &RobotModel) -> Result<(), RobotErrorKind> {
        if params.scan.raise_angles.len() > model.junctions.len() {
            return Err(RobotErrorKind::Param {
                field: "scan.raise_angles",
                value: format!("{} angles", params.scan.raise_angles.len()),
                reason: "more angles than the robot has junctions",
            });
        }
        for (i, &a) in params.scan.raise_angles.iter().enumerate() {
            let Some(p) = model.junctions[i].pitch else {
                return Err(RobotErrorKind::Param {
                    field: "scan.raise_angles",
                    value: a.to_string(),
                    reason: "a junction that raises the head has no pitch joint",
                });
            };
            // Limits are about the robot-frame axis, as the raise angles are.
            let q = a as f32;
            if q < p.limits[0] || q > p.limits[1] {
                return Err(RobotErrorKind::Param {
                    field: "scan.raise_angles",
                    value: a.to_string(),
                    reason: "outside the pitch joint's limits",
                });
            }
        }
        Ok(())
    }

    /// Half-width of the body's footprint, m.
    pub fn body_radius(&self) -> f64 {
        self.model.body_radius() as f64
    }

    /// The planner settings for this robot, from a world's settings: the robot's cruise
    /// speed (the step time is scaled so one step covers the same distance), the body
    /// radius plus the tracking margin added to the inflation (the collision probability
    /// counts the body radius only: the margin is the plans' allowance for tracking, not
    /// obstacle), and the robot's uncertainty model.
    pub fn planner_config(&self, base: &PlannerConfig) -> PlannerConfig {
        let mut cfg = base.clone();
        let v = self.params.controller.cruise_speed;
        cfg.step_time = base.step_time * base.max_speed / v;
        cfg.max_speed = v;
        cfg.inflation = base.inflation + self.body_radius() + self.params.controller.tracking_margin;
        cfg.collision_inflation = Some(base.collision_inflation.unwrap_or(base.inflation) + self.body_radius());
        cfg.uncertainty.sigma_scan = self.params.planner.sigma_scan;
        cfg.uncertainty.sigma_rate = self.params.planner.sigma_rate;
        // The robot's own ground has no start-up jump (its σ_scan is its line's intercept);
        // other grounds' come from its `[ground_drift]` (`planner_config_for`).
        cfg.uncertainty.sigma_start = 0.0;
        // Likewise its direction-aware table: the robot's, or none.
        cfg.path_frame = self.params.planner.path_frame_model();
        // A world file's σ by ground belongs to its own σ model, which the robot's replaces
        // (the robot's own by ground comes from its `[ground_drift]`: `planner_config_for`).
        cfg.ground_rates = None;
        cfg
    }

    /// [`Robot::planner_config`] on `world`'s ground: with a `[ground_drift]` table, σ
    /// grows at each ground's calibrated rate (`GroundRates`: the base ground's and each
    /// terrain patch's, at the world's gravity), the MILP's σ_rate is the largest of them,
    /// σ_start is the largest of theirs, and the speed is capped at 90 % of the slowest ground's top speed.
    pub fn planner_config_for(&self, world: &bliss_planner::World) -> PlannerConfig {
        let mut cfg = self.planner_config(&world.planner);
        // On a ground where the drive cannot reach the cruise speed as the odometry sees it
        // (the table's slip there), plans go at 90 % of the slowest ground's top speed,
        // one step still covering the same distance.
        let d = &self.params.drive;
        let thread = d.max_screw_rate * d.lead / std::f64::consts::TAU * d.efficiency;
        let top = self
            .odometry_by_ground(world)
            .iter()
            .map(|o| o.ground_speed(thread, 0.0))
            .fold(f64::INFINITY, f64::min);
        if 0.9 * top < cfg.max_speed && top > 0.0 {
            let v = 0.9 * top;
            cfg.step_time *= cfg.max_speed / v;
            cfg.max_speed = v;
        }
        if let Some(start) = self.ground_sigma_start(world) {
            cfg.uncertainty.sigma_start = start;
        }
        if let Some(rates) = self.ground_rates(world) {
            cfg.uncertainty.sigma_rate = rates.largest();
            // One rate everywhere: the plain model says the same.
            if rates.patches.iter().any(|&r| r != rates.base) {
                cfg.ground_rates = Some(rates);
            }
        }
        cfg
    }

    /// The `[ground_drift]` entry of `world`'s base ground (index 0) and of each terrain
    /// patch (index i + 1), at the world's gravity (None without a table).
    fn grounds_of(&self, world: &bliss_planner::World) -> Option<Vec<ground_drift::GroundCalibration>> {
        let table = self.params.ground_drift.as_ref()?;
        let g = world.gravity;
        Some(
            std::iter::once(table.at(world.ground_friction, 1.0, g))
                .chain(world.terrain.patches.iter().map(|p| table.at(p.friction, p.traction, g)))
                .collect(),
        )
    }

    /// The largest σ_start of `world`'s base ground and terrain patches (None without a
    /// `[ground_drift]` table). One value for the whole world: the jump is made on the
    /// ground where the robot starts off after a scan, which the plan decides.
    pub fn ground_sigma_start(&self, world: &bliss_planner::World) -> Option<f64> {
        Some(self.grounds_of(world)?.iter().map(|c| c.sigma_start).fold(0.0, f64::max))
    }

    /// σ_rate on `world`'s base ground and on each of its terrain patches (None without a
    /// `[ground_drift]` table).
    pub fn ground_rates(&self, world: &bliss_planner::World) -> Option<bliss_planner::GroundRates> {
        let grounds = self.grounds_of(world)?;
        Some(bliss_planner::GroundRates {
            base: grounds[0].sigma_rate,
            patches: grounds[1..].iter().map(|c| c.sigma_rate).collect(),
        })
    }

    /// The odometry's parameters on `world`'s base ground (index 0) and on each terrain
    /// patch (index i + 1): the ground's slip model from `[ground_drift]`, or the robot's
    /// own everywhere without one.
    pub fn odometry_by_ground(&self, world: &bliss_planner::World) -> Vec<params::OdometryParams> {
        let own = &self.params.odometry;
        match self.grounds_of(world) {
            Some(grounds) => grounds.iter().map(|c| c.odometry(own)).collect(),
            None => vec![own.clone(); world.terrain.patches.len() + 1],
        }
    }
}

#[cfg(test)]
mod tests;
