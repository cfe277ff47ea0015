//! A ride test as physics: the road under the wheels, the half vehicle's motion over
//! it, and what its accelerometers see. The simulator (`datasets::sim`) turns these into
//! CAN frames; validation's built-in model runs (`validate::model`) use them as the
//! model of a measured ride, so a simulated recording and its model run share one code
//! path. Output names are those of `vehicle_accel.dbc` (`seat_front_z_m_s2`, ...).

use std::f64::consts::PI;

use super::road::{Profile, RoadClass};
use super::vehicle::{HalfCar, HalfCarResponse};

/// The road of a ride test.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", deny_unknown_fields)]
pub enum Road {
    /// ISO 8608 random road of a class.
    Random {
        /// The class, A (smoothest) to H.
        class: RoadClass,
    },
    /// A triangular bump (the pulse-input test), after 2 s of flat road.
    Pulse {
        /// Bump height, m.
        height_m: f64,
        /// Bump length along the road, m.
        length_m: f64,
    },
    /// Rolling off a block of `height_m` (a drop test) after 1 s: a free decay.
    Drop {
        /// Block height, m.
        height_m: f64,
    },
}

/// Height of the seat pans above the body's pitch axis, m: pitch shows up as fore-aft
/// acceleration on the seats.
pub const SEAT_HEIGHT_M: f64 = 1.1;

/// Signal prefixes of the seat and axle accelerometers.
pub const SEAT_CHANNELS: [&str; 3] = ["seat_front", "seat_middle", "seat_rear"];
/// Signal prefixes of the axle accelerometers.
pub const AXLE_CHANNELS: [&str; 2] = ["axle_front", "axle_rear"];

/// The road of `road` over `length_m`, starting under the front axle at time 0 for a
/// vehicle at `speed_kmh` (the pulse is 2 s ahead, the drop's block edge 1 s); a
/// random road draws its phases (uniform in [0, 2π)) from `phase`. A drop test starts
/// on the block, so its heights are from the block's top: 0, then minus its height.
pub fn road_profile(road: Road, speed_kmh: f64, length_m: f64, phase: impl FnMut() -> f64) -> Profile {
    let v = speed_kmh / 3.6;
    match road {
        Road::Random { class } => Profile::iso8608(class, length_m, 0.01, (0.011, 20.0), phase),
        Road::Pulse { height_m, length_m: l } => Profile::triangular_pulse(length_m, 0.005, 2.0 * v, height_m, l),
        Road::Drop { height_m } => {
            let n = (length_m / 0.005).ceil() as usize + 1;
            // A block the vehicle stands on, with a 20 mm rounded edge so the tyre's
            // footprint is not a perfect step.
            let at = v * 1.0;
            let h = (0..n)
                .map(|i| {
                    let x = i as f64 * 0.005;
                    height_m * (0.5 - 0.5 * ((x - at) / 0.02 * PI / 2.0).clamp(-PI / 2.0, PI / 2.0).sin()) - height_m
                })
                .collect();
            Profile { spacing_m: 0.005, height_m: h }
        }
    }
}

/// The half vehicle driven at `speed_kmh` over `profile` (front axle at its start at
/// time 0) for `duration_s`, sampled at `rate_hz`.
pub fn ride_motion(
    vehicle: &HalfCar,
    profile: &Profile,
    speed_kmh: f64,
    duration_s: f64,
    rate_hz: f64,
) -> HalfCarResponse {
    let v = speed_kmh / 3.6;
    let n = (duration_s * rate_hz).round() as usize;
    let front = profile.under_axle(v, rate_hz, n, 0.0);
    let rear = profile.under_axle(v, rate_hz, n, vehicle.front_axle_m + vehicle.rear_axle_m);
    vehicle.simulate(&front, &rear, rate_hz, 2, [0.0; 4])
}

/// The accelerometer channels from the half vehicle's motion, noise-free: seat
/// fore-aft from pitch, seat and axle vertical.
pub fn ride_channels(r: &HalfCarResponse) -> Vec<(String, Vec<f64>)> {
    let mut out = Vec::new();
    let x: Vec<f64> = r.pitch_acc_rad_s2.iter().map(|a| -SEAT_HEIGHT_M * a).collect();
    for (s, seat) in SEAT_CHANNELS.iter().enumerate() {
        out.push((format!("{seat}_x_m_s2"), x.clone()));
        out.push((format!("{seat}_z_m_s2"), r.seat_acc_m_s2[s].clone()));
    }
    for (a, axle) in AXLE_CHANNELS.iter().enumerate() {
        out.push((format!("{axle}_z_m_s2"), r.axle_acc_m_s2[a].clone()));
    }
    out
}
