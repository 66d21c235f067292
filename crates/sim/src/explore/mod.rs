//! The discovery worlds: a maze or a street network the car does not know (or knows without
//! its road block), a 2-D range scanner that discovers it, landmarks for the particle filter.

pub mod layout;
