//! How long the writer thread is away from its queue. Each piece of work it does
//! between two receives (a batch of frames, an event, a flush, a rotation) is timed;
//! the durations go into a histogram, and the longest is kept with what it was. While
//! the writer is away the sources' batches wait in the queue, and a stall longer than
//! the queue holds drops frames: these figures say how close a run came.

use std::time::Duration;

use serde::{Deserialize, Serialize};

/// Sub-buckets per power of two: about 9 % between bucket edges, so a quantile is
/// within 9 % (reported as its bucket's upper edge, never below the truth).
const SUB: u32 = 8;
/// Powers of two covered, from 1 µs: up to 2^40 µs (12.7 days).
const OCTAVES: u32 = 40;

/// What the writer was doing during a stall.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Work {
    /// Encoding and writing a batch of frames (the compressor's queue included).
    Frames,
    /// Writing an event.
    Event,
    /// Ending the open chunk on the flush timer (with `fsync = "flush"`, handing the
    /// fsync over).
    Flush,
    /// Closing a file and opening the next (rotation or `ctl split`).
    Rotation,
}

impl Work {
    /// For people and the status JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Work::Frames => "writing frames",
            Work::Event => "writing an event",
            Work::Flush => "flushing",
            Work::Rotation => "rotating files",
        }
    }
}

/// Log-linear histogram of the writer's stalls, in microseconds.
#[derive(Debug, Clone)]
pub struct Stalls {
    counts: Vec<u64>,
    count: u64,
    max_us: u64,
    longest: Option<(Work, u64)>,
    over_half_queue: u64,
}

impl Default for Stalls {
    fn default() -> Stalls {
        Stalls {
            counts: vec![0; (SUB * (OCTAVES + 1)) as usize],
            count: 0,
            max_us: 0,
            longest: None,
            over_half_queue: 0,
        }
    }
}

/// The bucket of `us`: exact below `SUB`, then `SUB` buckets per power of two.
fn bucket(us: u64) -> usize {
    if us < u64::from(SUB) {
        return us as usize;
    }
    let e = 63 - us.leading_zeros(); // 2^e <= us < 2^(e+1), e >= 3
    let sub = (us >> (e - SUB.trailing_zeros())) & u64::from(SUB - 1);
    let i = (SUB * (e - SUB.trailing_zeros() + 1) + sub as u32) as usize;
    i.min((SUB * (OCTAVES + 1)) as usize - 1)
}

/// The upper edge of bucket `i`, µs (the smallest duration of the next bucket).
fn upper_us(i: usize) -> u64 {
    let i = i as u64 + 1;
    let sub = u64::from(SUB);
    if i < sub {
        return i;
    }
    let e = i / sub - 1 + u64::from(SUB.trailing_zeros());
    let k = i % sub;
    (sub + k) << (e - u64::from(SUB.trailing_zeros()))
}

impl Stalls {
    /// One piece of work of `d`, doing `work`; `half_queue`, when known, is half the
    /// time the queue holds at the rate the sources deliver. Returns whether this one
    /// was longer than that.
    pub fn record(&mut self, d: Duration, work: Work, at_ns: u64, half_queue: Option<Duration>) -> bool {
        let us = d.as_micros().min(u128::from(u64::MAX)) as u64;
        self.counts[bucket(us)] += 1;
        self.count += 1;
        if us >= self.max_us {
            self.max_us = us;
            self.longest = Some((work, at_ns));
        }
        let over = half_queue.is_some_and(|h| d > h);
        if over {
            self.over_half_queue += 1;
        }
        over
    }

    /// The `q` quantile (0 to 1), ms: the upper edge of its bucket, at most the
    /// longest stall.
    pub fn quantile_ms(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        // (Less a hair: 0.99 × 1000 must be rank 990, not 991 by rounding.)
        let rank = ((q * self.count as f64 - 1e-9).ceil() as u64).clamp(1, self.count);
        let mut seen = 0;
        for (i, c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return upper_us(i).min(self.max_us) as f64 / 1e3;
            }
        }
        self.max_us as f64 / 1e3
    }

    /// The figures for `ctl status` and the run summary.
    pub fn snapshot(&self, queue: QueueFigures) -> StallStats {
        StallStats {
            count: self.count,
            p50_ms: self.quantile_ms(0.5),
            p99_ms: self.quantile_ms(0.99),
            p999_ms: self.quantile_ms(0.999),
            max_ms: self.max_us as f64 / 1e3,
            longest_in: self.longest.map(|(w, _)| w.as_str().to_string()),
            longest_at_ns: self.longest.map(|(_, t)| t),
            over_half_queue: self.over_half_queue,
            queue,
            fsync: Timings::default(),
            close: Timings::default(),
        }
    }
}

/// How long some work took, off the writer thread (fsync, finishing a file).
#[derive(Debug, Default, Clone, Serialize, Deserialize, PartialEq)]
pub struct Timings {
    /// How many.
    pub count: u64,
    /// Median, ms.
    pub p50_ms: f64,
    /// 99th percentile, ms.
    pub p99_ms: f64,
    /// The longest, ms.
    pub max_ms: f64,
}

impl Stalls {
    /// The distribution alone, for work timed off the writer thread.
    pub fn timings(&self) -> Timings {
        Timings {
            count: self.count,
            p50_ms: self.quantile_ms(0.5),
            p99_ms: self.quantile_ms(0.99),
            max_ms: self.max_us as f64 / 1e3,
        }
    }
}

/// The queue between the sources and the writer.
#[derive(Debug, Default, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct QueueFigures {
    /// Its bound, batches of up to 256 frames of one bus.
    pub capacity_batches: usize,
    /// The most it held at once in this run.
    pub peak_batches: usize,
    /// Batches per second the sources delivered over the last second.
    pub batches_per_s: f64,
    /// How long the queue holds at that rate, s (the longest stall that drops nothing).
    pub holds_s: Option<f64>,
}

/// The writer's stalls: how long it was away from its queue at a time.
#[derive(Debug, Default, Clone, Serialize, Deserialize, PartialEq)]
pub struct StallStats {
    /// Pieces of work timed.
    pub count: u64,
    /// Median, ms.
    pub p50_ms: f64,
    /// 99th percentile, ms.
    pub p99_ms: f64,
    /// 99.9th percentile, ms.
    pub p999_ms: f64,
    /// The longest, ms.
    pub max_ms: f64,
    /// What the writer was doing in the longest.
    pub longest_in: Option<String>,
    /// When the longest ended, ns since the epoch.
    pub longest_at_ns: Option<u64>,
    /// Stalls longer than half of what the queue holds (each a `stall` event).
    pub over_half_queue: u64,
    /// The queue.
    pub queue: QueueFigures,
    /// Each fsync of the open file (with `fsync = "flush"`, on its own thread): what
    /// the writer would have waited for had it synced itself.
    #[serde(default)]
    pub fsync: Timings,
    /// Finishing each rotated file (last chunks, summary, fsync), on the closer's
    /// thread.
    #[serde(default)]
    pub close: Timings,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckets_are_ordered_and_tight() {
        let mut last = 0;
        for us in (0..20_000u64).chain([1 << 20, 3 << 30, u64::MAX / 2]) {
            let b = bucket(us);
            assert!(b >= last, "{us}");
            last = b;
            // Its bucket's upper edge is above it, by less than one sub-bucket.
            let up = upper_us(b);
            assert!(up > us || b == (SUB * (OCTAVES + 1)) as usize - 1, "{us}: {up}");
            if (8..1 << OCTAVES).contains(&us) {
                assert!((up - us) as f64 <= us as f64 / 8.0 + 1.0, "{us}: {up}");
            }
        }
    }

    /// Known durations: 990 of 1 ms and 10 of 2 s. The median is 1 ms (within a
    /// sub-bucket, never below), the 99.9th percentile is the 2 s ones, the longest
    /// is exact and named, and the 2 s ones are over half of a 3 s queue.
    #[test]
    fn quantiles_of_known_durations() {
        let mut s = Stalls::default();
        let half = Some(Duration::from_millis(1500));
        let mut over = 0;
        for k in 0..1000u64 {
            let (d, w) = if k % 100 == 99 {
                (Duration::from_secs(2), Work::Flush)
            } else {
                (Duration::from_millis(1), Work::Frames)
            };
            over += u64::from(s.record(d, w, k, half));
        }
        let q = s.snapshot(QueueFigures::default());
        assert_eq!((q.count, over, q.over_half_queue), (1000, 10, 10));
        assert!(q.p50_ms >= 1.0 && q.p50_ms <= 1.0 * 1.125, "{}", q.p50_ms);
        assert!(q.p99_ms >= 1.0 && q.p99_ms <= 1.125, "{}", q.p99_ms);
        assert_eq!(q.p999_ms, 2000.0);
        assert_eq!(q.max_ms, 2000.0);
        assert_eq!((q.longest_in.as_deref(), q.longest_at_ns), (Some("flushing"), Some(999)));
    }
}
