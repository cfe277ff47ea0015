//! Bellows identification: air-spring characteristics, natural frequency and damping,
//! ISO 2631-1 weighted vibration, spectra.
//!
//! Pure numerics on slices and sample rates: no I/O, no CAN, no MCAP. So far it holds
//! the frequency weightings ([`weighting`]) and the ISO 2631-1 ride values
//! ([`comfort`]); the rest of the identification issue is still to come.

pub mod airspring_fit;
pub mod comfort;
pub mod error;
pub mod model;
pub mod natfreq;
pub mod spectral;
pub mod weighting;

pub use error::{IdentifyError, Result};
