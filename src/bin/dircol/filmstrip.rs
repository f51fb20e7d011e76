//! The `--plot` figure of a contact-invariant solution: a filmstrip of the model's stick figure
//! (every body joined to its parent, every contact site to its body, in the x–z plane) at
//! evenly spaced times with the contact forces as arrows, over a contact-schedule chart (which
//! sites carry load when, and their activity c).

use crate::CliError;
use dircol::contact::{ContactProblem, ContactSolution};
use dircol::dynamics::{forward_kinematics, site_position, Workspace};
use plotters::prelude::*;
use std::path::Path;

/// Frames in the filmstrip.
const FRAMES: usize = 11;
const FRAME_WIDTH: u32 = 150;
const STRIP_HEIGHT: u32 = 330;
const ROW_HEIGHT: u32 = 46;
/// Metres of arrow per body weight of force.
const ARROW_PER_WEIGHT: f64 = 0.6;
const SITE_COLOURS: [RGBColor; 6] = [
    RGBColor(200, 60, 40),
    RGBColor(230, 150, 30),
    RGBColor(40, 100, 200),
    RGBColor(60, 170, 200),
    RGBColor(120, 160, 40),
    RGBColor(150, 80, 160),
];

fn colour(k: usize) -> RGBColor {
    SITE_COLOURS[k % SITE_COLOURS.len()]
}

pub fn draw(
    path: &Path,
    name: &str,
    cp: &ContactProblem,
    sol: &ContactSolution,
) -> Result<(), CliError> {
    draw_inner(path, name, cp, sol).map_err(|e| CliError(format!("{}: {e}", path.display())))
}

fn draw_inner(
    path: &Path,
    name: &str,
    cp: &ContactProblem,
    sol: &ContactSolution,
) -> Result<(), String> {
    let model = &cp.problem.model;
    let (nq, kk, big_t) = (model.nq(), cp.contact.sites.len(), cp.problem.horizon);
    let h = cp.problem.timestep;
    let width = FRAME_WIDTH * FRAMES as u32 + 20;
    let height = STRIP_HEIGHT + ROW_HEIGHT * kk as u32 + 70;
    let file = crate::output::TempPath::new(path);
    let temp = file.path().to_path_buf();
    let root = SVGBackend::new(&temp, (width, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (strip, chart_area) = root.split_vertically(STRIP_HEIGHT);
    let strip = strip
        .titled(
            &format!("{name}: the gait, with contact forces (arrows: {ARROW_PER_WEIGHT} m per body weight)"),
            ("sans-serif", 16),
        )
        .map_err(|e| e.to_string())?;
    let weight = model.total_mass() * model.gravity.length();
    let mut ws = Workspace::new(model);
    let frames = strip.split_evenly((1, FRAMES));
    for (i, area) in frames.iter().enumerate() {
        let t = (i * big_t) / (FRAMES - 1);
        let q = &sol.q[t * nq..(t + 1) * nq];
        forward_kinematics(model, &mut ws, q).map_err(|e| e.to_string())?;
        let cx = ws.body_position(0).x;
        let mut chart = ChartBuilder::on(area)
            .caption(format!("t = {:.2} s", t as f64 * h), ("sans-serif", 13))
            .margin(4)
            .build_cartesian_2d((cx - 0.6)..(cx + 0.6), -0.08..1.6)
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(LineSeries::new(
                [(cx - 0.6, 0.0), (cx + 0.6, 0.0)],
                BLACK.stroke_width(1),
            ))
            .map_err(|e| e.to_string())?;
        // Ground ticks every 0.25 m of world x, so progress shows from frame to frame.
        let first = ((cx - 0.6) / 0.25).ceil() as i64;
        let last = ((cx + 0.6) / 0.25).floor() as i64;
        for m in first..=last {
            let x = m as f64 * 0.25;
            chart
                .draw_series(LineSeries::new([(x, 0.0), (x, -0.05)], BLACK.mix(0.5)))
                .map_err(|e| e.to_string())?;
        }
        let body = RGBColor(40, 40, 40).stroke_width(3);
        for (b, bd) in model.bodies.iter().enumerate() {
            let p = ws.body_position(b);
            if let Some(parent) = bd.parent {
                let pp = ws.body_position(parent);
                chart
                    .draw_series(LineSeries::new([(pp.x, pp.z), (p.x, p.z)], body))
                    .map_err(|e| e.to_string())?;
            } else {
                // A root body: a segment from its origin through twice its centre of mass.
                let top = p + ws.body_rotation(b) * (bd.com * 2.0);
                chart
                    .draw_series(LineSeries::new([(p.x, p.z), (top.x, top.z)], body))
                    .map_err(|e| e.to_string())?;
            }
        }
        for (s, site) in model.sites.iter().enumerate() {
            if let Some(b) = site.body {
                let (p, ps) = (
                    ws.body_position(b),
                    site_position(model, &ws, s).map_err(|e| e.to_string())?,
                );
                chart
                    .draw_series(LineSeries::new(
                        [(p.x, p.z), (ps.x, ps.z)],
                        RGBColor(90, 90, 90).stroke_width(2),
                    ))
                    .map_err(|e| e.to_string())?;
            }
        }
        if t >= 1 && t < big_t {
            for (k, &s) in cp.contact.sites.iter().enumerate() {
                let at = ((t - 1) * kk + k) * 3;
                let (fx, fz) = (sol.force[at], sol.force[at + 2]);
                if (fx * fx + fz * fz).sqrt() <= 5.0 {
                    continue;
                }
                let p = site_position(model, &ws, s).map_err(|e| e.to_string())?;
                let scale = ARROW_PER_WEIGHT / weight;
                chart
                    .draw_series(LineSeries::new(
                        [(p.x, p.z), (p.x + scale * fx, p.z + scale * fz)],
                        colour(k).stroke_width(3),
                    ))
                    .map_err(|e| e.to_string())?;
            }
        }
    }
    // The contact schedule: per site, bars where it carries > 5 N and its activity c.
    let labels: Vec<String> = cp
        .contact
        .sites
        .iter()
        .map(|&s| model.sites[s].name.clone())
        .collect();
    let t_end = big_t as f64 * h;
    let mut chart = ChartBuilder::on(&chart_area)
        .caption(
            "contact schedule: bars = carries > 5 N, line = activity c (0 bottom, 1 top of each row)",
            ("sans-serif", 14),
        )
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_end, 0.0..kk as f64)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        .y_labels(kk * 2 + 1)
        .y_label_formatter(&|y| {
            let r = y - 0.5;
            let i = r.round();
            if (r - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < labels.len() {
                labels[kk - 1 - i as usize].clone()
            } else {
                String::new()
            }
        })
        .x_desc("time (s)")
        .draw()
        .map_err(|e| e.to_string())?;
    for k in 0..kk {
        let row = (kk - 1 - k) as f64;
        let bars = (1..big_t).filter_map(|t| {
            let at = ((t - 1) * kk + k) * 3;
            let (fx, fz) = (sol.force[at], sol.force[at + 2]);
            ((fx * fx + fz * fz).sqrt() > 5.0).then(|| {
                Rectangle::new(
                    [
                        ((t as f64 - 0.5) * h, row + 0.1),
                        ((t as f64 + 0.5) * h, row + 0.9),
                    ],
                    colour(k).mix(0.45).filled(),
                )
            })
        });
        chart.draw_series(bars).map_err(|e| e.to_string())?;
        chart
            .draw_series(LineSeries::new(
                (0..=big_t).map(|t| (t as f64 * h, row + 0.1 + 0.8 * sol.activity[t * kk + k])),
                colour(k).stroke_width(2),
            ))
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())?;
    file.commit().map_err(|e| e.0)
}
