//! The `--plot` figure of a contact-invariant solution: a filmstrip of the model's stick figure
//! (every body joined to its parent, every contact site to its body) at evenly spaced times with
//! the contact forces as arrows, over a contact-schedule chart (which sites carry load when, and
//! their activity c). Planar models are drawn in their x–z plane; models that move in space in
//! perspective, from a camera that follows the root body from the front left and above, over a
//! ground grid of 0.25 m squares ([`View`]).

use crate::CliError;
use dircol::contact::cone::is_planar;
use dircol::contact::{ContactProblem, ContactSolution};
use dircol::dynamics::{forward_kinematics, site_position, Workspace};
use glam::{DMat3, DQuat, DVec3};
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

/// What a line of a frame shows.
#[derive(Clone, Copy)]
enum Segment {
    /// A body joined to its parent (or a root body's axis).
    Body,
    /// A site joined to its body.
    Site,
    /// The contact force of site k (its colour).
    Force(usize),
}

/// A line of a frame, in world coordinates.
struct Line {
    a: DVec3,
    b: DVec3,
    kind: Segment,
}

/// One frame: its lines and the root body's origin.
struct Frame {
    lines: Vec<Line>,
    root: DVec3,
}

/// The stick figure at knot t (configuration q) and its loaded sites' force arrows; with
/// `boxes`, root bodies also as the edges of their inertia boxes.
fn segments(
    cp: &ContactProblem,
    sol: &ContactSolution,
    ws: &mut Workspace,
    q: &[f64],
    t: usize,
    weight: f64,
    boxes: bool,
) -> Result<Frame, String> {
    let model = &cp.problem.model;
    let (kk, big_t) = (cp.contact.sites.len(), cp.problem.horizon);
    forward_kinematics(model, ws, q).map_err(|e| e.to_string())?;
    let mut lines = Vec::new();
    for (b, bd) in model.bodies.iter().enumerate() {
        let p = ws.body_position(b);
        let a = match bd.parent {
            Some(parent) => ws.body_position(parent),
            // A root body: a segment from its origin through twice its centre of mass.
            None => p + ws.body_rotation(b) * (bd.com * 2.0),
        };
        lines.push(Line {
            a,
            b: p,
            kind: Segment::Body,
        });
        // In space, a root body is also drawn as the edges of its inertia box.
        if let (true, None) = (boxes, bd.parent) {
            if let Some((edges, axes)) = inertia_box(bd.mass, bd.inertia) {
                let half = DVec3::from(edges) * 0.5;
                let corner = |i: usize| {
                    let sign = |bit: usize| if i & bit == 0 { -1.0 } else { 1.0 };
                    let local = bd.com + axes * (DVec3::new(sign(1), sign(2), sign(4)) * half);
                    p + ws.body_rotation(b) * local
                };
                for i in 0..8 {
                    for bit in [1, 2, 4] {
                        if i & bit == 0 {
                            lines.push(Line {
                                a: corner(i),
                                b: corner(i | bit),
                                kind: Segment::Body,
                            });
                        }
                    }
                }
            }
        }
    }
    for (s, site) in model.sites.iter().enumerate() {
        if let Some(b) = site.body {
            lines.push(Line {
                a: ws.body_position(b),
                b: site_position(model, ws, s).map_err(|e| e.to_string())?,
                kind: Segment::Site,
            });
        }
    }
    if t >= 1 && t < big_t {
        for (k, &s) in cp.contact.sites.iter().enumerate() {
            let at = ((t - 1) * kk + k) * 3;
            let f = DVec3::new(sol.force[at], sol.force[at + 1], sol.force[at + 2]);
            if f.length() <= 5.0 {
                continue;
            }
            let p = site_position(model, ws, s).map_err(|e| e.to_string())?;
            lines.push(Line {
                a: p,
                b: p + f * (ARROW_PER_WEIGHT / weight),
                kind: Segment::Force(k),
            });
        }
    }
    Ok(Frame {
        lines,
        root: ws.body_position(0),
    })
}

/// The box with mass m and rotational inertia `inertia` (about the centre of mass, body frame):
/// full edges `√(6 (I_j + I_k − I_i) / m)` along the principal axes, each at least a fifth of
/// the longest, and the rotation from the box's axes to the body frame; `None` for a massless
/// body.
pub fn inertia_box(mass: f64, inertia: DMat3) -> Option<([f64; 3], DQuat)> {
    // `!(mass > 0)`, so that a NaN mass has no box either.
    if mass.is_nan() || mass <= 0.0 {
        return None;
    }
    let (i, axes) = principal_axes(inertia);
    let edge = |a: f64, b: f64, c: f64| (6.0 * (b + c - a) / mass).max(0.0).sqrt();
    let e = [
        edge(i.x, i.y, i.z),
        edge(i.y, i.z, i.x),
        edge(i.z, i.x, i.y),
    ];
    let floor = 0.2 * e.iter().fold(0.0_f64, |m, &x| m.max(x));
    (floor > 0.0).then(|| (e.map(|x| x.max(floor)), DQuat::from_mat3(&axes)))
}

/// Mutable references to entries p < q of a row.
fn pair(row: &mut [f64; 3], p: usize, q: usize) -> (&mut f64, &mut f64) {
    let (left, right) = row.split_at_mut(q);
    (&mut left[p], &mut right[0])
}

/// Eigenvalues and eigenvectors (the columns, a proper rotation) of a symmetric 3 × 3 matrix,
/// by cyclic Jacobi rotations.
fn principal_axes(m: DMat3) -> (DVec3, DMat3) {
    let mut a = m.to_cols_array_2d(); // symmetric: a[i][j] = A_ij
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..50 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        if off <= 1e-15 * (a[0][0].abs() + a[1][1].abs() + a[2][2].abs()) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            let theta = 0.5 * (a[q][q] - a[p][p]) / a[p][q];
            let t = if theta == 0.0 {
                1.0
            } else {
                theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt())
            };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // The plane rotation (x, y) ← (c x − s y, s x + c y) on columns p, q of a, then
            // on its rows p, q, and on columns p, q of v.
            let turn = |x: &mut f64, y: &mut f64| {
                (*x, *y) = (c * *x - s * *y, s * *x + c * *y);
            };
            for col in &mut a {
                let (x, y) = pair(col, p, q);
                turn(x, y);
            }
            let (low, high) = a.split_at_mut(q);
            for (x, y) in low[p].iter_mut().zip(high[0].iter_mut()) {
                turn(x, y);
            }
            for row in &mut v {
                let (x, y) = pair(row, p, q);
                turn(x, y);
            }
        }
    }
    // v[row][col]: column j is the eigenvector of a[j][j].
    let col = |j: usize| DVec3::new(v[0][j], v[1][j], v[2][j]);
    let (x, y) = (col(0), col(1));
    // A proper rotation whatever the signs Jacobi left.
    (
        DVec3::new(a[0][0], a[1][1], a[2][2]),
        DMat3::from_cols(x, y, x.cross(y)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A box turned about two axes: its inertia's principal box is the box again.
    #[test]
    fn the_inertia_box_of_a_turned_box_is_the_box() {
        let (mass, edges) = (3.0, DVec3::new(0.5, 0.2, 0.1));
        let d = |a: f64, b: f64| mass * (a * a + b * b) / 12.0;
        let local = DMat3::from_diagonal(DVec3::new(
            d(edges.y, edges.z),
            d(edges.x, edges.z),
            d(edges.x, edges.y),
        ));
        let r = DMat3::from_quat(DQuat::from_euler(glam::EulerRot::XYZ, 0.4, -0.7, 0.2));
        let (got, axes) = inertia_box(mass, r * local * r.transpose()).unwrap();
        let mut sorted = got;
        sorted.sort_by(f64::total_cmp);
        for (g, e) in sorted.iter().zip([0.1, 0.2, 0.5]) {
            assert!((g - e).abs() < 1e-12, "{got:?}");
        }
        // The longest edge lies along the turned x axis.
        let longest = (0..3).max_by(|&i, &j| got[i].total_cmp(&got[j])).unwrap();
        let axis = DMat3::from_quat(axes).col(longest);
        assert!((axis.dot(r.col(0)).abs() - 1.0).abs() < 1e-12);
    }
}

/// The ground: in the side view the line z = 0 with ticks every 0.25 m of world x; in
/// perspective a grid of 0.25 m squares around the root's foot point.
fn ground_lines(view: View, root: DVec3, size: f64) -> Vec<(DVec3, DVec3)> {
    let step = 0.25;
    match view {
        View::Side => {
            let (lo, hi) = (root.x - 0.6, root.x + 0.6);
            let mut out = vec![(DVec3::new(lo, 0.0, 0.0), DVec3::new(hi, 0.0, 0.0))];
            let (first, last) = ((lo / step).ceil() as i64, (hi / step).floor() as i64);
            for m in first..=last {
                let x = m as f64 * step;
                out.push((DVec3::new(x, 0.0, 0.0), DVec3::new(x, 0.0, -0.05)));
            }
            out
        }
        View::Perspective { .. } => {
            let reach = 1.5 * size.max(0.1);
            let (x0, x1) = (root.x - reach, root.x + reach);
            let (y0, y1) = (root.y - reach, root.y + reach);
            let mut out = Vec::new();
            for m in (x0 / step).ceil() as i64..=(x1 / step).floor() as i64 {
                let x = m as f64 * step;
                out.push((DVec3::new(x, y0, 0.0), DVec3::new(x, y1, 0.0)));
            }
            for m in (y0 / step).ceil() as i64..=(y1 / step).floor() as i64 {
                let y = m as f64 * step;
                out.push((DVec3::new(x0, y, 0.0), DVec3::new(x1, y, 0.0)));
            }
            out
        }
    }
}

/// How a frame maps world points to the page.
#[derive(Clone, Copy)]
enum View {
    /// The x–z plane, x centred on the root body.
    Side,
    /// A pinhole camera looking at the root body from `offset` (world, relative to the root).
    Perspective { offset: DVec3 },
}

impl View {
    /// The view of a model (planar or not); `size` is its extent (m), which sets the camera's
    /// distance.
    fn of(planar: bool, size: f64) -> View {
        if planar {
            return View::Side;
        }
        // From the front left (55° from +x towards +y), 25° above the horizon.
        let (azimuth, elevation) = (55f64.to_radians(), 25f64.to_radians());
        let distance = 3.0 * size.max(0.1);
        let offset = DVec3::new(
            azimuth.cos() * elevation.cos(),
            azimuth.sin() * elevation.cos(),
            elevation.sin(),
        ) * distance;
        View::Perspective { offset }
    }

    /// Page coordinates of world point `p` in a frame centred on `root`.
    fn project(self, p: DVec3, root: DVec3) -> (f64, f64) {
        match self {
            View::Side => (p.x, p.z),
            View::Perspective { offset } => {
                // Look at the root's ground point, so the ground stays level on the page.
                let target = DVec3::new(root.x, root.y, 0.5 * root.z);
                let eye = target + offset;
                let forward = (target - eye).normalize();
                let right = forward.cross(DVec3::Z).normalize();
                let up = right.cross(forward);
                let d = p - eye;
                let depth = d.dot(forward).max(1e-3);
                let focal = offset.length();
                (
                    focal * d.dot(right) / depth,
                    focal * d.dot(up) / depth + 0.5 * root.z,
                )
            }
        }
    }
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
    let times: Vec<usize> = (0..FRAMES).map(|i| (i * big_t) / (FRAMES - 1)).collect();
    let planar = is_planar(model);
    // Every frame's line segments in world coordinates, then one page range for all frames.
    let mut frames_3d = Vec::with_capacity(FRAMES);
    for &t in &times {
        let q = &sol.q[t * nq..(t + 1) * nq];
        frames_3d.push(segments(cp, sol, &mut ws, q, t, weight, !planar)?);
    }
    let size = frames_3d
        .iter()
        .flat_map(|f| {
            f.lines
                .iter()
                .flat_map(|l| [l.a, l.b])
                .map(move |p| (p - f.root).length())
        })
        .fold(0.0_f64, f64::max);
    let view = View::of(planar, size);
    let (half_width, v_range) = match view {
        View::Side => (0.6, -0.08..1.6),
        View::Perspective { .. } => {
            let (mut w, mut lo, mut hi) = (0.0_f64, f64::INFINITY, f64::NEG_INFINITY);
            for f in &frames_3d {
                for l in &f.lines {
                    for p in [l.a, l.b] {
                        let (u, v) = view.project(p, f.root);
                        w = w.max(u.abs());
                        lo = lo.min(v);
                        hi = hi.max(v);
                    }
                }
            }
            let margin = 0.1 * (hi - lo).max(1e-3);
            (1.15 * w.max(1e-3), (lo - margin)..(hi + margin))
        }
    };
    let frames = strip.split_evenly((1, FRAMES));
    for ((area, &t), f) in frames.iter().zip(&times).zip(&frames_3d) {
        let centre = match view {
            View::Side => f.root.x,
            View::Perspective { .. } => 0.0,
        };
        let mut chart = ChartBuilder::on(area)
            .caption(format!("t = {:.2} s", t as f64 * h), ("sans-serif", 13))
            .margin(4)
            .build_cartesian_2d(
                (centre - half_width)..(centre + half_width),
                v_range.clone(),
            )
            .map_err(|e| e.to_string())?;
        let ground = ground_lines(view, f.root, size);
        chart
            .draw_series(ground.into_iter().map(|(a, b)| {
                PathElement::new(
                    [view.project(a, f.root), view.project(b, f.root)],
                    BLACK.mix(0.35),
                )
            }))
            .map_err(|e| e.to_string())?;
        for l in &f.lines {
            let style = match l.kind {
                Segment::Body => RGBColor(40, 40, 40).stroke_width(3),
                Segment::Site => RGBColor(90, 90, 90).stroke_width(2),
                Segment::Force(k) => colour(k).stroke_width(3),
            };
            chart
                .draw_series(LineSeries::new(
                    [view.project(l.a, f.root), view.project(l.b, f.root)],
                    style,
                ))
                .map_err(|e| e.to_string())?;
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
