//! Overlapping Schwarz preconditioners over processes: each process factorises the matrix
//! of its own and halo particles (the principal submatrix of S or A on those rows), and
//! every application exchanges the residual's halo entries first.
//!
//! - [`Overlap::Additive`] (symmetric, for CG and MINRES): z = sum_p R_p^T M_p^-1 R_p r,
//!   the halo parts of each process's correction sent back to their owners and added;
//! - [`Overlap::Restricted`] (RAS, for GMRES and BiCGSTAB): each process keeps its own rows
//!   of M_p^-1 R_p r only (no return message; not symmetric).
//!
//! Without overlap ([`Overlap::None`]) a process factorises its own block only: block
//! Jacobi over processes.

use std::sync::Mutex;

use super::comm::Comm;
use super::local::LocalSystem;
use crate::precond::Preconditioner;

crate::named_enum! {
    /// How far a process's block of the preconditioner reaches past its own particles.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
    pub enum Overlap("overlap") {
        /// Own rows only: block Jacobi over processes.
        None = "none",
        /// Own and halo rows, corrections added back (symmetric).
        Additive = "additive",
        /// Own and halo rows, own corrections kept (restricted additive Schwarz).
        Restricted = "restricted",
    }
}

impl Overlap {
    /// Additive for the symmetric form's methods (CG, MINRES: their theory needs a
    /// symmetric positive definite preconditioner), restricted for GMRES and BiCGSTAB.
    ///
    /// Restricted Schwarz under CG is allowed ([`DistributedSolver::set_overlap`](super::DistributedSolver::set_overlap))
    /// and outside CG's theory: on the paper's shear run at P = 2 it takes the one-process
    /// iteration counts where additive Schwarz takes 1.7x, and on a smaller, rougher run at
    /// P = 4 it stagnates (docs/scaling.md). Every solve's residual is checked afresh either
    /// way.
    pub fn default_for(solver: crate::solver::SolverKind) -> Self {
        match solver.form() {
            crate::operator::Form::Symmetric => Overlap::Additive,
            crate::operator::Form::Average => Overlap::Restricted,
        }
    }
}

/// A preconditioner over own and halo rows, applied as [`Overlap`] says.
pub struct Schwarz<'a, const D: usize> {
    local: &'a LocalSystem<D>,
    inner: Box<dyn Preconditioner + Send>,
    comm: &'a dyn Comm,
    additive: bool,
    scratch: Mutex<[Vec<f64>; 5]>,
}

impl<'a, const D: usize> Schwarz<'a, D> {
    /// `inner` factorises the matrix of all the local rows (own and halo).
    pub fn new(
        local: &'a LocalSystem<D>,
        inner: Box<dyn Preconditioner + Send>,
        comm: &'a dyn Comm,
        additive: bool,
    ) -> Self {
        Schwarz {
            local,
            inner,
            comm,
            additive,
            scratch: Mutex::new(Default::default()),
        }
    }
}

impl<const D: usize> Preconditioner for Schwarz<'_, D> {
    fn apply(&self, r: &[f64], z: &mut [f64], ncols: usize) {
        let mut guard = self.scratch.lock().unwrap_or_else(|e| e.into_inner());
        let [rl, zl, recv, send, halo] = &mut *guard;
        self.local.fill_local(self.comm, r, ncols, rl, recv, send);
        zl.resize(rl.len(), 0.0);
        self.inner.apply(rl, zl, ncols);
        self.local.own_rows(zl, ncols, z);
        if self.additive {
            halo.resize(self.local.halo.len() * ncols, 0.0);
            for (j, &s) in self.local.halo_slot.iter().enumerate() {
                let s = s as usize;
                halo[j * ncols..(j + 1) * ncols].copy_from_slice(&zl[s * ncols..(s + 1) * ncols]);
            }
            self.local
                .halo
                .exchange_reverse(self.comm, halo, ncols, z, recv);
        }
    }

    fn name(&self) -> &str {
        self.inner.name()
    }
}
