use super::*;
use crate::plants::noise::SourceRecord;

fn sample(score: f64, bias: f64) -> Sample {
    let mut r = SourceRecord::empty(NoiseSource::GyroBias, true);
    r.take(bias, &SourceTilt::NONE);
    Sample {
        collided: score <= 0.0,
        judged: true,
        score,
        hazard: 0.0,
        record: Some(NoiseRecord {
            seed: 0,
            sources: vec![r],
        }),
    }
}

/// The elite is the smallest-score fraction, or every collision once that many collide.
#[test]
fn the_elite_is_the_closest_fraction_or_the_collisions() {
    let samples: Vec<Sample> = (0..20).map(|i| sample(0.1 * i as f64 + 0.05, 0.0)).collect();
    let (level, elite) = elite_of(&samples, 0.1);
    assert_eq!(elite.len(), 2);
    assert!((level - 0.15).abs() < 1e-12, "{level}");
    let mut hit: Vec<Sample> = (0..20).map(|i| sample(0.1 * i as f64 + 0.05, 0.0)).collect();
    for s in hit.iter_mut().take(5) {
        s.score = -0.01;
        s.collided = true;
    }
    let (level, elite) = elite_of(&hit, 0.1);
    assert!(level <= 0.0);
    assert_eq!(elite.len(), 5, "every collision is elite");
}

/// The new mean is the elite's weighted mean of the draw, blended with the old mean.
#[test]
fn the_update_moves_each_mean_to_the_elites_weighted_mean() {
    let elite = [sample(0.0, 2.0), sample(0.0, 1.0)];
    let weighted: Vec<(&Sample, f64)> = vec![(&elite[0], 1.0), (&elite[1], 3.0)];
    let settings = ImportanceSettings {
        smoothing: 0.5,
        ..Default::default()
    };
    let old = NoiseTilt {
        sources: vec![(
            NoiseSource::GyroBias,
            SourceTilt {
                first: vec![1.0],
                rest: 0.0,
            },
        )],
        defensive: 0.2,
        mirrored: false,
    };
    let new = updated(&old, &weighted, &settings);
    // Weighted mean (2·1 + 1·3)/4 = 1.25, blended half with 1.0.
    let m = new.of(NoiseSource::GyroBias).mean(0);
    assert!((m - 1.125).abs() < 1e-12, "{m}");
    assert_eq!(new.defensive, 0.2);
    let clipped = updated(
        &NoiseTilt::none(),
        &[(&sample(0.0, 100.0), 1.0)],
        &ImportanceSettings { smoothing: 1.0, ..Default::default() },
    );
    assert_eq!(clipped.of(NoiseSource::GyroBias).mean(0), 4.0);
}

/// Mirrored, an elite from both sides (gyro bias +2 and −2, as from a tunnel's two walls)
/// folds onto one side: the new mean is 2 in size, where the plain update's is 0; once the
/// shift has a side, an episode explained by −μ folds onto +μ.
#[test]
fn the_mirrored_update_folds_both_sides_onto_one() {
    let elite = [sample(-0.1, 2.0), sample(0.0, -2.0), sample(0.05, 2.2)];
    let weighted: Vec<(&Sample, f64)> = elite.iter().map(|s| (s, 1.0)).collect();
    let settings = ImportanceSettings { smoothing: 1.0, ..Default::default() };
    let mirrored = NoiseTilt { mirrored: true, ..NoiseTilt::none() };
    let folded = updated(&mirrored, &weighted, &settings).of(NoiseSource::GyroBias).mean(0);
    assert!((folded - 6.2 / 3.0).abs() < 1e-12, "{folded}");
    let plain = updated(&NoiseTilt::none(), &weighted, &settings).of(NoiseSource::GyroBias).mean(0);
    assert!((plain - 2.2 / 3.0).abs() < 1e-12, "{plain}");
    let shifted = NoiseTilt {
        sources: vec![(NoiseSource::GyroBias, SourceTilt { first: vec![-1.0], rest: 0.0 })],
        defensive: 0.2,
        mirrored: true,
    };
    let next = updated(&shifted, &weighted, &settings).of(NoiseSource::GyroBias).mean(0);
    assert!((next + 6.2 / 3.0).abs() < 1e-12, "{next}");
}

/// With the significance test (3 standard errors): an elite of 20 whose gyro-bias draws are
/// the nominal's (a draw the collisions do not depend on) leaves the bias unshifted; an
/// elite whose draws sit at 1.5 ± 0.3 shifts it. With the test off (0) the noise becomes a
/// shift.
#[test]
fn only_a_significant_elite_mean_becomes_a_shift() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut normal = || -> f64 { rng.sample(rand_distr::StandardNormal) };
    let noise: Vec<Sample> = (0..20).map(|_| sample(0.1, normal())).collect();
    let signal: Vec<Sample> = (0..20).map(|_| sample(0.1, 1.5 + 0.3 * normal())).collect();
    let settings = ImportanceSettings { smoothing: 1.0, significance: 3.0, ..Default::default() };
    let mean = |e: &[Sample], s: &ImportanceSettings| {
        let weighted: Vec<(&Sample, f64)> = e.iter().map(|s| (s, 1.0)).collect();
        updated(&NoiseTilt::none(), &weighted, s).of(NoiseSource::GyroBias).mean(0)
    };
    let raw: f64 = noise.iter().map(|s| s.record.as_ref().unwrap().sources[0].first[0]).sum::<f64>() / 20.0;
    assert!(raw.abs() > 0.05, "the noise's mean {raw} should be visible, or the test shows nothing");
    assert_eq!(mean(&noise, &settings), 0.0);
    let shifted = mean(&signal, &settings);
    assert!((shifted - 1.5).abs() < 0.3, "{shifted}");
    let untested = ImportanceSettings { significance: 0.0, ..settings };
    assert!((mean(&noise, &untested) - raw).abs() < 1e-12);
}

/// Mirrored with the significance test, before any shift: an elite whose gyro bias is ±2
/// (either wall) among twelve nominal gyro-noise draws folds by the bias's sign (its mean
/// square stands out), so the new bias mean is about 2 and no noise draw is shifted.
/// Unfolded, the two sides cancel and the mean stays near 0.
#[test]
fn a_mirrored_first_update_folds_by_the_draw_that_carries_the_side() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let elite: Vec<Sample> = (0..20)
        .map(|i| {
            let mut bias = SourceRecord::empty(NoiseSource::GyroBias, true);
            let side = if i % 2 == 0 { 1.0 } else { -1.0 };
            bias.take(side * (2.0 + 0.3 * rng.sample::<f64, _>(rand_distr::StandardNormal)), &SourceTilt::NONE);
            let mut noise = SourceRecord::empty(NoiseSource::GyroNoise, true);
            for _ in 0..12 {
                noise.take(rng.sample(rand_distr::StandardNormal), &SourceTilt::NONE);
            }
            Sample {
                collided: false,
                judged: true,
                score: 0.1,
                hazard: 0.0,
                record: Some(NoiseRecord { seed: 0, sources: vec![bias, noise] }),
            }
        })
        .collect();
    let weighted: Vec<(&Sample, f64)> = elite.iter().map(|s| (s, 1.0)).collect();
    let settings = ImportanceSettings { smoothing: 1.0, mirrored: true, significance: 3.0, ..Default::default() };
    let new = updated(&NoiseTilt { mirrored: true, ..NoiseTilt::none() }, &weighted, &settings);
    let bias = new.of(NoiseSource::GyroBias).mean(0);
    assert!((bias.abs() - 2.0).abs() < 0.3, "{bias}");
    let noise = new.of(NoiseSource::GyroNoise);
    assert!((0..12).all(|k| noise.mean(k) == 0.0), "{noise:?}");
    let unfolded = updated(&NoiseTilt::none(), &weighted, &ImportanceSettings { smoothing: 1.0, ..Default::default() });
    assert!(unfolded.of(NoiseSource::GyroBias).mean(0).abs() < 0.5);
}

/// With every weight 1 the estimate is the plain rate and its standard error the
/// binomial one.
#[test]
fn untilted_the_estimate_is_the_plain_rate() {
    let samples: Vec<Sample> = (0..100).map(|i| sample(if i < 10 { -0.1 } else { 1.0 }, 0.0)).collect();
    let e = estimate_from(&samples, &NoiseTilt::none(), 100, Vec::new());
    assert!((e.probability - 0.1).abs() < 1e-12);
    let binomial = (0.1f64 * 0.9 / 99.0).sqrt();
    assert!((e.std_error - binomial).abs() < 1e-9, "{} vs {binomial}", e.std_error);
    assert!((e.effective_sample_size - 100.0).abs() < 1e-9);
    assert_eq!(e.hits, 10);
}

#[test]
fn bad_settings_are_refused() {
    for s in [
        ImportanceSettings { stage_runs: 5, ..Default::default() },
        ImportanceSettings { elite_fraction: 0.0, ..Default::default() },
        ImportanceSettings { defensive: 0.0, ..Default::default() },
        ImportanceSettings { smoothing: 1.5, ..Default::default() },
        ImportanceSettings { max_shift: f64::NAN, ..Default::default() },
        ImportanceSettings { significance: -1.0, ..Default::default() },
    ] {
        assert!(s.validate().is_err(), "{s:?}");
    }
    assert!(ImportanceSettings::default().validate().is_ok());
}
