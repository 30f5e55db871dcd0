//! systemd's notify protocol (sd_notify(3)): `READY=1`, `STATUS=...`, `WATCHDOG=1` and
//! `STOPPING=1` as datagrams to the socket systemd names in `$NOTIFY_SOCKET`. Written here on std's
//! Unix datagram socket: the protocol is one `sendto` per message. Without `NOTIFY_SOCKET` (run
//! from a shell) every call does nothing, so the appliance behaves as it always has.

use std::os::unix::net::{SocketAddr, UnixDatagram};
use std::time::Duration;

/// Where the service manager listens, and how often it wants to hear the watchdog.
pub struct Notifier {
    socket: Option<(UnixDatagram, SocketAddr)>,
    watchdog: Option<Duration>,
}

impl std::fmt::Debug for Notifier {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Notifier")
            .field("socket", &self.socket.as_ref().map(|(_, a)| a))
            .field("watchdog", &self.watchdog)
            .finish()
    }
}

impl Notifier {
    /// No service manager: every message is dropped.
    pub fn none() -> Self {
        Notifier {
            socket: None,
            watchdog: None,
        }
    }

    /// From the environment systemd gives a `Type=notify` service.
    pub fn from_env() -> std::io::Result<Self> {
        Self::from_vars(
            std::env::var_os("NOTIFY_SOCKET"),
            std::env::var("WATCHDOG_USEC").ok(),
            std::env::var("WATCHDOG_PID").ok(),
            std::process::id(),
        )
    }

    /// `WATCHDOG_USEC` applies only when `WATCHDOG_PID` is absent or names this process (`pid`):
    /// a child that inherited its parent's variables must not pet the parent's watchdog.
    pub fn from_vars(
        socket: Option<std::ffi::OsString>,
        watchdog_usec: Option<String>,
        watchdog_pid: Option<String>,
        pid: u32,
    ) -> std::io::Result<Self> {
        let watchdog = watchdog_usec
            .and_then(|u| u.trim().parse::<u64>().ok())
            .filter(|&u| u > 0)
            .filter(|_| {
                watchdog_pid
                    .as_deref()
                    .is_none_or(|p| p.trim().parse::<u32>().ok() == Some(pid))
            })
            .map(Duration::from_micros);
        match socket {
            Some(s) if !s.is_empty() => Self::to_socket(&s.to_string_lossy(), watchdog),
            _ => Ok(Notifier {
                socket: None,
                watchdog,
            }),
        }
    }

    /// To the socket at `path`: a file system path, or `@name` for the abstract namespace.
    pub fn to_socket(path: &str, watchdog: Option<Duration>) -> std::io::Result<Self> {
        let addr = match path.strip_prefix('@') {
            Some(name) => {
                use std::os::linux::net::SocketAddrExt;
                SocketAddr::from_abstract_name(name.as_bytes())?
            }
            None => SocketAddr::from_pathname(path)?,
        };
        Ok(Notifier {
            socket: Some((UnixDatagram::unbound()?, addr)),
            watchdog,
        })
    }

    /// Whether a service manager listens.
    pub fn is_active(&self) -> bool {
        self.socket.is_some()
    }

    /// The watchdog's timeout systemd set (`WatchdogSec=`), if any.
    pub fn watchdog_timeout(&self) -> Option<Duration> {
        self.watchdog
    }

    pub fn ready(&self) {
        self.send("READY=1");
    }

    /// One line the service manager shows (`systemctl status`): newlines would end the field.
    pub fn status(&self, text: &str) {
        self.send(&format!("STATUS={}", text.replace(['\n', '\r'], " ")));
    }

    pub fn watchdog(&self) {
        self.send("WATCHDOG=1");
    }

    pub fn stopping(&self) {
        self.send("STOPPING=1");
    }

    /// A lost datagram is not worth stopping the robot for: the watchdog notices a silent service.
    fn send(&self, message: &str) {
        if let Some((socket, addr)) = &self.socket {
            if let Err(e) = socket.send_to_addr(message.as_bytes(), addr) {
                eprintln!("service manager: cannot send '{message}': {e}");
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn recv(listener: &UnixDatagram) -> String {
        let mut buf = [0u8; 512];
        let n = listener.recv(&mut buf).unwrap();
        String::from_utf8(buf[..n].to_vec()).unwrap()
    }

    #[test]
    fn messages_arrive_as_sd_notify_datagrams_on_a_path_and_an_abstract_socket() {
        let path = std::env::temp_dir().join(format!("notify-{}.sock", std::process::id()));
        let _ = std::fs::remove_file(&path);
        let listener = UnixDatagram::bind(&path).unwrap();
        let n = Notifier::from_vars(Some(path.clone().into()), None, None, 1).unwrap();
        assert!(n.is_active());
        n.status("waiting for\nthe bridge");
        n.ready();
        n.watchdog();
        n.stopping();
        let got: Vec<String> = (0..4).map(|_| recv(&listener)).collect();
        assert_eq!(
            got,
            [
                "STATUS=waiting for the bridge",
                "READY=1",
                "WATCHDOG=1",
                "STOPPING=1"
            ]
        );
        std::fs::remove_file(&path).unwrap();

        use std::os::linux::net::SocketAddrExt;
        let name = format!("invigorate-notify-test-{}", std::process::id());
        let listener =
            UnixDatagram::bind_addr(&SocketAddr::from_abstract_name(name.as_bytes()).unwrap())
                .unwrap();
        let n = Notifier::from_vars(Some(format!("@{name}").into()), None, None, 1).unwrap();
        n.ready();
        assert_eq!(recv(&listener), "READY=1");
    }

    #[test]
    fn the_watchdog_applies_only_to_the_process_systemd_named() {
        let us = |usec: &str, pid: Option<&str>| {
            Notifier::from_vars(None, Some(usec.into()), pid.map(Into::into), 42)
                .unwrap()
                .watchdog_timeout()
        };
        assert_eq!(us("3000000", None), Some(Duration::from_secs(3)));
        assert_eq!(us("3000000", Some("42")), Some(Duration::from_secs(3)));
        assert_eq!(us("3000000", Some("41")), None);
        assert_eq!(us("0", None), None);
        assert_eq!(us("soon", None), None);
        // No socket: nothing is sent, nothing fails.
        let n = Notifier::from_vars(None, None, None, 42).unwrap();
        assert!(!n.is_active());
        n.ready();
    }
}
