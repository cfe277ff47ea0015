//! A seat cushion with its occupant as one vertical mode: the seat's frame (the
//! vehicle's floor) moves the occupant through a spring and damper. Conventional foam
//! and sprung bus seats with a seated person resonate near 4 Hz with a transmissibility
//! peak of about 2 (Griffin, *Handbook of Human Vibration*, 1990), which
//! `Cushion::bus_seat` takes as 4 Hz with a damping ratio of 0.3 (peak 1.9).

/// A base-excited single-degree-of-freedom seat.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cushion {
    /// Natural frequency with the occupant, Hz.
    pub natural_freq_hz: f64,
    /// Damping ratio.
    pub damping_ratio: f64,
}

impl Cushion {
    /// A bus seat with a seated passenger (module docs).
    pub fn bus_seat() -> Cushion {
        Cushion { natural_freq_hz: 4.0, damping_ratio: 0.3 }
    }

    /// `|a_seat / a_floor|` for a steady sine at `freq_hz`.
    pub fn transmissibility(&self, freq_hz: f64) -> f64 {
        let r = freq_hz / self.natural_freq_hz;
        let c = 2.0 * self.damping_ratio * r;
        ((1.0 + c * c) / ((1.0 - r * r).powi(2) + c * c)).sqrt()
    }

    /// The seat's acceleration from the floor's, both sampled at `rate_hz`, starting at
    /// rest: the relative motion `z` obeys `z'' + 2ζω z' + ω² z = −a_floor`, and the
    /// seat's acceleration is `a_floor + z''`. Integrated with RK4 in 16 steps per
    /// sample, the floor's acceleration interpolated linearly between samples.
    pub fn seat_acc(&self, floor_m_s2: &[f64], rate_hz: f64) -> Vec<f64> {
        let w = 2.0 * std::f64::consts::PI * self.natural_freq_hz;
        let c = 2.0 * self.damping_ratio * w;
        let sub = 16;
        let h = 1.0 / rate_hz / f64::from(sub);
        let f = |a: f64, z: f64, v: f64| (v, -a - c * v - w * w * z);
        let (mut z, mut v) = (0.0f64, 0.0f64);
        let mut out = Vec::with_capacity(floor_m_s2.len());
        for (i, &a0) in floor_m_s2.iter().enumerate() {
            out.push(-c * v - w * w * z);
            let a1 = floor_m_s2.get(i + 1).copied().unwrap_or(a0);
            for k in 0..sub {
                let at = |u: f64| a0 + (a1 - a0) * (f64::from(k) + u) / f64::from(sub);
                let (k1z, k1v) = f(at(0.0), z, v);
                let (k2z, k2v) = f(at(0.5), z + h / 2.0 * k1z, v + h / 2.0 * k1v);
                let (k3z, k3v) = f(at(0.5), z + h / 2.0 * k2z, v + h / 2.0 * k2v);
                let (k4z, k4v) = f(at(1.0), z + h * k3z, v + h * k3v);
                z += h / 6.0 * (k1z + 2.0 * k2z + 2.0 * k3z + k4z);
                v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A steady sine through the cushion comes out scaled by the closed-form
    /// transmissibility of a base-excited oscillator.
    #[test]
    fn a_sine_is_scaled_by_the_transmissibility() {
        let seat = Cushion::bus_seat();
        let fs = 1280.0;
        for f in [1.0, 4.0, 10.0] {
            let n = (20.0 * fs) as usize;
            let floor: Vec<f64> = (0..n).map(|i| (2.0 * std::f64::consts::PI * f * i as f64 / fs).sin()).collect();
            let out = seat.seat_acc(&floor, fs);
            // The last 5 s, after the start's transient has died out (ζω = 7.5 /s).
            let peak = out[n - (5.0 * fs) as usize..].iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let want = seat.transmissibility(f);
            assert!((peak / want - 1.0).abs() < 2e-3, "{f} Hz: {peak} against {want}");
        }
        // At resonance, 1/(2ζ) nearly: √(1 + 0.36)/0.6 = 1.944.
        assert!((seat.transmissibility(4.0) - 1.943_650).abs() < 1e-6);
    }
}
