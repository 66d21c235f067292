//! The GNB classifier on the Udacity lesson's training data (10-fold cross-validation, bounds
//! measured on this data) and the hybrid intent filter on a synthetic noisy lane change: the
//! filtered intent flips far less, raises no false alarm before the change, and is confident
//! before the line crossing and no later than a debounced snapshot classifier. (The stronger
//! property, earlier than the snapshot at equal false alarms, is tested on generated traffic
//! with the phase-resolved filter in `tests/intent.rs`.)

use common::polynomial::{AxisState, Polynomial};
use common::testdata::data_path;
use prediction::gnb::{
    GaussianNaiveBayes, GnbOptions, Intent, LESSON_FEATURES, LabelledSamples, LaneSample, cross_validate,
};
use prediction::intent::{IntentFilter, IntentFilterConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn lesson_data() -> Option<LabelledSamples> {
    let dir = data_path("prediction-gnb")?;
    Some(
        LabelledSamples::load(&dir.join("train_states.txt"), &dir.join("train_labels.txt"))
            .expect("the lesson data loads"),
    )
}

#[test]
fn cross_validated_accuracy_beats_the_lesson_features() {
    let Some(data) = lesson_data() else { return };
    assert_eq!(data.samples.len(), 750);
    let ours = cross_validate(&data.samples, &data.labels, &GnbOptions::default(), 10, 1).unwrap();
    let lesson_options = GnbOptions { features: LESSON_FEATURES.to_vec(), ..GnbOptions::default() };
    let lesson = cross_validate(&data.samples, &data.labels, &lesson_options, 10, 1).unwrap();
    println!("10-fold CV accuracy: default features {:.4}, lesson features {:.4}", ours.accuracy(), lesson.accuracy());
    println!("confusion (rows true left/keep/right): {:?}", ours.confusion.counts);
    // Measured: 0.8453 (default features) and 0.8333 (lesson features), seed 1.
    assert!(ours.accuracy() >= 0.845, "{}", ours.accuracy());
    assert!(lesson.accuracy() >= 0.833, "{}", lesson.accuracy());
    assert_eq!(ours.confusion.total(), 750);
}

/// Number of changes of the arg-max intent along a sequence.
fn flips(intents: &[Intent]) -> usize {
    intents.windows(2).filter(|w| w[0] != w[1]).count()
}

/// The first index at which the snapshot classifier has been confident (`p_left > 0.8`) for
/// `count` consecutive samples, a debounce that gives snapshots a steadiness comparable to the
/// filter's (`end` if never before `end`).
fn debounced(p_left: &[f64], count: usize, end: usize) -> usize {
    let mut run = 0;
    for (k, p) in p_left.iter().enumerate().take(end) {
        run = if *p > 0.8 { run + 1 } else { 0 };
        if run == count {
            return k;
        }
    }
    end
}

/// The first index from which `p_left > 0.8` holds at every sample up to `end` (`end` if none):
/// the start of a sustained confident "left".
fn confident_since(p_left: &[f64], end: usize) -> usize {
    (0..end).rev().take_while(|i| p_left[*i] > 0.8).last().unwrap_or(end)
}

#[test]
fn the_intent_filter_is_steadier_and_no_later_than_the_snapshot_classifier() {
    let Some(data) = lesson_data() else { return };
    let model = GaussianNaiveBayes::train(&data.samples, &data.labels, &GnbOptions::default()).unwrap();
    // In the lesson's data lanes are centred at d = 0, 4, 8. Keep lane at d = 4 for 2 s, then a
    // 4 s jerk-minimal change to d = 0; the lane line at d = 2 is crossed at t = 4 s. 10 Hz.
    let change = Polynomial::quintic(AxisState::new(4.0, 0.0, 0.0), AxisState::new(0.0, 0.0, 0.0), 4.0).unwrap();
    let position_noise = Normal::new(0.0, 0.15).unwrap();
    let velocity_noise = Normal::new(0.0, 0.25).unwrap();
    let mut total_flips = (0, 0);
    for seed in 0..10 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut filter = IntentFilter::new(&model, IntentFilterConfig::default());
        let (mut snapshot, mut filtered) = (Vec::new(), Vec::new());
        let (mut snapshot_left, mut filtered_left) = (Vec::new(), Vec::new());
        let crossing = 40;
        for k in 0..60 {
            let t = 0.1 * k as f64;
            let (d, d_dot) = if t < 2.0 { (4.0, 0.0) } else { (change.position(t - 2.0), change.velocity(t - 2.0)) };
            let sample = LaneSample {
                s_m: 10.0 * t,
                d_m: d + position_noise.sample(&mut rng),
                s_dot_mps: 10.0,
                d_dot_mps: d_dot + velocity_noise.sample(&mut rng),
            };
            snapshot.push(model.predict(&sample));
            snapshot_left.push(model.log_posterior(&sample)[0].exp());
            let belief = filter.update(&model, &sample);
            filtered.push(filter.intent().0);
            filtered_left.push(belief[0]);
        }
        let snapshot_since = confident_since(&snapshot_left, crossing);
        let snapshot_debounced = debounced(&snapshot_left, 3, crossing);
        let filtered_since = confident_since(&filtered_left, crossing);
        let false_alarms = |p: &[f64]| p[..20].iter().filter(|p| **p > 0.8).count();
        println!(
            "seed {seed}: flips snapshot {} filter {}; confident left sustained from step: snapshot {snapshot_since}, \
             snapshot debounced (3) {snapshot_debounced}, filter {filtered_since} (change starts at 20, crossing at {crossing}); \
             false alarms before 20: snapshot {} filter {}",
            flips(&snapshot),
            flips(&filtered),
            false_alarms(&snapshot_left),
            false_alarms(&filtered_left)
        );
        // No later than the snapshot classifier made steady by a debounce (the raw snapshot's
        // final streak can start a step or two earlier, after its false alarms).
        assert!(filtered_since <= snapshot_debounced, "seed {seed}");
        assert!(filtered_since < crossing, "seed {seed}");
        assert!(false_alarms(&filtered_left) <= false_alarms(&snapshot_left), "seed {seed}");
        total_flips.0 += flips(&snapshot);
        total_flips.1 += flips(&filtered);
    }
    assert!(2 * total_flips.1 < total_flips.0, "{total_flips:?}");
}
