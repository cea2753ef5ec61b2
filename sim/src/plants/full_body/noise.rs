//! Every random input of a full-body episode, drawn from the episode's seed in one place.
//!
//! Each [`NoiseSource`] has its own ChaCha8 stream (the episode seed, the source's stream
//! number), so switching one source off leaves every other source's draws as they were
//! (common random numbers: an ablation compares like with like), and every draw is a
//! standard normal whose count and sum of squares are kept ([`NoiseRecord`]): what an
//! episode drew can be listed, replayed from its seed, and re-weighted (a draw's log
//! density under N(0, 1) is −z²/2 − ln √(2π)).
//!
//! The sources, with where their magnitudes come from (robots/README.md):
//! - the per-episode efficiency factor (`drive.efficiency_spread`);
//! - the ground's traction and friction fields (`[terrain.random]` of the world: a
//!   spatially correlated Gaussian field, drawn per episode);
//! - the gyro's per-episode bias and its white noise (`odometry.gyro_bias`,
//!   `odometry.gyro_noise`);
//! - the screw-rate readings' noise (`odometry.speed_noise`);
//! - the scan fix's position and heading error (`scan.position_sigma`, `heading_sigma`).

use bliss_planner::terrain::RandomGround;
use bliss_planner::Vec2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

pub use crate::plants::noise::{NoiseMask, NoiseRecord, NoiseSource, NoiseTilt, SourceRecord, SourceTilt};

/// The ChaCha stream of a source (0 is left unused).
fn stream_of(source: NoiseSource) -> u64 {
    source.index() as u64 + 1
}

/// One source's stream of standard normal draws, shifted by the episode's tilt.
#[derive(Debug, Clone)]
struct Stream {
    rng: ChaCha8Rng,
    tilt: SourceTilt,
    record: SourceRecord,
}

impl Stream {
    fn new(seed: u64, source: NoiseSource, on: bool, tilt: &NoiseTilt) -> Stream {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream_of(source));
        Stream {
            rng,
            tilt: tilt.of(source).clone(),
            record: SourceRecord::empty(source, on),
        }
    }

    /// A standard normal draw plus the tilt's mean for it (0 when the source is off; the
    /// stream is not advanced then).
    fn normal(&mut self) -> f64 {
        if !self.record.on {
            return 0.0;
        }
        let z: f64 = self.rng.sample(StandardNormal);
        self.record.take(z, &self.tilt)
    }

    fn uniform(&mut self) -> f64 {
        self.rng.gen::<f64>()
    }
}

/// Random Fourier modes of a stationary Gaussian field with squared-exponential
/// covariance σ²·exp(−d²/2ℓ²) (Rahimi & Recht, NIPS 2007): f(p) = σ·√(2/M)·Σ cos(kᵢ·p + φᵢ)
/// with kᵢ ~ N(0, I/ℓ²) and φᵢ uniform. Its variance is σ² exactly and its covariance
/// tends to the kernel as M grows; every point of the plane has a value, so a leg that
/// drives off the map still has ground.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussianField {
    modes: Vec<(Vec2, f64)>,
    amplitude: f64,
}

/// Modes per field.
pub const FIELD_MODES: usize = 32;

impl GaussianField {
    /// The zero field.
    pub fn zero() -> GaussianField {
        GaussianField {
            modes: Vec::new(),
            amplitude: 0.0,
        }
    }

    fn draw(stream: &mut Stream, sigma: f64, correlation_length: f64) -> GaussianField {
        if !stream.record.on || sigma == 0.0 {
            return GaussianField::zero();
        }
        let modes = (0..FIELD_MODES)
            .map(|_| {
                let k = Vec2::new(stream.normal(), stream.normal()) * (1.0 / correlation_length);
                let phase = std::f64::consts::TAU * stream.uniform();
                (k, phase)
            })
            .collect();
        GaussianField {
            modes,
            amplitude: sigma * (2.0 / FIELD_MODES as f64).sqrt(),
        }
    }

    /// Whether the field is zero everywhere.
    pub fn is_zero(&self) -> bool {
        self.modes.is_empty()
    }

    /// The field at `p`.
    pub fn value(&self, p: Vec2) -> f64 {
        self.amplitude
            * self
                .modes
                .iter()
                .map(|(k, phase)| (k.dot(p) + phase).cos())
                .sum::<f64>()
    }

    /// The multiplier 1 + f(p), kept within [0.2, 2].
    pub fn factor(&self, p: Vec2) -> f64 {
        if self.is_zero() {
            1.0
        } else {
            (1.0 + self.value(p)).clamp(0.2, 2.0)
        }
    }
}

/// The random inputs of one full-body episode.
#[derive(Debug, Clone)]
pub struct EpisodeNoise {
    /// The episode's seed.
    pub seed: u64,
    /// The drive efficiency's factor this episode (1 + spread · z).
    pub efficiency_factor: f64,
    /// The gyro's bias this episode, rad/s.
    pub gyro_bias: f64,
    /// Multiplier of the screws' traction where they touch the ground.
    pub traction: GaussianField,
    /// Multiplier of the ground's Coulomb friction.
    pub friction: GaussianField,
    gyro: Stream,
    speed: Stream,
    scan: Stream,
    per_episode: Vec<(NoiseSource, Stream)>,
}

/// What the episode's magnitudes are (the robot's and the world's parameters).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseLevels {
    pub efficiency_spread: f64,
    pub gyro_bias: f64,
    pub ground: RandomGround,
}

impl EpisodeNoise {
    /// Draws the episode's per-episode inputs and opens its per-step streams; every draw
    /// of a tiltable source is shifted by `tilt` (which the caller has validated).
    pub fn new(seed: u64, levels: NoiseLevels, mask: NoiseMask, tilt: &NoiseTilt) -> EpisodeNoise {
        let stream = |s: NoiseSource| Stream::new(seed, s, mask.is_on(s), tilt);
        let mut efficiency = stream(NoiseSource::EfficiencyFactor);
        let mut bias = stream(NoiseSource::GyroBias);
        let mut traction = stream(NoiseSource::GroundTraction);
        let mut friction = stream(NoiseSource::GroundFriction);
        let ell = levels.ground.correlation_length;
        EpisodeNoise {
            seed,
            efficiency_factor: 1.0 + levels.efficiency_spread * efficiency.normal(),
            gyro_bias: levels.gyro_bias * bias.normal(),
            traction: GaussianField::draw(&mut traction, levels.ground.traction_spread, ell),
            friction: GaussianField::draw(&mut friction, levels.ground.friction_spread, ell),
            gyro: stream(NoiseSource::GyroNoise),
            speed: stream(NoiseSource::SpeedNoise),
            scan: stream(NoiseSource::ScanFix),
            per_episode: vec![
                (NoiseSource::EfficiencyFactor, efficiency),
                (NoiseSource::GyroBias, bias),
                (NoiseSource::GroundTraction, traction),
                (NoiseSource::GroundFriction, friction),
            ],
        }
    }

    /// A standard normal for the gyro's white noise.
    pub fn gyro_noise(&mut self) -> f64 {
        self.gyro.normal()
    }

    /// A standard normal for one screw-rate reading.
    pub fn speed_noise(&mut self) -> f64 {
        self.speed.normal()
    }

    /// Three standard normals for a scan fix: x, y, heading.
    pub fn scan_fix(&mut self) -> [f64; 3] {
        [self.scan.normal(), self.scan.normal(), self.scan.normal()]
    }

    /// What the episode has drawn so far, per source.
    pub fn record(&self) -> NoiseRecord {
        let mut sources: Vec<SourceRecord> = self
            .per_episode
            .iter()
            .map(|(_, st)| st.record.clone())
            .chain([
                self.gyro.record.clone(),
                self.speed.record.clone(),
                self.scan.record.clone(),
            ])
            .collect();
        sources.sort_by_key(|r| r.source.index());
        NoiseRecord {
            seed: self.seed,
            sources,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn levels() -> NoiseLevels {
        NoiseLevels {
            efficiency_spread: 0.01,
            gyro_bias: 0.0005,
            ground: RandomGround::default(),
        }
    }

    #[test]
    fn the_same_seed_draws_the_same_ground_and_another_seed_another() {
        let a = EpisodeNoise::new(7, levels(), NoiseMask::ALL_ON, &NoiseTilt::none());
        let b = EpisodeNoise::new(7, levels(), NoiseMask::ALL_ON, &NoiseTilt::none());
        let c = EpisodeNoise::new(8, levels(), NoiseMask::ALL_ON, &NoiseTilt::none());
        let points: Vec<Vec2> = (0..20).map(|i| Vec2::new(0.7 * i as f64, 0.3 * i as f64)).collect();
        let at = |n: &EpisodeNoise| points.iter().map(|&p| n.traction.factor(p)).collect::<Vec<_>>();
        assert_eq!(at(&a), at(&b));
        assert_ne!(at(&a), at(&c));
        assert_eq!(a.gyro_bias, b.gyro_bias);
        assert_ne!(a.gyro_bias, c.gyro_bias);
        // Traction and friction are independent fields.
        let fr: Vec<f64> = points.iter().map(|&p| a.friction.value(p)).collect();
        let tr: Vec<f64> = points.iter().map(|&p| a.traction.value(p)).collect();
        assert_ne!(fr, tr);
    }

    /// Over many episodes the field at a point has the spread asked for, and two points
    /// one correlation length apart correlate near exp(−½) ≈ 0.61, three apart near 0.
    #[test]
    fn the_field_has_its_spread_and_correlation_length() {
        let n = 4000;
        let (p, q1, q3) = (Vec2::new(2.0, 1.0), Vec2::new(3.0, 1.0), Vec2::new(2.0, 4.0));
        let mut sums = [0.0f64; 4];
        for seed in 0..n {
            let e = EpisodeNoise::new(seed, levels(), NoiseMask::ALL_ON, &NoiseTilt::none());
            let (a, b, c) = (e.traction.value(p), e.traction.value(q1), e.traction.value(q3));
            sums[0] += a * a;
            sums[1] += a * b;
            sums[2] += a * c;
            sums[3] += a;
        }
        let var = sums[0] / n as f64;
        let sd = var.sqrt();
        assert!((sd - 0.03).abs() < 0.003, "sd {sd}");
        let r1 = sums[1] / n as f64 / var;
        let r3 = sums[2] / n as f64 / var;
        assert!((r1 - (-0.5f64).exp()).abs() < 0.08, "correlation at ℓ: {r1}");
        assert!(r3.abs() < 0.08, "correlation at 3ℓ: {r3}");
        assert!((sums[3] / n as f64).abs() < 0.003, "mean {}", sums[3] / n as f64);
    }

    /// Switching a source off zeroes it and leaves every other source's draws unchanged.
    #[test]
    fn a_source_switched_off_leaves_the_others_as_they_were() {
        let mut all = EpisodeNoise::new(3, levels(), NoiseMask::ALL_ON, &NoiseTilt::none());
        let mut no_bias = EpisodeNoise::new(3, levels(), NoiseMask::without(&[NoiseSource::GyroBias]), &NoiseTilt::none());
        assert_eq!(no_bias.gyro_bias, 0.0);
        assert_ne!(all.gyro_bias, 0.0);
        assert_eq!(all.efficiency_factor, no_bias.efficiency_factor);
        let p = Vec2::new(1.0, 2.0);
        assert_eq!(all.traction.factor(p), no_bias.traction.factor(p));
        for _ in 0..10 {
            assert_eq!(all.gyro_noise(), no_bias.gyro_noise());
            assert_eq!(all.speed_noise(), no_bias.speed_noise());
        }
        assert_eq!(all.scan_fix(), no_bias.scan_fix());
        let flat = EpisodeNoise::new(3, levels(), NoiseMask::without(&[NoiseSource::GroundTraction]), &NoiseTilt::none());
        assert_eq!(flat.traction.factor(p), 1.0);
        let record = all.record();
        let speed = record
            .sources
            .iter()
            .find(|r| r.source == NoiseSource::SpeedNoise)
            .unwrap();
        assert_eq!(speed.draws, 10);
        assert!(speed.sum_squares > 0.0);
        assert_eq!(record.sources.len(), NoiseSource::FULL_BODY.len());
        let off = no_bias.record();
        assert!(
            !off.sources
                .iter()
                .find(|r| r.source == NoiseSource::GyroBias)
                .unwrap()
                .on
        );
    }
}
