// Shared declarations of the GPU evaluator (src/eval/gpu): sizes, bindings, buffer layouts and
// the spatial algebra of src/dynamics/spatial.rs in f32. WGSL has no #include: the Rust side
// concatenates common.wgsl, rnea.wgsl and assemble.wgsl and replaces the two size constants.

// Largest dof and body counts of this pipeline (function-scope arrays need constant sizes).
const NV_MAX: u32 = 16u;
const NB_MAX: u32 = 32u;
const NONE: u32 = 0xffffffffu;
const WORKGROUP: u32 = 64u;

struct Params {
    // Kernel `knot_blocks`: one item per (instance, knot 1..T-1) of this chunk.
    knot_count: u32,
    // Kernel `assemble_bands`: one item per (instance, pair, row of the pair's 2nv rows).
    row_count: u32,
    nv: u32,
    nb: u32,
    // Floats per knot record in `knots`: q, v, a, w, s (nv each).
    knot_stride: u32,
    // Floats per knot in `blocks`: tau (nv), then dtau/dq, dtau/dv, M (nv x nv row-major each).
    block_stride: u32,
    _pad0: u32,
    // Kernel `knot_curvature`: the chunk's knot items before the perturbed ones.
    curvature_base: u32,
}

struct Instance {
    // Offset of the instance's model record in `models`.
    model: u32,
    // Item index of its knot 1.
    knot_base: u32,
    horizon: u32,
    pairs: u32,
    // Item index of its first assembly row.
    row_base: u32,
    // Offset of its bands in `bands`: diagonal blocks, sub-diagonal blocks, gradient.
    out_base: u32,
    // 1/h and 1/h^2.
    ih: f32,
    ih2: f32,
}

@group(0) @binding(0) var<uniform> params: Params;
// Topology shared by the dispatch: dof_parent[nv], dof_kind[nv] (0 hinge, 1 slide),
// body_parent[nb], body_joint_first[nb], body_joint_count[nb], body_dof[nb]; NONE for none.
@group(0) @binding(1) var<storage, read> topo: array<u32>;
// Model records: gravity (3); per body rotation (9, column-major), pos (3), mass, com (3),
// inertia about the com (xx, yy, zz, xy, xz, yz); per joint axis (3), pos (3), ref, armature,
// damping, stiffness, springref.
@group(0) @binding(2) var<storage, read> models: array<f32>;
@group(0) @binding(3) var<storage, read> instances: array<Instance>;
// Owner instance of each knot item, then of each assembly row.
@group(0) @binding(4) var<storage, read> owners: array<u32>;
@group(0) @binding(5) var<storage, read> knots: array<f32>;
@group(0) @binding(6) var<storage, read_write> blocks: array<f32>;
@group(0) @binding(7) var<storage, read_write> bands: array<f32>;

const BODY_STRIDE: u32 = 22u;
const JOINT_STRIDE: u32 = 11u;

fn dof_parent(j: u32) -> u32 { return topo[j]; }
fn dof_kind(j: u32) -> u32 { return topo[params.nv + j]; }
fn body_parent(b: u32) -> u32 { return topo[2u * params.nv + b]; }
fn body_joint_first(b: u32) -> u32 { return topo[2u * params.nv + params.nb + b]; }
fn body_joint_count(b: u32) -> u32 { return topo[2u * params.nv + 2u * params.nb + b]; }
fn body_dof(b: u32) -> u32 { return topo[2u * params.nv + 3u * params.nb + b]; }

fn vec3_at(o: u32) -> vec3<f32> { return vec3<f32>(models[o], models[o + 1u], models[o + 2u]); }
fn body_base(m: u32, b: u32) -> u32 { return m + 3u + BODY_STRIDE * b; }
fn joint_base(m: u32, j: u32) -> u32 { return m + 3u + BODY_STRIDE * params.nb + JOINT_STRIDE * j; }

// Spatial motion (w, v) and force (n, f), world frame, as in spatial.rs.
struct Motion { w: vec3<f32>, v: vec3<f32> }
struct Force { n: vec3<f32>, f: vec3<f32> }
// Spatial inertia about the world origin: mass, first moment h = m c, rotational inertia rot.
struct Inertia { mass: f32, h: vec3<f32>, rot: mat3x3<f32> }
// [[b11, b12], [b21, 0]], the velocity derivative of f = I a + v x* I v.
struct Bilinear { b11: mat3x3<f32>, b12: mat3x3<f32>, b21: mat3x3<f32> }

fn m_add(a: Motion, b: Motion) -> Motion { return Motion(a.w + b.w, a.v + b.v); }
fn m_scale(a: Motion, s: f32) -> Motion { return Motion(a.w * s, a.v * s); }
fn f_add(a: Force, b: Force) -> Force { return Force(a.n + b.n, a.f + b.f); }
fn f_scale(a: Force, s: f32) -> Force { return Force(a.n * s, a.f * s); }

// a x m = (w x m.w, w x m.v + v x m.w).
fn m_cross(a: Motion, m: Motion) -> Motion {
    return Motion(cross(a.w, m.w), cross(a.w, m.v) + cross(a.v, m.w));
}

// a x* f = (w x f.n + v x f.f, w x f.f).
fn m_cross_force(a: Motion, f: Force) -> Force {
    return Force(cross(a.w, f.n) + cross(a.v, f.f), cross(a.w, f.f));
}

// The power pairing m . f.
fn m_dot(m: Motion, f: Force) -> f32 { return dot(m.w, f.n) + dot(m.v, f.f); }

fn skew(a: vec3<f32>) -> mat3x3<f32> {
    return mat3x3<f32>(
        vec3<f32>(0.0, a.z, -a.y),
        vec3<f32>(-a.z, 0.0, a.x),
        vec3<f32>(a.y, -a.x, 0.0),
    );
}

fn outer3(a: vec3<f32>, b: vec3<f32>) -> mat3x3<f32> {
    return mat3x3<f32>(a * b.x, a * b.y, a * b.z);
}

fn i_zero() -> Inertia { return Inertia(0.0, vec3<f32>(0.0), mat3x3<f32>()); }

fn i_add(a: Inertia, b: Inertia) -> Inertia { return Inertia(a.mass + b.mass, a.h + b.h, a.rot + b.rot); }

// From mass, centre of mass c and rotational inertia about c (world frame).
fn i_from_com(mass: f32, c: vec3<f32>, inertia_com: mat3x3<f32>) -> Inertia {
    let d = dot(c, c);
    let shift = mat3x3<f32>(vec3<f32>(d, 0.0, 0.0), vec3<f32>(0.0, d, 0.0), vec3<f32>(0.0, 0.0, d))
        - outer3(c, c);
    return Inertia(mass, c * mass, inertia_com + shift * mass);
}

// I m = (rot w + h x v, m v - h x w).
fn i_apply(i: Inertia, m: Motion) -> Force {
    return Force(i.rot * m.w + cross(i.h, m.v), m.v * i.mass - cross(i.h, m.w));
}

// B nu = -I (v x nu) + nu x* (I v) + v x* (I nu); spatial.rs, Inertia::velocity_derivative.
fn i_velocity_derivative(i: Inertia, v: Motion) -> Bilinear {
    let om = skew(v.w);
    let vv = skew(v.v);
    let hh = skew(i.h);
    let momentum = i_apply(i, v);
    let nf = skew(momentum.n);
    let ff = skew(momentum.f);
    let wh = skew(cross(v.w, i.h));
    let mv = vv * i.mass;
    return Bilinear(om * i.rot - i.rot * om - (vv * hh + hh * vv) - nf, wh + mv - ff, mat3x3<f32>() - wh - mv - ff);
}

fn b_add(a: Bilinear, b: Bilinear) -> Bilinear { return Bilinear(a.b11 + b.b11, a.b12 + b.b12, a.b21 + b.b21); }

fn b_apply(b: Bilinear, m: Motion) -> Force { return Force(b.b11 * m.w + b.b12 * m.v, b.b21 * m.w); }

// B^T m in force layout, so that x . (B^T m) = m . (B x).
fn b_apply_transpose(b: Bilinear, m: Motion) -> Force {
    return Force(transpose(b.b11) * m.w + transpose(b.b21) * m.v, transpose(b.b12) * m.w);
}

// Linear item index of a (possibly 2-D) dispatch of WORKGROUP-sized groups.
fn item_index(wid: vec3<u32>, nwg: vec3<u32>, lid: u32) -> u32 {
    return (wid.y * nwg.x + wid.x) * WORKGROUP + lid;
}
