//! Bellows identification: air-spring characteristics, natural frequency and damping,
//! ISO 2631-1 weighted vibration, spectra.
//!
//! Pure numerics on slices and sample rates: no I/O, no CAN, no MCAP, and no
//! dependency on another Bellows crate (the tidy test checks it).
//!
//! - [`model`]: the seed papers' physical models (air spring, quarter car, tandem,
//!   half vehicle, roads, ride motion), the source of truth for the simulator and fits;
//! - [`weighting`], [`comfort`]: ISO 2631-1 weightings and ride values; [`exposure`]:
//!   MSDV, A(8) and daily VDV against the EU directive's values, SEAT %;
//! - [`spectral`]: Welch spectra, FRFs, peaks; [`natfreq`]: natural frequency and damping;
//!   [`modal`]: several modes at once from several signals of a free decay (ERA);
//! - [`airspring_fit`]: branches, polynomials, the joint physical fit, load tables,
//!   dynamic stiffness;
//! - [`align`]: the offset and drift between the clocks of two records of one motion;
//! - [`fatigue`]: rainflow counting, Miner damage on a Basquin curve, damage-equivalent
//!   loads, rainflow matrices and level crossings, streaming;
//! - [`drive`]: drive-file iteration, the inverse FRF applied to a target and an error.

pub mod airspring_fit;
pub mod align;
pub mod comfort;
pub mod drive;
pub mod error;
pub mod exposure;
pub mod fatigue;
pub mod modal;
pub mod model;
pub mod natfreq;
pub mod spectral;
pub mod weighting;

pub use error::{IdentifyError, Result};
