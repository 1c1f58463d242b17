//! Krylov solvers for A xdot = v (or S xdot = b), sharing one options type, one statistics
//! type, one stop-reason enum and one workspace type.
//!
//! - [`cg`]: preconditioned conjugate gradients (SPD operator and preconditioner);
//! - [`gmres`]: restarted, right-preconditioned GMRES(m);
//! - [`minres`]: MINRES for symmetric indefinite operators (SPD preconditioner);
//! - [`bicgstab`]: BiCGSTAB for nonsymmetric operators;
//! - [`Method::Direct`]: a faer sparse factorisation, the reference answer.
//!
//! [`VelocitySolver`] wraps them for Eq. (1): it picks the form (S for CG and MINRES, A for
//! GMRES and BiCGSTAB), builds and keeps the preconditioner, warm-starts, and measures the
//! final residual ||v - A xdot|| by a fresh application of the matrix-free A.

mod bicgstab;
mod blas;
mod cg;
mod gmres;
mod minres;
mod monitor;
mod options;
mod stats;
mod tracker;
mod velocity;
mod workspace;

pub use bicgstab::bicgstab;
pub use cg::cg;
pub use gmres::gmres;
pub use minres::minres;
pub use monitor::{Control, Monitor, Progress};
pub use options::SolverOptions;
pub use stats::{SolveStats, StopReason};
pub use velocity::{VelocitySolver, VelocitySolverConfig};
pub use workspace::Workspace;

use std::fmt;
use std::str::FromStr;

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

/// The solution methods.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Method {
    /// Conjugate gradients on S.
    Cg,
    /// GMRES(m) on A.
    Gmres,
    /// MINRES on S.
    Minres,
    /// BiCGSTAB on A.
    Bicgstab,
    /// Sparse Cholesky of S (LU fallback).
    Direct,
}

impl Method {
    /// Every method.
    pub const ALL: [Method; 5] = [
        Method::Cg,
        Method::Gmres,
        Method::Minres,
        Method::Bicgstab,
        Method::Direct,
    ];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Method::Cg => "cg",
            Method::Gmres => "gmres",
            Method::Minres => "minres",
            Method::Bicgstab => "bicgstab",
            Method::Direct => "direct",
        }
    }

    /// Which form of Eq. (1) the method solves.
    pub fn form(self) -> Form {
        match self {
            Method::Cg | Method::Minres | Method::Direct => Form::Symmetric,
            Method::Gmres | Method::Bicgstab => Form::Average,
        }
    }

    /// Whether `pc` is a sound preconditioner for this method (CG and MINRES need an SPD one;
    /// incomplete Cholesky needs a symmetric matrix; the direct method takes none).
    pub fn accepts(self, pc: PrecondKind) -> bool {
        match self {
            Method::Cg | Method::Minres => pc.is_symmetric(),
            Method::Gmres | Method::Bicgstab => pc.suits_nonsymmetric(),
            Method::Direct => pc == PrecondKind::None,
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.name())
    }
}

impl FromStr for Method {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        crate::error::parse_name("solver", s, &Method::ALL, Method::name)
    }
}

/// Runs the Krylov `method` on `sys` (not [`Method::Direct`], which needs a matrix).
pub fn krylov(
    method: Method,
    sys: &LinearSystem<'_>,
    pc: &dyn Preconditioner,
    x: &mut [f64],
    opts: &SolverOptions,
    ws: &mut Workspace,
    monitor: Option<Monitor<'_>>,
) -> Result<SolveStats> {
    match method {
        Method::Cg => cg(sys, pc, x, opts, ws, monitor),
        Method::Gmres => gmres(sys, pc, x, opts, ws, monitor),
        Method::Minres => minres(sys, pc, x, opts, ws, monitor),
        Method::Bicgstab => bicgstab(sys, pc, x, opts, ws, monitor),
        Method::Direct => Err(Error::invalid(
            "method",
            "the direct method needs an assembled matrix: use VelocitySolver",
        )),
    }
}
