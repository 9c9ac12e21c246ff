//! The bus's send and receive loop, on a thread of its own: frames ethercrab queues go out on
//! the raw socket, frames that come back are handed to ethercrab.
//!
//! ethercrab's own `tx_rx_task` ends for good on the first reply it cannot place (a duplicate,
//! or one that comes after its frame timed out: upstream issue #293), and every later exchange
//! then times out. This loop counts such a reply as stray and goes on. It sleeps in `ppoll` on
//! the socket and on an eventfd that ethercrab's waker writes when a frame is queued.

use cdpr_ethercat::pcap::{self, Capture};
use cdpr_ethercat::socket::RawSocket;
use ethercrab::{PduRx, PduTx, ReceiveAction};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::task::{Wake, Waker};
use std::time::Duration;

/// What the loop counted (read by the bridge at any time).
#[derive(Debug, Default)]
pub struct TxRxCounters {
    pub sent: AtomicU64,
    pub received: AtomicU64,
    /// Replies ethercrab could not place (duplicates, late replies): counted, ignored.
    pub stray: AtomicU64,
    /// Frames on the interface that are not replies (others' traffic).
    pub ignored: AtomicU64,
    pub send_errors: AtomicU64,
    pub receive_errors: AtomicU64,
}

/// A snapshot of the counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct TxRxCounts {
    pub sent: u64,
    pub received: u64,
    pub stray: u64,
    pub ignored: u64,
    pub send_errors: u64,
    pub receive_errors: u64,
}

impl TxRxCounters {
    pub fn snapshot(&self) -> TxRxCounts {
        let g = |a: &AtomicU64| a.load(Ordering::Relaxed);
        TxRxCounts {
            sent: g(&self.sent),
            received: g(&self.received),
            stray: g(&self.stray),
            ignored: g(&self.ignored),
            send_errors: g(&self.send_errors),
            receive_errors: g(&self.receive_errors),
        }
    }
}

/// The waker ethercrab calls when it queues a frame: a write to an eventfd.
struct EventWaker {
    fd: OwnedFd,
}

impl Wake for EventWaker {
    fn wake(self: Arc<Self>) {
        self.wake_by_ref();
    }

    fn wake_by_ref(self: &Arc<Self>) {
        let one = 1u64.to_ne_bytes();
        // SAFETY: an 8-byte write to an eventfd this waker owns.
        unsafe { libc::write(self.fd.as_raw_fd(), one.as_ptr().cast(), 8) };
    }
}

/// The loop's handle: stop it and get its capture back.
pub struct TxRx {
    stop: Arc<AtomicBool>,
    waker: Arc<EventWaker>,
    thread: Option<std::thread::JoinHandle<Option<Capture>>>,
    pub counters: Arc<TxRxCounters>,
}

/// Why the loop could not start.
#[derive(Debug, thiserror::Error)]
#[error("the bus's send and receive thread: {0}")]
pub struct TxRxError(String);

impl TxRxError {
    pub fn new(what: &str) -> Self {
        TxRxError(what.to_string())
    }
}

impl TxRx {
    /// Starts the loop on `socket` with ethercrab's halves, pinned to `cpu` (if not negative)
    /// and at SCHED_FIFO `priority` (if > 0, where permitted); every frame goes to `capture`.
    pub fn start(
        socket: RawSocket,
        mut tx: PduTx<'static>,
        mut rx: PduRx<'static>,
        capture: Option<Capture>,
        cpu: i32,
        priority: i32,
    ) -> Result<Self, TxRxError> {
        // SAFETY: a plain eventfd(2) call; the descriptor is owned at once.
        let fd = unsafe { libc::eventfd(0, libc::EFD_NONBLOCK | libc::EFD_CLOEXEC) };
        if fd < 0 {
            return Err(TxRxError(format!("eventfd: {}", std::io::Error::last_os_error())));
        }
        // SAFETY: `fd` was just returned and is owned by nothing else.
        let waker = Arc::new(EventWaker {
            fd: unsafe { OwnedFd::from_raw_fd(fd) },
        });
        let stop = Arc::new(AtomicBool::new(false));
        let counters = Arc::new(TxRxCounters::default());
        let capture = Mutex::new(capture);
        let (w, s, c) = (waker.clone(), stop.clone(), counters.clone());
        let thread = std::thread::Builder::new()
            .name("bus-txrx".into())
            .spawn(move || {
                for w in cdpr_rig::realtime::apply(cpu, priority, false) {
                    eprintln!("bridge-proc: bus thread: warning: {w}; going on without it");
                }
                let mut capture = capture.into_inner().unwrap_or_else(|p| p.into_inner());
                run(&socket, &mut tx, &mut rx, &w, &s, &c, &mut capture);
                capture
            })
            .map_err(|e| TxRxError(e.to_string()))?;
        Ok(TxRx {
            stop,
            waker,
            thread: Some(thread),
            counters,
        })
    }

    /// Stops the loop; the capture, flushed.
    pub fn stop(mut self) -> Option<std::io::Result<u64>> {
        self.stop.store(true, Ordering::Relaxed);
        Waker::from(self.waker.clone()).wake_by_ref();
        let capture = self.thread.take().and_then(|t| t.join().ok()).flatten();
        capture.map(Capture::finish)
    }
}

impl Drop for TxRx {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        Waker::from(self.waker.clone()).wake_by_ref();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn run(
    socket: &RawSocket,
    tx: &mut PduTx<'static>,
    rx: &mut PduRx<'static>,
    waker: &Arc<EventWaker>,
    stop: &AtomicBool,
    counters: &TxRxCounters,
    capture: &mut Option<Capture>,
) {
    let waker_handle = Waker::from(waker.clone());
    let mut buf = [0u8; 1600];
    let mut fds = [
        libc::pollfd {
            fd: socket.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        },
        libc::pollfd {
            fd: waker.fd.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        },
    ];
    let timeout = libc::timespec {
        tv_sec: 0,
        tv_nsec: 10_000_000,
    };
    while !stop.load(Ordering::Relaxed) {
        // Registered again each round: the waker is used up when it wakes.
        tx.replace_waker(&waker_handle);
        while let Some(frame) = tx.next_sendable_frame() {
            let sent = frame.send_blocking(|data| {
                socket.send(data).map_err(|_| ethercrab::error::Error::SendFrame)?;
                if let Some(c) = capture.as_mut() {
                    let _ = c.frame(pcap::unix_ns(), data);
                }
                Ok(data.len())
            });
            if sent.is_err() {
                // The link is down (or the socket refused): the frame stays queued and goes at
                // the next wake, rather than being tried again at once in a spin.
                counters.send_errors.fetch_add(1, Ordering::Relaxed);
                break;
            }
            counters.sent.fetch_add(1, Ordering::Relaxed);
        }
        for f in &mut fds {
            f.revents = 0;
        }
        // SAFETY: two valid pollfds; no signal mask change.
        let r = unsafe { libc::ppoll(fds.as_mut_ptr(), 2, &raw const timeout, std::ptr::null()) };
        if r <= 0 {
            continue;
        }
        if fds[1].revents & libc::POLLIN != 0 {
            let mut v = [0u8; 8];
            // SAFETY: an 8-byte read from the eventfd (non-blocking).
            unsafe { libc::read(waker.fd.as_raw_fd(), v.as_mut_ptr().cast(), 8) };
        }
        if fds[0].revents & libc::POLLIN != 0 {
            // Every frame waiting, without blocking.
            loop {
                match socket.recv(&mut buf, Duration::ZERO) {
                    Ok(Some(n)) => {
                        if let Some(c) = capture.as_mut() {
                            let _ = c.frame(pcap::unix_ns(), &buf[..n]);
                        }
                        match rx.receive_frame(&buf[..n]) {
                            Ok(ReceiveAction::Processed) => counters.received.fetch_add(1, Ordering::Relaxed),
                            Ok(_) => counters.ignored.fetch_add(1, Ordering::Relaxed),
                            Err(_) => counters.stray.fetch_add(1, Ordering::Relaxed),
                        };
                    }
                    Ok(None) => break,
                    Err(_) => {
                        counters.receive_errors.fetch_add(1, Ordering::Relaxed);
                        break;
                    }
                }
            }
        }
    }
}
