//! SAE J1939 on a recorded bus: the parts of a 29-bit identifier (J1939-21 §5.2) and
//! the transport protocol (J1939-21 §5.10), reassembled from frames as a passive
//! listener sees them.
//!
//! Sans-io: [`Reassembler::feed`] takes frames in time order and hands back each
//! transfer's payload once its last packet is seen, or a [`Notice`] for one that is
//! not completed. Timeouts are judged at the frames' own times, so a log replayed in
//! batches gives what the live bus gives.

use std::collections::{HashMap, HashSet};

use crate::frame::Frame;

/// TP.CM, the connection management PGN (0xEC00, 60416).
pub const PGN_TP_CM: u32 = 0xEC00;
/// TP.DT, the data transfer PGN (0xEB00, 60160).
pub const PGN_TP_DT: u32 = 0xEB00;
/// The global destination address (a broadcast).
pub const GLOBAL: u8 = 0xFF;
/// Largest payload the transport protocol carries: 255 packets of 7 bytes.
pub const MAX_TP_BYTES: usize = 1785;

/// J1939-21 T1: a receiver gives up on a broadcast after this long without its next
/// data packet.
pub const T1_NS: u64 = 750_000_000;
/// J1939-21 T2/T3: after a CTS (or the RTS) the data, and after the data the next
/// CTS or the acknowledgement, come within this long.
pub const T2_NS: u64 = 1_250_000_000;

/// The parameter group number of a 29-bit identifier: data page, PDU format and, for
/// PDU2 (PF >= 240), the group extension. For PDU1 (PF < 240) the PDU-specific byte
/// is the destination address and is not part of the PGN (J1939-21 §5.1.2), so it
/// is masked with the priority and the source address.
pub fn pgn(id: u32) -> u32 {
    let pgn = (id >> 8) & 0x3_FFFF;
    if pdu_format(id) < 240 { pgn & 0x3_FF00 } else { pgn }
}

/// The PDU format byte.
pub fn pdu_format(id: u32) -> u8 {
    (id >> 16) as u8
}

/// The source address: the sender.
pub fn source_address(id: u32) -> u8 {
    id as u8
}

/// The destination address of a PDU1 identifier (PF < 240); `None` for PDU2, which
/// is always sent to all.
pub fn destination_address(id: u32) -> Option<u8> {
    (pdu_format(id) < 240).then_some((id >> 8) as u8)
}

/// The priority, 0 (highest) to 7.
pub fn priority(id: u32) -> u8 {
    ((id >> 26) & 7) as u8
}

/// One transfer reassembled: the PGN it carries, with its sender and receiver.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Transfer {
    /// The time of its last data packet, ns since the epoch.
    pub time_ns: u64,
    /// The PGN carried.
    pub pgn: u32,
    /// The sender.
    pub source_address: u8,
    /// The receiver ([`GLOBAL`] for a broadcast, BAM).
    pub destination_address: u8,
    /// The payload, the size the announcement gave.
    pub data: Vec<u8>,
}

/// What happened to a transfer that did not complete.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum NoticeKind {
    /// It stopped before its last packet (the text says how it ended).
    Incomplete,
    /// A connection abort (TP.CM control byte 255) ended it.
    Aborted,
}

/// A transfer that was not completed: its payload is not decoded.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Notice {
    /// When it was judged: the frame that ended it, or the time its timeout ran out.
    pub time_ns: u64,
    /// Incomplete or aborted.
    pub kind: NoticeKind,
    /// The PGN it announced (0 when no announcement was seen).
    pub pgn: u32,
    /// The sender.
    pub source_address: u8,
    /// The receiver ([`GLOBAL`] for a broadcast).
    pub destination_address: u8,
    /// Packets received of those announced.
    pub packets: (u8, u8),
    /// What ended it, for people.
    pub reason: String,
}

/// What a frame fed to [`Reassembler::feed`] gave.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Output {
    /// A transfer's payload, complete.
    Transfer(Transfer),
    /// A transfer that ended without its payload.
    Notice(Notice),
}

/// One transfer in progress.
#[derive(Debug)]
struct Session {
    bam: bool,
    pgn: u32,
    size: usize,
    packets: u8,
    /// The next packet's sequence number (from 1).
    next: u8,
    data: Vec<u8>,
    /// When a frame of this transfer was last seen.
    last_ns: u64,
}

impl Session {
    /// How long a listener waits for this transfer's next frame: T1 between a
    /// broadcast's packets; T2 (the longer, T3 being equal) for a connection, where
    /// the receiver's CTS may hold the sender between windows.
    fn timeout_ns(&self) -> u64 {
        if self.bam { T1_NS } else { T2_NS }
    }
}

/// The transport protocol sessions of one bus, keyed by (sender, receiver).
#[derive(Debug, Default)]
pub struct Reassembler {
    sessions: HashMap<(u8, u8), Session>,
    /// Senders whose data packets came without an announcement, said once until the
    /// next announcement.
    orphaned: HashSet<(u8, u8)>,
}

/// The TP.CM control bytes (J1939-21 §5.10.3).
mod control {
    pub const RTS: u8 = 16;
    pub const CTS: u8 = 17;
    pub const END_OF_MSG_ACK: u8 = 19;
    pub const BAM: u8 = 32;
    pub const ABORT: u8 = 255;
}

/// Why a connection was aborted, J1939-21 Table 7 (the reasons a listener meets).
fn abort_reason(code: u8) -> String {
    let why = match code {
        1 => "the receiver is already in a session and cannot take another",
        2 => "the receiver lacks the resources",
        3 => "a timeout",
        4 => "a CTS came while data was being sent",
        5 => "the retransmit limit was reached",
        6 => "an unexpected data packet",
        7 => "a bad sequence number",
        8 => "a duplicate sequence number",
        9 => "the total message size is more than 1785 bytes",
        _ => "reason not given",
    };
    format!("connection abort, reason {code} ({why})")
}

impl Reassembler {
    /// A reassembler with no transfer in progress.
    pub fn new() -> Self {
        Self::default()
    }

    /// Whether a frame is a transport protocol frame (TP.CM or TP.DT, 29-bit).
    pub fn is_transport(frame: &Frame) -> bool {
        frame.is_extended() && !frame.is_error() && !frame.is_rtr() && matches!(pgn(frame.id), PGN_TP_CM | PGN_TP_DT)
    }

    /// Take one frame (of any kind, in time order): what it completed or ended goes to
    /// `out`. Returns whether it was a transport protocol frame.
    pub fn feed(&mut self, frame: &Frame, out: &mut Vec<Output>) -> bool {
        if !self.sessions.is_empty() {
            self.expire(frame.time_ns, out);
        }
        if !Self::is_transport(frame) {
            return false;
        }
        let sa = source_address(frame.id);
        let da = destination_address(frame.id).unwrap_or(GLOBAL);
        let d = frame.payload();
        let t = frame.time_ns;
        if pgn(frame.id) == PGN_TP_DT {
            self.data_packet(sa, da, d, t, out);
            return true;
        }
        let Some(&c) = d.first() else { return true };
        let carried = |d: &[u8]| d.get(5..8).map_or(0, |b| u32::from_le_bytes([b[0], b[1], b[2], 0]));
        match c {
            control::RTS | control::BAM if d.len() >= 8 => {
                let size = usize::from(u16::from_le_bytes([d[1], d[2]]));
                let packets = d[3];
                let bam = c == control::BAM;
                // A broadcast goes to all; an RTS to the global address is not valid.
                let key = (sa, if bam { GLOBAL } else { da });
                if let Some(old) = self.sessions.remove(&key) {
                    out.push(Output::Notice(notice(
                        t,
                        NoticeKind::Incomplete,
                        key,
                        &old,
                        "a new transfer was announced before its last packet".into(),
                    )));
                }
                self.orphaned.remove(&key);
                if !(9..=MAX_TP_BYTES).contains(&size) || usize::from(packets) != size.div_ceil(7) {
                    let s = Session { bam, pgn: carried(d), size, packets, next: 1, data: Vec::new(), last_ns: t };
                    out.push(Output::Notice(notice(
                        t,
                        NoticeKind::Incomplete,
                        key,
                        &s,
                        format!(
                            "the announcement is not valid ({size} bytes in {packets} packets; J1939-21 takes 9 to \
                             1785 bytes in ceil(size / 7) packets)"
                        ),
                    )));
                    return true;
                }
                let s = Session { bam, pgn: carried(d), size, packets, next: 1, data: vec![0; size], last_ns: t };
                self.sessions.insert(key, s);
            }
            control::CTS if d.len() >= 3 => {
                // From the receiver (sa) to the sender (da): the next packets it wants.
                if let Some(s) = self.sessions.get_mut(&(da, sa)).filter(|s| !s.bam) {
                    s.last_ns = t;
                    if d[1] > 0 && d[2] >= 1 && d[2] <= s.next {
                        // A retransmission asks again from an earlier packet.
                        s.next = d[2];
                    }
                }
            }
            control::END_OF_MSG_ACK => {}
            control::ABORT => {
                let reason = abort_reason(d.get(1).copied().unwrap_or(0));
                // Either side may abort.
                for key in [(sa, da), (da, sa)] {
                    if let Some(s) = self.sessions.remove(&key) {
                        out.push(Output::Notice(notice(t, NoticeKind::Aborted, key, &s, reason)));
                        break;
                    }
                }
            }
            _ => {}
        }
        true
    }

    fn data_packet(&mut self, sa: u8, da: u8, d: &[u8], t: u64, out: &mut Vec<Output>) {
        let key = (sa, da);
        let Some(s) = self.sessions.get_mut(&key) else {
            if self.orphaned.insert(key) {
                let seq = d.first().copied().unwrap_or(0);
                out.push(Output::Notice(Notice {
                    time_ns: t,
                    kind: NoticeKind::Incomplete,
                    pgn: 0,
                    source_address: sa,
                    destination_address: da,
                    packets: (0, 0),
                    reason: format!(
                        "data packet {seq} without an announcement (the transfer began before the recording, or its \
                         TP.CM was lost)"
                    ),
                }));
            }
            return;
        };
        let seq = d.first().copied().unwrap_or(0);
        if seq != s.next || d.len() < 2 {
            let s = self.sessions.remove(&key).expect("just found");
            out.push(Output::Notice(notice(
                t,
                NoticeKind::Incomplete,
                key,
                &s,
                format!("data packet {seq} came where packet {} was due", s.next),
            )));
            return;
        }
        let at = (usize::from(seq) - 1) * 7;
        let n = (s.size - at).min(7).min(d.len() - 1);
        s.data[at..at + n].copy_from_slice(&d[1..1 + n]);
        s.last_ns = t;
        if seq == s.packets {
            let s = self.sessions.remove(&key).expect("just found");
            out.push(Output::Transfer(Transfer {
                time_ns: t,
                pgn: s.pgn,
                source_address: sa,
                destination_address: da,
                data: s.data,
            }));
        } else {
            s.next += 1;
        }
    }

    /// End the transfers whose timeout ran out before `now_ns`.
    fn expire(&mut self, now_ns: u64, out: &mut Vec<Output>) {
        let late: Vec<(u8, u8)> = self
            .sessions
            .iter()
            .filter(|(_, s)| now_ns.saturating_sub(s.last_ns) > s.timeout_ns())
            .map(|(k, _)| *k)
            .collect();
        for key in late {
            let s = self.sessions.remove(&key).expect("just found");
            let ms = s.timeout_ns() / 1_000_000;
            out.push(Output::Notice(notice(
                s.last_ns + s.timeout_ns(),
                NoticeKind::Incomplete,
                key,
                &s,
                format!("nothing more for {ms} ms (J1939-21 {})", if ms == 750 { "T1" } else { "T2" }),
            )));
        }
    }

    /// The transfers still open when the frames end (at `end_ns`), each a notice
    /// saying `why` they end there.
    pub fn finish(&mut self, end_ns: u64, why: &str, out: &mut Vec<Output>) {
        let mut open: Vec<((u8, u8), Session)> = self.sessions.drain().collect();
        open.sort_by_key(|(k, _)| *k);
        for (key, s) in open {
            out.push(Output::Notice(notice(end_ns.max(s.last_ns), NoticeKind::Incomplete, key, &s, why.to_string())));
        }
        self.orphaned.clear();
    }
}

fn notice(time_ns: u64, kind: NoticeKind, key: (u8, u8), s: &Session, reason: String) -> Notice {
    Notice {
        time_ns,
        kind,
        pgn: s.pgn,
        source_address: key.0,
        destination_address: key.1,
        packets: (s.next.saturating_sub(1), s.packets),
        reason,
    }
}

impl Notice {
    /// One line for an event: who sent what, how far it got and why it ended.
    pub fn text(&self, message: Option<&str>) -> String {
        let what = match message {
            Some(m) => format!("PGN {} ({m})", self.pgn),
            None if self.pgn == 0 => "an unknown PGN".to_string(),
            None => format!("PGN {}", self.pgn),
        };
        let to = if self.destination_address == GLOBAL {
            "to all (BAM)".to_string()
        } else {
            format!("to 0x{:02X} (RTS/CTS)", self.destination_address)
        };
        format!(
            "transport from 0x{:02X} {to}, {what}: {} of {} packets; {}; not decoded",
            self.source_address, self.packets.0, self.packets.1, self.reason
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn id(priority: u32, pgn: u32, da: u8, sa: u8) -> u32 {
        let pf = (pgn >> 8) & 0xFF;
        let ps = if pf < 240 { u32::from(da) } else { pgn & 0xFF };
        (priority << 26) | ((pgn & 0x3_FF00) << 8) | (ps << 8) | u32::from(sa)
    }

    fn frame(t_ms: u64, id: u32, data: &[u8]) -> Frame {
        Frame::data_frame(t_ms * 1_000_000, id, true, data).unwrap()
    }

    #[test]
    fn identifier_parts_follow_j1939_21() {
        // EEC1 from the engine (SA 0): 0x0CF00400, priority 3, PGN 61444 (0xF004).
        assert_eq!(pgn(0x0CF0_0400), 61444);
        assert_eq!(priority(0x0CF0_0400), 3);
        assert_eq!(source_address(0x0CF0_0400), 0);
        assert_eq!(destination_address(0x0CF0_0400), None);
        // TP.CM to 0x00 from 0xF9: PDU1, the destination is not part of the PGN.
        assert_eq!(pgn(0x1CEC_00F9), PGN_TP_CM);
        assert_eq!(destination_address(0x1CEC_00F9), Some(0));
        // Data page 1: PGN 0x1FECA.
        assert_eq!(pgn(0x19FE_CA03), 0x1_FECA);
        assert_eq!(id(6, 0xFECA, 0, 3), 0x18FE_CA03);
    }

    #[test]
    fn bam_reassembles_and_its_loss_is_said() {
        let mut r = Reassembler::new();
        let mut out = Vec::new();
        let payload: Vec<u8> = (1..=10).collect();
        // BAM of 10 bytes, PGN 0xFECA (DM1), from 0x03: 2 packets.
        let cm = id(7, PGN_TP_CM, GLOBAL, 3);
        let dt = id(7, PGN_TP_DT, GLOBAL, 3);
        assert!(r.feed(&frame(0, cm, &[32, 10, 0, 2, 0xFF, 0xCA, 0xFE, 0]), &mut out));
        assert!(r.feed(&frame(50, dt, &[1, 1, 2, 3, 4, 5, 6, 7]), &mut out));
        assert!(out.is_empty());
        assert!(!r.feed(&frame(60, 0x0CF0_0400, &[0; 8]), &mut out), "not a transport frame");
        assert!(r.feed(&frame(100, dt, &[2, 8, 9, 10, 0xFF, 0xFF, 0xFF, 0xFF]), &mut out));
        assert_eq!(
            out,
            vec![Output::Transfer(Transfer {
                time_ns: 100_000_000,
                pgn: 0xFECA,
                source_address: 3,
                destination_address: GLOBAL,
                data: payload
            })]
        );
        out.clear();
        // The next one stops after its first packet: T1 after it, at the next frame.
        r.feed(&frame(1000, cm, &[32, 10, 0, 2, 0xFF, 0xCA, 0xFE, 0]), &mut out);
        r.feed(&frame(1050, dt, &[1, 1, 2, 3, 4, 5, 6, 7]), &mut out);
        r.feed(&frame(1700, 0x0CF0_0400, &[0; 8]), &mut out);
        assert!(out.is_empty(), "750 ms have not passed");
        r.feed(&frame(1801, 0x0CF0_0400, &[0; 8]), &mut out);
        let [Output::Notice(n)] = out.as_slice() else { panic!("{out:?}") };
        assert_eq!(
            (n.kind.clone(), n.pgn, n.packets, n.time_ns),
            (NoticeKind::Incomplete, 0xFECA, (1, 2), 1_800_000_000)
        );
        assert!(n.text(Some("DM1")).contains("1 of 2 packets"), "{}", n.text(None));
        out.clear();
        // A packet missing: out of sequence.
        r.feed(&frame(3000, cm, &[32, 10, 0, 2, 0xFF, 0xCA, 0xFE, 0]), &mut out);
        r.feed(&frame(3050, dt, &[2, 8, 9, 10, 0xFF, 0xFF, 0xFF, 0xFF]), &mut out);
        let [Output::Notice(n)] = out.as_slice() else { panic!("{out:?}") };
        assert!(n.reason.contains("packet 2 came where packet 1"), "{}", n.reason);
        out.clear();
        // Then its second packet again: no session, said once.
        r.feed(&frame(3060, dt, &[2, 8, 9, 10, 0xFF, 0xFF, 0xFF, 0xFF]), &mut out);
        r.feed(&frame(3070, dt, &[3, 8, 9, 10, 0xFF, 0xFF, 0xFF, 0xFF]), &mut out);
        assert_eq!(out.len(), 1, "{out:?}");
        out.clear();
        // Open at the end.
        r.feed(&frame(4000, cm, &[32, 10, 0, 2, 0xFF, 0xCA, 0xFE, 0]), &mut out);
        r.finish(4_100_000_000, "still open where the frames end", &mut out);
        let [Output::Notice(n)] = out.as_slice() else { panic!("{out:?}") };
        assert_eq!((n.packets, n.reason.as_str()), ((0, 2), "still open where the frames end"));
    }

    #[test]
    fn rts_cts_with_retransmission_and_abort() {
        let mut r = Reassembler::new();
        let mut out = Vec::new();
        // 0x80 sends 20 bytes of PGN 0xEF00 to 0x00: RTS, CTS(2 from 1), DT1, DT2,
        // CTS(1 from 2) again (a retransmission), DT2, CTS(1 from 3), DT3, ack.
        let rts = id(7, PGN_TP_CM, 0x00, 0x80);
        let cts = id(7, PGN_TP_CM, 0x80, 0x00);
        let dt = id(7, PGN_TP_DT, 0x00, 0x80);
        let payload: Vec<u8> = (100..120).collect();
        let packet = |k: usize| {
            let mut p = vec![k as u8];
            p.extend((0..7).map(|j| payload.get((k - 1) * 7 + j).copied().unwrap_or(0xFF)));
            p
        };
        r.feed(&frame(0, rts, &[16, 20, 0, 3, 0xFF, 0x00, 0xEF, 0]), &mut out);
        r.feed(&frame(10, cts, &[17, 2, 1, 0xFF, 0xFF, 0x00, 0xEF, 0]), &mut out);
        r.feed(&frame(20, dt, &packet(1)), &mut out);
        r.feed(&frame(30, dt, &packet(2)), &mut out);
        r.feed(&frame(40, cts, &[17, 1, 2, 0xFF, 0xFF, 0x00, 0xEF, 0]), &mut out);
        r.feed(&frame(50, dt, &packet(2)), &mut out);
        r.feed(&frame(60, cts, &[17, 1, 3, 0xFF, 0xFF, 0x00, 0xEF, 0]), &mut out);
        assert!(out.is_empty());
        r.feed(&frame(70, dt, &packet(3)), &mut out);
        r.feed(&frame(80, cts, &[19, 20, 0, 3, 0xFF, 0x00, 0xEF, 0]), &mut out);
        let [Output::Transfer(x)] = out.as_slice() else { panic!("{out:?}") };
        assert_eq!((x.pgn, x.source_address, x.destination_address, &x.data), (0xEF00, 0x80, 0x00, &payload));
        out.clear();
        // The receiver aborts after the first packet.
        r.feed(&frame(1000, rts, &[16, 20, 0, 3, 0xFF, 0x00, 0xEF, 0]), &mut out);
        r.feed(&frame(1010, cts, &[17, 1, 1, 0xFF, 0xFF, 0x00, 0xEF, 0]), &mut out);
        r.feed(&frame(1020, dt, &packet(1)), &mut out);
        r.feed(&frame(1030, cts, &[255, 2, 0xFF, 0xFF, 0xFF, 0x00, 0xEF, 0]), &mut out);
        let [Output::Notice(n)] = out.as_slice() else { panic!("{out:?}") };
        assert_eq!((n.kind.clone(), n.packets, n.source_address), (NoticeKind::Aborted, (1, 3), 0x80));
        assert!(n.reason.contains("reason 2"), "{}", n.reason);
        out.clear();
        // An announcement that cannot be right.
        r.feed(&frame(2000, rts, &[16, 20, 0, 9, 0xFF, 0x00, 0xEF, 0]), &mut out);
        assert!(matches!(&out[..], [Output::Notice(n)] if n.reason.contains("not valid")), "{out:?}");
    }
}
