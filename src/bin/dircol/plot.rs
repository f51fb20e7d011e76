//! SVG figures of solved trajectories: one panel per coordinate q_i (left) and per control u_k
//! (right) against time in seconds. A batch draws as a fan: every instance thin and
//! translucent, the first one bold.

use crate::CliError;
use dircol::model::JointKind;
use dircol::problem::Problem;
use dircol::solver::Solution;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// At most this many instances are drawn in a fan (the first ones), to keep the SVG small.
pub const MAX_FAN: usize = 256;

const PANEL_WIDTH: u32 = 520;
const PANEL_HEIGHT: u32 = 190;
/// (fan, bold) colours of the q and u panels.
const Q_COLOURS: (RGBColor, RGBColor) = (RGBColor(70, 130, 200), RGBColor(16, 52, 112));
const U_COLOURS: (RGBColor, RGBColor) = (RGBColor(225, 120, 70), RGBColor(140, 40, 10));

/// One curve: (time, value) points.
type Curve = Vec<(f64, f64)>;

/// Curves of coordinate `i` of a row-major (rows × width) series starting at knot `first`.
fn curve(values: &[f64], width: usize, i: usize, first: usize, h: f64) -> Curve {
    values
        .chunks(width)
        .enumerate()
        .map(|(k, row)| ((k + first) as f64 * h, row[i]))
        .filter(|(_, y)| y.is_finite())
        .collect()
}

fn range(curves: &[Curve], pick: impl Fn(&(f64, f64)) -> f64) -> (f64, f64) {
    let (lo, hi) = curves
        .iter()
        .flatten()
        .map(pick)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(x), hi.max(x))
        });
    if !(lo.is_finite() && hi.is_finite()) {
        return (-1.0, 1.0);
    }
    let pad = if hi - lo > 1e-12 * (1.0 + lo.abs()) {
        0.06 * (hi - lo)
    } else {
        0.5 * (1.0 + lo.abs())
    };
    (lo - pad, hi + pad)
}

/// A tick label with as many decimals as ticks `step` apart need.
fn tick_label(y: f64, step: f64) -> String {
    let decimals = (-step.log10()).ceil().max(0.0) as usize;
    if y == 0.0 {
        "0".into()
    } else if y.abs() >= 1e5 || decimals > 5 {
        format!("{y:.1e}")
    } else {
        format!("{y:.decimals$}")
    }
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    curves: &[Curve],
    (fan, bold): (RGBColor, RGBColor),
    t_end: f64,
) -> Result<(), String> {
    let (lo, hi) = range(curves, |p| p.1);
    let step = (hi - lo) / 5.0;
    let y_label = |y: &f64| tick_label(*y, step);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 15))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(58)
        .build_cartesian_2d(0.0..t_end.max(1e-9), lo..hi)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .x_labels(6)
        .y_labels(5)
        .max_light_lines(2)
        .light_line_style(RGBColor(240, 240, 240))
        .y_label_formatter(&y_label)
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(|e| e.to_string())?;
    let thin = (3.0 / curves.len() as f64).clamp(0.06, 0.5);
    if curves.len() > 1 {
        for c in &curves[1..] {
            chart
                .draw_series(LineSeries::new(
                    c.iter().copied(),
                    fan.mix(thin).stroke_width(1),
                ))
                .map_err(|e| e.to_string())?;
        }
    }
    if let Some(first) = curves.first() {
        chart
            .draw_series(LineSeries::new(first.iter().copied(), bold.stroke_width(2)))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// The right column's panels, a title and the instances' curves each: the controls, or for a
/// muscle-driven problem the muscles' activations (its controls are stand-in joint forces).
fn right_column(
    model: &dircol::model::Model,
    drawn: &[(&Problem, &Solution)],
) -> Vec<(String, Vec<Curve>)> {
    if let Some(plan) = drawn.first().and_then(|(p, _)| p.muscles.clone()) {
        let muscles = plan.model().nu();
        let activations: Vec<Vec<f64>> = drawn
            .iter()
            .map(|(p, s)| {
                plan.knots(&p.model, &s.q, p.timestep)
                    .unwrap_or_default()
                    .into_iter()
                    .flat_map(|k| k.activation)
                    .collect()
            })
            .collect();
        return plan
            .model()
            .actuators
            .iter()
            .enumerate()
            .map(|(k, muscle)| {
                let curves = drawn
                    .iter()
                    .zip(&activations)
                    .map(|((p, _), a)| curve(a, muscles, k, 1, p.timestep))
                    .collect();
                (format!("a[{k}] {} (activation)", muscle.name), curves)
            })
            .collect();
    }
    let nu = model.nu();
    (0..nu)
        .map(|k| {
            let actuator = &model.actuators[k];
            let curves = drawn
                .iter()
                .map(|(p, s)| curve(&s.u, nu, k, 1, p.timestep))
                .collect();
            let on = match actuator.transmission {
                dircol::model::Transmission::Joint(j) => model.joints[j].name.as_str(),
                dircol::model::Transmission::Tendon(t) => model.tendons[t].name.as_str(),
            };
            (format!("u[{k}] {} (on {on})", actuator.name), curves)
        })
        .collect()
}

/// Draws q and u of the solved instances (invalid ones, with no trajectory, are skipped).
pub fn draw(
    path: &Path,
    name: &str,
    problems: &[Problem],
    solutions: &[Solution],
    total: usize,
) -> Result<(), CliError> {
    let drawn: Vec<(&Problem, &Solution)> = problems
        .iter()
        .zip(solutions)
        .filter(|(_, s)| !s.q.is_empty())
        .take(MAX_FAN)
        .collect();
    let Some((first, _)) = drawn.first() else {
        return Err(CliError(format!(
            "cannot draw {}: no instance has a trajectory",
            path.display()
        )));
    };
    let model = &first.model;
    let (nq, nu) = (model.nq(), model.nu());
    let same_shape = drawn
        .iter()
        .all(|(p, _)| p.model.nq() == nq && p.model.nu() == nu);
    let drawn: Vec<_> = if same_shape {
        drawn
    } else {
        drawn[..1].to_vec()
    };
    let t_end = drawn
        .iter()
        .map(|(p, _)| p.horizon as f64 * p.timestep)
        .fold(0.0, f64::max);
    let right = right_column(model, &drawn);
    let rows = nq.max(right.len()).max(1);
    let columns = if right.is_empty() { 1 } else { 2 };
    let size = (PANEL_WIDTH * columns, PANEL_HEIGHT * rows as u32 + 40);
    let fail = |e: String| CliError(format!("cannot draw {}: {e}", path.display()));
    let file = crate::output::TempPath::new(path);
    let temp = file.path().to_path_buf();
    let root = SVGBackend::new(&temp, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
    let shown = if total > 1 {
        format!(
            " — {} of {} instances, the first in bold",
            drawn.len(),
            total
        )
    } else {
        String::new()
    };
    let root = root
        .titled(&format!("{name}{shown}"), ("sans-serif", 18))
        .map_err(|e| fail(e.to_string()))?;
    let panels = root.split_evenly((rows, columns as usize));
    // Per coordinate: its name and unit (a quaternion's components have none).
    let names = model.qpos_names();
    let units: Vec<&str> = model
        .joints
        .iter()
        .flat_map(|joint| match joint.kind {
            JointKind::Slide => vec!["m"],
            JointKind::Hinge => vec!["rad"],
            JointKind::Ball => vec!["1"; 4],
            JointKind::Free => vec!["m", "m", "m", "1", "1", "1", "1"],
        })
        .collect();
    for i in 0..nq {
        let unit = units[i];
        let curves: Vec<Curve> = drawn
            .iter()
            .map(|(p, s)| curve(&s.q, nq, i, 0, p.timestep))
            .collect();
        let title = format!("q[{i}] {} ({unit})", names[i]);
        panel(
            &panels[i * columns as usize],
            &title,
            &curves,
            Q_COLOURS,
            t_end,
        )
        .map_err(fail)?;
    }
    for (k, (title, curves)) in right.iter().enumerate() {
        panel(&panels[k * 2 + 1], title, curves, U_COLOURS, t_end).map_err(fail)?;
    }
    root.present().map_err(|e| fail(e.to_string()))?;
    file.commit()
}

/// An SVG of `size` pixels at `path`, written atomically: `draw` paints the white root area.
/// Errors name the file.
pub fn svg(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<SVGBackend, Shift>) -> Result<(), String>,
) -> Result<(), CliError> {
    let file = crate::output::TempPath::new(path);
    let painted = {
        let root = SVGBackend::new(file.path(), size).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| e.to_string())
            .and_then(|()| draw(&root))
            .and_then(|()| root.present().map_err(|e| e.to_string()))
    };
    painted.map_err(|e| CliError(format!("cannot draw {}: {e}", path.display())))?;
    file.commit()
}
