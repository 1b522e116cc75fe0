//! Shared helpers of the cross-crate tests: `f64` oracles and scene builders.
