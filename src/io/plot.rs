//! PNG figures drawn with plotters, pure Rust: the font (DejaVu Sans) is embedded through the
//! `dejavu` crate and registered with plotters' `ab_glyph` backend, so no system font library
//! is needed.
//!
//! - [`plot_fig1`]: the paper's Fig. 1, two panels side by side (standard SPH left,
//!   mass-conserving right), particles coloured by density on one shared colour scale with a
//!   colour bar.
//! - [`plot_density_error`]: max and mean |rho - 1| against time for each scheme, log-scaled.

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::error::{Error, Result};

/// One panel of [`plot_fig1`]: particle positions in the unit box and the value that colours
/// them (the density).
#[derive(Clone, Copy, Debug)]
pub struct PanelData<'a> {
    /// Panel title, e.g. "standard SPH".
    pub title: &'a str,
    /// Particle positions (x, y); only the first two coordinates of a 3D run are needed.
    pub positions: &'a [[f64; 2]],
    /// One value per particle (the density rho_i).
    pub values: &'a [f64],
}

/// Layout of [`plot_fig1`].
#[derive(Clone, Debug, PartialEq)]
pub struct Fig1Options {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// The time shown in the figure title (none: no time).
    pub time: Option<f64>,
    /// The colour scale's range; `None`: the min and max over both panels.
    pub range: Option<(f64, f64)>,
    /// Label of the colour bar.
    pub colour_label: String,
    /// Marker radius in pixels; `None`: chosen from the particle count.
    pub marker_radius: Option<u32>,
}

impl Default for Fig1Options {
    fn default() -> Self {
        Fig1Options {
            width: 1400,
            height: 680,
            time: None,
            range: None,
            colour_label: "density ρ".to_string(),
            marker_radius: None,
        }
    }
}

/// The density errors of one scheme against time, for [`plot_density_error`].
#[derive(Clone, Debug, PartialEq)]
pub struct DensityErrorSeries {
    /// The scheme, e.g. "mass-conserving SPH".
    pub label: String,
    /// (t, max_i |rho_i - 1|).
    pub max_abs: Vec<(f64, f64)>,
    /// (t, mean_i |rho_i - 1|).
    pub mean_abs: Vec<(f64, f64)>,
}

/// Layout of [`plot_density_error`].
#[derive(Clone, Debug, PartialEq)]
pub struct DensityErrorOptions {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Figure title.
    pub title: String,
    /// Logarithmic y axis (zeros are drawn at the bottom of the axis).
    pub log_y: bool,
}

impl Default for DensityErrorOptions {
    fn default() -> Self {
        DensityErrorOptions {
            width: 1000,
            height: 650,
            title: "density error |ρ − 1| against time".to_string(),
            log_y: true,
        }
    }
}

/// Registers the embedded font once; plotters' ab_glyph backend has no other source of glyphs.
pub(super) fn ensure_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
            .is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(Error::invalid(
            "font",
            "the embedded DejaVu Sans font could not be loaded",
        ))
    }
}

/// A drawing error as the crate's I/O error on `path`.
pub(super) fn draw_err<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> Error + '_ {
    move |e| Error::io(path, std::io::Error::other(format!("drawing failed: {e}")))
}

/// Checks an image size in pixels (width 200..=10000, height 150..=10000).
pub(super) fn check_size(width: u32, height: u32) -> Result<()> {
    if !(200..=10_000).contains(&width) || !(150..=10_000).contains(&height) {
        return Err(Error::invalid(
            "image size",
            format!("{width} x {height} pixels (width 200..10000, height 150..10000)"),
        ));
    }
    Ok(())
}

/// The viridis colour map at s in [0, 1] (piecewise linear through nine samples).
pub fn viridis(s: f64) -> RGBColor {
    const C: [(f64, f64, f64); 9] = [
        (68.0, 1.0, 84.0),
        (71.0, 44.0, 122.0),
        (59.0, 81.0, 139.0),
        (44.0, 113.0, 142.0),
        (33.0, 144.0, 141.0),
        (39.0, 173.0, 129.0),
        (92.0, 200.0, 99.0),
        (170.0, 220.0, 50.0),
        (253.0, 231.0, 37.0),
    ];
    let s = if s.is_nan() { 0.0 } else { s.clamp(0.0, 1.0) };
    let x = s * (C.len() - 1) as f64;
    let k = (x.floor() as usize).min(C.len() - 2);
    let f = x - k as f64;
    let lerp = |a: f64, b: f64| (a + f * (b - a)).round() as u8;
    RGBColor(
        lerp(C[k].0, C[k + 1].0),
        lerp(C[k].1, C[k + 1].1),
        lerp(C[k].2, C[k + 1].2),
    )
}

fn check_panel(p: &PanelData<'_>) -> Result<()> {
    if p.positions.is_empty() {
        return Err(Error::Empty);
    }
    crate::error::check_len("panel values", p.positions.len(), p.values.len())?;
    crate::error::check_finite("panel value", p.values)?;
    for (index, x) in p.positions.iter().enumerate() {
        if let Some(&value) = x.iter().find(|c| !c.is_finite()) {
            return Err(Error::NonFinite {
                what: "panel position",
                index,
                value,
            });
        }
    }
    Ok(())
}

/// Draws the paper's Fig. 1 to the PNG `path`: `left` and `right` panels of particles in the
/// unit box coloured by their values on one shared colour scale, a colour bar with tick labels
/// at the right, and the time in the title.
///
/// Errors: empty panels, values and positions of different lengths, non-finite data, a bad
/// range or image size, a file that cannot be written.
pub fn plot_fig1(
    path: &Path,
    left: &PanelData<'_>,
    right: &PanelData<'_>,
    options: &Fig1Options,
) -> Result<()> {
    check_panel(left)?;
    check_panel(right)?;
    check_size(options.width, options.height)?;
    let (lo, hi) = match options.range {
        Some((lo, hi)) if lo.is_finite() && hi.is_finite() && lo < hi => (lo, hi),
        Some((lo, hi)) => {
            return Err(Error::invalid(
                "colour range",
                format!("[{lo}, {hi}] must be finite with lo < hi"),
            ))
        }
        None => {
            let all = left.values.iter().chain(right.values);
            let lo = all.clone().copied().fold(f64::INFINITY, f64::min);
            let hi = all.copied().fold(f64::NEG_INFINITY, f64::max);
            if hi > lo {
                (lo, hi)
            } else {
                // All values equal: a small symmetric range around them.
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
    let title = match options.time {
        Some(t) => format!("t = {t:.3}"),
        None => String::new(),
    };
    let body = if title.is_empty() {
        root.clone()
    } else {
        root.titled(&title, ("sans-serif", (h / 22).max(14)))
            .map_err(&err)?
    };
    let bar_w = (w / 9).max(90);
    let panel_w = (w - bar_w) / 2;
    let areas = body.split_by_breakpoints([panel_w, 2 * panel_w], [] as [u32; 0]);
    let font = (h / 34).max(11);
    for (area, panel) in areas.iter().zip([left, right]) {
        let mut chart = ChartBuilder::on(area)
            .caption(panel.title, ("sans-serif", (h / 26).max(13)))
            .margin(10)
            .x_label_area_size(font * 3)
            .y_label_area_size(font * 3)
            .build_cartesian_2d(0.0..1.0, 0.0..1.0)
            .map_err(&err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x")
            .y_desc("y")
            .x_labels(6)
            .y_labels(6)
            .label_style(("sans-serif", font))
            .axis_desc_style(("sans-serif", font))
            .draw()
            .map_err(&err)?;
        let (px, py) = chart.plotting_area().dim_in_pixel();
        let radius = options.marker_radius.unwrap_or_else(|| {
            let spacing = px.min(py) as f64 / (panel.positions.len() as f64).sqrt();
            (0.32 * spacing).round().clamp(1.0, 12.0) as u32
        });
        chart
            .draw_series(panel.positions.iter().zip(panel.values).map(|(p, &v)| {
                let c = viridis((v - lo) / (hi - lo));
                Circle::new((p[0], p[1]), radius, c.filled())
            }))
            .map_err(&err)?;
    }
    let margins = (10 + (h / 26).max(13) + 10, 10 + font * 3);
    draw_colour_bar(
        &areas[2],
        (lo, hi),
        &options.colour_label,
        font,
        margins,
        path,
    )?;
    root.present().map_err(&err)?;
    Ok(())
}

/// A colour bar on `area`: a column of 256 viridis slices over `range` with the value axis
/// beside it, labelled `label`; `margins` are its top and bottom margins in pixels.
pub(super) fn draw_colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    (lo, hi): (f64, f64),
    label: &str,
    font: u32,
    margins: (u32, u32),
    path: &Path,
) -> Result<()> {
    let err = draw_err(path);
    let mut bar = ChartBuilder::on(area)
        .margin_top(margins.0)
        .margin_bottom(margins.1)
        .margin_left(10)
        .margin_right(10)
        .y_label_area_size(font * 4)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(&err)?;
    bar.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(label)
        .y_labels(8)
        .y_label_formatter(&|v: &f64| format!("{v:.3}"))
        .label_style(("sans-serif", font))
        .axis_desc_style(("sans-serif", font))
        .draw()
        .map_err(&err)?;
    let slices = 256;
    bar.draw_series((0..slices).map(|k| {
        let a = lo + (hi - lo) * k as f64 / slices as f64;
        let b = lo + (hi - lo) * (k + 1) as f64 / slices as f64;
        let c = viridis((k as f64 + 0.5) / slices as f64);
        Rectangle::new([(0.0, a), (1.0, b)], c.filled())
    }))
    .map_err(&err)?;
    Ok(())
}

/// Colours of the schemes in [`plot_density_error`], in order; also the colour list of
/// [`super::plot_panels`].
pub(super) const SERIES_COLOURS: [RGBColor; 4] = [
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// Draws the density errors against time to the PNG `path`: for each series its max |rho - 1|
/// (solid line) and mean |rho - 1| (dashed line with markers), one colour per series, a legend.
///
/// Errors: no series, a series without points, non-finite or negative values, a bad image
/// size, a file that cannot be written.
pub fn plot_density_error(
    path: &Path,
    series: &[DensityErrorSeries],
    options: &DensityErrorOptions,
) -> Result<()> {
    if series.is_empty() {
        return Err(Error::Empty);
    }
    check_size(options.width, options.height)?;
    let mut t_range = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y_range = (f64::INFINITY, f64::NEG_INFINITY);
    for s in series {
        if s.max_abs.is_empty() && s.mean_abs.is_empty() {
            return Err(Error::invalid(
                "density error series",
                format!("'{}' has no points", s.label),
            ));
        }
        for (index, &(t, e)) in s.max_abs.iter().chain(&s.mean_abs).enumerate() {
            if !(t.is_finite() && e.is_finite() && e >= 0.0) {
                return Err(Error::invalid(
                    "density error series",
                    format!("'{}' point {index} is ({t}, {e})", s.label),
                ));
            }
            t_range = (t_range.0.min(t), t_range.1.max(t));
            if e > 0.0 || !options.log_y {
                y_range = (y_range.0.min(e), y_range.1.max(e));
            }
        }
    }
    if t_range.1 <= t_range.0 {
        t_range = (t_range.0 - 0.5, t_range.0 + 0.5);
    }
    if !y_range.0.is_finite() {
        y_range = (1e-3, 1.0); // every value zero on a log axis
    }
    ensure_font()?;
    let err = draw_err(path);
    let (w, h) = (options.width, options.height);
    let font = (h / 32).max(11);
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let mut builder = ChartBuilder::on(&root);
    builder
        .caption(options.title.as_str(), ("sans-serif", (h / 24).max(13)))
        .margin(15)
        .x_label_area_size(font * 3)
        .y_label_area_size(font * 5);
    let x_range = t_range.0..t_range.1;
    if options.log_y {
        // A decade of room below the smallest positive value; zeros sit at the bottom.
        let (ylo, yhi) = (y_range.0 / 3.0, y_range.1 * 3.0);
        let mut chart = builder
            .build_cartesian_2d(x_range, (ylo..yhi).log_scale())
            .map_err(&err)?;
        chart
            .configure_mesh()
            .x_desc("t")
            .y_desc("|ρ − 1|")
            .y_label_formatter(&|v: &f64| format!("{v:.0e}"))
            .label_style(("sans-serif", font))
            .axis_desc_style(("sans-serif", font))
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(&err)?;
        draw_error_lines(&mut chart, series, font, ylo, &err)?;
    } else {
        let yhi = if y_range.1 > 0.0 {
            1.1 * y_range.1
        } else {
            1.0
        };
        let mut chart = builder
            .build_cartesian_2d(x_range, 0.0..yhi)
            .map_err(&err)?;
        chart
            .configure_mesh()
            .x_desc("t")
            .y_desc("|ρ − 1|")
            .label_style(("sans-serif", font))
            .axis_desc_style(("sans-serif", font))
            .draw()
            .map_err(&err)?;
        draw_error_lines(&mut chart, series, font, 0.0, &err)?;
    }
    root.present().map_err(&err)?;
    Ok(())
}

fn draw_error_lines<'a, DB, CT, E>(
    chart: &mut ChartContext<'a, DB, CT>,
    series: &[DensityErrorSeries],
    font: u32,
    floor: f64,
    err: &impl Fn(DrawingAreaErrorKind<E>) -> Error,
) -> Result<()>
where
    DB: DrawingBackend<ErrorType = E> + 'a,
    E: std::error::Error + Send + Sync,
    CT: CoordTranslate<From = (f64, f64)>,
{
    for (k, s) in series.iter().enumerate() {
        let colour = SERIES_COLOURS[k % SERIES_COLOURS.len()];
        let clamp = |&(t, e): &(f64, f64)| (t, e.max(floor));
        chart
            .draw_series(LineSeries::new(
                s.max_abs.iter().map(clamp),
                colour.stroke_width(3),
            ))
            .map_err(err)?
            .label(format!("{}: max", s.label))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 30, y)], colour.stroke_width(3))
            });
        chart
            .draw_series(DashedLineSeries::new(
                s.mean_abs.iter().map(clamp),
                10,
                6,
                colour.stroke_width(2),
            ))
            .map_err(err)?
            .label(format!("{}: mean", s.label))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 12, y)], colour.stroke_width(2))
            });
        chart
            .draw_series(
                s.mean_abs
                    .iter()
                    .map(|p| Circle::new(clamp(p), 3, colour.filled())),
            )
            .map_err(err)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", font))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    Ok(())
}
