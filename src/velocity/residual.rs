//! The check of every solve: the residual of Eq. (1) by a fresh application of A.

use crate::configuration::Configuration;
use crate::error::Result;
use crate::operator::{self, Form, LinearOperator, Strategy};
use crate::par::{for_each_row, Par};

/// The relative residual of Eq. (1), ||v - A xdot|| / ||v||, of each column, the largest over
/// the columns, in two norms. A column with v = 0 counts as 0 where A xdot is 0 there too,
/// and as infinite otherwise.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Residual {
    /// In the 2-norm.
    pub two: f64,
    /// In the max norm: ||v - A xdot||_inf / ||v||_inf.
    pub inf: f64,
    /// In the 2-norm, every column against the largest column's ||v|| (`SolverOptions::joint`).
    pub two_joint: f64,
    /// In the max norm, every column against the largest column's ||v||_inf.
    pub inf_joint: f64,
}

impl Residual {
    /// The 2-norm and max-norm residuals the solver's `joint` option asks for.
    pub fn pick(&self, joint: bool) -> (f64, f64) {
        if joint {
            (self.two_joint, self.inf_joint)
        } else {
            (self.two, self.inf)
        }
    }
}

/// Measures the residual of `xdot` by applying A afresh, evaluated by `strategy`, except
/// that cached weights are checked by cached neighbours (the same A with the kernel
/// evaluated anew from the lists: nothing stored twice). `scratch` holds A xdot (resized to
/// N x `ncols`).
///
/// ```
/// use lmc_sph::prelude::*;
/// use lmc_sph::velocity::true_residual;
/// let positions: Vec<[f64; 2]> = (0..400)
///     .map(|k| [(k % 20) as f64 / 20.0, (k / 20) as f64 / 20.0])
///     .collect();
/// let particles = Particles::uniform(positions, 1.0 / 400.0, 0.05).unwrap();
/// let kernel = Kernel::new(KernelKind::Gaussian, 2).unwrap();
/// let config = Configuration::new(particles, Domain::periodic_unit(), kernel, Par::Rayon).unwrap();
/// // A uniform velocity is its own kernel-weighted average: xdot = v solves Eq. (1).
/// let v = vec![1.0; 2 * config.len()];
/// let r = true_residual(&config, Strategy::OnTheFly, &v, &v, 2, &mut Vec::new()).unwrap();
/// assert!(r.two < 1e-14 && r.inf < 1e-14);
/// ```
///
/// Errors: only for [`Strategy::OnTheFly`], a kd-tree that cannot be built.
pub fn true_residual<const D: usize>(
    config: &Configuration<D>,
    strategy: Strategy,
    v: &[f64],
    xdot: &[f64],
    ncols: usize,
    scratch: &mut Vec<f64>,
) -> Result<Residual> {
    let a = operator::build(config, check_strategy(strategy), Form::Average)?;
    Ok(residual_of(&*a, v, xdot, ncols, config.par(), scratch))
}

/// The strategy that checks a solve made with `strategy`: itself, except cached weights,
/// checked by cached neighbours (the same A with the kernel evaluated anew from the lists:
/// nothing stored twice).
pub(crate) fn check_strategy(strategy: Strategy) -> Strategy {
    match strategy {
        Strategy::CachedWeights => Strategy::CachedNeighbours,
        s => s,
    }
}

/// [`true_residual`] through a given average operator `a`.
pub fn residual_of(
    a: &dyn LinearOperator,
    v: &[f64],
    xdot: &[f64],
    k: usize,
    par: Par,
    scratch: &mut Vec<f64>,
) -> Residual {
    let n = a.nrows();
    scratch.resize(n * k, 0.0);
    a.apply(xdot, scratch, k);
    for_each_row(par, scratch, k, |i, row| {
        for (c, e) in row.iter_mut().enumerate() {
            *e = v[i * k + c] - *e;
        }
    });
    let (sums, maxima) = residual_sums(scratch, v, k);
    Residual::from_sums(&sums, &maxima)
}

/// Per column c of the residual block `r` (N x k) and of `v`: `sums[2c..2c + 2]` =
/// (sum r^2, sum v^2) and `maxima[2c..2c + 2]` = (max |r|, max |v|), each in row order. The
/// parts a [`Residual`] is made of; a distributed solve completes them over processes.
pub(crate) fn residual_sums(r: &[f64], v: &[f64], k: usize) -> (Vec<f64>, Vec<f64>) {
    let n = r.len() / k.max(1);
    let mut sums = vec![0.0; 2 * k];
    let mut maxima = vec![0.0f64; 2 * k];
    for c in 0..k {
        let (mut rn, mut vn, mut ri, mut vi) = (0.0, 0.0, 0.0f64, 0.0f64);
        for i in 0..n {
            let (r, vv) = (r[i * k + c], v[i * k + c]);
            rn += r * r;
            vn += vv * vv;
            ri = ri.max(r.abs());
            vi = vi.max(vv.abs());
        }
        (sums[2 * c], sums[2 * c + 1]) = (rn, vn);
        (maxima[2 * c], maxima[2 * c + 1]) = (ri, vi);
    }
    (sums, maxima)
}

impl Residual {
    /// The relative residuals from [`residual_sums`]' parts.
    pub(crate) fn from_sums(sums: &[f64], maxima: &[f64]) -> Self {
        let mut out = Residual::default();
        let (mut rn_max, mut vn_max, mut ri_max, mut vi_max) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for (s, m) in sums.chunks_exact(2).zip(maxima.chunks_exact(2)) {
            let (rn, vn, ri, vi) = (s[0], s[1], m[0], m[1]);
            // (rn / vn).sqrt(), not a quotient of norms: one rounding fewer.
            out.two = out.two.max(relative(rn, vn).sqrt());
            out.inf = out.inf.max(relative(ri, vi));
            (rn_max, vn_max) = (rn_max.max(rn), vn_max.max(vn));
            (ri_max, vi_max) = (ri_max.max(ri), vi_max.max(vi));
        }
        out.two_joint = relative(rn_max, vn_max).sqrt();
        out.inf_joint = relative(ri_max, vi_max);
        out
    }
}

/// r / v for non-negative r and v: 0 for 0 / 0, infinite for r / 0.
fn relative(r: f64, v: f64) -> f64 {
    if v > 0.0 {
        r / v
    } else if r > 0.0 {
        f64::INFINITY
    } else {
        0.0
    }
}
