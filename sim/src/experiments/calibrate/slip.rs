//! The odometry's slip calibration, as a robot team does it: drive blind legs, compare the
//! distance the screws were asked for with the distance the head truly covered (the
//! ground truth a total station or a motion-capture hall gives), fit the odometry's slip
//! model to it, and drive the legs again with the fitted model until the legs' mean error
//! is small against their spread.
//!
//! The model (`OdometryParams`): v = (speed_factor − curvature_slip·|κ|)·u − load_slip,
//! linear in its three parameters, seen through a first-order lag of time constant `lag`
//! (the body's speed follows the threads' with a delay, seconds at low gravity). For a
//! given lag, over each plan step of every leg D = speed_factor·Ū − curvature_slip·K̄ −
//! load_slip·T̄, with Ū, K̄ and T̄ the integrals of u, |κ|u and 1[u > 0] through the lag (from
//! rest at the leg's start, [`DriveTally::lagged_columns`]) and D the true distance: least
//! squares over all steps of all legs, robust to the windows of a body that slid away
//! (left out beyond three robust standard deviations). The lag is the one whose least
//! squares leave the smallest residual (a grid, then a golden-section search).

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

/// The lags the fit's first look tries, s; the search then narrows between the best one's
/// neighbours. The last is the longest lag the fit can return.
pub const LAG_GRID: [f64; 12] = [0.0, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 4.0, 8.0, 15.0, 30.0];

/// The slip model's parameters as fitted (`OdometryParams`' slip fields and lag).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SlipModel {
    pub speed_factor: f64,
    pub load_slip: f64,
    pub curvature_slip: f64,
    pub crab: f64,
    /// s.
    pub lag: f64,
}

impl SlipModel {
    pub fn of(p: &OdometryParams) -> SlipModel {
        SlipModel {
            speed_factor: p.speed_factor,
            load_slip: p.load_slip,
            curvature_slip: p.curvature_slip,
            crab: p.crab,
            lag: p.lag,
        }
    }

    /// Whether the two models predict ground speeds within 0.1 % of each other at cruise
    /// and lags within 2 % (or 0.01 s).
    fn close_to(self, other: SlipModel) -> bool {
        (self.speed_factor - other.speed_factor).abs() < 1e-3
            && (self.load_slip - other.load_slip).abs() < 3e-4
            && (self.curvature_slip - other.curvature_slip).abs() < 1e-3
            && (self.crab - other.crab).abs() < 1e-3
            && (self.lag - other.lag).abs() < (0.02 * self.lag.max(other.lag)).max(0.01)
    }

    pub fn apply(self, p: &mut OdometryParams) {
        p.speed_factor = self.speed_factor;
        p.load_slip = self.load_slip;
        p.curvature_slip = self.curvature_slip;
        p.crab = self.crab;
        p.lag = self.lag;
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
            "slip calibration: pass  driven with (factor, load slip m/s, curvature slip m, crab, lag s)  mean/sd at end along, cross  fitted  residual per step [m]\n",
        );
        for (i, p) in self.passes.iter().enumerate() {
            let m = |m: SlipModel| {
                format!(
                    "({:.4}, {:.4}, {:.4}, {:+.4}, {:.3})",
                    m.speed_factor, m.load_slip, m.curvature_slip, m.crab, m.lag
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
            "calibrated slip model: v = ({:.4} {} {:.4}·|κ|)·u {} {:.4} m/s along the heading through a lag of {:.3} s, {:+.4}·u to its left ({})\n",
            self.model.speed_factor,
            if self.model.curvature_slip < 0.0 { "+" } else { "−" },
            self.model.curvature_slip.abs(),
            if self.model.load_slip < 0.0 { "+" } else { "−" },
            self.model.load_slip.abs(),
            self.model.lag,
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

/// The slip model and lag fitted to the legs' drive windows (each leg's in order, from
/// rest), over the windows in which the screws turned for at least `min_time` (half a plan
/// step); the curvature term (then the load term) is dropped when the legs do not tell it
/// apart (no turning, one speed). Outlying windows are left out ([`OUTLIER_CUT`]); the lag
/// (with `fit_lag`; otherwise 0) is the one whose fit, among those with a positive speed
/// factor, leaves the smallest mean squared residual over the best [`LAG_CRITERION_SHARE`]
/// of the windows. Returns the
/// model, the RMS residual per window kept (m) and the windows kept.
pub fn fit_slip(legs: &[Vec<DriveTally>], min_time: f64, fit_lag: bool) -> Option<(SlipModel, f64, usize)> {
    let fitted = |w: &DriveTally| w.driving_time() >= min_time && w.thread_distance() > 0.0;
    // The crab: sideways distance per thread distance, the median over the windows (a body
    // that slid away sideways must not set it).
    let mut ratios: Vec<f64> = legs
        .iter()
        .flatten()
        .filter(|w| fitted(w))
        .map(|w| w.true_lateral / w.thread_distance())
        .collect();
    if ratios.is_empty() {
        return None;
    }
    ratios.sort_by(f64::total_cmp);
    let n = ratios.len();
    let crab = if n % 2 == 1 { ratios[n / 2] } else { 0.5 * (ratios[n / 2 - 1] + ratios[n / 2]) };
    let at = |lag: f64| fit_at_lag(legs, &fitted, lag).filter(|(x, ..)| x[0] > 0.0);
    let cost = |lag: f64| at(lag).map_or(f64::INFINITY, |(_, criterion, ..)| criterion);
    let lag = if fit_lag {
        let costs: Vec<f64> = LAG_GRID.iter().map(|&l| cost(l)).collect();
        let best = (0..LAG_GRID.len()).min_by(|&a, &b| costs[a].total_cmp(&costs[b]))?;
        let lo = LAG_GRID[best.saturating_sub(1)];
        let hi = LAG_GRID[(best + 1).min(LAG_GRID.len() - 1)];
        let lag = golden_section(lo, hi, &cost);
        if cost(lag) < costs[best] {
            lag
        } else {
            LAG_GRID[best]
        }
    } else {
        0.0
    };
    let ([a, b, c], _, rms, n) = at(lag)?;
    let model = SlipModel { speed_factor: a, load_slip: b, curvature_slip: c, crab, lag };
    Some((model, rms, n))
}

/// Windows whose residual is more than this many robust standard deviations (1.4826 × the
/// median absolute residual of the windows kept) are left out and the fit repeated: at low
/// gravity a leg's body sometimes slides away (several times the thread distance in a
/// plan step), and least squares would bend the whole model to it.
pub const OUTLIER_CUT: f64 = 3.0;
/// The share of the windows, those with the smallest residuals, whose mean squared residual
/// the lag search compares (the same count at every lag, outliers or not).
pub const LAG_CRITERION_SHARE: f64 = 0.8;

/// The least squares at one lag, robust to outlying windows: ([speed_factor, load_slip,
/// curvature_slip], the lag search's criterion, the RMS residual of the windows kept, the
/// windows kept), the terms the legs cannot tell apart set to 0.
fn fit_at_lag(
    legs: &[Vec<DriveTally>],
    fitted: &dyn Fn(&DriveTally) -> bool,
    lag: f64,
) -> Option<([f64; 3], f64, f64, usize)> {
    let mut rows: Vec<([f64; 3], f64)> = Vec::new();
    for leg in legs {
        let mut state = [0.0; 3];
        for w in leg {
            let c = w.lagged_columns(lag, &mut state);
            if fitted(w) {
                rows.push(([c[0], -c[1], -c[2]], w.true_distance));
            }
        }
    }
    if rows.len() < 3 {
        return None;
    }
    // Trim until the kept set settles, at most 8 rounds, never below half the windows.
    let mut keep = vec![true; rows.len()];
    let mut round = 0;
    loop {
        let kept: Vec<([f64; 3], f64)> = rows.iter().zip(&keep).filter(|(_, &k)| k).map(|(r, _)| *r).collect();
        let x = [3usize, 2, 1].into_iter().find_map(|terms| least_squares(&kept, terms))?;
        let residuals: Vec<f64> = rows.iter().map(|(a, d)| d - (0..3).map(|j| a[j] * x[j]).sum::<f64>()).collect();
        let mut kept_abs: Vec<f64> = residuals.iter().zip(&keep).filter(|(_, &k)| k).map(|(r, _)| r.abs()).collect();
        kept_abs.sort_by(f64::total_cmp);
        let scale = 1.4826 * kept_abs[kept_abs.len() / 2];
        let next: Vec<bool> = residuals.iter().map(|r| r.abs() <= OUTLIER_CUT * scale + 1e-12).collect();
        round += 1;
        if next == keep || round >= 8 || 2 * next.iter().filter(|&&k| k).count() < rows.len() {
            let n = kept.len();
            let rms = (residuals.iter().zip(&keep).filter(|(_, &k)| k).map(|(r, _)| r * r).sum::<f64>() / n as f64).sqrt();
            let mut squares: Vec<f64> = residuals.iter().map(|r| r * r).collect();
            squares.sort_by(f64::total_cmp);
            let m = ((LAG_CRITERION_SHARE * squares.len() as f64).ceil() as usize).clamp(1, squares.len());
            let criterion = squares[..m].iter().sum::<f64>() / m as f64;
            return Some((x, criterion, rms, n));
        }
        keep = next;
    }
}

/// The minimum of `f` on [lo, hi] by golden-section search (to 0.1 % of the bracket).
fn golden_section(lo: f64, hi: f64, f: &dyn Fn(f64) -> f64) -> f64 {
    let ratio = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (lo, hi);
    let mut c = b - ratio * (b - a);
    let mut d = a + ratio * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    while (b - a) > 1e-3 * (hi - lo) && b - a > 1e-6 {
        if fc <= fd {
            b = d;
            d = c;
            fd = fc;
            c = b - ratio * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + ratio * (b - a);
            fd = f(d);
        }
    }
    0.5 * (a + b)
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
/// legs' calibration (its σ fits are those of the calibrated odometry). The legs drive
/// without the robot's `[ground_drift]` table, and the robot returned has none.
/// A fitted model that makes no valid robot (say, a top speed below the cruise speed) is
/// the robot's error, naming the field.
pub fn calibrate_odometry(
    robot: Arc<Robot>,
    spec: &CalibrationSpec,
) -> Result<(Arc<Robot>, Calibration), ConvergenceError> {
    let min_time = 0.5 * robot.planner_config(&super::leg_world(&robot, spec)?.planner).step_time;
    // The legs drive with the model being fitted, on whatever ground: the robot's
    // `[ground_drift]` table would put its entry for that ground in the odometry instead.
    let mut robot = without_ground_table(&robot)?;
    let mut passes = Vec::new();
    // The first fit's data: legs at speeds from 40 % to 100 % of cruise, so that the speed
    // factor and the load slip can be told apart.
    let spread = CalibrationSpec {
        vary_speed: true,
        ..spec.clone()
    };
    let mut all_windows = run_legs(robot.clone(), &spread)?.1;
    if let Some((fitted, residual_rms, n)) = fit_slip(&all_windows, min_time, spec.fit_lag) {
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
        let Some((fitted, residual_rms, n)) = fit_slip(&all_windows, min_time, spec.fit_lag) else {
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

/// `robot` without its `[ground_drift]` table: its `[odometry]` on every ground.
fn without_ground_table(robot: &Robot) -> Result<Arc<Robot>, ConvergenceError> {
    let mut params = robot.params.clone();
    params.ground_drift = None;
    Ok(Arc::new(robot.with_params(params)?))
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

    /// Legs driven through a known model: each leg a run of 0.5 s windows at dt 0.02 s,
    /// speeds and curvatures stepping from window to window, the true distance the model's
    /// lagged speed with a little noise.
    fn legs_of(truth: SlipModel) -> Vec<Vec<DriveTally>> {
        let dt = 0.02;
        let share = if truth.lag > 0.0 { 1.0 - (-dt / truth.lag).exp() } else { 1.0 };
        (0..8)
            .map(|leg| {
                let mut v = 0.0;
                (0..25)
                    .map(|i| {
                        let k = leg * 25 + i;
                        let u = 0.15 + 0.0015 * k as f64;
                        let kappa = (k % 7) as f64 * 0.3;
                        let steady = (truth.speed_factor - truth.curvature_slip * kappa) * u - truth.load_slip;
                        let mut w = DriveTally { dt, ..Default::default() };
                        for _ in 0..25 {
                            w.commands.push([u, kappa]);
                            v += (steady - v) * share;
                            w.true_distance += v * dt;
                        }
                        w.true_distance += 1e-4 * ((k * 37 % 11) as f64 - 5.0);
                        w.true_lateral = truth.crab * u * 0.5;
                        w
                    })
                    .collect()
            })
            .collect()
    }

    /// Windows made by a known model with a little noise give it back, its lag too; a lag
    /// of 0 is found as 0.
    #[test]
    fn the_fit_recovers_a_known_slip_model_and_lag() {
        for lag in [0.0, 0.03, 2.0] {
            let truth = SlipModel { speed_factor: 0.88, load_slip: 0.012, curvature_slip: 0.05, crab: -0.01, lag };
            let (m, residual, n) = fit_slip(&legs_of(truth), 0.25, true).unwrap();
            assert_eq!(n, 200);
            assert!((m.speed_factor - 0.88).abs() < 2e-3, "{m:?}");
            assert!((m.load_slip - 0.012).abs() < 1e-3, "{m:?}");
            assert!((m.curvature_slip - 0.05).abs() < 2e-3, "{m:?}");
            assert!((m.crab + 0.01).abs() < 1e-9, "{m:?}");
            assert!((m.lag - lag).abs() < 0.02 * lag + 0.005, "lag {lag}: {m:?}");
            assert!(residual < 1e-3, "{residual}");
        }
    }

    /// Without the lag in the fit a lagged drive's windows are fitted worse (the lag is
    /// what the search found, not an idle extra term).
    #[test]
    fn a_lagged_drive_is_fitted_worse_without_its_lag() {
        let truth = SlipModel { speed_factor: 0.88, load_slip: 0.012, curvature_slip: 0.05, crab: 0.0, lag: 2.0 };
        let legs = legs_of(truth);
        let with = fit_slip(&legs, 0.25, true).unwrap().1;
        assert_eq!(fit_slip(&legs, 0.25, false).unwrap().0.lag, 0.0, "without fit_lag the lag stays 0");
        let (_, _, without, _) = fit_at_lag(&legs, &|w: &DriveTally| w.driving_time() >= 0.25, 0.0).unwrap();
        assert!(without > 10.0 * with, "residual {without} m without the lag, {with} m with it");
    }

    /// A leg whose body slid away (three times the model's distance in each of its
    /// windows, half of it sideways) is left out, and the model of the other legs comes
    /// back, its crab too.
    #[test]
    fn a_leg_that_slid_away_is_left_out_of_the_fit() {
        let truth = SlipModel {
            speed_factor: 0.74,
            load_slip: 0.0,
            curvature_slip: 0.02,
            crab: 0.0,
            lag: 2.0,
        };
        let mut legs = legs_of(truth);
        for w in &mut legs[3] {
            w.true_distance *= 3.0;
            w.true_lateral = 0.5 * w.true_distance;
        }
        let (m, _, n) = fit_slip(&legs, 0.25, true).unwrap();
        assert!(n <= 175, "{n} windows kept of 200");
        assert!(m.crab.abs() < 1e-9, "{m:?}");
        assert!((m.speed_factor - 0.74).abs() < 5e-3, "{m:?}");
        assert!((m.lag - 2.0).abs() < 0.1, "{m:?}");
    }

    #[test]
    fn short_windows_are_left_out_and_one_speed_leaves_only_the_factor() {
        let truth = SlipModel { speed_factor: 0.88, load_slip: 0.012, curvature_slip: 0.05, crab: 0.0, lag: 0.0 };
        assert!(fit_slip(&legs_of(truth), 1.0, true).is_none());
        let straight: Vec<Vec<DriveTally>> = vec![(0..10)
            .map(|_| DriveTally { commands: vec![[0.3, 0.0]; 25], dt: 0.02, true_distance: 0.12, true_lateral: 0.0 })
            .collect()];
        let (m, _, _) = fit_slip(&straight, 0.25, true).unwrap();
        assert!((m.speed_factor - 0.8).abs() < 1e-12 && m.load_slip == 0.0 && m.curvature_slip == 0.0, "{m:?}");
        assert_eq!(m.lag, 0.0);
    }
}
