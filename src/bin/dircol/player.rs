//! `dircol solve --html MOTION.html` for contact problems: a self-contained page that plays the
//! motion in 3-D in a browser, with three.js (vendored in `assets/three/`, MIT licence) inlined,
//! so it needs no network at view time.
//!
//! Every body is drawn as the box with its mass and rotational inertia (edges
//! `√(6 (I_j + I_k − I_i) / m)` along its principal axes, about its centre of mass), every joint chain as cylinders from
//! a body's origin to its parent's, every contact site as a sphere that fades with its activity
//! c, and every contact force above 5 N as an arrow. The camera follows the root body; drag to
//! turn it, wheel to zoom. The page checks itself when it loads (every frame renders, the first
//! draws something) and writes `ok: …` or `error: …` into its status line, which
//! `tests/player.rs` reads in a headless browser.

use crate::filmstrip::inertia_box;
use crate::CliError;
use dircol::contact::{ContactProblem, ContactSolution};
use dircol::dynamics::{forward_kinematics, site_position, Workspace};
use glam::{DQuat, DVec3};
use serde_json::{json, Value};
use std::path::Path;

const TEMPLATE: &str = include_str!("player.html");
const THREE: &str = include_str!("../../../assets/three/three.min.js");
/// Metres of arrow per body weight of force (as the filmstrip).
const ARROW_PER_WEIGHT: f64 = 0.6;

/// Writes the page for `sol`, a solution of `cp`, to `path` (atomically).
pub fn write(
    path: &Path,
    name: &str,
    cp: &ContactProblem,
    sol: &ContactSolution,
) -> Result<(), CliError> {
    let data = data(cp, sol).map_err(|e| CliError(format!("{}: {e}", path.display())))?;
    // `</` would end the script element early (a site named "</script>"): JSON allows `<\/`.
    let data = data.to_string().replace("</", "<\\/");
    let escaped: String = name
        .chars()
        .map(|c| match c {
            '<' => "&lt;".to_string(),
            '>' => "&gt;".to_string(),
            '&' => "&amp;".to_string(),
            c => c.to_string(),
        })
        .collect();
    let page = TEMPLATE
        .replace("__NAME__", &escaped)
        .replace("__ARROW__", &ARROW_PER_WEIGHT.to_string())
        .replace("__DATA__", &data)
        .replacen("__THREE__", THREE, 1);
    crate::output::write_atomic(path, page.as_bytes())
}

/// `x` to 1e-6 (m, and quaternion components): far below what a page shows, and a third of
/// the digits.
fn micro(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

/// `x` to 1e-3 (N).
fn milli(x: f64) -> f64 {
    (x * 1e3).round() / 1e3
}

fn data(cp: &ContactProblem, sol: &ContactSolution) -> Result<Value, String> {
    let model = &cp.problem.model;
    let (nq, kk, big_t) = (model.nq(), cp.contact.sites.len(), cp.problem.horizon);
    let mut ws = Workspace::new(model);
    let (mut pose, mut contact_pos) = (Vec::new(), Vec::new());
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    let mut size = 0.0_f64;
    for t in 0..=big_t {
        forward_kinematics(model, &mut ws, &sol.q[t * nq..(t + 1) * nq])
            .map_err(|e| e.to_string())?;
        let frame: Vec<Value> = (0..model.bodies.len())
            .map(|b| {
                let (p, r) = (ws.body_position(b), DQuat::from_mat3(&ws.body_rotation(b)));
                json!([p.x, p.y, p.z, r.w, r.x, r.y, r.z].map(micro))
            })
            .collect();
        pose.push(frame);
        let root = ws.body_position(0);
        lo = lo.min(root);
        hi = hi.max(root);
        let mut sites = Vec::new();
        for &s in &cp.contact.sites {
            let p = site_position(model, &ws, s).map_err(|e| e.to_string())?;
            size = size.max((p - root).length());
            sites.push(json!([p.x, p.y, p.z].map(micro)));
        }
        for b in 0..model.bodies.len() {
            size = size.max((ws.body_position(b) - root).length());
        }
        contact_pos.push(sites);
    }
    let bodies: Vec<Value> = model
        .bodies
        .iter()
        .map(|b| {
            let (edges, axes) = match inertia_box(b.mass, b.inertia) {
                Some((e, r)) => (json!(e), json!([r.w, r.x, r.y, r.z])),
                None => (Value::Null, Value::Null),
            };
            json!({"name": b.name, "box": edges, "axes": axes, "com": [b.com.x, b.com.y, b.com.z]})
        })
        .collect();
    // Links: [parent, child] between body origins, [body, "site", k] to contact site k.
    let mut links: Vec<Value> = model
        .bodies
        .iter()
        .enumerate()
        .filter_map(|(b, bd)| bd.parent.map(|p| json!([p, b])))
        .collect();
    for (k, &s) in cp.contact.sites.iter().enumerate() {
        if let Some(b) = model.sites[s].body {
            links.push(json!([b, "site", k]));
        }
    }
    let force: Vec<Vec<Value>> = (0..=big_t)
        .map(|t| {
            (0..kk)
                .map(|k| {
                    if t == 0 || t == big_t {
                        json!([0.0, 0.0, 0.0])
                    } else {
                        let at = ((t - 1) * kk + k) * 3;
                        json!([0, 1, 2].map(|d| milli(sol.force[at + d])))
                    }
                })
                .collect::<Vec<_>>()
        })
        .collect();
    let activity: Vec<Value> = sol.activity.chunks(kk.max(1)).map(|c| json!(c)).collect();
    let centre = (lo + hi) * 0.5;
    Ok(json!({
        "timestep": cp.problem.timestep,
        "bodies": bodies,
        "links": links,
        "contacts": cp.contact.sites.iter().map(|&s| model.sites[s].name.clone()).collect::<Vec<_>>(),
        "pose": pose,
        "contact_pos": contact_pos,
        "force": force,
        "activity": activity,
        "weight": model.total_mass() * model.gravity.length(),
        "arrow": ARROW_PER_WEIGHT,
        "size": size.max(0.1),
        "radius": 0.03 * size.max(0.1),
        "extent": (hi - lo).length(),
        "centre": [centre.x, centre.y],
    }))
}
