//! Time you can trust: what the writer checks of the clocks behind a recording.
//!
//! Sans-io, fed by the writer: [`BusTime`] watches one bus's frame times (a stamp
//! before 2000 or more than a day ahead of the recording machine's clock, and time
//! going backwards within the bus); [`StepWatch`] watches the recording machine's
//! wall clock against its boot-time clock, which no one can set, so that an NTP or
//! manual step shows as a jump between the two. Each finding is an event; the frames
//! are written as they came (a reader keeps working on any times).

use recording::frame::Frame;

/// 2000-01-01T00:00:00Z, ns since the epoch: no CAN log of interest is older, and a
/// controller without a battery-backed clock starts at 1970.
pub const YEAR_2000_NS: u64 = 946_684_800_000_000_000;
/// A stamp further ahead of the recording machine's clock than this is implausible.
pub const FUTURE_NS: u64 = 86_400_000_000_000;
/// A step of the wall clock larger than this is an event: NTP slews by at most
/// 500 ppm (0.5 ms a second), so between two looks a second apart only a step gets
/// past it.
pub const STEP_NS: i64 = 10_000_000;

/// What [`BusTime`] found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TimeFinding {
    /// A frame older than the one before it on the same bus.
    Backwards {
        /// The frame's time.
        time_ns: u64,
        /// The time of the frame before it.
        previous_ns: u64,
    },
    /// The first of a run of implausible stamps.
    Implausible {
        /// The frame's time.
        time_ns: u64,
        /// Before 2000 (else: far in the future).
        before_2000: bool,
    },
    /// Plausible stamps again, after `frames` implausible ones.
    PlausibleAgain {
        /// The frame's time.
        time_ns: u64,
        /// Implausible frames in the run just ended.
        frames: u64,
    },
}

/// One bus's frame times.
#[derive(Debug, Default)]
pub struct BusTime {
    last_ns: Option<u64>,
    /// Implausible frames in the current run, if in one.
    run: Option<u64>,
    /// Frames older than the one before them, over the recording.
    pub backwards: u64,
    /// Implausible stamps over the recording.
    pub implausible: u64,
}

impl BusTime {
    /// Look at frames just taken; `now_ns` is the recording machine's wall clock.
    pub fn feed(&mut self, frames: &[Frame], now_ns: u64, out: &mut Vec<TimeFinding>) {
        for f in frames {
            let t = f.time_ns;
            if let Some(prev) = self.last_ns
                && t < prev
            {
                self.backwards += 1;
                out.push(TimeFinding::Backwards { time_ns: t, previous_ns: prev });
            }
            self.last_ns = Some(t);
            let before_2000 = t < YEAR_2000_NS;
            if before_2000 || t > now_ns.saturating_add(FUTURE_NS) {
                self.implausible += 1;
                match self.run.as_mut() {
                    Some(n) => *n += 1,
                    None => {
                        self.run = Some(1);
                        out.push(TimeFinding::Implausible { time_ns: t, before_2000 });
                    }
                }
            } else if let Some(frames) = self.run.take() {
                out.push(TimeFinding::PlausibleAgain { time_ns: t, frames });
            }
        }
    }
}

/// The recording machine's wall clock against its boot-time clock.
#[derive(Debug, Default)]
pub struct StepWatch {
    offset_ns: Option<i128>,
}

impl StepWatch {
    /// One look at both clocks; the step since the last look, ns (positive: the wall
    /// clock jumped ahead), when it is more than [`STEP_NS`].
    pub fn sample(&mut self, wall_ns: u64, boot_ns: u64) -> Option<i64> {
        let offset = i128::from(wall_ns) - i128::from(boot_ns);
        let step = self.offset_ns.map(|o| offset - o);
        self.offset_ns = Some(offset);
        let step = i64::try_from(step?).unwrap_or(i64::MAX);
        (step.abs() > STEP_NS).then_some(step)
    }

    /// [`StepWatch::sample`] of this machine's CLOCK_REALTIME and CLOCK_BOOTTIME.
    pub fn look(&mut self) -> Option<i64> {
        let wall = recording::time::now_ns();
        let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: clock_gettime writes one timespec into the one we pass.
        if unsafe { libc::clock_gettime(libc::CLOCK_BOOTTIME, &mut ts) } != 0 {
            return None;
        }
        let boot = u64::try_from(ts.tv_sec).unwrap_or(0) * 1_000_000_000 + u64::try_from(ts.tv_nsec).unwrap_or(0);
        self.sample(wall, boot)
    }
}

/// `1.234 s` or `12.3 ms`, for event texts.
pub fn span_text(ns: u64) -> String {
    if ns >= 1_000_000_000 { format!("{:.3} s", ns as f64 / 1e9) } else { format!("{:.1} ms", ns as f64 / 1e6) }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(t: u64) -> Frame {
        Frame::data_frame(t, 0x100, false, &[0; 8]).unwrap()
    }

    #[test]
    fn backwards_and_implausible_stamps_are_found_once_each() {
        let now = 1_798_000_000_000_000_000;
        let mut b = BusTime::default();
        let mut out = Vec::new();
        let frames: Vec<Frame> = [now - 3_000, now - 2_000, now - 2_500, now - 1_000, 5, 6, now + 2 * FUTURE_NS, now]
            .into_iter()
            .map(at)
            .collect();
        b.feed(&frames, now, &mut out);
        assert_eq!(
            out,
            [
                TimeFinding::Backwards { time_ns: now - 2_500, previous_ns: now - 2_000 },
                TimeFinding::Backwards { time_ns: 5, previous_ns: now - 1_000 },
                TimeFinding::Implausible { time_ns: 5, before_2000: true },
                TimeFinding::Backwards { time_ns: now, previous_ns: now + 2 * FUTURE_NS },
                TimeFinding::PlausibleAgain { time_ns: now, frames: 3 },
            ]
        );
        assert_eq!((b.backwards, b.implausible), (3, 3));
    }

    #[test]
    fn a_step_of_the_wall_clock_is_found_and_a_slew_is_not() {
        let mut w = StepWatch::default();
        let boot = 1_000_000_000_000;
        let wall = 1_798_000_000_000_000_000;
        assert_eq!(w.sample(wall, boot), None, "the first look has nothing to compare");
        // A second later, NTP slewing at its 500 ppm maximum: 0.5 ms.
        assert_eq!(w.sample(wall + 1_000_500_000, boot + 1_000_000_000), None);
        // Then set back by 30 s.
        assert_eq!(w.sample(wall + 2_000_500_000 - 30_000_000_000, boot + 2_000_000_000), Some(-30_000_000_000));
        // And forward by 11 ms.
        assert_eq!(w.sample(wall + 3_011_500_000 - 30_000_000_000, boot + 3_000_000_000), Some(11_000_000));
        // The real clocks of this machine, looked at twice: no step.
        let mut real = StepWatch::default();
        assert_eq!(real.look(), None);
        assert_eq!(real.look(), None);
    }
}
