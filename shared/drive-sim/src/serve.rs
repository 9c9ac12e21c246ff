//! The segment on a raw socket: `drives-sim-proc`'s loop. Each frame that arrives is answered
//! in place and sent back (twice, late or not at all when an injection says so); in real
//! time, a bus quiet for more than [`QUIET_PERIODS`] periods after the run began (a link
//! lost, a bridge stopped) lets the drives and the plant run on by themselves, one step per
//! period, as real drives and a real platform do. (A shorter gap is the bridge's own lateness,
//! which plant-proc's simulation does not step through either.)

use crate::segment::Segment;
use cdpr_ethercat::pcap::{self, Capture};
use cdpr_ethercat::socket::{RawSocket, SocketError};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Periods without a frame after which the drives run on by themselves.
pub const QUIET_PERIODS: u32 = 10;

/// How the plant keeps time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pace {
    /// One step per process-data frame, and on by itself when frames stop.
    RealTime,
    /// One step per process-data frame only (lockstep runs); the drives' clock is the
    /// plant's (steps times the period), so their watchdog never trips on a late frame.
    Frames,
}

/// Counts of what went over the socket.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct ServeBooks {
    pub frames_in: u64,
    pub replies_out: u64,
    pub duplicated: u64,
    pub late: u64,
    pub dropped: u64,
    pub malformed: u64,
    /// Steps the plant ran without a frame.
    pub idle_steps: u64,
    pub send_errors: u64,
}

/// Serves the segment on `socket` until `stop`; writes every frame in and out to `capture`.
pub fn serve(
    segment: &mut Segment,
    socket: &RawSocket,
    pace: Pace,
    period_s: f64,
    mut capture: Option<Capture>,
    stop: &AtomicBool,
) -> Result<(ServeBooks, Option<Capture>), SocketError> {
    let mut books = ServeBooks::default();
    let mut buf = [0u8; 1600];
    let mut held: Option<(Instant, [u8; 1600], usize)> = None;
    let period = Duration::from_secs_f64(period_s);
    let start = Instant::now();
    let mut last_step = start;
    let mut steps_seen = 0u64;
    let mut alone = false;
    let io = |what, source| SocketError::Io {
        interface: socket.interface().to_string(),
        what,
        source,
    };
    while !stop.load(Ordering::Relaxed) {
        let wait = match &held {
            Some((due, ..)) => due.saturating_duration_since(Instant::now()).min(period),
            None => period,
        };
        if let Some(n) = socket.recv(&mut buf, wait).map_err(|e| io("recv", e))? {
            books.frames_in += 1;
            let now = Instant::now();
            // The drives' clock (their sync-manager watchdog): the wall clock in real time,
            // the plant's own in lockstep, where the bus's pace is the only time there is (a
            // bridge kept waiting by a loaded machine is not a lost link).
            let now_ns = match pace {
                Pace::RealTime => now.duration_since(start).as_nanos() as u64,
                Pace::Frames => (segment.t_s() * 1e9) as u64,
            };
            if let Some(c) = capture.as_mut() {
                let _ = c.frame(pcap::unix_ns(), &buf[..n]);
            }
            match segment.answer(&mut buf[..n], now_ns) {
                Err(_) => books.malformed += 1,
                Ok(a) if a.drop => books.dropped += 1,
                Ok(a) if a.late_s > 0.0 => {
                    if let Some((_, f, len)) = held.take() {
                        send(socket, &f[..len], &mut books, capture.as_mut());
                    }
                    books.late += 1;
                    held = Some((now + Duration::from_secs_f64(a.late_s), buf, n));
                }
                Ok(a) => {
                    send(socket, &buf[..n], &mut books, capture.as_mut());
                    if a.duplicate {
                        books.duplicated += 1;
                        send(socket, &buf[..n], &mut books, capture.as_mut());
                    }
                }
            }
        }
        let now = Instant::now();
        if held.as_ref().is_some_and(|(due, ..)| now >= *due)
            && let Some((_, f, len)) = held.take()
        {
            send(socket, &f[..len], &mut books, capture.as_mut());
        }
        if segment.books.steps != steps_seen {
            // A frame stepped the plant: the bus leads again.
            steps_seen = segment.books.steps;
            last_step = now;
            alone = false;
        }
        if pace == Pace::RealTime && segment.books.process_frames > 0 {
            // Quiet too long: every period since the last step is run, and on from there
            // until a frame comes.
            alone |= now.duration_since(last_step) > QUIET_PERIODS * period;
            while alone && now.duration_since(last_step) >= period {
                last_step += period;
                segment.idle(now.duration_since(start).as_nanos() as u64);
                books.idle_steps += 1;
                steps_seen = segment.books.steps;
            }
        }
    }
    Ok((books, capture))
}

fn send(socket: &RawSocket, frame: &[u8], books: &mut ServeBooks, capture: Option<&mut Capture>) {
    match socket.send(frame) {
        Ok(()) => {
            books.replies_out += 1;
            if let Some(c) = capture {
                let _ = c.frame(pcap::unix_ns(), frame);
            }
        }
        Err(_) => books.send_errors += 1,
    }
}

/// A bare echo on `socket` until `stop`: every EtherCAT frame straight back with the source
/// address's U/L bit set and nothing else done (the benchmark's raw-socket ping-pong, against
/// which the emulated drives' and ethercrab's own costs show).
pub fn echo(socket: &RawSocket, stop: &AtomicBool) -> Result<u64, SocketError> {
    let mut buf = [0u8; 1600];
    let mut n_frames = 0;
    while !stop.load(Ordering::Relaxed) {
        let got = socket
            .recv(&mut buf, Duration::from_millis(10))
            .map_err(|source| SocketError::Io {
                interface: socket.interface().to_string(),
                what: "recv",
                source,
            })?;
        if let Some(n) = got.filter(|&n| n > 6) {
            buf[6] |= 0x02;
            if socket.send(&buf[..n]).is_ok() {
                n_frames += 1;
            }
        }
    }
    Ok(n_frames)
}
