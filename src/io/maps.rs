//! A grid of particle maps: panels of (x, y) positions coloured by a value on one shared
//! colour scale (linear or logarithmic), each panel with its own extent, a colour bar at the
//! right. The ring's and the Kelvin–Helmholtz figures use it.

use std::path::Path;

use plotters::prelude::*;

use super::plot::{check_size, draw_colour_bar, draw_err, ensure_font, viridis};
use crate::error::{check_finite, check_len, Error, Result};

/// One panel of [`plot_maps`].
#[derive(Clone, Copy, Debug)]
pub struct MapPanel<'a> {
    /// The panel's title.
    pub title: &'a str,
    /// Positions (x, y), N x 2 row-major.
    pub positions: &'a [f64],
    /// One value per particle.
    pub values: &'a [f64],
    /// The panel's extent ((x_min, x_max), (y_min, y_max)).
    pub extent: ((f64, f64), (f64, f64)),
}

/// Layout and colour scale of [`plot_maps`].
#[derive(Clone, Debug, PartialEq)]
pub struct MapsOptions {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Figure title (empty: none).
    pub title: String,
    /// Panels per row.
    pub columns: usize,
    /// The colour range; `None`: the min and max over all panels (positive values only on a
    /// log scale).
    pub range: Option<(f64, f64)>,
    /// Colour by log10 of the value (non-positive values take the bottom colour).
    pub log: bool,
    /// Label of the colour bar.
    pub colour_label: String,
    /// Marker radius in pixels.
    pub marker_radius: u32,
}

impl Default for MapsOptions {
    fn default() -> Self {
        MapsOptions {
            width: 1600,
            height: 900,
            title: String::new(),
            columns: 4,
            range: None,
            log: false,
            colour_label: "value".into(),
            marker_radius: 1,
        }
    }
}

/// Draws the panels (row-major, `columns` to a row) to the PNG `path`.
///
/// Errors: no panels ([`Error::Empty`]), zero columns, positions and values of different
/// lengths, non-finite data, an empty extent, a bad range or image size, a file that cannot be
/// written.
pub fn plot_maps(path: &Path, panels: &[MapPanel<'_>], options: &MapsOptions) -> Result<()> {
    if panels.is_empty() {
        return Err(Error::Empty);
    }
    if options.columns == 0 {
        return Err(Error::invalid("columns", "must be at least 1"));
    }
    check_size(options.width, options.height)?;
    for p in panels {
        check_len("map values", 2 * p.values.len(), p.positions.len())?;
        check_finite("map value", p.values)?;
        check_finite("map position", p.positions)?;
        let ((x0, x1), (y0, y1)) = p.extent;
        if !(x0 < x1 && y0 < y1 && [x0, x1, y0, y1].iter().all(|a| a.is_finite())) {
            return Err(Error::invalid("map extent", format!("{:?}", p.extent)));
        }
    }
    let scale = |v: f64| if options.log { v.log10() } else { v };
    let (lo, hi) = match options.range {
        Some((lo, hi)) if lo < hi && (!options.log || lo > 0.0) => (scale(lo), scale(hi)),
        Some(r) => return Err(Error::invalid("colour range", format!("{r:?}"))),
        None => {
            let all = panels
                .iter()
                .flat_map(|p| p.values.iter().copied())
                .filter(|&v| !options.log || v > 0.0)
                .map(scale);
            let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
            if !(lo.is_finite() && hi.is_finite()) {
                (0.0, 1.0)
            } else if hi > lo {
                (lo, hi)
            } else {
                let pad = 1e-3 * lo.abs().max(1.0);
                (lo - pad, hi + pad)
            }
        }
    };
    ensure_font()?;
    let err = draw_err(path);
    let (w, h) = (options.width, options.height);
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let body = if options.title.is_empty() {
        root.clone()
    } else {
        root.titled(&options.title, ("sans-serif", (h / 30).max(14)))
            .map_err(&err)?
    };
    let bar_w = (w / 12).max(90);
    let (grid, bar_area) = body.split_horizontally(w - bar_w);
    let columns = options.columns.min(panels.len());
    let rows = panels.len().div_ceil(columns);
    let cells = grid.split_evenly((rows, columns));
    let font = (h / (30 * rows as u32).max(1)).clamp(10, 16);
    for (cell, p) in cells.iter().zip(panels) {
        let ((x0, x1), (y0, y1)) = p.extent;
        let mut chart = ChartBuilder::on(cell)
            .caption(p.title, ("sans-serif", font + 2))
            .margin(6)
            .x_label_area_size(font * 2)
            .y_label_area_size(font * 3)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(&err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(5)
            .y_labels(5)
            .label_style(("sans-serif", font))
            .draw()
            .map_err(&err)?;
        let r = options.marker_radius;
        chart
            .draw_series(
                p.positions
                    .chunks_exact(2)
                    .zip(p.values)
                    .filter(|(x, _)| (x0..=x1).contains(&x[0]) && (y0..=y1).contains(&x[1]))
                    .map(|(x, &v)| {
                        let s = if options.log && v <= 0.0 {
                            0.0
                        } else {
                            (scale(v) - lo) / (hi - lo)
                        };
                        Circle::new((x[0], x[1]), r, viridis(s.clamp(0.0, 1.0)).filled())
                    }),
            )
            .map_err(&err)?;
    }
    let label = if options.log {
        format!("log10 {}", options.colour_label)
    } else {
        options.colour_label.clone()
    };
    draw_colour_bar(&bar_area, (lo, hi), &label, font, (40, 10 + font * 2), path)?;
    root.present().map_err(&err)?;
    Ok(())
}
