// Kernel `knot_blocks`: one invocation per (instance, knot t in 1..T-1). Forward kinematics,
// RNEA and the analytic derivative blocks of src/dynamics (kinematics.rs, rnea.rs,
// derivatives.rs: the formulas are in derivatives.rs' module doc), in f32:
//
//     blocks[item] = tau (nv), dtau/dq, dtau/dv, M (nv x nv row-major, d[j nv + k] = dtau_j/dx_k)
//
// at (q_t, v_t, a_t) read from `knots` (the differences v, a were formed in f64 on the host).

// Rotation by `angle` about the unit `axis` (Rodrigues; equals glam's from_axis_angle).
fn axis_angle(axis: vec3<f32>, angle: f32) -> mat3x3<f32> {
    let k = skew(axis);
    let eye = mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
    return eye + k * sin(angle) + (k * k) * (1.0 - cos(angle));
}

fn model_mat3(o: u32) -> mat3x3<f32> {
    return mat3x3<f32>(vec3_at(o), vec3_at(o + 3u), vec3_at(o + 6u));
}

fn sym3(o: u32) -> mat3x3<f32> {
    let xx = models[o];
    let yy = models[o + 1u];
    let zz = models[o + 2u];
    let xy = models[o + 3u];
    let xz = models[o + 4u];
    let yz = models[o + 5u];
    return mat3x3<f32>(vec3<f32>(xx, xy, xz), vec3<f32>(xy, yy, yz), vec3<f32>(xz, yz, zz));
}

@compute @workgroup_size(64)
fn knot_blocks(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let item = item_index(wid, nwg, lid);
    if item >= params.knot_count {
        return;
    }
    let inst = instances[owners[item]];
    let m = inst.model;
    let nv = params.nv;
    let nb = params.nb;
    let kin = item * params.knot_stride;
    let out = item * params.block_stride;

    // Forward kinematics (kinematics.rs): body poses, world joint axes, lumped inertias.
    var body_rot: array<mat3x3<f32>, NB_MAX>;
    var body_pos: array<vec3<f32>, NB_MAX>;
    var axis: array<Motion, NV_MAX>;
    var inertia: array<Inertia, NV_MAX>;
    for (var j = 0u; j < nv; j++) {
        inertia[j] = i_zero();
    }
    for (var b = 0u; b < nb; b++) {
        let bb = body_base(m, b);
        var parent_rot = mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
        var parent_pos = vec3<f32>(0.0);
        let p = body_parent(b);
        if p != NONE {
            parent_rot = body_rot[p];
            parent_pos = body_pos[p];
        }
        var rot = parent_rot * model_mat3(bb);
        var pos = parent_pos + parent_rot * vec3_at(bb + 9u);
        let first = body_joint_first(b);
        for (var j = first; j < first + body_joint_count(b); j++) {
            let jb = joint_base(m, j);
            let joint_axis = vec3_at(jb);
            let world_axis = rot * joint_axis;
            let angle = knots[kin + j] - models[jb + 6u];
            if dof_kind(j) == 0u {
                let joint_pos = vec3_at(jb + 3u);
                let anchor = pos + rot * joint_pos;
                axis[j] = Motion(world_axis, cross(anchor, world_axis));
                rot = rot * axis_angle(joint_axis, angle);
                pos = anchor - rot * joint_pos;
            } else {
                axis[j] = Motion(vec3<f32>(0.0), world_axis);
                pos += world_axis * angle;
            }
        }
        body_rot[b] = rot;
        body_pos[b] = pos;
        let d = body_dof(b);
        if d != NONE {
            let com = pos + rot * vec3_at(bb + 13u);
            let inertia_com = rot * sym3(bb + 16u) * transpose(rot);
            inertia[d] = i_add(inertia[d], i_from_com(models[bb + 12u], com, inertia_com));
        }
    }

    // RNEA passes (rnea.rs), gravity entering as the root acceleration (0, -g).
    let root = Motion(vec3<f32>(0.0), -vec3_at(m));
    var vel: array<Motion, NV_MAX>;
    var acc: array<Motion, NV_MAX>;
    var force: array<Force, NV_MAX>;
    var nu_q: array<Motion, NV_MAX>;
    var alpha_q: array<Motion, NV_MAX>;
    var bilinear: array<Bilinear, NV_MAX>;
    for (var j = 0u; j < nv; j++) {
        let s = axis[j];
        var v_parent = Motion(vec3<f32>(0.0), vec3<f32>(0.0));
        var a_parent = root;
        let p = dof_parent(j);
        if p != NONE {
            v_parent = vel[p];
            a_parent = acc[p];
        }
        let qd = knots[kin + nv + j];
        let qdd = knots[kin + 2u * nv + j];
        let vj = m_add(v_parent, m_scale(s, qd));
        let aj = m_add(m_add(a_parent, m_scale(s, qdd)), m_scale(m_cross(v_parent, s), qd));
        vel[j] = vj;
        acc[j] = aj;
        force[j] = f_add(i_apply(inertia[j], aj), m_cross_force(vj, i_apply(inertia[j], vj)));
        // Derivative seeds (derivatives.rs): nu_k = v_parent x S_k, alpha_k = a_parent x S_k - nu_k x v_parent.
        let nu = m_cross(v_parent, s);
        nu_q[j] = nu;
        alpha_q[j] = m_add(m_cross(a_parent, s), m_scale(m_cross(nu, v_parent), -1.0));
        bilinear[j] = i_velocity_derivative(inertia[j], vj);
    }
    // Subtree sums: forces, composite inertias (in place of the lumped ones), bilinear terms.
    for (var jj = nv; jj > 0u; jj--) {
        let j = jj - 1u;
        let p = dof_parent(j);
        if p != NONE {
            force[p] = f_add(force[p], force[j]);
            inertia[p] = i_add(inertia[p], inertia[j]);
            bilinear[p] = b_add(bilinear[p], bilinear[j]);
        }
    }

    let tau_at = out;
    let dq_at = out + nv;
    let dv_at = dq_at + nv * nv;
    let mm_at = dv_at + nv * nv;
    for (var e = 0u; e < nv * nv; e++) {
        blocks[dq_at + e] = 0.0;
        blocks[dv_at + e] = 0.0;
        blocks[mm_at + e] = 0.0;
    }
    for (var j = 0u; j < nv; j++) {
        let jb = joint_base(m, j);
        let armature = models[jb + 7u];
        let damping = models[jb + 8u];
        let stiffness = models[jb + 9u];
        let qj = knots[kin + j];
        let vj = knots[kin + nv + j];
        let aj = knots[kin + 2u * nv + j];
        let s = axis[j];
        let ic = inertia[j];
        let bc = bilinear[j];
        blocks[tau_at + j] = m_dot(s, force[j]) + armature * aj + damping * vj + stiffness * (qj - models[jb + 10u]);
        // Row j, columns k = j and its ancestors: u = Ic_j S_j, w = Bc_j^T S_j.
        let u = i_apply(ic, s);
        let w = b_apply_transpose(bc, s);
        blocks[mm_at + j * nv + j] = m_dot(s, u) + armature;
        var k = j;
        loop {
            blocks[dq_at + j * nv + k] = m_dot(alpha_q[k], u) + m_dot(nu_q[k], w);
            blocks[dv_at + j * nv + k] = m_dot(axis[k], w) + 2.0 * m_dot(nu_q[k], u);
            if k != j {
                let mjk = m_dot(axis[k], u);
                blocks[mm_at + j * nv + k] = mjk;
                blocks[mm_at + k * nv + j] = mjk;
            }
            k = dof_parent(k);
            if k == NONE {
                break;
            }
        }
        // Column j, rows k strictly above j.
        let g = f_add(f_add(m_cross_force(s, force[j]), i_apply(ic, alpha_q[j])), b_apply(bc, nu_q[j]));
        let e = f_add(b_apply(bc, s), f_scale(i_apply(ic, nu_q[j]), 2.0));
        k = dof_parent(j);
        loop {
            if k == NONE {
                break;
            }
            blocks[dq_at + k * nv + j] = m_dot(axis[k], g);
            blocks[dv_at + k * nv + j] = m_dot(axis[k], e);
            k = dof_parent(k);
        }
        blocks[dq_at + j * nv + j] += stiffness;
        blocks[dv_at + j * nv + j] += damping;
    }
}
