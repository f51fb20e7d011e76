//! The WGSL kernels (`shaders/*.wgsl`), their size classes, and the host-side encodings they read:
//! the topology shared by a dispatch and the per-instance model records.

use crate::model::{JointKind, Model};

/// Shader sources, in the order they are concatenated (WGSL has no `#include`).
pub(crate) const SHADER_FILES: [(&str, &str); 5] = [
    ("common.wgsl", include_str!("../../../shaders/common.wgsl")),
    ("rnea.wgsl", include_str!("../../../shaders/rnea.wgsl")),
    (
        "assemble.wgsl",
        include_str!("../../../shaders/assemble.wgsl"),
    ),
    ("forces.wgsl", include_str!("../../../shaders/forces.wgsl")),
    (
        "curvature.wgsl",
        include_str!("../../../shaders/curvature.wgsl"),
    ),
];

/// Largest number of degrees of freedom a GPU kernel handles; bigger models run on the CPU.
pub(crate) const MAX_DOFS: usize = 16;
/// Largest number of bodies a GPU kernel handles; bigger models run on the CPU.
pub(crate) const MAX_BODIES: usize = 64;

/// Workgroup size of both kernels (`WORKGROUP` in common.wgsl).
pub(crate) const WORKGROUP: u32 = 64;

/// Floats per body in a model record: rotation (9), pos (3), mass, com (3), inertia (6).
const BODY_STRIDE: usize = 22;
/// Floats per joint: axis (3), pos (3), ref, armature, damping, stiffness, springref.
const JOINT_STRIDE: usize = 11;

/// The compile-time array sizes of one pipeline: the smallest class that holds a model, so small
/// models do not pay for 16-dof private arrays.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SizeClass {
    pub(crate) nv_max: u32,
    pub(crate) nb_max: u32,
}

impl SizeClass {
    /// The class for `nv` dofs and `nb` bodies, or `None` beyond [`MAX_DOFS`]/[`MAX_BODIES`].
    pub fn for_model(nv: usize, nb: usize) -> Option<SizeClass> {
        if nv == 0 || nv > MAX_DOFS || nb == 0 || nb > MAX_BODIES {
            return None;
        }
        let round = |n: usize, min: usize| n.next_power_of_two().max(min) as u32;
        Some(SizeClass {
            nv_max: round(nv, 4),
            nb_max: round(nb, 4),
        })
    }
}

/// The full WGSL module for a size class: the files concatenated, with `NV_MAX`/`NB_MAX`
/// replaced. Line numbers of a naga error refer to this text; [`shader_line`] maps them back.
pub fn shader_source(class: SizeClass) -> String {
    let mut out = String::new();
    for (_, text) in SHADER_FILES {
        out.push_str(text);
        out.push('\n');
    }
    out.replace(
        "const NV_MAX: u32 = 16u;",
        &format!("const NV_MAX: u32 = {}u;", class.nv_max),
    )
    .replace(
        "const NB_MAX: u32 = 32u;",
        &format!("const NB_MAX: u32 = {}u;", class.nb_max),
    )
}

/// Maps a 1-based line of [`shader_source`] to (file, 1-based line in that file).
pub fn shader_line(line: usize) -> (&'static str, usize) {
    let mut start = 1;
    for (name, text) in SHADER_FILES {
        let lines = text.lines().count() + 1;
        if line < start + lines {
            return (name, line - start + 1);
        }
        start += lines;
    }
    ("?", line)
}

/// The kinematic tree as the kernels read it (`topo` in common.wgsl). Models with equal
/// topologies may share a dispatch even when their masses, frames or axes differ.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub(crate) struct Topology {
    pub(crate) nv: usize,
    pub(crate) nb: usize,
    /// dof_parent, dof_kind, body_parent, body_joint_first, body_joint_count, body_dof.
    pub(crate) words: Vec<u32>,
}

const NONE: u32 = u32::MAX;

impl Topology {
    /// The topology of `model`, or `None` when the kernels cannot run it: too many dofs or
    /// bodies, or a body whose joints are not consecutive.
    pub(crate) fn of(model: &Model) -> Option<Topology> {
        let (nv, nb) = (model.nv(), model.bodies.len());
        SizeClass::for_model(nv, nb)?;
        let mut dof_parent = vec![NONE; nv];
        let mut body_dof = vec![NONE; nb];
        let mut first = vec![0u32; nb];
        let mut count = vec![0u32; nb];
        if !model.is_scalar() || !model.tendons.is_empty() || model.fluid.is_active() {
            // The kernels know hinges and slides without tendons only.
            return None;
        }
        for (b, body) in model.bodies.iter().enumerate() {
            if body.parent.is_some_and(|p| p >= b) {
                return None;
            }
            let mut last = body.parent.map_or(NONE, |p| body_dof[p]);
            if let Some(&j0) = body.joints.first() {
                if body.joints.iter().enumerate().any(|(i, &j)| j != j0 + i) {
                    return None;
                }
                first[b] = j0 as u32;
                count[b] = body.joints.len() as u32;
            }
            for &j in &body.joints {
                dof_parent[j] = last;
                last = j as u32;
            }
            body_dof[b] = last;
        }
        let mut words = dof_parent;
        words.extend(model.joints.iter().map(|j| match j.kind {
            JointKind::Hinge => 0u32,
            _ => 1,
        }));
        words.extend(
            model
                .bodies
                .iter()
                .map(|b| b.parent.map_or(NONE, |p| p as u32)),
        );
        words.extend(first);
        words.extend(count);
        words.extend(body_dof);
        Some(Topology { nv, nb, words })
    }

    /// [`Topology::of`], or the error that says why the kernels cannot take `model`.
    pub(crate) fn require(model: &Model) -> Result<Topology, super::GpuError> {
        Topology::of(model).ok_or_else(|| {
            super::GpuError::Unsupported(format!(
                "{} dofs, {} bodies",
                model.nv(),
                model.bodies.len()
            ))
        })
    }

    pub(crate) fn class(&self) -> SizeClass {
        SizeClass::for_model(self.nv, self.nb).expect("a topology is only built for a class")
    }

    /// Floats of one model record.
    pub(crate) fn model_stride(&self) -> usize {
        3 + BODY_STRIDE * self.nb + JOINT_STRIDE * self.nv
    }
}

/// The model record of `model` (layout in common.wgsl) in f64, in the order the kernels read it.
fn model_values(model: &Model) -> Vec<f64> {
    let mut out = Vec::new();
    let g = model.gravity;
    out.extend([g.x, g.y, g.z]);
    for body in &model.bodies {
        let rot = glam::DMat3::from_quat(body.quat);
        out.extend(rot.to_cols_array());
        out.extend(body.pos.to_array());
        out.push(body.mass);
        out.extend(body.com.to_array());
        let i = body.inertia;
        out.extend([
            i.x_axis.x, i.y_axis.y, i.z_axis.z, i.y_axis.x, i.z_axis.x, i.z_axis.y,
        ]);
    }
    for joint in &model.joints {
        out.extend(joint.axis.to_array());
        out.extend(joint.pos.to_array());
        out.extend([
            joint.reference,
            joint.armature,
            joint.damping,
            joint.stiffness,
            joint.springref,
        ]);
    }
    out
}

/// Appends the f32 model record of `model` (layout in common.wgsl) to `out`.
pub(crate) fn push_model_record(model: &Model, out: &mut Vec<f32>) {
    out.extend(model_values(model).into_iter().map(|x| x as f32));
}

/// Appends the df64 model record of `model` (`wide_models` in forces.wgsl: the values of
/// [`push_model_record`], each as its [`split`] pair) to `out`.
pub(crate) fn push_wide_model_record(model: &Model, out: &mut Vec<f32>) {
    for x in model_values(model) {
        out.extend(split(x));
    }
}

/// `x` as a df64 pair hi + lo of f32 values: hi the nearest f32, lo the nearest f32 to the rest
/// (about 48 significant bits together).
pub(crate) fn split(x: f64) -> [f32; 2] {
    let hi = x as f32;
    [hi, (x - hi as f64) as f32]
}

/// The f64 value of a df64 pair.
pub(crate) fn join(pair: &[f32]) -> f64 {
    pair[0] as f64 + pair[1] as f64
}

/// Floats of one knot item's `wide_scratch` in forces.wgsl: body rotations and positions, and
/// per dof an axis, inertia, velocity, acceleration and force, all df64.
pub(crate) fn wide_scratch_stride(nv: usize, nb: usize) -> usize {
    24 * nb + 78 * nv
}

/// Floats per knot record in the `wide_knots` buffer (`WIDE_DOF` in forces.wgsl per dof).
pub(crate) fn wide_knot_stride(nv: usize) -> usize {
    10 * nv
}

/// Per-instance record (`Instance` in common.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct InstanceRecord {
    pub(crate) model: u32,
    pub(crate) knot_base: u32,
    pub(crate) horizon: u32,
    pub(crate) pairs: u32,
    pub(crate) row_base: u32,
    pub(crate) out_base: u32,
    pub(crate) ih: f32,
    pub(crate) ih2: f32,
}

/// Dispatch-wide parameters (`Params` in common.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
pub(crate) struct Params {
    pub(crate) knot_count: u32,
    pub(crate) row_count: u32,
    pub(crate) nv: u32,
    pub(crate) nb: u32,
    pub(crate) knot_stride: u32,
    pub(crate) block_stride: u32,
    pub(crate) pad: u32,
    /// Kernel `knot_curvature`: the chunk's knot items before the perturbed ones (0 without).
    pub(crate) curvature_base: u32,
}

/// Floats per knot record in the `knots` buffer: q, v, a, w, s.
pub(crate) fn knot_stride(nv: usize) -> usize {
    5 * nv
}

/// Floats per knot in the `blocks` buffer: tau, dtau/dq, dtau/dv, M.
pub(crate) fn block_stride(nv: usize) -> usize {
    nv + 3 * nv * nv
}

/// Floats of one instance's bands: pairs diagonal and pairs − 1 sub-diagonal blocks of
/// (2nv)², then the (T+1)·nv gradient and as many sums of its terms' magnitudes.
pub(crate) fn band_len(nv: usize, horizon: usize) -> usize {
    let pairs = (horizon + 2) / 2;
    let bs = 2 * nv;
    (2 * pairs - 1) * bs * bs + 2 * (horizon + 1) * nv
}

/// Workgroup counts covering `items` (2-D past the 65 535 per-dimension limit).
pub(crate) fn workgroups(items: usize, max_per_dimension: u32) -> (u32, u32) {
    let groups = items.div_ceil(WORKGROUP as usize).max(1) as u64;
    let x = groups.min(max_per_dimension as u64);
    (x as u32, groups.div_ceil(x) as u32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_len_matches_the_pairing() {
        // T = 100: 101 knots, 51 pairs (one padding knot).
        assert_eq!(band_len(2, 100), (2 * 51 - 1) * 16 + 2 * 101 * 2);
        // T = 3: 4 knots, 2 pairs.
        assert_eq!(band_len(1, 3), 3 * 4 + 2 * 4);
    }

    #[test]
    fn size_classes_round_up() {
        let c = SizeClass::for_model(7, 9).unwrap();
        assert_eq!((c.nv_max, c.nb_max), (8, 16));
        assert!(SizeClass::for_model(17, 3).is_none());
    }

    #[test]
    fn shader_lines_map_back_to_files() {
        let first = SHADER_FILES[0].1.lines().count() + 1;
        assert_eq!(shader_line(1), ("common.wgsl", 1));
        assert_eq!(shader_line(first + 1), ("rnea.wgsl", 1));
    }
}
