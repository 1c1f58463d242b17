//! Files: Matrix Market export, CSV particle tables, JSON metadata, PNG figures (Fig. 1, density
//! errors, generic x–y panels, particle maps), VTK snapshots for ParaView. Floats are written in Rust's shortest
//! round-trip form (VTK: binary `Float64`), so every value reads back bit-exact.

mod csv;
mod maps;
mod matrix_market;
mod panels;
mod plot;
pub mod snapshot;
pub mod vtk;

pub use csv::{read_csv, write_csv, CsvTable};
pub use maps::{plot_maps, MapPanel, MapsOptions};
pub use matrix_market::{read_matrix_market, write_matrix_market};
pub use panels::{plot_panels, PanelsOptions, XyPanel, XySeries, XyStyle};
pub use plot::{
    plot_density_error, plot_fig1, viridis, DensityErrorOptions, DensityErrorSeries, Fig1Options,
    PanelData,
};
pub use vtk::{read_vtu, write_pvd, write_vtu, VtkField, VtuData};

use std::path::Path;

use crate::error::{Error, Result};

/// Formats a float so that parsing it gives the same bits back (shortest round-trip digits).
pub fn fmt_f64(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || (1e-5..1e16).contains(&a) || !x.is_finite() {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// Creates a directory and its parents, with a clear error.
pub fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))
}

/// Creates `out/snapshots` and checks that `out` takes a file, so that a run fails on an
/// unwritable directory before any work rather than after it.
pub fn prepare_output(out: &Path) -> Result<()> {
    create_dir(&out.join("snapshots"))?;
    let probe = out.join(".write-test");
    std::fs::write(&probe, b"").map_err(|e| Error::io(&probe, e))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Writes a serialisable value as pretty JSON.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(|e| Error::Parse {
        path: path.into(),
        reason: e.to_string(),
    })?;
    std::fs::write(path, text + "\n").map_err(|e| Error::io(path, e))
}
