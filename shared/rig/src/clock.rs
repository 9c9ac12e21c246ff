//! CLOCK_MONOTONIC reads (vDSO: no system call) and absolute sleeps (`clock_nanosleep` with
//! `TIMER_ABSTIME`, which does not drift the way a relative sleep in a loop does), and a wait
//! for a file descriptor with a deadline to the microsecond (`ppoll`, a high-resolution timer).
//!
//! Why not iceoryx2's `Listener::timed_wait`: on Linux it is a `recvfrom` under `SO_RCVTIMEO`,
//! which the kernel rounds up to whole jiffies (4 ms at `CONFIG_HZ=250`), and it costs five
//! system calls. A plant that waited 150 us for a tension that did not come slept 4-10 ms.

/// Nanoseconds on CLOCK_MONOTONIC.
#[inline]
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid out-pointer; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until CLOCK_MONOTONIC reads `deadline_ns` (returns at once if it has passed).
#[inline]
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; the remainder pointer may be null with TIMER_ABSTIME.
        let rc =
            unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, std::ptr::null_mut()) };
        if rc != libc::EINTR {
            return;
        }
    }
}

/// Busy-waits (no system call: the clock is read through the vDSO) until CLOCK_MONOTONIC reads
/// `deadline_ns`.
#[inline]
pub fn spin_until_ns(deadline_ns: u64) {
    while monotonic_ns() < deadline_ns {
        std::hint::spin_loop();
    }
}

/// Sleeps until `spin_ns` before `deadline_ns`, then busy-waits for the rest: the kernel's
/// timer wake-up lateness (several hundred microseconds on a VM) is absorbed by the spin
/// as long as it stays below `spin_ns`. Returns when the sleep itself woke, so the kernel's
/// lateness can still be measured.
#[inline]
pub fn wait_until_ns(deadline_ns: u64, spin_ns: u64) -> u64 {
    sleep_until_ns(deadline_ns.saturating_sub(spin_ns));
    let woke = monotonic_ns();
    spin_until_ns(deadline_ns);
    woke
}

/// Waits until `fd` is readable or CLOCK_MONOTONIC reads `deadline_ns`, whichever comes first
/// (one `ppoll`; returns at once if the deadline has passed). True if `fd` is readable.
#[inline]
pub fn wait_readable_until_ns(fd: i32, deadline_ns: u64) -> bool {
    let mut pfd = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    loop {
        let left = deadline_ns.saturating_sub(monotonic_ns());
        let ts = libc::timespec {
            tv_sec: (left / 1_000_000_000) as libc::time_t,
            tv_nsec: (left % 1_000_000_000) as libc::c_long,
        };
        // SAFETY: one valid pollfd, a valid timespec, no signal mask.
        let rc = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
        if rc >= 0 {
            return rc > 0 && pfd.revents & libc::POLLIN != 0;
        }
        if std::io::Error::last_os_error().raw_os_error() != Some(libc::EINTR) {
            return false;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_absolute_sleep_does_not_return_early() {
        let start = monotonic_ns();
        let deadline = start + 2_000_000;
        sleep_until_ns(deadline);
        assert!(monotonic_ns() >= deadline);
    }

    #[test]
    fn a_hybrid_wait_returns_at_the_deadline_not_at_the_early_wake_up() {
        let start = monotonic_ns();
        let deadline = start + 3_000_000;
        let woke = wait_until_ns(deadline, 1_000_000);
        assert!(woke >= deadline - 1_000_000, "the sleep part ended early");
        assert!(monotonic_ns() >= deadline);
    }

    #[test]
    fn a_past_deadline_returns_at_once_and_the_clock_moves_forward() {
        let a = monotonic_ns();
        sleep_until_ns(a.saturating_sub(1_000_000));
        assert!(monotonic_ns() >= a);
    }

    fn pipe() -> (i32, i32) {
        let mut fds = [0i32; 2];
        // SAFETY: `fds` has room for the two descriptors.
        assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0);
        (fds[0], fds[1])
    }

    #[test]
    fn a_wait_for_a_quiet_descriptor_returns_false_at_its_deadline_not_before() {
        let (r, w) = pipe();
        let start = monotonic_ns();
        assert!(!wait_readable_until_ns(r, start + 200_000));
        assert!(monotonic_ns() >= start + 200_000, "returned before its deadline");
        // SAFETY: both ends are ours and open.
        unsafe { (libc::close(r), libc::close(w)) };
    }

    #[test]
    fn a_readable_descriptor_returns_at_once() {
        let (r, w) = pipe();
        // SAFETY: a one-byte write from a valid buffer to our pipe.
        assert_eq!(unsafe { libc::write(w, [1u8].as_ptr().cast(), 1) }, 1);
        assert!(wait_readable_until_ns(r, monotonic_ns() + 10_000_000_000));
        // SAFETY: both ends are ours and open.
        unsafe { (libc::close(r), libc::close(w)) };
    }
}
