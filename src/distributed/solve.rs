//! The Eq. (1) solve over processes: the Krylov methods unchanged, their dot products
//! completed over the processes ([`CommReduction`]), the operator distributed
//! ([`DistributedOperator`]), the preconditioner per process (block Jacobi over processes:
//! each factorises its own block of the matrix, the couplings to other processes' rows
//! dropped, i.e. additive Schwarz without overlap), and the true residual global.

use std::sync::Arc;
use std::time::Instant;

use super::comm::{agree, max_over_ranks, sum_in_rank_order, Comm, CommReduction};
use super::local::LocalSystem;
use super::operator::DistributedOperator;
use super::schwarz::{Overlap, Schwarz};
use crate::error::{check_finite, check_len, Error, Result};
use crate::neighbours::spatial_blocks;
use crate::operator::{self, CachedWeights, Form, LinearOperator, Strategy};
use crate::par::Par;
use crate::precond::{self, PrecondKind, Preconditioner};
use crate::solver::{krylov, LinearSystem, SolveStats, SolverKind, Workspace};
use crate::velocity::{
    check_strategy, residual_sums, solve_checked, Residual, VelocitySolverOptions,
};

/// Solves A xdot = v for the own rows of a [`LocalSystem`], configuration after
/// configuration, keeping its workspace. Every call is collective.
#[derive(Debug)]
pub struct DistributedSolver {
    opts: VelocitySolverOptions,
    par: Par,
    comm: Arc<dyn Comm>,
    ws: Workspace,
    last_shift: Option<f64>,
    overlap: Overlap,
    rhs: Vec<f64>,
    weights: Vec<f64>,
    check: Vec<f64>,
}

impl DistributedSolver {
    /// A solver with the options of the one-process [`VelocitySolver`](crate::velocity::VelocitySolver).
    /// Errors: the direct method (it needs the whole matrix on one process), or options the
    /// one-process solver refuses.
    pub fn new(opts: VelocitySolverOptions, par: Par, comm: Arc<dyn Comm>) -> Result<Self> {
        crate::velocity::VelocitySolver::new(opts, par)?;
        if opts.solver == SolverKind::Direct {
            return Err(Error::invalid(
                "solver",
                "the direct method does not run distributed: use cg, gmres, minres or bicgstab",
            ));
        }
        let reduction: Arc<dyn crate::solver::Reduction> = Arc::new(CommReduction(comm.clone()));
        Ok(DistributedSolver {
            opts,
            par,
            ws: Workspace::with_reduction(par, Some(reduction)),
            comm,
            last_shift: None,
            overlap: Overlap::default_for(opts.solver),
            rhs: Vec::new(),
            weights: Vec::new(),
            check: Vec::new(),
        })
    }

    /// The options.
    pub fn options(&self) -> &VelocitySolverOptions {
        &self.opts
    }

    /// How far each process's block of the preconditioner reaches ([`Overlap::default_for`]
    /// the solver by default).
    pub fn set_overlap(&mut self, overlap: Overlap) {
        self.overlap = overlap;
    }

    /// The overlap in use.
    pub fn overlap(&self) -> Overlap {
        self.overlap
    }

    /// Solves for the own rows (`v`, `xdot`: own particles × `ncols`), from the values in
    /// `xdot`. The statistics are global (iterations of the one solve, residuals over all
    /// rows) and the same on every process; so is the outcome.
    pub fn solve<const D: usize>(
        &mut self,
        local: &LocalSystem<D>,
        v: &[f64],
        xdot: &mut [f64],
        ncols: usize,
    ) -> Result<SolveStats> {
        let comm = self.comm.clone();
        let comm = &*comm;
        let checked = (|| {
            let n = local.own_len();
            check_len("fluid velocity", n * ncols, v.len())?;
            check_len("particle velocity", n * ncols, xdot.len())?;
            check_finite("fluid velocity", v)?;
            check_finite("initial particle velocity", xdot)
        })();
        agree(comm, checked)?;
        let form = self.opts.solver.form();
        let setup_start = Instant::now();
        let kind = self.opts.precond_for(D, local.n_global);
        let weights = CachedWeights::new(&local.config, form);
        let pc = agree(comm, self.preconditioner(local, &weights, kind, comm))?;
        self.last_shift = pc.diagonal_shift();
        let setup = setup_start.elapsed().as_secs_f64();
        self.prepare_rhs(local, v, ncols, form);
        let other;
        let inner: &dyn LinearOperator = if self.opts.strategy == Strategy::CachedWeights {
            &weights
        } else {
            other = agree(
                comm,
                operator::build(&local.config, self.opts.strategy, form),
            )?;
            &*other
        };
        let op = DistributedOperator::new(local, inner, comm);
        let sys = LinearSystem {
            op: &op,
            b: &self.rhs,
            ncols,
            weights: (form == Form::Symmetric).then_some(&self.weights[..]),
        };
        let check_op = agree(
            comm,
            operator::build(
                &local.config,
                check_strategy(self.opts.strategy),
                Form::Average,
            ),
        )?;
        let check = DistributedOperator::new(local, &*check_op, comm);
        let (method, joint) = (self.opts.solver, self.opts.krylov.joint);
        let (ws, scratch) = (&mut self.ws, &mut self.check);
        solve_checked(
            &self.opts.krylov,
            setup,
            xdot,
            |opts, xdot| {
                let result = krylov(method, &sys, &*pc, xdot, opts, ws, None);
                // The methods decide on global sums, so every process stops alike; only a
                // non-finite value found in one process's rows can make outcomes differ.
                // Then every process stops with an error that skips the (collective) check.
                let outcome = match &result {
                    Ok(_) => 0.0,
                    Err(Error::Solver { .. }) => 1.0,
                    Err(_) => 2.0,
                };
                let mut all = vec![0.0; comm.size()];
                comm.all_gather(&[outcome], &mut all);
                if all.iter().all(|&o| o == all[0]) {
                    return result;
                }
                Err(Error::Distributed {
                    rank: all.iter().position(|&o| o != 0.0).unwrap_or(0),
                    message: match result {
                        Err(e) => e.to_string(),
                        Ok(_) => "the solve stopped there (non-finite values in its rows)".into(),
                    },
                })
            },
            |xdot, stats| {
                let r = global_residual(comm, &check, v, xdot, ncols, scratch);
                stats.operator_applications += 1;
                (stats.true_residual, stats.true_residual_inf) = r.pick(joint);
                Ok(())
            },
        )
    }

    /// This process's block of the preconditioner: `kind` built from the own rows and
    /// columns of the assembled matrix.
    fn preconditioner<'a, const D: usize>(
        &self,
        local: &'a LocalSystem<D>,
        weights: &CachedWeights,
        kind: PrecondKind,
        comm: &'a dyn Comm,
    ) -> Result<Box<dyn Preconditioner + 'a>> {
        if kind == PrecondKind::None {
            return Ok(Box::new(precond::Identity));
        }
        // A diagonal needs no overlap: without one it is the one-process Jacobi exactly.
        let overlap =
            self.overlap != Overlap::None && comm.size() > 1 && kind != PrecondKind::Jacobi;
        let all: Vec<u32> = (0..local.config.len() as u32).collect();
        let rows = if overlap { &all } else { &local.own_slot };
        let block = own_block(weights, rows);
        let blocks = (kind == PrecondKind::BlockJacobi).then(|| {
            let pos: Vec<[f64; D]> = rows
                .iter()
                .map(|&s| local.config.particles().positions()[s as usize])
                .collect();
            spatial_blocks(
                &pos,
                local.config.domain(),
                self.opts.precond_options.block_size,
            )
        });
        let mut options = self.opts.precond_options;
        options.ic_shift_hint = options.ic_shift_hint.or(self.last_shift);
        let pc = precond::build(
            kind,
            &block,
            weights.form() == Form::Symmetric,
            blocks,
            &options,
            self.par,
        )?;
        Ok(if overlap {
            Box::new(Schwarz::new(
                local,
                pc,
                comm,
                self.overlap == Overlap::Additive,
            ))
        } else {
            pc
        })
    }

    fn prepare_rhs<const D: usize>(
        &mut self,
        local: &LocalSystem<D>,
        v: &[f64],
        k: usize,
        form: Form,
    ) {
        let (m, rho) = (local.config.particles().masses(), local.config.density());
        self.rhs.resize(v.len(), 0.0);
        self.weights.clear();
        for (i, &s) in local.own_slot.iter().enumerate() {
            let s = s as usize;
            let scale = match form {
                Form::Symmetric => m[s] * rho[s],
                Form::Average => 1.0,
            };
            for c in 0..k {
                self.rhs[i * k + c] = match form {
                    Form::Symmetric => scale * v[i * k + c],
                    Form::Average => v[i * k + c],
                };
            }
            self.weights.push(1.0 / (m[s] * rho[s]));
        }
    }
}

/// The rows and columns `own_slot` of the local matrix, renumbered in that order.
fn own_block(weights: &CachedWeights, own_slot: &[u32]) -> sprs::CsMat<f64> {
    let full = weights.to_csr();
    let mut own_of = vec![u32::MAX; full.rows()];
    for (k, &s) in own_slot.iter().enumerate() {
        own_of[s as usize] = k as u32;
    }
    let (mut indptr, mut indices, mut data) = (vec![0usize], Vec::new(), Vec::new());
    for &s in own_slot {
        let row = full.outer_view(s as usize).expect("a row of the matrix");
        for (j, &w) in row.iter() {
            let k = own_of[j];
            if k != u32::MAX {
                indices.push(k as usize);
                data.push(w);
            }
        }
        indptr.push(indices.len());
    }
    let n = own_slot.len();
    sprs::CsMat::new((n, n), indptr, indices, data)
}

/// ||v − A xdot|| / ||v|| over all rows (2-norm and max norm, per column and joint), as
/// [`crate::velocity::residual_of`] computes it on one process (the sums completed in rank
/// order, the maxima exact).
pub fn global_residual(
    comm: &dyn Comm,
    a: &dyn LinearOperator,
    v: &[f64],
    xdot: &[f64],
    k: usize,
    scratch: &mut Vec<f64>,
) -> Residual {
    let n = a.nrows();
    scratch.resize(n * k, 0.0);
    a.apply(xdot, scratch, k);
    for (e, vv) in scratch.iter_mut().zip(v) {
        *e = vv - *e;
    }
    let (mut sums, mut maxima) = residual_sums(scratch, v, k);
    sum_in_rank_order(comm, &mut sums);
    max_over_ranks(comm, &mut maxima);
    Residual::from_sums(&sums, &maxima)
}
