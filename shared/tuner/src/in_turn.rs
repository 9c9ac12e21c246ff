//! Lane groups taken in turn: the current rayon pool's threads each take the next group as
//! they come free.
//!
//! A batch's groups come longest-lived first ([`crate::lane_order`]) and an iteration of the
//! optimiser waits for its last group. Split in halves, as rayon splits a slice, one thread
//! gets the long groups and the other the short ones, and the batch ends on a long group
//! still running on one thread while the other has run out of work; taken in turn, the last
//! groups to start are the short ones (CHANGELOG.md's lab notebook, "Groups in turn", measures it).

use std::sync::OnceLock;
use std::sync::atomic::{AtomicUsize, Ordering};

/// `f(0)`, ..., `f(n - 1)` on the current rayon pool, started in that order, each by the
/// first thread free; the results in index order (so they do not depend on the threads).
///
/// One taker per thread of the pool, spawned in a scope rather than broadcast: a thread busy
/// elsewhere (in another parallel loop of the same pool) is not waited for, the free ones
/// take its share.
pub fn run_in_turn<T: Send + Sync>(n: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let next = AtomicUsize::new(0);
    let slots: Vec<OnceLock<T>> = (0..n).map(|_| OnceLock::new()).collect();
    let take = || {
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some(slot) = slots.get(i) else {
                break;
            };
            // Each index is taken once, so its slot is empty.
            let _ = slot.set(f(i));
        }
    };
    rayon::scope(|s| {
        for _ in 0..rayon::current_num_threads().min(n) {
            s.spawn(|_| take());
        }
    });
    slots
        .into_iter()
        .map(|slot| slot.into_inner().expect("every index below n was taken and run"))
        .collect()
}

/// `f(g, chunk)` for the `width`-long chunks of `items` (the last may be shorter; `g` counts
/// them), run as [`run_in_turn`] runs them; their results one after the other.
pub fn chunks_in_turn<I: Sync, R: Send + Sync>(
    items: &[I],
    width: usize,
    f: impl Fn(usize, &[I]) -> Vec<R> + Sync,
) -> Vec<R> {
    let chunks: Vec<&[I]> = items.chunks(width.max(1)).collect();
    run_in_turn(chunks.len(), |g| f(g, chunks[g]))
        .into_iter()
        .flatten()
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    fn pool(threads: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool")
    }

    #[test]
    fn every_index_runs_once_and_the_results_come_in_index_order() {
        for threads in [1, 2, 3] {
            let started = Mutex::new(Vec::new());
            let out = pool(threads).install(|| {
                run_in_turn(40, |i| {
                    started.lock().expect("lock").push(i);
                    // Uneven work, so that the threads overtake one another.
                    std::thread::sleep(std::time::Duration::from_micros(((i * 7) % 5) as u64 * 200));
                    i * i
                })
            });
            assert_eq!(out, (0..40).map(|i| i * i).collect::<Vec<_>>(), "{threads} threads");
            let mut started = started.into_inner().expect("lock");
            started.sort_unstable();
            assert_eq!(
                started,
                (0..40).collect::<Vec<_>>(),
                "{threads} threads: each index once"
            );
        }
    }

    #[test]
    fn while_one_thread_is_busy_the_other_takes_the_rest_in_order() {
        // Index 0 runs until every other index has run, so on two threads the other one runs
        // them all, in turn: 1, 2, ... (split in halves, as rayon splits a slice, it would
        // start on the second half and steal the first half's pieces after).
        let ran = Mutex::new(Vec::new());
        let n = 12;
        let out = pool(2).install(|| {
            run_in_turn(n, |i| {
                if i == 0 {
                    let since = std::time::Instant::now();
                    while ran.lock().expect("lock").len() < n - 1 {
                        assert!(since.elapsed().as_secs() < 20, "the other thread did not take the rest");
                        std::thread::yield_now();
                    }
                } else {
                    ran.lock().expect("lock").push(i);
                }
                i
            })
        });
        assert_eq!(out, (0..n).collect::<Vec<_>>());
        assert_eq!(ran.into_inner().expect("lock"), (1..n).collect::<Vec<_>>());
    }

    #[test]
    fn a_thread_busy_in_another_loop_of_the_pool_is_not_waited_for() {
        // One thread spins until the turn, started beside it on the same pool, has run: the
        // other thread must run all of it (a broadcast would wait for the spinning thread).
        let done = std::sync::atomic::AtomicBool::new(false);
        let (saw_it, out) = pool(2).install(|| {
            rayon::join(
                || {
                    let since = std::time::Instant::now();
                    while !done.load(Ordering::Acquire) && since.elapsed().as_secs() < 10 {
                        std::thread::yield_now();
                    }
                    done.load(Ordering::Acquire)
                },
                || {
                    let out = run_in_turn(6, |i| i * 2);
                    done.store(true, Ordering::Release);
                    out
                },
            )
        });
        assert!(saw_it, "the turn waited for the busy thread");
        assert_eq!(out, vec![0, 2, 4, 6, 8, 10]);
    }

    #[test]
    fn no_work_gives_no_results() {
        assert!(pool(2).install(|| run_in_turn(0, |i| i)).is_empty());
    }

    #[test]
    fn chunks_come_back_in_the_items_order_with_their_counts() {
        let items: Vec<u32> = (0..10).collect();
        let out = pool(2).install(|| chunks_in_turn(&items, 4, |g, chunk| chunk.iter().map(|&x| (g, x)).collect()));
        let want: Vec<(usize, u32)> = (0..10).map(|x| (x as usize / 4, x)).collect();
        assert_eq!(out, want);
    }
}
