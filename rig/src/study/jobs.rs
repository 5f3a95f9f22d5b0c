//! Runs on the machine's cores: each closed loop is deterministic, so the results come back in
//! the jobs' order and do not depend on how many ran at once.

/// Runs `f` on every job on all cores (one job per thread at a time) and returns the results in
/// the jobs' order: each run is deterministic, so the result does not depend on the machine.
pub fn on_all_cores<J: Sync, R: Send>(jobs: &[J], f: impl Fn(&J) -> R + Sync) -> Vec<R> {
    on_cores(jobs, 0, f)
}

/// [`on_all_cores`] on at most `threads` threads (0: one per core).
pub fn on_cores<J: Sync, R: Send>(jobs: &[J], threads: usize, f: impl Fn(&J) -> R + Sync) -> Vec<R> {
    on_cores_staged(jobs, threads, f, |r| r)
}

/// [`on_cores`] for jobs of two stages: `first` on every job, `second` on each first result,
/// on at most `threads` threads (0: one per core). A free thread takes a first stage while any
/// is left, else a finished one's second stage, so no thread idles while another has two
/// stages of work queued. The results come back in the jobs' order.
pub fn on_cores_staged<J: Sync, M: Send, R: Send>(
    jobs: &[J],
    threads: usize,
    first: impl Fn(&J) -> M + Sync,
    second: impl Fn(M) -> R + Sync,
) -> Vec<R> {
    use std::sync::{Condvar, Mutex, PoisonError};
    struct Queue<M> {
        next: usize,
        running: usize,
        ready: Vec<(usize, M)>,
    }
    enum Task<M> {
        First(usize),
        Second(usize, M),
        Done,
    }
    /// Counts a first stage finished even when it panics, so the other threads never wait on
    /// it (the panic is re-raised at the join).
    struct Running<'a, M>(&'a Mutex<Queue<M>>, &'a Condvar);
    impl<M> Drop for Running<'_, M> {
        fn drop(&mut self) {
            self.0.lock().unwrap_or_else(PoisonError::into_inner).running -= 1;
            self.1.notify_all();
        }
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = if threads == 0 { cores } else { threads }.min(jobs.len()).max(1);
    let queue = Mutex::new(Queue { next: 0, running: 0, ready: Vec::new() });
    let cv = Condvar::new();
    let mut all: Vec<(usize, R)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let task = {
                            let mut q = queue.lock().unwrap_or_else(PoisonError::into_inner);
                            loop {
                                if q.next < jobs.len() {
                                    q.next += 1;
                                    q.running += 1;
                                    break Task::First(q.next - 1);
                                }
                                if let Some((k, m)) = q.ready.pop() {
                                    break Task::Second(k, m);
                                }
                                if q.running == 0 {
                                    break Task::Done;
                                }
                                q = cv.wait(q).unwrap_or_else(PoisonError::into_inner);
                            }
                        };
                        match task {
                            Task::First(k) => {
                                let running = Running(&queue, &cv);
                                let m = first(&jobs[k]);
                                queue.lock().unwrap_or_else(PoisonError::into_inner).ready.push((k, m));
                                drop(running);
                            }
                            Task::Second(k, m) => mine.push((k, second(m))),
                            Task::Done => break,
                        }
                    }
                    mine
                })
            })
            .collect();
        workers.into_iter().flat_map(|w| w.join().unwrap_or_else(|e| std::panic::resume_unwind(e))).collect()
    });
    all.sort_by_key(|(k, _)| *k);
    all.into_iter().map(|(_, r)| r).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both stages of every job, in the jobs' order, whatever the threads.
    #[test]
    fn staged_jobs_come_back_in_order() {
        let jobs: Vec<u64> = (0..9).collect();
        for threads in [0, 1, 2, 5, 20] {
            let out = on_cores_staged(&jobs, threads, |&j| j * 10, |m| m + 1);
            assert_eq!(out, (0..9).map(|j| j * 10 + 1).collect::<Vec<_>>(), "{threads} threads");
        }
        assert!(on_cores_staged(&[] as &[u64], 2, |&j| j, |m| m).is_empty());
    }

    /// A first stage that panics ends the call with its panic; the other threads do not wait
    /// for it forever.
    #[test]
    fn a_panicking_stage_does_not_hang_the_others() {
        let jobs: Vec<u64> = (0..6).collect();
        let r = std::panic::catch_unwind(|| {
            on_cores_staged(&jobs, 3, |&j| if j == 2 { panic!("job 2") } else { j }, |m| m)
        });
        assert!(r.is_err());
    }
}
