//! PNG plots of a learning-on versus learning-off comparison, in the spirit of the original
//! notebook: states against the reference, actuator inputs, critic signals, and the trajectory
//! against the RBF centres. The panels follow the discovered [`Environment`]: one column per
//! position coordinate, one row per input, angles in degrees.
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

use crate::environment::{Environment, Signal};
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

/// The centres of the two RBF layers (rows are points [positions…, velocities…], 2n values).
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Network {
    /// Critic centres, Nc × 2n.
    pub critic_centers: Vec<Vec<f64>>,
    /// Actor centres, Na × 2n.
    pub actor_centers: Vec<Vec<f64>>,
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

/// A panel grid of `rows` × `cols` panels of about 750 × `row_height` pixels each.
fn canvas(path: &Path, rows: usize, cols: usize, row_height: u32) -> BitMapBackend<'_> {
    let width = (750 * cols.max(1) as u32).max(1500);
    BitMapBackend::new(path, (width, row_height * rows.max(1) as u32))
}

/// The panels drawn for one position coordinate: its state against the reference, its
/// tracking error and, if the plant outputs it, its velocity.
fn position_panels(
    env: &Environment,
    pos: &Signal,
    off: &TimeSeries,
    on: &TimeSeries,
) -> Vec<(String, String, Vec<Line>)> {
    let x = env.plant_column(&pos.name);
    let r = env.controller_column(&format!("{}_d", pos.name));
    let scale = pos.scale();
    let unit = pos
        .reported_unit()
        .map_or(String::new(), |u| format!("[{u}]"));
    let error = |ts: &TimeSeries| -> Vec<(f64, f64)> {
        ts.times
            .iter()
            .zip(column(ts, &x).iter().zip(column(ts, &r)))
            .map(|(&t, (x, r))| (t, (x - r) * scale))
            .collect()
    };
    let mut panels = vec![
        (
            format!("{}: state vs reference", pos.name),
            unit.clone(),
            vec![
                dashed("reference", REF, series(on, &r, scale)),
                line("learning off", OFF, series(off, &x, scale)),
                line("learning on", ON, series(on, &x, scale)),
            ],
        ),
        (
            format!("{}: tracking error", pos.name),
            unit,
            vec![
                line("learning off", OFF, error(off)),
                line("learning on", ON, error(on)),
            ],
        ),
    ];
    if let Some(v) = velocity(env, pos) {
        let col = env.plant_column(&v.name);
        panels.push((
            format!("{}: velocity", v.name),
            v.reported_unit()
                .map_or(String::new(), |u| format!("[{u}]")),
            vec![
                line("learning off", OFF, series(off, &col, v.scale())),
                line("learning on", ON, series(on, &col, v.scale())),
            ],
        ));
    }
    panels
}

/// The plant's velocity state `d<pos>`, if it has one.
fn velocity<'a>(env: &'a Environment, pos: &Signal) -> Option<&'a Signal> {
    let name = format!("d{}", pos.name);
    env.states.iter().find(|s| s.name == name)
}

/// Draw the comparison plots of `env` into `dir` and return the files written: `states.png`
/// (per position: state vs reference, tracking error, velocity), `inputs.png` (one panel per
/// actuator input), `critic.png`, and `rbf_centres.png` (the trajectory in the position plane of
/// the first two positions and in their velocity plane, or in the phase plane of a single
/// position; with the centres if `network` is given and has 2n columns).
pub fn compare_plots(
    dir: &Path,
    env: &Environment,
    off: &TimeSeries,
    on: &TimeSeries,
    network: Option<&Network>,
) -> Result<Vec<PathBuf>, PlotError> {
    register_font();
    let c = |v: &str| env.controller_column(v);
    let mut files = Vec::new();

    // States against the reference, the tracking errors and the velocities: one column per
    // position.
    let path = dir.join("states.png");
    {
        let columns: Vec<Vec<(String, String, Vec<Line>)>> = env
            .positions
            .iter()
            .map(|p| position_panels(env, p, off, on))
            .collect();
        let n_rows = columns.iter().map(Vec::len).max().unwrap_or(1);
        let root = canvas(&path, n_rows, columns.len(), 500).into_drawing_area();
        root.fill(&WHITE).map_err(err(&path))?;
        let areas = root.split_evenly((n_rows, columns.len()));
        for (j, panels) in columns.into_iter().enumerate() {
            for (i, (title, unit, lines)) in panels.into_iter().enumerate() {
                let area = &areas[i * env.positions.len() + j];
                panel(area, &title, "t [s]", &unit, lines, false, &path)?;
            }
        }
        root.present().map_err(err(&path))?;
    }
    files.push(path);

    // Actuator inputs, one row each.
    let path = dir.join("inputs.png");
    {
        let root = canvas(&path, env.inputs.len(), 1, 400).into_drawing_area();
        root.fill(&WHITE).map_err(err(&path))?;
        let areas = root.split_evenly((env.inputs.len(), 1));
        for (u, area) in env.inputs.iter().zip(&areas) {
            let unit = u
                .reported_unit()
                .map_or(String::new(), |x| format!("[{x}]"));
            panel(
                area,
                &format!("input {}", u.name),
                "t [s]",
                &unit,
                vec![
                    line("learning off", OFF, series(off, &c(&u.name), 1.0)),
                    line("learning on", ON, series(on, &c(&u.name), 1.0)),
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

    // Trajectory against the RBF centres, whose rows are [positions…, velocities…].
    let path = dir.join("rbf_centres.png");
    {
        let n = env.positions.len();
        let network = network.filter(|net| {
            let fits = net
                .critic_centers
                .iter()
                .chain(&net.actor_centers)
                .all(|c| c.len() == 2 * n);
            if !fits {
                log::warn!("RBF centres not plotted: their rows do not have 2·{n} values");
            }
            fits
        });
        // (centre column, signal, is a position) per axis.
        type Axis<'a> = (usize, &'a Signal, bool);
        let mut planes: Vec<(Axis, Axis, &str)> = Vec::new();
        let p = &env.positions;
        if n >= 2 {
            planes.push(((0, &p[0], true), (1, &p[1], true), "position plane"));
            if let (Some(v0), Some(v1)) = (velocity(env, &p[0]), velocity(env, &p[1])) {
                planes.push(((n, v0, false), (n + 1, v1, false), "velocity plane"));
            }
        } else if let Some(v0) = velocity(env, &p[0]) {
            planes.push(((0, &p[0], true), (n, v0, false), "phase plane"));
        }
        let root = canvas(&path, 1, planes.len(), 720).into_drawing_area();
        root.fill(&WHITE).map_err(err(&path))?;
        let areas = root.split_evenly((1, planes.len().max(1)));
        for (i, ((xi, xs, x_is_pos), (yi, ys, y_is_pos), name)) in planes.iter().enumerate() {
            let (xv, yv) = (xs.name.as_str(), ys.name.as_str());
            let (xl, yl) = (xs.axis_label(), ys.axis_label());
            let (x_scale, y_scale) = (xs.scale(), ys.scale());
            let traj = |ts: &TimeSeries| -> Vec<(f64, f64)> {
                thin(
                    column(ts, &env.plant_column(xv))
                        .into_iter()
                        .zip(column(ts, &env.plant_column(yv)))
                        .map(|(x, y)| (x * x_scale, y * y_scale))
                        .collect(),
                )
            };
            let (t_off, t_on) = (traj(off), traj(on));
            let cent = |pick: fn(&Network) -> &Vec<Vec<f64>>| -> Vec<(f64, f64)> {
                network
                    .map(|n| {
                        pick(n)
                            .iter()
                            .map(|c| (c[*xi] * x_scale, c[*yi] * y_scale))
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
            if *x_is_pos && *y_is_pos {
                let reference: Vec<(f64, f64)> = thin(
                    column(on, &c(&format!("{xv}_d")))
                        .into_iter()
                        .zip(column(on, &c(&format!("{yv}_d"))))
                        .map(|(x, y)| (x * x_scale, y * y_scale))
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
                .x_desc(xl.as_str())
                .y_desc(yl.as_str())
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::environment::fixtures::{controller, plant, wiring};

    /// A loop of `positions` and `inputs` and a series of 50 rows with every column it reads.
    fn example(positions: &[(&str, &str)], inputs: &[&str]) -> (Environment, TimeSeries) {
        let (p, c) = (
            plant(positions, inputs),
            controller(
                positions,
                &inputs.iter().map(|i| (*i, "N")).collect::<Vec<_>>(),
            ),
        );
        let env = Environment::discover(
            &[("plant", &p), ("controller", &c)],
            &wiring(positions, inputs),
            None,
            None,
        )
        .unwrap();
        let mut labels: Vec<String> = env
            .states
            .iter()
            .map(|s| env.plant_column(&s.name))
            .collect();
        for p in &env.positions {
            labels.push(env.controller_column(&format!("{}_d", p.name)));
        }
        for u in &env.inputs {
            labels.push(env.controller_column(&u.name));
        }
        for v in crate::environment::LEARNING_OUTPUTS {
            labels.push(env.controller_column(v));
        }
        let mut ts = TimeSeries::new();
        let width = labels.len();
        ts.labels = labels;
        for k in 0..50u64 {
            let t = k as f64 * 0.1;
            let row: Vec<f64> = (0..width).map(|j| (t + j as f64).sin() + 1.5).collect();
            ts.push_row(k, t, &row);
        }
        (env, ts)
    }

    #[test]
    fn the_layout_follows_the_number_of_positions_and_inputs() {
        for (positions, inputs) in [
            (&[("x", "m")][..], &["F"][..]),
            (
                &[("roll", "rad"), ("pitch", "rad"), ("yaw", "rad")][..],
                &["tau_x", "tau_y", "tau_z"][..],
            ),
        ] {
            let (env, ts) = example(positions, inputs);
            let n = 2 * positions.len();
            let network = Network {
                critic_centers: vec![vec![0.1; n]; 3],
                actor_centers: vec![vec![-0.1; n]; 3],
            };
            let dir = tempfile::tempdir().unwrap();
            let files = compare_plots(dir.path(), &env, &ts, &ts, Some(&network)).unwrap();
            let names: Vec<String> = files
                .iter()
                .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
                .collect();
            assert_eq!(
                names,
                ["states.png", "inputs.png", "critic.png", "rbf_centres.png"]
            );
            let size = |f: &str| {
                let b = std::fs::read(dir.path().join(f)).unwrap();
                assert!(b.starts_with(b"\x89PNG\r\n\x1a\n"), "{f}");
                // The IHDR chunk: width and height, big-endian, at bytes 16…24.
                let be = |i: usize| u32::from_be_bytes(b[i..i + 4].try_into().unwrap());
                (be(16), be(20))
            };
            let cols = positions.len() as u32;
            // One column per position (at least 1500 px wide), three rows (state, error,
            // velocity); one row per input.
            assert_eq!(size("states.png"), ((750 * cols).max(1500), 1500));
            assert_eq!(size("inputs.png").1, 400 * inputs.len() as u32);
        }
    }
}
