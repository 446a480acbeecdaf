//! Cooperative cancellation of the core's long single loops.
//!
//! A caller that may want a long computation to stop early (the Python bindings, on
//! Ctrl-C) installs a hook for the current thread with [`with_hook`]. The Riccati
//! recursions and the DARE iteration call [`requested`] every [`STRIDE`] stages (or
//! iterations) and stop with [`LqrError::Interrupted`](crate::LqrError::Interrupted) when it
//! returns `true`; the optimizer then ends its solve as after any failed direction. Without
//! a hook a check is one thread-local read; nothing allocates.

use std::cell::Cell;

/// Stages (or DARE iterations) between two checks.
pub const STRIDE: usize = 256;

thread_local! {
    static HOOK: Cell<Option<fn() -> bool>> = const { Cell::new(None) };
}

/// Runs `f` with `hook` as the current thread's cancellation check (the previous hook is
/// restored afterwards, also when `f` panics).
pub fn with_hook<T>(hook: fn() -> bool, f: impl FnOnce() -> T) -> T {
    struct Restore(Option<fn() -> bool>);
    impl Drop for Restore {
        fn drop(&mut self) {
            HOOK.with(|h| h.set(self.0));
        }
    }
    let _restore = Restore(HOOK.with(|h| h.replace(Some(hook))));
    f()
}

/// Whether the current thread's hook asks to stop (`false` without a hook).
#[inline]
pub fn requested() -> bool {
    HOOK.with(|h| h.get()).is_some_and(|hook| hook())
}

/// Whether loop index `k` is a check point and the hook asks to stop.
#[inline(always)]
pub(crate) fn at(k: usize) -> bool {
    k.is_multiple_of(STRIDE) && requested()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hooks_nest_and_are_restored() {
        assert!(!requested());
        with_hook(
            || true,
            || {
                assert!(requested() && at(0) && !at(1));
                with_hook(|| false, || assert!(!requested()));
                assert!(requested());
            },
        );
        assert!(!requested());
    }
}
