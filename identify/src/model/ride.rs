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

/// Height of a seat pan above the floor, m: a typical bus seat cushion, assumed (the
/// seed papers give no seat). The floor accelerometers' fore-aft signal is the pitch at
/// `SEAT_HEIGHT_M` less this.
pub const SEAT_PAN_ABOVE_FLOOR_M: f64 = 0.45;

/// Signal prefixes of the seat and axle accelerometers.
pub const SEAT_CHANNELS: [&str; 3] = ["seat_front", "seat_middle", "seat_rear"];
/// Signal prefixes of the floor accelerometers, each with the seat it is under (an
/// index into [`SEAT_CHANNELS`]): the driver's and the rear seat, for SEAT % (ISO
/// 10326-1 compares a seat with the floor under it).
pub const FLOOR_CHANNELS: [(&str, usize); 2] = [("floor_front", 0), ("floor_rear", 2)];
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

/// What the ride's accelerometers see, noise-free, per sample.
#[derive(Debug, Clone, PartialEq)]
pub struct RideAccels {
    /// Fore-aft at the seat pans (from pitch; the same at every seat), m/s².
    pub seat_x_m_s2: Vec<f64>,
    /// Vertical at the seat pans of [`SEAT_CHANNELS`], through the vehicle's cushion, m/s².
    pub seat_z_m_s2: [Vec<f64>; 3],
    /// Fore-aft at the floor (from pitch), m/s².
    pub floor_x_m_s2: Vec<f64>,
    /// Vertical at the floor under the seats of [`FLOOR_CHANNELS`], m/s².
    pub floor_z_m_s2: [Vec<f64>; 2],
    /// Vertical at the axles of [`AXLE_CHANNELS`], m/s².
    pub axle_z_m_s2: [Vec<f64>; 2],
}

impl RideAccels {
    /// The accelerometers of `vehicle` moving as `r`, sampled at `rate_hz`: the floor
    /// is the rigid body at each seat; each seat pan is its floor through the
    /// vehicle's cushion (vertical only: the cushion's fore-aft and the backrest are
    /// not modelled, so a seat's x is the body's at the pan's height).
    pub fn new(vehicle: &HalfCar, mut r: HalfCarResponse, rate_hz: f64) -> RideAccels {
        // What no accelerometer sees goes before the cushions run: an eight-hour ride's
        // series are 295 MB each.
        r.body_acc_m_s2 = Vec::new();
        r.deflection_m = Default::default();
        r.pressure_pa = Default::default();
        r.tyre_force_n = Default::default();
        let seat_z_m_s2 = r.floor_acc_m_s2.each_ref().map(|f| vehicle.seat.seat_acc(f, rate_hz));
        let mut floors = r.floor_acc_m_s2.map(Some);
        let floor_z_m_s2 = FLOOR_CHANNELS.map(|(_, seat)| floors[seat].take().unwrap_or_default());
        let pitch = |h: f64| r.pitch_acc_rad_s2.iter().map(|a| -h * a).collect::<Vec<f64>>();
        RideAccels {
            seat_x_m_s2: pitch(SEAT_HEIGHT_M),
            seat_z_m_s2,
            floor_x_m_s2: pitch(SEAT_HEIGHT_M - SEAT_PAN_ABOVE_FLOOR_M),
            floor_z_m_s2,
            axle_z_m_s2: r.axle_acc_m_s2,
        }
    }

    /// Samples per channel.
    pub fn len(&self) -> usize {
        self.seat_x_m_s2.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.seat_x_m_s2.is_empty()
    }

    /// The channels under the names of `vehicle_accel.dbc`: fore-aft and vertical of
    /// the seats and the floor, vertical of the axles.
    pub fn channels(self) -> Vec<(String, Vec<f64>)> {
        let mut out = Vec::new();
        for (s, (seat, z)) in SEAT_CHANNELS.iter().zip(self.seat_z_m_s2).enumerate() {
            out.push((format!("{seat}_x_m_s2"), self.seat_x_m_s2.clone()));
            out.push((format!("{seat}_z_m_s2"), z));
            if let Some(((floor, _), z)) = FLOOR_CHANNELS.iter().zip(&self.floor_z_m_s2).find(|((_, at), _)| *at == s) {
                out.push((format!("{floor}_x_m_s2"), self.floor_x_m_s2.clone()));
                out.push((format!("{floor}_z_m_s2"), z.clone()));
            }
        }
        for (axle, z) in AXLE_CHANNELS.iter().zip(self.axle_z_m_s2) {
            out.push((format!("{axle}_z_m_s2"), z));
        }
        out
    }
}

/// The accelerometer channels of `vehicle` moving as `r` at `rate_hz`, noise-free
/// ([`RideAccels::channels`]).
pub fn ride_channels(vehicle: &HalfCar, r: HalfCarResponse, rate_hz: f64) -> Vec<(String, Vec<f64>)> {
    RideAccels::new(vehicle, r, rate_hz).channels()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A floor moving as a steady 4 Hz sine gives seat pans moving at the cushion's
    /// closed-form transmissibility; the floor's fore-aft is the pitch at the floor's
    /// height, the seat's at the pan's; the floor channels are the body under the
    /// driver's and the rear seat.
    #[test]
    fn seat_pans_ride_their_cushions_and_floors_the_body() {
        let fs = 1280.0;
        let n = (8.0 * fs) as usize;
        let sine = |amp: f64, f: f64| (0..n).map(|i| amp * (2.0 * PI * f * i as f64 / fs).sin()).collect::<Vec<f64>>();
        let r = HalfCarResponse {
            pitch_acc_rad_s2: sine(0.1, 1.5),
            floor_acc_m_s2: [sine(1.0, 4.0), sine(2.0, 4.0), sine(3.0, 4.0)],
            axle_acc_m_s2: [sine(5.0, 9.0), sine(6.0, 9.0)],
            ..HalfCarResponse::default()
        };
        let bus = HalfCar::city_bus();
        let a = RideAccels::new(&bus, r.clone(), fs);
        // Cushion 4 Hz, ζ 0.3: T = √(1 + 0.6²)/0.6 at resonance.
        let t = (1.0f64 + 0.36).sqrt() / 0.6;
        for (s, amp) in [1.0, 2.0, 3.0].iter().enumerate() {
            let steady = &a.seat_z_m_s2[s][n / 2..];
            let peak = steady.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!((peak / (amp * t) - 1.0).abs() < 2e-3, "seat {s}: {peak} against {}", amp * t);
        }
        assert_eq!(a.floor_z_m_s2, [r.floor_acc_m_s2[0].clone(), r.floor_acc_m_s2[2].clone()]);
        assert!(
            (a.floor_x_m_s2[100] + (SEAT_HEIGHT_M - SEAT_PAN_ABOVE_FLOOR_M) * r.pitch_acc_rad_s2[100]).abs() < 1e-15
        );
        assert!((a.seat_x_m_s2[100] + SEAT_HEIGHT_M * r.pitch_acc_rad_s2[100]).abs() < 1e-15);
        let names: Vec<String> = a.channels().into_iter().map(|(n, _)| n).collect();
        assert_eq!(
            names,
            [
                "seat_front_x_m_s2",
                "seat_front_z_m_s2",
                "floor_front_x_m_s2",
                "floor_front_z_m_s2",
                "seat_middle_x_m_s2",
                "seat_middle_z_m_s2",
                "seat_rear_x_m_s2",
                "seat_rear_z_m_s2",
                "floor_rear_x_m_s2",
                "floor_rear_z_m_s2",
                "axle_front_z_m_s2",
                "axle_rear_z_m_s2"
            ]
        );
    }
}
