//! The two schemes side by side: standard SPH (xdot = v) and the mass-conserving scheme of
//! Imaeda & Inutsuka (xdot = A(x)^-1 v, solved at every stage, warm-started from the previous
//! solution). Both share one state, positions x and fluid velocities v, and implement the
//! integrators' [`System`] trait, so an integrator never knows whether a solve happened.
//!
//! The fluid velocity is either *prescribed* (an analytic field sampled at the particle
//! positions; the state v is then unused) or *evolved*: v_i is the fluid velocity at a point
//! moving with xdot_i, so dv_i/dt = a_i + ((xdot_i - v_i) . grad) v_i, with a_i from an
//! acceleration hook (zero for P = 0) and grad v from [`crate::gradient`].

use std::fmt;
use std::sync::Arc;

use crate::configuration::{Configuration, ConfigurationBuffers};
use crate::diagnostics::SolveRecord;
use crate::error::{check_len, Error, Result};
use crate::geometry::Domain;
use crate::gradient::{velocity_gradient, GradientKind};
use crate::integrate::System;
use crate::kernel::Kernel;
use crate::par::Par;
use crate::particles::Particles;
use crate::solver::SolveStats;
use crate::velocity::{VelocitySolver, VelocitySolverOptions};

crate::named_enum! {
    /// Which particle velocity.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
    pub enum SchemeKind("scheme") {
        /// xdot = v.
        Standard = "standard",
        /// xdot = A^-1 v (Eq. 1).
        MassConserving = "mass-conserving",
    }
}

crate::named_enum! {
    /// How the fluid velocity is known.
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
    pub enum VelocityMode("velocity mode") {
        /// Sampled from the analytic field at the current positions.
        Prescribed = "prescribed",
        /// Integrated: dv/dt = a + ((xdot - v) . grad) v.
        Evolved = "evolved",
    }
}

/// An analytic velocity field v(x, t).
pub type VelocityField<const D: usize> = Arc<dyn Fn(&[f64; D], f64) -> [f64; D] + Send + Sync>;

/// An acceleration hook: fills a (N x D, row-major) from the configuration and the fluid
/// velocities. Zero when absent (pressureless flow).
pub type Acceleration<const D: usize> =
    Box<dyn FnMut(&Configuration<D>, &[f64], &mut [f64]) -> Result<()> + Send>;

/// Everything a scheme needs besides the state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SchemeOptions {
    /// Standard or mass-conserving.
    pub kind: SchemeKind,
    /// Prescribed or evolved fluid velocity.
    pub velocity: VelocityMode,
    /// The gradient estimate for the evolved velocity.
    pub gradient: GradientKind,
    /// The Eq. (1) solver (mass-conserving scheme only).
    pub solver: VelocitySolverOptions,
}

impl Default for SchemeOptions {
    /// The mass-conserving scheme with the prescribed velocity and the default solver.
    fn default() -> Self {
        SchemeOptions {
            kind: SchemeKind::MassConserving,
            velocity: VelocityMode::Prescribed,
            gradient: GradientKind::Corrected,
            solver: VelocitySolverOptions::default(),
        }
    }
}

/// A scheme for particles of fixed masses and smoothing lengths in a box: a [`System`] an
/// [`Integrator`](crate::integrate::Integrator) steps.
///
/// ```
/// use std::sync::Arc;
/// use lmc_sph::integrate::{Integrator, IntegratorKind};
/// use lmc_sph::prelude::*;
/// use lmc_sph::problems::{arrange, shear_velocity, unit_box_particles, Arrangement};
/// use lmc_sph::scheme::VelocityField;
///
/// let p = unit_box_particles(arrange::<2>(Arrangement::Perturbed, 400, 1)?, 1.0)?;
/// let kernel = Kernel::new(KernelKind::Gaussian, 2)?;
/// let field: VelocityField<2> = Arc::new(|x, _t| shear_velocity(x));
/// let (m, h) = (p.masses().to_vec(), p.h().to_vec());
/// let opts = SchemeOptions::default(); // mass-conserving, v prescribed by the field
/// let mut scheme = Scheme::new(opts, Domain::periodic_unit(), kernel, m, h, Some(field), Par::Rayon)?;
/// let mut x: Vec<f64> = p.positions().iter().flatten().copied().collect();
/// let mut v = x.chunks(2).flat_map(|c| shear_velocity(&[c[0], c[1]])).collect::<Vec<f64>>();
/// scheme.set_particle_velocity(&v)?; // the first solve's warm start
/// let mut integrator = Integrator::new(IntegratorKind::Midpoint, x.len(), v.len());
/// for step in 0..3 {
///     integrator.step(&mut scheme, step as f64 * 0.01, 0.01, &mut x, &mut v)?;
/// }
/// // One Eq. (1) solve per stage, each checked by a fresh application of A.
/// assert_eq!(scheme.records().len(), 6);
/// assert!(scheme.records().iter().all(|r| r.true_residual_inf <= 1e-10));
/// # Ok::<(), lmc_sph::error::Error>(())
/// ```
pub struct Scheme<const D: usize> {
    opts: SchemeOptions,
    domain: Domain<D>,
    kernel: Kernel,
    masses: Vec<f64>,
    h: Vec<f64>,
    par: Par,
    field: Option<VelocityField<D>>,
    accel: Option<Acceleration<D>>,
    solver: Option<VelocitySolver>,
    xdot: Vec<f64>,
    fluid: Vec<f64>,
    grad: Vec<f64>,
    records: Vec<SolveRecord>,
    /// A handed-back configuration's memory and particles ([`Scheme::recycle`]), for the
    /// next evaluation to build into.
    spare: ConfigurationBuffers,
    spare_particles: Option<Particles<D>>,
    /// The evaluation of [`Scheme::evaluate_held`], for the next one at the same state.
    held: Option<Held<D>>,
    /// A standard stage's positions, wrapped into the box ([`System::rates`]).
    stage_positions: Vec<[f64; D]>,
}

/// An evaluation kept for the next one at the same state: its state (t, x, v), its
/// configuration and its solve's record.
struct Held<const D: usize> {
    t: f64,
    x: Vec<f64>,
    v: Vec<f64>,
    config: Configuration<D>,
    record: Option<SolveRecord>,
}

/// The fluid velocity at `positions` (wrapped into the box, as a configuration holds them)
/// into `fluid`: the field at time t (prescribed; present by construction) or the state v
/// (evolved).
fn sample_fluid<const D: usize>(
    mode: VelocityMode,
    field: Option<&VelocityField<D>>,
    positions: &[[f64; D]],
    t: f64,
    v: &[f64],
    fluid: &mut [f64],
) -> Result<()> {
    check_len("fluid velocities", fluid.len(), v.len())?;
    match mode {
        VelocityMode::Prescribed => {
            let f = field.expect("checked at construction");
            for (p, out) in positions.iter().zip(fluid.chunks_exact_mut(D)) {
                out.copy_from_slice(&f(p, t));
            }
        }
        VelocityMode::Evolved => fluid.copy_from_slice(v),
    }
    Ok(())
}

/// Whether two arrays hold the same bits (`==` would take -0.0 for 0.0).
pub(crate) fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

impl<const D: usize> fmt::Debug for Scheme<D> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Scheme").field("opts", &self.opts).finish()
    }
}

impl<const D: usize> Scheme<D> {
    /// A scheme. `field` is required for the prescribed mode (and used for nothing else).
    pub fn new(
        opts: SchemeOptions,
        domain: Domain<D>,
        kernel: Kernel,
        masses: Vec<f64>,
        h: Vec<f64>,
        field: Option<VelocityField<D>>,
        par: Par,
    ) -> Result<Self> {
        if opts.velocity == VelocityMode::Prescribed && field.is_none() {
            return Err(Error::invalid(
                "velocity",
                "the prescribed mode needs a velocity field",
            ));
        }
        check_len("smoothing lengths", masses.len(), h.len())?;
        let solver = match opts.kind {
            SchemeKind::MassConserving => Some(VelocitySolver::new(opts.solver, par)?),
            SchemeKind::Standard => None,
        };
        let n = masses.len();
        Ok(Scheme {
            opts,
            domain,
            kernel,
            masses,
            h,
            par,
            field,
            accel: None,
            solver,
            xdot: vec![0.0; n * D],
            fluid: vec![0.0; n * D],
            grad: vec![0.0; n * D * D],
            records: Vec::new(),
            spare: ConfigurationBuffers::default(),
            spare_particles: None,
            held: None,
            stage_positions: Vec::new(),
        })
    }

    /// Sets the acceleration hook a_i (the hydrodynamics fills it; zero without).
    pub fn set_acceleration(&mut self, accel: Acceleration<D>) {
        self.accel = Some(accel);
    }

    /// The options.
    pub fn options(&self) -> &SchemeOptions {
        &self.opts
    }

    /// The box.
    pub fn domain(&self) -> &Domain<D> {
        &self.domain
    }

    /// The particle velocity of the last evaluation (the next solve's warm start).
    pub fn particle_velocity(&self) -> &[f64] {
        &self.xdot
    }

    /// Sets the warm start of the next solve (e.g. from a snapshot); drops a held
    /// evaluation ([`Scheme::evaluate_held`]), whose xdot this replaces.
    pub fn set_particle_velocity(&mut self, xdot: &[f64]) -> Result<()> {
        check_len("particle velocity", self.xdot.len(), xdot.len())?;
        self.release_held();
        self.xdot.copy_from_slice(xdot);
        Ok(())
    }

    /// The fluid velocity of the last evaluation.
    pub fn fluid_velocity(&self) -> &[f64] {
        &self.fluid
    }

    /// The statistics of every solve so far.
    pub fn records(&self) -> &[SolveRecord] {
        &self.records
    }

    /// The configuration (tree, lists, density) of the positions `x` (flat, N x D).
    pub fn configuration(&self, x: &[f64]) -> Result<Configuration<D>> {
        Configuration::new(self.particles_at(x)?, self.domain, self.kernel, self.par)
    }

    /// This scheme's particles at the positions `x` (flat, N x D), new.
    fn particles_at(&self, x: &[f64]) -> Result<Particles<D>> {
        check_len("positions", self.masses.len() * D, x.len())?;
        let pos: Vec<[f64; D]> = x
            .chunks_exact(D)
            .map(|c| std::array::from_fn(|k| c[k]))
            .collect();
        Particles::new(pos, self.masses.clone(), self.h.clone())
    }

    /// Hands a configuration that [`Scheme::evaluate`] returned back to the scheme: the next
    /// evaluation builds into its memory ([`Configuration::new_reusing`]), so a time loop
    /// whose configurations are all handed back asks the allocator for next to nothing (the
    /// kd-tree is built only for on-the-fly operators). [`System::rates`] does it itself. A configuration of other particles
    /// (masses or smoothing lengths not this scheme's) lends its lists' memory only.
    pub fn recycle(&mut self, config: Configuration<D>) {
        let particles = config.into_buffers(&mut self.spare);
        let ours = particles.masses() == &self.masses[..] && particles.h() == &self.h[..];
        self.spare_particles = ours.then_some(particles);
    }

    /// [`Scheme::configuration`], into the memory of the last configuration handed back.
    fn configuration_reusing(&mut self, x: &[f64]) -> Result<Configuration<D>> {
        let particles = match self.spare_particles.take() {
            Some(mut particles) => {
                check_len("positions", self.masses.len() * D, x.len())?;
                crate::error::check_finite("positions", x)?;
                for (p, c) in particles.positions_mut().iter_mut().zip(x.chunks_exact(D)) {
                    p.copy_from_slice(c);
                }
                particles
            }
            None => self.particles_at(x)?,
        };
        Configuration::new_reusing(
            particles,
            self.domain,
            self.kernel,
            self.par,
            &mut self.spare,
        )
    }

    /// The smoothing lengths.
    pub fn smoothing_lengths(&self) -> &[f64] {
        &self.h
    }

    /// Evaluates the scheme at (t, x, v): builds the configuration, forms the fluid velocity,
    /// solves for xdot (mass-conserving), records the solve, and returns the configuration.
    /// `xdot` and the fluid velocity are then available through the accessors.
    ///
    /// At the state of a held evaluation ([`Scheme::evaluate_held`]: the same bits of t, x
    /// and v) it takes that evaluation and records its solve instead of solving again.
    pub fn evaluate(&mut self, t: f64, x: &[f64], v: &[f64]) -> Result<Configuration<D>> {
        if let Some(held) = self.held.take() {
            if held.t.to_bits() == t.to_bits() && same_bits(&held.x, x) && same_bits(&held.v, v) {
                self.records.extend(held.record);
                return Ok(held.config);
            }
            self.recycle(held.config);
        }
        let (config, stats) = self.evaluate_inner(t, x, v)?;
        if let Some(s) = stats {
            self.records.push(SolveRecord::from_stats(t, &s));
        }
        Ok(config)
    }

    /// [`Scheme::evaluate`] for an output time, held: the solve is not recorded now, and
    /// the configuration stays with the scheme ([`Scheme::held_configuration`]) until the
    /// next evaluation. When that one is at the same state (the first stage of the next
    /// step), it takes this evaluation and records its solve: one solve serves both, and
    /// the results are those a second solve would give (warm started at the solution, it
    /// would stop at zero iterations).
    pub fn evaluate_held(&mut self, t: f64, x: &[f64], v: &[f64]) -> Result<()> {
        let (mut kx, mut kv) = (Vec::new(), Vec::new());
        if let Some(old) = self.held.take() {
            (kx, kv) = (old.x, old.v);
            self.recycle(old.config);
        }
        let (config, stats) = self.evaluate_inner(t, x, v)?;
        kx.clear();
        kx.extend_from_slice(x);
        kv.clear();
        kv.extend_from_slice(v);
        self.held = Some(Held {
            t,
            x: kx,
            v: kv,
            config,
            record: stats.map(|s| SolveRecord::from_stats(t, &s)),
        });
        Ok(())
    }

    /// The configuration of the held evaluation ([`Scheme::evaluate_held`]), until the next
    /// evaluation takes or drops it.
    pub fn held_configuration(&self) -> Option<&Configuration<D>> {
        self.held.as_ref().map(|h| &h.config)
    }

    /// Whether a stage's rates need no configuration: the standard scheme moves with the
    /// fluid velocity, and without an acceleration hook nothing else reads the neighbours
    /// (the prescribed velocity ignores the state v; the evolved one keeps it).
    fn rates_need_no_configuration(&self) -> bool {
        self.opts.kind == SchemeKind::Standard
            && (self.opts.velocity == VelocityMode::Prescribed || self.accel.is_none())
    }

    /// The standard scheme's stage without a configuration: xdot = v, the field sampled at
    /// the positions wrapped into the box as a configuration would hold them (the same bits
    /// and errors as [`Scheme::evaluate`]'s).
    fn standard_rates(&mut self, t: f64, x: &[f64], v: &[f64]) -> Result<()> {
        self.release_held();
        check_len("positions", self.masses.len() * D, x.len())?;
        crate::error::check_finite("positions", x)?;
        let p = &mut self.stage_positions;
        p.clear();
        p.extend(x.chunks_exact(D).map(|c| std::array::from_fn(|k| c[k])));
        self.domain.wrap_all(p)?;
        let field = self.field.as_ref();
        sample_fluid(self.opts.velocity, field, p, t, v, &mut self.fluid)?;
        self.xdot.copy_from_slice(&self.fluid);
        Ok(())
    }

    /// Drops a held evaluation, its memory kept for the next configuration.
    fn release_held(&mut self) {
        if let Some(held) = self.held.take() {
            self.recycle(held.config);
        }
    }

    /// The configuration at x, the fluid velocity, and (mass-conserving) the solve's
    /// statistics.
    fn evaluate_inner(
        &mut self,
        t: f64,
        x: &[f64],
        v: &[f64],
    ) -> Result<(Configuration<D>, Option<SolveStats>)> {
        let config = self.configuration_reusing(x)?;
        let (mode, field) = (self.opts.velocity, self.field.as_ref());
        let positions = config.particles().positions();
        sample_fluid(mode, field, positions, t, v, &mut self.fluid)?;
        let stats = match self.solver.as_mut() {
            None => {
                self.xdot.copy_from_slice(&self.fluid);
                None
            }
            Some(solver) => Some(solver.solve(&config, &self.fluid, &mut self.xdot, D)?),
        };
        Ok((config, stats))
    }
}

impl<const D: usize> System for Scheme<D> {
    fn rates(
        &mut self,
        t: f64,
        x: &[f64],
        v: &[f64],
        dxdt: &mut [f64],
        dvdt: &mut [f64],
    ) -> Result<()> {
        if self.rates_need_no_configuration() {
            self.standard_rates(t, x, v)?;
            dxdt.copy_from_slice(&self.xdot);
            dvdt.fill(0.0);
            return Ok(());
        }
        let config = self.evaluate(t, x, v)?;
        dxdt.copy_from_slice(&self.xdot);
        match self.opts.velocity {
            // The state v is not used: the field is sampled afresh at every stage.
            VelocityMode::Prescribed => dvdt.fill(0.0),
            VelocityMode::Evolved => {
                match self.accel.as_mut() {
                    Some(a) => a(&config, &self.fluid, dvdt)?,
                    None => dvdt.fill(0.0),
                }
                if self.opts.kind == SchemeKind::MassConserving {
                    velocity_gradient(&config, &self.fluid, self.opts.gradient, &mut self.grad);
                    for i in 0..config.len() {
                        for l in 0..D {
                            let mut s = 0.0;
                            for k in 0..D {
                                let rel = self.xdot[i * D + k] - self.fluid[i * D + k];
                                s += rel * self.grad[i * D * D + l * D + k];
                            }
                            dvdt[i * D + l] += s;
                        }
                    }
                }
            }
        }
        self.recycle(config);
        Ok(())
    }

    fn project(&mut self, x: &mut [f64]) -> Result<()> {
        self.domain.wrap_flat(x)
    }
}
