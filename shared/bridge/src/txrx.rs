//! The bus's send and receive, pumped in the thread that waits for the bus.
//!
//! ethercrab hands frames over through its `PduTx` and `PduRx`; its own `tx_rx_task` runs them
//! on a task of their own and ends for good on the first reply it cannot place (a duplicate,
//! or one that comes after its frame timed out: upstream issue #293), after which every
//! exchange times out. Here each wait for the bus ([`TxRx::run`], [`TxRx::run_until`]) drives
//! the exchange and the pump together in one thread: queued frames go out on the raw socket,
//! replies are handed back, and a reply that cannot be placed is counted stray and ignored.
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
use std::pin::pin;
use std::task::{Context, Poll};
use std::time::Instant;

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
    socket: async_io::Async<RawSocket>,
    tx: PduTx<'static>,
    rx: PduRx<'static>,
    capture: Option<Capture>,
    buf: Box<[u8; 1600]>,
    counts: TxRxCounts,
}

impl TxRx {
    /// The pump over `socket` (made non-blocking) with ethercrab's halves; every frame goes to
    /// `capture`.
    pub fn new(
        socket: RawSocket,
        tx: PduTx<'static>,
        rx: PduRx<'static>,
        capture: Option<Capture>,
    ) -> std::io::Result<Self> {
        Ok(TxRx {
            socket: async_io::Async::new(socket)?,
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
        let mut work = pin!(work);
        async_io::block_on(std::future::poll_fn(|cx| {
            if let Poll::Ready(v) = work.as_mut().poll(cx) {
                return Poll::Ready(v);
            }
            self.pump(cx);
            // What the pump handed back may have finished the work.
            work.as_mut().poll(cx)
        }))
    }

    /// [`TxRx::run`] until `deadline` at the latest (`None`: the work was given up, between
    /// two polls).
    pub fn run_until<F: Future>(&mut self, work: F, deadline: Instant) -> Option<F::Output> {
        let timer = async_io::Timer::at(deadline);
        self.run(futures_lite::future::or(async { Some(work.await) }, async {
            timer.await;
            None
        }))
    }

    /// Sends what ethercrab queued, hands back every reply waiting, and asks to be woken when
    /// more comes (a queued frame wakes through ethercrab's waker, a reply through the socket).
    fn pump(&mut self, cx: &mut Context<'_>) {
        self.tx.replace_waker(cx.waker());
        loop {
            while let Some(frame) = self.tx.next_sendable_frame() {
                let socket = self.socket.get_ref();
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
                match self.socket.get_ref().try_recv(&mut self.buf[..]) {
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
        }
        if self.socket.poll_readable(cx).is_ready() {
            cx.waker().wake_by_ref();
        }
    }

    /// Ends the pump: the capture, flushed, and its frames.
    pub fn finish(self) -> Option<std::io::Result<u64>> {
        self.capture.map(Capture::finish)
    }
}
