//! Snapshots of a run: a CSV table of the particles (`id,x,y[,z],mass,h,rho,vx,vy[,vz],
//! xdot_x,xdot_y[,xdot_z]`, and `u,P[,alpha]` for a hydrodynamic run) and a JSON file of metadata
//! beside it, both bit-exact, enough to restart a run exactly where it was written.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{read_csv, write_csv, write_json, CsvTable};
use crate::error::{Error, Result};

/// The box as written in metadata.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoxMeta {
    /// Lengths per axis.
    pub lengths: Vec<f64>,
    /// Periodicity per axis.
    pub periodic: Vec<bool>,
}

/// The kernel as written in metadata.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KernelMeta {
    /// Kernel name.
    pub name: String,
    /// Support radius over h.
    pub support_over_h: f64,
}

/// Metadata of a snapshot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SnapshotMeta {
    /// Dimension.
    pub dimension: usize,
    /// The box.
    #[serde(rename = "box")]
    pub domain: BoxMeta,
    /// The kernel.
    pub kernel: KernelMeta,
    /// Smoothing length (the largest, if they differ).
    pub h: f64,
    /// Particle count.
    pub n: usize,
    /// Time.
    pub time: f64,
    /// Steps taken to reach it.
    pub step: usize,
    /// Scheme name.
    pub scheme: String,
    /// Integrator name.
    pub integrator: String,
    /// Nominal time step.
    pub dt: f64,
    /// Solver name.
    pub solver: String,
    /// Preconditioner name.
    pub precond: String,
    /// Solver tolerance.
    pub tol: f64,
    /// ||v - A xdot||_inf / ||v||_inf by a fresh application of A (0 for the standard scheme).
    pub true_residual_inf: f64,
    /// The artificial viscosity switch of a hydrodynamic run (absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub viscosity: Option<String>,
}

/// The particles of a snapshot (flat row-major blocks of D entries per particle).
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    /// Metadata.
    pub meta: SnapshotMeta,
    /// Positions.
    pub positions: Vec<f64>,
    /// Masses.
    pub masses: Vec<f64>,
    /// Smoothing lengths.
    pub h: Vec<f64>,
    /// Summation densities.
    pub rho: Vec<f64>,
    /// Fluid velocities.
    pub v: Vec<f64>,
    /// Particle velocities.
    pub xdot: Vec<f64>,
    /// Specific internal energies and pressures (hydrodynamic runs only).
    pub hydro: Option<HydroColumns>,
}

/// The columns a hydrodynamic snapshot adds.
#[derive(Clone, Debug, PartialEq)]
pub struct HydroColumns {
    /// Specific internal energies u.
    pub u: Vec<f64>,
    /// Pressures P.
    pub p: Vec<f64>,
    /// Viscosity coefficients, when a switch evolves them (the `alpha` column).
    pub alpha: Option<Vec<f64>>,
}

const AXES: [&str; 3] = ["x", "y", "z"];

/// The columns: `hydro` adds u and P, `alpha` the viscosity coefficient after them.
fn header(d: usize, hydro: bool, alpha: bool) -> Vec<String> {
    let mut h = vec!["id".to_string()];
    h.extend(AXES[..d].iter().map(|s| s.to_string()));
    h.extend(["mass", "h", "rho"].map(String::from));
    h.extend(AXES[..d].iter().map(|s| format!("v{s}")));
    h.extend(AXES[..d].iter().map(|s| format!("xdot_{s}")));
    if hydro {
        h.extend(["u", "P"].map(String::from));
    }
    if hydro && alpha {
        h.push("alpha".into());
    }
    h
}

/// The JSON path beside a snapshot CSV (same stem).
pub fn meta_path(csv: &Path) -> PathBuf {
    csv.with_extension("json")
}

/// Writes `snap` to `csv` and its metadata to the JSON file of the same stem.
pub fn write_snapshot(csv: &Path, snap: &Snapshot) -> Result<()> {
    let d = snap.meta.dimension;
    let n = snap.masses.len();
    for (what, len, want) in [
        ("snapshot positions", snap.positions.len(), n * d),
        ("snapshot smoothing lengths", snap.h.len(), n),
        ("snapshot densities", snap.rho.len(), n),
        ("snapshot velocities", snap.v.len(), n * d),
        ("snapshot particle velocities", snap.xdot.len(), n * d),
    ] {
        crate::error::check_len(what, want, len)?;
    }
    if let Some(hc) = &snap.hydro {
        crate::error::check_len("snapshot internal energies", n, hc.u.len())?;
        crate::error::check_len("snapshot pressures", n, hc.p.len())?;
        if let Some(a) = &hc.alpha {
            crate::error::check_len("snapshot viscosity coefficients", n, a.len())?;
        }
    }
    let rows = (0..n)
        .map(|i| {
            let mut r = vec![i as f64];
            r.extend_from_slice(&snap.positions[i * d..(i + 1) * d]);
            r.extend([snap.masses[i], snap.h[i], snap.rho[i]]);
            r.extend_from_slice(&snap.v[i * d..(i + 1) * d]);
            r.extend_from_slice(&snap.xdot[i * d..(i + 1) * d]);
            if let Some(hc) = &snap.hydro {
                r.extend([hc.u[i], hc.p[i]]);
                if let Some(a) = &hc.alpha {
                    r.push(a[i]);
                }
            }
            r
        })
        .collect();
    write_csv(
        csv,
        &CsvTable {
            header: header(
                d,
                snap.hydro.is_some(),
                snap.hydro.as_ref().is_some_and(|h| h.alpha.is_some()),
            ),
            rows,
        },
    )?;
    write_json(&meta_path(csv), &snap.meta)
}

/// Reads a snapshot written by [`write_snapshot`].
pub fn read_snapshot(csv: &Path) -> Result<Snapshot> {
    let mp = meta_path(csv);
    let text = std::fs::read_to_string(&mp).map_err(|e| Error::io(&mp, e))?;
    let meta: SnapshotMeta = serde_json::from_str(&text).map_err(|e| Error::Parse {
        path: mp.clone(),
        reason: e.to_string(),
    })?;
    let d = meta.dimension;
    if !(1..=3).contains(&d) {
        return Err(Error::Parse {
            path: mp,
            reason: format!("dimension {d}"),
        });
    }
    let table = read_csv(csv)?;
    let alpha = table.header == header(d, true, true);
    let hydro = alpha || table.header == header(d, true, false);
    if !hydro && table.header != header(d, false, false) {
        return Err(Error::Parse {
            path: csv.into(),
            reason: format!("unexpected header {:?}", table.header),
        });
    }
    let n = table.rows.len();
    if n != meta.n {
        return Err(Error::Parse {
            path: csv.into(),
            reason: format!("{n} rows, metadata says {}", meta.n),
        });
    }
    let col = |c: usize| table.rows.iter().map(|r| r[c]).collect::<Vec<f64>>();
    let block = |first: usize| {
        table
            .rows
            .iter()
            .flat_map(|r| r[first..first + d].to_vec())
            .collect::<Vec<f64>>()
    };
    Ok(Snapshot {
        positions: block(1),
        masses: col(1 + d),
        h: col(2 + d),
        rho: col(3 + d),
        v: block(4 + d),
        xdot: block(4 + 2 * d),
        hydro: hydro.then(|| HydroColumns {
            u: col(4 + 3 * d),
            p: col(5 + 3 * d),
            alpha: alpha.then(|| col(6 + 3 * d)),
        }),
        meta,
    })
}
