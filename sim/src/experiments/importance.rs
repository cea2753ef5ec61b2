//! Rare collision rates measured by importance sampling: the cross-entropy method over an
//! episode's random inputs, then a weighted estimate with its interval.
//!
//! Plain Monte Carlo needs about 15/p episodes for a relative half-width of 50 % at a
//! collision probability p (1,500 at p = 0.01, 15,000 at 10⁻³). Here the episodes draw
//! their inputs from a tilt of the nominal distribution (`plants::noise`): each named
//! standard normal source gets its mean shifted, draw by draw for the first few and by one
//! shared mean after, drawn as a defensive mixture with the nominal (weights at most 1/α).
//!
//! 1. **Cross-entropy stages** (Rubinstein 1999; de Boer et al. 2005). Each stage runs
//!    `stage_runs` episodes from the current tilt and scores each by its smallest
//!    clearance (≤ 0 when it collided). The elite are the `elite_fraction` with the
//!    smallest scores, or every collided one once that many collide. The new mean of each
//!    draw is the elite's weighted mean of it (the cross-entropy minimiser for a Gaussian
//!    mean shift), blended with the previous one by `smoothing` and clipped to
//!    ±`max_shift`. With `significance` > 0 a mean enters only when it is that many
//!    standard errors from 0: without the test, every draw the collisions do not depend on
//!    takes the elite's sampling noise as a shift (about 1/√elite each), and each shift μ
//!    multiplies the weights' second moment by about e^μ². The stages stop once the
//!    elite's level reaches a collision, or after `max_stages`.
//! 2. **The estimate.** `final_runs` fresh episodes from the last tilt:
//!    p̂ = (1/N) Σ wᵢ·1{collided}, wᵢ = p/q its likelihood ratio. It is unbiased for the
//!    collision probability whatever the tilt. Its standard error is the sample standard
//!    deviation of wᵢ·1{collided} over √N. The 95 % interval is p̂ ± 1.96 SE (the lower end
//!    clipped at 0), with the effective sample size (Σw)²/Σw² beside it. Only the final
//!    stage enters the estimate, so the adaptively chosen tilt does not bias it.
//!
//! The ground fields are not tilted (their normals are wave vectors); they are drawn as
//! usual and cancel in the ratio. A rare event reached through an input the tilt cannot
//! shift is still estimated without bias, only with a wider interval. The weights make the
//! estimate unbiased, but with a single shifted mean a collision on the other side of the
//! path (a mode the tilt moved away from) is sampled only through the defensive share.

use std::sync::atomic::AtomicBool;

use bliss_planner::{Planner, World};
use indicatif::ProgressBar;
use serde::{Deserialize, Serialize};

use crate::episode::{EpisodeSettings, RunOutcome};
use crate::experiments::batch::{run_episodes, run_seed, Cell};
use crate::plants::noise::{NoiseRecord, NoiseSource, NoiseTilt, SourceTilt, INDIVIDUAL_DRAWS};
use crate::plants::Plant;

/// Settings of the importance-sampling estimator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImportanceSettings {
    /// Episodes per cross-entropy stage. Default 200.
    pub stage_runs: usize,
    /// Most cross-entropy stages before the estimate. Default 4.
    pub max_stages: usize,
    /// Share of a stage's episodes kept as its elite. Default 0.1.
    pub elite_fraction: f64,
    /// Episodes of the estimating stage. Default 400.
    pub final_runs: usize,
    /// Share α of episodes drawn from the nominal distribution (the defensive mixture;
    /// every weight is at most 1/α). Default 0.2.
    pub defensive: f64,
    /// Weight of a stage's new means against the previous ones. Default 0.7.
    pub smoothing: f64,
    /// Largest |mean| of a shifted draw, in standard deviations. Default 4.
    pub max_shift: f64,
    /// Half of the tilted episodes draw from the negated shift (`NoiseTilt::mirrored`), and
    /// the cross-entropy update folds each elite episode onto the shift's side first.
    /// Default false.
    pub mirrored: bool,
    /// When > 0: a draw's new mean is the elite's only when it is this many standard errors
    /// from 0 (the elite's own spread over its effective size), otherwise 0, and a mirrored
    /// first update folds by the one draw whose elite mean square is this many standard
    /// errors above the nominal 1 (`fold_signs`). Draws the collisions do not depend on then
    /// stay unshifted: each spurious shift μ multiplies the weights' second moment by about
    /// e^μ². 0 keeps every mean and folds by the elite's closest episode. Default 0.
    pub significance: f64,
}

impl Default for ImportanceSettings {
    fn default() -> Self {
        Self {
            stage_runs: 200,
            max_stages: 4,
            elite_fraction: 0.1,
            final_runs: 400,
            defensive: 0.2,
            smoothing: 0.7,
            max_shift: 4.0,
            mirrored: false,
            significance: 0.0,
        }
    }
}

/// Why the estimator cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImportanceError {
    #[error("{what} must be {rule}, got {value}")]
    Setting {
        what: &'static str,
        rule: &'static str,
        value: f64,
    },
    #[error("the {0} plant cannot draw its random inputs through this tilt (importance sampling needs a plant that names its draws: full-body, point-mass)")]
    Untiltable(String),
    #[error("the batch was interrupted")]
    Interrupted,
}

impl ImportanceSettings {
    pub fn validate(&self) -> Result<(), ImportanceError> {
        let check = |ok: bool, what, rule, value: f64| {
            if ok {
                Ok(())
            } else {
                Err(ImportanceError::Setting { what, rule, value })
            }
        };
        check(self.stage_runs >= 20, "stage_runs", "at least 20", self.stage_runs as f64)?;
        check(self.final_runs >= 20, "final_runs", "at least 20", self.final_runs as f64)?;
        check(
            self.elite_fraction > 0.0 && self.elite_fraction < 0.5,
            "elite_fraction",
            "in (0, 0.5)",
            self.elite_fraction,
        )?;
        check(
            self.defensive > 0.0 && self.defensive < 1.0,
            "defensive",
            "in (0, 1)",
            self.defensive,
        )?;
        check(
            self.smoothing > 0.0 && self.smoothing <= 1.0,
            "smoothing",
            "in (0, 1]",
            self.smoothing,
        )?;
        check(
            self.max_shift.is_finite() && self.max_shift > 0.0,
            "max_shift",
            "finite and > 0",
            self.max_shift,
        )?;
        check(
            self.significance.is_finite() && self.significance >= 0.0,
            "significance",
            "finite and ≥ 0",
            self.significance,
        )
    }
}

/// One cross-entropy stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stage {
    /// Episodes run.
    pub episodes: usize,
    /// Of them, collided.
    pub collided: usize,
    /// The elite's level: the largest score kept (m of clearance; ≤ 0: collisions).
    #[serde(with = "bliss_planner::serde_float")]
    pub level: f64,
    /// The elite's size.
    pub elite: usize,
    /// The tilt the stage ran with, as the norm of its shifted means.
    #[serde(with = "bliss_planner::serde_float")]
    pub shift_norm: f64,
}

/// The estimate of a collision probability.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImportanceEstimate {
    /// p̂, the estimated episode collision probability.
    #[serde(with = "bliss_planner::serde_float")]
    pub probability: f64,
    #[serde(with = "bliss_planner::serde_float")]
    pub std_error: f64,
    /// 95 % interval, p̂ ± 1.96 SE clipped at 0.
    #[serde(with = "bliss_planner::serde_float")]
    pub lower: f64,
    #[serde(with = "bliss_planner::serde_float")]
    pub upper: f64,
    /// Collided episodes of the estimating stage.
    pub hits: usize,
    /// Episodes of the estimating stage.
    pub final_episodes: usize,
    /// Every episode run, stages included.
    pub episodes: usize,
    /// Episodes of the estimating stage that ended without a verdict (planner failure,
    /// plan limit, unstable physics): counted as not collided.
    pub unjudged: usize,
    /// (Σw)² / Σw² over the estimating stage.
    #[serde(with = "bliss_planner::serde_float")]
    pub effective_sample_size: f64,
    /// The planner model's predicted rate, re-weighted the same way: (1/N) Σ wᵢ·hazardᵢ.
    #[serde(with = "bliss_planner::serde_float")]
    pub predicted_rate: f64,
    /// The cross-entropy stages, in order.
    pub stages: Vec<Stage>,
    /// The tilt of the estimating stage.
    pub tilt: NoiseTilt,
}

impl ImportanceEstimate {
    /// Half the interval over the estimate (∞ when nothing collided).
    pub fn relative_half_width(&self) -> f64 {
        if self.probability > 0.0 {
            1.96 * self.std_error / self.probability
        } else {
            f64::INFINITY
        }
    }

    /// The episodes plain Monte Carlo would need for the same standard error: p(1 − p)/SE².
    pub fn plain_equivalent(&self) -> f64 {
        if self.std_error > 0.0 {
            self.probability * (1.0 - self.probability) / (self.std_error * self.std_error)
        } else {
            f64::NAN
        }
    }

    /// Whether the interval holds `p`.
    pub fn covers(&self, p: f64) -> bool {
        self.lower <= p && p <= self.upper
    }
}

/// One episode, as the estimator sees it.
struct Sample {
    collided: bool,
    judged: bool,
    score: f64,
    hazard: f64,
    record: Option<NoiseRecord>,
}

impl Sample {
    fn of(o: &RunOutcome, collision_distance: f64) -> Sample {
        let collided = !o.collisions.is_empty();
        let judged = collided || matches!(o.end, crate::episode::EpisodeEnd::Reached);
        let clearance = o.min_clearance - collision_distance;
        let score = match (collided, clearance.is_nan()) {
            (true, _) => clearance.min(0.0),
            (false, true) => f64::INFINITY,
            (false, false) => clearance,
        };
        Sample {
            collided,
            judged,
            score,
            hazard: if o.predicted_hazard.is_finite() { o.predicted_hazard } else { 0.0 },
            record: o.noise.clone(),
        }
    }

    fn weight(&self, tilt: &NoiseTilt) -> f64 {
        match &self.record {
            Some(r) => tilt.weight(r),
            None if tilt.is_zero() => 1.0,
            // A failed run lists no draws: it gets no weight (it is not a collision).
            None => 0.0,
        }
    }
}

/// What the estimator runs: a planner on a world with plants from `make_plant`.
pub struct Target<'a> {
    pub world: &'a World,
    pub planner: &'a dyn Planner,
    pub make_plant: &'a (dyn Fn() -> Box<dyn Plant> + Sync),
}

/// Estimates the episode collision probability of `target` by importance sampling.
/// Deterministic for a seed (the stages' seeds are derived from it).
pub fn estimate(
    target: &Target,
    settings: &ImportanceSettings,
    episode: &EpisodeSettings,
    seed: u64,
    stop: &AtomicBool,
    progress: Option<&ProgressBar>,
) -> Result<ImportanceEstimate, ImportanceError> {
    settings.validate()?;
    let mut probe = (target.make_plant)();
    if !probe.set_noise_tilt(&NoiseTilt::none()) {
        return Err(ImportanceError::Untiltable(probe.name().into()));
    }
    let mut tilt = NoiseTilt {
        sources: Vec::new(),
        defensive: settings.defensive,
        mirrored: settings.mirrored,
    };
    let mut stages = Vec::new();
    let mut episodes = 0;
    for stage in 0..settings.max_stages {
        let samples = run_stage(target, &tilt, settings.stage_runs, run_seed(seed, stage as u64), episode, stop, progress)?;
        episodes += samples.len();
        let (level, elite) = elite_of(&samples, settings.elite_fraction);
        stages.push(Stage {
            episodes: samples.len(),
            collided: samples.iter().filter(|s| s.collided).count(),
            level,
            elite: elite.len(),
            shift_norm: shift_norm(&tilt),
        });
        let weighted: Vec<(&Sample, f64)> = elite.iter().map(|&s| (s, s.weight(&tilt))).collect();
        tilt = updated(&tilt, &weighted, settings);
        if level <= 0.0 {
            break;
        }
    }
    let samples = run_stage(
        target,
        &tilt,
        settings.final_runs,
        run_seed(seed, settings.max_stages as u64 + 1),
        episode,
        stop,
        progress,
    )?;
    episodes += samples.len();
    Ok(estimate_from(&samples, &tilt, episodes, stages))
}

fn run_stage(
    target: &Target,
    tilt: &NoiseTilt,
    runs: usize,
    seed: u64,
    episode: &EpisodeSettings,
    stop: &AtomicBool,
    progress: Option<&ProgressBar>,
) -> Result<Vec<Sample>, ImportanceError> {
    // A plant that refused the tilt would draw nominal inputs weighted as tilted ones: a
    // biased estimate. Its kind decides, so one plant answers for all of the stage's.
    let mut probe = (target.make_plant)();
    if !probe.set_noise_tilt(tilt) {
        return Err(ImportanceError::Untiltable(probe.name().into()));
    }
    let make = || -> Box<dyn Plant> {
        let mut plant = (target.make_plant)();
        plant.set_noise_tilt(tilt);
        plant
    };
    let cell = Cell {
        world: target.world,
        planner: target.planner,
        make_plant: &make,
        seed,
    };
    let list: Vec<(usize, usize)> = (0..runs).map(|r| (0, r)).collect();
    let done = run_episodes(&[cell], &list, episode, stop, progress, &|_, _, _| {});
    if done.len() < runs {
        return Err(ImportanceError::Interrupted);
    }
    Ok(done
        .iter()
        .map(|(_, _, o)| Sample::of(o, episode.collision_distance))
        .collect())
}

/// The elite's level and members: the `fraction` with the smallest scores, or every
/// collided episode when at least that many collided.
fn elite_of(samples: &[Sample], fraction: f64) -> (f64, Vec<&Sample>) {
    let mut scores: Vec<f64> = samples.iter().map(|s| s.score).filter(|s| s.is_finite()).collect();
    scores.sort_by(f64::total_cmp);
    let want = ((fraction * samples.len() as f64).ceil() as usize).max(1);
    let Some(&quantile) = scores.get(want.min(scores.len()).saturating_sub(1)) else {
        return (f64::INFINITY, Vec::new());
    };
    let level = quantile.max(0.0);
    let elite = samples.iter().filter(|s| s.score <= level).collect();
    (quantile, elite)
}

/// The cross-entropy update: per source and draw, the elite's weighted mean, blended and
/// clipped.
fn updated(old: &NoiseTilt, elite: &[(&Sample, f64)], settings: &ImportanceSettings) -> NoiseTilt {
    let signs = fold_signs(old, elite, settings.significance);
    let mut sources: Vec<NoiseSource> = elite
        .iter()
        .filter_map(|(s, _)| s.record.as_ref())
        .flat_map(|r| r.sources.iter())
        .filter(|r| r.on && r.draws > 0 && r.source.tiltable())
        .map(|r| r.source)
        .collect();
    sources.sort();
    sources.dedup();
    let clip = |m: f64| m.clamp(-settings.max_shift, settings.max_shift);
    let blend = |new: f64, prev: f64| clip(settings.smoothing * new + (1.0 - settings.smoothing) * prev);
    let tilts = sources
        .into_iter()
        .map(|source| {
            let prev = old.of(source);
            // Each elite draw folded onto the shift's side (a sign of 1 unless mirrored).
            let records: Vec<(_, f64, f64)> = elite
                .iter()
                .zip(&signs)
                .filter_map(|((s, w), &sign)| s.record.as_ref().and_then(|r| r.source(source)).map(|r| (r, *w, sign)))
                .collect();
            let longest = records.iter().map(|(r, _, _)| r.first.len()).max().unwrap_or(0);
            let first = (0..longest.min(INDIVIDUAL_DRAWS))
                .map(|k| {
                    let draws = records
                        .iter()
                        .filter_map(|(r, w, sign)| r.first.get(k).map(|x| (*w, sign * x, 1.0)));
                    blend(significant_mean(draws, settings.significance), prev.mean(k))
                })
                .collect();
            let sums = records
                .iter()
                .map(|(r, w, sign)| (*w, sign * r.rest_sum, r.rest_draws() as f64));
            let rest = blend(significant_mean(sums, settings.significance), prev.rest);
            (source, SourceTilt { first, rest })
        })
        .collect();
    NoiseTilt {
        sources: tilts,
        defensive: old.defensive,
        mirrored: old.mirrored,
    }
}

/// The elite's weighted mean of a draw from each member's (weight, sum of its draws, their
/// count), Σ w·sum / Σ w·count, and its standard error from the members' own spread,
/// √(Σ w²(sum − mean·count)²) / Σ w·count (for one draw each, the usual one of a weighted
/// mean). None without weight.
fn weighted_mean(members: impl Iterator<Item = (f64, f64, f64)> + Clone) -> Option<(f64, f64)> {
    let (num, den) = members.clone().fold((0.0, 0.0), |(a, b), (w, sum, count)| (a + w * sum, b + w * count));
    if !(den > 0.0) {
        return None;
    }
    let mean = num / den;
    let spread = members.fold(0.0, |a, (w, sum, count)| a + (w * (sum - mean * count)).powi(2));
    Some((mean, spread.sqrt() / den))
}

/// The elite's [`weighted_mean`] of a draw, or 0 when it is within `significance` standard
/// errors of 0.
fn significant_mean(members: impl Iterator<Item = (f64, f64, f64)> + Clone, significance: f64) -> f64 {
    match weighted_mean(members) {
        Some((mean, se)) if mean.abs() > significance * se => mean,
        _ => 0.0,
    }
}

/// The sign that folds each elite episode's draws onto the shift's side: 1 for every one
/// unless the tilt is mirrored; mirrored, the side whose shift (μ or −μ) explains the
/// episode better (the sign of L₊ − L₋), or, before any shift: with `significance` > 0, the
/// sign of the episode's draw in the one draw that carries the side ([`side_draw`]; with
/// none, nothing is folded, since folding by a draw's own sign would make its noise a shift
/// of about 0.8); with 0, the side of the elite's closest episode (the sign of the dot
/// product of their first draws).
fn fold_signs(old: &NoiseTilt, elite: &[(&Sample, f64)], significance: f64) -> Vec<f64> {
    if !old.mirrored {
        return vec![1.0; elite.len()];
    }
    let side = |x: f64| if x < 0.0 { -1.0 } else { 1.0 };
    if !old.is_zero() {
        let negated = old.negated();
        return elite
            .iter()
            .map(|(s, _)| s.record.as_ref().map_or(1.0, |r| side(old.log_ratio(r) - negated.log_ratio(r))))
            .collect();
    }
    if significance > 0.0 {
        let Some((source, k)) = side_draw(elite, significance) else {
            return vec![1.0; elite.len()];
        };
        return elite.iter().map(|(s, _)| side(draw_of(s, source, k).unwrap_or(0.0))).collect();
    }
    let Some(reference) = elite
        .iter()
        .filter_map(|(s, _)| s.record.as_ref().map(|r| (s.score, r)))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, r)| r)
    else {
        return vec![1.0; elite.len()];
    };
    let dot = |a: &NoiseRecord, b: &NoiseRecord| -> f64 {
        a.sources
            .iter()
            .filter(|r| r.source.tiltable())
            .filter_map(|r| b.source(r.source).map(|q| r.first.iter().zip(&q.first).map(|(x, y)| x * y).sum::<f64>()))
            .sum()
    };
    elite
        .iter()
        .map(|(s, _)| s.record.as_ref().map_or(1.0, |r| side(dot(r, reference))))
        .collect()
}

/// A draw of an episode: the `k`-th of `source` (None when it drew fewer).
fn draw_of(s: &Sample, source: NoiseSource, k: usize) -> Option<f64> {
    s.record.as_ref().and_then(|r| r.source(source)).and_then(|r| r.first.get(k).copied())
}

/// The draw that carries the side of a two-sided collision: of the individually kept draws,
/// the one whose elite mean square is the most standard errors above the nominal 1 (a draw
/// the collisions depend on through either sign, as a heading bias between two walls, is
/// bimodal in the elite), if that is more than `significance`.
fn side_draw(elite: &[(&Sample, f64)], significance: f64) -> Option<(NoiseSource, usize)> {
    let mut all: Vec<(NoiseSource, usize)> = elite
        .iter()
        .filter_map(|(s, _)| s.record.as_ref())
        .flat_map(|r| r.sources.iter())
        .filter(|r| r.on && r.source.tiltable())
        .flat_map(|r| (0..r.first.len()).map(move |k| (r.source, k)))
        .collect();
    all.sort();
    all.dedup();
    let excess = |(source, k): (NoiseSource, usize)| -> f64 {
        let squares = elite.iter().filter_map(|(s, w)| draw_of(s, source, k).map(|x| (*w, x * x, 1.0)));
        match weighted_mean(squares) {
            Some((mean, se)) if se > 0.0 => (mean - 1.0) / se,
            _ => 0.0,
        }
    };
    all.into_iter()
        .map(|d| (excess(d), d))
        .filter(|(z, _)| *z > significance)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, d)| d)
}

fn shift_norm(t: &NoiseTilt) -> f64 {
    t.sources
        .iter()
        .flat_map(|(_, s)| s.first.iter().chain([&s.rest]))
        .fold(0.0, |a, m| a + m * m)
        .sqrt()
}

fn estimate_from(samples: &[Sample], tilt: &NoiseTilt, episodes: usize, stages: Vec<Stage>) -> ImportanceEstimate {
    let n = samples.len() as f64;
    let weights: Vec<f64> = samples.iter().map(|s| s.weight(tilt)).collect();
    let terms: Vec<f64> = samples
        .iter()
        .zip(&weights)
        .map(|(s, w)| if s.collided { *w } else { 0.0 })
        .collect();
    let p = terms.iter().sum::<f64>() / n;
    let var = terms.iter().map(|t| (t - p) * (t - p)).sum::<f64>() / (n - 1.0).max(1.0);
    let se = (var / n).sqrt();
    let sum_w: f64 = weights.iter().sum();
    let sum_w2: f64 = weights.iter().map(|w| w * w).sum();
    ImportanceEstimate {
        probability: p,
        std_error: se,
        lower: (p - 1.96 * se).max(0.0),
        upper: p + 1.96 * se,
        hits: samples.iter().filter(|s| s.collided).count(),
        final_episodes: samples.len(),
        episodes,
        unjudged: samples.iter().filter(|s| !s.judged).count(),
        effective_sample_size: if sum_w2 > 0.0 { sum_w * sum_w / sum_w2 } else { 0.0 },
        predicted_rate: samples.iter().zip(&weights).map(|(s, w)| w * s.hazard).sum::<f64>() / n,
        stages,
        tilt: tilt.clone(),
    }
}

#[cfg(test)]
mod tests;
