//! Where the full body's odometry drift comes from: the calibration legs rerun with each
//! random input of the episode ([`NoiseSource`]) switched off in turn, and with all of them
//! off, which leaves what the physics and the legs' own paths add. Every source has its own
//! random stream, so switching one off leaves the others' draws as they were: the legs
//! differ only in that source. A source's share is the drop in the between-leg variance
//! (along² + cross² of the legs' spread) when it alone is off; the bias (the legs' mean
//! error) is reported beside it.

use std::sync::Arc;

use serde::Serialize;

use crate::experiments::calibrate::{run_calibration, Calibration, CalibrationSpec};
use crate::experiments::convergence::ConvergenceError;
use crate::plants::full_body::noise::{NoiseMask, NoiseSource};
use crate::robot::Robot;

/// The between-leg variance (sd_along² + sd_cross²) and the squared bias (mean_along² +
/// mean_cross²) at the bins nearest `times`, m².
fn spread_at(c: &Calibration, times: &[f64]) -> Vec<(f64, f64)> {
    times
        .iter()
        .map(|&t| {
            c.bins
                .iter()
                .min_by(|a, b| (a.time - t).abs().total_cmp(&(b.time - t).abs()))
                .map_or((f64::NAN, f64::NAN), |b| {
                    (
                        b.sd_along * b.sd_along + b.sd_cross * b.sd_cross,
                        b.mean_along * b.mean_along + b.mean_cross * b.mean_cross,
                    )
                })
        })
        .collect()
}

/// One ablation row.
#[derive(Debug, Clone, Serialize)]
pub struct AblationRow {
    /// What was switched off ("none", a source, or "all random inputs").
    pub off: String,
    /// Between-leg standard deviation of the position error, √(sd_along² + sd_cross²), at
    /// each time, m.
    pub spread: Vec<f64>,
    /// The legs' mean error, √(mean_along² + mean_cross²), at each time, m.
    pub bias: Vec<f64>,
    /// Share of the all-on between-leg variance that this row removes, per time (for the
    /// all-off row: 1 − what is left to the physics and the paths).
    pub share: Vec<f64>,
    /// Legs left out because their physics went unstable (`Calibration::unstable`).
    pub unstable_legs: usize,
}

/// The ablation at `times` (s since the scan; the legs must be at least that long), on
/// `robot` as it is (calibrate it first).
pub fn drift_ablation(
    robot: &Robot,
    spec: &CalibrationSpec,
    times: &[f64],
) -> Result<Vec<AblationRow>, ConvergenceError> {
    let robot = Arc::new(robot.clone());
    let run = |off: &[NoiseSource]| -> Result<(Vec<(f64, f64)>, usize), ConvergenceError> {
        let spec = CalibrationSpec {
            noise: NoiseMask::without(off),
            ..spec.clone()
        };
        let c = run_calibration(robot.clone(), &spec)?;
        Ok((spread_at(&c, times), c.unstable.len()))
    };
    let row = |off: String, stats: &[(f64, f64)], all_on: &[(f64, f64)], unstable_legs: usize| AblationRow {
        off,
        spread: stats.iter().map(|s| s.0.sqrt()).collect(),
        bias: stats.iter().map(|s| s.1.sqrt()).collect(),
        share: stats.iter().zip(all_on).map(|(s, a)| 1.0 - s.0 / a.0).collect(),
        unstable_legs,
    };
    let (all_on, unstable) = run(&[])?;
    let mut rows = vec![row("none".into(), &all_on, &all_on, unstable)];
    for s in NoiseSource::FULL_BODY {
        let (stats, unstable) = run(&[s])?;
        rows.push(row(s.label().into(), &stats, &all_on, unstable));
    }
    let (stats, unstable) = run(&NoiseSource::FULL_BODY)?;
    rows.push(row(
        "all random inputs (physics and paths left)".into(),
        &stats,
        &all_on,
        unstable,
    ));
    Ok(rows)
}

/// The ablation table.
pub fn ablation_table(rows: &[AblationRow], times: &[f64]) -> String {
    use std::fmt::Write as _;
    let mut s = format!("{:<44}", "switched off");
    for t in times {
        let _ = write!(s, "  spread@{t:.0}s [m]  share  bias [m]");
    }
    s.push('\n');
    for r in rows {
        let _ = write!(s, "{:<44}", r.off);
        for ((spread, share), bias) in r.spread.iter().zip(&r.share).zip(&r.bias) {
            let _ = write!(s, "  {spread:>14.3} {:>5.0} % {bias:>9.3}", 100.0 * share);
        }
        if r.unstable_legs > 0 {
            let _ = write!(s, "  ({} unstable legs left out)", r.unstable_legs);
        }
        s.push('\n');
    }
    s.push_str(
        "share: the part of the between-leg variance (sd_along² + sd_cross²) that goes when the source alone is off\n",
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_source_is_switched_off_alone_and_all_off_leaves_less_spread() {
        let robot = crate::plants::full_body::tests::eels();
        let spec = CalibrationSpec {
            legs: 6,
            leg_time: 20.0,
            turn_sigma: 0.1,
            seed: 1,
            ..Default::default()
        };
        let rows = drift_ablation(&robot, &spec, &[20.0]).unwrap();
        assert_eq!(rows.len(), NoiseSource::FULL_BODY.len() + 2);
        let (all_on, all_off) = (rows[0].spread[0], rows.last().unwrap().spread[0]);
        assert!(all_off < all_on, "all sources off {all_off} m vs on {all_on} m");
        let gyro_bias = rows.iter().find(|r| r.off == "gyro bias").unwrap();
        assert!(
            gyro_bias.share[0] > 0.0,
            "the gyro bias spreads the legs: {gyro_bias:?}"
        );
        assert_eq!(ablation_table(&rows, &[20.0]).lines().count(), rows.len() + 2);
    }
}
