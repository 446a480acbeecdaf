//! Deterministic per-stage parallel work of one solve (issue 15).
//!
//! [`StagePool`] owns `threads − 1` worker threads (a [`rayon::ThreadPool`], built once per
//! optimizer, the controller's optimizer included); the calling thread is the first of the
//! `threads`. A solve opens a [`StagePool::session`]; its per-stage loops (re-solves at
//! known states, linearizations, cost gradients, second-order terms) go through
//! [`Stages::for_each`], the newton direction's pipelined backward pass through
//! [`Stages::steps`], two independent recursions through [`Stages::join`]. The recursions
//! along the horizon (rollouts, projections, the forward pass) stay on the calling thread.
//!
//! # Hand-offs that never wait for a wake-up
//! Each parallel loop is a *pass*: a closure that any number of threads may run at once,
//! each claiming the next chunk (or pipeline piece) until none is left. The calling thread
//! publishes the pass on the pool's `Team` board and runs it itself; the workers, which
//! spin on the board for as long as the session is open, join within a microsecond, and a
//! worker that is late only means the calling thread claims more. Nothing in a session
//! sleeps: measured on this project's 2-core virtual machine (`benches/README.md`), a
//! sleeping worker took 20–50 µs to wake (rayon's own hand-off, `join` and `install`, parks
//! idle workers after a few microseconds), and a core that had been idle then ran the
//! work at about half speed for the next ~0.8 ms, so that the second thread gained nothing
//! at 2000 stages. Rayon has no setting for how long an idle worker keeps looking for work
//! before it parks (one was proposed as `RAYON_ROUNDS_UNTIL_SLEEPY` in rayon-rs/rayon#684
//! and declined), so rayon hosts the threads and the board does the hand-offs. Between
//! sessions the workers park.
//!
//! # Bit-identical for any thread count
//! Every stage's result is a function of that stage's inputs only and is computed by the
//! same code whichever thread runs it; nothing is reduced across stages in parallel. The
//! chunks ([`CHUNK_STAGES`]) and the pipeline's pieces are fixed by the horizon, and which
//! thread claims one changes only *where* it is computed, never its value: any `threads`
//! gives the same bits, `threads = 1` included. When several stages fail, the error of the
//! lowest stage is returned, as by the serial loop.
//!
//! # No allocation in a solve
//! The workers and the board are created with the optimizer; a session, a pass and a claim
//! are atomics, a mutex and a condition variable that allocate nothing.
//!
//! # Short horizons stay on one thread
//! Below [`PARALLEL_MIN_STAGES`] stages the solve runs on the calling thread without
//! opening a session.

use std::cell::UnsafeCell;
use std::marker::PhantomData;
use std::ops::Range;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};

use crate::error::InputError;

/// The largest `threads` an optimizer accepts.
pub const MAX_THREADS: usize = 64;

/// Horizons shorter than this run on the calling thread whatever `threads` is: below it
/// the hand-offs cost about what the second thread saves. Measured (`benches/README.md`,
/// issue 15) on two idle cores, two threads against one per newton iteration: 1.03–1.10x
/// at 100 stages, 0.94–0.97x at 150, 0.84–0.89x at 200, 0.76–0.80x at 300.
pub const PARALLEL_MIN_STAGES: usize = 200;

/// Stages per chunk of parallel work (fixed, independent of the thread count).
pub const CHUNK_STAGES: usize = 32;

/// The most lanes of a [`Stages::steps`] pipeline.
pub const MAX_LANES: usize = 4;

/// Spins of a waiting thread between two yields of its core: a waited-for piece is running
/// and usually ends within microseconds; yielding only matters when the cores are shared
/// with other work.
const SPINS_PER_YIELD: u32 = 1 << 12;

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
    workers: Option<Arc<Workers>>,
}

/// The pool's threads and their board; dropping it stops them.
struct Workers {
    team: Arc<Team>,
    _pool: rayon::ThreadPool,
}

impl Drop for Workers {
    fn drop(&mut self) {
        self.team.shut_down();
    }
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
            workers: None,
        }
    }
}

impl StagePool {
    /// A pool for `threads` threads: the calling thread and `threads − 1` workers
    /// (`threads = 1`: no workers, everything on the calling thread).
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
            .num_threads(threads - 1)
            .thread_name(|i| format!("craneopt-stage-{i}"))
            .build()
            .map_err(|e| InputError::Invalid {
                name: "threads",
                expected: "a number of worker threads the system can start",
                got: format!("{threads} ({e})"),
            })?;
        let team = Arc::new(Team::default());
        let served = Arc::clone(&team);
        // Every worker serves the board until the pool is dropped. Wait until all of them
        // do, so that a solve never overlaps a thread's start-up (which allocates).
        pool.spawn_broadcast(move |_| served.serve());
        team.wait_for_workers(threads - 1);
        Ok(Self {
            threads,
            workers: Some(Arc::new(Workers { team, _pool: pool })),
        })
    }

    /// The number of threads (`1`: the calling thread only).
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Runs `f` (one solve over a horizon of `n` stages) with [`Stages`] that split their
    /// loops over the workers when there are workers and `n >= `[`PARALLEL_MIN_STAGES`], and
    /// with serial [`Stages`] otherwise. The workers stay awake while `f` runs. Only
    /// per-stage loops go to the workers; everything else runs on the calling thread, where
    /// its cancellation hook ([`crate::cancel`]) and Ctrl-C polling live.
    pub fn session<R>(&self, n: usize, f: impl FnOnce(Stages<'_>) -> R) -> R {
        match &self.workers {
            Some(w) if n >= PARALLEL_MIN_STAGES => {
                let _open = w.team.open_session();
                f(Stages {
                    team: Some(&w.team),
                })
            }
            _ => f(Stages::SERIAL),
        }
    }
}

/// How the per-stage loops of one solve run (handed out by [`StagePool::session`]).
#[derive(Clone, Copy)]
pub struct Stages<'a> {
    team: Option<&'a Team>,
}

impl std::fmt::Debug for Stages<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Stages")
            .field("parallel", &self.is_parallel())
            .finish()
    }
}

impl Stages<'_> {
    /// Serial loops (what an optimizer without workers uses).
    pub const SERIAL: Stages<'static> = Stages { team: None };

    /// Whether the loops are split over worker threads.
    pub fn is_parallel(self) -> bool {
        self.team.is_some()
    }

    /// Runs `a` and `b`, on two threads when the loops are parallel (`a` then `b` on the
    /// calling thread otherwise). For two recursions over disjoint data.
    pub fn join<RA: Send, RB: Send>(
        self,
        a: impl FnOnce() -> RA + Send,
        b: impl FnOnce() -> RB + Send,
    ) -> (RA, RB) {
        let Some(team) = self.team else {
            return (a(), b());
        };
        let (a, b) = (Mutex::new(Some(a)), Mutex::new(Some(b)));
        let (ra, rb) = (Mutex::new(None), Mutex::new(None));
        team.pass(&|| {
            // The calling thread claims `a` first; whoever is free claims `b` (a claim
            // holds the lock only while it takes the closure).
            let claimed = lock(&a).take();
            if let Some(a) = claimed {
                let r = a();
                *lock(&ra) = Some(r);
            }
            let claimed = lock(&b).take();
            if let Some(b) = claimed {
                let r = b();
                *lock(&rb) = Some(r);
            }
        });
        match (into_inner(ra), into_inner(rb)) {
            (Some(ra), Some(rb)) => (ra, rb),
            _ => unreachable!("a pass runs every claimed closure"),
        }
    }

    /// Calls `f(k, items_k)` for every stage `k` of `items` (one mutable view per stage,
    /// see [`StageItems`]); returns the error of the lowest failing stage. Every stage is
    /// visited, also after a failure, so the buffers do not depend on the thread count.
    /// In parallel the threads take chunks of [`CHUNK_STAGES`] stages from the front.
    pub fn for_each<I, E, F>(self, items: I, f: F) -> Result<(), (usize, E)>
    where
        I: StageItems,
        E: Send,
        F: Fn(usize, I::Item) -> Result<(), E> + Sync,
    {
        let Some(team) = self.team else {
            return serial(0, items, &f);
        };
        let rest = Mutex::new(Some((0, items)));
        let lowest = Mutex::new(None::<(usize, E)>);
        team.pass(&|| {
            while let Some((base, chunk)) = take_chunk(&rest) {
                if let Err((k, e)) = serial(base, chunk, &f) {
                    let mut low = lock(&lowest);
                    if low.as_ref().is_none_or(|(j, _)| k < *j) {
                        *low = Some((k, e));
                    }
                }
            }
        });
        into_inner(lowest).map_or(Ok(()), Err)
    }

    /// Runs `lead`, a loop along the horizon that reports how far it got
    /// ([`Progress::stage_done`]), on
    /// the calling thread and, in parallel, `follow(k)` for every stage `k < n` as soon as
    /// `lead` has published it: the workers take chunks of [`CHUNK_STAGES`] stages behind
    /// `lead`, and the calling thread takes those left when `lead` returns. Returns `lead`'s
    /// result and whether `follow` ran on every stage and returned `true` (with serial loops
    /// nothing follows: always `false`; when `lead` stops early, `false`).
    pub fn lead<R>(
        self,
        n: usize,
        lead: impl FnOnce(&Progress) -> R,
        follow: impl Fn(usize) -> bool + Sync,
    ) -> (R, bool) {
        let progress = Progress::default();
        let Some(team) = self.team else {
            return (lead(&progress), false);
        };
        let next = AtomicUsize::new(0);
        let followed = AtomicUsize::new(0);
        let all_ok = AtomicBool::new(true);
        let work = || {
            loop {
                let lo = next
                    .fetch_add(1, Ordering::Relaxed)
                    .saturating_mul(CHUNK_STAGES);
                if lo >= n {
                    break;
                }
                let hi = (lo + CHUNK_STAGES).min(n);
                spin_until(|| progress.reached(hi) || progress.ended.load(Ordering::Acquire));
                if !progress.reached(hi) {
                    // `lead` stopped before this chunk.
                    all_ok.store(false, Ordering::Relaxed);
                    break;
                }
                for k in lo..hi {
                    if !follow(k) {
                        all_ok.store(false, Ordering::Relaxed);
                    }
                }
                followed.fetch_add(hi - lo, Ordering::Relaxed);
            }
        };
        let mut out = None;
        team.pass_split(
            || {
                {
                    // Ended also when `lead` panics, so that no worker waits for it forever.
                    let _ended = Ended(&progress.ended);
                    out = Some(lead(&progress));
                }
                work();
            },
            &work,
        );
        let complete = all_ok.into_inner() && followed.into_inner() == n;
        match out {
            Some(r) => (r, complete),
            None => unreachable!("the calling thread runs `lead`"),
        }
    }

    /// Runs `f(t, p)` for the `steps × pieces` pieces of a pipeline of lanes
    /// `p = 0..pieces` (at most [`MAX_LANES`]): piece `p` of step `t` starts after pieces
    /// `0..=p` of step `t − 1` have ended (and sees their writes), so each lane is a
    /// sequence and a lane may run ahead of the lanes after it. Pieces that this order
    /// does not separate may run at the same time and must touch disjoint data. With one
    /// thread the pieces run in the order `(0, 0), (0, 1), …, (1, 0), …`; in parallel the
    /// threads claim them in that order and a thread spins until its piece may start (the
    /// pieces it waits for are running).
    pub fn steps<F>(self, steps: usize, pieces: usize, f: F)
    where
        F: Fn(usize, usize) + Sync,
    {
        assert!((1..=MAX_LANES).contains(&pieces), "1 to {MAX_LANES} lanes");
        let total = steps * pieces;
        let Some(team) = self.team else {
            (0..total).for_each(|i| f(i / pieces, i % pieces));
            return;
        };
        let next = AtomicUsize::new(0);
        // Steps each lane has completed.
        let done: [AtomicUsize; MAX_LANES] = Default::default();
        team.pass(&|| {
            loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= total {
                    break;
                }
                let (t, p) = (i / pieces, i % pieces);
                spin_until(|| done[..=p].iter().all(|d| d.load(Ordering::Acquire) >= t));
                // Counted as done also when it panics, so no thread waits for it forever.
                let _done = Done(&done[p]);
                f(t, p);
            }
        });
    }
}

/// The board on which the calling thread publishes passes and the workers pick them up.
///
/// A pass is a borrowed closure that every thread may run (its work is claimed piece by
/// piece inside it). The protocol keeps the borrow valid for as long as a worker can use
/// it: the caller publishes the closure, opens the pass (`state` odd), runs it, closes the
/// pass (`state` even) and then waits until no worker is inside (`busy == 0`). A worker
/// that sees an open pass first registers (`busy += 1`) and then checks that the same pass
/// is still open before it touches the closure. All of it is sequentially consistent, so
/// either the caller's wait sees the registration or the worker's check sees the close.
/// One pass at a time: a thread that finds the board taken (a pass inside a pass, or two
/// optimizers sharing a pool on two threads) runs its work alone, which gives the same
/// bits.
#[derive(Default)]
struct Team {
    /// The current pass (written by its caller while no worker can read it).
    job: UnsafeCell<Option<*const (dyn Fn() + Sync + 'static)>>,
    /// The board is taken by a caller between publishing a pass and its last worker leaving.
    taken: AtomicBool,
    /// Passes opened and closed: odd while one is open.
    state: AtomicUsize,
    /// Workers inside the current pass.
    busy: AtomicUsize,
    /// A worker's closure panicked in the current pass.
    panicked: AtomicBool,
    /// Open sessions (the workers spin while there is one and park otherwise), shutdown,
    /// and the number of workers serving.
    status: Mutex<Status>,
    wake: Condvar,
}

#[derive(Default)]
struct Status {
    sessions: usize,
    shut_down: bool,
    serving: usize,
}

// SAFETY: `job` is written only by the caller that holds `taken`, before it opens its pass
// and while no worker is registered, and read by workers only inside that open pass; the
// closure it points to is `Sync`. Everything else is atomics and locks.
unsafe impl Sync for Team {}
// SAFETY: as for `Sync`; the raw pointer is only a borrowed `Sync` closure.
unsafe impl Send for Team {}

/// Ends a session when the solve ends (also by a panic).
struct OpenSession<'a>(&'a Team);

impl Drop for OpenSession<'_> {
    fn drop(&mut self) {
        self.0.update(|s| s.sessions -= 1);
    }
}

impl Team {
    fn open_session(&self) -> OpenSession<'_> {
        self.update(|s| s.sessions += 1);
        OpenSession(self)
    }

    fn shut_down(&self) {
        self.update(|s| s.shut_down = true);
    }

    fn update(&self, f: impl FnOnce(&mut Status)) {
        f(&mut lock(&self.status));
        self.wake.notify_all();
    }

    fn wait_for_workers(&self, workers: usize) {
        let status = lock(&self.status);
        let _serving = self
            .wake
            .wait_while(status, |s| s.serving < workers)
            .unwrap_or_else(PoisonError::into_inner);
    }

    /// Runs `work` on the calling thread and on every worker that joins while it runs;
    /// returns when no thread is inside it any more.
    fn pass(&self, work: &(dyn Fn() + Sync)) {
        self.pass_split(work, work);
    }

    /// Runs `own` on the calling thread and `work` on every worker that joins while `own`
    /// runs; returns when no thread is inside either any more.
    fn pass_split(&self, own: impl FnOnce(), work: &(dyn Fn() + Sync)) {
        if self
            .taken
            .compare_exchange(false, true, Ordering::SeqCst, Ordering::SeqCst)
            .is_err()
        {
            own();
            return;
        }
        // SAFETY: only the lifetime is erased; the pointer is used only while the pass is
        // open, and this function does not return (the borrow lives) until every worker
        // that registered for the pass has left it.
        let job: *const (dyn Fn() + Sync + 'static) = unsafe { std::mem::transmute(work) };
        // SAFETY: this caller holds the board and no pass is open, so no worker reads `job`.
        unsafe { *self.job.get() = Some(job) };
        // (A flag left by a pass that the caller's own panic ended.)
        self.panicked.store(false, Ordering::SeqCst);
        self.state.fetch_add(1, Ordering::SeqCst);
        /// Closes the pass, waits for the workers and frees the board, also when `work`
        /// panics here.
        struct Close<'a>(&'a Team);
        impl Drop for Close<'_> {
            fn drop(&mut self) {
                self.0.state.fetch_add(1, Ordering::SeqCst);
                spin_until(|| self.0.busy.load(Ordering::SeqCst) == 0);
                self.0.taken.store(false, Ordering::SeqCst);
            }
        }
        {
            let _close = Close(self);
            own();
        }
        if self.panicked.swap(false, Ordering::SeqCst) {
            resume_unwind(Box::new("a worker thread panicked in a parallel loop"));
        }
    }

    /// A worker's loop: run every pass published while a session is open, park otherwise,
    /// return on shutdown.
    fn serve(&self) {
        self.update(|s| s.serving += 1);
        let mut seen = self.state.load(Ordering::SeqCst);
        let mut spins = 0u32;
        loop {
            let state = self.state.load(Ordering::SeqCst);
            if state % 2 == 1 && state != seen {
                seen = state;
                self.busy.fetch_add(1, Ordering::SeqCst);
                if self.state.load(Ordering::SeqCst) == state {
                    // SAFETY: the pass is open and this worker is registered, so its caller
                    // has published `job` and keeps the closure alive until we leave.
                    if let Some(job) = unsafe { *self.job.get() } {
                        // SAFETY: as above.
                        let run = catch_unwind(AssertUnwindSafe(|| unsafe { (*job)() }));
                        if run.is_err() {
                            self.panicked.store(true, Ordering::SeqCst);
                        }
                    }
                }
                self.busy.fetch_sub(1, Ordering::SeqCst);
                spins = 0;
                continue;
            }
            spins = spins.wrapping_add(1);
            if !spins.is_multiple_of(SPINS_PER_YIELD) {
                std::hint::spin_loop();
                continue;
            }
            // Now and then: park while no session is open, end on shutdown.
            let status = lock(&self.status);
            let status = self
                .wake
                .wait_while(status, |s| s.sessions == 0 && !s.shut_down)
                .unwrap_or_else(PoisonError::into_inner);
            if status.shut_down {
                return;
            }
            drop(status);
            std::thread::yield_now();
        }
    }
}

/// How far the leading loop of [`Stages::lead`] has got.
#[derive(Default)]
pub struct Progress {
    done: AtomicUsize,
    ended: AtomicBool,
}

impl Progress {
    /// Stage `k − 1` of `n` is complete (and every stage before it): their outputs do not
    /// change for the rest of the loop. Published a chunk of [`CHUNK_STAGES`] at a time (and
    /// at the last stage): a store per stage would move the counter's cache line between
    /// the cores at every stage.
    #[inline]
    pub fn stage_done(&self, k: usize, n: usize) {
        if k.is_multiple_of(CHUNK_STAGES) || k == n {
            self.done.store(k, Ordering::Release);
        }
    }

    fn reached(&self, k: usize) -> bool {
        self.done.load(Ordering::Acquire) >= k
    }
}

/// Marks the leading loop as ended when dropped.
struct Ended<'a>(&'a AtomicBool);

impl Drop for Ended<'_> {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Release);
    }
}

/// Counts a pipeline lane's step as done when dropped.
struct Done<'a>(&'a AtomicUsize);

impl Drop for Done<'_> {
    fn drop(&mut self) {
        self.0.fetch_add(1, Ordering::AcqRel);
    }
}

fn spin_until(mut done: impl FnMut() -> bool) {
    let mut spins = 0u32;
    while !done() {
        spins += 1;
        if spins.is_multiple_of(SPINS_PER_YIELD) {
            std::thread::yield_now();
        } else {
            std::hint::spin_loop();
        }
    }
}

/// Locks `m`, also after a panic poisoned it (the data are only plain recursion states).
pub(crate) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

fn into_inner<T>(m: Mutex<T>) -> T {
    m.into_inner().unwrap_or_else(PoisonError::into_inner)
}

/// The next chunk of at most [`CHUNK_STAGES`] stages with its first stage's index, `None`
/// when all are taken.
fn take_chunk<I: StageItems>(rest: &Mutex<Option<(usize, I)>>) -> Option<(usize, I)> {
    let mut rest = lock(rest);
    let (base, items) = rest.take()?;
    if items.len() > CHUNK_STAGES {
        let (chunk, tail) = items.split_at(CHUNK_STAGES);
        *rest = Some((base + CHUNK_STAGES, tail));
        Some((base, chunk))
    } else {
        Some((base, items))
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

/// A mutable slice shared by the pieces of a [`Stages::steps`] pipeline: each piece takes
/// the sub-slices it reads or writes. The caller guarantees that no two pieces of one step
/// take overlapping ranges when one of them writes; pieces of different steps never run at
/// the same time.
pub(crate) struct SharedSlice<'a, T> {
    ptr: *mut T,
    len: usize,
    _borrow: PhantomData<&'a mut [T]>,
}

// SAFETY: a `SharedSlice` is a `&mut [T]` used by several threads; the accessors' contract
// (disjoint writes within a step, steps one after the other) makes every access race-free,
// and `T: Send + Sync` lets its entries be written and read from any thread.
unsafe impl<T: Send + Sync> Send for SharedSlice<'_, T> {}
// SAFETY: as for `Send`.
unsafe impl<T: Send + Sync> Sync for SharedSlice<'_, T> {}

impl<'a, T> SharedSlice<'a, T> {
    pub(crate) fn new(s: &'a mut [T]) -> Self {
        Self {
            ptr: s.as_mut_ptr(),
            len: s.len(),
            _borrow: PhantomData,
        }
    }

    /// Number of entries.
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// Entries `r` for writing.
    ///
    /// # Safety
    /// No other piece of the same pipeline step accesses an entry of `r`.
    #[allow(clippy::mut_from_ref)]
    pub(crate) unsafe fn slice_mut(&self, r: Range<usize>) -> &mut [T] {
        assert!(
            r.start <= r.end && r.end <= self.len,
            "shared range out of bounds"
        );
        // SAFETY: in bounds (checked); exclusive within the step (the caller's contract).
        unsafe { std::slice::from_raw_parts_mut(self.ptr.add(r.start), r.end - r.start) }
    }

    /// Entries `r` for reading.
    ///
    /// # Safety
    /// No other piece of the same pipeline step writes an entry of `r`.
    pub(crate) unsafe fn slice(&self, r: Range<usize>) -> &[T] {
        assert!(
            r.start <= r.end && r.end <= self.len,
            "shared range out of bounds"
        );
        // SAFETY: in bounds (checked); not written within the step (the caller's contract).
        unsafe { std::slice::from_raw_parts(self.ptr.add(r.start), r.end - r.start) }
    }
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
            let res = pool.session(n, |st| {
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

    /// A pipeline whose piece `p` reads pieces `0..=p` of the previous step: with any thread
    /// count the values are the serial ones (each piece saw those pieces complete).
    fn pipeline(threads: usize, steps: usize, pieces: usize) -> Vec<u64> {
        let pool = StagePool::new(threads).unwrap();
        let mut out = vec![0u64; steps * pieces];
        let shared = SharedSlice::new(&mut out);
        pool.session(PARALLEL_MIN_STAGES, |st| {
            st.steps(steps, pieces, |t, p| {
                let prev = if t == 0 {
                    1
                } else {
                    // SAFETY: those pieces have ended and nothing writes them any more.
                    let row = unsafe { shared.slice((t - 1) * pieces..(t - 1) * pieces + p + 1) };
                    row.iter()
                        .fold(0u64, |h, &v| h.rotate_left(5) ^ v.wrapping_mul(31))
                };
                // SAFETY: each piece writes its own entry.
                let own = unsafe { shared.slice_mut(t * pieces + p..t * pieces + p + 1) };
                own[0] = prev.wrapping_add(p as u64 + 1);
            });
        });
        out
    }

    #[test]
    fn pipeline_lanes_see_their_predecessors_complete() {
        let serial = pipeline(1, 400, 2);
        for threads in [2, 3, 4] {
            assert_eq!(pipeline(threads, 400, 2), serial, "{threads} threads");
            assert_eq!(pipeline(threads, 50, MAX_LANES), pipeline(1, 50, MAX_LANES));
        }
    }

    #[test]
    fn join_runs_both_closures_once_and_returns_their_results() {
        let pool = StagePool::new(2).unwrap();
        let calls = AtomicUsize::new(0);
        pool.session(PARALLEL_MIN_STAGES, |st| {
            for i in 0..200u64 {
                let (a, b) = st.join(
                    || {
                        calls.fetch_add(1, Ordering::Relaxed);
                        i * 2
                    },
                    || {
                        calls.fetch_add(1, Ordering::Relaxed);
                        i * 3
                    },
                );
                assert_eq!((a, b), (2 * i, 3 * i));
            }
        });
        assert_eq!(calls.into_inner(), 400);
    }

    /// A loop inside a pass (here: inside a pipeline piece) runs on the thread that called
    /// it, with the same results.
    #[test]
    fn nested_loops_run_inline() {
        let pool = StagePool::new(2).unwrap();
        let mut sums = vec![0usize; 8];
        let shared = SharedSlice::new(&mut sums);
        pool.session(PARALLEL_MIN_STAGES, |st| {
            st.steps(4, 2, |t, p| {
                let mut v = vec![0usize; 100];
                st.for_each(&mut v[..], |k, x| {
                    *x = k * (t + 1);
                    Ok::<(), ()>(())
                })
                .unwrap();
                // SAFETY: each piece writes its own entry.
                let own = unsafe { shared.slice_mut(2 * t + p..2 * t + p + 1) };
                own[0] = v.iter().sum();
            });
        });
        let expected: Vec<usize> = (0..8).map(|i| 4950 * (i / 2 + 1)).collect();
        assert_eq!(sums, expected);
    }

    /// Two optimizers sharing one pool (a clone) on two threads: one of them runs its loops
    /// alone whenever the other holds the board; both get the serial results.
    #[test]
    fn a_pool_shared_by_two_threads_gives_the_serial_results() {
        let pool = StagePool::new(2).unwrap();
        let n = 2000;
        std::thread::scope(|scope| {
            for offset in [1usize, 7] {
                let pool = pool.clone();
                scope.spawn(move || {
                    for round in 0..50 {
                        let mut v = vec![0usize; n];
                        pool.session(n, |st| {
                            st.for_each(&mut v[..], |k, x| {
                                *x = k * offset + round;
                                Ok::<(), ()>(())
                            })
                        })
                        .unwrap();
                        assert!(v.iter().enumerate().all(|(k, &x)| x == k * offset + round));
                    }
                });
            }
        });
    }

    /// A panic in a loop's closure reaches the caller whichever thread ran it (no hang),
    /// and the pool keeps working.
    #[test]
    fn a_panicking_stage_panics_the_caller_and_the_pool_survives() {
        let pool = StagePool::new(2).unwrap();
        let n = 1000;
        for _ in 0..5 {
            let run = catch_unwind(AssertUnwindSafe(|| {
                let mut v = vec![0usize; n];
                pool.session(n, |st| {
                    st.for_each(&mut v[..], |k, _| {
                        assert!(k != 777, "stage 777");
                        Ok::<(), ()>(())
                    })
                })
            }));
            assert!(run.is_err());
            let piped = catch_unwind(AssertUnwindSafe(|| {
                pool.session(n, |st| st.steps(40, 2, |t, _| assert!(t != 20, "step 20")))
            }));
            assert!(piped.is_err());
        }
        let mut v = vec![0usize; n];
        pool.session(n, |st| {
            st.for_each(&mut v[..], |k, x| {
                *x = k;
                Ok::<(), ()>(())
            })
        })
        .unwrap();
        assert!(v.iter().enumerate().all(|(k, &x)| x == k));
    }

    #[test]
    fn pools_start_and_stop_cleanly() {
        for threads in [2, 3] {
            for _ in 0..20 {
                let pool = StagePool::new(threads).unwrap();
                let mut v = vec![0u8; 300];
                pool.session(300, |st| {
                    st.for_each(&mut v[..], |_, x| {
                        *x = 1;
                        Ok::<(), ()>(())
                    })
                })
                .unwrap();
                assert!(v.iter().all(|&x| x == 1));
            }
        }
    }
}
