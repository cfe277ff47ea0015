//! Bus health, from the frames the writer takes: per message, the measured cycle time
//! against the DBC's `GenMsgCycleTime` and a `timeout` event when a message is missing
//! for three cycles (and a `timeout_end` when it returns); per bus, error frames by
//! SocketCAN error class, the controller's error state (active, warning, passive,
//! bus-off) from its error frames, with an `error_state` event on each change, and the
//! bus load in percent of the configured bitrate.
//!
//! The load counts each frame's nominal length on the wire without stuff bits (CAN 2.0:
//! 47 bits of overhead for an 11-bit id, 67 for a 29-bit one, plus 8 per data byte,
//! interframe space included; CAN FD frames by the same arbitration-rate count, which
//! overstates them when the data phase is faster). Stuff bits add up to a fifth, so the
//! true load is between this figure and 1.2 times it.

use std::collections::{BTreeMap, HashMap};

use serde::{Deserialize, Serialize};

use recording::frame::Frame;

/// SocketCAN's error classes (the bits of an error frame's id, linux/can/error.h).
pub const ERROR_CLASSES: [(u32, &str); 9] = [
    (0x001, "tx_timeout"),
    (0x002, "lost_arbitration"),
    (0x004, "controller"),
    (0x008, "protocol"),
    (0x010, "transceiver"),
    (0x020, "no_ack"),
    (0x040, "bus_off"),
    (0x080, "bus_error"),
    (0x100, "restarted"),
];
const CRTL: u32 = 0x004;
const BUSOFF: u32 = 0x040;
const RESTARTED: u32 = 0x100;
// data[1] of a controller error (CAN_ERR_CRTL_*).
const RX_WARNING: u8 = 0x04;
const TX_WARNING: u8 = 0x08;
const RX_PASSIVE: u8 = 0x10;
const TX_PASSIVE: u8 = 0x20;
const ACTIVE: u8 = 0x40;

/// Nominal bits of `f` on the wire, without stuff bits (see the module's docs).
pub fn frame_bits(f: &Frame) -> u64 {
    let overhead = if f.is_extended() { 67 } else { 47 };
    let data = if f.is_rtr() { 0 } else { 8 * u64::from(f.len) };
    overhead + data
}

/// A missed message: after this many cycles without it, it has timed out.
const TIMEOUT_CYCLES: f64 = 3.0;

/// What changed, for the writer to write as events.
#[derive(Debug, Clone, PartialEq)]
pub enum Change {
    /// A message missing for three cycles (since its last frame, or the start).
    Timeout {
        /// Its name.
        message: String,
        /// Its DBC cycle time, ms.
        cycle_ms: f64,
        /// How long it has been missing, ms.
        missing_ms: f64,
    },
    /// A timed-out message received again.
    Back {
        /// Its name.
        message: String,
        /// Since its previous frame (or the start), ms.
        gap_ms: f64,
    },
    /// The controller's error state changed.
    ErrorState {
        /// The state before.
        from: &'static str,
        /// The state now.
        to: &'static str,
    },
}

#[derive(Debug, Clone)]
struct Message {
    name: String,
    id: u32,
    extended: bool,
    cycle_ms: f64,
    last_ns: Option<u64>,
    count: u64,
    /// Sum and count of the intervals since the last snapshot, ms.
    dt_sum_ms: f64,
    dt_n: u64,
    /// The mean interval of the last snapshot that had any, ms.
    measured_ms: Option<f64>,
    timed_out: bool,
    timeouts: u64,
}

/// The health of one bus.
#[derive(Debug, Clone)]
pub struct BusHealth {
    bitrate: Option<f64>,
    messages: Vec<Message>,
    index: HashMap<(u32, bool), usize>,
    bits: u64,
    errors: [u64; 9],
    state: &'static str,
    load_pct: Option<f64>,
    bits_per_s: f64,
    started_ns: Option<u64>,
    /// The earliest a watched message can time out, ns: frames before it need no scan.
    next_deadline_ns: u64,
}

impl BusHealth {
    /// For a bus of `bitrate` bit/s (when known) whose DBC is `dbc`.
    pub fn new(bitrate: Option<u32>, dbc: Option<&recording::dbc::Database>) -> BusHealth {
        let messages: Vec<Message> = dbc
            .map(|d| {
                d.messages
                    .iter()
                    .filter_map(|m| {
                        Some(Message {
                            name: m.name.clone(),
                            id: m.id,
                            extended: m.extended,
                            cycle_ms: m.cycle_time_ms?,
                            last_ns: None,
                            count: 0,
                            dt_sum_ms: 0.0,
                            dt_n: 0,
                            measured_ms: None,
                            timed_out: false,
                            timeouts: 0,
                        })
                    })
                    .collect()
            })
            .unwrap_or_default();
        let index = messages.iter().enumerate().map(|(i, m)| ((m.id, m.extended), i)).collect();
        BusHealth {
            bitrate: bitrate.filter(|b| *b > 0).map(f64::from),
            messages,
            index,
            bits: 0,
            errors: [0; 9],
            state: "active",
            load_pct: None,
            bits_per_s: 0.0,
            started_ns: None,
            next_deadline_ns: 0,
        }
    }

    /// Take frames of this bus, in receive order; what changed goes to `out`.
    pub fn feed(&mut self, frames: &[Frame], out: &mut Vec<Change>) {
        for f in frames {
            if self.started_ns.is_none() {
                self.started_ns = Some(f.time_ns);
                self.next_deadline_ns = f.time_ns;
            }
            // Frames come in batches that can span a gap: what is late is judged at
            // each frame's time, before the frame is counted.
            if f.time_ns > self.next_deadline_ns {
                self.timeouts(f.time_ns, out);
            }
            self.bits += frame_bits(f);
            if f.is_error() {
                for (k, (bit, _)) in ERROR_CLASSES.iter().enumerate() {
                    if f.id & bit != 0 {
                        self.errors[k] += 1;
                    }
                }
                let to = if f.id & BUSOFF != 0 {
                    "bus_off"
                } else if f.id & RESTARTED != 0 {
                    "active"
                } else if f.id & CRTL != 0 {
                    let d = f.data[1];
                    if d & (RX_PASSIVE | TX_PASSIVE) != 0 {
                        "passive"
                    } else if d & (RX_WARNING | TX_WARNING) != 0 {
                        "warning"
                    } else if d & ACTIVE != 0 {
                        "active"
                    } else {
                        self.state
                    }
                } else {
                    self.state
                };
                if to != self.state {
                    out.push(Change::ErrorState { from: self.state, to });
                    self.state = to;
                }
                continue;
            }
            let Some(&i) = self.index.get(&(f.id, f.is_extended())) else { continue };
            let m = &mut self.messages[i];
            if let Some(last) = m.last_ns {
                let dt_ms = f.time_ns.saturating_sub(last) as f64 / 1e6;
                if m.timed_out {
                    // A gap is reported as one, not averaged into the cycle.
                    out.push(Change::Back { message: m.name.clone(), gap_ms: dt_ms });
                } else {
                    m.dt_sum_ms += dt_ms;
                    m.dt_n += 1;
                }
            } else if m.timed_out {
                let since = self.started_ns.unwrap_or(f.time_ns);
                out.push(Change::Back {
                    message: m.name.clone(),
                    gap_ms: f.time_ns.saturating_sub(since) as f64 / 1e6,
                });
            }
            m.timed_out = false;
            m.last_ns = Some(f.time_ns);
            m.count += 1;
            let deadline = f.time_ns.saturating_add((TIMEOUT_CYCLES * m.cycle_ms * 1e6) as u64);
            self.next_deadline_ns = self.next_deadline_ns.min(deadline);
        }
    }

    /// The messages missing for three cycles at `now_ns`.
    fn timeouts(&mut self, now_ns: u64, out: &mut Vec<Change>) {
        let Some(start) = self.started_ns else { return };
        let mut next = u64::MAX;
        for m in &mut self.messages {
            let since = m.last_ns.unwrap_or(start);
            let missing_ms = now_ns.saturating_sub(since) as f64 / 1e6;
            let limit_ms = TIMEOUT_CYCLES * m.cycle_ms;
            if !m.timed_out && missing_ms > limit_ms {
                m.timed_out = true;
                m.timeouts += 1;
                out.push(Change::Timeout { message: m.name.clone(), cycle_ms: m.cycle_ms, missing_ms });
            }
            if !m.timed_out {
                next = next.min(since.saturating_add((limit_ms * 1e6) as u64));
            }
        }
        // A message received since moves its own deadline later: an early one only
        // costs a scan.
        self.next_deadline_ns = next;
    }

    /// At `now_ns` (on the frames' clock), `dt_s` after the last tick: the load, and
    /// the messages that have timed out.
    pub fn tick(&mut self, now_ns: u64, dt_s: f64, out: &mut Vec<Change>) {
        self.bits_per_s = self.bits as f64 / dt_s.max(1e-9);
        self.bits = 0;
        self.load_pct = self.bitrate.map(|b| 100.0 * self.bits_per_s / b);
        for m in &mut self.messages {
            if m.dt_n > 0 {
                m.measured_ms = Some(m.dt_sum_ms / m.dt_n as f64);
                (m.dt_sum_ms, m.dt_n) = (0.0, 0);
            }
        }
        self.timeouts(now_ns, out);
    }

    /// The figures for `ctl status`.
    pub fn snapshot(&self, bus: &str) -> HealthSnapshot {
        HealthSnapshot {
            bus: bus.to_string(),
            load_pct: self.load_pct,
            bits_per_s: self.bits_per_s,
            error_state: self.state.to_string(),
            errors: ERROR_CLASSES
                .iter()
                .zip(self.errors)
                .filter(|(_, n)| *n > 0)
                .map(|((_, name), n)| (name.to_string(), n))
                .collect(),
            messages: self
                .messages
                .iter()
                .map(|m| MessageHealth {
                    name: m.name.clone(),
                    id: m.id,
                    cycle_ms: m.cycle_ms,
                    measured_ms: m.measured_ms,
                    frames: m.count,
                    timeouts: m.timeouts,
                    timed_out: m.timed_out,
                })
                .collect(),
        }
    }
}

/// One bus's health, as `ctl status` and the run summary give it.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct HealthSnapshot {
    /// The bus.
    pub bus: String,
    /// Bus load over the last second, % of the configured `bitrate` (none without one).
    pub load_pct: Option<f64>,
    /// Nominal bits per second on the wire over the last second (without stuff bits).
    pub bits_per_s: f64,
    /// The controller's error state from its error frames: `active`, `warning`,
    /// `passive` or `bus_off`.
    pub error_state: String,
    /// Error frames by SocketCAN error class (an error frame may have several).
    pub errors: BTreeMap<String, u64>,
    /// The messages the DBC gives a cycle time.
    pub messages: Vec<MessageHealth>,
}

/// One message with a `GenMsgCycleTime`.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct MessageHealth {
    /// Its name in the DBC.
    pub name: String,
    /// Its id.
    pub id: u32,
    /// The DBC's cycle time, ms.
    pub cycle_ms: f64,
    /// The mean interval measured over the last second it was received in, ms.
    pub measured_ms: Option<f64>,
    /// Frames received.
    pub frames: u64,
    /// Times it went missing for three cycles.
    pub timeouts: u64,
    /// Missing now.
    pub timed_out: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    const DBC: &str = r#"VERSION ""
BU_: Rig
BO_ 256 Fast: 8 Rig
 SG_ a : 0|16@1+ (1,0) [0|65535] "" Rig
BO_ 512 Slow: 8 Rig
 SG_ b : 0|16@1+ (1,0) [0|65535] "" Rig
BO_ 768 OnEvent: 8 Rig
 SG_ c : 0|16@1+ (1,0) [0|65535] "" Rig
BA_DEF_ BO_ "GenMsgCycleTime" INT 0 65535;
BA_DEF_DEF_ "GenMsgCycleTime" 0;
BA_ "GenMsgCycleTime" BO_ 256 10;
BA_ "GenMsgCycleTime" BO_ 512 100;
"#;

    fn frame(id: u32, t_ms: u64) -> Frame {
        Frame { time_ns: t_ms * 1_000_000, id, len: 8, dlc: 8, ..Frame::default() }
    }

    fn error(class: u32, d1: u8, t_ms: u64) -> Frame {
        let mut f = frame(class, t_ms);
        f.flags = recording::frame::flags::ERROR;
        f.data[1] = d1;
        f
    }

    /// Fast (10 ms) sent for 1 s, then a 200 ms gap, then again; Slow (100 ms)
    /// throughout. Fast times out once (after 30 ms missing, seen at the next tick)
    /// and comes back with the gap; Slow never; OnEvent (no cycle time) is not
    /// watched. The measured cycle is the DBC's.
    #[test]
    fn a_message_missing_three_cycles_times_out_and_returns() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.dbc");
        std::fs::write(&path, DBC).unwrap();
        let db = recording::dbc::Database::load(&path).unwrap();
        let mut h = BusHealth::new(Some(500_000), Some(&db));
        assert_eq!(h.messages.len(), 2);
        let mut out = Vec::new();
        let mut t = 0;
        let mut tick_at = 100;
        while t <= 2000 {
            let mut frames = Vec::new();
            if !(1000..1200).contains(&t) {
                frames.push(frame(256, t));
            }
            if t % 100 == 0 {
                frames.push(frame(512, t));
            }
            h.feed(&frames, &mut out);
            if t == tick_at {
                h.tick(t * 1_000_000, 0.1, &mut out);
                tick_at += 100;
            }
            t += 10;
        }
        let timeouts: Vec<&Change> = out.iter().filter(|c| matches!(c, Change::Timeout { .. })).collect();
        assert_eq!(timeouts.len(), 1, "{out:?}");
        assert!(matches!(timeouts[0], Change::Timeout { message, cycle_ms, missing_ms }
            if message == "Fast" && *cycle_ms == 10.0 && *missing_ms > 30.0 && *missing_ms <= 110.0));
        let back: Vec<&Change> = out.iter().filter(|c| matches!(c, Change::Back { .. })).collect();
        assert!(
            matches!(back[..], [Change::Back { message, gap_ms }] if message == "Fast" && *gap_ms == 210.0),
            "{back:?}"
        );
        let s = h.snapshot("rig");
        assert_eq!(s.messages[0].timeouts, 1);
        assert_eq!(s.messages[0].measured_ms, Some(10.0));
        assert_eq!(s.messages[1].measured_ms, Some(100.0));
        assert_eq!(s.messages[1].timeouts, 0);
        // The last 100 ms: 10 Fast and 1 Slow frame of 8 bytes, 111 bits each, at
        // 500 kbit/s over 0.1 s: 11 × 111 / 0.1 / 5e5 = 2.442 %.
        assert!((s.load_pct.unwrap() - 2.442).abs() < 1e-9, "{:?}", s.load_pct);
    }

    /// Warning, then passive, then bus-off, then restarted: four state changes, each
    /// error frame counted by its classes.
    #[test]
    fn controller_errors_walk_the_error_states() {
        let mut h = BusHealth::new(None, None);
        let mut out = Vec::new();
        h.feed(
            &[
                error(CRTL, TX_WARNING, 1),
                error(CRTL | 0x080, TX_WARNING, 2),
                error(CRTL, TX_PASSIVE, 3),
                error(BUSOFF, 0, 4),
                error(RESTARTED, 0, 5),
                error(0x008, 0, 6),
            ],
            &mut out,
        );
        let states: Vec<(&str, &str)> = out
            .iter()
            .map(|c| match c {
                Change::ErrorState { from, to } => (*from, *to),
                other => panic!("{other:?}"),
            })
            .collect();
        assert_eq!(
            states,
            [("active", "warning"), ("warning", "passive"), ("passive", "bus_off"), ("bus_off", "active")]
        );
        let s = h.snapshot("b");
        assert_eq!(s.errors["controller"], 3);
        assert_eq!(
            (s.errors["bus_error"], s.errors["bus_off"], s.errors["restarted"], s.errors["protocol"]),
            (1, 1, 1, 1)
        );
        assert_eq!(s.load_pct, None);
    }
}
