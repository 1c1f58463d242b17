//! A generic PNG figure of x–y panels (shock-tube profiles, v_φ against r, L1 errors against N
//! on log–log axes): [`plot_panels`] draws a grid of [`XyPanel`]s of [`XySeries`] as points,
//! solid or dashed lines, with the colours, font and error conventions of the other figures.

use std::ops::Range;
use std::path::Path;

use plotters::coord::ranged1d::{KeyPointHint, NoDefaultFormatting, Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

use super::plot::{check_size, draw_err, ensure_font, SERIES_COLOURS};
use crate::error::{Error, Result};

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum XyStyle {
    /// Filled circles of this radius in pixels (at least 1).
    Points(u32),
    /// A solid line of this width in pixels (at least 1).
    Line(u32),
    /// A dashed line of this width in pixels (at least 1).
    Dashed(u32),
}

/// One series of a panel.
#[derive(Clone, Debug, PartialEq)]
pub struct XySeries {
    /// Legend entry; an empty label leaves the series out of the legend.
    pub label: String,
    /// The points (x, y), all finite; on a log axis the non-positive ones are skipped.
    pub points: Vec<(f64, f64)>,
    /// How the series is drawn.
    pub style: XyStyle,
    /// Index into the shared colour list (taken modulo its length); series with the same colour
    /// index share a colour.
    pub colour: usize,
}

/// One panel.
#[derive(Clone, Debug, PartialEq)]
pub struct XyPanel {
    /// Panel title (empty: none).
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// Logarithmic x axis.
    pub log_x: bool,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// The series, drawn in order (later ones on top).
    pub series: Vec<XySeries>,
}

/// The figure's layout.
#[derive(Clone, Debug, PartialEq)]
pub struct PanelsOptions {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Figure title (empty: none).
    pub title: String,
    /// Panels per row (fewer panels than this: one row of all of them).
    pub columns: usize,
}

impl Default for PanelsOptions {
    fn default() -> Self {
        PanelsOptions {
            width: 1400,
            height: 900,
            title: String::new(),
            columns: 2,
        }
    }
}

/// Draws the panels in a grid (row-major) to the PNG `path`, each with its axes, labels and a
/// legend (upper right, only series with a non-empty label).
///
/// The axis ranges come from the data with 5% margins (on a log axis, 5% of the decades); a
/// degenerate range is widened by ±0.5 (±10⁻⁶|v| where that is larger), or ×/÷2 on a log axis.
/// Log axes skip the non-positive values.
///
/// Errors: no panels ([`Error::Empty`]); zero columns, a bad image size, a panel without series,
/// a series without points, a non-finite point (naming the series and the index), a series with
/// no point drawable on its panel's log axes; a file that cannot be written.
pub fn plot_panels(path: &Path, panels: &[XyPanel], options: &PanelsOptions) -> Result<()> {
    if panels.is_empty() {
        return Err(Error::Empty);
    }
    if options.columns == 0 {
        return Err(Error::invalid("columns", "must be at least 1"));
    }
    check_size(options.width, options.height)?;
    let axes = panels
        .iter()
        .enumerate()
        .map(|(p, panel)| panel_axes(p, panel))
        .collect::<Result<Vec<_>>>()?;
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
    let columns = options.columns.min(panels.len());
    let rows = panels.len().div_ceil(columns);
    let cells = body.split_evenly((rows, columns));
    for ((cell, panel), (x, y)) in cells.iter().zip(panels).zip(axes) {
        draw_panel(cell, panel, x, y, path)?;
    }
    root.present().map_err(&err)?;
    Ok(())
}

/// The name of series `s` of panel `p` in error messages.
fn series_name(p: usize, panel: &XyPanel, s: usize, series: &XySeries) -> String {
    format!(
        "series {s} '{}' of panel {p} '{}'",
        series.label, panel.title
    )
}

/// Whether a point is drawn on the panel's axes (log axes skip non-positive values).
fn drawable(panel: &XyPanel, (x, y): (f64, f64)) -> bool {
    (!panel.log_x || x > 0.0) && (!panel.log_y || y > 0.0)
}

/// Checks a panel's series and gives its two axes.
fn panel_axes(p: usize, panel: &XyPanel) -> Result<(Axis, Axis)> {
    if panel.series.is_empty() {
        return Err(Error::invalid(
            "panel",
            format!("panel {p} '{}' has no series", panel.title),
        ));
    }
    let mut xr = (f64::INFINITY, f64::NEG_INFINITY);
    let mut yr = (f64::INFINITY, f64::NEG_INFINITY);
    for (s, series) in panel.series.iter().enumerate() {
        if series.points.is_empty() {
            return Err(Error::invalid(
                "panel series",
                format!("{} has no points", series_name(p, panel, s, series)),
            ));
        }
        if let Some(index) = series
            .points
            .iter()
            .position(|&(x, y)| !(x.is_finite() && y.is_finite()))
        {
            let (x, y) = series.points[index];
            return Err(Error::invalid(
                "panel series",
                format!(
                    "{} point {index} is ({x}, {y}), not finite",
                    series_name(p, panel, s, series)
                ),
            ));
        }
        let mut any = false;
        for &(x, y) in series.points.iter().filter(|&&q| drawable(panel, q)) {
            any = true;
            xr = (xr.0.min(x), xr.1.max(x));
            yr = (yr.0.min(y), yr.1.max(y));
        }
        if !any {
            let which = match (panel.log_x, panel.log_y) {
                (true, true) => "x and y",
                (true, false) => "x",
                _ => "y",
            };
            return Err(Error::invalid(
                "panel series",
                format!(
                    "{} has no point with positive {which} for the log axes",
                    series_name(p, panel, s, series)
                ),
            ));
        }
    }
    Ok((Axis::new(xr, panel.log_x), Axis::new(yr, panel.log_y)))
}

/// A linear or logarithmic axis over f64 values; the log axis ticks at powers of ten (or at
/// 1, 2, 5 times them, or linearly on a range narrower than that).
struct Axis {
    lo: f64,
    hi: f64,
    log: bool,
    /// Log axis with ticks at 1, 2, 5 × 10^k (labelled with their significant digits); else the
    /// ticks and labels of a linear axis.
    log_ticks: bool,
    /// Maps the value (its logarithm on a log axis) to pixels; the key points of a linear axis.
    inner: RangedCoordf64,
}

impl Axis {
    /// The axis over the data range `(min, max)`, with the margins.
    fn new((min, max): (f64, f64), log: bool) -> Self {
        let (lo, hi) = if log {
            if max > min {
                let (l0, l1) = (min.ln(), max.ln());
                let pad = 0.05 * (l1 - l0);
                (
                    (l0 - pad).exp().max(f64::from_bits(1)),
                    (l1 + pad).exp().min(f64::MAX),
                )
            } else {
                (min / 2.0, (max * 2.0).min(f64::MAX))
            }
        } else if max > min {
            let pad = 0.05 * max - 0.05 * min;
            ((min - pad).max(f64::MIN), (max + pad).min(f64::MAX))
        } else {
            let pad = 0.5f64.max(1e-6 * min.abs());
            (min - pad, max + pad)
        };
        let inner = if log {
            (lo.ln()..hi.ln()).into()
        } else {
            (lo..hi).into()
        };
        let log_ticks = log && log_ticks(lo, hi, 2).is_some();
        Axis {
            lo,
            hi,
            log,
            log_ticks,
            inner,
        }
    }
}

impl Ranged for Axis {
    type FormatOption = NoDefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        if self.log {
            self.inner.map(&value.ln(), limit)
        } else {
            self.inner.map(value, limit)
        }
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if !self.log {
            return self.inner.key_points(hint);
        }
        match log_ticks(self.lo, self.hi, hint.max_num_points()) {
            Some(ticks) => ticks,
            None => RangedCoordf64::from(self.lo..self.hi).key_points(hint),
        }
    }

    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

impl ValueFormatter<f64> for Axis {
    fn format_ext(&self, value: &f64) -> String {
        if self.log_ticks {
            log_label(*value)
        } else {
            linear_label(*value, self.lo, self.hi)
        }
    }
}

/// Ticks of a log axis over `[lo, hi]` (0 < lo < hi), at most `max` (at least 2) of them: the
/// powers of ten where there are two or more, else 1, 2, 5 × 10^k where there are three or more,
/// else none (the axis then ticks linearly).
fn log_ticks(lo: f64, hi: f64, max: usize) -> Option<Vec<f64>> {
    let max = max.max(2);
    let thin = |v: Vec<f64>| {
        let stride = v.len().div_ceil(max);
        v.into_iter().step_by(stride).collect::<Vec<_>>()
    };
    let (e0, e1) = (lo.log10().ceil() as i32, hi.log10().floor() as i32);
    if e1 > e0 {
        return Some(thin((e0..=e1).map(|e| 10f64.powi(e)).collect()));
    }
    let mut ticks = Vec::new();
    for e in (lo.log10().floor() as i32)..=e1 {
        for m in [1.0, 2.0, 5.0] {
            let t = m * 10f64.powi(e);
            if (lo..=hi).contains(&t) {
                ticks.push(t);
            }
        }
    }
    (ticks.len() >= 3).then(|| thin(ticks))
}

/// A log-axis tick label: four significant digits at most, plain between 10⁻³ and 10⁴, else in
/// exponent form ("1e-5", "2e6").
fn log_label(v: f64) -> String {
    let r = format!("{v:.3e}").parse::<f64>().unwrap_or(v);
    if (1e-3..1e4).contains(&r.abs()) {
        format!("{r}")
    } else {
        format!("{r:e}")
    }
}

/// A linear-axis tick label on the range `[lo, hi]`: as many decimals as the tick spacing needs
/// (the ticks are at least a tenth of the range apart, at 1, 2, 5 × 10^k), in exponent form for
/// ranges of large (≥ 10⁵) or small (< 10⁻³) values.
fn linear_label(v: f64, lo: f64, hi: f64) -> String {
    let width = hi - lo;
    if v.abs() <= 1e-9 * width {
        return "0".to_string();
    }
    let k = (width / 10.0).log10().floor() as i32;
    let magnitude = lo.abs().max(hi.abs());
    if !(1e-3..1e5).contains(&magnitude) {
        // Significant digits from the value's own exponent down to the tick step's.
        let e = v.abs().log10().floor() as i32;
        let digits = (e - k).max(0) as usize;
        format!("{v:.digits$e}")
    } else {
        let decimals = (-k).max(0) as usize;
        format!("{v:.decimals$}")
    }
}

/// Draws one panel into its cell.
fn draw_panel(
    cell: &DrawingArea<BitMapBackend<'_>, Shift>,
    panel: &XyPanel,
    x: Axis,
    y: Axis,
    path: &Path,
) -> Result<()> {
    let err = draw_err(path);
    let (cw, ch) = cell.dim_in_pixel();
    let font = (cw.min(ch) / 26).max(11);
    let mut builder = ChartBuilder::on(cell);
    if !panel.title.is_empty() {
        builder.caption(panel.title.as_str(), ("sans-serif", (ch / 22).max(13)));
    }
    let mut chart = builder
        .margin(10)
        .margin_right(20)
        .x_label_area_size(font * 3)
        .y_label_area_size(font * 5)
        .build_cartesian_2d(x, y)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .x_labels(7)
        .y_labels(7)
        .label_style(("sans-serif", font))
        .axis_desc_style(("sans-serif", font))
        .bold_line_style(BLACK.mix(0.08))
        .light_line_style(TRANSPARENT)
        .draw()
        .map_err(&err)?;
    for series in &panel.series {
        let colour = SERIES_COLOURS[series.colour % SERIES_COLOURS.len()];
        let points = series
            .points
            .iter()
            .copied()
            .filter(|&q| drawable(panel, q));
        let annotation = match series.style {
            XyStyle::Points(r) => {
                let r = r.max(1);
                let a = chart
                    .draw_series(points.map(|q| Circle::new(q, r, colour.filled())))
                    .map_err(&err)?;
                let legend_r = r.min(font / 2);
                if series.label.is_empty() {
                    continue;
                }
                a.legend(move |(px, py)| Circle::new((px + 12, py), legend_r, colour.filled()))
            }
            XyStyle::Line(w) => {
                let style = colour.stroke_width(w.max(1));
                let a = chart
                    .draw_series(LineSeries::new(points, style))
                    .map_err(&err)?;
                if series.label.is_empty() {
                    continue;
                }
                a.legend(move |(px, py)| PathElement::new(vec![(px, py), (px + 24, py)], style))
            }
            XyStyle::Dashed(w) => {
                let w = w.max(1);
                let style = colour.stroke_width(w);
                let (dash, gap) = ((4 * w + 4).min(40), (2 * w + 3).min(24));
                let a = chart
                    .draw_series(DashedLineSeries::new(points, dash, gap, style))
                    .map_err(&err)?;
                if series.label.is_empty() {
                    continue;
                }
                a.legend(move |(px, py)| {
                    DashedPathElement::new(vec![(px, py), (px + 24, py)], 7, 4, style)
                })
            }
        };
        annotation.label(series.label.as_str());
    }
    if panel.series.iter().any(|s| !s.label.is_empty()) {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", font))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(&err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    use std::path::PathBuf;

    use image::GenericImageView;

    /// A fresh directory under the system temp dir, removed when dropped.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(name: &str) -> Self {
            let dir = std::env::temp_dir()
                .join(format!("lmc-sph-test-{}-panels-{name}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).unwrap();
            TempDir(dir)
        }

        fn file(&self, name: &str) -> PathBuf {
            self.0.join(name)
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn series(label: &str, points: Vec<(f64, f64)>, style: XyStyle, colour: usize) -> XySeries {
        XySeries {
            label: label.to_string(),
            points,
            style,
            colour,
        }
    }

    fn panel(title: &str, series: Vec<XySeries>) -> XyPanel {
        XyPanel {
            title: title.to_string(),
            x_label: "x".to_string(),
            y_label: "y".to_string(),
            log_x: false,
            log_y: false,
            series,
        }
    }

    /// A shock-tube-like profile: points, the exact solution as a line, a dashed reference.
    fn profile(title: &str, shift: f64) -> XyPanel {
        let n = 200;
        let exact = |x: f64| if x < shift { 1.0 } else { 0.125 };
        let pts: Vec<_> = (0..n)
            .map(|i| {
                let x = i as f64 / (n - 1) as f64;
                (x, exact(x) + 0.02 * (37.0 * x).sin())
            })
            .collect();
        let line: Vec<_> = (0..=400)
            .map(|i| {
                let x = i as f64 / 400.0;
                (x, exact(x))
            })
            .collect();
        let dashed = vec![(0.0, 0.5), (1.0, 0.5)];
        panel(
            title,
            vec![
                series("SPH", pts, XyStyle::Points(3), 0),
                series("exact", line, XyStyle::Line(2), 1),
                series("", dashed, XyStyle::Dashed(2), 2),
            ],
        )
    }

    /// Pixels within a few levels of colour `c`.
    fn count_colour(path: &Path, c: RGBColor) -> usize {
        let img = image::open(path).unwrap().to_rgb8();
        img.pixels()
            .filter(|p| {
                (p.0[0] as i32 - c.0 as i32).abs() <= 2
                    && (p.0[1] as i32 - c.1 as i32).abs() <= 2
                    && (p.0[2] as i32 - c.2 as i32).abs() <= 2
            })
            .count()
    }

    #[test]
    fn two_by_two_figure_has_the_requested_size_and_the_series_colours() {
        let dir = TempDir::new("grid");
        let path = dir.file("grid.png");
        let panels: Vec<_> = ["ρ", "v_x", "P", "u"]
            .iter()
            .enumerate()
            .map(|(k, t)| profile(t, 0.3 + 0.1 * k as f64))
            .collect();
        let options = PanelsOptions {
            width: 1200,
            height: 800,
            title: "Sod shock tube, t = 0.2".to_string(),
            columns: 2,
        };
        plot_panels(&path, &panels, &options).unwrap();
        let img = image::open(&path).unwrap();
        assert_eq!(img.dimensions(), (1200, 800));
        // Four panels of 200 markers of radius 3 in colour 0; the lines in colours 1 and 2.
        assert!(count_colour(&path, SERIES_COLOURS[0]) > 4 * 200 * 10);
        assert!(count_colour(&path, SERIES_COLOURS[1]) > 1000);
        assert!(count_colour(&path, SERIES_COLOURS[2]) > 200);
        assert!(count_colour(&path, SERIES_COLOURS[3]) == 0);
    }

    #[test]
    fn log_log_panel_and_a_lone_panel_fill_the_image() {
        let dir = TempDir::new("loglog");
        let path = dir.file("l1.png");
        let n = [100.0, 200.0, 400.0, 800.0, 1600.0, 3200.0];
        let l1: Vec<_> = n.iter().map(|&n: &f64| (n, 0.3 / n)).collect();
        let standard: Vec<_> = l1.iter().map(|&(n, e)| (n, 2.0 * e)).collect();
        // A zero error is skipped on the log axis, not an error.
        let mut with_zero = standard.clone();
        with_zero.push((6400.0, 0.0));
        let slope = vec![(100.0, 0.5 / 100.0), (3200.0, 0.5 / 3200.0)];
        let mut p = panel(
            "L1(ρ) against N",
            vec![
                series("standard SPH", with_zero, XyStyle::Points(5), 0),
                series("", standard, XyStyle::Line(2), 0),
                series("mass-conserving", l1, XyStyle::Points(5), 1),
                series("N⁻¹", slope, XyStyle::Dashed(1), 3),
            ],
        );
        p.log_x = true;
        p.log_y = true;
        p.x_label = "N".to_string();
        p.y_label = "L1".to_string();
        let options = PanelsOptions {
            width: 800,
            height: 600,
            ..PanelsOptions::default()
        };
        plot_panels(&path, &[p], &options).unwrap();
        let img = image::open(&path).unwrap();
        assert_eq!(img.dimensions(), (800, 600));
        assert!(count_colour(&path, SERIES_COLOURS[0]) > 200);
        assert!(count_colour(&path, SERIES_COLOURS[1]) > 200);
        assert!(count_colour(&path, SERIES_COLOURS[3]) > 50);
    }

    #[test]
    fn a_hundred_thousand_points_per_series_draw() {
        let dir = TempDir::new("many");
        let path = dir.file("many.png");
        let n = 100_000;
        let pts: Vec<_> = (0..n)
            .map(|i| i as f64 / n as f64)
            .map(|x| (x, (20.0 * x).sin()))
            .collect();
        let p = panel(
            "many",
            vec![
                series("points", pts.clone(), XyStyle::Points(2), 0),
                series("line", pts.clone(), XyStyle::Line(2), 1),
                series("dashed", pts, XyStyle::Dashed(2), 2),
            ],
        );
        plot_panels(&path, &[p], &PanelsOptions::default()).unwrap();
        assert!(std::fs::metadata(&path).unwrap().len() > 0);
    }

    #[test]
    fn ticks_and_labels() {
        assert_eq!(log_ticks(50.0, 5000.0, 10), Some(vec![100.0, 1000.0]));
        // Two decades or fewer, no two powers of ten: 1, 2, 5 times them.
        let t = log_ticks(1.5, 60.0, 10).unwrap();
        assert_eq!(t.len(), 5, "{t:?}");
        // Too narrow: linear ticks.
        assert_eq!(log_ticks(1.1, 1.9, 10), None);
        // Many decades thinned to the limit.
        assert!(log_ticks(1e-30, 1e30, 10).unwrap().len() <= 10);
        assert_eq!(log_label(10f64.powi(-5)), "1e-5");
        assert_eq!(log_label(2.0 * 10f64.powi(-3)), "0.002");
        assert_eq!(log_label(1000.0), "1000");
        assert_eq!(log_label(5e6), "5e6");
        assert_eq!(linear_label(0.5, 0.0, 1.0), "0.5");
        assert_eq!(linear_label(1e-17, -1.0, 1.0), "0");
        assert_eq!(linear_label(2e-6, 0.0, 1e-5), "2e-6");
        assert_eq!(linear_label(2.0e5, 1e5, 3e5), "2.0e5");
        assert_eq!(linear_label(250.0, 0.0, 1000.0), "250");
    }

    #[test]
    fn degenerate_ranges_are_widened() {
        let a = Axis::new((2.0, 2.0), false);
        assert_eq!((a.lo, a.hi), (1.5, 2.5));
        let a = Axis::new((2.0, 2.0), true);
        assert_eq!((a.lo, a.hi), (1.0, 4.0));
        let a = Axis::new((0.0, 10.0), false);
        assert_eq!((a.lo, a.hi), (-0.5, 10.5));
        let a = Axis::new((1.0, 100.0), true);
        assert!((a.lo.log10() + 0.1).abs() < 1e-12 && (a.hi.log10() - 2.1).abs() < 1e-12);
    }

    #[test]
    fn bad_input_is_an_error() {
        let dir = TempDir::new("bad");
        let path = dir.file("bad.png");
        let good = profile("ρ", 0.5);
        let o = PanelsOptions::default();
        assert!(matches!(plot_panels(&path, &[], &o), Err(Error::Empty)));
        let zero_columns = PanelsOptions {
            columns: 0,
            ..o.clone()
        };
        assert!(matches!(
            plot_panels(&path, std::slice::from_ref(&good), &zero_columns),
            Err(Error::InvalidParameter {
                name: "columns",
                ..
            })
        ));
        for (w, h) in [(10, 900), (1400, 20_000)] {
            let size = PanelsOptions {
                width: w,
                height: h,
                ..o.clone()
            };
            assert!(matches!(
                plot_panels(&path, std::slice::from_ref(&good), &size),
                Err(Error::InvalidParameter {
                    name: "image size",
                    ..
                })
            ));
        }
        let no_series = panel("empty", vec![]);
        let e = plot_panels(&path, &[good.clone(), no_series], &o).unwrap_err();
        assert!(e.to_string().contains("'empty' has no series"), "{e}");
        let mut no_points = good.clone();
        no_points.series[1].points.clear();
        let e = plot_panels(&path, &[no_points], &o).unwrap_err();
        assert!(e.to_string().contains("'exact'") && e.to_string().contains("no points"));
        for bad in [f64::NAN, f64::INFINITY] {
            let mut non_finite = good.clone();
            non_finite.series[0].points[17].1 = bad;
            let e = plot_panels(&path, &[non_finite], &o).unwrap_err();
            let m = e.to_string();
            assert!(m.contains("'SPH'") && m.contains("point 17"), "{m}");
        }
        let mut log = good.clone();
        log.log_y = true;
        log.series[2].points = vec![(0.0, -1.0), (1.0, 0.0)];
        let e = plot_panels(&path, &[log], &o).unwrap_err();
        let m = e.to_string();
        assert!(m.contains("series 2") && m.contains("positive y"), "{m}");
        // None of these wrote a file.
        assert!(!path.exists());
        // A directory that does not exist: an I/O error, not a panic.
        let missing = dir.file("no/such/dir/x.png");
        assert!(matches!(
            plot_panels(&missing, &[good], &o),
            Err(Error::Io { .. })
        ));
    }
}
