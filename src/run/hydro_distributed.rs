//! The hydrodynamic runs over processes: each process steps the particles it owns, with a
//! local configuration of its own particles and their halo ([`LocalSystem`]), Eq. (1) solved
//! by the [`DistributedSolver`], and the rates of [`crate::hydro`] on the own rows, the halo's
//! fields exchanged where a neighbour reads them. Particles migrate after every step, the
//! curve re-cut when the counts drift apart, as in the shear run.
//!
//! The halo's state (v, u, alpha) is exchanged once an evaluation; its density once (its
//! pressure and sound speed follow from the equation of state), its velocity gradient where
//! the viscosity switch reads it, and its acceleration for Cullen & Dehnen's switch. The
//! time step is the one-process rule on the maxima over processes. Diagnostics are
//! gathered: at each diagnostic time every process receives the whole state (in id order)
//! and computes the one-process diagnostics from it; the first process writes.

use std::sync::Arc;

use crate::diagnostics::SolveRecord;
use crate::distributed::{
    agree, global_residual, max_over_ranks, Comm, Decomposition, DistributedOperator,
    DistributedOptions, DistributedSolver, LocalSystem, MigrationStats, OwnedParticles,
};
use crate::error::Result;
use crate::geometry::Domain;
use crate::hydro::options::sink_of;
use crate::hydro::rates::{HaloSync, Rates};
use crate::hydro::system::{check_sink, park_in_sink, Cache};
use crate::hydro::{hydro_dt, HydroOptions, Layout};
use crate::integrate::{Integrator, System};
use crate::kernel::Kernel;
use crate::operator::{self, Form, Strategy};
use crate::par::Par;
use crate::scheme::SchemeKind;
use crate::velocity::VelocitySolverOptions;

use super::hydro::{HydroProblem, HydroRunOptions};
use super::hydro_stepper::{HydroStart, HydroStepper, HydroView};

/// One process's part of a hydrodynamic run.
pub(crate) struct DistributedHydro<const D: usize> {
    comm: Arc<dyn Comm>,
    /// Own particles; `extra` holds u (and alpha when a switch evolves it).
    own: OwnedParticles<D>,
    decomposition: Decomposition,
    domain: Domain<D>,
    kernel: Kernel,
    par: Par,
    dist: DistributedOptions,
    opts: HydroOptions,
    kind: SchemeKind,
    joint: bool,
    solver: Option<DistributedSolver>,
    integrator: Integrator,
    rates: Rates,
    records: Vec<SolveRecord>,
    stats: MigrationStats,
    h_min: f64,
    /// Of the last evaluation: the maxima over processes, the true residual, and the own
    /// particles' densities and pressures.
    vsig_max: f64,
    acc_max: f64,
    residual: f64,
    rho: Vec<f64>,
    p: Vec<f64>,
    /// The rates of the prepared state, handed to the integrator's first stage.
    cache: Option<Cache>,
}

impl<const D: usize> DistributedHydro<D> {
    /// The run of `kind` from `start` (whole, the same on every process), spread over the
    /// processes of `comm`. Collective.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        comm: Arc<dyn Comm>,
        dist: DistributedOptions,
        kind: SchemeKind,
        solver: VelocitySolverOptions,
        opts: &HydroRunOptions,
        problem: &HydroProblem<D>,
        kernel: Kernel,
        par: Par,
        start: HydroStart,
    ) -> Result<Self> {
        let hydro = opts.hydro;
        hydro.validate()?;
        let h_max = problem.h.iter().copied().fold(0.0, f64::max);
        check_sink(&hydro, kernel.support_over_h() * h_max)?;
        let n = problem.masses.len();
        let global = layout::<D>(n, &hydro);
        // u and alpha travel with each particle.
        let w = 1 + usize::from(global.alpha);
        let mut extra = vec![0.0; n * w];
        for i in 0..n {
            extra[i * w] = global.energies(&start.block)[i];
            if global.alpha {
                extra[i * w + 1] = global.alphas(&start.block)[i];
            }
        }
        let (own, decomposition) = OwnedParticles::distribute_with(
            &*comm,
            &start.x,
            global.velocities(&start.block),
            &start.xdot,
            &problem.masses,
            &problem.h,
            (&extra, w),
            &problem.domain,
        )?;
        let joint = solver.krylov.joint;
        let solver = match kind {
            SchemeKind::MassConserving => {
                let mut s = DistributedSolver::new(solver, par, comm.clone())?;
                if let Some(o) = dist.overlap {
                    s.set_overlap(o);
                }
                Some(s)
            }
            SchemeKind::Standard => None,
        };
        let mine = layout::<D>(own.len(), &hydro);
        Ok(DistributedHydro {
            integrator: Integrator::new(opts.integrator, own.x.len(), mine.len()),
            comm,
            own,
            decomposition,
            domain: problem.domain,
            kernel,
            par,
            dist,
            opts: hydro,
            kind,
            joint,
            solver,
            rates: Rates::default(),
            records: Vec::new(),
            stats: MigrationStats::default(),
            h_min: problem.h.iter().copied().fold(f64::MAX, f64::min),
            vsig_max: 0.0,
            acc_max: 0.0,
            residual: 0.0,
            rho: Vec::new(),
            p: Vec::new(),
            cache: None,
        })
    }

    /// The own state as the integrators see it: positions and the block (v, u, alpha).
    fn state(&self) -> (Vec<f64>, Vec<f64>) {
        let mine = layout::<D>(self.own.len(), &self.opts);
        let w = self.own.extra_width;
        let mut block = Vec::with_capacity(mine.len());
        block.extend_from_slice(&self.own.v);
        block.extend(self.own.extra.chunks_exact(w).map(|e| e[0]));
        if mine.alpha {
            block.extend(self.own.extra.chunks_exact(w).map(|e| e[1]));
        }
        (self.own.x.clone(), block)
    }

    /// Takes the integrators' state back into the own particles.
    fn set_state(&mut self, x: &[f64], block: &[f64]) {
        let mine = layout::<D>(self.own.len(), &self.opts);
        let w = self.own.extra_width;
        self.own.x.copy_from_slice(x);
        self.own.v.copy_from_slice(mine.velocities(block));
        for (i, e) in self.own.extra.chunks_exact_mut(w).enumerate() {
            e[0] = mine.energies(block)[i];
            if mine.alpha {
                e[1] = mine.alphas(block)[i];
            }
        }
    }

    /// The rates at (t, x, block) of the own particles; with `check`, the solve's true
    /// residual over the processes. Collective.
    fn evaluate(
        &mut self,
        t: f64,
        x: &[f64],
        block: &[f64],
        dxdt: &mut [f64],
        dvdt: &mut [f64],
        check: bool,
    ) -> Result<()> {
        self.set_state(x, block);
        let comm = self.comm.clone();
        let comm = &*comm;
        let local = LocalSystem::build(
            comm,
            &self.own,
            self.domain,
            self.kernel,
            self.par,
            self.dist.max_halo_ratio,
        )?;
        if let Some(solver) = self.solver.as_mut() {
            let stats = solver.solve(&local, &self.own.v, &mut self.own.xdot, D)?;
            self.records.push(SolveRecord::from_stats(t, &stats));
        } else {
            self.own.xdot.copy_from_slice(&self.own.v);
        }
        // The local state: own (v, u, alpha) and the halo's, exchanged.
        let mine = layout::<D>(self.own.len(), &self.opts);
        let nl = local.config.len();
        let a = usize::from(mine.alpha);
        let cols = D + 1 + a;
        let mut packed = Vec::with_capacity(self.own.len() * cols);
        for k in 0..self.own.len() {
            packed.extend_from_slice(&self.own.v[k * D..(k + 1) * D]);
            packed.push(mine.energies(block)[k]);
            if mine.alpha {
                packed.push(mine.alphas(block)[k]);
            }
        }
        let (mut all, mut recv, mut send) = (Vec::new(), Vec::new(), Vec::new());
        local.fill_local(comm, &packed, cols, &mut all, &mut recv, &mut send);
        let (mut v, mut u, mut alpha) = (
            Vec::with_capacity(nl * D),
            Vec::with_capacity(nl),
            Vec::with_capacity(nl * a),
        );
        for row in all.chunks_exact(cols) {
            v.extend_from_slice(&row[..D]);
            u.push(row[D]);
            alpha.extend_from_slice(&row[D + 1..]);
        }
        let mut xdot = vec![0.0; nl * D];
        let mut own_mask = vec![false; nl];
        for (k, &s) in local.own_slot.iter().enumerate() {
            let s = s as usize;
            xdot[s * D..(s + 1) * D].copy_from_slice(&self.own.xdot[k * D..(k + 1) * D]);
            own_mask[s] = true;
        }
        let mut rates = vec![0.0; layout::<D>(nl, &self.opts).len()];
        let mut sync = LocalHalo {
            comm,
            local: &local,
            own_mask,
            own: Vec::new(),
            recv,
            send,
        };
        let mc = self.kind == SchemeKind::MassConserving;
        let result = self.rates.compute(
            &self.opts,
            mc,
            &local.config,
            &xdot,
            &v,
            &u,
            &alpha,
            &mut sync,
            &mut rates,
        );
        agree(comm, result)?;
        // The own rows, in the own layout.
        let whole = layout::<D>(nl, &self.opts);
        let (dv, du, dalpha) = mine.split_mut(dvdt);
        local.own_rows(whole.velocities(&rates), D, dv);
        local.own_rows(whole.energies(&rates), 1, du);
        if mine.alpha {
            local.own_rows(whole.alphas(&rates), 1, dalpha);
        }
        dxdt.copy_from_slice(&self.own.xdot);
        self.rho.resize(self.own.len(), 0.0);
        self.p.resize(self.own.len(), 0.0);
        for (k, &s) in local.own_slot.iter().enumerate() {
            let s = s as usize;
            if self.rates.sunk[s] {
                dxdt[k * D..(k + 1) * D].fill(0.0);
            }
            self.rho[k] = self.rates.rho[s];
            self.p[k] = self.rates.p[s];
        }
        let mut maxima = [self.rates.vsig_max, self.rates.acc_max];
        max_over_ranks(comm, &mut maxima);
        [self.vsig_max, self.acc_max] = maxima;
        self.residual = 0.0;
        if check && mc {
            let op = agree(
                comm,
                operator::build(&local.config, Strategy::OnTheFly, Form::Average),
            )?;
            let a = DistributedOperator::new(&local, &*op, comm);
            let r = global_residual(comm, &a, &self.own.v, &self.own.xdot, D, &mut Vec::new());
            self.residual = r.pick(self.joint).1;
        }
        Ok(())
    }
}

/// The state's layout for `n` particles.
fn layout<const D: usize>(n: usize, opts: &HydroOptions) -> Layout {
    Layout {
        n,
        dim: D,
        alpha: opts.viscosity.evolves(),
    }
}

/// The halo of a local configuration: own rows marked, halo rows refreshed by an exchange.
struct LocalHalo<'a, const D: usize> {
    comm: &'a dyn Comm,
    local: &'a LocalSystem<D>,
    own_mask: Vec<bool>,
    own: Vec<f64>,
    recv: Vec<f64>,
    send: Vec<f64>,
}

impl<const D: usize> HaloSync for LocalHalo<'_, D> {
    fn refresh(&mut self, local: &mut [f64], ncols: usize) {
        self.own.resize(self.local.own_len() * ncols, 0.0);
        self.local.own_rows(local, ncols, &mut self.own);
        self.recv.resize(self.local.halo.len() * ncols, 0.0);
        self.local
            .halo
            .exchange(self.comm, &self.own, ncols, &mut self.recv, &mut self.send);
        for (j, &s) in self.local.halo_slot.iter().enumerate() {
            let s = s as usize;
            local[s * ncols..(s + 1) * ncols]
                .copy_from_slice(&self.recv[j * ncols..(j + 1) * ncols]);
        }
    }

    fn own_mask(&self) -> Option<&[bool]> {
        Some(&self.own_mask)
    }
}

impl<const D: usize> System for DistributedHydro<D> {
    fn rates(
        &mut self,
        t: f64,
        x: &[f64],
        v: &[f64],
        dxdt: &mut [f64],
        dvdt: &mut [f64],
    ) -> Result<()> {
        if let Some(c) = self.cache.take() {
            if c.rates_of(t, x, v, dxdt, dvdt) {
                return Ok(());
            }
        }
        self.evaluate(t, x, v, dxdt, dvdt, false)
    }

    fn project(&mut self, x: &mut [f64]) -> Result<()> {
        agree(&*self.comm, self.domain.wrap_flat(x))
    }
}

impl<const D: usize> HydroStepper<D> for DistributedHydro<D> {
    fn prepare(&mut self, t: f64, check: bool) -> Result<()> {
        if let Some(g) = sink_of(&self.opts) {
            let own = &mut self.own;
            for (k, (xi, vi)) in own
                .x
                .chunks_exact_mut(D)
                .zip(own.v.chunks_exact_mut(D))
                .enumerate()
            {
                park_in_sink::<D>(&g, own.ids[k], xi, vi);
            }
        }
        let (x, block) = self.state();
        let mut dxdt = vec![0.0; x.len()];
        let mut dvdt = vec![0.0; block.len()];
        self.evaluate(t, &x, &block, &mut dxdt, &mut dvdt, check)?;
        self.cache = Some(Cache {
            t,
            x,
            v: block,
            dxdt,
            dvdt,
        });
        Ok(())
    }

    fn residual_inf(&self) -> f64 {
        self.residual
    }

    fn view(&mut self) -> Result<HydroView> {
        // Every own particle: id, x, v, u, alpha?, rho, p, xdot.
        let (x, block) = self.state();
        let mine = layout::<D>(self.own.len(), &self.opts);
        let a = usize::from(mine.alpha);
        let rec = 3 * D + 4 + a;
        let mut send = Vec::with_capacity(self.own.len() * rec);
        for k in 0..self.own.len() {
            send.push(self.own.ids[k] as f64);
            send.extend_from_slice(&x[k * D..(k + 1) * D]);
            send.extend_from_slice(&mine.velocities(&block)[k * D..(k + 1) * D]);
            send.push(mine.energies(&block)[k]);
            if mine.alpha {
                send.push(mine.alphas(&block)[k]);
            }
            send.push(self.rho[k]);
            send.push(self.p[k]);
            send.extend_from_slice(&self.own.xdot[k * D..(k + 1) * D]);
        }
        let mut all = Vec::new();
        self.comm.all_gather_varcount(&send, &mut all);
        let mut rows: Vec<&[f64]> = all.chunks_exact(rec).collect();
        rows.sort_unstable_by_key(|r| r[0] as u64);
        let n = rows.len();
        let col = |at: usize, w: usize| -> Vec<f64> {
            rows.iter()
                .flat_map(|r| r[at..at + w].iter().copied())
                .collect()
        };
        let mut block = col(1 + D, D);
        block.extend(col(1 + 2 * D, 1));
        if mine.alpha {
            block.extend(col(2 + 2 * D, 1));
        }
        debug_assert_eq!(block.len(), layout::<D>(n, &self.opts).len());
        Ok(HydroView {
            x: col(1, D),
            block,
            rho: col(2 + 2 * D + a, 1),
            p: col(3 + 2 * D + a, 1),
            xdot: col(4 + 2 * D + a, D),
        })
    }

    fn timestep(&mut self, dt_max: f64) -> Result<f64> {
        Ok(hydro_dt(
            self.opts.courant,
            self.opts.accel_factor,
            self.h_min,
            self.vsig_max,
            self.acc_max,
            dt_max,
        ))
    }

    fn step(&mut self, t: f64, dt: f64) -> Result<()> {
        let (mut x, mut block) = self.state();
        let method = self.integrator.method();
        let mut integrator = std::mem::replace(&mut self.integrator, Integrator::new(method, 0, 0));
        let result = integrator.step(self, t, dt, &mut x, &mut block);
        self.integrator = integrator;
        result?;
        self.set_state(&x, &block);
        self.own.migrate_balanced(
            &*self.comm,
            &mut self.decomposition,
            &self.domain,
            self.dist.rebalance_threshold,
            &mut self.stats,
        )?;
        let mine = layout::<D>(self.own.len(), &self.opts);
        if self.integrator.position_len() != self.own.x.len() {
            self.integrator = Integrator::new(method, self.own.x.len(), mine.len());
        }
        Ok(())
    }

    fn records(&self) -> &[SolveRecord] {
        &self.records
    }

    fn settle(&mut self, written: Result<()>) -> Result<()> {
        agree(&*self.comm, written)
    }
}
