//! A deadline that moves often and fires rarely, on one tokio timer.
//!
//! The daemon's silence guard moves its deadline later on every frame, and the emulator's
//! lockstep wait sets a new one every tick; both almost never fire. Registering a new
//! `sleep_until` each time cost a lock and a wake of the runtime's timer driver per frame — a
//! tenth of a lockstep run's cycles. A [`Deadline`] keeps one timer and touches it only when it
//! must: when the deadline moves *earlier* than the timer ([`Deadline::set`]), and when the timer
//! fires *before* the deadline, which then re-arms it ([`Deadline::reached`]). It allocates once,
//! when it is made.

use std::pin::Pin;

use tokio::time::{Instant, Sleep};

/// One moving deadline on one timer. Cancel-safe: dropping a [`Deadline::reached`] future (a
/// `select!` branch that lost) leaves the deadline and the timer as they were.
#[derive(Debug)]
pub struct Deadline {
    at: Instant,
    timer: Pin<Box<Sleep>>,
}

impl Deadline {
    /// A deadline at `at`.
    pub fn new(at: Instant) -> Self {
        Self { at, timer: Box::pin(tokio::time::sleep_until(at)) }
    }

    /// Moves the deadline to `at`, later or earlier. Later costs nothing now (the timer fires at
    /// the old instant and re-arms itself); earlier re-arms the timer at once.
    pub fn set(&mut self, at: Instant) {
        self.at = at;
        if at < self.timer.deadline() {
            self.timer.as_mut().reset(at);
        }
    }

    /// The deadline.
    pub fn at(&self) -> Instant {
        self.at
    }

    /// Whether the deadline has passed (now, by tokio's clock).
    pub fn passed(&self) -> bool {
        Instant::now() >= self.at
    }

    /// Resolves when the deadline has passed. It stays resolved until [`Deadline::set`] moves it.
    pub async fn reached(&mut self) {
        loop {
            self.timer.as_mut().await;
            if self.passed() {
                return;
            }
            self.timer.as_mut().reset(self.at);
        }
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use super::*;

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    /// The instants, in ms from `t0`, at which `reached` resolved before `until_ms`, the deadline
    /// set 100 ms ahead each time.
    async fn fired_ms(t0: Instant, d: &mut Deadline, until_ms: u64) -> Vec<u64> {
        let mut fired = Vec::new();
        while Instant::now() < t0 + ms(until_ms) {
            tokio::select! {
                () = d.reached() => {
                    fired.push((Instant::now() - t0).as_millis() as u64);
                    d.set(Instant::now() + ms(100));
                }
                () = tokio::time::sleep_until(t0 + ms(until_ms)) => {}
            }
        }
        fired
    }

    #[tokio::test(start_paused = true)]
    async fn moved_later_it_fires_at_the_new_instant_not_the_old() {
        let t0 = Instant::now();
        let mut d = Deadline::new(t0 + ms(50));
        // Pushed later every 10 ms for 200 ms, as frames push the silence guard.
        for k in 1..=20 {
            tokio::time::sleep_until(t0 + ms(k * 10)).await;
            d.set(Instant::now() + ms(50));
            // Between the pushes it must not resolve: poll it once with a zero timeout.
            assert!(tokio::time::timeout(Duration::ZERO, d.reached()).await.is_err(), "fired at {k}0 ms");
        }
        assert_eq!(d.at(), t0 + ms(250));
        d.reached().await;
        assert_eq!(Instant::now() - t0, ms(250), "fires at the last deadline set");
        assert!(d.passed());
        // Resolved, it stays resolved until moved.
        d.reached().await;
        assert_eq!(Instant::now() - t0, ms(250));
    }

    #[tokio::test(start_paused = true)]
    async fn moved_earlier_it_fires_at_the_earlier_instant() {
        let t0 = Instant::now();
        let mut d = Deadline::new(t0 + ms(500));
        d.set(t0 + ms(30));
        d.reached().await;
        assert_eq!(Instant::now() - t0, ms(30), "the timer must follow a deadline moved earlier");
    }

    #[tokio::test(start_paused = true)]
    async fn re_set_after_firing_it_fires_once_per_period() {
        let t0 = Instant::now();
        let mut d = Deadline::new(t0 + ms(100));
        assert_eq!(fired_ms(t0, &mut d, 450).await, vec![100, 200, 300, 400]);
        // A losing select! branch dropped the future mid-wait: nothing is lost.
        d.set(Instant::now() + ms(20));
        assert!(tokio::time::timeout(ms(10), d.reached()).await.is_err());
        d.reached().await;
        assert_eq!(Instant::now() - t0, ms(470));
    }
}
