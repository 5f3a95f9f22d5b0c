//! The one bounded memo of the process: values that are pure functions of their key and costly
//! to make, shared by the runs of one `rig sim` or `rig study` — generated tracks, FFT plans,
//! ETD2RK's matrices.

use std::sync::{Arc, Mutex, OnceLock};

/// The last values made, by key; an entry's cell is empty while its value is being made.
pub(crate) struct Kept<K, V>(Mutex<Vec<(K, Arc<OnceLock<V>>)>>);

impl<K: PartialEq, V: Clone> Kept<K, V> {
    /// An empty memo (for a `static`).
    pub(crate) const fn new() -> Self {
        Self(Mutex::new(Vec::new()))
    }

    /// The value kept for `key`, or `make()` kept in place of the oldest of the last `bound`.
    ///
    /// `make` runs outside the list's lock, so a thread asking for another key never waits for
    /// it; a thread asking for the same key waits for the one making it and takes its value
    /// (`rig sim`'s first two runs start together on the same track, and both used to generate
    /// it). If `make` panics, the cell stays empty and the next caller makes the value. A
    /// poisoned lock only means another run panicked while holding it; the list is always whole
    /// (each change is one push or remove), so it is used on.
    pub(crate) fn get(&self, key: K, bound: usize, make: impl FnOnce() -> V) -> V {
        let cell = {
            let mut kept = self.0.lock().unwrap_or_else(|p| p.into_inner());
            match kept.iter().find(|(k, _)| *k == key) {
                Some((_, cell)) => cell.clone(),
                None => {
                    if kept.len() >= bound.max(1) {
                        kept.remove(0);
                    }
                    let cell = Arc::new(OnceLock::new());
                    kept.push((key, cell.clone()));
                    cell
                }
            }
        };
        cell.get_or_init(make).clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// Threads asking for one new key at once make it once and all get it; another key is made
    /// on its own; the oldest key goes when the bound is reached.
    #[test]
    fn a_key_is_made_once_by_threads_asking_together() {
        static KEPT: Kept<u32, Arc<u64>> = Kept::new();
        let made = AtomicUsize::new(0);
        let make = |v: u64| {
            made.fetch_add(1, Ordering::SeqCst);
            std::thread::sleep(std::time::Duration::from_millis(50));
            Arc::new(v)
        };
        let got: Vec<u64> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..4).map(|_| s.spawn(|| *KEPT.get(7, 2, || make(70)))).collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        assert_eq!(got, [70; 4]);
        assert_eq!(made.load(Ordering::SeqCst), 1, "made once for four threads");
        assert_eq!(*KEPT.get(8, 2, || make(80)), 80);
        assert_eq!(*KEPT.get(7, 2, || make(0)), 70, "kept");
        assert_eq!(made.load(Ordering::SeqCst), 2);
        assert_eq!(*KEPT.get(9, 2, || make(90)), 90);
        assert_eq!(*KEPT.get(7, 2, || make(71)), 71, "the oldest went at the bound of two");
    }

    /// A `make` that panics leaves no value behind: the next caller makes it.
    #[test]
    fn a_panicking_make_is_retried() {
        static KEPT: Kept<u32, u32> = Kept::new();
        let r = std::panic::catch_unwind(|| KEPT.get(1, 4, || panic!("make failed")));
        assert!(r.is_err());
        assert_eq!(KEPT.get(1, 4, || 11), 11);
    }
}
