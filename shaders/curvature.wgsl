// Kernel `knot_curvature`: the Newton curvature of the dynamics rows, one invocation per
// (knot item b of the chunk's first `params.curvature_base` items, column c in 0..2nv):
//
//     curvature[b][r][c] = sum_j W_j d(B_r)_j / dx_c,   W_j = s_j (the knot record's weights)
//
// for the rows r = (q, v, a) x nv of tau's (q, v, a) Hessian (B_q = dtau/dq, B_v = dtau/dv,
// B_a = M) and the columns x_c = q_k (c = k < nv) or v_k (c = nv + k, rows v only: the (v, q)
// and (a, q) rows come from the q columns by symmetry, and a enters tau linearly). The host
// laid out, after the chunk's knot items, 3nv perturbed items per knot item b at
// `curvature_base + 3nv b`: q_t + eps_k e_k (k), q_t - eps_k e_k (nv + k) and v_t + d_k e_k
// (2nv + k), which kernel `knot_blocks` evaluated with the rest. So the q columns are central
// differences of the analytic blocks (error ~eps^2 + 6e-8 / eps), and the v columns are exact
// up to rounding (dtau/dv is linear in v), as src/eval/cpu/curvature.rs does in f64. The host
// symmetrizes, maps the Hessian to the knot window and adds it to the bands.
//
// Layout of `curvature`: per knot item, 3nv rows of 2nv columns, row-major.

@group(0) @binding(13) var<storage, read_write> curvature: array<f32>;

// Entry (j, i) of part p (0 dtau/dq, 1 dtau/dv, 2 M) of the blocks of `item`.
fn block_entry(item: u32, p: u32, j: u32, i: u32) -> f32 {
    let nv = params.nv;
    return blocks[item * params.block_stride + nv + p * nv * nv + j * nv + i];
}

@compute @workgroup_size(64)
fn knot_curvature(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let item = item_index(wid, nwg, lid);
    let nv = params.nv;
    let width = 2u * nv;
    if item >= params.curvature_base * width {
        return;
    }
    let b = item / width;
    let c = item % width;
    let ks = params.knot_stride;
    let w_at = b * ks + 4u * nv;
    let extra = params.curvature_base + 3u * nv * b;
    let out = b * 3u * nv * width + c;
    if c < nv {
        let plus = extra + c;
        let minus = extra + nv + c;
        let inverse = 1.0 / (knots[plus * ks + c] - knots[minus * ks + c]);
        for (var p = 0u; p < 3u; p++) {
            for (var i = 0u; i < nv; i++) {
                var acc = 0.0;
                for (var j = 0u; j < nv; j++) {
                    acc += knots[w_at + j] * (block_entry(plus, p, j, i) - block_entry(minus, p, j, i));
                }
                curvature[out + (p * nv + i) * width] = acc * inverse;
            }
        }
    } else {
        let k = c - nv;
        let moved = extra + 2u * nv + k;
        let inverse = 1.0 / (knots[moved * ks + nv + k] - knots[b * ks + nv + k]);
        for (var i = 0u; i < nv; i++) {
            var acc = 0.0;
            for (var j = 0u; j < nv; j++) {
                acc += knots[w_at + j] * (block_entry(moved, 1u, j, i) - block_entry(b, 1u, j, i));
            }
            curvature[out + i * width] = 0.0;
            curvature[out + (nv + i) * width] = acc * inverse;
            curvature[out + (2u * nv + i) * width] = 0.0;
        }
    }
}
