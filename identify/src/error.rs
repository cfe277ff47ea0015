//! Errors of the identification numerics: what is wrong with the input and what to do.

/// What the numerics refuse, and why. `what` names the computation (`aw`, `rig test
/// load`, ...), so the message says where the bad input went.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IdentifyError {
    /// No samples.
    #[error("{what}: the signal is empty")]
    Empty {
        /// The computation.
        what: &'static str,
    },
    /// A NaN or infinite sample.
    #[error("{what}: sample {index} is {value} (NaN or infinite); remove or fill the gap first")]
    NonFinite {
        /// The computation.
        what: &'static str,
        /// The first bad sample, from 0.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// A sample rate that is not a positive number, or too low for the method.
    #[error("{what}: sample rate {rate_hz} Hz is not usable ({why})")]
    BadRate {
        /// The computation.
        what: &'static str,
        /// The rate given.
        rate_hz: f64,
        /// Why it is not usable.
        why: &'static str,
    },
    /// A record shorter than the method needs.
    #[error(
        "{what}: {samples} samples at {rate_hz:.3} Hz is {seconds:.3} s, shorter than the {needed_s:.3} s it needs \
         (use a longer record, or ask for less: a coarser resolution or fewer cycles)"
    )]
    TooShort {
        /// The computation.
        what: &'static str,
        /// Samples given.
        samples: usize,
        /// Their rate, Hz.
        rate_hz: f64,
        /// Their length, s.
        seconds: f64,
        /// The length needed, s.
        needed_s: f64,
    },
    /// A parameter out of its range.
    #[error("{what}: {name} = {value} is not usable ({why})")]
    BadParameter {
        /// The computation.
        what: &'static str,
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// Why it is not usable.
        why: &'static str,
    },
    /// Two signals that must pair sample for sample do not.
    #[error("{what}: the two signals differ in length ({left} and {right} samples); resample them onto one time base")]
    LengthMismatch {
        /// The computation.
        what: &'static str,
        /// Samples of the first.
        left: usize,
        /// Samples of the second.
        right: usize,
    },
    /// The method found nothing (no decay, no convergence, no peak).
    #[error("{what}: {why}")]
    NotFound {
        /// The computation.
        what: &'static str,
        /// What was missing and what to do.
        why: String,
    },
}

/// A result with an [`IdentifyError`].
pub type Result<T, E = IdentifyError> = std::result::Result<T, E>;

/// Reject empty input and NaN or infinite samples, naming the first bad one.
pub(crate) fn check_finite(what: &'static str, x: &[f64]) -> Result<()> {
    if x.is_empty() {
        return Err(IdentifyError::Empty { what });
    }
    match x.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(IdentifyError::NonFinite { what, index, value: x[index] }),
        None => Ok(()),
    }
}

/// Reject a sample rate that is not a positive number.
pub(crate) fn check_rate(what: &'static str, rate_hz: f64) -> Result<()> {
    if rate_hz.is_finite() && rate_hz > 0.0 {
        Ok(())
    } else {
        Err(IdentifyError::BadRate { what, rate_hz, why: "it must be a positive number" })
    }
}
