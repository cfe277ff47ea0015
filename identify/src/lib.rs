//! Bellows identification: air-spring characteristics, natural frequency and damping,
//! ISO 2631-1 weighted vibration, spectra.
//!
//! Pure numerics on slices and sample rates: no I/O, no CAN, no MCAP. Nothing is here
//! yet; the work is tracked in the identification issue and lands with its tests.
