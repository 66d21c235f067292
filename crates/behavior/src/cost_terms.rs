//! [`CostTerms<T>`]: one `T` per behavior cost function. `CostTerms<f64>` is both a weight set
//! ([`crate::config::Weights`], RON with `#[serde(default, deny_unknown_fields)]`, validated by
//! [`CostTerms::validate`]) and one candidate's unweighted cost values (in
//! [`crate::planner::CandidateCost`]); the helpers (`map`, `zip`, `named`, `weighted_sum`,
//! `dominant`) iterate the terms in one fixed order, the order of the fields.
//!
//! # Adding a cost term
//!
//! 1. Add one line to the `cost_terms!` list below: its doc comment, its name (the RON field and
//!    the name in reports), its [`Category`] and its default cruise weight. The struct, the names,
//!    the categories, `from_fn`, `map`, `zip`, `into_values` and [`CostTerms::cruise`] all come from
//!    that list. Its position is its place in every iteration and in the weighted sum; appending
//!    it last keeps today's totals bit for bit while it is 0 (floating-point addition is not
//!    associative, so the sum's order matters).
//! 2. Write its cost function in [`crate::cost`] (a value in [0, 1]) with a row in that module's
//!    table, and compute it in `planner/evaluate.rs` (`evaluate` builds the terms with a struct
//!    literal, so the compiler points there).
//! 3. If a situation scales it, say so in [`crate::config::WeightSets::from_cruise`]. Weight files
//!    without the new field still parse (it keeps its cruise weight); rewrite the shipped ones with
//!    `UPDATE_CONFIG=1 cargo test -p drive-stack-behavior --test config_files` and review the diff.

use serde::{Deserialize, Serialize};

/// The category of a cost term; the default weights order them feasibility >> safety >>
/// legality >> comfort >> efficiency.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Category {
    /// The car cannot do it.
    Feasibility,
    /// It risks a collision.
    Safety,
    /// It breaks a rule of the road.
    Legality,
    /// It is uncomfortable.
    Comfort,
    /// It is slow or goes the wrong way.
    Efficiency,
}

/// A weight that is negative or not finite.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("weight `{field}` = {value} must be finite and non-negative")]
pub struct BadWeight {
    /// The term's name (its RON field).
    pub field: &'static str,
    /// The offending value.
    pub value: f64,
}

/// Defines [`CostTerms`] and its field-by-field helpers from one list of terms.
macro_rules! cost_terms {
    ($($(#[doc = $doc:literal])* $name:ident: $category:ident = $cruise_weight:expr),+ $(,)?) => {
        /// The number of cost terms.
        pub const TERM_COUNT: usize = [$(stringify!($name)),+].len();

        /// One `T` per cost function, in a fixed order (see the module documentation). As weights,
        /// a field missing from a file keeps its cruise weight (`Default` is [`Self::cruise`]); as
        /// cost values, start from `CostTerms::splat(0.0)`.
        #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
        #[serde(default, deny_unknown_fields)]
        pub struct CostTerms<T = f64> {
            $($(#[doc = $doc])* pub $name: T,)+
        }

        impl<T> CostTerms<T> {
            /// The terms' names (their RON fields), in order.
            pub const NAMES: [&'static str; TERM_COUNT] = [$(stringify!($name)),+];
            /// The terms' categories, in order.
            pub const CATEGORIES: [Category; TERM_COUNT] = [$(Category::$category),+];

            /// One value per term from its name, called in order.
            pub fn from_fn(mut f: impl FnMut(&'static str) -> T) -> Self {
                Self { $($name: f(stringify!($name)),)+ }
            }

            /// `f` applied to every term, in order.
            pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> CostTerms<U> {
                CostTerms { $($name: f(self.$name),)+ }
            }

            /// The pairs of `self`'s and `other`'s values, term by term.
            pub fn zip<U>(self, other: CostTerms<U>) -> CostTerms<(T, U)> {
                CostTerms { $($name: (self.$name, other.$name),)+ }
            }

            /// The values, in order.
            pub fn into_values(self) -> [T; TERM_COUNT] {
                [$(self.$name),+]
            }
        }

        impl CostTerms<f64> {
            /// The default cruise weights.
            #[must_use]
            pub fn cruise() -> Self {
                Self { $($name: $cruise_weight,)+ }
            }
        }
    };
}

cost_terms! {
    /// Feasibility: a predicted overlap with another vehicle.
    collision: Feasibility = 1.0e6,
    /// Feasibility: acceleration or braking beyond what the car can do.
    acceleration: Feasibility = 1.0e5,
    /// Safety: bumper gaps below the desired buffer.
    buffer: Safety = 1.0e4,
    /// Safety: short time to collision.
    time_to_collision: Safety = 1.0e4,
    /// Safety: closing fast on the traffic around, in the final lane.
    traffic_speed: Safety = 1.0e4,
    /// Safety: no acceptable gap in the lane a lane change aims at.
    target_gap: Safety = 1.0e4,
    /// Legality: above the speed limit.
    speed_limit: Legality = 1.0e3,
    /// Legality: leaving the carriageway.
    off_road: Legality = 1.0e3,
    /// Comfort: jerk above the comfortable value.
    jerk: Comfort = 1.0e2,
    /// Comfort: the penalty for preparing or making a lane change.
    lane_change: Comfort = 1.0e2,
    /// Comfort: changing back soon after a lane change (hysteresis).
    reversal: Comfort = 1.0e2,
    /// Efficiency: the speed the intended and final lanes allow.
    lane_speed: Efficiency = 10.0,
    /// Efficiency: the lesson's goal-distance cost.
    goal_distance: Efficiency = 10.0,
}

impl Default for CostTerms<f64> {
    /// The cruise weights (what a weight set in a file starts from).
    fn default() -> Self {
        Self::cruise()
    }
}

/// Weights as a scenario file states them: each one checked on parsing (finite and at least 0),
/// so a bad weight is reported where it is written; a field left out keeps its cruise weight.
impl Default for CostTerms<common::checked::NonNegative> {
    fn default() -> Self {
        CostTerms::cruise()
            .map(|weight| common::checked::NonNegative::new(weight).expect("the cruise weights are >= 0"))
    }
}

impl CostTerms<common::checked::NonNegative> {
    /// The checked weights as plain numbers.
    #[must_use]
    pub fn weights(self) -> CostTerms<f64> {
        self.map(common::checked::NonNegative::get)
    }
}

impl<T: Clone> CostTerms<T> {
    /// The same value for every term.
    pub fn splat(value: T) -> Self {
        Self::from_fn(|_| value.clone())
    }
}

impl<T: Copy> CostTerms<T> {
    /// `(name, value)` for every term, in order.
    #[must_use]
    pub fn named(&self) -> [(&'static str, T); TERM_COUNT] {
        let values = self.into_values();
        std::array::from_fn(|i| (Self::NAMES[i], values[i]))
    }

    /// `(name, category, value)` for every term, in order.
    #[must_use]
    pub fn categorised(&self) -> [(&'static str, Category, T); TERM_COUNT] {
        let values = self.into_values();
        std::array::from_fn(|i| (Self::NAMES[i], Self::CATEGORIES[i], values[i]))
    }
}

impl CostTerms<f64> {
    /// Each term's contribution, `cost * weight`.
    #[must_use]
    pub fn weighted(&self, weights: &CostTerms<f64>) -> CostTerms<f64> {
        self.zip(*weights).map(|(cost, weight)| cost * weight)
    }

    /// The weighted sum (the dot product with `weights`), added up in term order.
    #[must_use]
    pub fn weighted_sum(&self, weights: &CostTerms<f64>) -> f64 {
        self.weighted(weights).into_values().into_iter().sum()
    }

    /// The term with the largest weighted contribution, and that contribution (`("none", 0.0)`
    /// when none is positive; the first of equal ones).
    #[must_use]
    pub fn dominant(&self, weights: &CostTerms<f64>) -> (&'static str, f64) {
        self.weighted(weights)
            .named()
            .into_iter()
            .fold(("none", 0.0), |best, item| if item.1 > best.1 { item } else { best })
    }

    /// As weights: every one finite and >= 0; the first that is not is the error.
    pub fn validate(&self) -> Result<(), BadWeight> {
        match self.named().into_iter().find(|(_, value)| !(value.is_finite() && *value >= 0.0)) {
            Some((field, value)) => Err(BadWeight { field, value }),
            None => Ok(()),
        }
    }

    /// As costs: whether every safety term is zero: no collision, buffer, time-to-collision or
    /// off-road cost (a demand to brake harder than the rough model's limit is feasibility, not
    /// safety).
    #[must_use]
    pub fn is_safe(&self) -> bool {
        [self.collision, self.buffer, self.time_to_collision, self.off_road].iter().all(|term| *term == 0.0)
    }

    /// As costs: whether every feasibility, safety and legality term is zero (only comfort and
    /// efficiency costs remain).
    #[must_use]
    pub fn is_safe_feasible_and_legal(&self) -> bool {
        self.categorised()
            .iter()
            .filter(|(_, category, _)| {
                matches!(category, Category::Feasibility | Category::Safety | Category::Legality)
            })
            .all(|(_, _, term)| *term == 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_the_fields_and_helpers_keep_the_order() {
        let indices = CostTerms::from_fn(|name| CostTerms::<usize>::NAMES.iter().position(|n| *n == name));
        assert_eq!(indices.into_values().map(|i| i.unwrap()), std::array::from_fn(|i| i));
        let weights = CostTerms::cruise();
        let costs = CostTerms::from_fn(|name| if name == "jerk" { 0.5 } else { 0.0 });
        assert_eq!(costs.weighted_sum(&weights), 50.0);
        assert_eq!(costs.dominant(&weights), ("jerk", 50.0));
        assert_eq!(CostTerms::splat(0.0).dominant(&weights), ("none", 0.0));
        assert_eq!(costs.zip(weights).map(|(c, w)| c * w).jerk, 50.0);
    }

    #[test]
    fn weights_validate_and_missing_fields_keep_their_cruise_value() {
        assert_eq!(CostTerms::cruise().validate(), Ok(()));
        let bad = CostTerms { reversal: f64::NAN, ..CostTerms::cruise() };
        assert_eq!(bad.validate().unwrap_err().field, "reversal");
        let parsed: CostTerms = ron::from_str("(jerk: 7.0)").unwrap();
        assert_eq!(parsed, CostTerms { jerk: 7.0, ..CostTerms::cruise() });
        assert!(ron::from_str::<CostTerms>("(jerkk: 7.0)").is_err());
    }
}
