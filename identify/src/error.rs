//! Errors of the identification numerics: what is wrong with the input and what to do.

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IdentifyError {
    #[error("{what}: the signal is empty")]
    Empty { what: &'static str },
    #[error("{what}: sample {index} is {value} (NaN or infinite); remove or fill the gap first")]
    NonFinite { what: &'static str, index: usize, value: f64 },
    #[error("{what}: sample rate {rate_hz} Hz is not usable ({why})")]
    BadRate { what: &'static str, rate_hz: f64, why: &'static str },
    #[error(
        "{what}: {samples} samples at {rate_hz:.3} Hz is {seconds:.3} s, shorter than the {needed_s:.3} s it needs \
         (use a longer record, or ask for less: a coarser resolution or fewer cycles)"
    )]
    TooShort { what: &'static str, samples: usize, rate_hz: f64, seconds: f64, needed_s: f64 },
    #[error("{what}: {name} = {value} is not usable ({why})")]
    BadParameter { what: &'static str, name: &'static str, value: f64, why: &'static str },
    #[error("{what}: the two signals differ in length ({left} and {right} samples); resample them onto one time base")]
    LengthMismatch { what: &'static str, left: usize, right: usize },
    #[error("{what}: {why}")]
    NotFound { what: &'static str, why: String },
}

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

pub(crate) fn check_rate(what: &'static str, rate_hz: f64) -> Result<()> {
    if rate_hz.is_finite() && rate_hz > 0.0 {
        Ok(())
    } else {
        Err(IdentifyError::BadRate { what, rate_hz, why: "it must be a positive number" })
    }
}
