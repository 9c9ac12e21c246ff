//! Optional real-time settings for a process: CPU pinning, SCHED_FIFO and locked memory.
//! Where the system refuses one, the caller gets a warning and the run goes on.

/// Applies what is asked (`cpu < 0`: no pinning, `fifo_priority == 0`: normal scheduling) and
/// returns one warning per setting the system refused.
pub fn apply(cpu: i32, fifo_priority: i32, lock_memory: bool) -> Vec<String> {
    let mut warnings = Vec::new();
    // Linux lets a normal task's timers fire up to 50 us late (timer slack) to batch wake-ups;
    // a loop clock wants its deadline, so ask for 1 ns. (SCHED_FIFO tasks have no slack.)
    // SAFETY: plain system call with integer arguments.
    if unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong) } != 0 {
        warnings.push(format!(
            "cannot reduce the timer slack: {}",
            std::io::Error::last_os_error()
        ));
    }
    if cpu >= 0 {
        // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET bounds-checks the index.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu as usize, &mut set);
            if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
                warnings.push(format!("cannot pin to CPU {cpu}: {}", std::io::Error::last_os_error()));
            }
        }
    }
    if fifo_priority > 0 {
        let param = libc::sched_param {
            sched_priority: fifo_priority,
        };
        // SAFETY: `param` is a valid sched_param for the calling process.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
            warnings.push(format!(
                "cannot set SCHED_FIFO priority {fifo_priority}: {}",
                std::io::Error::last_os_error()
            ));
        }
    }
    if lock_memory {
        // SAFETY: plain system call with flag arguments.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
            warnings.push(format!("cannot lock memory: {}", std::io::Error::last_os_error()));
        }
    }
    warnings
}

/// Makes the calling thread a background one (a helper thread of a pinned, SCHED_FIFO loop
/// inherits both): SCHED_IDLE, so that it runs only when the loops leave a CPU free and any
/// of them preempts it at once, on any CPU. What the system refuses is left as it is.
pub fn background_thread() {
    let _ = unpinned_thread(libc::SCHED_IDLE);
}

/// Makes the calling thread an ordinary one (SCHED_OTHER, on any CPU), whatever the thread
/// that started it had (leaving SCHED_FIFO is always allowed; leaving SCHED_IDLE needs
/// privileges): for a helper that must run within a few ms on a busy machine, and does
/// little. The error is the system's refusal of the policy.
pub fn ordinary_thread() -> std::io::Result<()> {
    unpinned_thread(libc::SCHED_OTHER)
}

fn unpinned_thread(policy: libc::c_int) -> std::io::Result<()> {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: plain system calls on the calling thread (tid 0) with valid arguments; a zeroed
    // cpu_set_t is a valid empty set and CPU_SET bounds-checks the index.
    unsafe {
        let refused = (libc::sched_setscheduler(0, policy, &param) != 0).then(std::io::Error::last_os_error);
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        let cpus = libc::sysconf(libc::_SC_NPROCESSORS_ONLN).max(1) as usize;
        for cpu in 0..cpus.min(libc::CPU_SETSIZE as usize) {
            libc::CPU_SET(cpu, &mut set);
        }
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
        refused.map_or(Ok(()), Err)
    }
}
