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

/// Test data shared by the unit tests.
#[cfg(test)]
pub(crate) mod testdata {
    /// Table 1 of Cai & Gu (height m, loads in kg at 0.3/0.5/0.8 MPa), read from the
    /// copy in datasets/tables so the numbers are typed once.
    pub fn table_one() -> Vec<(f64, [f64; 3])> {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../datasets/tables/cai_gu_table1_load_capacity.csv");
        let text = std::fs::read_to_string(path).expect("datasets/tables is in the repository");
        let mut rows: Vec<(f64, [f64; 3])> = Vec::new();
        for line in text.lines().skip(1) {
            let c: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
            let (h, p, kg) = (c[0] / 1e3, c[1], c[2]);
            let k = [0.3, 0.5, 0.8].iter().position(|&x| x == p).unwrap();
            match rows.iter_mut().find(|r| r.0 == h) {
                Some(r) => r.1[k] = kg,
                None => {
                    let mut l = [0.0; 3];
                    l[k] = kg;
                    rows.push((h, l));
                }
            }
        }
        rows
    }
}
