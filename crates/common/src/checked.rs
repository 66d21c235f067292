//! Validated numbers for configuration and scenario files: deserialising them checks the value,
//! so a bad value is reported by the parser (RON: with its line and column) where it is
//! ("parse, don't validate").

use serde::{Deserialize, Deserializer, Serialize};
use std::fmt;

macro_rules! checked_number {
    ($name:ident, $doc:literal, $check:expr, $expected:literal) => {
        #[doc = $doc]
        #[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Serialize)]
        #[serde(transparent)]
        pub struct $name(f64);

        impl $name {
            /// Wraps a value, or `None` when it fails the check.
            #[must_use]
            pub fn new(value: f64) -> Option<Self> {
                let check: fn(f64) -> bool = $check;
                check(value).then_some(Self(value))
            }

            /// The value.
            #[must_use]
            pub fn get(self) -> f64 {
                self.0
            }
        }

        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
                let value = f64::deserialize(deserializer)?;
                Self::new(value)
                    .ok_or_else(|| serde::de::Error::custom(format!("expected {}, found {value}", $expected)))
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                self.0.fmt(f)
            }
        }
    };
}

checked_number!(
    Positive,
    "A finite number greater than zero.",
    |v| v.is_finite() && v > 0.0,
    "a positive finite number"
);
checked_number!(
    NonNegative,
    "A finite number of at least zero.",
    |v| v.is_finite() && v >= 0.0,
    "a finite number >= 0"
);
checked_number!(
    PositiveFraction,
    "A number in (0, 1].",
    |v| v.is_finite() && v > 0.0 && v <= 1.0,
    "a number in (0, 1]"
);
checked_number!(Finite, "Any finite number.", f64::is_finite, "a finite number");
checked_number!(
    Probability,
    "A number in [0, 1].",
    |v| v.is_finite() && (0.0..=1.0).contains(&v),
    "a probability in [0, 1]"
);
