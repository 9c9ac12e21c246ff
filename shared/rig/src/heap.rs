//! What a process holds on its heap, counted: a global allocator over the system's that keeps
//! the live bytes in one atomic (the 1 kHz path allocates nothing, so it costs that path
//! nothing), and a watcher thread that writes them with the resident memory to a CSV file
//! every few seconds (`--heap-log FILE`), off the loop. A soak reads the files: the heap at
//! minute 60 must be the heap at minute 1.
//!
//! The watcher looks every 50 ms and writes the least and the most it saw in each period: the
//! least is what the process keeps (what grows when something leaks or piles up), the most adds
//! what comes and goes (the interval log's compressor, a report being written). A single look
//! every 10 s would catch a 10-s writer's buffers at random, in step with it.

use std::alloc::{GlobalAlloc, Layout, System};
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

static LIVE: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Bytes this thread allocated less those it freed (a test's own measure, whatever other
    /// threads do meanwhile). Const-initialised and without a destructor: touching it never
    /// allocates.
    static THREAD_NET: std::cell::Cell<isize> = const { std::cell::Cell::new(0) };
}

fn count(added: usize, freed: usize) {
    if added > 0 {
        LIVE.fetch_add(added, Ordering::Relaxed);
    }
    if freed > 0 {
        LIVE.fetch_sub(freed, Ordering::Relaxed);
    }
    let _ = THREAD_NET.try_with(|n| n.set(n.get() + added as isize - freed as isize));
}

/// The system's allocator, counting the bytes it holds for the process.
pub struct Counting;

// SAFETY: every call goes to `System` unchanged; only the count is added.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: the caller's contract, passed on.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            count(layout.size(), 0);
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: the caller's contract, passed on.
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            count(layout.size(), 0);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller's contract, passed on.
        unsafe { System.dealloc(ptr, layout) };
        count(0, layout.size());
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: the caller's contract, passed on.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            count(new_size, layout.size());
        }
        p
    }
}

/// Bytes the process holds on its heap now (0 in a process whose allocator is not
/// [`Counting`]).
pub fn live_bytes() -> usize {
    LIVE.load(Ordering::Relaxed)
}

/// Bytes the calling thread allocated less those it freed, since it started (0 in a process
/// whose allocator is not [`Counting`]): what a piece of code run on this thread keeps.
pub fn thread_net_bytes() -> isize {
    THREAD_NET.try_with(std::cell::Cell::get).unwrap_or(0)
}

/// Resident memory of this process, KiB (`VmRSS` of /proc/self/status).
pub fn rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// Seconds between the watcher's lines.
pub const EVERY_S: u64 = 10;

/// How often the watcher looks at the heap.
const LOOK_MS: u64 = 50;

/// Writes `t_s,heap_bytes,heap_max_bytes,rss_kib` to `path` now and every [`EVERY_S`] seconds
/// (the least and the most of the heap since the last line), on a thread of its own, for the
/// life of the process. A file that cannot be created is said once.
pub fn watch(process: &'static str, path: PathBuf) {
    let started = Instant::now();
    let spawned = std::thread::Builder::new().name("heap-log".into()).spawn(move || {
        let mut file = match std::fs::File::create(&path) {
            Ok(f) => f,
            Err(e) => {
                eprintln!("{process}: cannot write the heap log {}: {e}", path.display());
                return;
            }
        };
        let _ = writeln!(file, "t_s,heap_bytes,heap_max_bytes,rss_kib");
        let looks = EVERY_S * 1000 / LOOK_MS;
        let mut first = true;
        loop {
            let (mut least, mut most) = (live_bytes(), live_bytes());
            for _ in 0..if first { 1 } else { looks } {
                std::thread::sleep(Duration::from_millis(LOOK_MS));
                let now = live_bytes();
                (least, most) = (least.min(now), most.max(now));
            }
            first = false;
            let rss = rss_kib().map_or_else(String::new, |k| k.to_string());
            let t = started.elapsed().as_secs_f64();
            // One write per line: a process that exits meanwhile leaves whole lines.
            let _ = file.write_all(format!("{t:.1},{least},{most},{rss}\n").as_bytes());
        }
    });
    if let Err(e) = spawned {
        eprintln!("{process}: cannot start the heap log's thread: {e}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_resident_memory_of_this_process_is_read() {
        assert!(rss_kib().is_some_and(|k| k > 100), "{:?}", rss_kib());
    }
}
