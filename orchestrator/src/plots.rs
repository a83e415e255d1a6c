//! PNG plots of a learning-on versus learning-off comparison, in the spirit of the original
//! notebook: states against the reference, voltages, critic signals, and the trajectory against
//! the RBF centres.
//!
//! Drawn with plotters' bitmap backend; text uses the DejaVu Sans font embedded in the binary
//! (crate `dejavu`, through plotters' `ab_glyph` feature), so no system font or fontconfig is
//! needed.

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;
use serde::Deserialize;

use crate::results::TimeSeries;

/// A plot could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("plot {}: {message}", path.display())]
pub struct PlotError {
    /// The file being drawn.
    pub path: PathBuf,
    /// What went wrong.
    pub message: String,
}

/// The centres of the two RBF layers (rows are points [θ, ψ, θ̇, ψ̇]).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Network {
    /// Critic centres, Nc × 4.
    pub critic_centers: Vec<[f64; 4]>,
    /// Actor centres, Na × 4.
    pub actor_centers: Vec<[f64; 4]>,
}

/// Read a network JSON file (the controller's `network_file` format).
pub fn read_network(path: &Path) -> Result<Network, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
}

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        if plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
            .is_err()
        {
            log::warn!("the embedded DejaVu Sans font could not be registered");
        }
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

const OFF: RGBColor = RGBColor(214, 39, 40);
const ON: RGBColor = RGBColor(31, 119, 180);
const REF: RGBColor = RGBColor(60, 60, 60);
const MAX_POINTS: usize = 4000;
// Data lines are 1 px wide: plotters' wide lines draw miter joins that shoot far out of the
// chart at sharp spikes (e.g. the residual norm with learning off).

/// One line of a panel.
struct Line {
    label: String,
    color: RGBColor,
    points: Vec<(f64, f64)>,
    dashed: bool,
}

fn thin(points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    if points.len() <= MAX_POINTS {
        return points;
    }
    let stride = points.len().div_ceil(MAX_POINTS);
    let last = *points.last().expect("non-empty");
    let mut out: Vec<(f64, f64)> = points.into_iter().step_by(stride).collect();
    if out.last() != Some(&last) {
        out.push(last);
    }
    out
}

fn column(ts: &TimeSeries, label: &str) -> Vec<f64> {
    ts.column(label).unwrap_or_default()
}

fn series(ts: &TimeSeries, label: &str, scale: f64) -> Vec<(f64, f64)> {
    ts.times
        .iter()
        .zip(column(ts, label))
        .map(|(&t, v)| (t, v * scale))
        .collect()
}

fn range(lines: &[Line], log_y: bool) -> (f64, f64, f64, f64) {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for l in lines {
        for &(x, y) in &l.points {
            if !x.is_finite() || !y.is_finite() || (log_y && y <= 0.0) {
                continue;
            }
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if x0 > x1 {
        return (0.0, 1.0, if log_y { 1e-6 } else { -1.0 }, 1.0);
    }
    if x0 == x1 {
        x1 = x0 + 1.0;
    }
    if log_y {
        return (x0, x1, y0 * 0.8, y1 * 1.25);
    }
    if y0 == y1 {
        y0 -= 1.0;
        y1 += 1.0;
    }
    let pad = 0.05 * (y1 - y0);
    (x0, x1, y0 - pad, y1 + pad)
}

fn err<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> PlotError + '_ {
    move |e| PlotError {
        path: path.to_owned(),
        message: e.to_string(),
    }
}

fn panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    lines: Vec<Line>,
    log_y: bool,
    path: &Path,
) -> Result<(), PlotError> {
    let lines: Vec<Line> = lines
        .into_iter()
        .map(|l| Line {
            points: thin(l.points),
            ..l
        })
        .collect();
    let (x0, x1, y0, y1) = range(&lines, log_y);
    let mut builder = ChartBuilder::on(area);
    builder
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70);
    macro_rules! draw {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(y_label)
                .label_style(("sans-serif", 15))
                .axis_desc_style(("sans-serif", 16))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()
                .map_err(err(path))?;
            for l in &lines {
                // Split where a point cannot be drawn (non-finite, or ≤ 0 on a log axis):
                // a gap, not a straight line across it.
                let mut segments: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
                for &(x, y) in &l.points {
                    if x.is_finite() && y.is_finite() && (!log_y || y > 0.0) {
                        segments.last_mut().expect("non-empty").push((x, y));
                    } else if !segments.last().expect("non-empty").is_empty() {
                        segments.push(Vec::new());
                    }
                }
                let color = l.color;
                let style = color.stroke_width(1);
                let mut labelled = false;
                for pts in segments.into_iter().filter(|s| !s.is_empty()) {
                    let anno = if l.dashed {
                        chart
                            .draw_series(DashedLineSeries::new(pts, 6, 4, style))
                            .map_err(err(path))?
                    } else {
                        chart
                            .draw_series(LineSeries::new(pts, style))
                            .map_err(err(path))?
                    };
                    if !labelled {
                        labelled = true;
                        anno.label(l.label.clone()).legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                        });
                    }
                }
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK.mix(0.3))
                .label_font(("sans-serif", 15))
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(err(path))?;
        }};
    }
    if log_y {
        draw!(
            builder
                .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
                .map_err(err(path))?
        );
    } else {
        draw!(
            builder
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(err(path))?
        );
    }
    Ok(())
}

fn line(label: &str, color: RGBColor, points: Vec<(f64, f64)>) -> Line {
    Line {
        label: label.to_owned(),
        color,
        points,
        dashed: false,
    }
}

fn dashed(label: &str, color: RGBColor, points: Vec<(f64, f64)>) -> Line {
    Line {
        dashed: true,
        ..line(label, color, points)
    }
}

/// Draw the comparison plots into `dir` and return the files written: `states.png`,
/// `voltages.png`, `critic.png`, and `rbf_centres.png` (with the centres if `network` is given).
pub fn compare_plots(
    dir: &Path,
    plant: &str,
    controller: &str,
    off: &TimeSeries,
    on: &TimeSeries,
    network: Option<&Network>,
) -> Result<Vec<PathBuf>, PlotError> {
    register_font();
    let deg = 180.0 / std::f64::consts::PI;
    let p = |v: &str| format!("{plant}.{v}");
    let c = |v: &str| format!("{controller}.{v}");
    let mut files = Vec::new();

    // States against the reference, and the tracking errors.
    let path = dir.join("states.png");
    {
        let root = BitMapBackend::new(&path, (1500, 1000)).into_drawing_area();
        root.fill(&WHITE).map_err(err(&path))?;
        let areas = root.split_evenly((2, 2));
        for (i, (axis, name)) in [("theta", "pitch θ"), ("psi", "yaw ψ")].iter().enumerate() {
            let reference = if *axis == "theta" { "theta_d" } else { "psi_d" };
            panel(
                &areas[i],
                &format!("{name}: state vs reference"),
                "t [s]",
                "[deg]",
                vec![
                    dashed("reference", REF, series(on, &c(reference), deg)),
                    line("learning off", OFF, series(off, &p(axis), deg)),
                    line("learning on", ON, series(on, &p(axis), deg)),
                ],
                false,
                &path,
            )?;
            let error = |ts: &TimeSeries| -> Vec<(f64, f64)> {
                ts.times
                    .iter()
                    .zip(column(ts, &p(axis)).iter().zip(column(ts, &c(reference))))
                    .map(|(&t, (x, r))| (t, (x - r) * deg))
                    .collect()
            };
            panel(
                &areas[2 + i],
                &format!("{name}: tracking error"),
                "t [s]",
                "[deg]",
                vec![
                    line("learning off", OFF, error(off)),
                    line("learning on", ON, error(on)),
                ],
                false,
                &path,
            )?;
        }
        root.present().map_err(err(&path))?;
    }
    files.push(path);

    // Voltages.
    let path = dir.join("voltages.png");
    {
        let root = BitMapBackend::new(&path, (1500, 800)).into_drawing_area();
        root.fill(&WHITE).map_err(err(&path))?;
        let areas = root.split_evenly((2, 1));
        for (i, (v, name)) in [
            ("Vp", "pitch motor voltage Vp"),
            ("Vy", "yaw motor voltage Vy"),
        ]
        .iter()
        .enumerate()
        {
            panel(
                &areas[i],
                name,
                "t [s]",
                "[V]",
                vec![
                    line("learning off", OFF, series(off, &c(v), 1.0)),
                    line("learning on", ON, series(on, &c(v), 1.0)),
                ],
                false,
                &path,
            )?;
        }
        root.present().map_err(err(&path))?;
    }
    files.push(path);

    // Critic signals.
    let path = dir.join("critic.png");
    {
        let root = BitMapBackend::new(&path, (1500, 1100)).into_drawing_area();
        root.fill(&WHITE).map_err(err(&path))?;
        let areas = root.split_evenly((3, 1));
        let specs = [
            (
                "J_hat",
                "critic estimate Ĵ = max(0, J) (log scale; gaps where Ĵ = 0)",
                "Ĵ",
                true,
            ),
            ("phi", "TD residual φ", "φ", false),
            (
                "residual_norm",
                "model residual ‖e‖ (log scale)",
                "‖e‖ [rad/s²]",
                true,
            ),
        ];
        for (i, (v, title, unit, log_y)) in specs.iter().enumerate() {
            panel(
                &areas[i],
                title,
                "t [s]",
                unit,
                vec![
                    line("learning off", OFF, series(off, &c(v), 1.0)),
                    line("learning on", ON, series(on, &c(v), 1.0)),
                ],
                *log_y,
                &path,
            )?;
        }
        root.present().map_err(err(&path))?;
    }
    files.push(path);

    // Trajectory against the RBF centres.
    let path = dir.join("rbf_centres.png");
    {
        let root = BitMapBackend::new(&path, (1500, 720)).into_drawing_area();
        root.fill(&WHITE).map_err(err(&path))?;
        let areas = root.split_evenly((1, 2));
        let planes = [
            (
                (0, "theta", "θ [deg]"),
                (1, "psi", "ψ [deg]"),
                "position plane",
            ),
            (
                (2, "dtheta", "θ̇ [deg/s]"),
                (3, "dpsi", "ψ̇ [deg/s]"),
                "velocity plane",
            ),
        ];
        for (i, ((xi, xv, xl), (yi, yv, yl), name)) in planes.iter().enumerate() {
            let traj = |ts: &TimeSeries| -> Vec<(f64, f64)> {
                thin(
                    column(ts, &p(xv))
                        .into_iter()
                        .zip(column(ts, &p(yv)))
                        .map(|(x, y)| (x * deg, y * deg))
                        .collect(),
                )
            };
            let (t_off, t_on) = (traj(off), traj(on));
            let cent = |pick: fn(&Network) -> &Vec<[f64; 4]>| -> Vec<(f64, f64)> {
                network
                    .map(|n| {
                        pick(n)
                            .iter()
                            .map(|c| (c[*xi] * deg, c[*yi] * deg))
                            .collect()
                    })
                    .unwrap_or_default()
            };
            let actor = cent(|n| &n.actor_centers);
            let critic = cent(|n| &n.critic_centers);
            let mut lines = vec![
                line("learning off", OFF, t_off),
                line("learning on", ON, t_on),
            ];
            if *xi == 0 {
                let reference: Vec<(f64, f64)> = thin(
                    column(on, &c("theta_d"))
                        .into_iter()
                        .zip(column(on, &c("psi_d")))
                        .map(|(x, y)| (x * deg, y * deg))
                        .collect(),
                );
                lines.insert(0, dashed("reference", REF, reference));
            }
            let all: Vec<Line> = lines
                .iter()
                .map(|l| Line {
                    label: String::new(),
                    color: l.color,
                    points: l.points.clone(),
                    dashed: l.dashed,
                })
                .chain([
                    line("", BLACK, actor.clone()),
                    line("", BLACK, critic.clone()),
                ])
                .collect();
            let (x0, x1, y0, y1) = range(&all, false);
            let mut chart = ChartBuilder::on(&areas[i])
                .caption(
                    format!("trajectory in the {name} against the RBF centres"),
                    ("sans-serif", 22),
                )
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(70)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(err(&path))?;
            chart
                .configure_mesh()
                .x_desc(*xl)
                .y_desc(*yl)
                .label_style(("sans-serif", 15))
                .axis_desc_style(("sans-serif", 16))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()
                .map_err(err(&path))?;
            for l in lines {
                let color = l.color;
                let style = color.stroke_width(1);
                let anno = if l.dashed {
                    chart
                        .draw_series(DashedLineSeries::new(l.points, 6, 4, style))
                        .map_err(err(&path))?
                } else {
                    chart
                        .draw_series(LineSeries::new(l.points, style))
                        .map_err(err(&path))?
                };
                anno.label(l.label).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            }
            if network.is_some() {
                let green = RGBColor(44, 160, 44);
                chart
                    .draw_series(actor.iter().map(|&pt| Circle::new(pt, 4, green.filled())))
                    .map_err(err(&path))?
                    .label("actor centres")
                    .legend(move |(x, y)| Circle::new((x + 10, y), 4, green.filled()));
                let orange = RGBColor(255, 127, 14);
                chart
                    .draw_series(
                        critic
                            .iter()
                            .map(|&pt| TriangleMarker::new(pt, 5, orange.filled())),
                    )
                    .map_err(err(&path))?
                    .label("critic centres")
                    .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 5, orange.filled()));
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK.mix(0.3))
                .label_font(("sans-serif", 15))
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(err(&path))?;
        }
        root.present().map_err(err(&path))?;
    }
    files.push(path);
    Ok(files)
}
