//! The conservation figure every hydrodynamic problem writes.

use super::hydro::HydroRun;
use crate::error::Result;

/// `conservation.png`: the change of total linear momentum |P(t) - P(0)|, angular momentum
/// |L(t) - L(0)| and relative energy |E(t) - E(0)| / |E(0)| against time, one line per run
/// (log axes: the standard scheme's round-off shows as such). Mass, exact in both schemes,
/// is in the summary. Zero and non-finite drifts are left out; with none to draw, no file.
pub fn plot_conservation(path: &std::path::Path, title: &str, runs: &[&HydroRun]) -> Result<()> {
    use crate::io::{plot_panels, PanelsOptions, XyPanel, XySeries, XyStyle};
    let norm = |a: [f64; 3], b: [f64; 3]| {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    let names = [
        "linear momentum |P − P₀|",
        "angular momentum |L − L₀|",
        "energy |E − E₀| / |E₀|",
    ];
    let panels: Vec<XyPanel> = (0..3)
        .map(|q| XyPanel {
            title: names[q].into(),
            x_label: "t".into(),
            y_label: "drift".into(),
            log_x: false,
            log_y: true,
            series: runs
                .iter()
                .enumerate()
                .map(|(k, run)| {
                    let points = match run.totals.first() {
                        None => Vec::new(),
                        Some(first) => run
                            .totals
                            .iter()
                            .map(|s| {
                                let y = match q {
                                    0 => norm(s.momentum, first.momentum),
                                    1 => norm(s.angular_momentum, first.angular_momentum),
                                    _ if first.energy != 0.0 => {
                                        (s.energy - first.energy).abs() / first.energy.abs()
                                    }
                                    _ => (s.energy - first.energy).abs(),
                                };
                                (s.t, y)
                            })
                            .collect(),
                    };
                    XySeries {
                        label: format!("{} SPH", run.scheme.name()),
                        // A log axis shows positive, finite drifts; a run stopped at its start,
                        // or blown up, may have none.
                        points: points
                            .into_iter()
                            .filter(|p: &(f64, f64)| p.1.is_finite() && p.1 > 0.0)
                            .collect(),
                        style: XyStyle::Line(2),
                        colour: k,
                    }
                })
                .filter(|s| !s.points.is_empty())
                .collect(),
        })
        .filter(|p| !p.series.is_empty())
        .collect();
    if panels.is_empty() {
        return Ok(());
    }
    plot_panels(
        path,
        &panels,
        &PanelsOptions {
            title: title.into(),
            width: 1500,
            height: 500,
            columns: 3,
        },
    )
}
