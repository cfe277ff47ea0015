//! The systemd service manager's notification protocol (`sd_notify`), for a recorder
//! run as a `Type=notify` service: `READY=1` once it records, `WATCHDOG=1` while the
//! writer makes progress (so a writer stuck for longer than `WatchdogSec` gets the
//! service restarted), `STOPPING=1` when it stops, `STATUS=` for `systemctl status`.
//! A datagram to the socket `NOTIFY_SOCKET` names; without it (not under systemd)
//! every call does nothing. No library: the protocol is one datagram of text.

use std::os::unix::net::UnixDatagram;
use std::time::Duration;

/// The notification socket, when the recorder runs under a service manager.
pub struct Notifier {
    socket: Option<(UnixDatagram, std::os::unix::net::SocketAddr)>,
    watchdog: Option<Duration>,
}

impl Notifier {
    /// From the environment (`NOTIFY_SOCKET`, `WATCHDOG_USEC`, `WATCHDOG_PID`).
    pub fn from_env() -> Notifier {
        let watchdog = std::env::var("WATCHDOG_USEC")
            .ok()
            .and_then(|v| v.parse::<u64>().ok())
            .filter(|_| std::env::var("WATCHDOG_PID").ok().is_none_or(|p| p == std::process::id().to_string()))
            .filter(|&us| us > 0)
            .map(Duration::from_micros);
        let socket = std::env::var_os("NOTIFY_SOCKET").and_then(|path| {
            use std::os::linux::net::SocketAddrExt;
            use std::os::unix::ffi::OsStrExt;
            let bytes = path.as_bytes();
            // `@name` is an abstract socket (systemd uses one for the system manager).
            let addr = match bytes.strip_prefix(b"@") {
                Some(name) => std::os::unix::net::SocketAddr::from_abstract_name(name).ok()?,
                None => std::os::unix::net::SocketAddr::from_pathname(std::path::Path::new(&path)).ok()?,
            };
            Some((UnixDatagram::unbound().ok()?, addr))
        });
        Notifier { socket, watchdog }
    }

    /// How often to send `WATCHDOG=1`: half the service's `WatchdogSec`, as systemd
    /// advises; `None` without a watchdog.
    pub fn watchdog_interval(&self) -> Option<Duration> {
        self.watchdog.map(|w| w / 2)
    }

    /// Send `state` (newline-separated `KEY=VALUE`s). A failure is logged, never
    /// fatal: recording goes on whether or not the manager hears it.
    pub fn send(&self, state: &str) {
        if let Some((s, addr)) = &self.socket
            && let Err(e) = s.send_to_addr(state.as_bytes(), addr)
        {
            tracing::warn!("cannot notify the service manager ({state:?}): {e}");
        }
    }
}
