//! Time as Bellows keeps it: nanoseconds since the Unix epoch (UTC), and the calendar
//! fields log headers and file names are written in.

/// Seconds from `origin_ns` to `t_ns` (negative before it).
#[inline]
pub fn seconds_since(t_ns: u64, origin_ns: u64) -> f64 {
    (i128::from(t_ns) - i128::from(origin_ns)) as f64 / 1e9
}

/// Wall-clock now, nanoseconds since the Unix epoch.
pub fn now_ns() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0)
}

/// UTC calendar date (year, month, day) and time of day (hour, minute, whole second) (whole seconds) of ns since the Unix epoch.
pub fn utc(time_ns: u64) -> (i64, u32, u32, i64, i64, i64) {
    let secs = (time_ns / 1_000_000_000) as i64;
    let (days, sod) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let (y, m, d) = civil_from_days(days);
    (y, m, d, sod / 3600, sod / 60 % 60, sod % 60)
}

/// `YYYY-MM-DD HH:MM:SS.mmm` (UTC) of a time in ns since the Unix epoch, for people.
pub fn utc_text(time_ns: u64) -> String {
    let (y, m, d, hh, mm, ss) = utc(time_ns);
    let ms = time_ns % 1_000_000_000 / 1_000_000;
    format!("{y:04}-{m:02}-{d:02} {hh:02}:{mm:02}:{ss:02}.{ms:03}")
}

/// UTC calendar fields of a time in ns since the Unix epoch: year, month, day, hour,
/// minute, second, millisecond, and the weekday (0 Sunday to 6 Saturday), as log
/// headers (ASC dates, BLF SYSTEMTIME) write them.
pub fn utc_fields(time_ns: u64) -> [i64; 8] {
    let (y, m, d, hh, mm, ss) = utc(time_ns);
    let days = (time_ns / 1_000_000_000) as i64 / 86_400;
    // 1970-01-01 was a Thursday.
    let weekday = (days + 4).rem_euclid(7);
    [y, m as i64, d as i64, hh, mm, ss, (time_ns % 1_000_000_000 / 1_000_000) as i64, weekday]
}

/// Days since 1970-01-01 of a Gregorian date (H. Hinnant's algorithm).
pub fn days_from_civil(y: i64, m: u32, d: u32) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y.rem_euclid(400);
    let mp = (m as i64 + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d as i64 - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// Gregorian date of a day count since 1970-01-01 (H. Hinnant's algorithm).
pub fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn day_counts_round_trip() {
        for z in [-800_000i64, -1, 0, 1, 11_016, 20_801, 2_000_000] {
            let (y, m, d) = civil_from_days(z);
            assert_eq!(days_from_civil(y, m, d), z);
        }
        assert_eq!(days_from_civil(2026, 12, 14), 20_801);
        assert_eq!(utc_text(1_797_292_044_185_478_000), "2026-12-14 23:47:24.185");
        assert_eq!(utc_text(951_782_400_999_999_999), "2000-02-29 00:00:00.999");
    }
}
