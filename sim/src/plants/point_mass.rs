//! Point-mass plant: the paper's evaluation model.
//!
//! The true position moves with the commanded displacement plus a drift velocity b that is
//! drawn after every scan, and optional white noise. The estimate is dead-reckoned from the
//! commands; a scan sets it to the truth plus a scan error. Two error models
//! ([`PointMassError`]):
//! - `independent` (the default, the paper's): scan error ~ N(0, σ_scan² I) and
//!   b ~ N(0, (scale·σ_rate)² I), independent. The error after t seconds blind has
//!   σ = √(σ_scan² + (scale·σ_rate·t)²), below the planner's σ_scan + σ_rate·t.
//! - `planner`: one z ~ N(0, I) per scan, scan error σ_scan·z and b = scale·σ_rate·z, so
//!   the error after t blind is (σ_scan + scale·σ_rate·t)·z: with `noise_scale` = 1 its
//!   distribution at every time is exactly the planner's model N(0, σ(t)² I). It is also
//!   linear in time between steps, so a step whose ends clear an edge clears it all the
//!   way. The start is a scan too (the truth starts σ_scan·z from the world's start).
//!   Where the planner's model is by ground (`ground_rates`), by direction
//!   (`path_frame`) or has a start-up jump (`sigma_start`), the error is M·z with the planner's M ([`bliss_planner::error_shape`]),
//!   grown by each commanded Move, so the plant is still the model exactly.
//!
//! A collision is the true segment of a step coming within the collision distance of an
//! obstacle (default 0: touching or entering it; the point has no size, obstacles are not
//! inflated).

use bliss_planner::{ConvexPolygon, Sym2, UncertaintyModel, Vec2, World};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::plants::noise::{NoiseRecord, NoiseSource, NoiseTilt, SourceRecord};
use crate::plants::{Collision, MoveResult, Plant, PlantError, ScanResult};

/// Noise settings of the point-mass plant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PointMassParams {
    /// Multiplies the planner's σ_rate for the true drift (1 = the planner's model is
    /// exact; > 1 = the planner is optimistic). Default 1.
    pub noise_scale: f64,
    /// Extra white noise on every step, m/√s per axis. Default 0.
    pub white_noise: f64,
    /// How the scan error and the drift are drawn. Default `independent`.
    pub error: PointMassError,
}

impl Default for PointMassParams {
    fn default() -> Self {
        Self {
            noise_scale: 1.0,
            white_noise: 0.0,
            error: PointMassError::Independent,
        }
    }
}

/// The point mass's error model (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum PointMassError {
    /// Scan error and drift independent (the paper's evaluation): σ(t) below the planner's.
    #[default]
    Independent,
    /// Scan error and drift from one draw per scan: σ(t) exactly the planner's.
    Planner,
}

/// The point-mass plant.
pub struct PointMassPlant {
    params: PointMassParams,
    model: UncertaintyModel,
    obstacles: Vec<(String, ConvexPolygon)>,
    rng: ChaCha8Rng,
    /// The importance-sampling tilt set for the episodes (`Plant::set_noise_tilt`), and
    /// the one this episode draws from (the tilt or, for its defensive share, none).
    tilt: NoiseTilt,
    episode_tilt: NoiseTilt,
    seed: u64,
    /// What this episode drew, per source of [`NoiseSource::POINT_MASS`].
    draws: Vec<SourceRecord>,
    truth: Vec2,
    estimate: Vec2,
    drift: Vec2,
    time: f64,
    /// With the planner's errors on a world whose model is by ground, by direction or jumps
    /// at the start: the world (its model and ground), this interval's draw z and the
    /// seconds since the scan.
    shaped: Option<ShapedError>,
    /// The collision rule (`Plant::set_collision_distance`), m.
    collision_distance: f64,
}

impl PointMassPlant {
    pub fn new(params: PointMassParams) -> Self {
        Self {
            params,
            model: UncertaintyModel::default(),
            obstacles: Vec::new(),
            rng: ChaCha8Rng::seed_from_u64(0),
            tilt: NoiseTilt::none(),
            episode_tilt: NoiseTilt::none(),
            seed: 0,
            draws: Vec::new(),
            truth: Vec2::ZERO,
            estimate: Vec2::ZERO,
            drift: Vec2::ZERO,
            time: 0.0,
            shaped: None,
            collision_distance: 0.0,
        }
    }

    /// σ·(x, y) with x, y the source's next two draws (nothing drawn when σ is 0).
    fn gaussian2(&mut self, source: NoiseSource, sigma: f64) -> Vec2 {
        if sigma <= 0.0 {
            return Vec2::ZERO;
        }
        let x = self.normal(source);
        let y = self.normal(source);
        Vec2::new(sigma * x, sigma * y)
    }

    /// The source's next draw: a standard normal plus the episode's tilt for it.
    fn normal(&mut self, source: NoiseSource) -> f64 {
        let z: f64 = self.rng.sample(StandardNormal);
        let i = NoiseSource::POINT_MASS
            .iter()
            .position(|&s| s == source)
            .expect("a point-mass source");
        self.draws[i].take(z, self.episode_tilt.of(source))
    }

    fn draw_drift(&mut self) {
        self.drift = self.gaussian2(NoiseSource::PointDrift, self.params.noise_scale * self.model.sigma_rate);
    }

    /// After a scan (or at the start): the drift velocity, and the error of the fix
    /// (estimate − truth).
    fn draw_scan_error(&mut self) -> Vec2 {
        match self.params.error {
            PointMassError::Independent => {
                let fix_error = self.gaussian2(NoiseSource::PointFix, self.model.sigma_scan);
                self.draw_drift();
                fix_error
            }
            PointMassError::Planner => {
                let z = self.gaussian2(NoiseSource::PointDrift, 1.0);
                self.drift = z.scale(self.params.noise_scale * self.model.sigma_rate);
                if let Some(s) = &mut self.shaped {
                    s.restart(z);
                }
                z.scale(-self.model.sigma_scan)
            }
        }
    }
}

/// The planner's error by ground, by direction or with a start-up jump (module docs).
struct ShapedError {
    world: World,
    z: Vec2,
    blind: f64,
}

impl ShapedError {
    fn restart(&mut self, z: Vec2) {
        self.z = z;
        self.blind = 0.0;
    }

    /// The true point's displacement from the drift over a commanded Move of `d` from
    /// `from` taking `dt` seconds: ΔM·z, ΔM as the planner's [`bliss_planner::error_shape`].
    fn step(&mut self, from: Vec2, d: Vec2, dt: f64, scale: f64) -> Vec2 {
        let rate = self.world.sigma_rate_at(from + d.scale(0.5));
        let u = self.world.planner.uncertainty;
        let jump = Sym2::scalar(u.jump(self.blind + dt) - u.jump(self.blind));
        let grown = (match &self.world.planner.path_frame {
            Some(frame) => frame.increment(d, self.blind, dt, rate),
            None => Sym2::scalar(rate * dt),
        } + jump)
            .scale(scale);
        self.blind += dt;
        grown.apply(self.z)
    }
}

impl Plant for PointMassPlant {
    fn name(&self) -> &'static str {
        "point-mass"
    }

    fn set_collision_distance(&mut self, distance: f64) {
        self.collision_distance = distance;
    }

    fn reset(&mut self, world: &World, seed: u64) -> Result<(), PlantError> {
        self.model = world.planner.uncertainty;
        self.obstacles = world
            .obstacles
            .iter()
            .map(|o| (o.name.clone(), o.polygon.clone()))
            .collect();
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.seed = seed;
        self.episode_tilt = self.tilt.for_episode(seed);
        self.draws = NoiseSource::POINT_MASS
            .iter()
            .map(|&s| SourceRecord::empty(s, true))
            .collect();
        self.time = 0.0;
        self.estimate = world.start;
        self.truth = world.start;
        let cfg = &world.planner;
        self.shaped = (self.params.error == PointMassError::Planner && (cfg.path_frame.is_some() || cfg.ground_rates.is_some() || cfg.uncertainty.sigma_start > 0.0))
            .then(|| ShapedError {
                world: world.clone(),
                z: Vec2::ZERO,
                blind: 0.0,
            });
        match self.params.error {
            // The paper's: the robot starts exactly at the start, the drift drawn.
            PointMassError::Independent => self.draw_drift(),
            PointMassError::Planner => {
                let fix_error = self.draw_scan_error();
                self.truth = world.start - fix_error;
            }
        }
        Ok(())
    }

    fn execute_move(&mut self, to: Vec2, duration: f64) -> Result<MoveResult, PlantError> {
        let commanded = to - self.estimate;
        let white = self.gaussian2(NoiseSource::PointWhite, self.params.white_noise * duration.sqrt());
        let from = self.truth;
        let drift = match &mut self.shaped {
            Some(s) => s.step(self.estimate, commanded, duration, self.params.noise_scale),
            None => self.drift.scale(duration),
        };
        self.truth = from + commanded + drift + white;
        self.estimate = to;
        self.time += duration;
        let distances: Vec<f64> = self
            .obstacles
            .iter()
            .map(|(_, poly)| poly.distance_to_segment(from, self.truth))
            .collect();
        let collisions = self
            .obstacles
            .iter()
            .zip(&distances)
            .filter(|(_, &d)| d <= self.collision_distance)
            .map(|(o, _)| o)
            .map(|(name, _)| Collision {
                time: self.time,
                link: "body".into(),
                obstacle: name.clone(),
                point: self.truth,
            })
            .collect();
        let min_clearance = distances.into_iter().fold(f64::INFINITY, f64::min);
        // The estimate moves along the plan exactly: no tracking error.
        Ok(MoveResult {
            collisions,
            min_clearance,
            ..Default::default()
        })
    }

    fn execute_scan(&mut self, duration: f64) -> Result<ScanResult, PlantError> {
        self.time += duration;
        let fix_error = self.draw_scan_error();
        self.estimate = self.truth + fix_error;
        // The point stands still while it scans.
        let min_clearance = self
            .obstacles
            .iter()
            .map(|(_, poly)| poly.distance_to_point(self.truth))
            .fold(f64::INFINITY, f64::min);
        Ok(ScanResult {
            measured: self.estimate,
            collisions: Vec::new(),
            min_clearance,
        })
    }

    fn estimate(&self) -> Vec2 {
        self.estimate
    }

    fn truth(&self) -> Vec2 {
        self.truth
    }

    fn noise(&self) -> Option<NoiseRecord> {
        Some(NoiseRecord {
            seed: self.seed,
            sources: self.draws.clone(),
        })
    }

    fn set_noise_tilt(&mut self, tilt: &NoiseTilt) -> bool {
        let own = |s: NoiseSource| NoiseSource::POINT_MASS.contains(&s);
        if tilt.validate().is_err() || !tilt.sources.iter().all(|(s, t)| own(*s) || t.is_zero()) {
            return false;
        }
        self.tilt = tilt.clone();
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn world() -> World {
        World::from_toml_str(
            "name='t'\nstart=[0.0,0.0]\ngoal=[10.0,10.0]\nbounds={min=[-1.0,-1.0],max=[11.0,11.0]}\n",
            "t",
        )
        .unwrap()
    }

    #[test]
    fn the_collision_rule_is_a_distance_a_near_miss_is_not_a_collision() {
        // A block whose lower face is at y = 0.01; the point drives along y = `y` in truth.
        let exact = PointMassParams {
            noise_scale: 0.0,
            ..Default::default()
        };
        let pass = |rule: f64, y: f64| {
            let w = World::from_toml_str(
                &format!(
                    "name='t'\nstart=[0.0,{y}]\ngoal=[10.0,{y}]\nbounds={{min=[-1.0,-1.0],max=[11.0,11.0]}}\n\
                     [[obstacles]]\nvertices=[[2.0,0.01],[3.0,0.01],[3.0,1.0],[2.0,1.0]]\n"
                ),
                "t",
            )
            .unwrap();
            let mut p = PointMassPlant::new(exact);
            p.set_collision_distance(rule);
            p.reset(&w, 1).unwrap();
            // The scan noise moved the estimate, not the truth: command relative to it.
            let off = p.truth() - p.estimate();
            p.execute_move(Vec2::new(5.0, y) - off, 1.0).unwrap()
        };
        let a = pass(0.0, 0.0);
        assert!(
            a.collisions.is_empty() && (a.min_clearance - 0.01).abs() < 1e-9,
            "{a:?}"
        );
        assert_eq!(pass(0.02, 0.0).collisions.len(), 1, "a 2 cm rule misses a 1 cm pass");
        assert_eq!(pass(0.0, 0.01).collisions.len(), 1, "grazing the face is no collision");
    }

    #[test]
    fn drift_grows_linearly_with_the_planners_rate() {
        // Empirical σ of the error after 10 s blind over many seeds ≈ σ_rate·10.
        let w = world();
        let n = 4000;
        let mut sq = 0.0;
        for seed in 0..n {
            let mut p = PointMassPlant::new(PointMassParams::default());
            p.reset(&w, seed).unwrap();
            for i in 1..=20 {
                p.execute_move(Vec2::new(0.25 * i as f64, 0.0), 0.5).unwrap();
            }
            let e = p.truth() - p.estimate();
            sq += e.x * e.x;
        }
        let sigma = (sq / n as f64).sqrt();
        let expected = w.planner.uncertainty.sigma_rate * 10.0;
        assert!((sigma - expected).abs() < 0.05 * expected, "σ {sigma} vs {expected}");
    }

    /// The error's spread after t blind, per axis, over many seeds, for each error model:
    /// the planner's model gives σ_scan + σ_rate·t (exactly what the planner assumes), the
    /// independent one √(σ_scan² + (σ_rate·t)²).
    #[test]
    fn the_planner_error_model_has_the_planners_sigma_at_every_time() {
        let w = world();
        let m = w.planner.uncertainty;
        let spread = |error: PointMassError, blind_steps: usize| {
            let n = 4000;
            let mut sq = 0.0;
            for seed in 0..n {
                let mut p = PointMassPlant::new(PointMassParams {
                    error,
                    ..Default::default()
                });
                p.reset(&w, seed).unwrap();
                p.execute_scan(1.0).unwrap();
                let x0 = p.estimate().x;
                for i in 1..=blind_steps {
                    p.execute_move(Vec2::new(x0 + 0.25 * i as f64, 0.0), 0.5).unwrap();
                }
                let e = p.truth() - p.estimate();
                sq += e.x * e.x;
            }
            (sq / n as f64).sqrt()
        };
        for steps in [0, 4, 20] {
            let t = 0.5 * steps as f64;
            let planner = spread(PointMassError::Planner, steps);
            let model = m.sigma(t);
            assert!(
                (planner - model).abs() < 0.04 * model,
                "t {t}: σ {planner} vs the model's {model}"
            );
            let independent = spread(PointMassError::Independent, steps);
            let expected = (m.sigma_scan.powi(2) + (m.sigma_rate * t).powi(2)).sqrt();
            assert!(
                (independent - expected).abs() < 0.04 * expected,
                "t {t}: σ {independent} vs {expected}"
            );
        }
        // At the start the planner model's truth is off the start by the scan error.
        let mut p = PointMassPlant::new(PointMassParams {
            error: PointMassError::Planner,
            ..Default::default()
        });
        p.reset(&w, 5).unwrap();
        assert!(p.truth() != p.estimate() && p.estimate() == w.start);
    }

    #[test]
    fn scan_resets_estimate_to_truth_within_scan_noise() {
        let w = world();
        let mut p = PointMassPlant::new(PointMassParams {
            noise_scale: 5.0,
            ..Default::default()
        });
        p.reset(&w, 3).unwrap();
        for i in 1..=20 {
            p.execute_move(Vec2::new(0.25 * i as f64, 0.0), 0.5).unwrap();
        }
        assert!((p.truth() - p.estimate()).norm() > 0.2);
        let measured = p.execute_scan(100.0).unwrap().measured;
        assert_eq!(measured, p.estimate());
        assert!((p.truth() - p.estimate()).norm() < 5.0 * w.planner.uncertainty.sigma_scan * 2.0);
    }
}
