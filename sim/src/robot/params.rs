//! The robot parameter file (`robots/<name>.toml`): which URDF, at what scale, and the
//! drive, motor, odometry, scan, controller and physics parameters that URDF cannot hold.
//!
//! Every field is optional; the defaults below are the documented values for the
//! half-scale EELS of `robots/eels.toml` (see robots/README.md for where they come from).
//! Units SI; robot frame x forward (towards the head), z up.

use serde::{Deserialize, Serialize};

use super::error::RobotErrorKind;

/// Everything about the robot that is not in its URDF.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotParams {
    /// Name in reports. Default: the URDF's robot name.
    pub name: Option<String>,
    /// URDF file, relative to the parameter file. Default `eels.urdf`.
    pub urdf: String,
    /// Geometric scale applied to the URDF: lengths × s, masses × s³, inertias × s⁵,
    /// joint efforts × s⁴. Default 0.5 (the URDF is 4.32 m long; the paper's maps are 10 m).
    pub scale: f64,
    /// URDF link whose frame is the scan sensor. Default `scan_sensor`.
    pub sensor_link: String,
    pub drive: DriveParams,
    pub motors: MotorParams,
    pub odometry: OdometryParams,
    pub scan: ScanParams,
    pub controller: ControllerParams,
    pub planner: PlannerModel,
    pub physics: PhysicsParams,
    /// The odometry's slip model and the planner's σ_rate by ground (`sim calibrate
    /// --grounds`). Default none: `odometry` and `planner` on every ground.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ground_drift: Option<crate::robot::ground_drift::GroundDrift>,
}

impl Default for RobotParams {
    fn default() -> Self {
        Self {
            name: None,
            urdf: "eels.urdf".into(),
            scale: 0.5,
            sensor_link: "scan_sensor".into(),
            drive: DriveParams::default(),
            motors: MotorParams::default(),
            odometry: OdometryParams::default(),
            scan: ScanParams::default(),
            controller: ControllerParams::default(),
            planner: PlannerModel::default(),
            physics: PhysicsParams::default(),
            ground_drift: None,
        }
    }
}

/// Screw drive of one segment (the model is in `full_body::drive`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DriveParams {
    /// Thread lead: axial travel per screw revolution without slip, m. Default 0.06.
    pub lead: f64,
    /// Largest screw rate, rad/s. Default 50 (≈ 0.48 m/s of thread speed).
    pub max_screw_rate: f64,
    /// Fraction of the thread speed the screw carries into the ground on nominal ice.
    /// Default 0.9.
    pub efficiency: f64,
    /// Relative spread of the efficiency between episodes, 1σ: what stays unknown of the
    /// ground after the odometry's slip calibration. Default 0.01. Small on purpose: a
    /// robot calibrates its slip on its ground, and ground that differs from place to
    /// place belongs in the world file (`[terrain]` patches, slope, heightfield), where
    /// the drift then comes from where the robot drives; at the former 0.05 this one
    /// number per episode was half of the squared drift on flat ice.
    pub efficiency_spread: f64,
    /// Shear deformation modulus K of the ground in the Janosi–Hanamoto law (the shear
    /// displacement at which the ground reaches 63 % of its strength), m. Default 0.04
    /// (**assumed**: no measured K for ice or snow was found; terramechanics codes use
    /// 0.02–0.04 m for snow, and "a few mm or cm" in general).
    pub shear_modulus: f64,
    /// Floor of the slip ratio's denominator, m/s: the law's slip ratio is
    /// (ground speed − v) / max(ground speed, this). Default 0.3 (about the ground speed
    /// at cruise; a numerical choice that bounds the law's stiffness, see
    /// `full_body::drive`).
    pub slip_reference_speed: f64,
    /// Lateral resistance gain: N per m/s of sideways motion, per segment. Default 45.
    pub lateral_gain: f64,
    /// A segment's screw pushes only when one of its ground contact points is within this
    /// distance of the ground (signed: ≤ 0 is touching), m. Default 0.01.
    pub contact_tolerance: f64,
    /// Traction coefficient of the threads: a segment's drive force is at most this × its
    /// ground normal force. Default 0.6 (**unsourced** estimate for screw threads biting
    /// into ice or packed snow; at Earth gravity it binds only in hard pushes, at
    /// Enceladus's 0.113 m/s² it limits every start and turn).
    pub traction: f64,
    /// Thread handedness along the body, head first: `alternating` (default: right-handed
    /// head, then left, right, …, so neighbouring screws' sideways pushes and roll torques
    /// cancel, as counter-rotating screw pairs do; **unsourced** for EELS), `right` or
    /// `left` (every screw the same: the snake crabs sideways and rolls).
    pub handedness: Handedness,
    /// Roll hold, m/s of thread speed per rad of the segment's roll off upright on the
    /// ground under it: each screw's speed is trimmed by h·(gain·roll + damping·roll
    /// rate), at most `roll_hold_limit`, so the screws' roll reaction torques hold the body
    /// upright (a straight snake of cylinders has no roll stiffness of its own, and
    /// alternating hands cancel only on average). Default 0.1 (**a design choice**, not a
    /// measured EELS gain: without it the default snake rolled over within 20 s of
    /// driving straight on ice). 0 switches the hold off.
    pub roll_hold_gain: f64,
    /// Roll hold's rate term, m/s per rad/s. Default 0.03 (a design choice, as above).
    pub roll_hold_damping: f64,
    /// Largest roll-hold trim of a screw's thread speed, m/s. Default 0.05.
    pub roll_hold_limit: f64,
}

/// Thread handedness of the screws along the body.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Handedness {
    #[default]
    Alternating,
    Right,
    Left,
}

impl Handedness {
    /// +1 for a right-handed screw on body `index` (head = 0), −1 for a left-handed one.
    pub fn sign(self, index: usize) -> f32 {
        match self {
            Handedness::Right => 1.0,
            Handedness::Left => -1.0,
            Handedness::Alternating if index.is_multiple_of(2) => 1.0,
            Handedness::Alternating => -1.0,
        }
    }
}

impl Default for DriveParams {
    fn default() -> Self {
        Self {
            lead: 0.06,
            max_screw_rate: 50.0,
            efficiency: 0.9,
            efficiency_spread: 0.01,
            shear_modulus: 0.04,
            slip_reference_speed: 0.3,
            lateral_gain: 45.0,
            contact_tolerance: 0.01,
            traction: 0.6,
            handedness: Handedness::Alternating,
            roll_hold_gain: 0.1,
            roll_hold_damping: 0.03,
            roll_hold_limit: 0.05,
        }
    }
}

/// Joint position servos (rapier force-based motors, torque capped at the URDF effort).
/// The gains follow from the effort, so they scale with the robot: stiffness =
/// effort / saturation_angle (N m/rad), damping = stiffness × damping_time (N m s/rad).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotorParams {
    /// Position error at which a servo reaches its effort limit, rad. Default 0.1.
    pub saturation_angle: f64,
    /// Damping over stiffness, s. Default 0.05.
    pub damping_time: f64,
}

impl Default for MotorParams {
    fn default() -> Self {
        Self {
            saturation_angle: 0.1,
            damping_time: 0.05,
        }
    }
}

/// Proprioceptive odometry: screw speeds × lead for speed, a yaw gyro for heading.
///
/// The slip model: at thread speed u (m/s) on a turn of curvature κ (1/m) the odometry
/// believes the ground speed is
/// `v̂ = max(0, (speed_factor − curvature_slip·|κ|)·u − load_slip)` along the heading and
/// `crab·u` to its left:
/// the screws carry a fraction of the thread speed into the ground, less in turns (the
/// segments push sideways), minus a slip speed that a steady load costs the slip law
/// (load / gain: the fraction then falls as 1/u at low speed). The controller inverts the
/// same model to command a thread speed. `sim calibrate` fits all three on blind legs.
///
/// The body's ground speed follows that steady speed with a first-order lag of time
/// constant `lag`: v̂ ← v̂ + (v_steady − v̂)·(1 − e^(−dt/lag)) each step, so the odometry
/// believes the body needs seconds to get going and coasts when the threads stop. That is
/// what a soft grip does against the body's mass: the screws' shear law pulls in
/// proportion to the slip with a gain that scales with the normal force, so the time
/// constant (mass over gain) scales with 1/g.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OdometryParams {
    /// Ground speed the odometry believes per m/s of thread speed, driving straight, before
    /// the load slip. Default 0.89988 (calibrated for robots/eels.toml on Earth's ice:
    /// robots/README.md).
    pub speed_factor: f64,
    /// Slip speed of a steady load, m/s. Default −0.00015 (calibrated).
    pub load_slip: f64,
    /// Fall of the speed factor per 1/m of curvature, m. Default 0.0148 (calibrated).
    pub curvature_slip: f64,
    /// Sideways motion per metre of thread travel, + to the left of the heading (a crab:
    /// the screws' sideways pushes do not cancel exactly along the body). Default −0.00126
    /// (calibrated).
    pub crab: f64,
    /// Gyro white noise, rad/s/√Hz. Default 0.0003 (≈ 1°/√h, a MEMS gyro).
    pub gyro_noise: f64,
    /// Gyro bias, drawn once per episode, 1σ, rad/s. Default 0.0005 (≈ 100°/h, not re-estimated in motion).
    pub gyro_bias: f64,
    /// Relative white noise on each screw-rate reading, 1σ. Default 0.02.
    pub speed_noise: f64,
    /// Time constant of the body's ground speed behind the slip model's steady speed, s.
    /// Default 0: it follows at once (on Earth's gravity the robot's is about 0.03 s, under
    /// one control step; a straight standing start at 0.113 m/s² follows a lag of about
    /// 2 s: docs/terrain-drift.md).
    pub lag: f64,
}

impl OdometryParams {
    /// The ground speed the odometry believes at thread speed `u` (m/s) on curvature
    /// `kappa` (1/m), m/s: none with the screws stopped, whatever the load slip's sign (a
    /// fit on slippery ground can give it a small negative one, which must not make a
    /// standing body creep in the estimate).
    pub fn ground_speed(&self, u: f64, kappa: f64) -> f64 {
        if u <= 0.0 {
            return 0.0;
        }
        (self.factor_at(kappa) * u - self.load_slip).max(0.0)
    }

    /// The thread speed that the odometry believes gives ground speed `v` (≥ 0) on
    /// curvature `kappa`, m/s (0 for v = 0).
    pub fn thread_speed_for(&self, v: f64, kappa: f64) -> f64 {
        if v <= 0.0 {
            return 0.0;
        }
        (v + self.load_slip) / self.factor_at(kappa)
    }

    /// speed_factor − curvature_slip·|κ|, kept at least a tenth of the straight factor and
    /// at most 1 (or the straight factor, if above it): a negative curvature slip (a fit on
    /// slippery ground where turns slip less) must not let a tight turn read more ground
    /// than the threads move.
    fn factor_at(&self, kappa: f64) -> f64 {
        (self.speed_factor - self.curvature_slip * kappa.abs())
            .clamp(0.1 * self.speed_factor, self.speed_factor.max(1.0))
    }
}

impl Default for OdometryParams {
    fn default() -> Self {
        Self {
            speed_factor: 0.89988,
            load_slip: -0.00015,
            curvature_slip: 0.0148,
            crab: -0.00126,
            gyro_noise: 0.0003,
            gyro_bias: 0.0005,
            speed_noise: 0.02,
            lag: 0.0,
        }
    }
}

/// The scan manoeuvre and its measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScanParams {
    /// Pitch angle of the junctions behind the head while scanning, head first, rad
    /// (positive lifts the head). Default [0.5, 0.3].
    pub raise_angles: Vec<f64>,
    /// Time to raise (and again to lower) the head, s. Default 2.
    pub raise_time: f64,
    /// Position error of the scan fix, 1σ per axis, m. Default 0.02.
    pub position_sigma: f64,
    /// Heading error of the scan fix, 1σ, rad. Default 0.01.
    pub heading_sigma: f64,
    /// Step the physics through the whole hold instead of only raise and lower. The robot
    /// stands still under its servos while it holds, so this costs time and changes
    /// nothing measurable. Default false.
    pub simulate_hold: bool,
    /// A scan starts once the odometry believes the body moves slower than this, m/s: with
    /// a lag it coasts for seconds after the threads stop, and the robot stands for up to
    /// ten lags before it raises its head (the fix is then of a body at rest, and the plan
    /// after it starts from rest). Default 0.002.
    pub rest_speed: f64,
}

impl Default for ScanParams {
    fn default() -> Self {
        Self {
            raise_angles: vec![0.5, 0.3],
            raise_time: 2.0,
            position_sigma: 0.02,
            heading_sigma: 0.01,
            simulate_hold: false,
            rest_speed: 0.002,
        }
    }
}

/// Short-range tracking controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerParams {
    /// Pure-pursuit look-ahead along the plan, m. Default 0.4.
    pub lookahead: f64,
    /// Cruise speed the planner may assume, m/s. Default 0.25.
    pub cruise_speed: f64,
    /// Extra clearance the planner keeps for tracking error and the body's sweep, m
    /// (added to the body radius). Default 0.05.
    pub tracking_margin: f64,
    /// Share of the screws' grip the controller asks of the body for speeding up, slowing
    /// down and turning, in (0, 1]. Default 0.5. The grip gives the body at most
    /// a = `drive.traction` × g (g the gravity across the ground): the commanded speed
    /// changes by at most `grip_use` · a per second, on a turn of curvature κ it is at most
    /// √(`grip_use` · a / κ), and d metres before the end of the known path (the next
    /// scan) at most √(2 · `grip_use` · a · d). At Earth's gravity this binds only while a
    /// move gets going (0.1 s) and in the last centimetre before a scan; at Enceladus's it
    /// keeps the light body from skidding through turns and the odometry from counting
    /// thread speed the body cannot reach.
    pub grip_use: f64,
    /// How the head steers along the plan: `pure-pursuit` (default: the arc to the point
    /// `lookahead` ahead) or `mpc` (curvatures over the next 0.96 m chosen on Clarabel to
    /// stay on the path within the yaw limit, `full_body::mpc`).
    pub steering: Steering,
}

/// The head's steering law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Steering {
    #[default]
    PurePursuit,
    Mpc,
}

impl Default for ControllerParams {
    fn default() -> Self {
        Self {
            lookahead: 0.4,
            cruise_speed: 0.25,
            tracking_margin: 0.05,
            grip_use: 0.5,
            steering: Steering::PurePursuit,
        }
    }
}

/// The uncertainty model the planner uses for this robot: σ(t) = sigma_scan + sigma_rate·t.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerModel {
    /// σ right after a scan, m. Default 0.02 (the scan fix).
    pub sigma_scan: f64,
    /// Growth of σ per second of blind motion, m/s. Default 0.015 (a first estimate; `sim calibrate` fits it).
    pub sigma_rate: f64,
    /// σ along and across the direction of travel by time since the scan, on a straight
    /// path on the robot's own ground (`sim calibrate --write` writes it): the plan's
    /// collision probability and the refinement use it along the plan's directions
    /// (`bliss_planner::PathFrameModel`, its reference rate `sigma_rate`); the MILP keeps
    /// the isotropic σ above. Default none (isotropic everywhere).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path_frame: Option<PathFrameTable>,
}

impl Default for PlannerModel {
    fn default() -> Self {
        Self {
            sigma_scan: 0.02,
            sigma_rate: 0.015,
            path_frame: None,
        }
    }
}

/// RMS position error along and across the path at times since the scan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathFrameTable {
    /// s, from 0, increasing.
    pub times: Vec<f64>,
    /// m, non-decreasing.
    pub along: Vec<f64>,
    /// m, non-decreasing.
    pub cross: Vec<f64>,
}

impl PlannerModel {
    /// The planner's direction-aware model of this robot, if it has a table.
    pub fn path_frame_model(&self) -> Option<bliss_planner::PathFrameModel> {
        self.path_frame.as_ref().map(|t| bliss_planner::PathFrameModel {
            times: t.times.clone(),
            along: t.along.clone(),
            cross: t.cross.clone(),
            reference_rate: self.sigma_rate,
        })
    }
}

/// rapier3d integration settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PhysicsParams {
    /// Time step, s. Default 0.02 (the drive forces, servo targets and controller are
    /// updated once per step; rapier's narrow phase runs once per step).
    pub dt: f64,
    /// Solver iterations (TGS substeps) per step. Default 4. The substep, dt / iterations,
    /// decides more than the drift statistics show (`sim physics-convergence`, README): at
    /// 5 ms a snake driving straight at Earth's gravity rolls about 0.4 rad in 30 s (0.003
    /// rad at 0.6 ms), while its drift statistics agree within 7 % with 1.25 ms substeps at
    /// both Earth's and Enceladus's gravity. dt = 0.02 s with 4 runs about 1.3 times as fast
    /// as dt = 0.01 s with 2, with the same substep.
    pub solver_iterations: usize,
    /// Minimum body-to-obstacle clearance is evaluated every this many steps. Default 5.
    pub clearance_every: usize,
    /// MCAP pose messages per second. Default 20.
    pub log_rate: f64,
}

impl Default for PhysicsParams {
    fn default() -> Self {
        Self {
            dt: 0.02,
            solver_iterations: 4,
            clearance_every: 5,
            log_rate: 20.0,
        }
    }
}

impl RobotParams {
    /// Checks every parameter's range.
    pub fn validate(&self) -> Result<(), RobotErrorKind> {
        fn check(field: &'static str, v: f64, ok: bool, reason: &'static str) -> Result<(), RobotErrorKind> {
            if v.is_finite() && ok {
                Ok(())
            } else {
                Err(RobotErrorKind::Param {
                    field,
                    value: v.to_string(),
                    reason,
                })
            }
        }
        if let Some(g) = &self.ground_drift {
            g.validate()?;
        }
        let pos = "must be > 0";
        let nonneg = "must be >= 0";
        let d = &self.drive;
        check("scale", self.scale, self.scale > 0.0, pos)?;
        check("drive.lead", d.lead, d.lead > 0.0, pos)?;
        check("drive.max_screw_rate", d.max_screw_rate, d.max_screw_rate > 0.0, pos)?;
        check(
            "drive.efficiency",
            d.efficiency,
            d.efficiency > 0.0 && d.efficiency <= 1.0,
            "must be in (0, 1]",
        )?;
        check(
            "drive.efficiency_spread",
            d.efficiency_spread,
            (0.0..0.5).contains(&d.efficiency_spread),
            "must be in [0, 0.5)",
        )?;
        check("drive.shear_modulus", d.shear_modulus, d.shear_modulus > 0.0, pos)?;
        check(
            "drive.slip_reference_speed",
            d.slip_reference_speed,
            d.slip_reference_speed > 0.0,
            pos,
        )?;
        check("drive.lateral_gain", d.lateral_gain, d.lateral_gain >= 0.0, nonneg)?;
        check("drive.roll_hold_gain", d.roll_hold_gain, d.roll_hold_gain >= 0.0, nonneg)?;
        check("drive.roll_hold_damping", d.roll_hold_damping, d.roll_hold_damping >= 0.0, nonneg)?;
        check("drive.roll_hold_limit", d.roll_hold_limit, d.roll_hold_limit >= 0.0, nonneg)?;
        check(
            "drive.contact_tolerance",
            d.contact_tolerance,
            d.contact_tolerance >= 0.0,
            nonneg,
        )?;
        check(
            "drive.traction",
            d.traction,
            d.traction > 0.0 && d.traction <= 100.0,
            "must be in (0, 100]",
        )?;
        let m = &self.motors;
        check(
            "motors.saturation_angle",
            m.saturation_angle,
            m.saturation_angle > 0.0,
            pos,
        )?;
        check("motors.damping_time", m.damping_time, m.damping_time >= 0.0, nonneg)?;
        let o = &self.odometry;
        check("odometry.speed_factor", o.speed_factor, o.speed_factor > 0.0, pos)?;
        check(
            "odometry.load_slip",
            o.load_slip,
            o.load_slip.abs() < 0.5,
            "must be within ±0.5 m/s",
        )?;
        check("odometry.crab", o.crab, o.crab.abs() < 0.5, "must be within ±0.5")?;
        check(
            "odometry.curvature_slip",
            o.curvature_slip,
            o.curvature_slip.abs() < 10.0,
            "must be within ±10 m",
        )?;
        check("odometry.gyro_noise", o.gyro_noise, o.gyro_noise >= 0.0, nonneg)?;
        check("odometry.gyro_bias", o.gyro_bias, o.gyro_bias >= 0.0, nonneg)?;
        check("odometry.speed_noise", o.speed_noise, o.speed_noise >= 0.0, nonneg)?;
        check("odometry.lag", o.lag, o.lag >= 0.0, nonneg)?;
        let s = &self.scan;
        for &a in &s.raise_angles {
            check(
                "scan.raise_angles",
                a,
                a.abs() < std::f64::consts::FRAC_PI_2,
                "must be within ±π/2 rad",
            )?;
        }
        check("scan.raise_time", s.raise_time, s.raise_time > 0.0, pos)?;
        check("scan.position_sigma", s.position_sigma, s.position_sigma >= 0.0, nonneg)?;
        check("scan.heading_sigma", s.heading_sigma, s.heading_sigma >= 0.0, nonneg)?;
        check("scan.rest_speed", s.rest_speed, s.rest_speed >= 0.0, nonneg)?;
        let c = &self.controller;
        check("controller.lookahead", c.lookahead, c.lookahead > 0.0, pos)?;
        check("controller.cruise_speed", c.cruise_speed, c.cruise_speed > 0.0, pos)?;
        check(
            "controller.tracking_margin",
            c.tracking_margin,
            c.tracking_margin >= 0.0,
            nonneg,
        )?;
        check(
            "controller.grip_use",
            c.grip_use,
            c.grip_use > 0.0 && c.grip_use <= 1.0,
            "must be in (0, 1]",
        )?;
        let top_speed = o.ground_speed(d.max_screw_rate * d.lead / std::f64::consts::TAU * d.efficiency, 0.0);
        check(
            "controller.cruise_speed",
            c.cruise_speed,
            c.cruise_speed < top_speed,
            "must be below the drive's top speed as the odometry sees it (its slip model at max_screw_rate × lead / 2π × efficiency)",
        )?;
        let p = &self.planner;
        check("planner.sigma_scan", p.sigma_scan, p.sigma_scan > 0.0, pos)?;
        check("planner.sigma_rate", p.sigma_rate, p.sigma_rate > 0.0, pos)?;
        if let Some(Err(e)) = p.path_frame_model().map(|m| m.validate()) {
            return Err(RobotErrorKind::Param {
                field: "planner.path_frame",
                value: e.to_string(),
                reason: "must be a table of times from 0 s, increasing, with non-decreasing σ along and across",
            });
        }
        let ph = &self.physics;
        check(
            "physics.dt",
            ph.dt,
            ph.dt > 0.0 && ph.dt <= 0.05,
            "must be in (0, 0.05] s",
        )?;
        if ph.solver_iterations == 0 || ph.clearance_every == 0 {
            return Err(RobotErrorKind::Param {
                field: "physics.solver_iterations / physics.clearance_every",
                value: "0".into(),
                reason: "must be >= 1",
            });
        }
        check("physics.log_rate", ph.log_rate, ph.log_rate > 0.0, pos)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        RobotParams::default().validate().unwrap();
    }

    /// A negative load slip (fitted on slippery ground) adds speed while the screws turn,
    /// but a stopped screw reads no motion (it made a standing body creep in the estimate,
    /// and the follow-the-leader bends then wriggled it at low gravity).
    #[test]
    fn stopped_screws_read_no_motion_whatever_the_load_slip() {
        let o = OdometryParams { load_slip: -0.004, ..OdometryParams::default() };
        assert_eq!(o.ground_speed(0.0, 0.0), 0.0);
        assert!((o.ground_speed(0.2, 0.0) - (o.speed_factor * 0.2 + 0.004)).abs() < 1e-12);
        assert_eq!(o.thread_speed_for(0.0, 0.0), 0.0);
        let v = 0.15;
        assert!((o.ground_speed(o.thread_speed_for(v, 0.3), 0.3) - v).abs() < 1e-12);
    }

    #[test]
    fn out_of_range_parameters_name_their_field() {
        let mut p = RobotParams::default();
        p.drive.efficiency = 1.5;
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("drive.efficiency"), "{e}");
        let mut p = RobotParams::default();
        p.controller.cruise_speed = 5.0;
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("top speed"), "{e}");
        for bad in [0.0, 1.5, f64::NAN] {
            let mut p = RobotParams::default();
            p.controller.grip_use = bad;
            let e = p.validate().unwrap_err().to_string();
            assert!(e.contains("controller.grip_use"), "{bad}: {e}");
        }
    }
}
