//! Continuing a hydrodynamic run from one of its snapshots: the state read back and checked
//! against the problem and the options, so that the run ends bit-identical to the one that
//! wrote it.

use super::hydro_problem::{HydroProblem, HydroRunOptions};
use crate::error::{Error, Result};
use crate::io::snapshot::read_snapshot;
use crate::kernel::Kernel;
use crate::scheme::SchemeKind;

/// The state of a run read back from a snapshot, checked against the problem and options.
pub(crate) struct Restart {
    pub(crate) scheme: SchemeKind,
    pub(crate) t: f64,
    pub(crate) step: usize,
    pub(crate) positions: Vec<f64>,
    pub(crate) v: Vec<f64>,
    pub(crate) u: Vec<f64>,
    pub(crate) alpha: Option<Vec<f64>>,
    pub(crate) xdot: Vec<f64>,
}

impl Restart {
    /// Reads `path` and checks that it is a snapshot of `problem` run with `opts`' kernel and
    /// viscosity: dimension, particle count, masses and smoothing lengths (bitwise), the
    /// hydrodynamic columns, and an alpha column exactly when the switch evolves one.
    pub(crate) fn read<const D: usize>(
        path: &std::path::Path,
        problem: &HydroProblem<D>,
        opts: &HydroRunOptions,
    ) -> Result<Self> {
        let bad = |why: String| Error::invalid("restart", format!("{}: {why}", path.display()));
        let s = read_snapshot(path)?;
        if s.meta.dimension != D {
            return Err(bad(format!("{}-dimensional, not {D}", s.meta.dimension)));
        }
        if s.masses != problem.masses || s.h != problem.h {
            return Err(bad(format!(
                "not a snapshot of this {} problem (masses or smoothing lengths differ)",
                problem.name
            )));
        }
        let kernel = Kernel::new(opts.kernel, D)?;
        if s.meta.kernel.name != kernel.name() {
            return Err(bad(format!(
                "written with the {} kernel, not {}",
                s.meta.kernel.name,
                kernel.name()
            )));
        }
        let switch = opts.hydro.viscosity.switch.name();
        if s.meta.viscosity.as_deref().is_some_and(|v| v != switch) {
            return Err(bad(format!(
                "written with the {} viscosity, not {switch}",
                s.meta.viscosity.as_deref().unwrap_or_default()
            )));
        }
        let Some(hc) = s.hydro else {
            return Err(bad("no hydrodynamic columns (u, P)".into()));
        };
        if hc.alpha.is_some() != opts.hydro.viscosity.evolves() {
            return Err(bad(format!(
                "an alpha column is needed exactly when the switch evolves alpha ({switch})"
            )));
        }
        let scheme: SchemeKind = s.meta.scheme.parse()?;
        if !opts.schemes.contains(&scheme) {
            return Err(bad(format!("a {scheme} snapshot, a scheme not asked for")));
        }
        Ok(Restart {
            scheme,
            t: s.meta.time,
            step: s.meta.step,
            positions: s.positions,
            v: s.v,
            u: hc.u,
            alpha: hc.alpha,
            xdot: s.xdot,
        })
    }
}
