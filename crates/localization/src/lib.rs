//! `localization`: stage crate (work in progress; see its issue).
