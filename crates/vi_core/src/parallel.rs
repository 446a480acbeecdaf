//! Deterministic per-stage parallel work of one solve (issue 15).
//!
//! [`StagePool`] owns a [`rayon::ThreadPool`] of `threads` workers, built once per optimizer
//! (the controller's optimizer included) and reused by every solve. A solve hands its
//! per-stage loops (re-solves at known states, linearizations, cost gradients, second-order
//! terms) to [`Stages::for_each`]; the recursions along the horizon (rollouts and
//! projections, the Riccati passes, the adjoint) stay sequential on one thread.
//!
//! # Bit-identical for any thread count
//! Every stage's result is a function of that stage's inputs only and is computed by the
//! same code whichever thread runs it; nothing is reduced across stages in parallel. So
//! the split of the horizon (fixed chunks of [`CHUNK_STAGES`] stages, halved recursively by
//! [`rayon::join`]) and the scheduling change only *where* a stage is computed, never its
//! value: any `threads` gives the same bits, `threads = 1` included. When several stages
//! fail, the error of the lowest stage is returned, as by the serial loop.
//!
//! # No allocation in a solve
//! The pool is created with the optimizer. A direction computation enters it twice
//! ([`StagePool::run`], `ThreadPool::install`: the linearizations, the second-order terms)
//! and splits the work with `rayon::join`, whose jobs live on the stack. The one
//! allocation left is inside rayon: entering the pool pushes a job onto its injector
//! queue, which allocates a block of 63 slots (≈ 1.5 KB) once every 63 entries and frees
//! the previous one. The optimizer's own code allocates nothing.
//!
//! # Short horizons stay on one thread
//! Below [`PARALLEL_MIN_STAGES`] stages handing work to another thread costs more than it
//! saves, and the solve runs on the calling thread without touching the pool.

use std::sync::Arc;

use crate::error::InputError;

/// The largest `threads` an optimizer accepts.
pub const MAX_THREADS: usize = 64;

/// Horizons shorter than this run on the calling thread whatever `threads` is: below it
/// the hand-off to the pool's workers costs more than the per-stage work it spreads.
/// Measured (`benches/README.md`, issue 15): with two otherwise idle cores a second thread
/// takes 0.94–0.96x the one-thread time per newton iteration at 200 stages and 0.86–0.89x
/// at 300; on cores that other processes keep busy the break-even moves up to about 2000
/// stages, which no fixed threshold can follow (`threads = 1` is the default).
pub const PARALLEL_MIN_STAGES: usize = 200;

/// Stages per chunk of parallel work (fixed, independent of the thread count).
pub const CHUNK_STAGES: usize = 32;

/// Checks a thread count: `1..=`[`MAX_THREADS`].
///
/// # Errors
/// [`InputError::Invalid`] naming `threads`.
pub fn check_threads(threads: usize) -> Result<(), InputError> {
    if (1..=MAX_THREADS).contains(&threads) {
        Ok(())
    } else {
        Err(InputError::Invalid {
            name: "threads",
            expected: "an integer >= 1 and <= 64",
            got: format!("{threads}"),
        })
    }
}

/// The worker threads of one optimizer.
#[derive(Clone)]
pub struct StagePool {
    threads: usize,
    pool: Option<Arc<rayon::ThreadPool>>,
}

impl std::fmt::Debug for StagePool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StagePool")
            .field("threads", &self.threads)
            .finish()
    }
}

impl Default for StagePool {
    fn default() -> Self {
        Self {
            threads: 1,
            pool: None,
        }
    }
}

impl StagePool {
    /// A pool of `threads` workers (`threads = 1`: no pool, everything on the calling
    /// thread).
    ///
    /// # Errors
    /// [`InputError::Invalid`] for a count outside `1..=`[`MAX_THREADS`],
    /// [`InputError::Invalid`] naming `threads` when the threads cannot be started.
    pub fn new(threads: usize) -> Result<Self, InputError> {
        check_threads(threads)?;
        if threads == 1 {
            return Ok(Self::default());
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("craneopt-stage-{i}"))
            .build()
            .map_err(|e| InputError::Invalid {
                name: "threads",
                expected: "a number of worker threads the system can start",
                got: format!("{threads} ({e})"),
            })?;
        Ok(Self {
            threads,
            pool: Some(Arc::new(pool)),
        })
    }

    /// The number of worker threads (`1`: the calling thread only).
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Runs `f` for a horizon of `n` stages: inside the pool with [`Stages`] that split
    /// their loops over the workers when there is a pool and `n >= `[`PARALLEL_MIN_STAGES`],
    /// on the calling thread with serial [`Stages`] otherwise. Only per-stage loops go
    /// through here; the sequential recursions run on the calling thread, where its
    /// cancellation hook ([`crate::cancel`]) and Ctrl-C polling live.
    pub fn run<R: Send>(&self, n: usize, f: impl FnOnce(Stages) -> R + Send) -> R {
        match &self.pool {
            Some(pool) if n >= PARALLEL_MIN_STAGES => pool.install(|| f(Stages { parallel: true })),
            _ => f(Stages { parallel: false }),
        }
    }
}

/// How the per-stage loops of one solve run (handed out by [`StagePool::run`]).
#[derive(Debug, Clone, Copy)]
pub struct Stages {
    parallel: bool,
}

impl Stages {
    /// Serial loops (what an optimizer without a pool uses).
    pub const SERIAL: Stages = Stages { parallel: false };

    /// Whether the loops are split over worker threads.
    pub fn is_parallel(self) -> bool {
        self.parallel
    }

    /// Runs `a` and `b`, on two threads when the loops are parallel (`a` then `b` on the
    /// calling thread otherwise). For two recursions over disjoint data.
    pub fn join<RA: Send, RB: Send>(
        self,
        a: impl FnOnce() -> RA + Send,
        b: impl FnOnce() -> RB + Send,
    ) -> (RA, RB) {
        if self.parallel {
            rayon::join(a, b)
        } else {
            (a(), b())
        }
    }

    /// Calls `f(k, items_k)` for every stage `k` of `items` (one mutable view per stage,
    /// see [`StageItems`]); returns the error of the lowest failing stage. Every stage is
    /// visited, also after a failure, so the buffers do not depend on the thread count.
    pub fn for_each<I, E, F>(self, items: I, f: F) -> Result<(), (usize, E)>
    where
        I: StageItems,
        E: Send,
        F: Fn(usize, I::Item) -> Result<(), E> + Sync,
    {
        if self.parallel {
            split(0, items, &f)
        } else {
            serial(0, items, &f)
        }
    }
}

fn serial<I, E, F>(base: usize, items: I, f: &F) -> Result<(), (usize, E)>
where
    I: StageItems,
    F: Fn(usize, I::Item) -> Result<(), E>,
{
    let mut first = None;
    let mut rest = items;
    let mut k = base;
    while let Some((item, r)) = rest.split_first() {
        if let Err(e) = f(k, item)
            && first.is_none()
        {
            first = Some((k, e));
        }
        rest = r;
        k += 1;
    }
    first.map_or(Ok(()), Err)
}

fn split<I, E, F>(base: usize, items: I, f: &F) -> Result<(), (usize, E)>
where
    I: StageItems,
    E: Send,
    F: Fn(usize, I::Item) -> Result<(), E> + Sync,
{
    let n = items.len();
    if n <= CHUNK_STAGES {
        return serial(base, items, f);
    }
    // Halve on a chunk boundary: the chunks are fixed by the horizon alone.
    let chunks = n.div_ceil(CHUNK_STAGES);
    let mid = (chunks / 2) * CHUNK_STAGES;
    let (lo, hi) = items.split_at(mid);
    let (a, b) = rayon::join(|| split(base, lo, f), || split(base + mid, hi, f));
    a.and(b)
}

/// Per-stage views of buffers that can be split between threads: a mutable slice, or a
/// tuple of up to five (stage `k`'s view is the tuple of their `k`-th entries; the first
/// slice's length is the number of stages, the others must be at least as long). Read-only
/// inputs reach the closure through its captures.
pub trait StageItems: Send + Sized {
    /// The view of one stage.
    type Item;
    /// Number of stages.
    fn len(&self) -> usize;
    /// Whether there are no stages.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The first `mid` stages and the rest.
    fn split_at(self, mid: usize) -> (Self, Self);
    /// The first stage's view and the rest (`None` when empty).
    fn split_first(self) -> Option<(Self::Item, Self)>;
}

impl<'s, A: Send> StageItems for &'s mut [A] {
    type Item = &'s mut A;
    fn len(&self) -> usize {
        <[A]>::len(self)
    }
    fn split_at(self, mid: usize) -> (Self, Self) {
        self.split_at_mut(mid)
    }
    fn split_first(self) -> Option<(&'s mut A, Self)> {
        self.split_first_mut()
    }
}

macro_rules! tuple_items {
    ($($t:ident $v:ident),+) => {
        impl<'s, $($t: Send),+> StageItems for ($(&'s mut [$t],)+) {
            type Item = ($(&'s mut $t,)+);
            fn len(&self) -> usize {
                self.0.len()
            }
            fn split_at(self, mid: usize) -> (Self, Self) {
                let ($($v,)+) = self;
                $(let $v = $v.split_at_mut(mid);)+
                (($($v.0,)+), ($($v.1,)+))
            }
            fn split_first(self) -> Option<(Self::Item, Self)> {
                let ($($v,)+) = self;
                $(let $v = $v.split_first_mut()?;)+
                Some((($($v.0,)+), ($($v.1,)+)))
            }
        }
    };
}
tuple_items!(A a0, B a1);
tuple_items!(A a0, B a1, C a2);
tuple_items!(A a0, B a1, C a2, D a3);
tuple_items!(A a0, B a1, C a2, D a3, E a4);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_thread_counts_are_named() {
        for t in [0, MAX_THREADS + 1] {
            match StagePool::new(t) {
                Err(InputError::Invalid { name, .. }) => assert_eq!(name, "threads"),
                other => panic!("{t}: {other:?}"),
            }
        }
        assert_eq!(StagePool::new(1).unwrap().threads(), 1);
    }

    #[test]
    fn every_stage_is_visited_once_and_the_lowest_error_wins() {
        let n = 1000;
        for threads in [1, 2, 3] {
            let pool = StagePool::new(threads).unwrap();
            let mut a = vec![0usize; n];
            let mut b = vec![0.0f64; n];
            let res = pool.run(n, |st| {
                st.for_each((&mut a[..], &mut b[..]), |k, (a, b)| {
                    *a += k + 1;
                    *b = (k as f64).sqrt();
                    if k % 300 == 299 { Err(k) } else { Ok(()) }
                })
            });
            assert_eq!(res, Err((299, 299)));
            assert!(a.iter().enumerate().all(|(k, &v)| v == k + 1));
            assert!(b.iter().enumerate().all(|(k, &v)| v == (k as f64).sqrt()));
        }
    }
}
