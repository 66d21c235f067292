//! The GNB training files (`train_states.txt`: `s, d, s_dot, d_dot`; `train_labels.txt`: `left`,
//! `keep` or `right`), split at the first NUL byte. A rejected pair names one of the files and a
//! line of it; an accepted one trains a classifier (or says why it cannot) whose posteriors on
//! the training rows are finite and sum to 1.
#![no_main]

use drive_stack_fuzz::{assert_located_in, split_pair};
use libfuzzer_sys::fuzz_target;
use prediction::gnb::{GaussianNaiveBayes, GnbOptions, LabelledSamples};

/// The names the two files are given.
const STATES: &str = "fuzz-states";
const LABELS: &str = "fuzz-labels";

/// Largest training set that is trained on (one input stays fast).
const MAX_TRAINED: usize = 512;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let (states, labels) = split_pair(text);
    match LabelledSamples::parse(states, STATES, labels, LABELS) {
        Ok(set) => {
            assert_eq!(set.samples.len(), set.labels.len());
            if set.samples.len() > MAX_TRAINED {
                return;
            }
            match GaussianNaiveBayes::train(&set.samples, &set.labels, &GnbOptions::default()) {
                Ok(classifier) => {
                    for sample in &set.samples {
                        let posterior = classifier.log_posterior(sample);
                        assert!(posterior.iter().all(|p| p.is_finite() && *p <= 1e-9), "{posterior:?} for {sample:?}");
                        let total: f64 = posterior.iter().map(|p| p.exp()).sum();
                        assert!((total - 1.0).abs() < 1e-9, "posteriors sum to {total} for {sample:?}");
                        let _ = classifier.predict(sample);
                    }
                }
                Err(error) => assert!(!error.to_string().is_empty()),
            }
        }
        Err(error) => {
            let text = if error.file == LABELS { labels } else { states };
            assert_located_in(&error, if error.file == LABELS { LABELS } else { STATES }, text);
        }
    }
});
