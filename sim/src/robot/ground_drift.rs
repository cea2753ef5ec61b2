//! The robot's drift by ground: on a grid of grounds (Coulomb friction × screw-traction
//! factor × gravity), the odometry's slip model and the planner's σ_rate and σ_start there, calibrated
//! by `sim calibrate --grounds` and stored in the robot file as `[ground_drift]`.
//!
//! A ground between the grid's points gets the multilinear interpolation of its corners
//! (in friction, traction and 1/gravity: the drive's
//! slip grows with the ratio of the forces it must make, inertial ones included, to its
//! grip, which scales with g); one outside the grid's box gets the box's
//! nearest point (no extrapolation). A world's ground reaches the robot this way: the
//! odometry inverts the slip model of the ground it believes it is on (the map's patch at
//! its estimate), and the planner's σ grows by the rate of each patch a plan crosses
//! (`bliss_planner::GroundRates`).

use serde::{Deserialize, Serialize};

use crate::robot::error::RobotErrorKind;
use crate::robot::params::OdometryParams;

/// What was calibrated on one ground.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroundCalibration {
    /// The slip model's terms there (`odometry.speed_factor`, `load_slip`,
    /// `curvature_slip`, `crab`).
    pub speed_factor: f64,
    pub load_slip: f64,
    pub curvature_slip: f64,
    pub crab: f64,
    /// σ_rate of the planner's model there, m/s.
    pub sigma_rate: f64,
    /// σ_start of the planner's model there (`bliss_planner::UncertaintyModel::sigma_start`),
    /// m: how far the calibration line's intercept lies above the robot's σ_scan, the error
    /// a drive makes as it starts off and that does not grow (large at low gravity). 0 when
    /// absent.
    #[serde(default)]
    pub sigma_start: f64,
    /// The odometry's lag there (`odometry.lag`), s. 0 when absent.
    #[serde(default)]
    pub lag: f64,
}

impl GroundCalibration {
    /// The entry of a ground whose odometry is `odometry` (its slip model and lag) and
    /// whose planner's model grows by `sigma_rate` (m/s) after a jump of `sigma_start` (m).
    pub fn of(odometry: &OdometryParams, sigma_rate: f64, sigma_start: f64) -> Self {
        Self {
            speed_factor: odometry.speed_factor,
            load_slip: odometry.load_slip,
            curvature_slip: odometry.curvature_slip,
            crab: odometry.crab,
            sigma_rate,
            sigma_start,
            lag: odometry.lag,
        }
    }

    fn lerp(a: &Self, b: &Self, w: f64) -> Self {
        let m = |x: f64, y: f64| x + w * (y - x);
        Self {
            speed_factor: m(a.speed_factor, b.speed_factor),
            load_slip: m(a.load_slip, b.load_slip),
            curvature_slip: m(a.curvature_slip, b.curvature_slip),
            crab: m(a.crab, b.crab),
            sigma_rate: m(a.sigma_rate, b.sigma_rate),
            sigma_start: m(a.sigma_start, b.sigma_start),
            lag: m(a.lag, b.lag),
        }
    }

    /// `odometry` with this ground's slip model.
    pub fn odometry(&self, odometry: &OdometryParams) -> OdometryParams {
        OdometryParams {
            speed_factor: self.speed_factor,
            load_slip: self.load_slip,
            curvature_slip: self.curvature_slip,
            crab: self.crab,
            lag: self.lag,
            ..odometry.clone()
        }
    }
}

/// The grid of calibrated grounds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroundDrift {
    /// Coulomb friction of the grid's grounds, increasing.
    pub frictions: Vec<f64>,
    /// Screw-traction factors (a terrain patch's `traction`; 1 off patches), increasing.
    pub tractions: Vec<f64>,
    /// Gravities, m/s², increasing.
    pub gravities: Vec<f64>,
    /// One per grid ground, friction slowest and gravity fastest:
    /// index (i_friction · tractions + i_traction) · gravities + i_gravity.
    pub grounds: Vec<GroundCalibration>,
}

/// Whether a ground is the one a robot file's own `[odometry]` and `[planner]` are
/// calibrated on (Earth's ice: the default friction, traction 1, Earth's gravity).
pub fn is_own_ground(friction: f64, traction: f64, gravity: f64) -> bool {
    use bliss_planner::world::{DEFAULT_GRAVITY, DEFAULT_GROUND_FRICTION};
    friction == DEFAULT_GROUND_FRICTION && traction == 1.0 && gravity == DEFAULT_GRAVITY
}

impl GroundDrift {
    /// Sets the entry of the robot's own calibration ground, when the grid holds it.
    pub fn set_own_ground(&mut self, entry: GroundCalibration) {
        let grid = Self::grid(&self.frictions, &self.tractions, &self.gravities);
        if let Some(i) = grid.iter().position(|&(f, t, g)| is_own_ground(f, t, g)) {
            if let Some(slot) = self.grounds.get_mut(i) {
                *slot = entry;
            }
        }
    }

    /// The grid's grounds as (friction, traction, gravity), in `grounds` order.
    pub fn grid(frictions: &[f64], tractions: &[f64], gravities: &[f64]) -> Vec<(f64, f64, f64)> {
        let mut out = Vec::new();
        for &f in frictions {
            for &t in tractions {
                for &g in gravities {
                    out.push((f, t, g));
                }
            }
        }
        out
    }

    /// Checks the grid's axes: each one or more finite values > 0, increasing.
    pub fn validate_axes(frictions: &[f64], tractions: &[f64], gravities: &[f64]) -> Result<(), RobotErrorKind> {
        let bad = |field, value: String, reason| Err(RobotErrorKind::Param { field, value, reason });
        for (field, axis) in [
            ("ground_drift.frictions", frictions),
            ("ground_drift.tractions", tractions),
            ("ground_drift.gravities", gravities),
        ] {
            if axis.is_empty() || axis.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
                return bad(field, format!("{axis:?}"), "must be one or more finite values > 0");
            }
            if axis.windows(2).any(|w| w[1] <= w[0]) {
                return bad(field, format!("{axis:?}"), "must be increasing");
            }
        }
        Ok(())
    }

    pub fn validate(&self) -> Result<(), RobotErrorKind> {
        let bad = |field, value: String, reason| Err(RobotErrorKind::Param { field, value, reason });
        Self::validate_axes(&self.frictions, &self.tractions, &self.gravities)?;
        let n = self.frictions.len() * self.tractions.len() * self.gravities.len();
        if self.grounds.len() != n {
            return bad(
                "ground_drift.grounds",
                self.grounds.len().to_string(),
                "must hold one entry per grid ground (frictions × tractions × gravities)",
            );
        }
        for g in &self.grounds {
            let finite = [g.speed_factor, g.load_slip, g.curvature_slip, g.crab, g.sigma_rate, g.sigma_start, g.lag]
                .iter()
                .all(|v| v.is_finite());
            if !finite || g.speed_factor <= 0.0 || g.sigma_rate <= 0.0 || g.sigma_start < 0.0 || g.lag < 0.0 {
                return bad(
                    "ground_drift.grounds",
                    format!("{g:?}"),
                    "every entry needs finite terms, speed_factor > 0, sigma_rate > 0, sigma_start ≥ 0 and lag ≥ 0",
                );
            }
        }
        Ok(())
    }

    /// The calibration at a ground (interpolated, clamped to the grid's box).
    pub fn at(&self, friction: f64, traction: f64, gravity: f64) -> GroundCalibration {
        let (nt, ng) = (self.tractions.len(), self.gravities.len());
        let (f0, wf) = bracket(&self.frictions, friction, |x| x);
        let (t0, wt) = bracket(&self.tractions, traction, |x| x);
        let (g0, wg) = bracket(&self.gravities, gravity, |g| 1.0 / g);
        let at = |i: usize, j: usize, k: usize| &self.grounds[(i * nt + j) * ng + k];
        let step = |i: usize, n: usize| (i + 1).min(n - 1);
        let (f1, t1, g1) = (step(f0, self.frictions.len()), step(t0, nt), step(g0, ng));
        let along_g = |i, j| GroundCalibration::lerp(at(i, j, g0), at(i, j, g1), wg);
        let along_t = |i| GroundCalibration::lerp(&along_g(i, t0), &along_g(i, t1), wt);
        GroundCalibration::lerp(&along_t(f0), &along_t(f1), wf)
    }
}

/// The lower grid index for `x` on increasing `axis` and the weight of the next one, in
/// the coordinate `map` (x clamped to the axis's range).
fn bracket(axis: &[f64], x: f64, map: impl Fn(f64) -> f64) -> (usize, f64) {
    let n = axis.len();
    if n == 1 || x <= axis[0] {
        return (0, 0.0);
    }
    if x >= axis[n - 1] {
        return (n - 1, 0.0);
    }
    let i = axis.windows(2).position(|w| x < w[1]).expect("x is inside the axis");
    let (a, b) = (map(axis[i]), map(axis[i + 1]));
    (i, (map(x) - a) / (b - a))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cal(speed_factor: f64, sigma_rate: f64) -> GroundCalibration {
        GroundCalibration {
            speed_factor,
            load_slip: 0.0,
            curvature_slip: 0.01,
            crab: 0.0,
            sigma_rate,
            sigma_start: 0.0,
            lag: 0.0,
        }
    }

    /// A grid whose values are affine in friction, traction and 1/gravity: the
    /// interpolation reproduces them exactly inside the box and clamps outside it.
    fn affine() -> (GroundDrift, impl Fn(f64, f64, f64) -> f64) {
        let value = |f: f64, t: f64, g: f64| 0.8 + 0.1 * f + 0.05 * t - 0.01 / g;
        let (fr, tr, gr) = (vec![0.1, 0.5], vec![0.8, 1.0, 1.2], vec![0.113, 9.81]);
        let grounds = GroundDrift::grid(&fr, &tr, &gr)
            .into_iter()
            .map(|(f, t, g)| GroundCalibration {
                sigma_start: 0.3 / g,
                lag: 0.2 / g,
                ..cal(value(f, t, g), 0.001 + 0.01 * f)
            })
            .collect();
        let drift = GroundDrift {
            frictions: fr,
            tractions: tr,
            gravities: gr,
            grounds,
        };
        (drift, value)
    }

    #[test]
    fn the_interpolation_is_exact_for_an_affine_table_and_clamps_outside() {
        let (d, value) = affine();
        d.validate().unwrap();
        for (f, t, g) in [(0.1, 1.0, 9.81), (0.3, 0.9, 1.62), (0.15, 0.8, 0.113), (0.5, 1.2, 3.0)] {
            let got = d.at(f, t, g).speed_factor;
            assert!((got - value(f, t, g)).abs() < 1e-12, "({f}, {t}, {g}): {got} vs {}", value(f, t, g));
        }
        // Outside: the box's nearest point.
        assert!((d.at(0.9, 2.0, 50.0).speed_factor - value(0.5, 1.2, 9.81)).abs() < 1e-12);
        assert!((d.at(0.01, 0.1, 0.01).speed_factor - value(0.1, 0.8, 0.113)).abs() < 1e-12);
        // σ_rate interpolates too (linear in friction here).
        assert!((d.at(0.3, 1.0, 9.81).sigma_rate - 0.004).abs() < 1e-12);
        // So does σ_start (affine in 1/g here: exact at Moon's gravity).
        assert!((d.at(0.3, 1.0, 1.62).sigma_start - 0.3 / 1.62).abs() < 1e-12);
        // And the odometry's lag, the odometry taking it.
        assert!((d.at(0.3, 1.0, 1.62).lag - 0.2 / 1.62).abs() < 1e-12);
        assert_eq!(d.at(0.3, 1.0, 1.62).odometry(&OdometryParams::default()).lag, d.at(0.3, 1.0, 1.62).lag);
    }

    #[test]
    fn a_malformed_table_is_refused() {
        let (d, _) = affine();
        let mut short = d.clone();
        short.grounds.pop();
        assert!(short.validate().is_err());
        let mut unsorted = d.clone();
        unsorted.tractions = vec![1.0, 0.8, 1.2];
        assert!(unsorted.validate().is_err());
        let mut zero = d.clone();
        zero.grounds[3].sigma_rate = 0.0;
        assert!(zero.validate().is_err());
        let mut negative = d.clone();
        negative.grounds[2].sigma_start = -0.01;
        assert!(negative.validate().is_err());
        let mut backwards = d.clone();
        backwards.grounds[1].lag = -0.5;
        assert!(backwards.validate().is_err());
        let one = GroundDrift {
            frictions: vec![0.1],
            tractions: vec![1.0],
            gravities: vec![9.81],
            grounds: vec![cal(0.9, 0.004)],
        };
        one.validate().unwrap();
        assert_eq!(one.at(0.4, 0.7, 1.0), cal(0.9, 0.004));
    }
}
