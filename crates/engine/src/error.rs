//! Engine errors: every bad input names the parameter it concerns.

use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum EngineError {
    /// A configuration value is out of its allowed range.
    #[error("invalid parameter `{name}`: {reason}")]
    InvalidParameter { name: String, reason: String },
    /// The simulation produced a non-finite value (time step too large, overlapping input).
    #[error("simulation became non-finite at step {step} (t = {time:.6e} s): {what}; reduce dt or check the initial overlaps")]
    NonFinite { step: u64, time: f64, what: String },
}

impl EngineError {
    pub fn invalid(name: impl Into<String>, reason: impl Into<String>) -> Self {
        EngineError::InvalidParameter { name: name.into(), reason: reason.into() }
    }
}

/// Check that `value` is finite and strictly positive.
pub fn require_positive(name: &str, value: f64) -> Result<(), EngineError> {
    if !value.is_finite() {
        return Err(EngineError::invalid(name, format!("must be finite, got {value}")));
    }
    if value <= 0.0 {
        return Err(EngineError::invalid(name, format!("must be > 0, got {value}")));
    }
    Ok(())
}

/// Check that `value` is finite and not negative.
pub fn require_non_negative(name: &str, value: f64) -> Result<(), EngineError> {
    if !value.is_finite() {
        return Err(EngineError::invalid(name, format!("must be finite, got {value}")));
    }
    if value < 0.0 {
        return Err(EngineError::invalid(name, format!("must be >= 0, got {value}")));
    }
    Ok(())
}

/// Check that `value` is finite.
pub fn require_finite(name: &str, value: f64) -> Result<(), EngineError> {
    if !value.is_finite() {
        return Err(EngineError::invalid(name, format!("must be finite, got {value}")));
    }
    Ok(())
}
