//! Bellows validation: simulation versus measurement (ISO/TS 18571 and other metrics)
//! and the HTML reports.
//!
//! Nothing is here yet; the work is tracked in the validation issue and lands with its
//! tests.
