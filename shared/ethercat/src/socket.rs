//! The raw Ethernet socket both ends of the bus use: AF_PACKET, bound to one interface and to
//! EtherCAT's EtherType, so it sees neither other protocols nor its own frames.
//!
//! Opening it needs CAP_NET_RAW (root); [`SocketError`] says so by name.

use crate::frame::ETHERTYPE;
use std::io;
use std::os::fd::{AsFd, AsRawFd, BorrowedFd, FromRawFd, OwnedFd, RawFd};
use std::time::Duration;

/// Why the socket could not be opened or used.
#[derive(Debug, thiserror::Error)]
pub enum SocketError {
    #[error(
        "opening a raw socket needs CAP_NET_RAW (run as root, or `setcap cap_net_raw,cap_net_admin+ep` on the binary): {0}"
    )]
    Permission(io::Error),
    #[error("there is no network interface {name:?} (see `ip link`)")]
    NoInterface { name: String },
    #[error("interface name {0:?} is longer than 15 bytes")]
    Name(String),
    #[error("raw socket on {interface}: {what}: {source}")]
    Io {
        interface: String,
        what: &'static str,
        source: io::Error,
    },
}

/// A raw socket bound to one interface, EtherCAT frames only.
#[derive(Debug)]
pub struct RawSocket {
    fd: OwnedFd,
    interface: String,
}

impl RawSocket {
    /// Opens and binds the socket to `interface`.
    pub fn open(interface: &str) -> Result<Self, SocketError> {
        if interface.len() >= libc::IF_NAMESIZE {
            return Err(SocketError::Name(interface.to_string()));
        }
        let io_err = |what| {
            let source = io::Error::last_os_error();
            SocketError::Io {
                interface: interface.to_string(),
                what,
                source,
            }
        };
        let protocol = (ETHERTYPE).to_be();
        // Protocol 0: the socket receives nothing until it is bound to the interface with the
        // EtherCAT type. (Opened with the type, it would take every interface's EtherCAT
        // frames until the bind: another bus's replies, seen here as stray ones.)
        // SAFETY: a plain socket(2) call; the descriptor is owned at once.
        let fd = unsafe { libc::socket(libc::AF_PACKET, libc::SOCK_RAW | libc::SOCK_CLOEXEC, 0) };
        if fd < 0 {
            let e = io::Error::last_os_error();
            return Err(match e.raw_os_error() {
                Some(libc::EPERM) | Some(libc::EACCES) => SocketError::Permission(e),
                _ => SocketError::Io {
                    interface: interface.to_string(),
                    what: "socket",
                    source: e,
                },
            });
        }
        // SAFETY: `fd` was just returned by socket(2) and is owned by nothing else.
        let fd = unsafe { OwnedFd::from_raw_fd(fd) };
        let name = std::ffi::CString::new(interface).map_err(|_| SocketError::Name(interface.to_string()))?;
        // SAFETY: `name` is a valid C string.
        let index = unsafe { libc::if_nametoindex(name.as_ptr()) };
        if index == 0 {
            return Err(SocketError::NoInterface {
                name: interface.to_string(),
            });
        }
        // SAFETY: an all-zero sockaddr_ll is valid; the fields set are the ones bind reads.
        let mut addr: libc::sockaddr_ll = unsafe { std::mem::zeroed() };
        addr.sll_family = libc::AF_PACKET as u16;
        addr.sll_protocol = protocol;
        addr.sll_ifindex = index as i32;
        // SAFETY: `addr` is a sockaddr_ll of the size given.
        let bound = unsafe {
            libc::bind(
                fd.as_raw_fd(),
                (&raw const addr).cast(),
                std::mem::size_of::<libc::sockaddr_ll>() as u32,
            )
        };
        if bound < 0 {
            return Err(io_err("bind"));
        }
        Ok(RawSocket {
            fd,
            interface: interface.to_string(),
        })
    }

    pub fn interface(&self) -> &str {
        &self.interface
    }

    /// Sends one whole frame.
    pub fn send(&self, frame: &[u8]) -> io::Result<()> {
        // SAFETY: the buffer is valid for its length.
        let n = unsafe { libc::send(self.fd.as_raw_fd(), frame.as_ptr().cast(), frame.len(), 0) };
        if n < 0 {
            return Err(io::Error::last_os_error());
        }
        if n as usize != frame.len() {
            return Err(io::Error::other(format!("sent {n} of {} bytes", frame.len())));
        }
        Ok(())
    }

    /// Receives one frame into `buf` (its length), waiting up to `timeout` (`None`: no frame
    /// came). Interrupted waits count as no frame.
    pub fn recv(&self, buf: &mut [u8], timeout: Duration) -> io::Result<Option<usize>> {
        if !self.wait_readable(timeout)? {
            return Ok(None);
        }
        self.try_recv(buf)
    }

    /// Receives one frame if one is waiting, without waiting (`None`: none).
    pub fn try_recv(&self, buf: &mut [u8]) -> io::Result<Option<usize>> {
        // SAFETY: the buffer is valid for its length.
        let n = unsafe {
            libc::recv(
                self.fd.as_raw_fd(),
                buf.as_mut_ptr().cast(),
                buf.len(),
                libc::MSG_DONTWAIT,
            )
        };
        if n < 0 {
            let e = io::Error::last_os_error();
            return match e.kind() {
                io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted => Ok(None),
                _ => Err(e),
            };
        }
        Ok(Some(n as usize))
    }

    /// Whether a frame is waiting, after up to `timeout`.
    pub fn wait_readable(&self, timeout: Duration) -> io::Result<bool> {
        let mut pfd = libc::pollfd {
            fd: self.fd.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ts = libc::timespec {
            tv_sec: timeout.as_secs() as libc::time_t,
            tv_nsec: libc::c_long::from(timeout.subsec_nanos()),
        };
        // SAFETY: one valid pollfd; no signal mask change.
        let r = unsafe { libc::ppoll(&raw mut pfd, 1, &raw const ts, std::ptr::null()) };
        if r < 0 {
            let e = io::Error::last_os_error();
            return if e.kind() == io::ErrorKind::Interrupted {
                Ok(false)
            } else {
                Err(e)
            };
        }
        Ok(r > 0 && pfd.revents & libc::POLLIN != 0)
    }
}

impl AsFd for RawSocket {
    fn as_fd(&self) -> BorrowedFd<'_> {
        self.fd.as_fd()
    }
}

impl AsRawFd for RawSocket {
    fn as_raw_fd(&self) -> RawFd {
        self.fd.as_raw_fd()
    }
}

/// Whether this process may open raw sockets and configure interfaces: `None` if it may, else
/// the missing capabilities by name.
pub fn missing_capabilities() -> Option<&'static str> {
    // CAP_NET_ADMIN is 12, CAP_NET_RAW 13 (linux/capability.h): read the effective set.
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let eff = status
        .lines()
        .find_map(|l| l.strip_prefix("CapEff:"))
        .and_then(|v| u64::from_str_radix(v.trim(), 16).ok())?;
    let admin = eff & (1 << 12) != 0;
    let raw = eff & (1 << 13) != 0;
    match (admin, raw) {
        (true, true) => None,
        (false, true) => Some("CAP_NET_ADMIN"),
        (true, false) => Some("CAP_NET_RAW"),
        (false, false) => Some("CAP_NET_ADMIN and CAP_NET_RAW"),
    }
}
