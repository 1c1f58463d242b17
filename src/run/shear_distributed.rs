//! The paper's shear run over processes: every scheme of [`run_shear`](crate::run::run_shear)
//! with the particles spread by the [`Decomposition`], migrating after every step, the
//! decomposition re-cut when the counts drift apart, and Eq. (1) solved by the
//! [`DistributedSolver`].
//!
//! Output is gathered: at each output time every process receives the whole state (in id
//! order) and computes the same diagnostics, and process 0 writes the files, so a
//! distributed run writes exactly the files of a one-process run. That costs N values per
//! process per output time: right for the sizes run here, not for 10^8 particles, where one
//! file per process with an index would replace it.

use std::sync::Arc;

use super::shear::{run_shear_with, shear_snapshot, Progress, ShearStart, ShearStepper};
use super::{ShearOptions, ShearResult};
use crate::diagnostics::SolveRecord;
use crate::distributed::{
    agree, gather_counts, global_residual, max_over_ranks, Comm, Decomposition,
    DistributedOperator, DistributedOptions, DistributedSolver, LocalSystem, MigrationStats,
    OwnedParticles,
};
use crate::error::{Error, Result};
use crate::geometry::Domain;
use crate::integrate::{Integrator, System};
use crate::io::snapshot::Snapshot;
use crate::kernel::Kernel;
use crate::operator::{self, Form, Strategy};
use crate::par::Par;
use crate::problems::shear_velocity;
use crate::scheme::{same_bits, SchemeKind, VelocityMode};

/// [`run_shear`](crate::run::run_shear) over the processes of `comm`: the same options, the
/// same result on every process (process 0 writes the outputs). Only the prescribed
/// velocity runs distributed. Errors: as the one-process run, on every process alike, and
/// decompositions the particles do not allow (more processes than particles, a halo wider
/// than [`DistributedOptions::max_halo_ratio`]).
pub fn run_shear_distributed<const D: usize>(
    opts: &ShearOptions,
    comm: Arc<dyn Comm>,
    dist: &DistributedOptions,
    par: Par,
    progress: &mut (dyn FnMut(Progress) + Send),
) -> Result<ShearResult> {
    if opts.velocity != VelocityMode::Prescribed {
        return Err(Error::invalid(
            "velocity",
            "only the prescribed velocity runs distributed",
        ));
    }
    let kernel = Kernel::new(opts.kernel, D)?;
    let domain = Domain::<D>::periodic_unit();
    let writes = comm.rank() == 0;
    let dist = *dist;
    // The schemes one after the other: the processes' collectives must come in one order.
    run_shear_with::<D>(opts, writes, false, progress, &mut |opts, kind, start| {
        let stepper =
            DistributedStepper::new(comm.clone(), opts, kind, start, domain, kernel, par, dist)?;
        Ok(Box::new(stepper))
    })
}

/// One scheme's shear run on one process: its particles, the decomposition, the solver,
/// the integrator (prescribed velocity).
pub struct DistributedStepper<const D: usize> {
    comm: Arc<dyn Comm>,
    own: OwnedParticles<D>,
    decomposition: Decomposition,
    domain: Domain<D>,
    kernel: Kernel,
    par: Par,
    dist: DistributedOptions,
    integrator: Integrator,
    solver: Option<DistributedSolver>,
    records: Vec<SolveRecord>,
    record: bool,
    /// The output time's evaluation (t, own positions, its solve), for the next step's
    /// first stage at the same state.
    held: Option<(f64, Vec<f64>, Option<SolveRecord>)>,
    stats: MigrationStats,
}

impl<const D: usize> DistributedStepper<D> {
    /// Every process takes an equal slice of ids, then the curve is cut and the particles
    /// go to their owners. Collective.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        comm: Arc<dyn Comm>,
        opts: &ShearOptions,
        kind: SchemeKind,
        start: &ShearStart,
        domain: Domain<D>,
        kernel: Kernel,
        par: Par,
        dist: DistributedOptions,
    ) -> Result<Self> {
        let (own, decomposition) = OwnedParticles::distribute(
            &*comm,
            &start.x,
            &start.v,
            &start.xdot,
            &start.masses,
            &start.h,
            &domain,
        )?;
        let solver = match kind {
            SchemeKind::MassConserving => {
                let mut solver = DistributedSolver::new(opts.solver, par, comm.clone())?;
                if let Some(o) = dist.overlap {
                    solver.set_overlap(o);
                }
                Some(solver)
            }
            SchemeKind::Standard => None,
        };
        let len = own.x.len();
        Ok(DistributedStepper {
            integrator: Integrator::new(opts.integrator, len, len),
            comm,
            own,
            decomposition,
            domain,
            kernel,
            par,
            dist,
            solver,
            records: Vec::new(),
            record: true,
            held: None,
            stats: MigrationStats::default(),
        })
    }

    /// The particles this process owns now.
    pub fn owned(&self) -> &OwnedParticles<D> {
        &self.own
    }

    /// The decomposition now.
    pub fn decomposition(&self) -> &Decomposition {
        &self.decomposition
    }

    /// Migration figures so far.
    pub fn migration(&self) -> &MigrationStats {
        &self.stats
    }

    /// The shear run's start for `kind` (the initial condition of `opts`, its velocity the
    /// warm start), spread over the processes. Collective.
    pub fn for_shear(
        comm: Arc<dyn Comm>,
        opts: &ShearOptions,
        kind: SchemeKind,
        dist: DistributedOptions,
        par: Par,
    ) -> Result<Self> {
        let pos = super::shear::initial_positions::<D>(opts)?;
        let p = crate::problems::unit_box_particles(pos, opts.h_factor)?;
        let x: Vec<f64> = p.positions().iter().flatten().copied().collect();
        let v: Vec<f64> = p.positions().iter().flat_map(shear_velocity::<D>).collect();
        let start = ShearStart {
            xdot: v.clone(),
            v,
            x,
            masses: p.masses().to_vec(),
            h: p.h().to_vec(),
        };
        let kernel = Kernel::new(opts.kernel, D)?;
        Self::new(
            comm,
            opts,
            kind,
            &start,
            Domain::periodic_unit(),
            kernel,
            par,
            dist,
        )
    }

    /// One step of the integrator from t to t + dt, then the migration. Collective.
    pub fn advance(&mut self, t: f64, dt: f64) -> Result<()> {
        ShearStepper::step(self, t, dt)
    }

    /// The local configuration of the own positions, the fluid velocity sampled there, and
    /// (mass-conserving) the solve into `own.xdot`, recorded at `t` when `record` is set,
    /// held for the next stage at the same state when it is not.
    fn evaluate(&mut self, t: f64) -> Result<LocalSystem<D>> {
        self.held = None;
        let local = LocalSystem::build(
            &*self.comm,
            &self.own,
            self.domain,
            self.kernel,
            self.par,
            self.dist.max_halo_ratio,
        )?;
        self.stats.max_halo = self.stats.max_halo.max(
            gather_counts(&*self.comm, local.halo.len())
                .into_iter()
                .max()
                .unwrap_or(0),
        );
        for (out, x) in self
            .own
            .v
            .chunks_exact_mut(D)
            .zip(self.own.x.chunks_exact(D))
        {
            out.copy_from_slice(&shear_velocity::<D>(&std::array::from_fn(|k| x[k])));
        }
        let record = match self.solver.as_mut() {
            None => {
                self.own.xdot.copy_from_slice(&self.own.v);
                None
            }
            Some(solver) => {
                let stats = solver.solve(&local, &self.own.v, &mut self.own.xdot, D)?;
                Some(SolveRecord::from_stats(t, &stats))
            }
        };
        if self.record {
            self.records.extend(record);
        } else {
            self.held = Some((t, self.own.x.clone(), record));
        }
        Ok(local)
    }

    /// After a step: particles to their owners, the curve re-cut when the counts drift
    /// apart. Collective.
    fn migrate(&mut self) -> Result<()> {
        self.own.migrate_balanced(
            &*self.comm,
            &mut self.decomposition,
            &self.domain,
            self.dist.rebalance_threshold,
            &mut self.stats,
        )?;
        let len = self.own.x.len();
        if self.integrator.position_len() != len {
            self.integrator = Integrator::new(self.integrator.method(), len, len);
        }
        Ok(())
    }
}

/// The integrators' view: the state is the own particles' positions and velocities.
impl<const D: usize> System for DistributedStepper<D> {
    fn rates(
        &mut self,
        t: f64,
        x: &[f64],
        _v: &[f64],
        dxdt: &mut [f64],
        dvdt: &mut [f64],
    ) -> Result<()> {
        self.own.x.copy_from_slice(x);
        // At the output time's state on every process (the first stage after an output),
        // its solve serves: what a second solve, warm started at the solution, would give.
        let same = self
            .held
            .as_ref()
            .is_some_and(|(th, xh, _)| th.to_bits() == t.to_bits() && same_bits(xh, x));
        let mut differs = [if same { 0.0 } else { 1.0 }];
        max_over_ranks(&*self.comm, &mut differs);
        match self.held.take() {
            Some((_, _, record)) if differs[0] == 0.0 => self.records.extend(record),
            _ => {
                self.evaluate(t)?;
            }
        }
        dxdt.copy_from_slice(&self.own.xdot);
        dvdt.fill(0.0);
        Ok(())
    }

    fn project(&mut self, x: &mut [f64]) -> Result<()> {
        agree(&*self.comm, self.domain.wrap_flat(x))
    }
}

impl<const D: usize> ShearStepper<D> for DistributedStepper<D> {
    fn output(
        &mut self,
        opts: &ShearOptions,
        kind: SchemeKind,
        t: f64,
        step: usize,
    ) -> Result<Snapshot> {
        self.record = false;
        let local = self.evaluate(t);
        self.record = true;
        let local = local?;
        let check = match kind {
            SchemeKind::MassConserving => {
                let a = agree(
                    &*self.comm,
                    operator::build(&local.config, Strategy::OnTheFly, Form::Average),
                )?;
                let op = DistributedOperator::new(&local, &*a, &*self.comm);
                global_residual(
                    &*self.comm,
                    &op,
                    &self.own.v,
                    &self.own.xdot,
                    D,
                    &mut Vec::new(),
                )
                .inf
            }
            SchemeKind::Standard => 0.0,
        };
        // Gather every particle, in id order: id, x, m, h, rho, v, xdot.
        let rec = 3 * D + 4;
        let rho = local.config.density();
        let mut mine = Vec::with_capacity(self.own.len() * rec);
        for (k, &s) in local.own_slot.iter().enumerate() {
            mine.push(self.own.ids[k] as f64);
            mine.extend_from_slice(&self.own.x[k * D..(k + 1) * D]);
            mine.push(self.own.m[k]);
            mine.push(self.own.h[k]);
            mine.push(rho[s as usize]);
            mine.extend_from_slice(&self.own.v[k * D..(k + 1) * D]);
            mine.extend_from_slice(&self.own.xdot[k * D..(k + 1) * D]);
        }
        let mut all = Vec::new();
        self.comm.all_gather_varcount(&mine, &mut all);
        let mut rows: Vec<&[f64]> = all.chunks_exact(rec).collect();
        rows.sort_unstable_by_key(|r| r[0] as u64);
        let col = |a: usize, w: usize| -> Vec<f64> {
            rows.iter()
                .flat_map(|r| r[a..a + w].iter().copied())
                .collect()
        };
        Ok(shear_snapshot(
            opts,
            kind,
            &self.domain,
            &self.kernel,
            (t, step, check),
            col(1, D),
            col(1 + D, 1),
            col(2 + D, 1),
            col(3 + D, 1),
            col(4 + D, D),
            col(4 + 2 * D, D),
        ))
    }

    fn step(&mut self, t: f64, dt: f64) -> Result<()> {
        let mut x = self.own.x.clone();
        let mut v = self.own.v.clone();
        let method = self.integrator.method();
        let mut integrator = std::mem::replace(&mut self.integrator, Integrator::new(method, 0, 0));
        let result = integrator.step(self, t, dt, &mut x, &mut v);
        self.integrator = integrator;
        result?;
        self.own.x = x;
        self.own.v = v;
        self.migrate()
    }

    fn courant_dt(&mut self, courant: f64, dt_max: f64) -> Result<f64> {
        // The fastest particle of each process, gathered: the one-process rule on them.
        let fastest = self
            .own
            .xdot
            .chunks_exact(D)
            .max_by(|a, b| {
                let n = |r: &[f64]| r.iter().map(|x| x * x).sum::<f64>();
                n(a).total_cmp(&n(b))
            })
            .map_or([0.0; D], |r| std::array::from_fn(|k| r[k]));
        let mut all = vec![0.0; D * self.comm.size()];
        self.comm.all_gather(&fastest, &mut all);
        let mut hmin = [self.own.h.iter().copied().fold(f64::MAX, f64::min)];
        hmin[0] = -hmin[0];
        max_over_ranks(&*self.comm, &mut hmin);
        crate::integrate::cfl_dt(courant, -hmin[0], &all, D, dt_max)
    }

    fn records(&self) -> Vec<SolveRecord> {
        self.records.clone()
    }

    fn settle(&mut self, written: Result<()>) -> Result<()> {
        agree(&*self.comm, written)
    }
}
