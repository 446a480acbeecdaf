//! Ctrl-C during a compiled call.
//!
//! A compiled call runs with the GIL released ([`run`]); the systems it integrates are
//! wrapped in [`Watched`], whose every step, linearization and second-order call first
//! [`poll`]s, and [`poll`] is the core's cancellation hook ([`vi_core::cancel`]), which its
//! Riccati recursions and the DARE iteration check every 256 stages. A poll costs a thread-local counter increment; every [`POLL_STRIDE`] calls it
//! reads the clock, and at most every [`POLL_INTERVAL`] it re-attaches to Python to run
//! the signal handlers (`check_signals`). When a handler raises (Ctrl-C: `KeyboardInterrupt`)
//! the error is kept, every later poll of the call fails at once with
//! [`StepError::Interrupted`] (so rollouts, projections and the optimizer's units end
//! within one step) and [`run`] raises the kept error. Signal handlers run only in the main
//! thread, so calls from other threads are not interrupted (`check_signals` is a no-op
//! there).

use std::cell::{Cell, RefCell};
use std::time::{Duration, Instant};

use nalgebra::{SMatrix, SVector};
use pyo3::prelude::*;
use vi_core::system::StepGuess;
use vi_core::{DiscreteSystem, StepError};

/// Polls between two clock reads.
pub const POLL_STRIDE: u32 = 64;
/// Shortest time between two signal checks (each re-attaches to Python briefly).
pub const POLL_INTERVAL: Duration = Duration::from_millis(20);

struct Watch {
    count: Cell<u32>,
    last: Cell<Instant>,
    active: Cell<bool>,
    interrupted: Cell<bool>,
    pending: RefCell<Option<PyErr>>,
}

thread_local! {
    static WATCH: Watch = Watch {
        count: Cell::new(0),
        last: Cell::new(Instant::now()),
        active: Cell::new(false),
        interrupted: Cell::new(false),
        pending: RefCell::new(None),
    };
}

/// Whether the current compiled call was interrupted (checking for signals when due).
#[inline]
pub fn poll() -> bool {
    WATCH.with(|w| {
        if !w.active.get() {
            return false;
        }
        if w.interrupted.get() {
            return true;
        }
        let c = w.count.get() + 1;
        if c < POLL_STRIDE {
            w.count.set(c);
            return false;
        }
        w.count.set(0);
        let now = Instant::now();
        if now.saturating_duration_since(w.last.get()) < POLL_INTERVAL {
            return false;
        }
        w.last.set(now);
        // The handlers may run Python code that calls back into craneopt: the watch is
        // off meanwhile, so that nested call is not watched (and finds no stale state).
        w.active.set(false);
        let res = Python::attach(|py| py.check_signals());
        w.active.set(true);
        match res {
            Ok(()) => false,
            Err(e) => {
                *w.pending.borrow_mut() = Some(e);
                w.interrupted.set(true);
                true
            }
        }
    })
}

/// Runs `f` with the GIL released and Ctrl-C watched: returns its result, or the error a
/// signal handler raised meanwhile (then `f`'s result, cut short, is dropped).
pub fn run<T: Send>(py: Python<'_>, f: impl Send + FnOnce() -> T) -> PyResult<T> {
    let outer = WATCH.with(|w| {
        let outer = (w.active.get(), w.count.get(), w.last.get());
        w.active.set(true);
        w.interrupted.set(false);
        w.count.set(0);
        w.last.set(Instant::now());
        outer
    });
    let out = py.detach(|| vi_core::cancel::with_hook(poll, f));
    let pending = WATCH.with(|w| {
        w.active.set(outer.0);
        w.interrupted.set(false);
        w.count.set(outer.1);
        w.last.set(outer.2);
        w.pending.borrow_mut().take()
    });
    match pending {
        Some(e) => Err(e),
        None => Ok(out),
    }
}

/// A system whose calls poll for Ctrl-C first (see the module docs). Results are the
/// wrapped system's, bit for bit.
#[derive(Debug, Clone, Copy)]
pub struct Watched<S>(pub S);

impl<S, const NX: usize, const NU: usize> DiscreteSystem<NX, NU> for Watched<S>
where
    S: DiscreteSystem<NX, NU>,
{
    type StageData = S::StageData;
    const DOMAIN: &'static str = S::DOMAIN;

    #[inline(always)]
    fn input_in_domain(&self, u: &SVector<f64, NU>) -> bool {
        self.0.input_in_domain(u)
    }

    #[inline(always)]
    fn state_in_domain(&self, x: &SVector<f64, NX>) -> bool {
        self.0.state_in_domain(x)
    }

    #[inline]
    fn step(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        data: &mut Self::StageData,
    ) -> Result<SVector<f64, NX>, StepError> {
        if poll() {
            return Err(StepError::Interrupted);
        }
        self.0.step(x, u, data)
    }

    #[inline]
    fn step_guessed(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        guess: StepGuess<'_, NX, Self::StageData>,
        data: &mut Self::StageData,
    ) -> Result<SVector<f64, NX>, StepError> {
        if poll() {
            return Err(StepError::Interrupted);
        }
        self.0.step_guessed(x, u, guess, data)
    }

    #[inline]
    fn linearize(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        data: &Self::StageData,
        a: &mut SMatrix<f64, NX, NX>,
        b: &mut SMatrix<f64, NX, NU>,
    ) -> Result<(), StepError> {
        if poll() {
            return Err(StepError::Interrupted);
        }
        self.0.linearize(x, u, data, a, b)
    }

    #[inline]
    fn second_order(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
        data: &Self::StageData,
        z: &SVector<f64, NX>,
        fxx: &mut SMatrix<f64, NX, NX>,
        fxu: &mut SMatrix<f64, NX, NU>,
        fuu: &mut SMatrix<f64, NU, NU>,
    ) -> Result<(), StepError> {
        if poll() {
            return Err(StepError::Interrupted);
        }
        self.0.second_order(x, u, data, z, fxx, fxu, fuu)
    }
}
