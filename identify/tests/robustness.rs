//! Bad analysis input never panics: arbitrary signals (with NaN, infinities, constants,
//! single samples, mismatched lengths) and arbitrary sample rates (zero, negative,
//! huge, NaN) through every public entry point give a value or an error, never a
//! panic. Property tests with proptest.

use identify::airspring_fit::{self, FitOptions, RigTest};
use identify::spectral::{self, Welch};
use identify::weighting::{Filter, Weighting};
use identify::{comfort, natfreq};
use proptest::prelude::*;

fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => -1e3f64..1e3,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(0.0),
        1 => Just(1e300),
    ]
}

fn signal() -> impl Strategy<Value = Vec<f64>> {
    prop_oneof![
        3 => proptest::collection::vec(value(), 0..600),
        1 => (value(), 0usize..600).prop_map(|(v, n)| vec![v; n]),
        1 => proptest::collection::vec(-1.0f64..1.0, 0..4),
    ]
}

fn rate() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => 1.0f64..5000.0,
        1 => Just(0.0),
        1 => Just(-100.0),
        1 => Just(f64::NAN),
        1 => Just(1e12),
        1 => Just(1e-9),
    ]
}

proptest! {
    // A fixed seed, so a failure in CI reproduces.
    #![proptest_config(ProptestConfig {
        cases: 300,
        rng_seed: proptest::test_runner::RngSeed::Fixed(2026),
        ..ProptestConfig::default()
    })]

    #[test]
    fn spectra_never_panic(x in signal(), y in signal(), fs in rate(), seg in 0usize..700, res in prop_oneof![Just(0.05), Just(0.0), Just(-1.0), Just(1e6)]) {
        let w = Welch::new(seg);
        let _ = spectral::psd(&x, fs, w);
        let _ = spectral::frf(&x, &y, fs, w);
        let _ = spectral::csd(&x, &y, fs, w);
        let _ = Welch::for_resolution(fs, res);
        let _ = spectral::crossing_frequency(&x, fs);
        let _ = spectral::peak(&x, &y, 0.0, 10.0);
        if let Ok(w) = w.with(0.75, spectral::Taper::Boxcar)
            && let Ok(mut s) = spectral::CsdStream::new(fs, w)
        {
            let n = x.len().min(y.len());
            let _ = s.push(&x[..n / 2], &y[..n / 2]);
            let _ = s.push(&x[n / 2..n], &y[n / 2..n]);
            let _ = s.push(&x, &y[..y.len().min(1)]);
            if let Ok(c) = s.finish() {
                let f = c.frf();
                let _ = f.relative_radius(0, 0.95);
                let opts = identify::modal::ModalOptions { band_hz: (0.0, fs.abs()), ..Default::default() };
                let _ = identify::modal::lscf(&f.freq_hz, &[&f.h1], Some(&f.coherence), &opts);
            }
        }
    }

    #[test]
    fn natural_frequency_never_panics(x in signal(), u in signal(), fs in rate(), lp in prop_oneof![Just(20.0), Just(0.0), Just(-5.0), Just(1e9)]) {
        let _ = natfreq::lowpass_zero_phase(&x, fs, lp);
        let _ = natfreq::free_decay(&x, fs, natfreq::DecayOptions { lowpass_hz: lp, ..Default::default() });
        let _ = natfreq::spectral(&x, Some(&u), fs, (0.5, 3.0), 0.05);
        let _ = natfreq::spectral(&x, None, fs, (3.0, 0.5), -1.0);
    }

    #[test]
    fn comfort_never_panics(x in signal(), fs in rate()) {
        let _ = comfort::aw(&x);
        let _ = comfort::vdv(&x, fs);
        let _ = comfort::mtvv(&x, fs);
        let _ = comfort::running_rms(&x, fs, 1.0);
        let _ = comfort::crest_factor(&x);
        let _ = comfort::comfort(x.first().copied().unwrap_or(f64::NAN));
        for w in Weighting::ALL {
            if let Some(mut f) = Filter::new(w, fs) {
                let _ = f.apply(&x);
            }
        }
    }

    #[test]
    fn air_spring_fits_never_panic(h in signal(), f in signal(), p in signal(), fs in rate(), deg in 0usize..6) {
        let t = RigTest { name: "t".into(), rate_hz: fs, height_m: h.clone(), load_n: f.clone(), pressure_pa: p.clone() };
        let _ = airspring_fit::fit_physical(std::slice::from_ref(&t), FitOptions::default());
        let _ = airspring_fit::empirical_fit(&t, deg);
        let _ = airspring_fit::poly_fit(&h, &f, deg);
        let _ = airspring_fit::branches(&h);
        let _ = airspring_fit::loop_area_j(&h, &f);
        let _ = airspring_fit::backbone(&h, &f, 1e-3);
        let _ = airspring_fit::dynamic_stiffness(&h, &f, fs, 1.0, 1);
        let rows: Vec<airspring_fit::LoadPoint> = h.iter().zip(&p).zip(&f).map(|((a, b), c)| airspring_fit::LoadPoint { height_m: *a, pressure_pa: *b, load_n: *c }).collect();
        let _ = airspring_fit::fit_table(&rows, deg);
    }
}
