//! Krylov solvers for A xdot = v (or S xdot = b), sharing one options type, one statistics
//! type, one stop-reason enum and one workspace type.
//!
//! - [`cg`]: preconditioned conjugate gradients (SPD operator and preconditioner);
//! - [`gmres`]: restarted, right-preconditioned GMRES(m);
//! - [`minres`]: MINRES for symmetric indefinite operators (SPD preconditioner);
//! - [`bicgstab`]: BiCGSTAB for nonsymmetric operators;
//! - [`SolverKind::Direct`]: a faer sparse factorisation, the reference answer.
//!
//! They know operators and preconditioners only, never particles:
//! [`crate::velocity::VelocitySolver`] applies them to Eq. (1).

mod bicgstab;
mod blas;
mod cg;
mod columns;
mod gmres;
mod minres;
mod monitor;
mod options;
mod reduction;
mod stats;
mod tracker;
mod workspace;

pub use bicgstab::bicgstab;
pub use cg::cg;
pub use gmres::gmres;
pub use minres::minres;
pub use monitor::{Control, Monitor, Progress};
pub use options::SolverOptions;
pub use reduction::Reduction;
pub use stats::{SolveStats, StopReason};
pub use workspace::Workspace;

use crate::error::{Error, Result};
use crate::operator::{Form, LinearOperator};
use crate::precond::{PrecondKind, Preconditioner};

/// A linear system Op x = b on blocks of `ncols` columns, with convergence measured in the
/// weighted norm ||W r||_2 / ||W b||_2 (W = diag(weights), identity when `None`).
///
/// For the symmetric form of Eq. (1), weights 1 / (m_i rho_i) make ||W (b - S x)|| equal
/// ||v - A x||, so every method stops on the residual of Eq. (1) itself.
#[derive(Clone, Copy)]
pub struct LinearSystem<'a> {
    /// The operator.
    pub op: &'a dyn LinearOperator,
    /// The right-hand side, N x ncols row-major.
    pub b: &'a [f64],
    /// Number of columns.
    pub ncols: usize,
    /// Per-row residual weights (positive), or `None`.
    pub weights: Option<&'a [f64]>,
}

crate::named_enum! {
    /// The solution methods.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
    pub enum SolverKind("solver") {
        /// Conjugate gradients on S.
        Cg = "cg",
        /// GMRES(m) on A.
        Gmres = "gmres",
        /// MINRES on S.
        Minres = "minres",
        /// BiCGSTAB on A.
        Bicgstab = "bicgstab",
        /// Sparse Cholesky of S (LU fallback).
        Direct = "direct",
    }
}

impl SolverKind {
    /// Which form of Eq. (1) the method solves.
    pub fn form(self) -> Form {
        match self {
            SolverKind::Cg | SolverKind::Minres | SolverKind::Direct => Form::Symmetric,
            SolverKind::Gmres | SolverKind::Bicgstab => Form::Average,
        }
    }

    /// Whether `pc` is a sound preconditioner for this method (CG and MINRES need an SPD one;
    /// incomplete Cholesky needs a symmetric matrix; the direct method takes none).
    pub fn accepts(self, pc: PrecondKind) -> bool {
        match self {
            SolverKind::Cg | SolverKind::Minres => pc.is_symmetric(),
            SolverKind::Gmres | SolverKind::Bicgstab => pc.suits_nonsymmetric(),
            SolverKind::Direct => pc == PrecondKind::None,
        }
    }
}

/// Every sound (solver, preconditioner) pair ([`SolverKind::accepts`]), solvers in the order
/// of [`SolverKind::ALL`], preconditioners in that of [`PrecondKind::ALL`].
pub fn sound_pairs() -> Vec<(SolverKind, PrecondKind)> {
    SolverKind::ALL
        .into_iter()
        .flat_map(|m| {
            PrecondKind::ALL
                .into_iter()
                .filter(move |&p| m.accepts(p))
                .map(move |p| (m, p))
        })
        .collect()
}

/// Runs the Krylov `method` on `sys` (not [`SolverKind::Direct`], which needs a matrix).
pub fn krylov(
    method: SolverKind,
    sys: &LinearSystem<'_>,
    pc: &dyn Preconditioner,
    x: &mut [f64],
    opts: &SolverOptions,
    ws: &mut Workspace,
    monitor: Option<Monitor<'_>>,
) -> Result<SolveStats> {
    match method {
        SolverKind::Cg => cg(sys, pc, x, opts, ws, monitor),
        SolverKind::Gmres => gmres(sys, pc, x, opts, ws, monitor),
        SolverKind::Minres => minres(sys, pc, x, opts, ws, monitor),
        SolverKind::Bicgstab => bicgstab(sys, pc, x, opts, ws, monitor),
        SolverKind::Direct => Err(Error::invalid(
            "method",
            "the direct method needs an assembled matrix: use VelocitySolver",
        )),
    }
}
