//! The decision between the motion components: the subsample test of every step (the outlier
//! particles against the nominal ones), the exact test of an ambiguous step on the whole set,
//! and the fixed-lag alternative hypothesis that is kept for a few steps and takes over when the
//! later observations favour it.

use super::ParticleFilter;
use super::math::{exp_below_max, exp_nonpositive, log_sum_exp, log_sum_exp_sum};
use super::motion::{MotionComponent, OutlierPlan, StepMotion};
use super::particles::Particles;

/// The alternative motion hypothesis of the fixed-lag decision: the particle set that an earlier
/// step's runner-up motion component produced, moved nominally since.
#[derive(Debug, Clone)]
pub(super) struct Alternative {
    particles: Particles,
    /// `ln w_i`, normalised.
    log_weights: Vec<f64>,
    /// ln of its posterior mass over the main set's, accumulated since it branched off.
    log_odds: f64,
    /// Steps of evidence still to come before the alternative is dropped.
    steps_left: u32,
}

/// The motion components, in the order of their indices.
const MOTION_COMPONENTS: [MotionComponent; 3] =
    [MotionComponent::Nominal, MotionComponent::Hold, MotionComponent::Spread];

/// The component with the largest of `log_masses`; a tie keeps the earlier (nominal first).
fn heaviest_component(log_masses: &[f64; 3]) -> MotionComponent {
    let mut winner = MotionComponent::Nominal;
    for component in MOTION_COMPONENTS {
        if log_masses[component as usize] > log_masses[winner as usize] {
            winner = component;
        }
    }
    winner
}

/// One candidate of the exact motion-component test.
struct Branch {
    component: MotionComponent,
    particles: Particles,
    log_likelihoods: Vec<f64>,
    log_mass: f64,
}

impl ParticleFilter {
    /// Collapses the step's posterior onto one motion component, given the `log_likelihoods` of
    /// the predicted set (outliers included), which it leaves as those of the chosen set. The
    /// subsample test picks a winner; when another component is not ruled out, the exact test
    /// decides and may return the runner-up as the alternative of the fixed-lag decision.
    pub(super) fn decide_motion_component(
        &mut self,
        motion: StepMotion,
        log_likelihoods: &mut Vec<f64>,
    ) -> (MotionComponent, Option<Alternative>) {
        let estimated = self.estimate_component_log_masses(log_likelihoods);
        let winner = heaviest_component(&estimated);
        // The other components the subsample cannot rule out (posterior probability above
        // the threshold) are tested exactly and the runner-up is kept (fixed-lag decision).
        let keep_log_odds = self.config.motion_hypothesis_min_probability.ln();
        let ambiguous = self.config.motion_hypothesis_lag_steps > 0
            && MOTION_COMPONENTS
                .iter()
                .any(|&c| c != winner && estimated[c as usize] - estimated[winner as usize] > keep_log_odds);
        if winner == MotionComponent::Nominal || ambiguous {
            // The outliers moved back are nominal draws: score them where they are.
            self.restore_outliers();
            let mut scratch = std::mem::take(&mut self.fit_scratch);
            let restored = self.outlier_offsets.iter().map(|&(index, _, _)| index);
            self.refit_particles(restored, &mut scratch, log_likelihoods);
            self.fit_scratch = scratch;
        }
        let (component, alternative) = if ambiguous {
            self.exact_motion_test(&estimated, keep_log_odds, motion, log_likelihoods)
        } else {
            if winner != MotionComponent::Nominal {
                // The control was wrong: the few outliers detected it, now the whole
                // previous set (still in `spare`) is moved by the winning component.
                std::mem::swap(&mut self.particles, &mut self.spare);
                self.diagnostics.motion_outliers = self.predict(motion, OutlierPlan::All(winner));
                std::mem::swap(&mut self.particles, &mut self.spare);
                self.compute_log_likelihoods(log_likelihoods);
            }
            (winner, None)
        };
        self.diagnostics.motion_component = component;
        (component, alternative)
    }

    /// ln of the prior of `component` in a step that tests the control.
    pub(super) fn component_log_prior(&self, component: MotionComponent) -> f64 {
        let prior = self.config.motion_outlier_prior;
        match component {
            MotionComponent::Nominal => (1.0 - prior).ln(),
            MotionComponent::Hold | MotionComponent::Spread => (0.5 * prior).ln(),
        }
    }

    /// Estimates the log posterior masses (up to a common constant) of the motion components
    /// from the particles that sampled them, before the weights are updated: the Bayes
    /// comparison of "the control was right", "the translation did not happen" and "the
    /// translation was anything" given all observations of the step. Every particle counts with
    /// its component's prior share over its share of the particles (`1 - prior` for the nominal
    /// one, `prior / 2` for each outlier one).
    fn estimate_component_log_masses(&mut self, log_likelihoods: &[f64]) -> [f64; 3] {
        let n = log_likelihoods.len();
        let flags = &self.outlier_flags;
        // Every outlier, and the nominal particle after each (a systematic subsample of the
        // nominal ones, as the outliers are evenly spread): the nominal mass is estimated from as
        // many particles as the outlier masses, which keeps the test at a few percent of a step.
        self.indices.clear();
        for &(index, _, _) in &self.outlier_offsets {
            self.indices.push(index);
            // `(index + 1) % n` without the division (`index` is below `n`).
            let next = if index + 1 < n { index + 1 } else { (index + 1) % n };
            if flags[next] == MotionComponent::Nominal {
                self.indices.push(next);
            }
        }
        let mut counts = [0usize; 3];
        for &index in &self.indices {
            counts[flags[index] as usize] += 1;
        }
        let mut log_factors = [f64::NEG_INFINITY; 3];
        for component in MOTION_COMPONENTS {
            let k = component as usize;
            if counts[k] > 0 {
                log_factors[k] = self.component_log_prior(component) - (counts[k] as f64).ln();
            }
        }
        // The posteriors gathered, their exponentials below the largest computed vectorised, then
        // added per component in the order of the subsample, as one loop would.
        let mut terms = std::mem::take(&mut self.subsample_terms);
        terms.clear();
        terms.extend(
            self.indices.iter().map(|&i| self.log_weights[i] + log_likelihoods[i] + log_factors[flags[i] as usize]),
        );
        let max = exp_below_max(&mut terms);
        let mut masses = [0.0; 3];
        if max.is_finite() {
            for (&i, &term) in self.indices.iter().zip(&terms) {
                masses[flags[i] as usize] += term;
            }
        }
        self.subsample_terms = terms;
        masses.map(|mass| if mass > 0.0 { mass.ln() + max } else { f64::NEG_INFINITY })
    }

    /// Moves the outlier particles of the last prediction back by their offset, which makes them
    /// nominal draws. No particle is wasted, and no lone outlier that happens to fit this step's
    /// noise better lingers in the set.
    fn restore_outliers(&mut self) {
        for &(index, dx, dy) in &self.outlier_offsets {
            self.particles.x[index] -= dx;
            self.particles.y[index] -= dy;
            self.outlier_flags[index] = MotionComponent::Nominal;
        }
    }

    /// The exact test of a step whose subsample test was ambiguous: every component that
    /// `estimated` (the subsample's log masses) does not rule out moves the whole previous set
    /// (in `spare`; the nominal branch is the current set, outliers restored, scored in
    /// `log_likelihoods`), and its log mass is `ln prior + ln sum_i w_i L_i` over all particles.
    /// The heaviest branch becomes the current set (`log_likelihoods` are its own); the runner-up
    /// is returned as the alternative of the fixed-lag decision if it is not ruled out either.
    pub(super) fn exact_motion_test(
        &mut self,
        estimated: &[f64; 3],
        keep_log_odds: f64,
        motion: StepMotion,
        log_likelihoods: &mut Vec<f64>,
    ) -> (MotionComponent, Option<Alternative>) {
        let winner_estimate = estimated.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mut branches = Vec::with_capacity(3);
        let nominal_mass =
            self.component_log_prior(MotionComponent::Nominal) + log_sum_exp_sum(&self.log_weights, log_likelihoods);
        branches.push(Branch {
            component: MotionComponent::Nominal,
            particles: std::mem::take(&mut self.particles),
            log_likelihoods: std::mem::take(log_likelihoods),
            log_mass: nominal_mass,
        });
        let previous = std::mem::take(&mut self.spare);
        for component in [MotionComponent::Hold, MotionComponent::Spread] {
            if estimated[component as usize] - winner_estimate <= keep_log_odds {
                continue;
            }
            let mut particles = Particles::default();
            self.predict_from(&previous, &mut particles, motion, OutlierPlan::All(component));
            let mut branch_log_likelihoods = Vec::new();
            self.log_likelihoods_of(&particles, &mut branch_log_likelihoods);
            let log_mass =
                self.component_log_prior(component) + log_sum_exp_sum(&self.log_weights, &branch_log_likelihoods);
            branches.push(Branch { component, particles, log_likelihoods: branch_log_likelihoods, log_mass });
        }
        self.spare = previous;
        // Heaviest first; a tie keeps the earlier (nominal first) component.
        branches.sort_by(|a, b| b.log_mass.total_cmp(&a.log_mass));
        let mut branches = branches.into_iter();
        let winner = branches.next().expect("the nominal branch is always there");
        let alternative = branches.next().filter(|b| b.log_mass - winner.log_mass > keep_log_odds).map(|b| {
            let mut log_weights: Vec<f64> =
                self.log_weights.iter().zip(&b.log_likelihoods).map(|(w, l)| w + l).collect();
            let log_norm = log_sum_exp(&log_weights);
            log_weights.iter_mut().for_each(|w| *w -= log_norm);
            Alternative {
                particles: b.particles,
                log_weights,
                log_odds: b.log_mass - winner.log_mass,
                steps_left: self.config.motion_hypothesis_lag_steps,
            }
        });
        self.particles = winner.particles;
        *log_likelihoods = winner.log_likelihoods;
        if winner.component != MotionComponent::Nominal {
            self.diagnostics.motion_outliers = self.particles.len();
        }
        (winner.component, alternative)
    }

    /// Moves the alternative hypothesis by the nominal motion model and, with the step's
    /// observations, adds its evidence minus the main set's (`main_log_evidence`, the log
    /// weighted mean likelihood of the main set with its motion component's prior relative to
    /// the nominal one) to its log odds. An alternative that has become the heavier replaces the
    /// main set (which becomes the alternative); after its lag, or once its posterior probability
    /// is below `motion_hypothesis_min_probability`, it is dropped.
    pub(super) fn advance_alternative(&mut self, motion: StepMotion, main_log_evidence: Option<f64>) {
        let Some(mut alternative) = self.alternative.take() else { return };
        let mut moved = std::mem::take(&mut self.alternative_spare);
        self.predict_from(&alternative.particles, &mut moved, motion, OutlierPlan::All(MotionComponent::Nominal));
        std::mem::swap(&mut alternative.particles, &mut moved);
        self.alternative_spare = moved;
        let Some(main_log_evidence) = main_log_evidence else {
            self.alternative = Some(alternative);
            return;
        };
        let mut log_likelihoods = std::mem::take(&mut self.alternative_log_likelihoods);
        self.log_likelihoods_of(&alternative.particles, &mut log_likelihoods);
        let log_evidence = log_sum_exp_sum(&alternative.log_weights, &log_likelihoods);
        if log_evidence.is_finite() {
            for (w, l) in alternative.log_weights.iter_mut().zip(&log_likelihoods) {
                *w += l - log_evidence;
            }
            alternative.log_odds += log_evidence - main_log_evidence;
        } else {
            alternative.log_odds = f64::NEG_INFINITY;
        }
        self.alternative_log_likelihoods = log_likelihoods;
        alternative.steps_left = alternative.steps_left.saturating_sub(1);
        if alternative.log_odds > 0.0 {
            std::mem::swap(&mut self.particles, &mut alternative.particles);
            std::mem::swap(&mut self.log_weights, &mut alternative.log_weights);
            self.weights.clear();
            self.weights.extend(self.log_weights.iter().map(|&w| exp_nonpositive(w)));
            alternative.log_odds = -alternative.log_odds;
            self.diagnostics.motion_hypothesis_revised = true;
        }
        // Below the threshold it would not have been kept in the first place: drop it early.
        let keep_log_odds = self.config.motion_hypothesis_min_probability.ln();
        if alternative.steps_left > 0 && alternative.log_odds > keep_log_odds {
            self.alternative = Some(alternative);
        }
    }

    /// Keeps `new` (this step's runner-up) as the alternative unless the old alternative just
    /// took over or is the stronger one.
    pub(super) fn offer_alternative(&mut self, new: Option<Alternative>) {
        if let Some(new) = new
            && !self.diagnostics.motion_hypothesis_revised
            && self.alternative.as_ref().is_none_or(|old| old.log_odds < new.log_odds)
        {
            self.alternative = Some(new);
        }
    }
}
