//! Wall-clock budget, clocks and the predictor of the next unit's duration.
//!
//! The optimizer's work is split into **units**: the initial projection (mandatory), a
//! *direction* unit (linearization, projection gains, quadratic model, LQ subproblem and
//! fallbacks) and a *trial* unit (one Armijo projection and its cost). Before each
//! direction and each trial the optimizer stops with
//! [`SolveStatus::TimeLimit`](super::SolveStatus::TimeLimit) when
//! `elapsed + predicted(next unit) > budget`; a started unit is always finished.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// A source of monotonic time. Inject a [`FakeClock`] for deterministic budget tests.
pub trait Clock {
    /// The current instant.
    fn now(&self) -> Instant;
}

/// The real monotonic clock ([`Instant::now`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct StdClock;

impl Clock for StdClock {
    #[inline]
    fn now(&self) -> Instant {
        Instant::now()
    }
}

/// A deterministic clock: every call to [`Clock::now`] returns the current fake time and then
/// advances it by `tick`. [`FakeClock::advance`] moves it by hand (for example from inside a
/// test system's `step`, to make a unit's duration proportional to its work). Clones share
/// the same time.
#[derive(Debug, Clone)]
pub struct FakeClock {
    base: Instant,
    nanos: Arc<AtomicU64>,
    tick_nanos: u64,
}

impl FakeClock {
    /// A fake clock at time 0 that advances by `tick` per `now()` call.
    pub fn new(tick: Duration) -> Self {
        Self {
            base: Instant::now(),
            nanos: Arc::new(AtomicU64::new(0)),
            tick_nanos: u64::try_from(tick.as_nanos()).unwrap_or(u64::MAX),
        }
    }

    /// Advances the fake time by `d`.
    pub fn advance(&self, d: Duration) {
        self.nanos.fetch_add(
            u64::try_from(d.as_nanos()).unwrap_or(u64::MAX),
            Ordering::Relaxed,
        );
    }

    /// Fake time elapsed since creation.
    pub fn elapsed(&self) -> Duration {
        Duration::from_nanos(self.nanos.load(Ordering::Relaxed))
    }
}

impl Clock for FakeClock {
    fn now(&self) -> Instant {
        let t = self.nanos.fetch_add(self.tick_nanos, Ordering::Relaxed);
        self.base + Duration::from_nanos(t)
    }
}

/// The longest budget accepted from seconds (about 31.7 years): instants this far ahead of
/// any monotonic clock stay representable, so deadline arithmetic never overflows.
pub const MAX_BUDGET_SECS: f64 = 1e9;

/// `secs` as a [`Duration`], or `None` unless `0 ≤ secs ≤` [`MAX_BUDGET_SECS`] (NaN included).
pub fn duration_from_secs(secs: f64) -> Option<Duration> {
    if (0.0..=MAX_BUDGET_SECS).contains(&secs) {
        Duration::try_from_secs_f64(secs).ok()
    } else {
        None
    }
}

/// How long a solve may take. The clock starts when the solve is entered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Budget {
    /// No time limit (only the iteration cap).
    #[default]
    Unlimited,
    /// At most this long after the solve is entered.
    Time(Duration),
    /// Finish by this instant (of the optimizer's clock).
    Deadline(Instant),
}

impl Budget {
    /// `None` → [`Budget::Unlimited`], `Some(s)` → [`Budget::Time`] of `s` seconds.
    /// Returns `None` when `s` is not finite, is negative or is above [`MAX_BUDGET_SECS`].
    pub fn from_secs(secs: Option<f64>) -> Option<Self> {
        match secs {
            None => Some(Budget::Unlimited),
            Some(s) => duration_from_secs(s).map(Budget::Time),
        }
    }

    pub(crate) fn deadline(&self, start: Instant) -> Option<Instant> {
        match *self {
            Budget::Unlimited => None,
            Budget::Time(d) => Some(
                start
                    .checked_add(d)
                    .unwrap_or(start + Duration::from_secs(1 << 40)),
            ),
            Budget::Deadline(t) => Some(t),
        }
    }
}

/// Heuristic that predicts the duration of the next unit from the units of the same kind
/// measured in the current solve (acados `timeout_heuristic`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Predictor {
    /// Predict zero: stop only once the budget is already used up (non-predictive check).
    Zero,
    /// The last measured unit of the same kind.
    Last,
    /// The longest unit of the same kind measured in this solve (the default; conservative
    /// on a noisy machine).
    #[default]
    Max,
    /// The mean of the units of the same kind measured in this solve.
    Average,
}

/// Durations of one kind of unit measured in one solve.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct UnitStats {
    count: u32,
    last: Duration,
    max: Duration,
    sum: Duration,
}

impl UnitStats {
    pub(crate) fn push(&mut self, d: Duration) {
        self.count += 1;
        self.last = d;
        self.max = self.max.max(d);
        self.sum += d;
    }

    /// `None` when no unit of this kind was measured yet.
    pub(crate) fn predict(&self, p: Predictor) -> Option<Duration> {
        if self.count == 0 {
            return None;
        }
        Some(match p {
            Predictor::Zero => Duration::ZERO,
            Predictor::Last => self.last,
            Predictor::Max => self.max,
            Predictor::Average => self.sum / self.count,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn predictor_arithmetic() {
        let mut s = UnitStats::default();
        assert_eq!(s.predict(Predictor::Max), None);
        for ms in [3, 1, 2] {
            s.push(Duration::from_millis(ms));
        }
        assert_eq!(s.predict(Predictor::Zero), Some(Duration::ZERO));
        assert_eq!(s.predict(Predictor::Last), Some(Duration::from_millis(2)));
        assert_eq!(s.predict(Predictor::Max), Some(Duration::from_millis(3)));
        assert_eq!(
            s.predict(Predictor::Average),
            Some(Duration::from_millis(2))
        );
    }

    #[test]
    fn fake_clock_ticks() {
        let c = FakeClock::new(Duration::from_micros(10));
        let t0 = c.now();
        let t1 = c.now();
        assert_eq!(t1 - t0, Duration::from_micros(10));
        c.clone().advance(Duration::from_millis(1));
        assert_eq!(c.now() - t1, Duration::from_micros(1010));
        assert_eq!(Budget::from_secs(Some(-1.0)), None);
        assert_eq!(Budget::from_secs(None), Some(Budget::Unlimited));
        // Sizes that overflowed `Duration::from_secs_f64` (a panic) are refused.
        for s in [
            1.85e19,
            1e300,
            f64::INFINITY,
            f64::NAN,
            MAX_BUDGET_SECS * 1.001,
        ] {
            assert_eq!(Budget::from_secs(Some(s)), None, "{s}");
        }
        assert_eq!(
            Budget::from_secs(Some(MAX_BUDGET_SECS)),
            Some(Budget::Time(Duration::from_secs(1_000_000_000)))
        );
    }
}
