// Kernel `knot_forces`: one invocation per (instance, knot t in 1..T-1), the generalized forces
//
//     forces[item] = tau (nv values, each as hi, lo)
//
// of forward kinematics and the RNEA (kinematics.rs, rnea.rs) in double-f32 ("df64") arithmetic:
// every real number is an unevaluated sum hi + lo of two f32 values, which carries ~48 bits, so
// that tau agrees with the CPU's f64 to ~1e-14 of its terms. A trial point's merit needs that:
// its augmented-Lagrangian rows are sqrt(rho) (c + lambda/rho) with rho up to 1e8, and an f32 tau
// would put errors of ~1e-6 N m into c. The model record (`wide_models`, the layout of `models`
// with each value as hi, lo) and the knot inputs (`wide_knots`) come from the host in f64; the
// host also forms the hinge angles' sine and versine (1 - cos) and v, a by finite differences.
//
// The error-free transformations (Knuth's two-sum, Dekker's split and product) rely on every f32
// operation rounding once, as written. `opaque` multiplies by 1.0 read from a storage buffer
// (`wide_dims`, known only at run time) so that a compiler cannot fold (a + b) - a into b; the
// host checks the kernel against its f64 RNEA on each topology's first use and evaluates on the
// CPU where they disagree. The loop bounds nv, nb and the item count come from `wide_dims` too, not from the
// uniform `params`: llvmpipe specializes a kernel on the uniforms its loops test and unrolls
// them, which for this much df64 code took minutes of LLVM per model size.

// Per knot in `wide_knots`: per dof, five (hi, lo) pairs: p0, p1, v, a, q - springref, where
// p0, p1 = sin(q - ref), 1 - cos(q - ref) for a hinge and q - ref, 0 for a slide.
const WIDE_DOF: u32 = 10u;

@group(0) @binding(8) var<storage, read> wide_models: array<f32>;
@group(0) @binding(9) var<storage, read> wide_knots: array<f32>;
@group(0) @binding(10) var<storage, read_write> forces: array<f32>;
// nv, nb, the bits of 1.0, the item count, and the floats of one item's `wide_scratch`.
@group(0) @binding(11) var<storage, read> wide_dims: array<u32>;
// Per item: the body poses and per-dof motions, inertias and forces of the passes (24 nb + 78 nv
// floats, layout in `knot_forces`). In private arrays, llvmpipe's lowering of their indexing
// grew the kernel with the array sizes (a minute of LLVM for 8 dofs); storage costs nothing to
// compile.
@group(0) @binding(12) var<storage, read_write> wide_scratch: array<f32>;

// A df64 value per lane: hi + lo, |lo| <= ulp(hi) / 2.
struct D3 { hi: vec3<f32>, lo: vec3<f32> }
// A 3 x 3 df64 matrix by columns.
struct DM3 { c0: D3, c1: D3, c2: D3 }
struct DMotion { w: D3, v: D3 }
struct DForce { n: D3, f: D3 }
struct DInertia { mass: D3, h: D3, rot: DM3 }

fn opaque(x: vec3<f32>) -> vec3<f32> { return x * bitcast<f32>(wide_dims[2]); }

// s + e = a + b exactly.
fn two_sum(a: vec3<f32>, b: vec3<f32>) -> D3 {
    let s = a + b;
    let v = opaque(s) - a;
    let e = (a - opaque(s - v)) + (b - v);
    return D3(s, e);
}

// s + e = a + b exactly, for |a| >= |b|.
fn quick_two_sum(a: vec3<f32>, b: vec3<f32>) -> D3 {
    let s = a + b;
    return D3(s, b - (opaque(s) - a));
}

// hi + lo = a with hi, lo of at most 12 significant bits (their products are exact in f32).
fn split(a: vec3<f32>) -> D3 {
    let t = a * 4097.0;
    let hi = opaque(t) - (t - a);
    return D3(hi, a - hi);
}

// p + e = a b exactly (Dekker).
fn two_prod(a: vec3<f32>, b: vec3<f32>) -> D3 {
    let p = a * b;
    let sa = split(a);
    let sb = split(b);
    let e = ((sa.hi * sb.hi - p) + sa.hi * sb.lo + sa.lo * sb.hi) + sa.lo * sb.lo;
    return D3(p, e);
}

fn dd_add(a: D3, b: D3) -> D3 {
    let s = two_sum(a.hi, b.hi);
    let t = two_sum(a.lo, b.lo);
    let r = quick_two_sum(s.hi, s.lo + t.hi);
    return quick_two_sum(r.hi, r.lo + t.lo);
}

fn dd_neg(a: D3) -> D3 { return D3(-a.hi, -a.lo); }
fn dd_sub(a: D3, b: D3) -> D3 { return dd_add(a, dd_neg(b)); }

fn dd_mul(a: D3, b: D3) -> D3 {
    let p = two_prod(a.hi, b.hi);
    return quick_two_sum(p.hi, p.lo + (a.hi * b.lo + a.lo * b.hi));
}

fn dd_zero() -> D3 { return D3(vec3<f32>(0.0), vec3<f32>(0.0)); }
// Lane i of a, in every lane.
fn dd_lane(a: D3, i: u32) -> D3 { return D3(vec3<f32>(a.hi[i]), vec3<f32>(a.lo[i])); }
fn dd_yzx(a: D3) -> D3 { return D3(a.hi.yzx, a.lo.yzx); }
fn dd_zxy(a: D3) -> D3 { return D3(a.hi.zxy, a.lo.zxy); }
fn dd_scale(a: D3, s: D3) -> D3 { return dd_mul(a, s); }

// a . b in every lane.
fn dd_dot(a: D3, b: D3) -> D3 {
    let p = dd_mul(a, b);
    return dd_add(dd_add(dd_lane(p, 0u), dd_lane(p, 1u)), dd_lane(p, 2u));
}

fn dd_cross(a: D3, b: D3) -> D3 {
    return dd_sub(dd_mul(dd_yzx(a), dd_zxy(b)), dd_mul(dd_zxy(a), dd_yzx(b)));
}

fn dm_apply(m: DM3, x: D3) -> D3 {
    return dd_add(dd_add(dd_mul(m.c0, dd_lane(x, 0u)), dd_mul(m.c1, dd_lane(x, 1u))), dd_mul(m.c2, dd_lane(x, 2u)));
}

fn dm_mul(a: DM3, b: DM3) -> DM3 { return DM3(dm_apply(a, b.c0), dm_apply(a, b.c1), dm_apply(a, b.c2)); }
fn dm_add(a: DM3, b: DM3) -> DM3 { return DM3(dd_add(a.c0, b.c0), dd_add(a.c1, b.c1), dd_add(a.c2, b.c2)); }
fn dm_scale(a: DM3, s: D3) -> DM3 { return DM3(dd_mul(a.c0, s), dd_mul(a.c1, s), dd_mul(a.c2, s)); }

// Row i of m as a vector.
fn dm_row(m: DM3, i: u32) -> D3 {
    return D3(vec3<f32>(m.c0.hi[i], m.c1.hi[i], m.c2.hi[i]), vec3<f32>(m.c0.lo[i], m.c1.lo[i], m.c2.lo[i]));
}

fn dm_transpose(m: DM3) -> DM3 { return DM3(dm_row(m, 0u), dm_row(m, 1u), dm_row(m, 2u)); }

fn dm_identity() -> DM3 {
    return DM3(
        D3(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0)),
        D3(vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0)),
        D3(vec3<f32>(0.0, 0.0, 1.0), vec3<f32>(0.0)),
    );
}

// The cross-product matrix of a: [a]x b = a x b.
fn dm_skew(a: D3) -> DM3 {
    let z = dd_zero();
    let c0 = D3(vec3<f32>(0.0, a.hi.z, -a.hi.y), vec3<f32>(0.0, a.lo.z, -a.lo.y));
    let c1 = D3(vec3<f32>(-a.hi.z, 0.0, a.hi.x), vec3<f32>(-a.lo.z, 0.0, a.lo.x));
    let c2 = D3(vec3<f32>(a.hi.y, -a.hi.x, 0.0), vec3<f32>(a.lo.y, -a.lo.x, 0.0));
    return DM3(c0, c1, c2);
}

fn dm_outer(a: D3, b: D3) -> DM3 {
    return DM3(dd_mul(a, dd_lane(b, 0u)), dd_mul(a, dd_lane(b, 1u)), dd_mul(a, dd_lane(b, 2u)));
}

// Value o of the wide model record, in every lane.
fn wide_at(o: u32) -> D3 { return D3(vec3<f32>(wide_models[2u * o]), vec3<f32>(wide_models[2u * o + 1u])); }

fn wide_vec3(o: u32) -> D3 {
    let a = 2u * o;
    return D3(
        vec3<f32>(wide_models[a], wide_models[a + 2u], wide_models[a + 4u]),
        vec3<f32>(wide_models[a + 1u], wide_models[a + 3u], wide_models[a + 5u]),
    );
}

fn wide_mat3(o: u32) -> DM3 { return DM3(wide_vec3(o), wide_vec3(o + 3u), wide_vec3(o + 6u)); }

fn wide_sym3(o: u32) -> DM3 {
    let xx = wide_at(o);
    let yy = wide_at(o + 1u);
    let zz = wide_at(o + 2u);
    let xy = wide_at(o + 3u);
    let xz = wide_at(o + 4u);
    let yz = wide_at(o + 5u);
    let c0 = D3(vec3<f32>(xx.hi.x, xy.hi.x, xz.hi.x), vec3<f32>(xx.lo.x, xy.lo.x, xz.lo.x));
    let c1 = D3(vec3<f32>(xy.hi.x, yy.hi.x, yz.hi.x), vec3<f32>(xy.lo.x, yy.lo.x, yz.lo.x));
    let c2 = D3(vec3<f32>(xz.hi.x, yz.hi.x, zz.hi.x), vec3<f32>(xz.lo.x, yz.lo.x, zz.lo.x));
    return DM3(c0, c1, c2);
}

// Input pair f of dof j at the knot record `at`, in every lane.
fn knot_in(at: u32, j: u32, f: u32) -> D3 {
    let o = at + j * WIDE_DOF + 2u * f;
    return D3(vec3<f32>(wide_knots[o]), vec3<f32>(wide_knots[o + 1u]));
}

fn dmo_add(a: DMotion, b: DMotion) -> DMotion { return DMotion(dd_add(a.w, b.w), dd_add(a.v, b.v)); }
fn dmo_scale(a: DMotion, s: D3) -> DMotion { return DMotion(dd_mul(a.w, s), dd_mul(a.v, s)); }
fn dfo_add(a: DForce, b: DForce) -> DForce { return DForce(dd_add(a.n, b.n), dd_add(a.f, b.f)); }

// a x m = (w x m.w, w x m.v + v x m.w).
fn dmo_cross(a: DMotion, m: DMotion) -> DMotion {
    return DMotion(dd_cross(a.w, m.w), dd_add(dd_cross(a.w, m.v), dd_cross(a.v, m.w)));
}

// a x* f = (w x f.n + v x f.f, w x f.f).
fn dmo_cross_force(a: DMotion, f: DForce) -> DForce {
    return DForce(dd_add(dd_cross(a.w, f.n), dd_cross(a.v, f.f)), dd_cross(a.w, f.f));
}

fn dmo_dot(m: DMotion, f: DForce) -> D3 { return dd_add(dd_dot(m.w, f.n), dd_dot(m.v, f.f)); }

fn di_zero() -> DInertia { return DInertia(dd_zero(), dd_zero(), DM3(dd_zero(), dd_zero(), dd_zero())); }
fn di_add(a: DInertia, b: DInertia) -> DInertia { return DInertia(dd_add(a.mass, b.mass), dd_add(a.h, b.h), dm_add(a.rot, b.rot)); }

// From mass, centre of mass c and rotational inertia about c (world frame).
fn di_from_com(mass: D3, c: D3, inertia_com: DM3) -> DInertia {
    let d = dd_dot(c, c);
    let cc = dm_outer(c, c);
    let shift = DM3(
        dd_sub(D3(vec3<f32>(d.hi.x, 0.0, 0.0), vec3<f32>(d.lo.x, 0.0, 0.0)), cc.c0),
        dd_sub(D3(vec3<f32>(0.0, d.hi.x, 0.0), vec3<f32>(0.0, d.lo.x, 0.0)), cc.c1),
        dd_sub(D3(vec3<f32>(0.0, 0.0, d.hi.x), vec3<f32>(0.0, 0.0, d.lo.x)), cc.c2),
    );
    return DInertia(mass, dd_mul(c, mass), dm_add(inertia_com, dm_scale(shift, mass)));
}

// I m = (rot w + h x v, m v - h x w).
fn di_apply(i: DInertia, m: DMotion) -> DForce {
    return DForce(dd_add(dm_apply(i.rot, m.w), dd_cross(i.h, m.v)), dd_sub(dd_mul(m.v, i.mass), dd_cross(i.h, m.w)));
}

fn put3(o: u32, x: D3) {
    wide_scratch[o] = x.hi.x;
    wide_scratch[o + 1u] = x.hi.y;
    wide_scratch[o + 2u] = x.hi.z;
    wide_scratch[o + 3u] = x.lo.x;
    wide_scratch[o + 4u] = x.lo.y;
    wide_scratch[o + 5u] = x.lo.z;
}

fn get3(o: u32) -> D3 {
    return D3(
        vec3<f32>(wide_scratch[o], wide_scratch[o + 1u], wide_scratch[o + 2u]),
        vec3<f32>(wide_scratch[o + 3u], wide_scratch[o + 4u], wide_scratch[o + 5u]),
    );
}

fn put_m3(o: u32, m: DM3) { put3(o, m.c0); put3(o + 6u, m.c1); put3(o + 12u, m.c2); }
fn get_m3(o: u32) -> DM3 { return DM3(get3(o), get3(o + 6u), get3(o + 12u)); }
fn put_motion(o: u32, m: DMotion) { put3(o, m.w); put3(o + 6u, m.v); }
fn get_motion(o: u32) -> DMotion { return DMotion(get3(o), get3(o + 6u)); }
fn put_force(o: u32, f: DForce) { put3(o, f.n); put3(o + 6u, f.f); }
fn get_force(o: u32) -> DForce { return DForce(get3(o), get3(o + 6u)); }
fn put_inertia(o: u32, i: DInertia) { put3(o, i.mass); put3(o + 6u, i.h); put_m3(o + 12u, i.rot); }
fn get_inertia(o: u32) -> DInertia { return DInertia(get3(o), get3(o + 6u), get_m3(o + 12u)); }

@compute @workgroup_size(64)
fn knot_forces(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let item = item_index(wid, nwg, lid);
    if item >= wide_dims[3] {
        return;
    }
    let inst = instances[owners[item]];
    let m = inst.model;
    let nv = wide_dims[0];
    let nb = wide_dims[1];
    let kin = item * WIDE_DOF * nv;
    // This item's scratch: body rotations (18 each) and positions (6), then per dof the axis,
    // inertia (lumped, then composite), velocity, acceleration and force.
    let base = item * wide_dims[4];
    let rot_at = base;
    let pos_at = base + 18u * nb;
    let axis_at = base + 24u * nb;
    let inertia_at = axis_at + 12u * nv;
    let vel_at = inertia_at + 30u * nv;
    let acc_at = vel_at + 12u * nv;
    let force_at = acc_at + 12u * nv;

    // Forward kinematics: body poses, world joint axes, lumped inertias.
    for (var j = 0u; j < nv; j++) {
        put_inertia(inertia_at + 30u * j, di_zero());
    }
    for (var b = 0u; b < nb; b++) {
        let bb = body_base(m, b);
        var parent_rot = dm_identity();
        var parent_pos = dd_zero();
        let p = body_parent(b);
        if p != NONE {
            parent_rot = get_m3(rot_at + 18u * p);
            parent_pos = get3(pos_at + 6u * p);
        }
        var rot = dm_mul(parent_rot, wide_mat3(bb));
        var pos = dd_add(parent_pos, dm_apply(parent_rot, wide_vec3(bb + 9u)));
        let first = body_joint_first(b);
        for (var j = first; j < first + body_joint_count(b); j++) {
            let jb = joint_base(m, j);
            let joint_axis = wide_vec3(jb);
            let world_axis = dm_apply(rot, joint_axis);
            if dof_kind(j) == 0u {
                let joint_pos = wide_vec3(jb + 3u);
                let anchor = dd_add(pos, dm_apply(rot, joint_pos));
                put_motion(axis_at + 12u * j, DMotion(world_axis, dd_cross(anchor, world_axis)));
                // Rodrigues: I + K sin + K^2 (1 - cos).
                let k = dm_skew(joint_axis);
                let turn = dm_add(dm_add(dm_identity(), dm_scale(k, knot_in(kin, j, 0u))), dm_scale(dm_mul(k, k), knot_in(kin, j, 1u)));
                rot = dm_mul(rot, turn);
                pos = dd_sub(anchor, dm_apply(rot, joint_pos));
            } else {
                put_motion(axis_at + 12u * j, DMotion(dd_zero(), world_axis));
                pos = dd_add(pos, dd_mul(world_axis, knot_in(kin, j, 0u)));
            }
        }
        put_m3(rot_at + 18u * b, rot);
        put3(pos_at + 6u * b, pos);
        let d = body_dof(b);
        if d != NONE {
            let com = dd_add(pos, dm_apply(rot, wide_vec3(bb + 13u)));
            let inertia_com = dm_mul(dm_mul(rot, wide_sym3(bb + 16u)), dm_transpose(rot));
            let at = inertia_at + 30u * d;
            put_inertia(at, di_add(get_inertia(at), di_from_com(wide_at(bb + 12u), com, inertia_com)));
        }
    }

    // RNEA, gravity entering as the root acceleration (0, -g).
    let root = DMotion(dd_zero(), dd_neg(wide_vec3(m)));
    for (var j = 0u; j < nv; j++) {
        let s = get_motion(axis_at + 12u * j);
        var v_parent = DMotion(dd_zero(), dd_zero());
        var a_parent = root;
        let p = dof_parent(j);
        if p != NONE {
            v_parent = get_motion(vel_at + 12u * p);
            a_parent = get_motion(acc_at + 12u * p);
        }
        let qd = knot_in(kin, j, 2u);
        let qdd = knot_in(kin, j, 3u);
        let vj = dmo_add(v_parent, dmo_scale(s, qd));
        let aj = dmo_add(dmo_add(a_parent, dmo_scale(s, qdd)), dmo_scale(dmo_cross(v_parent, s), qd));
        put_motion(vel_at + 12u * j, vj);
        put_motion(acc_at + 12u * j, aj);
        let inertia = get_inertia(inertia_at + 30u * j);
        put_force(force_at + 12u * j, dfo_add(di_apply(inertia, aj), dmo_cross_force(vj, di_apply(inertia, vj))));
    }
    for (var jj = nv; jj > 0u; jj--) {
        let j = jj - 1u;
        let p = dof_parent(j);
        if p != NONE {
            put_force(force_at + 12u * p, dfo_add(get_force(force_at + 12u * p), get_force(force_at + 12u * j)));
        }
    }
    let out = item * 2u * nv;
    for (var j = 0u; j < nv; j++) {
        let jb = joint_base(m, j);
        var tau = dmo_dot(get_motion(axis_at + 12u * j), get_force(force_at + 12u * j));
        tau = dd_add(tau, dd_mul(wide_at(jb + 7u), knot_in(kin, j, 3u)));
        tau = dd_add(tau, dd_mul(wide_at(jb + 8u), knot_in(kin, j, 2u)));
        tau = dd_add(tau, dd_mul(wide_at(jb + 9u), knot_in(kin, j, 4u)));
        forces[out + 2u * j] = tau.hi.x;
        forces[out + 2u * j + 1u] = tau.lo.x;
    }
}
