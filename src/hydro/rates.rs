//! The rates of v, u and alpha at a built configuration with xdot solved: density, pressure,
//! the pair forces and energy rates, gravity, the viscosity switch's rate and, for the
//! mass-conserving scheme, the advection terms ((xdot - v) . grad) v and (xdot - v) . grad u.
//!
//! One loop serves one process and a process of a distributed run: there the configuration
//! holds the own particles and a halo whose own rows are incomplete, and a [`HaloSync`]
//! overwrites the halo's rows of every field that a neighbour reads (density, the velocity
//! gradient, the acceleration) with their owners' values before it is read. With
//! [`NoHalo`] every row is own and nothing is exchanged.

use super::forces::{
    gradient_row_width, hydro_forces, hydro_forces_with_gradients, row_width, HydroFields,
};
use super::options::{sink_of, HydroOptions};
use super::state::Layout;
use super::viscosity::{
    balsara, cullen_dehnen_rate, cullen_dehnen_target, div_curl, morris_monaghan_rate,
    ViscositySwitch,
};
use crate::configuration::Configuration;
use crate::error::{Error, Result};
use crate::gradient::field_gradient;

/// The halo of a part of the particles: which rows are own, and the refresh of the others.
pub(crate) trait HaloSync {
    /// Overwrites the halo rows of `local` (`ncols` entries a particle, every local particle)
    /// with their owners' values. Collective in a distributed run.
    fn refresh(&mut self, local: &mut [f64], ncols: usize);
    /// Which local rows are own (`None`: all of them).
    fn own_mask(&self) -> Option<&[bool]>;
}

/// Every particle is own: one process.
pub(crate) struct NoHalo;

impl HaloSync for NoHalo {
    fn refresh(&mut self, _local: &mut [f64], _ncols: usize) {}

    fn own_mask(&self) -> Option<&[bool]> {
        None
    }
}

/// The per-particle results of [`Rates::compute`] and its scratch, allocated once.
#[derive(Clone, Debug, Default)]
pub(crate) struct Rates {
    /// Summation densities.
    pub rho: Vec<f64>,
    /// Pressures.
    pub p: Vec<f64>,
    /// Sound speeds.
    pub c: Vec<f64>,
    /// Which particles the sink holds.
    pub sunk: Vec<bool>,
    /// max over own particles of v_sig (with |xdot - v| in the mass-conserving scheme).
    pub vsig_max: f64,
    /// max over own particles of |a|.
    pub acc_max: f64,
    rows: Vec<f64>,
    grad_v: Vec<f64>,
    grad_u: Vec<f64>,
    grad_a: Vec<f64>,
    alpha: Vec<f64>,
    limiter: Vec<f64>,
}

impl Rates {
    /// The rates at `config` (its particles in local order) into `dvdt`, a block of the
    /// [`Layout`] of `config.len()` particles: `v`, `u`, `alpha_state` and `xdot` hold every
    /// local particle (the halo's too, but for `xdot`, read on own rows only). Rows that are
    /// not own come out zero. Errors: a non-finite rate.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn compute<const D: usize>(
        &mut self,
        opts: &HydroOptions,
        mass_conserving: bool,
        config: &Configuration<D>,
        xdot: &[f64],
        v: &[f64],
        u: &[f64],
        alpha_state: &[f64],
        halo: &mut dyn HaloSync,
        dvdt: &mut [f64],
    ) -> Result<()> {
        let n = config.len();
        let visc = opts.viscosity;
        let layout = Layout {
            n,
            dim: D,
            alpha: visc.evolves(),
        };
        let mc = mass_conserving;
        let h = config.particles().h();
        self.rho.clear();
        self.rho.extend_from_slice(config.density());
        halo.refresh(&mut self.rho, 1);
        let rho = &self.rho;
        self.p.resize(n, 0.0);
        self.c.resize(n, 0.0);
        for i in 0..n {
            self.p[i] = opts.eos.pressure(rho[i], u[i]);
            self.c[i] = opts.eos.sound_speed(rho[i], u[i]);
        }
        self.grad_v.resize(n * D * D, 0.0);
        self.grad_u.resize(n * D, 0.0);
        self.alpha.resize(n, 0.0);
        self.limiter.resize(n, 1.0);
        let cd = visc.switch == ViscositySwitch::CullenDehnen;
        // A neighbour reads grad v through the Balsara factor and Cullen & Dehnen's sign.
        let grad_v_read = visc.uses_balsara() || cd;
        // The mass-conserving scheme's gradients of v and u come from the force loop's pass,
        // unless the Balsara factor needs grad v before it.
        let fused = mc && !visc.uses_balsara();
        let need_grad = mc || visc.uses_balsara() || visc.evolves();
        if need_grad && !fused {
            field_gradient::<D, D>(config, v, opts.gradient, &mut self.grad_v);
            if grad_v_read {
                halo.refresh(&mut self.grad_v, D * D);
            }
        }
        // The pair coefficient: alpha (constant or evolved) and the Balsara factor.
        for i in 0..n {
            self.alpha[i] = if visc.evolves() {
                alpha_state[i]
            } else {
                visc.alpha
            };
            self.limiter[i] = if visc.uses_balsara() {
                let (div, curl) = div_curl::<D>(&self.grad_v[i * D * D..(i + 1) * D * D]);
                balsara(div, curl, self.c[i], h[i])
            } else {
                1.0
            };
        }
        let fields = HydroFields {
            v,
            rho,
            p: &self.p,
            c: &self.c,
            alpha: &self.alpha,
            balsara: &self.limiter,
        };
        let w = if fused {
            gradient_row_width(D)
        } else {
            row_width(D)
        };
        self.rows.resize(n * w, 0.0);
        if fused {
            hydro_forces_with_gradients(
                config,
                &fields,
                u,
                opts.gradient,
                visc.beta,
                &mut self.rows,
            );
            let (gv, gu) = (D * D, D);
            for i in 0..n {
                let g = &self.rows[i * w + row_width(D)..(i + 1) * w];
                self.grad_v[i * gv..(i + 1) * gv].copy_from_slice(&g[..gv]);
                self.grad_u[i * gu..(i + 1) * gu].copy_from_slice(&g[gv..]);
            }
            if grad_v_read {
                halo.refresh(&mut self.grad_v, D * D);
            }
        } else {
            hydro_forces(config, &fields, visc.beta, &mut self.rows);
        }
        let pos = config.particles().positions();
        let own_mask = halo.own_mask().map(<[bool]>::to_vec);
        let own = |i: usize| own_mask.as_ref().is_none_or(|m| m[i]);
        let (dv, du, dalpha) = layout.split_mut(dvdt);
        // Particles the sink holds keep zero rates and leave the time step alone.
        self.sunk.clear();
        match sink_of(opts) {
            Some(g) => self.sunk.extend(pos.iter().map(|p| g.absorbs(p))),
            None => self.sunk.resize(n, false),
        }
        let mut acc_max = 0.0f64;
        for i in 0..n {
            if self.sunk[i] {
                dv[i * D..(i + 1) * D].fill(0.0);
                du[i] = 0.0;
                continue;
            }
            let row = &self.rows[i * w..(i + 1) * w];
            let g = opts.gravity.map(|g| g.acceleration(&pos[i]));
            let mut a2 = 0.0;
            for k in 0..D {
                let a = row[k] + g.map_or(0.0, |g| g[k]);
                dv[i * D + k] = a;
                a2 += a * a;
            }
            if own(i) {
                acc_max = acc_max.max(a2.sqrt());
            }
            du[i] = if opts.eos.evolves_energy() {
                row[D]
            } else {
                0.0
            };
        }
        // The viscosity switch, from the SPH acceleration (before the advection terms).
        match visc.switch {
            ViscositySwitch::MorrisMonaghan => {
                for i in 0..n {
                    let (div, _) = div_curl::<D>(&self.grad_v[i * D * D..(i + 1) * D * D]);
                    dalpha[i] = morris_monaghan_rate(&visc, alpha_state[i], div, self.c[i], h[i]);
                }
            }
            ViscositySwitch::CullenDehnen => {
                halo.refresh(dv, D);
                self.grad_a.resize(n * D * D, 0.0);
                field_gradient::<D, D>(config, dv, opts.gradient, &mut self.grad_a);
                let sign = cullen_dehnen_sign(config, rho, &self.grad_v);
                for i in 0..n {
                    let gv = &self.grad_v[i * D * D..(i + 1) * D * D];
                    let ga = &self.grad_a[i * D * D..(i + 1) * D * D];
                    let (div, _) = div_curl::<D>(gv);
                    // d(div v)/dt = div a - tr(V V).
                    let mut tr_vv = 0.0;
                    let mut shear2 = 0.0;
                    for l in 0..D {
                        for k in 0..D {
                            tr_vv += gv[l * D + k] * gv[k * D + l];
                            let s = 0.5 * (gv[l * D + k] + gv[k * D + l])
                                - if l == k { div / D as f64 } else { 0.0 };
                            shear2 += s * s;
                        }
                    }
                    let div_a: f64 = (0..D).map(|k| ga[k * D + k]).sum();
                    let vsig = self.rows[i * w + D + 1];
                    let target = cullen_dehnen_target(
                        &visc,
                        div_a - tr_vv,
                        div,
                        sign[i],
                        shear2,
                        vsig,
                        h[i],
                    );
                    dalpha[i] = cullen_dehnen_rate(&visc, alpha_state[i], target, vsig, h[i]);
                }
            }
            ViscositySwitch::Constant | ViscositySwitch::Balsara => {}
        }
        // The mass-conserving scheme's advection terms.
        let mut vsig_max = 0.0f64;
        if mc && opts.eos.evolves_energy() && !fused {
            field_gradient::<D, 1>(config, u, opts.gradient, &mut self.grad_u);
        }
        for i in 0..n {
            if !own(i) {
                dv[i * D..(i + 1) * D].fill(0.0);
                du[i] = 0.0;
                if !dalpha.is_empty() {
                    dalpha[i] = 0.0;
                }
                continue;
            }
            if self.sunk[i] {
                if !dalpha.is_empty() {
                    dalpha[i] = 0.0;
                }
                continue;
            }
            let mut rel2 = 0.0;
            if mc {
                for l in 0..D {
                    let mut s = 0.0;
                    for k in 0..D {
                        let rel = xdot[i * D + k] - v[i * D + k];
                        s += rel * self.grad_v[i * D * D + l * D + k];
                    }
                    dv[i * D + l] += s;
                }
                let mut s = 0.0;
                for k in 0..D {
                    let rel = xdot[i * D + k] - v[i * D + k];
                    rel2 += rel * rel;
                    if opts.eos.evolves_energy() {
                        s += rel * self.grad_u[i * D + k];
                    }
                }
                du[i] += s;
            }
            vsig_max = vsig_max.max(self.rows[i * w + D + 1] + rel2.sqrt());
        }
        self.vsig_max = vsig_max;
        self.acc_max = acc_max;
        if let Some(i) = dvdt.iter().position(|a| !a.is_finite()) {
            return Err(Error::NonFinite {
                what: "hydrodynamic rates",
                index: i,
                value: dvdt[i],
            });
        }
        Ok(())
    }
}

/// Cullen & Dehnen's R_i = (1/rho_i) sum_j sign(div v_j) m_j W_ij (self included).
fn cullen_dehnen_sign<const D: usize>(
    config: &Configuration<D>,
    rho: &[f64],
    grad_v: &[f64],
) -> Vec<f64> {
    let pos = config.particles().positions();
    let m = config.particles().masses();
    let h = config.particles().h();
    let kernel = config.kernel();
    let domain = config.domain();
    let list = config.neighbours();
    let mut out = vec![0.0; config.len()];
    crate::par::for_each_row(config.par(), &mut out, 1, |i, o| {
        let mut s = 0.0;
        for &j in list.row(i) {
            let j = j as usize;
            let (div, _) = div_curl::<D>(&grad_v[j * D * D..(j + 1) * D * D]);
            let r2 = domain.distance_sq(&pos[i], &pos[j]);
            s += div.signum() * m[j] * kernel.pair_weight(r2, h[i], h[j]);
        }
        o[0] = s / rho[i];
    });
    out
}
