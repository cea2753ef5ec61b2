//! The direction-aware error model: σ along and across the direction of travel.
//!
//! A snake's odometry errs differently along its path (a speed factor off by a little:
//! the error grows with the distance driven) and across it (a heading error: the error
//! grows faster than linearly, as the heading error itself grows). The isotropic model
//! (`UncertaintyModel`, which the MILP keeps) takes the worse of the two at every time;
//! this one keeps both.
//!
//! The error after a scan is M(t)·z with one draw z ~ N(0, I₂) per scan interval (as in the
//! isotropic model, whose M is σ(t)·I) and M a symmetric 2×2 matrix: σ_scan·I at the scan,
//! then every Move of duration Δt in direction u adds
//!
//!   ΔM = k·(Δg_along·u uᵀ + Δg_cross·n nᵀ),   n = u turned left,
//!
//! where Δg is the growth of the table's σ over the Move's time since the scan and k the
//! ground's σ_rate over the table's `reference_rate` (1 on the ground it was measured on).
//! On a straight path M is diag(σ_scan + g_along(t), σ_scan + g_cross(t)) in the path
//! frame, the table itself; after a turn the error already built keeps its direction. A
//! Move that does not move (a wait) grows both axes by the larger growth. With equal
//! growth on both axes M stays σ(t)·I whatever the path: the isotropic model exactly.
//!
//! M is linear in time within a Move, so the true path of a Move is the straight segment
//! from a + M_a·z to b + M_b·z (what the point mass with the planner's errors drives).

use serde::{Deserialize, Serialize};

use crate::error::ConfigError;
use crate::geometry::Vec2;

/// σ along and across the path by time since the scan, measured on a straight path
/// (`sim calibrate` writes it). Interpolated linearly between rows; beyond the last row
/// both axes go on at their mean rate over the table's last quarter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathFrameModel {
    /// Times since the scan, s: from 0, increasing.
    pub times: Vec<f64>,
    /// RMS error along the direction of travel at those times, m: non-decreasing.
    pub along: Vec<f64>,
    /// RMS error across it, m: non-decreasing.
    pub cross: Vec<f64>,
    /// σ_rate of the isotropic model on the ground the table was measured on, m/s: on a
    /// ground of another rate the growth scales by that rate over this one.
    pub reference_rate: f64,
}

impl PathFrameModel {
    /// Checks the table's shape and values; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let n = self.times.len();
        if n < 2 || self.along.len() != n || self.cross.len() != n {
            return Err(ConfigError::Inconsistent(format!(
                "path_frame: times, along and cross need the same length, at least 2 (got {}, {}, {})",
                n,
                self.along.len(),
                self.cross.len()
            )));
        }
        let bad = |field: &'static str, value: f64, expected: &'static str| ConfigError::OutOfRange { field, value, expected };
        if self.times[0] != 0.0 {
            return Err(bad("path_frame.times", self.times[0], "starting at 0 s"));
        }
        for w in self.times.windows(2) {
            if !(w[1].is_finite() && w[1] > w[0]) {
                return Err(bad("path_frame.times", w[1], "finite and increasing"));
            }
        }
        for (field, values) in [("path_frame.along", &self.along), ("path_frame.cross", &self.cross)] {
            if let Some(&v) = values.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
                return Err(bad(field, v, "finite and >= 0 m"));
            }
            if let Some(w) = values.windows(2).find(|w| w[1] < w[0]) {
                return Err(bad(field, w[1], "non-decreasing in time"));
            }
        }
        let r = self.reference_rate;
        if !(r.is_finite() && r > 0.0) {
            return Err(bad("path_frame.reference_rate", r, "> 0 m/s"));
        }
        Ok(())
    }

    /// Growth of σ along and across the path from the scan to `t` seconds after it on a
    /// straight path on the reference ground, m.
    pub fn growth(&self, t: f64) -> (f64, f64) {
        (
            interpolate(&self.times, &self.along, t) - self.along[0],
            interpolate(&self.times, &self.cross, t) - self.cross[0],
        )
    }

    /// ΔM of a Move with displacement `d` from `t` to `t + dt` seconds after the scan on a
    /// ground of σ_rate `rate` (module docs).
    pub fn increment(&self, d: Vec2, t: f64, dt: f64, rate: f64) -> Sym2 {
        let (a0, c0) = self.growth(t);
        let (a1, c1) = self.growth(t + dt);
        let k = rate / self.reference_rate;
        let (da, dc) = (k * (a1 - a0), k * (c1 - c0));
        let length = d.norm();
        if !(length > 1e-12) {
            return Sym2::scalar(da.max(dc));
        }
        let u = d.scale(1.0 / length);
        Sym2::outer(u).scale(da) + Sym2::outer(Vec2::new(-u.y, u.x)).scale(dc)
    }

    /// The table with both axes at the larger of the two at every time (what the isotropic
    /// model would take from it): a test's reference.
    pub fn isotropic(&self) -> PathFrameModel {
        let worse: Vec<f64> = self.along.iter().zip(&self.cross).map(|(a, c)| a.max(*c)).collect();
        PathFrameModel {
            along: worse.clone(),
            cross: worse,
            ..self.clone()
        }
    }
}

/// Piecewise-linear interpolation of (xs, ys) at x ≥ 0, continued past the last row at the
/// mean slope over the table's last quarter.
fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let n = xs.len();
    if x <= xs[0] {
        return ys[0];
    }
    if x >= xs[n - 1] {
        let from = ((3 * (n - 1)) / 4).min(n - 2);
        let slope = (ys[n - 1] - ys[from]) / (xs[n - 1] - xs[from]);
        return ys[n - 1] + slope * (x - xs[n - 1]);
    }
    let i = xs.partition_point(|&t| t <= x) - 1;
    let s = (x - xs[i]) / (xs[i + 1] - xs[i]);
    ys[i] + s * (ys[i + 1] - ys[i])
}

/// A symmetric 2×2 matrix [[xx, xy], [xy, yy]].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sym2 {
    pub xx: f64,
    pub xy: f64,
    pub yy: f64,
}

impl Sym2 {
    /// s·I.
    pub fn scalar(s: f64) -> Sym2 {
        Sym2 { xx: s, xy: 0.0, yy: s }
    }

    /// u uᵀ.
    pub fn outer(u: Vec2) -> Sym2 {
        Sym2 {
            xx: u.x * u.x,
            xy: u.x * u.y,
            yy: u.y * u.y,
        }
    }

    pub fn scale(self, s: f64) -> Sym2 {
        Sym2 {
            xx: s * self.xx,
            xy: s * self.xy,
            yy: s * self.yy,
        }
    }

    /// M·v.
    pub fn apply(self, v: Vec2) -> Vec2 {
        Vec2::new(self.xx * v.x + self.xy * v.y, self.xy * v.x + self.yy * v.y)
    }

    /// M⁻¹·v (M positive definite).
    pub fn solve(self, v: Vec2) -> Vec2 {
        let det = self.xx * self.yy - self.xy * self.xy;
        Vec2::new(self.yy * v.x - self.xy * v.y, self.xx * v.y - self.xy * v.x).scale(1.0 / det)
    }

    /// Whether M is s·I (then the isotropic formulas apply).
    pub fn is_scalar(self) -> bool {
        self.xy == 0.0 && self.xx == self.yy
    }

    /// The standard deviation of (M·z)·n for a unit `n`: |M n|.
    pub fn sigma_along(self, n: Vec2) -> f64 {
        self.apply(n).norm()
    }

    /// The smallest eigenvalue.
    pub fn smallest_eigenvalue(self) -> f64 {
        let mean = 0.5 * (self.xx + self.yy);
        let half = (0.25 * (self.xx - self.yy).powi(2) + self.xy * self.xy).sqrt();
        mean - half
    }

    /// The largest eigenvalue (the norm: M is positive semi-definite here).
    pub fn largest_eigenvalue(self) -> f64 {
        let mean = 0.5 * (self.xx + self.yy);
        let half = (0.25 * (self.xx - self.yy).powi(2) + self.xy * self.xy).sqrt();
        mean + half
    }
}

impl std::ops::Add for Sym2 {
    type Output = Sym2;
    fn add(self, o: Sym2) -> Sym2 {
        Sym2 {
            xx: self.xx + o.xx,
            xy: self.xy + o.xy,
            yy: self.yy + o.yy,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> PathFrameModel {
        PathFrameModel {
            times: vec![0.0, 10.0, 20.0, 30.0, 40.0],
            along: vec![0.02, 0.07, 0.11, 0.14, 0.16],
            cross: vec![0.02, 0.03, 0.06, 0.09, 0.14],
            reference_rate: 0.0046,
        }
    }

    #[test]
    fn a_straight_path_gives_the_table_on_each_axis() {
        let m = table();
        let u = Vec2::new(0.6, 0.8);
        let mut shape = Sym2::scalar(0.02);
        for k in 0..60 {
            shape = shape + m.increment(u.scale(0.25), 0.5 * k as f64, 0.5, 0.0046);
        }
        let n = Vec2::new(-0.8, 0.6);
        assert!((shape.sigma_along(u) - 0.14).abs() < 1e-12, "{}", shape.sigma_along(u));
        assert!((shape.sigma_along(n) - 0.09).abs() < 1e-12, "{}", shape.sigma_along(n));
    }

    #[test]
    fn equal_axes_stay_isotropic_through_turns() {
        let m = table().isotropic();
        let mut shape = Sym2::scalar(0.02);
        for k in 0..40 {
            let d = Vec2::new((k as f64).cos(), (k as f64).sin()).scale(0.3);
            shape = shape + m.increment(d, 0.5 * k as f64, 0.5, 0.0046);
        }
        assert!(shape.xy.abs() < 1e-15 && (shape.xx - shape.yy).abs() < 1e-15, "{shape:?}");
        assert!((shape.xx - 0.11).abs() < 1e-12);
    }

    #[test]
    fn a_turn_keeps_the_error_already_built() {
        let m = table();
        let mut shape = Sym2::scalar(0.02);
        for k in 0..40 {
            shape = shape + m.increment(Vec2::new(0.25, 0.0), 0.5 * k as f64, 0.5, 0.0046);
        }
        let east = shape.sigma_along(Vec2::new(1.0, 0.0));
        shape = shape + m.increment(Vec2::new(0.0, 0.25), 20.0, 0.5, 0.0046);
        // Along x (now across the path) the error grew by the cross-track growth only.
        let grown = shape.sigma_along(Vec2::new(1.0, 0.0)) - east;
        assert!((grown - (m.growth(20.5).1 - m.growth(20.0).1)).abs() < 1e-12);
    }

    #[test]
    fn the_ground_scales_the_growth_and_the_table_extrapolates() {
        let m = table();
        let twice = m.increment(Vec2::new(1.0, 0.0), 0.0, 10.0, 2.0 * 0.0046);
        assert!((twice.xx - 0.1).abs() < 1e-12 && (twice.yy - 0.02).abs() < 1e-12);
        // Past 40 s: the last quarter's slope (rows 30 and 40 s).
        assert!((m.growth(50.0).0 - (0.18 - 0.02)).abs() < 1e-12);
        assert!((m.growth(50.0).1 - (0.19 - 0.02)).abs() < 1e-12);
    }

    #[test]
    fn bad_tables_are_rejected() {
        let mut m = table();
        m.validate().unwrap();
        m.cross[2] = 0.01;
        assert!(m.validate().unwrap_err().to_string().contains("path_frame.cross"));
        let mut m = table();
        m.times[0] = 1.0;
        assert!(m.validate().is_err());
        let mut m = table();
        m.along.pop();
        assert!(m.validate().is_err());
        let mut m = table();
        m.reference_rate = 0.0;
        assert!(m.validate().is_err());
    }

    #[test]
    fn solve_inverts_apply() {
        let s = Sym2 { xx: 0.3, xy: -0.05, yy: 0.1 };
        let v = Vec2::new(0.7, -1.3);
        let back = s.solve(s.apply(v));
        assert!((back - v).norm() < 1e-12);
        assert!(s.smallest_eigenvalue() > 0.0 && s.largest_eigenvalue() > s.smallest_eigenvalue());
    }
}
