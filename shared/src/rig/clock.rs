//! CLOCK_MONOTONIC reads (vDSO: no system call) and absolute sleeps (`clock_nanosleep` with
//! `TIMER_ABSTIME`, which does not drift the way a relative sleep in a loop does).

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
}
