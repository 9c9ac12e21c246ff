//! The bus's send and receive, pumped in the thread that waits for the bus.
//!
//! ethercrab hands frames over through its `PduTx` and `PduRx`; its own `tx_rx_task` runs them
//! on a task of their own and ends for good on the first reply it cannot place (a duplicate,
//! or one that comes after its frame timed out: upstream issue #293), after which every
//! exchange times out. Here each wait for the bus ([`TxRx::run`], [`TxRx::run_until`]) drives
//! the exchange and the pump together in one thread: queued frames go out on the raw socket,
//! replies are handed back, and a reply that cannot be placed is counted stray and ignored.
//!
//! The wait itself is a `ppoll` on the socket and on an eventfd that the exchange's waker
//! writes (ethercrab's own timeouts fire on async-io's timer thread), so a reply wakes this
//! thread directly, without a reactor thread between. The waker and its eventfd are made once:
//! nothing here allocates per exchange.
//!
//! One thread, not two: a frame whose wait is given up at a deadline is released by
//! ethercrab, and a sender on another thread that claimed it a moment before marks it sent
//! afterwards (`SendableFrame::mark_sent` sets the state unconditionally), which takes the
//! frame's slot out of use for good. After 16 such races every exchange failed (seen on this
//! machine under `stress-ng --cpu 2`). In one thread a wait is only given up between polls,
//! never in the middle of a send.

use cdpr_ethercat::pcap::{self, Capture};
use cdpr_ethercat::socket::RawSocket;
use ethercrab::{PduRx, PduTx, ReceiveAction};
use std::future::Future;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::pin::pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::task::{Context, Poll, Wake, Waker};
use std::time::{Duration, Instant};

/// The exchange's waker: a flag for wakes from this thread, and an eventfd for the others'.
struct EventWaker {
    woken: AtomicBool,
    fd: OwnedFd,
}

impl Wake for EventWaker {
    fn wake(self: Arc<Self>) {
        self.wake_by_ref();
    }

    fn wake_by_ref(self: &Arc<Self>) {
        if !self.woken.swap(true, Ordering::AcqRel) {
            let one = 1u64.to_ne_bytes();
            // SAFETY: an 8-byte write to the eventfd this waker owns.
            unsafe { libc::write(self.fd.as_raw_fd(), one.as_ptr().cast(), 8) };
        }
    }
}

/// How long one wait for the socket or a wake lasts at most (a deadline is looked at after).
const WAIT: Duration = Duration::from_millis(1);

/// What the pump counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct TxRxCounts {
    pub sent: u64,
    pub received: u64,
    /// Replies ethercrab could not place (duplicates, late replies): counted, ignored.
    pub stray: u64,
    /// Frames on the interface that are not replies (others' traffic).
    pub ignored: u64,
    pub send_errors: u64,
    pub receive_errors: u64,
}

/// The socket, ethercrab's halves, the capture and the counts.
pub struct TxRx {
    socket: RawSocket,
    waker: Arc<EventWaker>,
    handle: Waker,
    tx: PduTx<'static>,
    rx: PduRx<'static>,
    capture: Option<Capture>,
    buf: Box<[u8; 1600]>,
    counts: TxRxCounts,
}

impl TxRx {
    /// The pump over `socket` with ethercrab's halves; every frame goes to `capture`.
    pub fn new(
        socket: RawSocket,
        tx: PduTx<'static>,
        rx: PduRx<'static>,
        capture: Option<Capture>,
    ) -> std::io::Result<Self> {
        // SAFETY: a plain eventfd(2) call; the descriptor is owned at once.
        let fd = unsafe { libc::eventfd(0, libc::EFD_NONBLOCK | libc::EFD_CLOEXEC) };
        if fd < 0 {
            return Err(std::io::Error::last_os_error());
        }
        let waker = Arc::new(EventWaker {
            woken: AtomicBool::new(false),
            // SAFETY: `fd` was just returned and is owned by nothing else.
            fd: unsafe { OwnedFd::from_raw_fd(fd) },
        });
        Ok(TxRx {
            handle: Waker::from(waker.clone()),
            waker,
            socket,
            tx,
            rx,
            capture,
            buf: Box::new([0; 1600]),
            counts: TxRxCounts::default(),
        })
    }

    pub fn counts(&self) -> TxRxCounts {
        self.counts
    }

    /// Drives `work` (ethercrab's) to its end, pumping frames meanwhile.
    pub fn run<F: Future>(&mut self, work: F) -> F::Output {
        match self.drive(work, None) {
            Some(v) => v,
            // Without a deadline the work only ends by its own output.
            None => unreachable!("no deadline"),
        }
    }

    /// [`TxRx::run`] until `deadline` at the latest (`None`: the work was given up, between
    /// two polls).
    pub fn run_until<F: Future>(&mut self, work: F, deadline: Instant) -> Option<F::Output> {
        self.drive(work, Some(deadline))
    }

    fn drive<F: Future>(&mut self, work: F, deadline: Option<Instant>) -> Option<F::Output> {
        let mut work = pin!(work);
        let handle = self.handle.clone();
        let mut cx = Context::from_waker(&handle);
        let mut first = true;
        loop {
            // The deadline before every poll but the first: a work polled after ethercrab's
            // own frame timeout (a thread stalled past it) would send its frame again, and a
            // work never polled would never be sent (a deadline passed while the thread was
            // off the CPU between making the work and its first poll).
            if !first && deadline.is_some_and(|d| Instant::now() >= d) {
                return None;
            }
            first = false;
            self.waker.woken.store(false, Ordering::Release);
            if let Poll::Ready(v) = work.as_mut().poll(&mut cx) {
                return Some(v);
            }
            // What the work queued goes out; what came back wakes it (the flag).
            if self.pump(&mut cx) || self.waker.woken.load(Ordering::Acquire) {
                continue;
            }
            let wait = match deadline {
                Some(d) => {
                    let now = Instant::now();
                    if now >= d {
                        return None;
                    }
                    (d - now).min(WAIT)
                }
                None => WAIT,
            };
            self.wait(wait);
        }
    }

    /// Sleeps until a frame comes, the waker is woken, or `wait` passes.
    fn wait(&mut self, wait: Duration) {
        let mut fds = [
            libc::pollfd {
                fd: self.socket.as_raw_fd(),
                events: libc::POLLIN,
                revents: 0,
            },
            libc::pollfd {
                fd: self.waker.fd.as_raw_fd(),
                events: libc::POLLIN,
                revents: 0,
            },
        ];
        let ts = libc::timespec {
            tv_sec: wait.as_secs() as libc::time_t,
            tv_nsec: libc::c_long::from(wait.subsec_nanos()),
        };
        // SAFETY: two valid pollfds; no signal mask change.
        unsafe { libc::ppoll(fds.as_mut_ptr(), 2, &raw const ts, std::ptr::null()) };
        if fds[1].revents & libc::POLLIN != 0 {
            let mut v = [0u8; 8];
            // SAFETY: an 8-byte read from the eventfd (non-blocking).
            unsafe { libc::read(self.waker.fd.as_raw_fd(), v.as_mut_ptr().cast(), 8) };
        }
    }

    /// Sends what ethercrab queued and hands back every reply waiting; whether a reply came.
    fn pump(&mut self, cx: &mut Context<'_>) -> bool {
        let mut any = false;
        self.tx.replace_waker(cx.waker());
        loop {
            while let Some(frame) = self.tx.next_sendable_frame() {
                let socket = &self.socket;
                let capture = &mut self.capture;
                let sent = frame.send_blocking(|data| {
                    socket.send(data).map_err(|_| ethercrab::error::Error::SendFrame)?;
                    if let Some(c) = capture.as_mut() {
                        let _ = c.frame(pcap::unix_ns(), data);
                    }
                    Ok(data.len())
                });
                if sent.is_err() {
                    // The link is down (or the socket refused): the frame stays queued and
                    // goes at the next wake, not again at once in a spin.
                    self.counts.send_errors += 1;
                    break;
                }
                self.counts.sent += 1;
            }
            let mut got = false;
            loop {
                match self.socket.try_recv(&mut self.buf[..]) {
                    Ok(Some(n)) => {
                        got = true;
                        if let Some(c) = self.capture.as_mut() {
                            let _ = c.frame(pcap::unix_ns(), &self.buf[..n]);
                        }
                        match self.rx.receive_frame(&self.buf[..n]) {
                            Ok(ReceiveAction::Processed) => self.counts.received += 1,
                            Ok(_) => self.counts.ignored += 1,
                            Err(_) => self.counts.stray += 1,
                        }
                    }
                    Ok(None) => break,
                    Err(_) => {
                        self.counts.receive_errors += 1;
                        break;
                    }
                }
            }
            if !got {
                break;
            }
            any = true;
        }
        any
    }

    /// Ends the pump: the capture, flushed, and its frames.
    pub fn finish(self) -> Option<std::io::Result<u64>> {
        self.capture.map(Capture::finish)
    }
}
