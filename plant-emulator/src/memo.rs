//! The one bounded memo of the process: values that are pure functions of their key and costly
//! to make, shared by the runs of one `rig sim` or `rig study` — generated tracks, FFT plans,
//! ETD2RK's matrices.

use std::sync::Mutex;

/// The value kept in `list` for `key`, or `make()` kept there in place of the oldest of the
/// last `bound`. `make` runs outside the lock, so another thread's other key need not wait; two
/// threads making the same new key at once both make it, equal bit for bit. A poisoned lock only
/// means another run panicked while holding it; the list is always whole (each change is one
/// push or remove), so it is used on.
pub(crate) fn kept<K: PartialEq, V: Clone>(
    list: &Mutex<Vec<(K, V)>>,
    key: K,
    bound: usize,
    make: impl FnOnce() -> V,
) -> V {
    let lock = || list.lock().unwrap_or_else(|p| p.into_inner());
    if let Some((_, v)) = lock().iter().find(|(k, _)| *k == key) {
        return v.clone();
    }
    let v = make();
    let mut kept = lock();
    if !kept.iter().any(|(k, _)| *k == key) {
        if kept.len() >= bound.max(1) {
            kept.remove(0);
        }
        kept.push((key, v.clone()));
    }
    v
}
