//! The odometry's slip calibration, as a robot team does it: drive blind legs, compare the
//! distance the screws were asked for with the distance the head truly covered (the
//! ground truth a total station or a motion-capture hall gives), fit the odometry's slip
//! model to it, and drive the legs again with the fitted model until the legs' mean error
//! is small against their spread.
//!
//! The model (`OdometryParams`): v = (speed_factor − curvature_slip·|κ|)·u − load_slip,
//! linear in its three parameters, so over each plan step of every leg
//! D = speed_factor·U − curvature_slip·K − load_slip·T with U = ∫u dt, K = ∫|κ|u dt,
//! T the time the screws turned and D the true distance ([`DriveTally`]): least squares
//! over all steps of all legs.

use std::sync::Arc;

use serde::Serialize;

use super::{run_legs, Calibration, CalibrationSpec};
use crate::experiments::convergence::ConvergenceError;
use crate::plants::full_body::DriveTally;
use crate::robot::params::OdometryParams;
use crate::robot::Robot;

/// How far the legs' mean error may stay from zero, in standard deviations of the legs'
/// spread, for the slip calibration to stop.
pub const BIAS_TOLERANCE: f64 = 0.2;
/// Most passes (drive, fit) the calibration takes.
pub const MAX_PASSES: usize = 4;

/// The slip model's parameters as fitted (`OdometryParams`' three slip fields).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SlipModel {
    pub speed_factor: f64,
    pub load_slip: f64,
    pub curvature_slip: f64,
    pub crab: f64,
}

impl SlipModel {
    pub fn of(p: &OdometryParams) -> SlipModel {
        SlipModel {
            speed_factor: p.speed_factor,
            load_slip: p.load_slip,
            curvature_slip: p.curvature_slip,
            crab: p.crab,
        }
    }

    /// Whether the two models predict ground speeds within 0.1 % of each other at cruise.
    fn close_to(self, other: SlipModel) -> bool {
        (self.speed_factor - other.speed_factor).abs() < 1e-3
            && (self.load_slip - other.load_slip).abs() < 3e-4
            && (self.curvature_slip - other.curvature_slip).abs() < 1e-3
            && (self.crab - other.crab).abs() < 1e-3
    }

    pub fn apply(self, p: &mut OdometryParams) {
        p.speed_factor = self.speed_factor;
        p.load_slip = self.load_slip;
        p.curvature_slip = self.curvature_slip;
        p.crab = self.crab;
    }
}

/// One pass: the model the legs drove with, what they showed, and the model fitted to them.
#[derive(Debug, Clone, Serialize)]
pub struct SlipPass {
    pub driven_with: SlipModel,
    /// The legs' mean signed along-track error at the end over its spread.
    pub along_bias_ratio: f64,
    pub cross_bias_ratio: f64,
    pub fitted: SlipModel,
    /// RMS of the fit's residual per plan step, m.
    pub residual_rms: f64,
    /// Plan steps fitted.
    pub windows: usize,
}

/// The passes, and the model the final legs drove with.
#[derive(Debug, Clone, Serialize)]
pub struct SlipCalibration {
    pub passes: Vec<SlipPass>,
    pub model: SlipModel,
    /// Whether the final legs' mean errors are within [`BIAS_TOLERANCE`] of their spread
    /// at every time.
    pub unbiased: bool,
}

impl SlipCalibration {
    pub fn table(&self) -> String {
        let mut s = String::from(
            "slip calibration: pass  driven with (factor, load slip m/s, curvature slip m, crab)  mean/sd at end along, cross  fitted  residual per step [m]\n",
        );
        for (i, p) in self.passes.iter().enumerate() {
            let m = |m: SlipModel| {
                format!(
                    "({:.4}, {:.4}, {:.4}, {:+.4})",
                    m.speed_factor, m.load_slip, m.curvature_slip, m.crab
                )
            };
            s.push_str(&format!(
                "{:>22} {:>4}  {:<52} {:>+6.2}, {:>+6.2}  {}  {:.4}\n",
                "",
                i + 1,
                m(p.driven_with),
                p.along_bias_ratio,
                p.cross_bias_ratio,
                m(p.fitted),
                p.residual_rms
            ));
        }
        s.push_str(&format!(
            "calibrated slip model: v = ({:.4} {} {:.4}·|κ|)·u {} {:.4} m/s along the heading, {:+.4}·u to its left ({})\n",
            self.model.speed_factor,
            if self.model.curvature_slip < 0.0 { "+" } else { "−" },
            self.model.curvature_slip.abs(),
            if self.model.load_slip < 0.0 { "+" } else { "−" },
            self.model.load_slip.abs(),
            self.model.crab,
            if self.unbiased {
                "the legs' mean error is within 0.2 of its spread at every time"
            } else {
                "the legs' mean error is still above 0.2 of its spread somewhere: more legs, or a slip the model cannot express"
            }
        ));
        s
    }
}

/// Least squares of D = a·U − c·K − b·T over the windows in which the screws turned for
/// at least half the window's length `min_time`; the curvature term (then the load term)
/// is dropped when the legs do not tell it apart (no turning, one speed).
pub fn fit_slip(windows: &[DriveTally], min_time: f64) -> Option<(SlipModel, f64, usize)> {
    let rows: Vec<([f64; 3], f64)> = windows
        .iter()
        .filter(|w| w.driving_time >= min_time && w.thread_distance > 0.0)
        .map(|w| {
            (
                [w.thread_distance, -w.driving_time, -w.curved_thread_distance],
                w.true_distance,
            )
        })
        .collect();
    if rows.is_empty() {
        return None;
    }
    // The crab: sideways distance per thread distance, through the origin.
    let (lateral, thread) = windows
        .iter()
        .filter(|w| w.driving_time >= min_time && w.thread_distance > 0.0)
        .fold((0.0, 0.0), |a, w| {
            (
                a.0 + w.true_lateral * w.thread_distance,
                a.1 + w.thread_distance * w.thread_distance,
            )
        });
    let crab = lateral / thread;
    for terms in [3usize, 2, 1] {
        if let Some(x) = least_squares(&rows, terms) {
            let model = SlipModel {
                speed_factor: x[0],
                load_slip: if terms > 1 { x[1] } else { 0.0 },
                curvature_slip: if terms > 2 { x[2] } else { 0.0 },
                crab,
            };
            let rss: f64 = rows
                .iter()
                .map(|(a, d)| {
                    let p: f64 = (0..terms).map(|j| a[j] * x[j]).sum();
                    (d - p).powi(2)
                })
                .sum();
            return Some((model, (rss / rows.len() as f64).sqrt(), rows.len()));
        }
    }
    None
}

/// The least-squares solution over the first `terms` columns (normal equations, Gaussian
/// elimination with partial pivoting); `None` when they are (nearly) dependent.
fn least_squares(rows: &[([f64; 3], f64)], terms: usize) -> Option<[f64; 3]> {
    let mut m = [[0.0f64; 4]; 3];
    for (a, d) in rows {
        for i in 0..terms {
            for j in 0..terms {
                m[i][j] += a[i] * a[j];
            }
            m[i][3] += a[i] * d;
        }
    }
    let scale = (0..terms).map(|i| m[i][i]).fold(0.0f64, f64::max);
    for col in 0..terms {
        let pivot = (col..terms).max_by(|&a, &b| m[a][col].abs().total_cmp(&m[b][col].abs()))?;
        if m[pivot][col].abs() <= 1e-9 * scale {
            return None;
        }
        m.swap(col, pivot);
        let pivot_row = m[col];
        for (r, row) in m.iter_mut().enumerate().take(terms) {
            if r != col {
                let f = row[col] / pivot_row[col];
                for (value, p) in row.iter_mut().zip(pivot_row).skip(col) {
                    *value -= f * p;
                }
            }
        }
    }
    let mut x = [0.0; 3];
    for i in 0..terms {
        x[i] = m[i][3] / m[i][i];
    }
    Some(x)
}

/// Calibrates the odometry's slip model and then its σ model: legs at speeds spread over
/// 40–100 % of cruise are driven and the slip model fitted to them; then legs at cruise are
/// driven with it (and the model refitted to all legs so far) until their mean error is
/// within [`BIAS_TOLERANCE`] of their spread, the fit stops moving, or [`MAX_PASSES`] are
/// done. Returns the robot with the calibrated odometry and the last
/// legs' calibration (its σ fits are those of the calibrated odometry).
/// A fitted model that makes no valid robot (say, a top speed below the cruise speed) is
/// the robot's error, naming the field.
pub fn calibrate_odometry(
    robot: Arc<Robot>,
    spec: &CalibrationSpec,
) -> Result<(Arc<Robot>, Calibration), ConvergenceError> {
    let min_time = 0.5 * robot.planner_config(&super::leg_world(&robot, spec)?.planner).step_time;
    let mut robot = robot;
    let mut passes = Vec::new();
    // The first fit's data: legs at speeds from 40 % to 100 % of cruise, so that the speed
    // factor and the load slip can be told apart.
    let spread = CalibrationSpec {
        vary_speed: true,
        ..spec.clone()
    };
    let mut all_windows = run_legs(robot.clone(), &spread)?.1;
    if let Some((fitted, residual_rms, n)) = fit_slip(&all_windows, min_time) {
        passes.push(SlipPass {
            driven_with: SlipModel::of(&robot.params.odometry),
            along_bias_ratio: f64::NAN,
            cross_bias_ratio: f64::NAN,
            fitted,
            residual_rms,
            windows: n,
        });
        robot = with_model(&robot, fitted)?;
    }
    loop {
        let (mut cal, windows) = run_legs(robot.clone(), spec)?;
        let driven_with = SlipModel::of(&robot.params.odometry);
        let unbiased = cal.unbiased_within(BIAS_TOLERANCE);
        let end = cal.bins.last().copied();
        // Done when the legs are unbiased, when the last fit no longer moved the model (the
        // rest is bias the model cannot express), or after MAX_PASSES.
        let settled = passes.len() > 1
            && passes
                .last()
                .is_some_and(|p: &SlipPass| p.fitted.close_to(p.driven_with));
        if (unbiased && !passes.is_empty()) || settled || passes.len() + 1 >= MAX_PASSES {
            cal.slip = Some(SlipCalibration {
                passes,
                model: driven_with,
                unbiased,
            });
            return Ok((robot, cal));
        }
        all_windows.extend(windows);
        let Some((fitted, residual_rms, n)) = fit_slip(&all_windows, min_time) else {
            cal.slip = Some(SlipCalibration {
                passes,
                model: driven_with,
                unbiased,
            });
            return Ok((robot, cal));
        };
        let ratio = |m: f64, sd: f64| if sd > 0.0 { m / sd } else { 0.0 };
        passes.push(SlipPass {
            driven_with,
            along_bias_ratio: end.map_or(f64::NAN, |b| ratio(b.mean_along, b.sd_along)),
            cross_bias_ratio: end.map_or(f64::NAN, |b| ratio(b.mean_cross, b.sd_cross)),
            fitted,
            residual_rms,
            windows: n,
        });
        robot = with_model(&robot, fitted)?;
    }
}

/// `robot` with the slip model `model` in its odometry.
fn with_model(robot: &Robot, model: SlipModel) -> Result<Arc<Robot>, ConvergenceError> {
    let mut params = robot.params.clone();
    model.apply(&mut params.odometry);
    // On a ground where the drive cannot reach the cruise speed (the fitted factor puts
    // the top speed below it: low gravity, soft ground), the legs drive at 90 % of the top
    // speed the fitted model believes instead.
    let top = params.odometry.ground_speed(crate::plants::full_body::drive::max_thread_speed(&params.drive), 0.0);
    if params.controller.cruise_speed >= top && top > 0.0 {
        params.controller.cruise_speed = 0.9 * top;
    }
    Ok(Arc::new(robot.with_params(params)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Windows made by a known model with a little noise give it back.
    #[test]
    fn the_fit_recovers_a_known_slip_model() {
        let truth = SlipModel {
            speed_factor: 0.88,
            load_slip: 0.012,
            curvature_slip: 0.05,
            crab: -0.01,
        };
        let mut windows = Vec::new();
        for i in 0..200 {
            let u = 0.15 + 0.002 * i as f64;
            let kappa = (i % 7) as f64 * 0.3;
            let t = 0.5;
            let v = (truth.speed_factor - truth.curvature_slip * kappa) * u - truth.load_slip;
            let wiggle = 1e-4 * ((i * 37 % 11) as f64 - 5.0);
            windows.push(DriveTally {
                thread_distance: u * t,
                curved_thread_distance: kappa * u * t,
                driving_time: t,
                true_distance: v * t + wiggle,
                true_lateral: -0.01 * u * t,
            });
        }
        let (m, residual, n) = fit_slip(&windows, 0.25).unwrap();
        assert_eq!(n, 200);
        assert!((m.speed_factor - 0.88).abs() < 2e-3, "{m:?}");
        assert!((m.load_slip - 0.012).abs() < 1e-3, "{m:?}");
        assert!((m.curvature_slip - 0.05).abs() < 2e-3, "{m:?}");
        assert!((m.crab + 0.01).abs() < 1e-9, "{m:?}");
        assert!(residual < 1e-3);
        // Short windows are left out; straight legs at one speed leave only the factor.
        assert!(fit_slip(&windows, 1.0).is_none());
        let straight: Vec<DriveTally> = (0..10)
            .map(|_| DriveTally {
                thread_distance: 0.15,
                curved_thread_distance: 0.0,
                driving_time: 0.5,
                true_distance: 0.12,
                true_lateral: 0.0,
            })
            .collect();
        let (m, _, _) = fit_slip(&straight, 0.25).unwrap();
        assert!((m.speed_factor - 0.8).abs() < 1e-12 && m.load_slip == 0.0 && m.curvature_slip == 0.0);
    }
}
