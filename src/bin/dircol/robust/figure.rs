//! The `dircol robust --plot` figure: the two error distributions and fans of the executed
//! trajectories (nominal against robust plan).

use super::Executed;
use dircol::ensemble::experiment::{ErrorMeasure, RatioInterval};
use dircol::model::Model;
use dircol::problem::Problem;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Arc;

/// At most this many executed trajectories per plan are drawn in the fan.
const MAX_FAN: usize = 100;
const NOMINAL: RGBColor = RGBColor(215, 80, 40);
const ROBUST: RGBColor = RGBColor(30, 100, 190);

type Curve = Vec<(f64, f64)>;
/// A fan panel: title, (x, y) axis descriptions, the (nominal, robust) curves, the target.
type Panel = (
    String,
    (String, String),
    [Vec<Curve>; 2],
    Option<(f64, f64)>,
);

/// The fan panels: for a site error the site's path in the x–z plane (target marked), for a
/// state error every coordinate with a final target against time.
fn fans(
    problem: &Problem,
    models: &[Arc<Model>],
    measure: ErrorMeasure,
    runs: [&Executed; 2],
) -> Vec<Panel> {
    let (n, t_max, h) = (problem.model.nq(), problem.horizon, problem.timestep);
    let mut panels = Vec::new();
    match measure {
        ErrorMeasure::Site => {
            for target in problem.site_targets.iter().filter(|s| s.knot == t_max) {
                let site_name = &problem.model.sites[target.site].name;
                let curves = runs.map(|run| {
                    run.trajectories
                        .iter()
                        .zip(models)
                        .take(MAX_FAN)
                        .map(|(q, m)| {
                            let mut ws = dircol::dynamics::Workspace::new(m);
                            (0..=t_max)
                                .map(|k| {
                                    // A call that does not fit gives no point (filtered below).
                                    dircol::dynamics::forward_kinematics(
                                        m,
                                        &mut ws,
                                        &q[k * n..(k + 1) * n],
                                    )
                                    .and_then(|()| {
                                        dircol::dynamics::site_position(m, &ws, target.site)
                                    })
                                    .map_or((f64::NAN, f64::NAN), |p| (p.x, p.z))
                                })
                                .filter(|(x, z)| x.is_finite() && z.is_finite())
                                .collect()
                        })
                        .collect()
                });
                panels.push((
                    format!("site '{site_name}' path in the x–z plane"),
                    ("x (m)".to_string(), "z (m)".to_string()),
                    curves,
                    Some((target.pos[0], target.pos[2])),
                ));
            }
        }
        ErrorMeasure::State => {
            // Hinge and slide joints with a final target, by joint: qpos index qa, dof da
            // (they differ after a ball or free joint, whose quaternions are not plotted).
            let model = &problem.model;
            let (qpos, dof) = (model.qpos_addresses(), model.dof_addresses());
            let joints: Vec<(usize, usize, usize)> = (0..model.joints.len())
                .filter(|&j| model.joints[j].kind.is_scalar())
                .filter(|&j| {
                    problem
                        .configuration_targets
                        .iter()
                        .chain(&problem.velocity_targets)
                        .any(|s| s.knot == t_max && s.weights[dof[j]] > 0.0)
                })
                .map(|j| (j, qpos[j], dof[j]))
                .collect();
            for (j, i, da) in joints {
                let curves = runs.map(|run| {
                    run.trajectories
                        .iter()
                        .take(MAX_FAN)
                        .map(|q| {
                            (0..=t_max)
                                .map(|k| (k as f64 * h, q[k * n + i]))
                                .filter(|p| p.1.is_finite())
                                .collect()
                        })
                        .collect()
                });
                let target = problem
                    .configuration_targets
                    .iter()
                    .find(|s| s.knot == t_max && s.weights[da] > 0.0);
                let joint = &problem.model.joints[j];
                let unit = match joint.kind {
                    dircol::model::JointKind::Slide => "m",
                    _ => "rad",
                };
                panels.push((
                    format!("q[{i}] {} over time", joint.name),
                    ("time (s)".to_string(), format!("q[{i}] ({unit})")),
                    curves,
                    target.map(|s| (t_max as f64 * h, s.target[i])),
                ));
            }
        }
    }
    panels
}

fn bounds(points: impl Iterator<Item = (f64, f64)>) -> ((f64, f64), (f64, f64)) {
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in points {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let pad = |a: f64, b: f64| {
        if !(a.is_finite() && b.is_finite()) {
            return (-1.0, 1.0);
        }
        let p = if b - a > 1e-9 { 0.06 * (b - a) } else { 0.5 };
        (a - p, b + p)
    };
    (pad(x0, x1), pad(y0, y1))
}

#[allow(clippy::too_many_arguments)]
pub(super) fn draw(
    path: &Path,
    name: &str,
    problem: &Problem,
    models: &[Arc<Model>],
    measure: ErrorMeasure,
    nominal: &Executed,
    robust: &Executed,
    ratio: &RatioInterval,
) -> Result<(), String> {
    let panels = fans(problem, models, measure, [nominal, robust]);
    let columns = 1 + panels.len().max(1);
    let file = crate::output::TempPath::new(path);
    let temp = file.path().to_path_buf();
    let root = SVGBackend::new(&temp, (440 * columns as u32, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let title = format!(
        "{name}: open loop on {} held-out models — median ratio robust/nominal {:.2} [{:.2}, {:.2}]",
        nominal.errors.len(),
        ratio.ratio,
        ratio.lower,
        ratio.upper
    );
    let root = root
        .titled(&title, ("sans-serif", 18))
        .map_err(|e| e.to_string())?;
    let areas = root.split_evenly((1, columns));
    draw_errors(&areas[0], measure, nominal, robust)?;
    for (area, (title, (x_desc, y_desc), [nom, rob], target)) in areas[1..].iter().zip(panels) {
        let all = nom.iter().chain(&rob).flatten().copied().chain(target);
        let ((x0, x1), (y0, y1)) = bounds(all);
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 15))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .max_light_lines(2)
            .light_line_style(RGBColor(238, 238, 238))
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(|e| e.to_string())?;
        let alpha = (8.0 / nom.len().max(1) as f64).clamp(0.08, 0.6);
        for (curves, colour, label) in [
            (&nom, NOMINAL, "nominal plan"),
            (&rob, ROBUST, "robust plan"),
        ] {
            for (i, c) in curves.iter().enumerate() {
                let series = chart
                    .draw_series(LineSeries::new(
                        c.iter().copied(),
                        colour.mix(alpha).stroke_width(1),
                    ))
                    .map_err(|e| e.to_string())?;
                if i == 0 {
                    series.label(label).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(3))
                    });
                }
            }
        }
        if let Some(p) = target {
            chart
                .draw_series(std::iter::once(Cross::new(p, 9, BLACK.stroke_width(3))))
                .map_err(|e| e.to_string())?
                .label("target")
                .legend(|(x, y)| Cross::new((x + 9, y), 5, BLACK.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .label_font(("sans-serif", 12))
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())?;
    file.commit().map_err(|e| e.0)
}

/// Box plots (quartiles, median, whiskers to the extremes) with the individual errors as a
/// jittered strip, on a log scale.
fn draw_errors<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    measure: ErrorMeasure,
    nominal: &Executed,
    robust: &Executed,
) -> Result<(), String> {
    let finite = |e: &Executed| {
        e.errors
            .iter()
            .copied()
            .filter(|x| x.is_finite() && *x > 0.0)
            .collect::<Vec<_>>()
    };
    let (nom, rob) = (finite(nominal), finite(robust));
    let lo = nom
        .iter()
        .chain(&rob)
        .copied()
        .fold(f64::INFINITY, f64::min);
    let hi = nom.iter().chain(&rob).copied().fold(0.0, f64::max);
    let (lo, hi) = if lo.is_finite() && hi > 0.0 {
        (lo / 1.5, hi * 1.5)
    } else {
        (1e-6, 1.0)
    };
    let y_desc = match measure {
        ErrorMeasure::Site => "final distance to target (m)",
        ErrorMeasure::State => "final-state error",
    };
    let mut chart = ChartBuilder::on(area)
        .caption("task error, open loop", ("sans-serif", 15))
        .margin(10)
        .x_label_area_size(34)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..2.0, (lo..hi).log_scale())
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(5)
        .x_label_formatter(&|x: &f64| match (*x * 2.0).round() as i64 {
            1 => "nominal".into(),
            3 => "robust".into(),
            _ => String::new(),
        })
        .y_desc(y_desc)
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(|e| e.to_string())?;
    for (centre, values, colour, summary) in [
        (0.5, &nom, NOMINAL, &nominal.summary),
        (1.5, &rob, ROBUST, &robust.summary),
    ] {
        let half = 0.22;
        // Deterministic jitter (golden-ratio sequence) keeps the figure reproducible.
        chart
            .draw_series(values.iter().enumerate().map(|(i, &e)| {
                let jitter = ((i as f64 * 0.618_034) % 1.0 - 0.5) * 0.5;
                Circle::new((centre + jitter, e), 2, colour.mix(0.45).filled())
            }))
            .map_err(|e| e.to_string())?;
        let (q1, q3) = (
            summary.lower_quartile.max(lo),
            summary.upper_quartile.max(lo),
        );
        let min = values.iter().copied().fold(f64::INFINITY, f64::min);
        let max = values.iter().copied().fold(0.0, f64::max);
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(centre - half, q1), (centre + half, q3)],
                colour.stroke_width(2),
            )))
            .map_err(|e| e.to_string())?;
        for (a, b) in [(min, q1), (q3, max)] {
            if a.is_finite() && b.is_finite() {
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(centre, a), (centre, b)],
                        colour.stroke_width(1),
                    )))
                    .map_err(|e| e.to_string())?;
            }
        }
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![
                    (centre - half, summary.median),
                    (centre + half, summary.median),
                ],
                colour.stroke_width(3),
            )))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}
