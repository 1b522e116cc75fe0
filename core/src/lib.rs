#![no_std]
// One `unsafe` block, the Cortex-M4F's square root instruction: see `geom::vsqrt`.
#![deny(unsafe_code)]
#![deny(missing_docs)]
#![doc = include_str!("../README.md")]

#[cfg(feature = "std")]
extern crate std;

pub mod cem;
pub mod controller;
pub mod cost;
pub mod dynamics;
pub mod error;
pub mod exact;
pub mod geom;
pub mod moments;
pub mod risk;
pub mod rng;
#[cfg(test)]
mod test_support;

pub use controller::{
    BatchEvaluator, Controller, ControllerConfig, PaperController, PaperPredictions, Plan, Problem,
    RiskConfig, Status, StepError,
};
pub use error::InputError;
pub use geom::{Sym2, Vec2};
pub use moments::{Moments, Predictions};
pub use risk::{RiskAllocation, RiskModel};
