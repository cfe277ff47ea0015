//! Linux SocketCAN, through the `socketcan` crate. This module is the only one that
//! touches SocketCAN: the crate opens and configures the socket (FD mode, filters, error
//! mask), and one `recvmsg` per frame here collects the frame with its control
//! messages: the kernel receive time (`SO_TIMESTAMPNS`), the adapter's hardware time
//! when it has one (`SO_TIMESTAMPING`), and the receive-queue overflow counter
//! (`SO_RXQ_OVFL`), which the crate's own read calls do not return.

use std::io;
use std::os::fd::{AsRawFd, RawFd};
use std::path::PathBuf;
use std::time::Duration;

use socketcan::{CanFdSocket, CanFilter, Socket, SocketOptions};

use super::{BusId, End, Output, Source, now_ns, parse_hex_u32};
use crate::error::{DaqError, Result};
use recording::frame::{Frame, MAX_DATA_LEN, flags};
use recording::shutdown::Shutdown;

/// Configuration of a SocketCAN bus.
#[derive(Debug, Clone, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct SocketCanConfig {
    /// Bus name in the recording; default: the interface name.
    #[serde(default)]
    pub name: Option<String>,
    /// Interface, e.g. `can0`.
    pub interface: String,
    /// Receive filters `ID:MASK` in hex (`123:7FF`; 8 digits or an ID above 7FF means a
    /// 29-bit filter). Empty: everything.
    #[serde(default)]
    pub filters: Vec<String>,
    /// Record error frames (default true).
    #[serde(default = "yes")]
    pub error_frames: bool,
    /// Socket receive buffer (`SO_RCVBUF`), in bytes; default the system's. Raise it on
    /// busy buses if `kernel_drops` events appear.
    #[serde(default)]
    pub receive_buffer_bytes: Option<usize>,
    /// Nominal bit rate, for the record only: Bellows never reconfigures an interface.
    #[serde(default)]
    pub bitrate: Option<u32>,
    /// DBC describing this bus, attached to the recording.
    #[serde(default)]
    pub dbc: Option<PathBuf>,
}

fn yes() -> bool {
    true
}

impl SocketCanConfig {
    /// Defaults for `interface`: no filters, error frames on.
    pub fn new(interface: &str) -> Self {
        SocketCanConfig {
            name: None,
            interface: interface.into(),
            filters: Vec::new(),
            error_frames: true,
            receive_buffer_bytes: None,
            bitrate: None,
            dbc: None,
        }
    }

    /// Kernel filters from the `ID:MASK` strings.
    pub fn kernel_filters(&self) -> std::result::Result<Vec<(u32, u32)>, String> {
        self.filters.iter().map(|f| parse_filter(f)).collect()
    }
}

const CAN_EFF_FLAG: u32 = 0x8000_0000;
const CAN_RTR_FLAG: u32 = 0x4000_0000;
const CAN_ERR_FLAG: u32 = 0x2000_0000;
const CAN_MTU: usize = 16;
const CANFD_MTU: usize = 72;

/// `ID:MASK` to the kernel's (can_id, can_mask), with the EFF flag in both so a filter
/// matches only its own identifier format.
pub fn parse_filter(s: &str) -> std::result::Result<(u32, u32), String> {
    let (id_s, mask_s) = s.split_once(':').ok_or_else(|| format!("filter `{s}` is not ID:MASK"))?;
    let id = parse_hex_u32(id_s.as_bytes()).ok_or_else(|| format!("filter `{s}`: `{id_s}` is not a hex id"))?;
    let mask = parse_hex_u32(mask_s.as_bytes()).ok_or_else(|| format!("filter `{s}`: `{mask_s}` is not a hex mask"))?;
    let extended = id_s.len() == 8 || id > 0x7FF;
    if id > 0x1FFF_FFFF || mask > 0x1FFF_FFFF {
        return Err(format!("filter `{s}`: id and mask are at most 29 bits"));
    }
    Ok(if extended { (id | CAN_EFF_FLAG, mask | CAN_EFF_FLAG) } else { (id, mask | CAN_EFF_FLAG) })
}

/// Decode a `can_frame` (16 bytes) or `canfd_frame` (72 bytes) as the kernel lays them
/// out: `can_id` (native endian, with EFF/RTR/ERR flags), `len`, `flags` (FD), two
/// reserved bytes (the second is `len8_dlc` for classic frames), then the data.
pub fn decode_raw(buf: &[u8], time_ns: u64) -> Option<Frame> {
    let fd = match buf.len() {
        CAN_MTU => false,
        CANFD_MTU => true,
        _ => return None,
    };
    let can_id = u32::from_ne_bytes(buf[0..4].try_into().ok()?);
    let len = buf[4] as usize;
    let max = if fd { MAX_DATA_LEN } else { 8 };
    if len > max {
        return None;
    }
    let mut f = Frame { time_ns, len: len as u8, ..Frame::default() };
    if can_id & CAN_ERR_FLAG != 0 {
        f.flags |= flags::ERROR;
        f.id = can_id & 0x1FFF_FFFF;
    } else if can_id & CAN_EFF_FLAG != 0 {
        f.flags |= flags::EXTENDED;
        f.id = can_id & 0x1FFF_FFFF;
    } else {
        f.id = can_id & 0x7FF;
    }
    if fd {
        let fl = buf[5];
        f.flags |= flags::FD;
        if fl & 0x01 != 0 {
            f.flags |= flags::BRS;
        }
        if fl & 0x02 != 0 {
            f.flags |= flags::ESI;
        }
        f.dlc = recording::frame::len_to_fd_dlc(len)?;
    } else {
        if can_id & CAN_RTR_FLAG != 0 && can_id & CAN_ERR_FLAG == 0 {
            f.flags |= flags::RTR;
            f.len = 0;
        }
        let len8_dlc = buf[7];
        f.dlc = if len == 8 && (9..=15).contains(&len8_dlc) { len8_dlc } else { len as u8 };
    }
    f.data[..f.len as usize].copy_from_slice(&buf[8..8 + f.len as usize]);
    Some(f)
}

/// Encode a frame as the kernel's `can_frame` (classic) or `canfd_frame` (FD), the
/// inverse of [`decode_raw`].
pub fn encode_raw(f: &Frame) -> Vec<u8> {
    let fd = f.is_fd();
    let mut buf = vec![0u8; if fd { CANFD_MTU } else { CAN_MTU }];
    let mut can_id = f.id;
    if f.is_error() {
        can_id |= CAN_ERR_FLAG;
    } else if f.is_extended() {
        can_id |= CAN_EFF_FLAG;
    }
    if f.is_rtr() && !fd {
        can_id |= CAN_RTR_FLAG;
    }
    buf[0..4].copy_from_slice(&can_id.to_ne_bytes());
    if fd {
        buf[4] = f.len;
        buf[5] = if f.is_brs() { 0x01 } else { 0 } | if f.is_esi() { 0x02 } else { 0 };
    } else {
        // An RTR frame's DLC is the length it asks for.
        buf[4] = if f.is_rtr() { f.dlc.min(8) } else { f.len };
        if f.len == 8 && (9..=15).contains(&f.dlc) {
            buf[7] = f.dlc;
        }
    }
    let n = f.len as usize;
    buf[8..8 + n].copy_from_slice(&f.data[..n]);
    buf
}

/// Send frames onto a SocketCAN interface (the simulator's `--to socketcan:IFACE`), in
/// order; with `realtime`, paced by their time stamps from the first. A full transmit
/// queue (ENOBUFS) is waited out, not dropped. Returns the number sent.
pub fn send(interface: &str, frames: impl Iterator<Item = Frame>, realtime: bool, shutdown: &Shutdown) -> Result<u64> {
    let config = SocketCanConfig::new(interface);
    let sock = CanFdSocket::open(interface).map_err(|e| can_err(&config, "cannot open", e))?;
    let fd = sock.as_raw_fd();
    let start = std::time::Instant::now();
    let mut first = None;
    let mut sent = 0;
    for f in frames {
        if shutdown.requested() {
            break;
        }
        if realtime {
            let t0 = *first.get_or_insert(f.time_ns);
            let due = Duration::from_nanos(f.time_ns.saturating_sub(t0));
            let now = start.elapsed();
            if due > now && shutdown.sleep(due - now) {
                break;
            }
        }
        let buf = encode_raw(&f);
        loop {
            // SAFETY: fd is the open socket; buf is a live buffer of the stated length.
            let n = unsafe { libc::write(fd, buf.as_ptr().cast(), buf.len()) };
            if n == buf.len() as isize {
                break;
            }
            let e = io::Error::last_os_error();
            if e.raw_os_error() == Some(libc::ENOBUFS) || e.kind() == io::ErrorKind::WouldBlock {
                std::thread::sleep(Duration::from_micros(200));
                continue;
            }
            return Err(can_err(&config, "cannot send", e));
        }
        sent += 1;
    }
    Ok(sent)
}

/// What one `recvmsg` returned.
struct Received {
    len: usize,
    time_ns: Option<u64>,
    hw_ns: Option<u64>,
    overflow: Option<u32>,
}

#[repr(C, align(8))]
struct Ctrl([u8; 256]);

fn timespec_ns(ts: libc::timespec) -> u64 {
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

fn recv(fd: RawFd, buf: &mut [u8; CANFD_MTU]) -> io::Result<Received> {
    let mut iov = libc::iovec { iov_base: buf.as_mut_ptr().cast(), iov_len: buf.len() };
    let mut ctrl = Ctrl([0; 256]);
    // SAFETY: msghdr is plain data; every pointer set below outlives the call.
    let mut msg: libc::msghdr = unsafe { std::mem::zeroed() };
    msg.msg_iov = &mut iov;
    msg.msg_iovlen = 1;
    msg.msg_control = ctrl.0.as_mut_ptr().cast();
    msg.msg_controllen = ctrl.0.len() as _;
    // SAFETY: fd is a socket we own; msg points at live buffers of the stated sizes.
    let n = unsafe { libc::recvmsg(fd, &mut msg, 0) };
    if n < 0 {
        return Err(io::Error::last_os_error());
    }
    let mut r = Received { len: n as usize, time_ns: None, hw_ns: None, overflow: None };
    // SAFETY: the kernel filled msg_control with well-formed cmsgs of msg_controllen
    // bytes; CMSG_* walk them without leaving that buffer, and each payload is read
    // unaligned only after its length was checked.
    unsafe {
        let mut c = libc::CMSG_FIRSTHDR(&msg);
        while !c.is_null() {
            let (level, ty, len) = ((*c).cmsg_level, (*c).cmsg_type, (*c).cmsg_len as usize);
            let data = libc::CMSG_DATA(c);
            let need = |n: usize| len >= libc::CMSG_LEN(n as u32) as usize;
            if level == libc::SOL_SOCKET {
                if ty == libc::SCM_TIMESTAMPNS && need(size_of::<libc::timespec>()) {
                    r.time_ns = Some(timespec_ns(std::ptr::read_unaligned(data.cast())));
                } else if ty == libc::SCM_TIMESTAMPING && need(3 * size_of::<libc::timespec>()) {
                    let ts: [libc::timespec; 3] = std::ptr::read_unaligned(data.cast());
                    let hw = timespec_ns(ts[2]);
                    if hw != 0 {
                        r.hw_ns = Some(hw);
                    }
                } else if ty == libc::SO_RXQ_OVFL && need(4) {
                    r.overflow = Some(std::ptr::read_unaligned(data.cast::<u32>()));
                }
            }
            c = libc::CMSG_NXTHDR(&msg, c);
        }
    }
    Ok(r)
}

/// Reads one SocketCAN interface.
#[derive(Debug)]
pub struct SocketCanSource {
    config: SocketCanConfig,
    /// A socket handed in (by tests); otherwise `run` opens the interface.
    preopened: Option<CanFdSocket>,
}

fn can_err(config: &SocketCanConfig, action: &'static str, source: io::Error) -> DaqError {
    let hint = match source.raw_os_error() {
        Some(libc::EAFNOSUPPORT) => " (this kernel has no CAN support: load the `can` and `can-raw` modules)",
        Some(libc::ENODEV) => " (no such interface: check `ip link show`)",
        Some(libc::ENETDOWN) => " (interface is down: `ip link set <iface> up`)",
        _ => "",
    };
    DaqError::SocketCan { interface: config.interface.clone(), action, source, hint }
}

impl SocketCanSource {
    /// The source for `config`.
    pub fn new(config: SocketCanConfig) -> Self {
        SocketCanSource { config, preopened: None }
    }

    /// Use an already open socket for the first run (any datagram socket works, which
    /// lets tests inject raw frames without kernel CAN).
    pub fn with_socket(config: SocketCanConfig, socket: CanFdSocket) -> Self {
        SocketCanSource { config, preopened: Some(socket) }
    }

    fn open(&mut self) -> Result<CanFdSocket> {
        let filters = self
            .config
            .kernel_filters()
            .map_err(|m| can_err(&self.config, "bad filter", io::Error::new(io::ErrorKind::InvalidInput, m)))?;
        let (sock, bound) = match self.preopened.take() {
            Some(s) => (s, false),
            None => {
                (CanFdSocket::open(&self.config.interface).map_err(|e| can_err(&self.config, "cannot open", e))?, true)
            }
        };
        if bound {
            if !filters.is_empty() {
                let f: Vec<CanFilter> = filters.iter().map(|&(id, mask)| CanFilter::new(id, mask)).collect();
                sock.set_filters(&f).map_err(|e| can_err(&self.config, "cannot set filters", e))?;
            }
            if self.config.error_frames {
                sock.set_error_filter_accept_all()
                    .map_err(|e| can_err(&self.config, "cannot enable error frames", e))?;
            }
            if let Some(n) = self.config.receive_buffer_bytes {
                sock.as_raw_socket()
                    .set_recv_buffer_size(n)
                    .map_err(|e| can_err(&self.config, "cannot set SO_RCVBUF", e))?;
            }
            if sock.has_hw_timestamps() {
                use socketcan::timestamp::*;
                sock.set_timestamping(
                    SOF_TIMESTAMPING_RX_HARDWARE | SOF_TIMESTAMPING_RAW_HARDWARE | SOF_TIMESTAMPING_OPT_CMSG,
                )
                .map_err(|e| can_err(&self.config, "cannot enable hardware timestamps", e))?;
            }
        }
        sock.set_recv_timestamp(true).map_err(|e| can_err(&self.config, "cannot enable SO_TIMESTAMPNS", e))?;
        sock.set_socket_option_int(libc::SOL_SOCKET, libc::SO_RXQ_OVFL, 1)
            .map_err(|e| can_err(&self.config, "cannot enable SO_RXQ_OVFL", e))?;
        sock.set_read_timeout(Duration::from_millis(100))
            .map_err(|e| can_err(&self.config, "cannot set read timeout", e))?;
        Ok(sock)
    }

    fn bus_name(&self) -> &str {
        self.config.name.as_deref().unwrap_or(&self.config.interface)
    }
}

impl Source for SocketCanSource {
    fn describe(&self) -> String {
        format!("socketcan:{}", self.config.interface)
    }

    fn is_live(&self) -> bool {
        true
    }

    fn clock(&self) -> super::Clock {
        super::Clock::Kernel
    }

    fn run(&mut self, out: &mut dyn Output, shutdown: &Shutdown) -> Result<End> {
        let sock = self.open()?;
        let bus: BusId = out.open_bus(self.bus_name());
        let fd = sock.as_raw_fd();
        let mut buf = [0u8; CANFD_MTU];
        let mut last_overflow: Option<u32> = None;
        loop {
            if shutdown.requested() {
                out.flush();
                return Ok(End::Shutdown);
            }
            let r = match recv(fd, &mut buf) {
                Ok(r) => r,
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
                    ) =>
                {
                    out.flush();
                    continue;
                }
                Err(e) => {
                    out.flush();
                    return Err(can_err(&self.config, "read failed", e));
                }
            };
            if let Some(total) = r.overflow {
                let prev = last_overflow.unwrap_or(0);
                if total != prev {
                    out.lost_upstream(bus, total.wrapping_sub(prev) as u64);
                }
                last_overflow = Some(total);
            }
            let time_ns = r.time_ns.unwrap_or_else(now_ns);
            match decode_raw(&buf[..r.len.min(CANFD_MTU)], time_ns) {
                Some(mut f) => {
                    f.hw_time_ns = r.hw_ns.unwrap_or(0);
                    out.frame(bus, &f);
                }
                None => out.event(
                    recording::layout::EventKind::Error,
                    Some(bus),
                    &format!("{}: ignored a {}-byte read that is not a CAN frame", self.config.interface, r.len),
                    1,
                ),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn raw_classic(can_id: u32, data: &[u8], len8_dlc: u8) -> Vec<u8> {
        let mut b = vec![0u8; CAN_MTU];
        b[0..4].copy_from_slice(&can_id.to_ne_bytes());
        b[4] = data.len() as u8;
        b[7] = len8_dlc;
        b[8..8 + data.len()].copy_from_slice(data);
        b
    }

    pub(crate) fn raw_fd(can_id: u32, fl: u8, data: &[u8]) -> Vec<u8> {
        let mut b = vec![0u8; CANFD_MTU];
        b[0..4].copy_from_slice(&can_id.to_ne_bytes());
        b[4] = data.len() as u8;
        b[5] = fl;
        b[8..8 + data.len()].copy_from_slice(data);
        b
    }

    /// Encoding for the sender is the decoder's inverse for every frame kind.
    #[test]
    fn encode_raw_inverts_decode_raw() {
        let bufs = [
            raw_classic(0x123, &[1, 2, 3], 0),
            raw_classic(0x1ABCDEF0 | CAN_EFF_FLAG, &[9; 8], 13),
            raw_classic(0x7FF | CAN_RTR_FLAG, &[0; 4], 0),
            raw_classic(CAN_ERR_FLAG | 0x40, &[0, 1, 0, 0, 0, 0, 0, 0], 0),
            raw_fd(0x55, 0x03, &[7; 24]),
        ];
        for b in bufs {
            let f = decode_raw(&b, 0).unwrap();
            let again = decode_raw(&encode_raw(&f), 0).unwrap();
            assert_eq!(f, again);
        }
    }

    #[test]
    fn decodes_kernel_frame_layouts() {
        let f = decode_raw(&raw_classic(0x123, &[1, 2, 3], 0), 5).unwrap();
        assert_eq!((f.id, f.flags, f.dlc, f.payload(), f.time_ns), (0x123, 0, 3, &[1u8, 2, 3][..], 5));
        let f = decode_raw(&raw_classic(0x1ABCDEF0 | CAN_EFF_FLAG, &[0; 8], 13), 0).unwrap();
        assert_eq!((f.id, f.flags, f.dlc), (0x1ABCDEF0, flags::EXTENDED, 13));
        let f = decode_raw(&raw_classic(0x7FF | CAN_RTR_FLAG, &[0; 4], 0), 0).unwrap();
        assert_eq!((f.flags, f.dlc, f.len), (flags::RTR, 4, 0));
        let f = decode_raw(&raw_classic(CAN_ERR_FLAG | 0x40, &[0, 0, 0, 0, 0, 0, 0, 0], 0), 0).unwrap();
        assert_eq!((f.id, f.flags), (0x40, flags::ERROR));
        let f = decode_raw(&raw_fd(0x55, 0x01, &[7; 24]), 0).unwrap();
        assert_eq!((f.flags, f.dlc, f.len), (flags::FD | flags::BRS, 12, 24));
        assert!(decode_raw(&[0u8; 20], 0).is_none(), "neither MTU");
        assert!(decode_raw(&raw_fd(0x55, 0, &[7; 13]), 0).is_none(), "13 is not an FD length");
    }

    /// The source's real read path (recvmsg, control messages, decoding, push) without
    /// kernel CAN: one end of a Unix datagram pair becomes the `CanFdSocket`, the other
    /// injects frames in the kernel's byte layout. Mocked: only the socket family; the
    /// interface open, filters and kernel overflow counter need the VM test.
    #[test]
    fn reads_injected_frames_through_recvmsg() {
        use std::os::fd::OwnedFd;
        use std::os::unix::net::UnixDatagram;
        let (tx, rx) = UnixDatagram::pair().unwrap();
        let sock = CanFdSocket::from(OwnedFd::from(rx));
        let mut src = SocketCanSource::with_socket(SocketCanConfig::new("vcan9"), sock);
        let sent = [
            raw_classic(0x123, &[1, 2, 3, 4], 0),
            raw_classic(0x18FF_0001 | CAN_EFF_FLAG, &[9; 8], 15),
            raw_fd(0x42, 0x03, &[0xAB; 64]),
            raw_classic(CAN_ERR_FLAG | 0x04, &[0, 0x08, 0, 0, 0, 0, 0, 0], 0),
            vec![0u8; 5], // not a CAN frame: reported, not fatal
        ];
        for d in &sent {
            tx.send(d).unwrap();
        }
        let shutdown = Shutdown::new();
        let stopper = {
            let s = shutdown.clone();
            std::thread::spawn(move || {
                std::thread::sleep(Duration::from_millis(300));
                s.request();
            })
        };
        let before = now_ns();
        let mut out = crate::source::Collect::default();
        assert_eq!(src.run(&mut out, &shutdown).unwrap(), End::Shutdown);
        stopper.join().unwrap();
        assert_eq!(out.buses, ["vcan9"]);
        let f: Vec<Frame> = out.frames.iter().map(|(_, f)| *f).collect();
        assert_eq!(f.len(), 4);
        assert_eq!((f[0].id, f[0].payload()), (0x123, &[1u8, 2, 3, 4][..]));
        assert_eq!((f[1].id, f[1].dlc, f[1].is_extended()), (0x18FF_0001, 15, true));
        assert_eq!((f[2].len, f[2].is_brs(), f[2].is_esi()), (64, true, true));
        assert!(f[3].is_error());
        // Stamped on receipt by the kernel (SO_TIMESTAMPNS) or, failing that, by us.
        assert!(f.iter().all(|x| x.time_ns >= before - 1_000_000_000 && x.time_ns <= now_ns()));
        assert_eq!(out.events.len(), 1);
        assert!(out.events[0].1.contains("5-byte read"), "{:?}", out.events);
    }

    #[test]
    fn filters_keep_formats_apart() {
        assert_eq!(parse_filter("123:7FF"), Ok((0x123, 0x7FF | CAN_EFF_FLAG)));
        assert_eq!(parse_filter("18FF0000:1FFF0000"), Ok((0x18FF0000 | CAN_EFF_FLAG, 0x1FFF0000 | CAN_EFF_FLAG)));
        assert_eq!(parse_filter("00000123:1FFFFFFF"), Ok((0x123 | CAN_EFF_FLAG, 0x1FFFFFFF | CAN_EFF_FLAG)));
        assert!(parse_filter("123").is_err());
        assert!(parse_filter("XYZ:7FF").is_err());
        assert!(parse_filter("3FFFFFFF:0").is_err());
    }
}
