//! Kinds of the `/bellows/events` messages.

use std::fmt;

macro_rules! event_kinds {
    ($($(#[$doc:meta])* $variant:ident = $wire:literal,)*) => {
        /// What an event in `/bellows/events` reports (its `kind` field on the wire).
        #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
        pub enum EventKind {
            $($(#[$doc])* $variant,)*
        }

        impl EventKind {
            /// Every kind, in the order of docs/FORMAT.md.
            pub const ALL: &'static [EventKind] = &[$(EventKind::$variant,)*];

            /// The `kind` string written to the file.
            pub fn as_str(self) -> &'static str {
                match self {
                    $(EventKind::$variant => $wire,)*
                }
            }

            /// The kind of a `kind` string; `None` for one this version does not know
            /// (a newer writer's).
            pub fn parse(s: &str) -> Option<EventKind> {
                match s {
                    $($wire => Some(EventKind::$variant),)*
                    _ => None,
                }
            }
        }
    };
}

event_kinds! {
    /// The recorder started (count: the number of sources).
    Start = "start",
    /// The recorder stopped.
    Stop = "stop",
    /// An operator's mark (`bellows ctl mark`).
    Mark = "mark",
    /// The file ends here and continues in the next (rotation or `ctl split`).
    Split = "split",
    /// A log source reached its end.
    SourceEnd = "source_end",
    /// A live source stopped delivering.
    SourceLost = "source_lost",
    /// A live source delivers again (count: the gap in ms).
    SourceRestored = "source_restored",
    /// Frames the writer could not take (count: frames).
    Drops = "drops",
    /// Frames lost in the socket receive queue, `SO_RXQ_OVFL` (count: frames).
    KernelDrops = "kernel_drops",
    /// The source's clock is not wall time; frames are stamped on arrival.
    Clock = "clock",
    /// An error a source reported.
    Error = "error",
    /// The writer writes again after a write error (`resume_after_error_s`).
    Resumed = "resumed",
    /// Frames whose id the DBC does not define, per file (count: frames).
    UnknownIds = "unknown_ids",
    /// Decoded values outside their DBC range, per file (count: values).
    OutOfRange = "out_of_range",
    /// A sample counter skipped (count: samples missing).
    CounterGap = "counter_gap",
    /// A sample counter restarted.
    CounterReset = "counter_reset",
    /// A sample counter repeated a value.
    CounterRepeat = "counter_repeat",
    /// The sample counters' totals over the file (count: samples missing).
    CounterSummary = "counter_summary",
    /// A `[[limit]]` of the config was crossed (text: signal, value, limit).
    Limit = "limit",
    /// The `[trigger]` fired: this file is its window (text: signal, edge, level, window).
    Trigger = "trigger",
    /// A log's line or record that is not a frame the reader knows (a LIN frame in an
    /// ASC log, a bus-status line): skipped, and the import goes on (count: lines of
    /// that kind so far; the last such event of a log counts them all).
    Skipped = "skipped",
    /// A log's note on the bus (a TRC or ASC bus-status line, an error-counter change).
    BusStatus = "bus_status",
    /// The writer was away from its queue for more than half of what the queue holds
    /// (count: the stall in ms; text: what it was doing).
    Stall = "stall",
    /// A complete recording deleted to keep the folder within `max_total_bytes` or
    /// `min_free_bytes` (count: its bytes; text: the file and why).
    Deleted = "deleted",
    /// A message with a DBC cycle time missing for three cycles (count: ms missing).
    Timeout = "timeout",
    /// A timed-out message received again (count: the gap in ms).
    TimeoutEnd = "timeout_end",
    /// The bus controller's error state changed, from its error frames (text: from and
    /// to: `active`, `warning`, `passive`, `bus_off`).
    ErrorState = "error_state",
    /// A J1939 transport protocol transfer (BAM or RTS/CTS) ended before its last
    /// packet: its payload is not decoded (text: sender, receiver, PGN, packets, why).
    TransportIncomplete = "tp_incomplete",
    /// A J1939 transport protocol transfer ended by a connection abort (text: the
    /// reason the abort gave).
    TransportAborted = "tp_aborted",
    /// The recording machine's wall clock stepped by more than 10 ms (NTP or a manual
    /// change; count: the step in ms; text: its size and direction): the frames'
    /// kernel stamps before and after it are on different timelines.
    ClockStep = "clock_step",
    /// A frame older than the frame before it on the same bus (count: how much older,
    /// ms).
    TimeBackwards = "time_backwards",
    /// Frames stamped before 2000 or more than a day ahead of the recording machine's
    /// clock (a device without a set clock): the first of a run, and the first good
    /// stamp after it (count: the frames in the run).
    TimeImplausible = "time_implausible",
}

impl EventKind {
    /// How serious it is, as a `foxglove.Log` level: 2 info, 3 warning, 4 error.
    pub fn log_level(self) -> i32 {
        use EventKind::*;
        match self {
            Start | Stop | Mark | Split | SourceEnd | SourceRestored | Clock | Resumed | CounterSummary | Trigger
            | Skipped | Deleted | TimeoutEnd => 2,
            SourceLost | Drops | KernelDrops | UnknownIds | OutOfRange | CounterGap | CounterReset | CounterRepeat
            | Limit | BusStatus | Stall | Timeout | ErrorState | TransportIncomplete | TransportAborted | ClockStep
            | TimeBackwards | TimeImplausible => 3,
            Error => 4,
        }
    }
}

impl fmt::Display for EventKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_round_trip_and_are_distinct() {
        let mut seen = std::collections::BTreeSet::new();
        for k in EventKind::ALL {
            assert_eq!(EventKind::parse(k.as_str()), Some(*k));
            assert!(seen.insert(k.as_str()), "{k} twice");
        }
        assert_eq!(EventKind::parse("limit_from_the_future"), None);
        assert_eq!(EventKind::CounterGap.to_string(), "counter_gap");
    }
}
