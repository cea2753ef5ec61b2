//! bliss umbrella crate
