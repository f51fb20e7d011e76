//! Seeded random models: trees of bodies with hinge and slide joints, arbitrary frames, inertias,
//! armature, damping and springs. For property tests and benchmarks.

use super::{Actuator, Body, Joint, JointKind, Model, Site, Transmission};
use glam::{DMat3, DQuat, DVec3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn vec3(rng: &mut ChaCha8Rng, scale: f64) -> DVec3 {
    DVec3::new(
        rng.random_range(-scale..scale),
        rng.random_range(-scale..scale),
        rng.random_range(-scale..scale),
    )
}

fn rotation(rng: &mut ChaCha8Rng) -> DQuat {
    DQuat::from_xyzw(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    )
    .normalize()
}

/// A random tree of `n_bodies` bodies (each with 0 to 2 joints, at least one joint overall),
/// a site on every body, and a motor on every other joint. Reproducible from `seed`.
pub fn random_tree(n_bodies: usize, seed: u64) -> Model {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut bodies = Vec::new();
    let mut joints = Vec::new();
    let mut sites = Vec::new();
    for b in 0..n_bodies {
        let parent = if b == 0 || rng.random_bool(0.2) {
            None
        } else {
            Some(rng.random_range(0..b))
        };
        let n_joints = if b == 0 {
            1
        } else {
            rng.random_range(0..3usize)
        };
        let mut body_joints = Vec::new();
        for _ in 0..n_joints {
            let kind = if rng.random_bool(0.7) {
                JointKind::Hinge
            } else {
                JointKind::Slide
            };
            body_joints.push(joints.len());
            joints.push(Joint {
                name: format!("j{}", joints.len()),
                kind,
                body: b,
                axis: vec3(&mut rng, 1.0).normalize(),
                pos: vec3(&mut rng, 0.2),
                reference: rng.random_range(-0.3..0.3),
                armature: rng.random_range(0.0..0.1),
                damping: rng.random_range(0.0..0.5),
                stiffness: rng.random_range(0.0..2.0),
                springref: rng.random_range(-0.5..0.5),
                range: None,
            });
        }
        let r = DMat3::from_quat(rotation(&mut rng));
        let d = DVec3::new(
            rng.random_range(0.01..0.2),
            rng.random_range(0.01..0.2),
            rng.random_range(0.01..0.2),
        );
        bodies.push(Body {
            name: format!("b{b}"),
            parent,
            pos: vec3(&mut rng, 0.5),
            quat: rotation(&mut rng),
            mass: rng.random_range(0.2..3.0),
            com: vec3(&mut rng, 0.2),
            inertia: r * DMat3::from_diagonal(d) * r.transpose(),
            joints: body_joints,
        });
        sites.push(Site {
            name: format!("s{b}"),
            body: Some(b),
            pos: vec3(&mut rng, 0.3),
            quat: DQuat::IDENTITY,
        });
    }
    let actuators = (0..joints.len())
        .step_by(2)
        .map(|j| {
            let gear = rng.random_range(0.5..2.0);
            Actuator::motor(format!("m{j}"), Transmission::Joint(j), gear, None)
        })
        .collect();
    Model {
        name: format!("random{seed}"),
        timestep: 0.01,
        gravity: DVec3::new(0.3, -0.2, -9.81),
        bodies,
        joints,
        tendons: Vec::new(),
        fluid: Default::default(),
        notes: Vec::new(),
        sites,
        actuators,
    }
}

/// `model` (a [`random_tree`]) with rotation groups: for odd seeds the root body's joint becomes
/// a free joint, and every third body's last joint a ball (no springs on either, as the loaders
/// require).
pub fn with_rotation_groups(mut model: Model, seed: u64) -> Model {
    for (b, body) in model.bodies.iter().enumerate() {
        let Some(&last) = body.joints.last() else {
            continue;
        };
        let kind = match b {
            0 if seed % 2 == 1 => JointKind::Free,
            _ if b % 3 == 1 => JointKind::Ball,
            _ => continue,
        };
        model.joints[last].kind = kind;
        model.joints[last].stiffness = 0.0;
    }
    model
}
