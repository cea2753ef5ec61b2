//! The named random inputs of a plant, what an episode drew of each, and a mean shift of
//! them (a *tilt*) for importance sampling.
//!
//! Every random input of a plant is a standard normal draw of a named [`NoiseSource`]. A
//! [`SourceRecord`] keeps, per source, how many draws an episode took, their sum of squares,
//! the values of the first [`INDIVIDUAL_DRAWS`] and the sum of the rest: enough to evaluate
//! the likelihood ratio of the episode under any [`NoiseTilt`] after the fact.
//!
//! A tilt moves the mean of draw k of a source to μₖ (the first [`INDIVIDUAL_DRAWS`] each
//! their own, every later one a shared μ): the draw becomes x = z + μₖ with z ~ N(0, 1).
//! Its log likelihood ratio against the nominal N(0, 1) is μₖx − μₖ²/2, and an episode's is
//! the sum over its draws. Which draw is the k-th is decided by the episode's past, so the
//! product of the per-draw ratios is the episode's likelihood ratio even though the number
//! of draws is random. A tilt is drawn as a *defensive mixture* (Hesterberg 1995): each
//! episode is nominal with probability α (decided by its seed) and tilted otherwise, so
//! its importance weight p/q = 1 / (α + (1 − α)·e^L) is at most 1/α whatever the episode.
//! A *mirrored* tilt splits the tilted share evenly between μ and −μ, for collisions that
//! come from either sign of an input (a tunnel's two walls, reached by a heading error of
//! either sign): the weight is then 1 / (α + (1 − α)·(e^L₊ + e^L₋)/2).

use serde::{Deserialize, Serialize};

/// A named random input of a plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NoiseSource {
    /// Full body: the drive efficiency's per-episode factor.
    EfficiencyFactor,
    /// Full body: the ground's traction field.
    GroundTraction,
    /// Full body: the ground's friction field.
    GroundFriction,
    /// Full body: the gyro's bias, drawn once per episode.
    GyroBias,
    /// Full body: the gyro's white noise, every step.
    GyroNoise,
    /// Full body: the screw-rate readings' noise, every step and screw.
    SpeedNoise,
    /// Full body: the scan fix's error, every scan (x, y, heading).
    ScanFix,
    /// Point mass: the drift velocity drawn after every scan (x, y); under the `planner`
    /// error model also the fix's error.
    PointDrift,
    /// Point mass (`independent` error model): the scan fix's error (x, y).
    PointFix,
    /// Point mass: the white noise of every step (x, y).
    PointWhite,
}

impl NoiseSource {
    /// The full body's sources, in their stream order.
    pub const FULL_BODY: [NoiseSource; 7] = [
        Self::EfficiencyFactor,
        Self::GroundTraction,
        Self::GroundFriction,
        Self::GyroBias,
        Self::GyroNoise,
        Self::SpeedNoise,
        Self::ScanFix,
    ];

    /// The point mass's sources.
    pub const POINT_MASS: [NoiseSource; 3] = [Self::PointDrift, Self::PointFix, Self::PointWhite];

    pub fn label(self) -> &'static str {
        match self {
            Self::EfficiencyFactor => "efficiency factor",
            Self::GroundTraction => "ground traction field",
            Self::GroundFriction => "ground friction field",
            Self::GyroBias => "gyro bias",
            Self::GyroNoise => "gyro noise",
            Self::SpeedNoise => "speed noise",
            Self::ScanFix => "scan fix",
            Self::PointDrift => "point drift",
            Self::PointFix => "point fix",
            Self::PointWhite => "point white noise",
        }
    }

    /// Position in the source list (the full body's first, in stream order).
    pub(crate) fn index(self) -> usize {
        self as usize
    }

    /// Whether a tilt may move this source's mean. The ground fields' normals are the
    /// wave vectors of their Fourier modes: a shift of them changes the field's length
    /// scale, not its sign, so they are not tilted.
    pub fn tiltable(self) -> bool {
        !matches!(self, Self::GroundTraction | Self::GroundFriction)
    }
}

/// Which sources are on (all, unless an ablation switches some off).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct NoiseMask {
    off: u16,
}

impl NoiseMask {
    /// Every source on.
    pub const ALL_ON: NoiseMask = NoiseMask { off: 0 };

    /// These sources off, the rest on.
    pub fn without(sources: &[NoiseSource]) -> NoiseMask {
        NoiseMask {
            off: sources.iter().fold(0, |m, s| m | (1 << s.index())),
        }
    }

    pub fn is_on(self, source: NoiseSource) -> bool {
        self.off & (1 << source.index()) == 0
    }
}

/// Draws of a source whose values a record keeps one by one (and a tilt may shift one by
/// one); later draws are kept as a sum and share one shift.
pub const INDIVIDUAL_DRAWS: usize = 12;

/// One source's draws in an episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SourceRecord {
    pub source: NoiseSource,
    pub on: bool,
    /// Standard normal draws taken.
    pub draws: u64,
    /// Their sum of squares (the log density of all of them is −½ of it − draws · ln √(2π)).
    #[serde(with = "bliss_planner::serde_float")]
    pub sum_squares: f64,
    /// The first [`INDIVIDUAL_DRAWS`] draws.
    #[serde(default)]
    pub first: Vec<f64>,
    /// The sum of the later draws.
    #[serde(default, with = "bliss_planner::serde_float")]
    pub rest_sum: f64,
}

impl SourceRecord {
    /// A source with nothing drawn yet.
    pub fn empty(source: NoiseSource, on: bool) -> SourceRecord {
        SourceRecord {
            source,
            on,
            draws: 0,
            sum_squares: 0.0,
            first: Vec::new(),
            rest_sum: 0.0,
        }
    }

    /// Takes the standard normal `z` as the source's next draw, shifted by the tilt's mean
    /// for it; returns the draw.
    pub fn take(&mut self, z: f64, tilt: &SourceTilt) -> f64 {
        let x = z + tilt.mean(self.draws as usize);
        if self.first.len() < INDIVIDUAL_DRAWS {
            self.first.push(x);
        } else {
            self.rest_sum += x;
        }
        self.draws += 1;
        self.sum_squares += x * x;
        x
    }

    /// Draws after the individually kept ones.
    pub fn rest_draws(&self) -> u64 {
        self.draws - self.first.len() as u64
    }
}

/// The random inputs of an episode: its seed (from which every draw replays) and, per
/// source, what it drew.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NoiseRecord {
    pub seed: u64,
    pub sources: Vec<SourceRecord>,
}

impl NoiseRecord {
    /// The record of `source` (None when the plant has no such source).
    pub fn source(&self, source: NoiseSource) -> Option<&SourceRecord> {
        self.sources.iter().find(|r| r.source == source)
    }
}

/// The mean shift of one source's draws.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SourceTilt {
    /// The mean of draw k, for k below its length (at most [`INDIVIDUAL_DRAWS`]).
    pub first: Vec<f64>,
    /// The mean of every later draw.
    pub rest: f64,
}

impl SourceTilt {
    /// No shift.
    pub const NONE: SourceTilt = SourceTilt {
        first: Vec::new(),
        rest: 0.0,
    };

    /// The mean of draw `k`.
    pub fn mean(&self, k: usize) -> f64 {
        if k < INDIVIDUAL_DRAWS {
            self.first.get(k).copied().unwrap_or(0.0)
        } else {
            self.rest
        }
    }

    /// Whether it shifts nothing.
    pub fn is_zero(&self) -> bool {
        self.rest == 0.0 && self.first.iter().all(|&m| m == 0.0)
    }

    /// log q/p of a record's draws: Σ μₖxₖ − μₖ²/2.
    fn log_ratio(&self, r: &SourceRecord) -> f64 {
        let individual: f64 = r
            .first
            .iter()
            .enumerate()
            .map(|(k, &x)| {
                let m = self.mean(k);
                m * x - 0.5 * m * m
            })
            .sum();
        individual + self.rest * r.rest_sum - 0.5 * self.rest * self.rest * r.rest_draws() as f64
    }
}

static NO_TILT: SourceTilt = SourceTilt::NONE;

/// Why a tilt is not usable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TiltError {
    #[error("the {} cannot be tilted (its draws are a field's wave vectors)", .0.label())]
    NotTiltable(NoiseSource),
    #[error("the {} is tilted twice", .0.label())]
    Repeated(NoiseSource),
    #[error("a tilt's mean must be finite, the {} has {value}", .input.label())]
    NotFinite { input: NoiseSource, value: f64 },
    #[error("the {} has {count} individual means, at most {INDIVIDUAL_DRAWS} are kept", .input.label())]
    TooManyMeans { input: NoiseSource, count: usize },
    #[error("the defensive share must be in [0, 1), got {0}")]
    Defensive(f64),
}

/// A mean shift of a plant's random inputs, drawn as a defensive mixture (module docs).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct NoiseTilt {
    /// The shifted sources (the others are nominal).
    pub sources: Vec<(NoiseSource, SourceTilt)>,
    /// The share α of episodes drawn nominal.
    pub defensive: f64,
    /// Half of the tilted episodes draw from the negated shift −μ (module docs).
    #[serde(default)]
    pub mirrored: bool,
}

impl NoiseTilt {
    /// The nominal distribution.
    pub fn none() -> NoiseTilt {
        NoiseTilt::default()
    }

    /// Checks the tilt's sources and means.
    pub fn validate(&self) -> Result<(), TiltError> {
        if !(0.0..1.0).contains(&self.defensive) {
            return Err(TiltError::Defensive(self.defensive));
        }
        for (i, (s, t)) in self.sources.iter().enumerate() {
            if self.sources[..i].iter().any(|(o, _)| o == s) {
                return Err(TiltError::Repeated(*s));
            }
            if !s.tiltable() && !t.is_zero() {
                return Err(TiltError::NotTiltable(*s));
            }
            if t.first.len() > INDIVIDUAL_DRAWS {
                return Err(TiltError::TooManyMeans {
                    input: *s,
                    count: t.first.len(),
                });
            }
            if let Some(&m) = t.first.iter().chain([&t.rest]).find(|m| !m.is_finite()) {
                return Err(TiltError::NotFinite { input: *s, value: m });
            }
        }
        Ok(())
    }

    /// Whether it shifts nothing.
    pub fn is_zero(&self) -> bool {
        self.sources.iter().all(|(_, t)| t.is_zero())
    }

    /// The shift of `source` (none when not listed).
    pub fn of(&self, source: NoiseSource) -> &SourceTilt {
        self.sources
            .iter()
            .find(|(s, _)| *s == source)
            .map(|(_, t)| t)
            .unwrap_or(&NO_TILT)
    }

    /// What the episode of `seed` draws from: this tilt, or (its defensive share of
    /// episodes, chosen by a hash of the seed) the nominal distribution.
    pub fn for_episode(&self, seed: u64) -> NoiseTilt {
        let u = unit_hash(seed);
        if self.is_zero() || u < self.defensive {
            NoiseTilt::none()
        } else if self.mirrored && u < self.defensive + 0.5 * (1.0 - self.defensive) {
            self.negated()
        } else {
            NoiseTilt {
                mirrored: false,
                ..self.clone()
            }
        }
    }

    /// The shift −μ, pure (not mirrored).
    pub fn negated(&self) -> NoiseTilt {
        NoiseTilt {
            sources: self
                .sources
                .iter()
                .map(|(s, t)| {
                    (
                        *s,
                        SourceTilt {
                            first: t.first.iter().map(|m| -m).collect(),
                            rest: -t.rest,
                        },
                    )
                })
                .collect(),
            defensive: self.defensive,
            mirrored: false,
        }
    }

    /// log q/p of an episode's draws under the (pure, unmirrored) tilt μ, q its shifted
    /// distribution.
    pub fn log_ratio(&self, record: &NoiseRecord) -> f64 {
        record.sources.iter().map(|r| self.of(r.source).log_ratio(r)).sum()
    }

    /// The episode's importance weight p/q under the defensive mixture
    /// q = α·p + (1 − α)·q_tilt: 1 / (α + (1 − α)·e^L), at most 1/α; mirrored,
    /// q_tilt is the even mixture of the shifts μ and −μ.
    pub fn weight(&self, record: &NoiseRecord) -> f64 {
        if self.is_zero() {
            return 1.0;
        }
        let tilted = if self.mirrored {
            0.5 * (self.log_ratio(record).exp() + self.negated().log_ratio(record).exp())
        } else {
            self.log_ratio(record).exp()
        };
        1.0 / (self.defensive + (1.0 - self.defensive) * tilted)
    }
}

/// A number in [0, 1) from a seed (SplitMix64 of it, a stream apart from the plants').
fn unit_hash(seed: u64) -> f64 {
    let mut z = seed.wrapping_add(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::StandardNormal;

    fn tilt(first: Vec<f64>, rest: f64) -> NoiseTilt {
        NoiseTilt {
            sources: vec![(NoiseSource::GyroNoise, SourceTilt { first, rest })],
            defensive: 0.0,
            mirrored: false,
        }
    }

    /// The log ratio from the record equals the sum of the per-draw log densities.
    #[test]
    fn the_log_ratio_from_the_record_is_the_sum_over_the_draws() {
        let t = tilt(vec![0.5, -1.0, 0.25], 0.3);
        let mut r = SourceRecord::empty(NoiseSource::GyroNoise, true);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut direct = 0.0;
        for k in 0..40 {
            let x = r.take(rng.sample(StandardNormal), t.of(NoiseSource::GyroNoise));
            let m = t.of(NoiseSource::GyroNoise).mean(k);
            // log N(x; m, 1) − log N(x; 0, 1)
            direct += -0.5 * (x - m) * (x - m) + 0.5 * x * x;
        }
        let record = NoiseRecord {
            seed: 4,
            sources: vec![r],
        };
        assert!((t.log_ratio(&record) - direct).abs() < 1e-9, "{} vs {direct}", t.log_ratio(&record));
    }

    /// E_q[w] = 1 and E_q[w·1{x₀ > 2}] = P_p(x₀ > 2): the weights re-weight a tilted sample
    /// to the nominal one (here by plain sampling of one shifted draw plus nominal others).
    #[test]
    fn weighted_tilted_draws_estimate_the_nominal_tail() {
        let t = NoiseTilt {
            sources: vec![(NoiseSource::GyroBias, SourceTilt { first: vec![2.0], rest: 0.0 })],
            defensive: 0.1,
            mirrored: false,
        };
        let n = 40_000;
        let (mut sum_w, mut sum_hit) = (0.0, 0.0);
        for seed in 0..n {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let applied = t.for_episode(seed);
            let mut r = SourceRecord::empty(NoiseSource::GyroBias, true);
            let x = r.take(rng.sample(StandardNormal), applied.of(NoiseSource::GyroBias));
            let record = NoiseRecord {
                seed,
                sources: vec![r],
            };
            let w = t.weight(&record);
            assert!(w <= 1.0 / t.defensive + 1e-9);
            sum_w += w;
            if x > 2.0 {
                sum_hit += w;
            }
        }
        let mean_w = sum_w / n as f64;
        let p = sum_hit / n as f64;
        assert!((mean_w - 1.0).abs() < 0.03, "mean weight {mean_w}");
        // P(Z > 2) = 0.02275.
        assert!((p - 0.02275).abs() < 0.002, "tail {p}");
    }

    /// Mirrored: with collisions at both tails (|x₀| > 2.5), the mixture of ±μ re-weights
    /// to the nominal two-sided tail, half the tilted episodes draw −μ, and the one-sided
    /// tilt's estimate from the same episodes misses the other tail almost entirely.
    #[test]
    fn a_mirrored_tilt_estimates_both_tails() {
        let mirrored = NoiseTilt {
            sources: vec![(NoiseSource::GyroBias, SourceTilt { first: vec![2.5], rest: 0.0 })],
            defensive: 0.1,
            mirrored: true,
        };
        let n = 40_000;
        let (mut sum_hit, mut negative) = (0.0, 0usize);
        for seed in 0..n {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let applied = mirrored.for_episode(seed);
            negative += (applied.of(NoiseSource::GyroBias).mean(0) < 0.0) as usize;
            let mut r = SourceRecord::empty(NoiseSource::GyroBias, true);
            let x = r.take(rng.sample(StandardNormal), applied.of(NoiseSource::GyroBias));
            let w = mirrored.weight(&NoiseRecord { seed, sources: vec![r] });
            assert!(w <= 1.0 / mirrored.defensive + 1e-9);
            if x.abs() > 2.5 {
                sum_hit += w;
            }
        }
        // P(|Z| > 2.5) = 0.012419.
        let p = sum_hit / n as f64;
        assert!((p - 0.012419).abs() < 0.0006, "two-sided tail {p}");
        assert!((negative as f64 / n as f64 - 0.45).abs() < 0.015, "{negative}");
    }

    #[test]
    fn a_field_or_a_repeated_source_is_refused() {
        let field = NoiseTilt {
            sources: vec![(NoiseSource::GroundTraction, SourceTilt { first: vec![], rest: 1.0 })],
            defensive: 0.0,
            mirrored: false,
        };
        assert_eq!(field.validate(), Err(TiltError::NotTiltable(NoiseSource::GroundTraction)));
        let mut twice = tilt(vec![1.0], 0.0);
        twice.sources.push(twice.sources[0].clone());
        assert_eq!(twice.validate(), Err(TiltError::Repeated(NoiseSource::GyroNoise)));
        assert!(tilt(vec![f64::NAN], 0.0).validate().is_err());
        assert!(NoiseTilt { defensive: 1.0, ..tilt(vec![], 1.0) }.validate().is_err());
        assert!(tilt(vec![0.1; INDIVIDUAL_DRAWS], 0.2).validate().is_ok());
    }

    #[test]
    fn the_defensive_share_of_episodes_is_nominal() {
        let t = NoiseTilt {
            defensive: 0.25,
            ..tilt(vec![1.0], 0.0)
        };
        let nominal = (0..8000).filter(|&s| t.for_episode(s).is_zero()).count();
        assert!((nominal as f64 / 8000.0 - 0.25).abs() < 0.02, "{nominal}");
    }
}
