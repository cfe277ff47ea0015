//! What the recorder watches while it writes: the live value of every decoded signal
//! (last, minimum and maximum since the start or `ctl reset-stats`, for `ctl status`)
//! and the `[[limit]]`s of the config.
//!
//! It runs on the writer's thread, after each batch is written (the data is safe
//! before anything here looks at it), and decodes each frame once more with the bus's
//! DBC: it must see every frame whether or not a file is open, and stays apart from
//! the file's layout. Limit crossings come back as [`Crossing`]s for the writer to
//! record as events; Bellows is not a safety interlock (docs/RECORDING.md).

use std::sync::Arc;
use std::sync::atomic::Ordering::Relaxed;

use serde::{Deserialize, Serialize};

use crate::source::BusId;
use crate::status::{Status, lock};
use recording::dbc::Database;
use recording::frame::Frame;

/// What a limit does when it is crossed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LimitAction {
    /// Write an event (file, live view, log) and keep recording.
    #[default]
    Event,
    /// Write the event, then finish the file and stop the recorder.
    Stop,
}

/// One `[[limit]]` of the config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitConfig {
    /// The DBC signal.
    pub signal: String,
    /// The DBC message, when the signal's name is in several.
    pub message: Option<String>,
    /// The bus, when several buses carry the signal.
    pub bus: Option<String>,
    /// Below this is a crossing (the signal's unit).
    pub min: Option<f64>,
    /// Above this is a crossing.
    pub max: Option<f64>,
    /// How long the value must stay beyond the limit before it counts, s (0: the first sample).
    #[serde(default)]
    pub hold_s: f64,
    /// `event` (default) or `stop`.
    #[serde(default)]
    pub action: LimitAction,
}

impl LimitConfig {
    /// Check the numbers; the names are checked against the DBCs by [`resolve`].
    pub fn check(&self) -> Result<(), String> {
        let s = &self.signal;
        match (self.min, self.max) {
            (None, None) => return Err(format!("limit on `{s}` has neither min nor max: give one or both")),
            (Some(lo), Some(hi)) if lo >= hi => {
                return Err(format!("limit on `{s}`: min {lo} is not below max {hi}; swap them"));
            }
            _ => {}
        }
        if [self.min, self.max].iter().flatten().any(|v| !v.is_finite()) {
            return Err(format!("limit on `{s}`: min and max must be finite numbers"));
        }
        if !(self.hold_s.is_finite() && self.hold_s >= 0.0) {
            return Err(format!("limit on `{s}`: hold_s must be 0 or more seconds"));
        }
        Ok(())
    }
}

/// Which way a trigger's signal must cross its level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Edge {
    /// From below the level to at or above it.
    #[default]
    Rising,
    /// From above the level to at or below it.
    Falling,
    /// Either way.
    Either,
}

/// The `[trigger]` of the config: record only windows around the moments a signal
/// crosses a level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TriggerConfig {
    /// The DBC signal.
    pub signal: String,
    /// The DBC message, when the signal's name is in several.
    pub message: Option<String>,
    /// The bus, when several buses carry the signal.
    pub bus: Option<String>,
    /// The level, in the signal's unit.
    pub level: f64,
    /// `rising` (default), `falling` or `either`.
    #[serde(default)]
    pub edge: Edge,
    /// Seconds kept before the crossing.
    pub pre_s: f64,
    /// Seconds recorded after it (after the last crossing, when windows merge).
    pub post_s: f64,
    /// Crossings this soon after the previous one are ignored, s.
    #[serde(default)]
    pub holdoff_s: f64,
}

impl TriggerConfig {
    /// Check the numbers; the signal is checked against the DBCs by [`resolve`].
    pub fn check(&self) -> Result<(), String> {
        let s = &self.signal;
        if !self.level.is_finite() {
            return Err(format!("trigger on `{s}`: level must be a finite number"));
        }
        for (k, v) in [("pre_s", self.pre_s), ("post_s", self.post_s), ("holdoff_s", self.holdoff_s)] {
            if !(v.is_finite() && v >= 0.0) || v > 3600.0 {
                return Err(format!("trigger on `{s}`: {k} = {v}: give 0 to 3600 seconds"));
            }
        }
        if self.pre_s + self.post_s <= 0.0 {
            return Err(format!("trigger on `{s}`: pre_s + post_s is 0, so no window would be recorded"));
        }
        Ok(())
    }

    /// As a limit, for the name checks.
    fn as_limit(&self) -> LimitConfig {
        LimitConfig {
            signal: self.signal.clone(),
            message: self.message.clone(),
            bus: self.bus.clone(),
            min: None,
            max: Some(0.0),
            hold_s: 0.0,
            action: LimitAction::Event,
        }
    }
}

/// Where a limit's signal is: (message index, signal index) in the bus's DBC.
fn find(db: &Database, l: &LimitConfig) -> Vec<(usize, usize)> {
    db.messages
        .iter()
        .enumerate()
        .filter(|(_, m)| l.message.as_deref().is_none_or(|n| m.name == n || m.alias.as_deref() == Some(n)))
        .flat_map(|(mi, m)| {
            m.signals
                .iter()
                .enumerate()
                .filter(|(_, s)| s.name == l.signal || s.alias.as_deref() == Some(l.signal.as_str()))
                .map(move |(si, _)| (mi, si))
        })
        .collect()
}

/// Check that every limit names exactly one signal among `buses` (bus name, its DBC);
/// the error says which limit and what to add.
pub fn resolve(
    limits: &[LimitConfig],
    trigger: Option<&TriggerConfig>,
    buses: &[(Option<String>, Option<Arc<Database>>)],
) -> Result<(), String> {
    if let Some(t) = trigger {
        t.check()?;
        resolve(&[t.as_limit()], None, buses).map_err(|e| e.replacen("limit on", "trigger on", 1))?;
    }
    for l in limits {
        l.check()?;
        let mut places = Vec::new();
        for (name, db) in buses {
            let Some(db) = db else { continue };
            if l.bus.is_some() && name.is_some() && l.bus != *name {
                continue;
            }
            for (mi, _) in find(db, l) {
                places.push(format!("{}/{}", name.as_deref().unwrap_or("?"), db.messages[mi].name));
            }
        }
        places.sort();
        places.dedup();
        match places.len() {
            0 => {
                let dbcs = buses.iter().any(|(_, d)| d.is_some());
                return Err(if dbcs {
                    format!(
                        "limit on `{}`: no bus's DBC has that signal{}; check the name (as in the DBC) or the bus",
                        l.signal,
                        l.message.as_deref().map(|m| format!(" in message {m}")).unwrap_or_default()
                    )
                } else {
                    format!("limit on `{}`: no bus has a DBC, so no signal is decoded; add dbc = to the bus", l.signal)
                });
            }
            1 => {}
            _ => {
                return Err(format!(
                    "limit on `{}`: the name is in {}; add bus = \"...\" and/or message = \"...\" to the limit",
                    l.signal,
                    places.join(", ")
                ));
            }
        }
    }
    Ok(())
}

/// A signal's values since the start or the last reset.
#[derive(Debug, Clone, Copy)]
struct Stat {
    last: f64,
    last_ns: u64,
    min: f64,
    max: f64,
    count: u64,
}

const EMPTY: Stat = Stat { last: f64::NAN, last_ns: 0, min: f64::INFINITY, max: f64::NEG_INFINITY, count: 0 };

/// One decoded signal as `ctl status` shows it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SignalValue {
    /// The bus.
    pub bus: String,
    /// The DBC message.
    pub message: String,
    /// The signal.
    pub signal: String,
    /// Its unit, as in the DBC.
    pub unit: String,
    /// The latest value (`null` before the first).
    pub last: Option<f64>,
    /// When it was received, ns since the epoch.
    pub last_ns: u64,
    /// The smallest value since the start or the last `ctl reset-stats` (`null`
    /// before the first).
    pub min: Option<f64>,
    /// The largest.
    pub max: Option<f64>,
    /// Values counted.
    pub count: u64,
}

/// A limit's state: beyond it since when, and whether that was already reported.
#[derive(Debug, Clone, Default)]
struct LimitState {
    beyond_since: Option<u64>,
    reported: bool,
}

/// A limit crossed.
#[derive(Debug, Clone, PartialEq)]
pub struct Crossing {
    /// The bus.
    pub bus: BusId,
    /// When: the sample at which the crossing counts (the first beyond the limit, or
    /// the first after `hold_s` beyond it), ns since the epoch.
    pub time_ns: u64,
    /// For the event: signal, value, limit.
    pub text: String,
    /// What to do.
    pub action: LimitAction,
}

struct BusMonitor {
    name: String,
    db: Arc<Database>,
    /// Per message, per signal.
    stats: Vec<Vec<Stat>>,
    /// Per message: (signal index, limit index).
    limits: Vec<Vec<(usize, usize)>>,
    /// The trigger's signal on this bus: (message index, signal index).
    trigger: Option<(usize, usize)>,
    values: Vec<Option<f64>>,
}

/// The monitor of every bus, owned by the writer.
pub struct Monitor {
    limits: Vec<LimitConfig>,
    state: Vec<LimitState>,
    buses: Vec<Option<BusMonitor>>,
    /// The `Status::reset_generation` last seen.
    generation: u64,
    trigger: Option<TriggerWatch>,
    /// Whether anything reads the live values (`Status::signals`, which the control
    /// socket's `status` shows).
    values_read: bool,
}

struct TriggerWatch {
    config: TriggerConfig,
    /// The previous value of the signal.
    previous: Option<f64>,
    /// The last crossing that counted, ns.
    last: Option<u64>,
}

impl Monitor {
    /// A monitor with the config's (resolved) limits and trigger.
    pub fn new(limits: Vec<LimitConfig>, trigger: Option<TriggerConfig>) -> Monitor {
        let state = vec![LimitState::default(); limits.len()];
        let trigger = trigger.map(|config| TriggerWatch { config, previous: None, last: None });
        Monitor { limits, state, buses: Vec::new(), generation: 0, trigger, values_read: true }
    }

    /// Nothing reads the live values (a run without a control socket, such as an
    /// import): with no limits and no trigger either, frames are not decoded here at
    /// all (the writer decodes them for the file regardless).
    pub fn without_live_values(mut self) -> Monitor {
        self.values_read = false;
        self
    }

    /// Whether feeding frames does anything.
    fn watching(&self) -> bool {
        self.values_read || !self.limits.is_empty() || self.trigger.is_some()
    }

    fn bus(&mut self, bus: BusId, status: &Status) -> Option<&mut BusMonitor> {
        let i = bus as usize;
        if self.buses.len() <= i {
            self.buses.resize_with(i + 1, || None);
        }
        if self.buses[i].is_none() {
            let s = status.bus(bus)?;
            let db = s.dbc.clone()?;
            let mut limits = vec![Vec::new(); db.messages.len()];
            for (li, l) in self.limits.iter().enumerate() {
                if l.bus.as_deref().is_some_and(|b| b != s.name) {
                    continue;
                }
                for (mi, si) in find(&db, l) {
                    limits[mi].push((si, li));
                }
            }
            let stats = db.messages.iter().map(|m| vec![EMPTY; m.signals.len()]).collect();
            let trigger = self
                .trigger
                .as_ref()
                .map(|t| t.config.as_limit())
                .filter(|l| l.bus.as_deref().is_none_or(|b| b == s.name))
                .and_then(|l| find(&db, &l).first().copied());
            self.buses[i] = Some(BusMonitor { name: s.name.clone(), db, stats, limits, trigger, values: Vec::new() });
        }
        self.buses[i].as_mut()
    }

    /// Watch frames of `bus` just written; limit crossings are pushed to `out`.
    pub fn feed(&mut self, bus: BusId, frames: &[Frame], status: &Status, out: &mut Vec<Crossing>) {
        self.feed_with_trigger(bus, frames, status, out, &mut Vec::new());
    }

    /// [`Monitor::feed`], and the indexes in `frames` of the trigger's crossings into
    /// `triggers` (after the hold-off).
    pub fn feed_with_trigger(
        &mut self,
        bus: BusId,
        frames: &[Frame],
        status: &Status,
        out: &mut Vec<Crossing>,
        triggers: &mut Vec<usize>,
    ) {
        if !self.watching() {
            return;
        }
        let generation = status.reset_generation.load(Relaxed);
        if generation != self.generation {
            self.generation = generation;
            for b in self.buses.iter_mut().flatten() {
                b.stats.iter_mut().flatten().for_each(|s| *s = EMPTY);
            }
        }
        if self.bus(bus, status).is_none() {
            return; // no DBC: nothing decoded to watch
        }
        let Monitor { limits, state, buses, trigger, .. } = self;
        let Some(b) = buses.get_mut(bus as usize).and_then(Option::as_mut) else { return };
        for (fi, f) in frames.iter().enumerate() {
            let Some(mi) = b.db.message_index(f) else { continue };
            let m = &b.db.messages[mi];
            m.decode(f.payload(), &mut b.values);
            if let (Some(t), Some((tm, ts))) = (trigger.as_mut(), b.trigger)
                && tm == mi
                && let Some(v) = b.values.get(ts).copied().flatten()
            {
                let c = &t.config;
                let crossed = t.previous.is_some_and(|p| match c.edge {
                    Edge::Rising => p < c.level && v >= c.level,
                    Edge::Falling => p > c.level && v <= c.level,
                    Edge::Either => (p < c.level && v >= c.level) || (p > c.level && v <= c.level),
                });
                t.previous = Some(v);
                let held_off = t.last.is_some_and(|l| f.time_ns < l.saturating_add((c.holdoff_s * 1e9) as u64));
                if crossed && !held_off {
                    t.last = Some(f.time_ns);
                    triggers.push(fi);
                }
            }
            for (st, v) in b.stats[mi].iter_mut().zip(&b.values) {
                let Some(v) = *v else { continue };
                if v.is_nan() {
                    continue;
                }
                st.last = v;
                st.last_ns = f.time_ns;
                st.min = st.min.min(v);
                st.max = st.max.max(v);
                st.count += 1;
            }
            for &(si, li) in &b.limits[mi] {
                let Some(v) = b.values.get(si).copied().flatten() else { continue };
                let l = &limits[li];
                let s = &mut state[li];
                let (below, above) = (l.min.is_some_and(|lo| v < lo), l.max.is_some_and(|hi| v > hi));
                if !(below || above) {
                    *s = LimitState::default();
                    continue;
                }
                let since = *s.beyond_since.get_or_insert(f.time_ns);
                if s.reported || f.time_ns.saturating_sub(since) < (l.hold_s * 1e9) as u64 {
                    continue;
                }
                s.reported = true;
                let unit = &m.signals[si].unit;
                let (which, limit) = if above { ("above max", l.max) } else { ("below min", l.min) };
                let held = if l.hold_s > 0.0 { format!(" for {} s", l.hold_s) } else { String::new() };
                let stop =
                    if l.action == LimitAction::Stop { "; stopping the recording (action = \"stop\")" } else { "" };
                out.push(Crossing {
                    bus,
                    time_ns: f.time_ns,
                    text: format!(
                        "{}.{} = {v} {unit} {which} {} {unit}{held}{stop}",
                        m.name,
                        l.signal,
                        limit.unwrap_or(f64::NAN)
                    ),
                    action: l.action,
                });
            }
        }
    }

    /// Copy the live values into `status` for `ctl status`.
    pub fn publish(&self, status: &Status) {
        let mut out = Vec::new();
        for b in self.buses.iter().flatten() {
            for (m, stats) in b.db.messages.iter().zip(&b.stats) {
                for (s, st) in m.signals.iter().zip(stats) {
                    if st.count == 0 {
                        continue;
                    }
                    out.push(SignalValue {
                        bus: b.name.clone(),
                        message: m.name.clone(),
                        signal: s.name.clone(),
                        unit: s.unit.clone(),
                        last: (st.count > 0).then_some(st.last),
                        last_ns: st.last_ns,
                        min: (st.count > 0).then_some(st.min),
                        max: (st.count > 0).then_some(st.max),
                        count: st.count,
                    });
                }
            }
        }
        *lock(&status.signals) = out;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DBC: &str = r#"VERSION ""
BS_:
BU_: A
BO_ 256 Motion: 8 A
 SG_ load_n : 0|24@1- (0.01,0) [-50000|50000] "N" A
 SG_ sample_counter : 48|16@1+ (1,0) [0|65535] "" A
BO_ 257 Pneumatic: 8 A
 SG_ spring_pressure_pa : 0|24@1+ (1,0) [0|1600000] "Pa" A
 SG_ sample_counter : 48|16@1+ (1,0) [0|65535] "" A
"#;

    fn db() -> Arc<Database> {
        Arc::new(Database::parse(std::path::Path::new("t.dbc"), DBC).unwrap())
    }

    fn load_frames(db: &Database, loads: &[f64], dt_ns: u64) -> Vec<Frame> {
        let m = db.message("Motion").unwrap();
        loads
            .iter()
            .enumerate()
            .map(|(i, &v)| {
                Frame::data_frame(1_000 + i as u64 * dt_ns, 256, false, &m.encode(&[("load_n", v)]).unwrap()).unwrap()
            })
            .collect()
    }

    fn limit(min: Option<f64>, max: Option<f64>, hold_s: f64) -> LimitConfig {
        LimitConfig { signal: "load_n".into(), message: None, bus: None, min, max, hold_s, action: LimitAction::Event }
    }

    #[test]
    fn a_limit_counts_from_the_first_sample_beyond_and_rearms_when_back() {
        let status = Status::default();
        let bus = status.open_bus("rig", "test", None, Some(db()));
        let mut m = Monitor::new(vec![limit(None, Some(100.0), 0.0), limit(Some(-50.0), None, 0.025)], None);
        let loads = [0.0, 50.0, 100.0, 100.5, 120.0, 90.0, 101.0, -60.0, -60.0, -60.0, -60.0, 0.0];
        let mut out = Vec::new();
        // 10 ms apart; fed in two batches, across which the hold goes on.
        let frames = load_frames(&db(), &loads, 10_000_000);
        m.feed(bus, &frames[..9], &status, &mut out);
        m.feed(bus, &frames[9..], &status, &mut out);
        let times: Vec<u64> = out.iter().map(|c| c.time_ns).collect();
        // max: 100.5 (sample 3, 100 is not above), again at 101 (sample 6, after 90);
        // min with 25 ms hold: below from sample 7, counts at sample 10 (30 ms on).
        assert_eq!(times, [frames[3].time_ns, frames[6].time_ns, frames[10].time_ns]);
        assert!(out[0].text.contains("Motion.load_n = 100.5 N above max 100 N"), "{}", out[0].text);
        assert!(out[2].text.contains("below min -50 N for 0.025 s"), "{}", out[2].text);
    }

    #[test]
    fn live_values_track_last_min_max_until_a_reset() {
        let status = Status::default();
        let bus = status.open_bus("rig", "test", None, Some(db()));
        let mut m = Monitor::new(Vec::new(), None);
        let mut out = Vec::new();
        let frames = load_frames(&db(), &[3.0, -7.5, 12.25, 1.0], 1_000_000);
        m.feed(bus, &frames, &status, &mut out);
        m.publish(&status);
        let v = lock(&status.signals).clone();
        let load = v.iter().find(|s| s.signal == "load_n").unwrap();
        assert_eq!((load.last, load.min, load.max, load.count), (Some(1.0), Some(-7.5), Some(12.25), 4));
        assert_eq!((load.bus.as_str(), load.message.as_str(), load.unit.as_str()), ("rig", "Motion", "N"));
        assert_eq!(load.last_ns, frames[3].time_ns);
        // Pneumatic never came: it is not listed.
        assert!(v.iter().all(|s| s.message == "Motion"));
        status.reset_generation.fetch_add(1, Relaxed);
        m.feed(bus, &frames[3..], &status, &mut out);
        m.publish(&status);
        let load = lock(&status.signals).iter().find(|s| s.signal == "load_n").cloned().unwrap();
        assert_eq!((load.min, load.max, load.count), (Some(1.0), Some(1.0), 1));
    }

    #[test]
    fn without_live_values_only_limits_decode() {
        let status = Status::default();
        let bus = status.open_bus("rig", "test", None, Some(db()));
        let frames = load_frames(&db(), &[3.0, 120.0], 1_000_000);
        let mut out = Vec::new();
        // Nothing to watch and nobody reading: no values are kept.
        let mut m = Monitor::new(Vec::new(), None).without_live_values();
        m.feed(bus, &frames, &status, &mut out);
        m.publish(&status);
        assert!(lock(&status.signals).is_empty());
        // A limit is still watched without the live values.
        let mut m = Monitor::new(vec![limit(None, Some(100.0), 0.0)], None).without_live_values();
        m.feed(bus, &frames, &status, &mut out);
        assert_eq!(out.len(), 1, "{out:?}");
        assert!(out[0].text.contains("above max 100 N"), "{}", out[0].text);
    }

    #[test]
    fn a_trigger_fires_on_its_edge_and_holds_off() {
        let status = Status::default();
        let bus = status.open_bus("rig", "test", None, Some(db()));
        let loads = [0.0, 5.0, 10.0, 12.0, 8.0, 10.0, 4.0, 11.0, 9.0];
        let frames = load_frames(&db(), &loads, 10_000_000);
        let fired = |edge: Edge, holdoff_s: f64| {
            let t = TriggerConfig {
                signal: "load_n".into(),
                message: None,
                bus: None,
                level: 10.0,
                edge,
                pre_s: 1.0,
                post_s: 1.0,
                holdoff_s,
            };
            let mut m = Monitor::new(Vec::new(), Some(t));
            let (mut out, mut triggers) = (Vec::new(), Vec::new());
            m.feed_with_trigger(bus, &frames[..4], &status, &mut out, &mut triggers);
            let mut rest = Vec::new();
            m.feed_with_trigger(bus, &frames[4..], &status, &mut out, &mut rest);
            triggers.extend(rest.into_iter().map(|i| i + 4));
            triggers
        };
        // Rising: 5 → 10 (reaching the level counts), 8 → 10, 4 → 11.
        assert_eq!(fired(Edge::Rising, 0.0), [2, 5, 7]);
        // Falling: 12 → 8, 10 → 4 (10 is not above the level), 11 → 9.
        assert_eq!(fired(Edge::Falling, 0.0), [4, 8]);
        assert_eq!(fired(Edge::Either, 0.0), [2, 4, 5, 7, 8]);
        // A 35 ms hold-off after the crossing at sample 2 (20 ms) ignores sample 5 (50 ms).
        assert_eq!(fired(Edge::Rising, 0.035), [2, 7]);
    }

    #[test]
    fn limits_must_name_one_signal_and_make_sense() {
        let buses = [(Some("rig".to_string()), Some(db())), (Some("b2".to_string()), Some(db()))];
        let ok = |l: LimitConfig| resolve(&[l], None, &buses);
        // On two buses: ambiguous until the bus is given.
        assert!(ok(limit(None, Some(1.0), 0.0)).unwrap_err().contains("b2/Motion, rig/Motion"));
        assert!(ok(LimitConfig { bus: Some("rig".into()), ..limit(None, Some(1.0), 0.0) }).is_ok());
        let counter =
            LimitConfig { signal: "sample_counter".into(), bus: Some("rig".into()), ..limit(None, Some(1.0), 0.0) };
        assert!(ok(counter.clone()).unwrap_err().contains("message ="));
        assert!(ok(LimitConfig { message: Some("Pneumatic".into()), ..counter }).is_ok());
        let typo = LimitConfig { signal: "lod_n".into(), ..limit(None, Some(1.0), 0.0) };
        assert!(ok(typo).unwrap_err().contains("no bus's DBC has that signal"));
        assert!(ok(limit(Some(2.0), Some(1.0), 0.0)).unwrap_err().contains("not below max"));
        assert!(ok(limit(None, None, 0.0)).unwrap_err().contains("neither min nor max"));
        assert!(ok(limit(None, Some(1.0), -1.0)).unwrap_err().contains("hold_s"));
        assert!(
            resolve(&[limit(None, Some(1.0), 0.0)], None, &[(Some("x".into()), None)])
                .unwrap_err()
                .contains("no bus has a DBC")
        );
    }
}
