//! The time-map metadata record (`bellows.time_map`): what `bellows align --write`
//! stores in a recording so that every read gives its times on another recording's
//! clock (the reference).
//!
//! The map is the alignment as `bellows align` reports it. An event the reference
//! stamps `t` seconds after `reference_start_ns` this recording stamps
//! `t + offset_s + drift_ppm·1e-6·t` seconds after `reference_start_ns`, by its own
//! clock; a read maps each of its stamps back: `t = (x − offset_s) / (1 + drift)`,
//! with `x` the stamp's seconds after `reference_start_ns`. The stamps in the file
//! are never changed.

use std::collections::BTreeMap;

use super::test_run::MetaValue;

/// Name of the time-map metadata record. A file may hold several (each `--write`
/// adds one); the last one counts.
pub const TIME_MAP_METADATA: &str = "bellows.time_map";

const REFERENCE: &str = "reference";
const REFERENCE_START_NS: &str = "reference_start_ns";
const OFFSET_S: &str = "offset_s";
const DRIFT_PPM: &str = "drift_ppm";
const MEASURED_WITH: &str = "measured_with";

/// This recording's clock against a reference's.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TimeMap {
    /// The reference: the file whose clock reads are put on (its name, for people).
    pub reference: String,
    /// The reference's time zero, ns since the epoch by its clock (its start, or for
    /// a table with no date this recording's start).
    pub reference_start_ns: u64,
    /// This clock's lead over the reference's at `reference_start_ns`, s.
    pub offset_s: f64,
    /// How much faster this clock runs, ppm.
    pub drift_ppm: f64,
    /// What the map was measured from (the two signals), for people.
    pub measured_with: String,
}

impl TimeMap {
    /// The metadata record's map.
    pub fn to_map(&self) -> BTreeMap<String, String> {
        BTreeMap::from([
            (REFERENCE.into(), self.reference.clone()),
            (REFERENCE_START_NS.into(), self.reference_start_ns.text()),
            (OFFSET_S.into(), self.offset_s.text()),
            (DRIFT_PPM.into(), self.drift_ppm.text()),
            (MEASURED_WITH.into(), self.measured_with.clone()),
        ])
    }

    /// Read a time-map record; a key missing or not a number is an error naming it.
    pub fn from_map(m: &BTreeMap<String, String>) -> Result<TimeMap, String> {
        fn number<T: MetaValue>(m: &BTreeMap<String, String>, key: &str) -> Result<T, String> {
            let text = m.get(key).ok_or_else(|| format!("key `{key}` is missing"))?;
            T::parse(text).ok_or_else(|| format!("key `{key}` is `{text}`, not a number"))
        }
        let map = TimeMap {
            reference: m.get(REFERENCE).cloned().unwrap_or_default(),
            reference_start_ns: number(m, REFERENCE_START_NS)?,
            offset_s: number(m, OFFSET_S)?,
            drift_ppm: number(m, DRIFT_PPM)?,
            measured_with: m.get(MEASURED_WITH).cloned().unwrap_or_default(),
        };
        // A clock that runs backwards or stands still maps nothing.
        if map.drift_ppm <= -1e5 || map.drift_ppm >= 1e5 {
            return Err(format!("key `{DRIFT_PPM}` is {} ppm, beyond ±100 000 ppm", map.drift_ppm));
        }
        Ok(map)
    }

    fn rate(&self) -> f64 {
        1.0 + self.drift_ppm * 1e-6
    }

    /// A stamp of this recording's clock on the reference's, ns since the epoch.
    pub fn to_reference_ns(&self, stamp_ns: u64) -> u64 {
        let x_ns = (i128::from(stamp_ns) - i128::from(self.reference_start_ns)) as f64;
        let t_ns = (x_ns - self.offset_s * 1e9) / self.rate();
        clamp_ns(i128::from(self.reference_start_ns) + t_ns.round() as i128)
    }

    /// A time on the reference's clock as this recording's clock stamps it (the
    /// inverse of [`TimeMap::to_reference_ns`]), ns since the epoch.
    pub fn to_stamp_ns(&self, reference_ns: u64) -> u64 {
        let t_ns = (i128::from(reference_ns) - i128::from(self.reference_start_ns)) as f64;
        let x_ns = self.offset_s * 1e9 + self.rate() * t_ns;
        clamp_ns(i128::from(self.reference_start_ns) + x_ns.round() as i128)
    }

    /// This map followed by `next` (a map measured on times this one gave): one map
    /// from this recording's stamps to `next`'s reference.
    pub fn then(&self, next: &TimeMap) -> TimeMap {
        // x: s after next's reference start; s1: this map's reference start there.
        // This map gives x1 = s1 + (x − s1 − o1)/(1 + d1), next gives
        // (x1 − o2)/(1 + d2) = (x − O)/(1 + D) with 1 + D = (1 + d1)(1 + d2) and
        // O = o1 + o2(1 + d1) − s1·d1.
        let s1 = (i128::from(self.reference_start_ns) - i128::from(next.reference_start_ns)) as f64 / 1e9;
        let (d1, d2) = (self.drift_ppm * 1e-6, next.drift_ppm * 1e-6);
        TimeMap {
            reference: next.reference.clone(),
            reference_start_ns: next.reference_start_ns,
            offset_s: self.offset_s + next.offset_s * (1.0 + d1) - s1 * d1,
            drift_ppm: ((1.0 + d1) * (1.0 + d2) - 1.0) * 1e6,
            measured_with: next.measured_with.clone(),
        }
    }
}

fn clamp_ns(v: i128) -> u64 {
    v.clamp(0, i128::from(u64::MAX)) as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(start_ns: u64, offset_s: f64, drift_ppm: f64) -> TimeMap {
        TimeMap {
            reference: "rig.mcap".into(),
            reference_start_ns: start_ns,
            offset_s,
            drift_ppm,
            measured_with: "actuator_m, body_z_m_s2".into(),
        }
    }

    #[test]
    fn stamps_map_onto_the_reference_and_back() {
        let start = 1_797_000_000_000_000_000u64;
        // A clock 12.5 ms ahead and 200 ppm fast: the reference's t = 100 s it
        // stamps 100 + 0.0125 + 0.02 s after the reference's start.
        let m = map(start, 0.0125, 200.0);
        let stamp = start + 100_032_500_000;
        assert_eq!(m.to_reference_ns(stamp), start + 100_000_000_000);
        assert_eq!(m.to_stamp_ns(start + 100_000_000_000), stamp);
        // Before the reference started, and the identity.
        assert_eq!(m.to_reference_ns(start - 987_654_321), start - (987_654_321 + 12_500_000) * 5000 / 5001);
        let same = map(start, 0.0, 0.0);
        for s in [0, start - 1, start, start + 3_600_000_000_123] {
            assert_eq!(same.to_reference_ns(s), s);
        }
        assert_eq!(map(start, 100.0, 0.0).to_reference_ns(5), 0, "before the epoch is clamped, not wrapped");
    }

    #[test]
    fn a_map_of_a_map_is_one_map() {
        let a = 1_797_000_000_000_000_000u64;
        let first = map(a + 7_000_000_000, 3600.04, -150.0);
        let second = map(a, 0.25, 40.0);
        let both = first.then(&second);
        for s in [a, a + 3_600_000_000_000, a + 7_300_000_000_000] {
            let two = second.to_reference_ns(first.to_reference_ns(s)) as i128;
            assert!((both.to_reference_ns(s) as i128 - two).abs() <= 1, "{s}: {two}");
        }
        assert_eq!(both.reference_start_ns, a);
    }

    #[test]
    fn the_record_reads_back_and_a_bad_one_says_which_key() {
        let m = map(1_797_000_000_123_456_789, 3600.0400000001, -149.987_654_321);
        assert_eq!(TimeMap::from_map(&m.to_map()).unwrap(), m);
        let mut bad = m.to_map();
        bad.insert(OFFSET_S.into(), "soon".into());
        assert_eq!(TimeMap::from_map(&bad).unwrap_err(), "key `offset_s` is `soon`, not a number");
        bad.remove(REFERENCE_START_NS);
        assert_eq!(TimeMap::from_map(&bad).unwrap_err(), "key `reference_start_ns` is missing");
        let mut fast = m.to_map();
        fast.insert(DRIFT_PPM.into(), "-1e6".into());
        assert!(TimeMap::from_map(&fast).unwrap_err().contains("beyond"));
    }
}
