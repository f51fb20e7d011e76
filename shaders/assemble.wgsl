// Kernel `assemble_bands`: the Gauss-Newton bands of every instance from the knot blocks, as a
// gather (WGSL has no float atomics): one invocation per (instance, knot pair p, row r of the
// pair's 2nv rows) writes row r of the diagonal block D_p, row r of the sub-diagonal block
// L_p = H[pair p+1, pair p], and one gradient entry.
//
// Every residual row of knot t is `coef * dtau_t[m, :]` for one joint m (effort, unactuated
// dynamics with its augmented-Lagrangian shift, bounds), so with the host's per-knot weights
// w_m = sum coef^2 and s_m = sum coef * r (formed in f64 from f64 residuals, src/eval/gpu/host.rs)
//
//     H[(ka,i),(kb,j)] = sum_{t : ka, kb in {t-1, t, t+1}} sum_m w_tm dtau_t[m, (ka-t+1) nv + i] dtau_t[m, (kb-t+1) nv + j]
//     g[(ka,i)]        = sum_{t : ka in {t-1, t, t+1}}     sum_m s_tm dtau_t[m, (ka-t+1) nv + i]
//
// with the chain rule of the finite differences (src/eval/cpu.rs):
//
//     dtau_t/dq_{t-1} = -Dv/h + M/h^2,   dtau_t/dq_t = Dq + Dv/h - 2M/h^2,   dtau_t/dq_{t+1} = M/h^2.

// Entry (m, i) of dtau_t/dq_{t-1+o} from the knot blocks at `at`.
fn dtau_window(at: u32, o: u32, m: u32, i: u32, ih: f32, ih2: f32) -> f32 {
    let nv = params.nv;
    let e = m * nv + i;
    let dq = blocks[at + nv + e];
    let dv = blocks[at + nv + nv * nv + e];
    let mm = blocks[at + nv + 2u * nv * nv + e];
    if o == 0u {
        return -dv * ih + mm * ih2;
    } else if o == 1u {
        return dq + dv * ih - 2.0 * mm * ih2;
    }
    return mm * ih2;
}

// One row (knot ka, coordinate i) of H against the 2nv columns of pair `pc`, written with
// column stride 2nv from `dst`. `rows` holds w_tm * dtau entries of this row per (t, m).
fn write_row(inst: Instance, ka: u32, i: u32, pc: u32, dst: u32) {
    let nv = params.nv;
    let bs = 2u * nv;
    let t_max = inst.horizon;
    var rows: array<f32, 3 * NV_MAX>;
    // Knots t whose window holds ka: ka-1..ka+1 within 1..T-1.
    let t_lo = max(select(0u, ka - 1u, ka >= 1u), 1u);
    let t_hi = min(ka + 1u, t_max - 1u);
    for (var t = t_lo; t <= t_hi; t++) {
        let item = inst.knot_base + t - 1u;
        let at = item * params.block_stride;
        for (var m = 0u; m < nv; m++) {
            let w = knots[item * params.knot_stride + 3u * nv + m];
            rows[(t - t_lo) * nv + m] = w * dtau_window(at, ka + 1u - t, m, i, inst.ih, inst.ih2);
        }
    }
    for (var c = 0u; c < bs; c++) {
        let kb = 2u * pc + c / nv;
        let j = c % nv;
        var acc = 0.0;
        // Shared knots: t in [max(ka,kb)-1, min(ka,kb)+1] within [t_lo, t_hi].
        let lo = max(t_lo, select(0u, max(ka, kb) - 1u, max(ka, kb) >= 1u));
        let hi = min(t_hi, min(ka, kb) + 1u);
        for (var t = lo; t <= hi; t++) {
            let at = (inst.knot_base + t - 1u) * params.block_stride;
            for (var m = 0u; m < nv; m++) {
                acc += rows[(t - t_lo) * nv + m] * dtau_window(at, kb + 1u - t, m, j, inst.ih, inst.ih2);
            }
        }
        bands[dst + c * bs] = acc;
    }
}

@compute @workgroup_size(64)
fn assemble_bands(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let item = item_index(wid, nwg, lid);
    if item >= params.row_count {
        return;
    }
    let inst = instances[owners[params.knot_count + item]];
    let nv = params.nv;
    let bs = 2u * nv;
    let local = item - inst.row_base;
    let p = local / bs;
    let r = local % bs;
    let i = r % nv;
    let ka = 2u * p + r / nv;
    let block = bs * bs;
    // Diagonal block D_p, row r.
    write_row(inst, ka, i, p, inst.out_base + p * block + r);
    // Sub-diagonal block L_p: rows of pair p+1 against the columns of pair p.
    if p + 1u < inst.pairs {
        write_row(inst, ka + 2u, i, p, inst.out_base + (inst.pairs + p) * block + r);
    }
    // Gradient entry (ka, i), for real knots, and the sum of its terms' magnitudes (the host's
    // estimate of its rounding error).
    if ka <= inst.horizon {
        var acc = 0.0;
        var magnitude = 0.0;
        let t_lo = max(select(0u, ka - 1u, ka >= 1u), 1u);
        let t_hi = min(ka + 1u, inst.horizon - 1u);
        for (var t = t_lo; t <= t_hi; t++) {
            let kitem = inst.knot_base + t - 1u;
            let at = kitem * params.block_stride;
            for (var m = 0u; m < nv; m++) {
                let s = knots[kitem * params.knot_stride + 4u * nv + m];
                let term = s * dtau_window(at, ka + 1u - t, m, i, inst.ih, inst.ih2);
                acc += term;
                magnitude += abs(term);
            }
        }
        let g_at = inst.out_base + (2u * inst.pairs - 1u) * block;
        bands[g_at + ka * nv + i] = acc;
        bands[g_at + (inst.horizon + 1u) * nv + ka * nv + i] = magnitude;
    }
}
