//! Human-readable text for the CLI's outputs (the `--json` forms are the structs).

use std::fmt::Write;

use daq::recorder::RunSummary;
use recording::FileInfo;
use recording::rewrite::RecoverReport;

fn time(ns: Option<u64>) -> String {
    match ns {
        Some(ns) => format!("{}.{:09}", ns / 1_000_000_000, ns % 1_000_000_000),
        None => "-".into(),
    }
}

pub fn info_text(i: &FileInfo) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "file:       {}", i.path.display());
    let _ = writeln!(s, "size:       {} bytes", i.bytes);
    match &i.stopped {
        None => {
            let _ = writeln!(s, "complete:   yes");
        }
        Some(st) => {
            let _ = writeln!(
                s,
                "complete:   NO: readable up to byte {} ({}); run `bellows recover {} OUT.mcap`",
                st.offset,
                st.reason,
                i.path.display()
            );
        }
    }
    for d in &i.damaged {
        let _ = writeln!(s, "DAMAGED:    the chunk at byte {}: {}", d.offset, d.reason);
    }
    let _ = writeln!(
        s,
        "read from:  {} ({} chunks{})",
        match i.index {
            recording::IndexSource::Summary => "the summary section",
            recording::IndexSource::Scan => "a walk over every record",
        },
        i.chunks,
        if i.verified { "; every record read and every CRC checked" } else { "" }
    );
    let _ = writeln!(s, "messages:   {}", i.messages);
    let _ = writeln!(s, "time:       {} .. {} ({:.3} s)", time(i.start_ns), time(i.end_ns), i.duration_s);
    if let (Some(a), Some(b)) = (i.start_ns, i.end_ns) {
        let _ = writeln!(s, "            {} .. {} UTC", recording::time::utc_text(a), recording::time::utc_text(b));
    }
    if let Some(m) = &i.time_map {
        let _ = writeln!(
            s,
            "clock map:  reads give these stamps on {}'s clock (offset {:.6} s at its start, drift {:.3} ppm; \
             `bellows align --write` stored it)",
            m.reference, m.offset_s, m.drift_ppm
        );
    }
    let _ = writeln!(s, "channels:");
    for c in &i.channels {
        let frames = c.frames.map_or(String::new(), |n| format!(", {n} frames"));
        let _ = writeln!(
            s,
            "  {:>3} {:<32} {:>10} msgs  {} ({}){frames}",
            c.id, c.topic, c.messages, c.schema, c.message_encoding
        );
    }
    for (name, m) in &i.metadata {
        let _ = writeln!(s, "metadata {name}:");
        for (k, v) in m {
            let _ = writeln!(s, "  {k} = {v}");
        }
    }
    if !i.attachments.is_empty() {
        let _ = writeln!(s, "attachments:");
        for a in &i.attachments {
            let _ = writeln!(s, "  {} ({}, {} bytes)", a.name, a.media_type, a.bytes);
        }
    }
    s
}

pub fn recover_text(r: &RecoverReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "recovered {} messages from {} into {}", r.messages, r.input.display(), r.output.display());
    for (t, n) in &r.per_topic {
        let _ = writeln!(s, "  {t:<32} {n:>10}");
    }
    let _ = writeln!(s, "time range: {} .. {}", time(r.start_ns), time(r.end_ns));
    for d in &r.damaged {
        let _ = writeln!(s, "lost: the chunk at byte {} ({})", d.offset, d.reason);
    }
    if let Some(n) = r.expected_messages {
        let _ = writeln!(s, "the input's summary counts {n} messages; {} are not in the output", r.lost_messages());
    }
    match &r.stopped {
        None if r.damaged.is_empty() => {
            let _ = writeln!(s, "the input was complete; nothing was lost");
        }
        None => {}
        Some(st) => {
            let _ = writeln!(s, "lost: the last {} bytes (from byte {}: {})", r.bytes_lost, st.offset, st.reason);
        }
    }
    s
}

pub fn summary_text(r: &RunSummary) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "recorded for {:.1} s into {} file(s):", r.duration_s, r.files.len());
    for f in &r.files {
        let _ = writeln!(s, "  {}", f.display());
    }
    for b in &r.buses {
        let _ = writeln!(
            s,
            "  bus {:<12} {:>10} frames, {:>8} written, {} error frames, {} dropped, {} lost in kernel  [{}]",
            b.name, b.frames, b.written, b.error_frames, b.dropped, b.lost_upstream, b.source
        );
        if b.unflushed_at_error > 0 {
            let _ = writeln!(
                s,
                "      {} of the written frames came after the last flush of a file that then failed: `bellows \
                 recover` finds those that reached the disk",
                b.unflushed_at_error
            );
        }
    }
    for e in &r.source_errors {
        let _ = writeln!(s, "source error: {e}");
    }
    for e in &r.resumed_errors {
        let _ = writeln!(s, "writer error, resumed on a new file: {e}");
    }
    if let Some(e) = &r.writer_error {
        let _ = writeln!(s, "writer error: {e}");
    }
    s
}

pub fn status_text(v: &daq::control::StatusReply) -> String {
    let mut s = String::new();
    let w = &v.writer;
    let _ = writeln!(
        s,
        "uptime {:.1} s; file {} ({} bytes); {} file(s) so far",
        v.uptime_s,
        w.current_file.as_ref().map_or("-".into(), |p| p.display().to_string()),
        w.current_file_bytes,
        w.files.len()
    );
    if let Some(e) = &w.error {
        let _ = writeln!(s, "WRITER ERROR: {e}");
    }
    for e in &w.resumed_errors {
        let _ = writeln!(s, "writer error, resumed on a new file: {e}");
    }
    let _ = writeln!(
        s,
        "{:<12} {:>12} {:>10} {:>8} {:>8} {:>8}  {:<20} state",
        "bus", "frames", "frames/s", "errors", "dropped", "kernel", "last frame"
    );
    for b in &v.buses {
        let last = b.last_frame_ns;
        let _ = writeln!(
            s,
            "{:<12} {:>12} {:>10.1} {:>8} {:>8} {:>8}  {:<20} {}",
            b.name,
            b.frames,
            b.frames_per_s,
            b.error_frames,
            b.dropped,
            b.lost_upstream,
            time((last > 0).then_some(last)),
            b.state
        );
    }
    let st = &w.stalls;
    if st.count > 0 {
        let _ = writeln!(
            s,
            "writer stalls: p99 {:.1} ms, longest {:.1} ms ({}); queue {} of {} batches at most, holds {}",
            st.p99_ms,
            st.max_ms,
            st.longest_in.as_deref().unwrap_or("-"),
            st.queue.peak_batches,
            st.queue.capacity_batches,
            st.queue.holds_s.map_or("-".into(), |h| format!("{h:.0} s"))
        );
    }
    for h in &v.health {
        let load = h.load_pct.map_or(format!("{:.0} bit/s", h.bits_per_s), |l| format!("{l:.1} % load"));
        let errors: Vec<String> = h.errors.iter().map(|(k, n)| format!("{k} {n}")).collect();
        let late: Vec<&str> = h.messages.iter().filter(|m| m.timed_out).map(|m| m.name.as_str()).collect();
        let _ = writeln!(
            s,
            "{}: {load}, error {}{}{}",
            h.bus,
            h.error_state,
            if errors.is_empty() { String::new() } else { format!(", error frames: {}", errors.join(", ")) },
            if late.is_empty() { String::new() } else { format!(", missing: {}", late.join(", ")) }
        );
    }
    if !v.signals.is_empty() {
        let _ = writeln!(s, "{:<44} {:>14} {:>14} {:>14}  unit", "signal", "last", "min", "max");
        for g in &v.signals {
            let name = format!("{}/{}.{}", g.bus, g.message, g.signal);
            let num = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{x:.6}"));
            let _ = writeln!(s, "{name:<44} {:>14} {:>14} {:>14}  {}", num(g.last), num(g.min), num(g.max), g.unit);
        }
    }
    if let Some(live) = &v.live {
        let _ = writeln!(
            s,
            "live view ws://{}: {} channels, {} viewer(s), {} messages dropped for viewers in all",
            live.listen,
            live.channels,
            live.clients.len(),
            live.dropped_total
        );
        for c in &live.clients {
            let _ = writeln!(
                s,
                "  {} ({}): {} subscriptions, {} sent, {} dropped, connected {:.0} s",
                c.peer, c.subprotocol, c.subscriptions, c.sent, c.dropped, c.connected_s
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    /// `ctl status` as text: every bus row lines up under the header's columns.
    #[test]
    fn status_columns_line_up() {
        use daq::status::{BusSnapshot, WriterStatus};
        let bus =
            |name: &str, frames, frames_per_s, error_frames, dropped, lost_upstream, last_frame_ns, state: &str| {
                BusSnapshot {
                    name: name.into(),
                    source: "socketcand".into(),
                    state: state.into(),
                    frames,
                    frames_per_s,
                    error_frames,
                    dropped,
                    lost_upstream,
                    written: frames,
                    unflushed_at_error: 0,
                    last_frame_ns,
                    unknown_ids: 0,
                }
            };
        let v = daq::control::StatusReply {
            ok: true,
            started_ns: 0,
            uptime_s: 3.0,
            writer: WriterStatus {
                current_file: Some("live/a.mcap".into()),
                current_file_bytes: 653,
                files: vec!["live/a.mcap".into()],
                ..WriterStatus::default()
            },
            buses: vec![
                bus("can0", 5952, 2041.7, 0, 12, 3, 1_797_292_045_207_478_000, "recording"),
                bus("vehicle", 123_456_789, 8000.0, 7, 0, 0, 0, "reconnecting"),
            ],
            live: None,
            signals: vec![],
            health: vec![],
        };
        let text = super::status_text(&v);
        let lines: Vec<&str> = text.lines().skip(1).collect();
        assert_eq!(lines.len(), 3, "{text}");
        // Right-aligned columns end where their header does.
        for col in ["frames", "frames/s", "errors", "dropped", "kernel"] {
            let end = lines[0].find(col).unwrap() + col.len();
            for row in &lines[1..] {
                let c = row.as_bytes()[end - 1];
                assert!(c.is_ascii_digit(), "column {col} of {row:?} does not end at {end}:\n{text}");
                assert!(row.as_bytes().get(end).is_none_or(|c| *c == b' '), "{col}: {row:?}\n{text}");
            }
        }
        let state = lines[0].find("state").unwrap();
        assert_eq!(&lines[1][state..], "recording");
        assert_eq!(&lines[2][state..], "reconnecting");
    }
}
