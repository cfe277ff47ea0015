//! Ride values of ISO 2631-1:1997 (clauses 6 and 8, Annex C) on a *weighted*
//! acceleration: aw (r.m.s.), running r.m.s. and MTVV, VDV, crest factor, the GB/T 4970
//! level Leq, the seated axis combination and the Annex C comfort band.

use crate::error::{IdentifyError, Result, check_finite, check_rate};

/// Reference acceleration of Leq, m/s² (GB/T 4970 practice).
pub const A0_M_S2: f64 = 1e-6;

/// The r.m.s. value, aw.
pub fn aw(weighted: &[f64]) -> Result<f64> {
    check_finite("aw", weighted)?;
    Ok((weighted.iter().map(|v| v * v).sum::<f64>() / weighted.len() as f64).sqrt())
}

/// Fourth-power vibration dose value, m/s^1.75: (∫ a⁴ dt)^¼.
pub fn vdv(weighted: &[f64], rate_hz: f64) -> Result<f64> {
    check_finite("VDV", weighted)?;
    check_rate("VDV", rate_hz)?;
    Ok((weighted.iter().map(|v| v.powi(4)).sum::<f64>() / rate_hz).powf(0.25))
}

/// Running r.m.s. with linear integration over `tau_s` (ISO 2631-1 6.3.1, τ = 1 s
/// recommended), one value per sample once the first window is full.
pub fn running_rms(weighted: &[f64], rate_hz: f64, tau_s: f64) -> Result<Vec<f64>> {
    check_finite("running r.m.s.", weighted)?;
    check_rate("running r.m.s.", rate_hz)?;
    let n = (tau_s * rate_hz).round() as usize;
    if n == 0 || n > weighted.len() {
        return Err(IdentifyError::TooShort {
            what: "running r.m.s.",
            samples: weighted.len(),
            rate_hz,
            seconds: weighted.len() as f64 / rate_hz,
            needed_s: tau_s,
        });
    }
    let mut out = Vec::with_capacity(weighted.len() - n + 1);
    // Sum of squares over the window, recomputed exactly every window length to keep
    // rounding from accumulating over hours of data.
    let mut sum: f64 = weighted[..n].iter().map(|v| v * v).sum();
    out.push((sum / n as f64).sqrt());
    for i in n..weighted.len() {
        if (i - n) % n == n - 1 {
            sum = weighted[i + 1 - n..=i].iter().map(|v| v * v).sum();
        } else {
            sum += weighted[i] * weighted[i] - weighted[i - n] * weighted[i - n];
        }
        out.push((sum.max(0.0) / n as f64).sqrt());
    }
    Ok(out)
}

/// Maximum transient vibration value: the largest 1 s running r.m.s.
pub fn mtvv(weighted: &[f64], rate_hz: f64) -> Result<f64> {
    Ok(running_rms(weighted, rate_hz, 1.0)?.into_iter().fold(0.0, f64::max))
}

/// Peak over r.m.s.
pub fn crest_factor(weighted: &[f64]) -> Result<f64> {
    let a = aw(weighted)?;
    let peak = weighted.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    Ok(if a > 0.0 { peak / a } else { 0.0 })
}

/// Weighted level in dB: 20 lg(aw / 1e-6 m/s²).
pub fn leq_db(aw_m_s2: f64) -> f64 {
    20.0 * (aw_m_s2 / A0_M_S2).log10()
}

/// Vibration total value of a seated person: √((1.4 awx)² + (1.4 awy)² + awz²).
pub fn seated_total(awx: f64, awy: f64, awz: f64) -> f64 {
    ((1.4 * awx).powi(2) + (1.4 * awy).powi(2) + awz.powi(2)).sqrt()
}

/// ISO 2631-1 Annex C reactions to comfort. The bands overlap in the standard; this
/// returns every band `aw` falls in, mildest first.
pub fn comfort(aw_m_s2: f64) -> Vec<&'static str> {
    const BANDS: [(f64, f64, &str); 6] = [
        (0.0, 0.315, "not uncomfortable"),
        (0.315, 0.63, "a little uncomfortable"),
        (0.5, 1.0, "fairly uncomfortable"),
        (0.8, 1.6, "uncomfortable"),
        (1.25, 2.5, "very uncomfortable"),
        (2.0, f64::INFINITY, "extremely uncomfortable"),
    ];
    BANDS.iter().filter(|(lo, hi, _)| aw_m_s2 >= *lo && aw_m_s2 < *hi).map(|b| b.2).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::weighting::{Filter, Weighting};
    use std::f64::consts::PI;

    /// A sine of amplitude A at f through the digital Wk, after the filter has settled:
    /// aw = A |Wk(f)| / √2, VDV = A |Wk| (3T/8)^¼, MTVV = aw, crest factor √2.
    #[test]
    fn sine_through_wk_matches_the_closed_forms() {
        let (fs, f, amp) = (1280.0, 5.0, 1.5);
        let mut filt = Filter::new(Weighting::Wk, fs).unwrap();
        let settle = (30.0 * fs) as usize;
        let n = (20.0 * fs) as usize; // 100 whole periods of 5 Hz
        let y: Vec<f64> =
            (0..settle + n).map(|i| filt.step(amp * (2.0 * PI * f * i as f64 / fs).sin())).skip(settle).collect();
        let g = Weighting::Wk.factor(f);
        let want_aw = amp * g / 2f64.sqrt();
        let rel = |a: f64, b: f64| (a - b).abs() / b;
        assert!(rel(aw(&y).unwrap(), want_aw) < 1e-3);
        let t = n as f64 / fs;
        assert!(rel(vdv(&y, fs).unwrap(), amp * g * (3.0 * t / 8.0).powf(0.25)) < 1e-3);
        assert!(rel(mtvv(&y, fs).unwrap(), want_aw) < 1e-3);
        assert!(rel(crest_factor(&y).unwrap(), 2f64.sqrt()) < 1e-3);
        assert!((leq_db(want_aw) - 20.0 * (want_aw / 1e-6).log10()).abs() < 1e-12);
        assert!((leq_db(1.0) - 120.0).abs() < 1e-12, "1 m/s² is 120 dB re 1e-6 m/s²");
    }

    #[test]
    fn running_rms_sees_a_transient() {
        let fs = 100.0;
        let mut x = vec![0.0; 1000];
        for v in &mut x[500..550] {
            *v = 2.0; // 0.5 s of 2 m/s²
        }
        let r = running_rms(&x, fs, 1.0).unwrap();
        // A 1 s window holding the whole 0.5 s burst: √(0.5 · 4) = √2.
        assert!((mtvv(&x, fs).unwrap() - 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(r.len(), 901);
        assert!((aw(&x).unwrap() - (50.0 * 4.0 / 1000.0f64).sqrt()).abs() < 1e-12);
    }

    /// ISO 8041-1:2017 Table 8 test signal: a 60 s sawtooth of 1 m/s² amplitude at
    /// 100 rad/s, Wk weighted, gives r.m.s. 0.362 m/s², VDV 1.15 m/s^1.75 and MTVV 0.364
    /// m/s². r.m.s. and VDV agree within half a unit of the last figure; MTVV (settled:
    /// 0.3629) within 0.0015, a gap we have not traced (exponential averaging instead of
    /// linear gives 0.3632, no closer). Sampled
    /// at 10240 Hz so the sawtooth's harmonics stay well inside the bilinear map's
    /// accurate range.
    #[test]
    fn iso_8041_sawtooth_test_signal() {
        use crate::weighting::{Filter, Weighting};
        let fs = 10240.0;
        let f0 = 100.0 / (2.0 * std::f64::consts::PI);
        let x: Vec<f64> = (0..(60.0 * fs) as usize)
            .map(|i| {
                let u = (i as f64 / fs * f0).fract();
                2.0 * u - 1.0
            })
            .collect();
        let w = Filter::new(Weighting::Wk, fs).unwrap().apply(&x);
        let (r, v, m) = (aw(&w).unwrap(), vdv(&w, fs).unwrap(), mtvv(&w, fs).unwrap());
        assert!((r - 0.362).abs() <= 0.0005, "r.m.s. {r}");
        assert!((v - 1.15).abs() <= 0.005, "VDV {v}");
        // The instrument of ISO 8041 is in steady state; a filter started from rest
        // adds its start-up transient to the first second (whole record: 0.366). After
        // 5 s of settling the 1 s running r.m.s. peaks at the standard's value.
        let settled = mtvv(&w[5 * fs as usize..], fs).unwrap();
        assert!((settled - 0.364).abs() <= 0.0015, "MTVV {settled}");
        assert!(m >= settled && m < 0.368, "start-up transient {m}");
    }

    #[test]
    fn combination_bands_and_bad_input() {
        assert!((seated_total(0.1, 0.2, 0.3) - (0.0196f64 + 0.0784 + 0.09).sqrt()).abs() < 1e-12);
        assert_eq!(comfort(0.2), vec!["not uncomfortable"]);
        assert_eq!(comfort(0.55), vec!["a little uncomfortable", "fairly uncomfortable"]);
        assert_eq!(comfort(3.0), vec!["extremely uncomfortable"]);
        assert_eq!(aw(&[]), Err(IdentifyError::Empty { what: "aw" }));
        let e = vdv(&[0.0, f64::NAN], 100.0).unwrap_err().to_string();
        assert!(e.contains("sample 1") && e.contains("NaN"), "{e}");
        assert!(vdv(&[0.0], -5.0).unwrap_err().to_string().contains("-5"));
        assert!(mtvv(&[0.0; 10], 100.0).unwrap_err().to_string().contains("shorter than the 1.000 s"));
    }
}
