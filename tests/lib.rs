//! `stack-tests`: holds no library code; the tests are in `integration/`. The README's Rust
//! examples are compiled and run as doc tests through `ReadmeExamples` (a `cfg(doctest)` item).

#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeExamples;
