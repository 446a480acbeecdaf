//! The optimizer's buffers, sized once per horizon and reused by every solve.

use nalgebra::{SMatrix, SVector};

use super::result::HistoryEntry;
use crate::cost::try_vec;
use crate::error::InputError;

/// The byte budget of one optimizer's workspace (4 GiB): a horizon that needs more is
/// refused with [`InputError::TooLarge`] before anything is allocated.
pub const MAX_WORKSPACE_BYTES: usize = 1 << 32;

pub(super) struct Workspace<D, const NX: usize, const NU: usize> {
    pub(super) x: Vec<SVector<f64, NX>>,
    pub(super) u: Vec<SVector<f64, NU>>,
    pub(super) data: Vec<D>,
    pub(super) xt: Vec<SVector<f64, NX>>,
    pub(super) ut: Vec<SVector<f64, NU>>,
    pub(super) datat: Vec<D>,
    pub(super) a: Vec<SMatrix<f64, NX, NX>>,
    pub(super) b: Vec<SMatrix<f64, NX, NU>>,
    pub(super) kproj: Vec<SMatrix<f64, NU, NX>>,
    pub(super) qx: Vec<SVector<f64, NX>>,
    pub(super) ru: Vec<SVector<f64, NU>>,
    pub(super) qxx: Vec<SMatrix<f64, NX, NX>>,
    pub(super) sxu: Vec<SMatrix<f64, NX, NU>>,
    pub(super) ruu: Vec<SMatrix<f64, NU, NU>>,
    pub(super) klq: Vec<SMatrix<f64, NU, NX>>,
    pub(super) clq: Vec<SVector<f64, NU>>,
    pub(super) dx: Vec<SVector<f64, NX>>,
    pub(super) du: Vec<SVector<f64, NU>>,
    /// The adjoint of the newton model, `z_k` (`N + 1`).
    pub(super) z: Vec<SVector<f64, NX>>,
    /// The trial's linearizations, computed behind its projection by the worker threads
    /// (empty with one thread).
    pub(super) at: Vec<SMatrix<f64, NX, NX>>,
    pub(super) bt: Vec<SMatrix<f64, NX, NU>>,
    /// `at`, `bt` hold the linearization of the trial at every stage.
    pub(super) trial_linearized: bool,
    /// `at`, `bt` hold the linearization of the iterate (of its accepted trial).
    pub(super) spare_linearized: bool,
    /// `a`, `b` hold the linearization of the iterate at every stage (its data's roots).
    pub(super) linearized: bool,
}

impl<D: Clone + Default, const NX: usize, const NU: usize> Workspace<D, NX, NU> {
    /// Bytes of workspace per stage (the `+ 1` terminal entries are covered by
    /// [`MAX_WORKSPACE_BYTES`]' slack).
    const STAGE_BYTES: usize = 5 * size_of::<SVector<f64, NX>>()
        + 5 * size_of::<SVector<f64, NU>>()
        + 2 * size_of::<D>()
        + 2 * size_of::<SMatrix<f64, NX, NX>>()
        + 2 * size_of::<SMatrix<f64, NX, NU>>()
        + 2 * size_of::<SMatrix<f64, NU, NX>>()
        + size_of::<SMatrix<f64, NU, NU>>();

    /// Bytes per stage of the trial's linearizations (with worker threads).
    const TRIAL_LIN_BYTES: usize =
        size_of::<SMatrix<f64, NX, NX>>() + size_of::<SMatrix<f64, NX, NU>>();

    /// The workspace of horizon `n` (with room for the trial's linearizations when
    /// `trial_lin`), allocated fallibly: [`InputError::TooLarge`] above the byte budget
    /// (before anything is allocated), [`InputError::OutOfMemory`] when the allocator
    /// refuses.
    pub(super) fn new(n: usize, trial_lin: bool) -> Result<Self, InputError> {
        Self::check_size(n, trial_lin)?;
        let h = "horizon";
        Ok(Self {
            x: try_vec(h, n + 1, SVector::zeros())?,
            u: try_vec(h, n, SVector::zeros())?,
            data: try_vec(h, n, D::default())?,
            xt: try_vec(h, n + 1, SVector::zeros())?,
            ut: try_vec(h, n, SVector::zeros())?,
            datat: try_vec(h, n, D::default())?,
            a: try_vec(h, n, SMatrix::zeros())?,
            b: try_vec(h, n, SMatrix::zeros())?,
            kproj: try_vec(h, n, SMatrix::zeros())?,
            qx: try_vec(h, n + 1, SVector::zeros())?,
            ru: try_vec(h, n, SVector::zeros())?,
            qxx: try_vec(h, n + 1, SMatrix::zeros())?,
            sxu: try_vec(h, n, SMatrix::zeros())?,
            ruu: try_vec(h, n, SMatrix::zeros())?,
            klq: try_vec(h, n, SMatrix::zeros())?,
            clq: try_vec(h, n, SVector::zeros())?,
            dx: try_vec(h, n + 1, SVector::zeros())?,
            du: try_vec(h, n, SVector::zeros())?,
            z: try_vec(h, n + 1, SVector::zeros())?,
            at: try_vec(h, if trial_lin { n } else { 0 }, SMatrix::zeros())?,
            bt: try_vec(h, if trial_lin { n } else { 0 }, SMatrix::zeros())?,
            trial_linearized: false,
            spare_linearized: false,
            linearized: false,
        })
    }

    /// [`InputError::TooLarge`] when a workspace of horizon `n` exceeds the byte budget.
    fn check_size(n: usize, trial_lin: bool) -> Result<(), InputError> {
        let per_stage = Self::STAGE_BYTES + if trial_lin { Self::TRIAL_LIN_BYTES } else { 0 };
        let limit = MAX_WORKSPACE_BYTES / per_stage.max(1);
        if n > limit {
            return Err(InputError::TooLarge {
                name: "horizon",
                limit,
                got: n,
            });
        }
        Ok(())
    }

    /// Makes or frees the room for the trial's linearizations (outside a solve).
    pub(super) fn set_trial_lin(&mut self, trial_lin: bool) -> Result<(), InputError> {
        let n = self.u.len();
        if trial_lin == (self.at.len() == n && n > 0) {
            return Ok(());
        }
        if trial_lin {
            Self::check_size(n, true)?;
            self.at = try_vec("horizon", n, SMatrix::zeros())?;
            self.bt = try_vec("horizon", n, SMatrix::zeros())?;
        } else {
            self.at = Vec::new();
            self.bt = Vec::new();
        }
        self.trial_linearized = false;
        self.spare_linearized = false;
        Ok(())
    }

    /// Makes the trial buffers the current iterate (its linearization stays in `at`, `bt`
    /// when the workers computed it behind the projection: `a`, `b` keep the last
    /// direction's until the next direction takes it, [`Workspace::take_spare_linearization`]).
    pub(super) fn accept_trial(&mut self) {
        std::mem::swap(&mut self.x, &mut self.xt);
        std::mem::swap(&mut self.u, &mut self.ut);
        std::mem::swap(&mut self.data, &mut self.datat);
        self.spare_linearized = self.trial_linearized;
        self.trial_linearized = false;
        self.linearized = false;
    }

    /// Whether `a`, `b` hold the iterate's linearization, moving it there from `at`, `bt`
    /// if the workers computed it.
    pub(super) fn take_spare_linearization(&mut self) -> bool {
        if self.spare_linearized {
            std::mem::swap(&mut self.a, &mut self.at);
            std::mem::swap(&mut self.b, &mut self.bt);
            self.spare_linearized = false;
            self.linearized = true;
        }
        self.linearized
    }

    /// Forgets every stored linearization (the iterate or the system changed).
    pub(super) fn forget_linearizations(&mut self) {
        self.trial_linearized = false;
        self.spare_linearized = false;
        self.linearized = false;
    }
}

/// Makes room for the history of a solve of `max_iterations` steps (one entry per
/// direction: at most `max_iterations + 1`), fallibly.
pub(super) fn reserve_history(
    h: &mut Vec<HistoryEntry>,
    max_iterations: usize,
) -> Result<(), InputError> {
    let need = max_iterations.saturating_add(1);
    let more = need.saturating_sub(h.len());
    h.try_reserve_exact(more)
        .map_err(|_| InputError::OutOfMemory {
            name: "max_iterations",
            bytes: need.saturating_mul(size_of::<HistoryEntry>()),
        })
}
