//! Where the full body's odometry drift comes from: the calibration legs rerun with each
//! modelled error source switched off in turn (the episode's terrain factor, gyro bias,
//! gyro noise, screw-rate reading noise), and with all of them off, which leaves what the
//! physics adds (slip under load and in turns, the speed factor's mismatch). Each source's
//! share is the drop in mean squared error when it alone is off.

use std::sync::Arc;

use serde::Serialize;

use crate::experiments::calibrate::{run_calibration, Calibration, CalibrationSpec};
use crate::experiments::convergence::ConvergenceError;
use crate::robot::Robot;

/// A modelled error source of the full body's odometry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DriftSource {
    /// The per-episode terrain factor on the drive efficiency (`drive.efficiency_spread`).
    TerrainFactor,
    /// The gyro bias drawn per episode (`odometry.gyro_bias`).
    GyroBias,
    /// The gyro's white noise (`odometry.gyro_noise`).
    GyroNoise,
    /// The screw-rate readings' noise (`odometry.speed_noise`).
    SpeedNoise,
}

impl DriftSource {
    pub const ALL: [DriftSource; 4] = [Self::TerrainFactor, Self::GyroBias, Self::GyroNoise, Self::SpeedNoise];

    pub fn label(self) -> &'static str {
        match self {
            Self::TerrainFactor => "terrain factor",
            Self::GyroBias => "gyro bias",
            Self::GyroNoise => "gyro noise",
            Self::SpeedNoise => "speed noise",
        }
    }
}

/// `robot` with the given sources switched off.
pub fn without(robot: &Robot, off: &[DriftSource]) -> Result<Robot, crate::robot::RobotError> {
    let mut p = robot.params.clone();
    for s in off {
        match s {
            DriftSource::TerrainFactor => p.drive.efficiency_spread = 0.0,
            DriftSource::GyroBias => p.odometry.gyro_bias = 0.0,
            DriftSource::GyroNoise => p.odometry.gyro_noise = 0.0,
            DriftSource::SpeedNoise => p.odometry.speed_noise = 0.0,
        }
    }
    let dir = robot.source.parent().unwrap_or_else(|| std::path::Path::new("."));
    Robot::from_params(p, dir, &robot.source)
}

/// RMS position error (along² + cross²)^½ at the bins nearest `times`, m.
fn rms_at(c: &Calibration, times: &[f64]) -> Vec<f64> {
    times
        .iter()
        .map(|&t| {
            c.bins
                .iter()
                .min_by(|a, b| (a.time - t).abs().total_cmp(&(b.time - t).abs()))
                .map_or(f64::NAN, |b| (b.along * b.along + b.cross * b.cross).sqrt())
        })
        .collect()
}

/// One ablation row.
#[derive(Debug, Clone, Serialize)]
pub struct AblationRow {
    /// What was switched off ("none", a source, or "all modelled sources").
    pub off: String,
    /// RMS position error at each time, m.
    pub rms: Vec<f64>,
    /// Share of the all-on mean squared error that this row removes, per time (for the
    /// all-off row: what is left is the physics').
    pub share: Vec<f64>,
    /// Legs left out because their physics went unstable (`Calibration::unstable`).
    pub unstable_legs: usize,
}

/// The ablation at `times` (s since the scan; the legs must be at least that long).
pub fn drift_ablation(
    robot: &Robot,
    spec: &CalibrationSpec,
    times: &[f64],
) -> Result<Vec<AblationRow>, ConvergenceError> {
    let run = |off: &[DriftSource]| -> Result<(Vec<f64>, usize), ConvergenceError> {
        let r = Arc::new(without(robot, off)?);
        let c = run_calibration(r, spec)?;
        Ok((rms_at(&c, times), c.unstable.len()))
    };
    let (all_on, unstable_legs) = run(&[])?;
    let share = |rms: &[f64]| -> Vec<f64> { rms.iter().zip(&all_on).map(|(r, a)| 1.0 - (r * r) / (a * a)).collect() };
    let mut rows = vec![AblationRow {
        off: "none".into(),
        rms: all_on.clone(),
        share: vec![0.0; times.len()],
        unstable_legs,
    }];
    for s in DriftSource::ALL {
        let (rms, unstable_legs) = run(&[s])?;
        rows.push(AblationRow {
            off: s.label().into(),
            share: share(&rms),
            rms,
            unstable_legs,
        });
    }
    let (rms, unstable_legs) = run(&DriftSource::ALL)?;
    rows.push(AblationRow {
        off: "all modelled sources (physics left)".into(),
        share: share(&rms),
        rms,
        unstable_legs,
    });
    Ok(rows)
}

/// The ablation table.
pub fn ablation_table(rows: &[AblationRow], times: &[f64]) -> String {
    use std::fmt::Write as _;
    let mut s = format!("{:<38}", "switched off");
    for t in times {
        let _ = write!(s, "  RMS@{t:.0}s [m]  share");
    }
    s.push('\n');
    for r in rows {
        let _ = write!(s, "{:<38}", r.off);
        for (rms, share) in r.rms.iter().zip(&r.share) {
            let _ = write!(s, "  {rms:>11.3} {:>5.0} %", 100.0 * share);
        }
        if r.unstable_legs > 0 {
            let _ = write!(s, "  ({} unstable legs left out)", r.unstable_legs);
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_source_is_switched_off_alone_and_all_off_leaves_less_drift() {
        let robot = crate::plants::full_body::tests::eels();
        let off = without(&robot, &[DriftSource::GyroBias]).unwrap();
        assert_eq!(off.params.odometry.gyro_bias, 0.0);
        assert_eq!(off.params.odometry.gyro_noise, robot.params.odometry.gyro_noise);
        assert_eq!(off.params.drive.efficiency_spread, robot.params.drive.efficiency_spread);
        let t = without(&robot, &[DriftSource::TerrainFactor]).unwrap();
        assert_eq!(t.params.drive.efficiency_spread, 0.0);
        assert_eq!(t.params.odometry.gyro_bias, robot.params.odometry.gyro_bias);
        let spec = CalibrationSpec {
            legs: 6,
            leg_time: 20.0,
            turn_sigma: 0.1,
            seed: 1,
            ..Default::default()
        };
        let rows = drift_ablation(&robot, &spec, &[20.0]).unwrap();
        assert_eq!(rows.len(), 6);
        let (all_on, all_off) = (rows[0].rms[0], rows[5].rms[0]);
        assert!(all_off < all_on, "all sources off {all_off} m vs on {all_on} m");
        assert_eq!(ablation_table(&rows, &[20.0]).lines().count(), 7);
    }
}
