//! Both schemes as hydrodynamics: a [`System`] over the state (x, [v, u, alpha]) that every
//! integrator steps.
//!
//! Each evaluation builds the configuration and solves for xdot through the [`Scheme`]
//! (xdot = v for the standard scheme, A xdot = v for the mass-conserving one), then
//! computes density, pressure, the pair forces and energy rates, the external gravity,
//! the viscosity switch's rate and, for the mass-conserving scheme, the advection terms
//! ((xdot - v) . grad) v and (xdot - v) . grad u with the gradient of [`crate::gradient`].

use super::conservation::Totals;
use super::gravity::{PointMass, SINK_PARKING};
use super::options::{sink_of, HydroOptions};
use super::rates::{NoHalo, Rates};
use super::state::Layout;
use super::timestep::hydro_dt;
use crate::diagnostics::SolveRecord;
use crate::error::{check_len, Error, Result};
use crate::geometry::Domain;
use crate::integrate::System;
use crate::kernel::Kernel;
use crate::operator::Strategy;
use crate::par::Par;
use crate::scheme::{Scheme, SchemeKind, SchemeOptions, VelocityMode};
use crate::velocity::{true_residual, VelocitySolverOptions};

/// What the last evaluation found, per particle and at most.
#[derive(Clone, Debug, Default)]
pub struct Evaluated {
    /// The time of the evaluation.
    pub t: f64,
    /// Summation densities.
    pub rho: Vec<f64>,
    /// Pressures.
    pub p: Vec<f64>,
    /// Sound speeds.
    pub c: Vec<f64>,
    /// Particle velocities xdot (N x D).
    pub xdot: Vec<f64>,
    /// max_i v_sig,i (with |xdot - v| in the mass-conserving scheme).
    pub vsig_max: f64,
    /// max_i |a_i|.
    pub acc_max: f64,
    /// ||v - A xdot||_inf / ||v||_inf by a fresh application of A, when asked for (0 for the
    /// standard scheme); every column against the largest when the solver's `joint` is set.
    pub true_residual_inf: f64,
}

/// A hydrodynamic system: either scheme, with the physics of [`HydroOptions`].
pub struct Hydro<const D: usize> {
    opts: HydroOptions,
    scheme: Scheme<D>,
    layout: Layout,
    masses: Vec<f64>,
    h: Vec<f64>,
    eval: Evaluated,
    /// The rates' fields and scratch, allocated once.
    rates: Rates,
    /// Rates of a prepared state, handed to the integrator's first stage.
    cache: Option<Cache>,
}

/// The rates of a prepared state (t, x, v), handed to the integrator's first stage.
#[derive(Clone, Debug)]
pub(crate) struct Cache {
    pub t: f64,
    pub x: Vec<f64>,
    pub v: Vec<f64>,
    pub dxdt: Vec<f64>,
    pub dvdt: Vec<f64>,
}

impl Cache {
    /// The cached rates into `dxdt` and `dvdt` when they are of (t, x, v).
    pub(crate) fn rates_of(
        &self,
        t: f64,
        x: &[f64],
        v: &[f64],
        dxdt: &mut [f64],
        dvdt: &mut [f64],
    ) -> bool {
        let hit = self.t == t && self.x == x && self.v == v;
        if hit {
            dxdt.copy_from_slice(&self.dxdt);
            dvdt.copy_from_slice(&self.dvdt);
        }
        hit
    }
}

impl<const D: usize> std::fmt::Debug for Hydro<D> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Hydro")
            .field("opts", &self.opts)
            .field("scheme", &self.scheme.options().kind)
            .finish()
    }
}

impl<const D: usize> Hydro<D> {
    /// A system of particles of fixed masses and smoothing lengths in `domain`, moved by the
    /// scheme `kind` (the mass-conserving one solving Eq. (1) with `solver`).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        kind: SchemeKind,
        solver: VelocitySolverOptions,
        opts: HydroOptions,
        domain: Domain<D>,
        kernel: Kernel,
        masses: Vec<f64>,
        h: Vec<f64>,
        par: Par,
    ) -> Result<Self> {
        opts.validate()?;
        check_sink(
            &opts,
            kernel.support_over_h() * h.iter().copied().fold(0.0, f64::max),
        )?;
        let scheme_opts = SchemeOptions {
            kind,
            velocity: VelocityMode::Evolved,
            gradient: opts.gradient,
            solver,
        };
        let n = masses.len();
        let scheme = Scheme::new(
            scheme_opts,
            domain,
            kernel,
            masses.clone(),
            h.clone(),
            None,
            par,
        )?;
        let layout = Layout {
            n,
            dim: D,
            alpha: opts.viscosity.evolves(),
        };
        Ok(Hydro {
            opts,
            scheme,
            layout,
            masses,
            h,
            eval: Evaluated::default(),
            rates: Rates::default(),
            cache: None,
        })
    }

    /// The physics options.
    pub fn options(&self) -> &HydroOptions {
        &self.opts
    }

    /// The scheme that moves the particles.
    pub fn scheme(&self) -> &Scheme<D> {
        &self.scheme
    }

    /// The scheme, mutable (e.g. to set the first solve's warm start).
    pub fn scheme_mut(&mut self) -> &mut Scheme<D> {
        &mut self.scheme
    }

    /// The layout of the second state block.
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// The masses.
    pub fn masses(&self) -> &[f64] {
        &self.masses
    }

    /// The statistics of every solve so far (mass-conserving scheme).
    pub fn records(&self) -> &[SolveRecord] {
        self.scheme.records()
    }

    /// What the last evaluation found.
    pub fn evaluated(&self) -> &Evaluated {
        &self.eval
    }

    /// The state's second block from fluid velocities and internal energies (alpha
    /// starting at the options' alpha when a switch evolves it). Checks u.
    pub fn initial_block(&self, v: &[f64], u: &[f64]) -> Result<Vec<f64>> {
        initial_block(&self.opts, self.layout, v, u)
    }

    /// Accretes: every particle the sink holds is brought to rest and parked near the centre,
    /// along its own direction between 1 and 2 [`SINK_PARKING`] of the sink radius (one
    /// already there stays), out of every other particle's kernel (checked at [`Hydro::new`]): it no longer
    /// adds to the gas's density, forces or Eq. (1), and its rates are zero from then on.
    /// Returns how many the sink holds (0 without a sink). The run calls it before each step.
    pub fn apply_sink(&self, x: &mut [f64], block: &mut [f64]) -> Result<usize> {
        let layout = self.layout;
        check_len("state block", layout.len(), block.len())?;
        check_len("positions", layout.n * D, x.len())?;
        let Some(g) = sink_of(&self.opts) else {
            return Ok(0);
        };
        let (v, _, _) = layout.split_mut(block);
        let mut held = 0;
        for (i, (xi, vi)) in x.chunks_exact_mut(D).zip(v.chunks_exact_mut(D)).enumerate() {
            held += usize::from(park_in_sink::<D>(&g, i as u64, xi, vi));
        }
        Ok(held)
    }

    /// The time step at the prepared state: [`hydro_dt`] with the smallest h.
    pub fn timestep(&self, dt_max: f64) -> f64 {
        let h = self.h.iter().copied().fold(f64::MAX, f64::min);
        hydro_dt(
            self.opts.courant,
            self.opts.accel_factor,
            h,
            self.eval.vsig_max,
            self.eval.acc_max,
            dt_max,
        )
    }

    /// The conserved totals of a state, angular momentum about `centre`.
    pub fn totals(&self, t: f64, x: &[f64], block: &[f64], centre: &[f64; D]) -> Totals {
        Totals::of::<D>(
            t,
            x,
            &self.masses,
            self.layout.velocities(block),
            self.layout.energies(block),
            self.opts.gravity.as_ref(),
            centre,
        )
    }

    /// Evaluates the rates at (t, x, block) and keeps them for the next step's first stage
    /// (every integrator's first stage is at the start of the step, so a step after
    /// `prepare` costs no extra solve). Fills [`Hydro::evaluated`]; with `check`, a fresh
    /// application of A checks the solve.
    pub fn prepare(&mut self, t: f64, x: &[f64], block: &[f64], check: bool) -> Result<()> {
        let mut dxdt = vec![0.0; x.len()];
        let mut dvdt = vec![0.0; block.len()];
        self.evaluate(t, x, block, &mut dxdt, &mut dvdt, check)?;
        self.cache = Some(Cache {
            t,
            x: x.to_vec(),
            v: block.to_vec(),
            dxdt,
            dvdt,
        });
        Ok(())
    }

    fn evaluate(
        &mut self,
        t: f64,
        x: &[f64],
        block: &[f64],
        dxdt: &mut [f64],
        dvdt: &mut [f64],
        check: bool,
    ) -> Result<()> {
        let layout = self.layout;
        check_len("state block", layout.len(), block.len())?;
        let n = layout.n;
        let v = layout.velocities(block);
        let u = layout.energies(block);
        let config = self.scheme.evaluate(t, x, v)?;
        let result = self.rates.compute(
            &self.opts,
            self.scheme.options().kind == SchemeKind::MassConserving,
            &config,
            self.scheme.particle_velocity(),
            v,
            u,
            layout.alphas(block),
            &mut NoHalo,
            dvdt,
        );
        let r = &self.rates;
        self.eval.rho.clone_from(&r.rho);
        self.eval.p.clone_from(&r.p);
        self.eval.c.clone_from(&r.c);
        self.eval.vsig_max = r.vsig_max;
        self.eval.acc_max = r.acc_max;
        if result.is_ok() {
            dxdt.copy_from_slice(self.scheme.particle_velocity());
            for (i, _) in self.rates.sunk.iter().enumerate().filter(|(_, &s)| s) {
                dxdt[i * D..(i + 1) * D].fill(0.0);
            }
            self.eval.t = t;
            self.eval.xdot.clear();
            self.eval
                .xdot
                .extend_from_slice(self.scheme.particle_velocity());
            self.eval.true_residual_inf = 0.0;
            if check && self.scheme.options().kind == SchemeKind::MassConserving {
                let fluid = self.scheme.fluid_velocity();
                self.eval.true_residual_inf = true_residual(
                    &config,
                    Strategy::OnTheFly,
                    fluid,
                    &self.eval.xdot,
                    D,
                    &mut Vec::new(),
                )?
                .pick(self.scheme.options().solver.krylov.joint)
                .1;
            }
        }
        debug_assert_eq!(self.eval.rho.len(), n);
        self.scheme.recycle(config);
        result
    }
}

/// The state's second block of `layout` from fluid velocities and internal energies, alpha
/// starting at the options' alpha when a switch evolves it. Checks v and u.
pub(crate) fn initial_block(
    opts: &HydroOptions,
    layout: Layout,
    v: &[f64],
    u: &[f64],
) -> Result<Vec<f64>> {
    crate::error::check_finite("fluid velocities", v)?;
    opts.eos.check_internal_energy(u)?;
    let alpha = if layout.alpha {
        vec![opts.viscosity.alpha; layout.n]
    } else {
        Vec::new()
    };
    layout.pack(v, u, &alpha)
}

/// Whether the sink `g` holds the particle of id `id` at `xi` (velocity `vi`): then it is
/// brought to rest and, unless already there, parked along its own direction at a radius in
/// [1, 2) [`SINK_PARKING`] of the sink radius, its own by the id (golden-ratio steps), so no
/// two particles falling along one ray coincide.
pub(crate) fn park_in_sink<const D: usize>(
    g: &PointMass,
    id: u64,
    xi: &mut [f64],
    vi: &mut [f64],
) -> bool {
    let p: &[f64; D] = (&*xi).try_into().expect("chunks of D");
    if !g.absorbs(p) {
        return false;
    }
    vi.fill(0.0);
    let park = SINK_PARKING * g.sink_radius;
    let r = g.distance_sq(p).sqrt();
    if r > 2.0 * park {
        let to = park * (1.0 + (id as f64 * 0.618_033_988_749_895).fract());
        for k in 0..D {
            xi[k] = g.centre[k] + (xi[k] - g.centre[k]) * (to / r);
        }
    }
    true
}

/// Checks that the sink of `opts`, if any, parks accreted particles beyond the kernel's reach
/// (`support` at the largest h) of the gas.
pub(crate) fn check_sink(opts: &HydroOptions, support: f64) -> Result<()> {
    if let Some(g) = sink_of(opts) {
        if !g.sink_clears(support) {
            return Err(Error::invalid(
                "sink radius",
                format!(
                    "{} leaves accreted particles within the kernel's reach {support} of \
                     the gas (a sink radius above {} needed)",
                    g.sink_radius,
                    support / (1.0 - 2.0 * SINK_PARKING)
                ),
            ));
        }
    }
    Ok(())
}

impl<const D: usize> System for Hydro<D> {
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
        self.scheme.project(x)
    }
}
