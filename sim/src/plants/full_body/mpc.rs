//! Model-predictive steering on Clarabel: the option to pure pursuit
//! (`controller.steering = "mpc"` in the robot file).
//!
//! The head is a unicycle in arc length s (the body bends by distance, not by time):
//! ψ' = κ, p' = (cos ψ, sin ψ). Over N steps of Δs the curvatures κ₀…κ_{N−1} minimise
//!
//!   Σₖ ‖pₖ − rₖ‖² + w_κ Σⱼ (Δs·κⱼ)² + w_Δ Σⱼ (Δs·(κⱼ − κⱼ₋₁))²,  |κⱼ| ≤ κ_max,
//!
//! where rₖ is the path point k·Δs along the plan from its point nearest the head, κ₋₁
//! the curvature commanded last and κ_max the head junction's yaw limit over the junction
//! spacing. The positions are linearised about a nominal roll-out, so
//! pₖ = p̄ₖ + Σⱼ Gₖⱼ (κⱼ − κ̄ⱼ) with Gₖⱼ = Δs² Σ_{j<i<k} n̄ᵢ (n̄ᵢ the nominal heading's
//! normal), and one Clarabel QP is solved per command. The nominal is the last solution
//! (a real-time iteration of sequential quadratic programming) unless [`MpcSteering::seed`]
//! sets it; the controller seeds it with the pure-pursuit arc before every command.

use bliss_planner::Vec2;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus};

/// Settings of the MPC steering.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcSettings {
    /// Steps of the horizon. Default 12.
    pub horizon: usize,
    /// Arc length of one step, m. Default 0.08 (the horizon looks 0.96 m ahead).
    pub step: f64,
    /// Weight of the curvature, per rad² of heading change per step. Default 0.01.
    pub curvature_weight: f64,
    /// Weight of the change of curvature between steps, per rad². Default 0.1.
    pub smoothness_weight: f64,
}

impl Default for MpcSettings {
    fn default() -> Self {
        Self {
            horizon: 12,
            step: 0.08,
            curvature_weight: 0.01,
            smoothness_weight: 0.1,
        }
    }
}

/// The steering state: the last solution, the nominal of the next solve.
#[derive(Debug, Clone)]
pub struct MpcSteering {
    pub settings: MpcSettings,
    /// Largest curvature, 1/m.
    max_curvature: f64,
    nominal: Vec<f64>,
    /// The curvature commanded last, 1/m.
    last: f64,
}

/// Rows of the least-squares objective ‖A x − b‖², dense.
struct LeastSquares {
    a: Vec<Vec<f64>>,
    b: Vec<f64>,
}

impl MpcSteering {
    pub fn new(settings: MpcSettings, max_curvature: f64) -> Self {
        Self {
            settings,
            max_curvature,
            nominal: vec![0.0; settings.horizon],
            last: 0.0,
        }
    }

    /// Forgets the last solution (a new path after a scan).
    pub fn reset(&mut self) {
        self.nominal.iter_mut().for_each(|k| *k = 0.0);
        self.last = 0.0;
    }

    /// Linearises the next solve about a constant curvature (1/m, clamped to the limit)
    /// instead of the last solution. The controller seeds it with the pure-pursuit arc:
    /// the last solution is a poor point to linearise about when the body did not follow
    /// it (on low-gravity ground it winds up at full lock).
    pub fn seed(&mut self, curvature: f64) {
        let k = curvature.clamp(-self.max_curvature, self.max_curvature);
        self.nominal.iter_mut().for_each(|n| *n = k);
    }

    /// The curvature to command now (1/m) for a head at `p` with `heading`, tracking the
    /// path points `reference[k]` = rₖ₊₁, k·Δs ahead (k = 1..N); None when the QP gives no
    /// answer.
    pub fn curvature(&mut self, p: Vec2, heading: f64, reference: &[Vec2]) -> Option<f64> {
        let n = self.settings.horizon;
        let ds = self.settings.step;
        assert_eq!(reference.len(), n, "one reference point per step");
        // Nominal roll-out: headings ψ̄₀…ψ̄_{N−1}, positions p̄₁…p̄_N.
        let mut psi = Vec::with_capacity(n);
        let mut pos = Vec::with_capacity(n);
        let (mut q, mut h) = (p, heading);
        for k in 0..n {
            psi.push(h);
            q = q + Vec2::new(h.cos(), h.sin()) * ds;
            pos.push(q);
            h += ds * self.nominal[k];
        }
        let normal = |i: usize| Vec2::new(-psi[i].sin(), psi[i].cos());
        let mut ls = LeastSquares {
            a: Vec::new(),
            b: Vec::new(),
        };
        // Position rows: p̄ₖ + Σⱼ Gₖⱼ δⱼ ≈ rₖ for the point after step k (index k of pos:
        // p_{k+1} = p̄_{k+1} + Σ_{j<k} δⱼ Δs² Σ_{j<i≤k} n̄ᵢ).
        for k in 0..n {
            let mut gx = vec![0.0; n];
            let mut gy = vec![0.0; n];
            for j in 0..k {
                let sum = (j + 1..=k).fold(Vec2::ZERO, |acc, i| acc + normal(i));
                gx[j] = ds * ds * sum.x;
                gy[j] = ds * ds * sum.y;
            }
            let d = reference[k] - pos[k];
            ls.a.push(gx);
            ls.b.push(d.x);
            ls.a.push(gy);
            ls.b.push(d.y);
        }
        let (wk, wd) = (
            self.settings.curvature_weight.sqrt() * ds,
            self.settings.smoothness_weight.sqrt() * ds,
        );
        for j in 0..n {
            let mut row = vec![0.0; n];
            row[j] = wk;
            ls.a.push(row);
            ls.b.push(-wk * self.nominal[j]);
            let mut row = vec![0.0; n];
            row[j] = wd;
            let before = if j == 0 {
                self.last
            } else {
                row[j - 1] = -wd;
                self.nominal[j - 1]
            };
            ls.a.push(row);
            ls.b.push(-wd * (self.nominal[j] - before));
        }
        let delta = self.solve(&ls)?;
        for (k, d) in self.nominal.iter_mut().zip(&delta) {
            *k = (*k + d).clamp(-self.max_curvature, self.max_curvature);
        }
        let now = self.nominal[0];
        self.last = now;
        // The next solve starts from this solution.
        Some(now)
    }

    /// min ‖A δ − b‖² with |κ̄ + δ| ≤ κ_max, on Clarabel.
    fn solve(&self, ls: &LeastSquares) -> Option<Vec<f64>> {
        let n = self.settings.horizon;
        // P = 2 AᵀA (upper triangle, by columns), q = −2 Aᵀb.
        let mut colptr = vec![0usize];
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        for c in 0..n {
            for r in 0..=c {
                let v: f64 = ls.a.iter().map(|row| row[r] * row[c]).sum();
                rowval.push(r);
                nzval.push(2.0 * v);
            }
            colptr.push(rowval.len());
        }
        let p = CscMatrix::new(n, n, colptr, rowval, nzval);
        let q: Vec<f64> = (0..n)
            .map(|c| -2.0 * ls.a.iter().zip(&ls.b).map(|(row, b)| row[c] * b).sum::<f64>())
            .collect();
        // δⱼ ≤ κ_max − κ̄ⱼ and −δⱼ ≤ κ_max + κ̄ⱼ: A = [I; −I] by columns.
        let a = CscMatrix::new(
            2 * n,
            n,
            (0..=n).map(|c| 2 * c).collect(),
            (0..n).flat_map(|c| [c, n + c]).collect(),
            (0..n).flat_map(|_| [1.0, -1.0]).collect(),
        );
        let mut b: Vec<f64> = self.nominal.iter().map(|k| self.max_curvature - k).collect();
        b.extend(self.nominal.iter().map(|k| self.max_curvature + k));
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(50)
            .build()
            .ok()?;
        let mut solver = DefaultSolver::new(&p, &q, &a, &b, &[NonnegativeConeT(2 * n)], settings).ok()?;
        solver.solve();
        matches!(
            solver.solution.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        )
        .then(|| solver.solution.x.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steering() -> MpcSteering {
        MpcSteering::new(MpcSettings::default(), 0.6 / 0.22)
    }

    /// Reference points along a straight line y = offset ahead of x = 0.
    fn line(offset: f64, s: &MpcSteering) -> Vec<Vec2> {
        (1..=s.settings.horizon)
            .map(|k| Vec2::new(k as f64 * s.settings.step, offset))
            .collect()
    }

    #[test]
    fn on_the_path_it_goes_straight() {
        let mut s = steering();
        let k = s.curvature(Vec2::ZERO, 0.0, &line(0.0, &s)).unwrap();
        assert!(k.abs() < 1e-6, "{k}");
    }

    #[test]
    fn it_turns_towards_a_path_on_the_left_and_right() {
        let mut s = steering();
        let left = s.curvature(Vec2::ZERO, 0.0, &line(0.2, &s)).unwrap();
        s.reset();
        let right = s.curvature(Vec2::ZERO, 0.0, &line(-0.2, &s)).unwrap();
        assert!(left > 0.1 && right < -0.1, "{left} {right}");
        assert!((left + right).abs() < 1e-6, "symmetric: {left} {right}");
    }

    #[test]
    fn curvature_stays_within_the_yaw_limit() {
        let mut s = steering();
        // The path turns back behind the head: full lock, no further.
        let back: Vec<Vec2> = (1..=12).map(|k| Vec2::new(-(k as f64) * 0.08, 0.5)).collect();
        let k = s.curvature(Vec2::ZERO, 0.0, &back).unwrap();
        assert!(k > 0.0 && k <= 0.6 / 0.22 + 1e-9, "{k}");
    }

    #[test]
    fn a_closed_loop_converges_onto_the_path() {
        // Kinematic head, 5 mm per command, starting 0.3 m beside the line y = 0.
        let mut s = steering();
        let (mut p, mut h) = (Vec2::new(0.0, 0.3), 0.0f64);
        for _ in 0..600 {
            let refs: Vec<Vec2> = (1..=12).map(|k| Vec2::new(p.x + k as f64 * 0.08, 0.0)).collect();
            let k = s.curvature(p, h, &refs).unwrap();
            p = p + Vec2::new(h.cos(), h.sin()) * 0.005;
            h += k * 0.005;
        }
        assert!(p.y.abs() < 0.01 && h.abs() < 0.05, "{p:?} {h}");
    }
}
