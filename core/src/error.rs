//! Input errors: every invalid input is reported as a value that names the offending field.

use core::fmt;

/// Largest absolute coordinate (m) or covariance entry (m²) the core accepts.
///
/// Bounding inputs keeps every intermediate quantity of the risk and cost formulas finite in
/// `f32` (squares stay below about 1e25), so no NaN can arise inside the optimizer.
pub const MAX_MAGNITUDE: f32 = 1.0e6;

/// Why an input was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputError {
    /// A number in the named field is NaN or infinite.
    NonFinite {
        /// Which input (`"robot"`, `"goal"`, `"forecast.mean"`, ...).
        field: &'static str,
    },
    /// A number in the named field exceeds [`MAX_MAGNITUDE`].
    OutOfRange {
        /// Which input.
        field: &'static str,
    },
    /// A forecast covariance is not positive semi-definite (negative variance, or determinant
    /// below `−tolerance`, see [`crate::moments::check_covariance`]).
    NotPositiveSemidefinite {
        /// The pedestrian's identifier, as given by the caller.
        pedestrian: u32,
        /// Zero-based forecast step of the offending matrix.
        step: usize,
    },
    /// A non-finite number in a pedestrian's forecast.
    NonFiniteForecast {
        /// The pedestrian's identifier, as given by the caller.
        pedestrian: u32,
        /// Zero-based forecast step.
        step: usize,
    },
    /// Fewer than two samples: no unbiased covariance exists (DESIGN §1.2).
    TooFewSamples {
        /// How many samples were given.
        samples: usize,
    },
    /// A fixed capacity was exceeded.
    CapacityExceeded {
        /// Which container (`"pedestrians"`, `"forecast steps"`, ...).
        field: &'static str,
        /// Its capacity.
        capacity: usize,
    },
    /// A configuration value is outside its valid range.
    InvalidConfig {
        /// Which configuration field.
        field: &'static str,
    },
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::NonFinite { field } => write!(f, "{field}: non-finite number"),
            Self::OutOfRange { field } => {
                write!(f, "{field}: magnitude exceeds {MAX_MAGNITUDE:e}")
            }
            Self::NotPositiveSemidefinite { pedestrian, step } => write!(
                f,
                "forecast.cov of pedestrian {pedestrian} at step {step}: not positive semi-definite"
            ),
            Self::NonFiniteForecast { pedestrian, step } => write!(
                f,
                "forecast of pedestrian {pedestrian} at step {step}: non-finite number"
            ),
            Self::TooFewSamples { samples } => write!(
                f,
                "forecast samples: {samples} given, at least 2 needed for a covariance"
            ),
            Self::CapacityExceeded { field, capacity } => {
                write!(f, "{field}: capacity {capacity} exceeded")
            }
            Self::InvalidConfig { field } => write!(f, "config.{field}: out of range"),
        }
    }
}

impl core::error::Error for InputError {}

/// Checks that a point is finite and within [`MAX_MAGNITUDE`].
pub fn check_point(p: crate::Vec2, field: &'static str) -> Result<(), InputError> {
    if !p.is_finite() {
        Err(InputError::NonFinite { field })
    } else if p.max_abs() > MAX_MAGNITUDE {
        Err(InputError::OutOfRange { field })
    } else {
        Ok(())
    }
}
