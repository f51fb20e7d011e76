#!/usr/bin/env bash
# GPU checks on a machine with a GPU but without Rust (or network): run the prebuilt GPU test and
# benchmark binaries and the shipped 1024-instance swing-up batch on both backends, print the
# figures and write them to $DIRCOL_DEVICE_OUT/figures.json (default DIR/out), in under 8
# minutes.
#
#   scripts/device-check.sh --build [DIR]   # here, with Rust: build, strip and copy the binaries
#                                           # (and the Vulkan loader, for machines without one)
#                                           # to DIR (default target/device-check)
#   scripts/device-check.sh [DIR]           # there: run them (DIR as above)
#
# Environment for the run: DIRCOL_BENCH_BATCHES (default 1,16,256,4096,65536),
# DIRCOL_BENCH_MODELS (default cartpole,arm7,walker; walker stops at 4096 unless
# DIRCOL_WALKER_65536=1, its f64 bands need ~35 GB of host memory), DIRCOL_BENCH_REPS (3),
# DIRCOL_FORCE_FALLBACK=1 (software adapter), DIRCOL_DEVICE_TIMEOUT (seconds per benchmarked
# model, 110; the tests get 90; each batch solve 30): at most 8 minutes in all with the
# default models (3 × 110 + 90 + 2 × 30 s; the batch solves take seconds on a
# GPU machine).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

if [[ "${1:-}" == "--build" ]]; then
  dir=${2:-target/device-check}
  mkdir -p "$dir/lib"
  executable() { # the executable of the artifact whose target name is $1, from cargo's JSON
    python3 -c '
import json, sys
for line in sys.stdin:
    try: m = json.loads(line)
    except ValueError: continue
    if m.get("reason") == "compiler-artifact" and m.get("executable") and m["target"]["name"] == sys.argv[1]:
        print(m["executable"])' "$1" | tail -1
  }
  test_bin=$(cargo test --release --test gpu --no-run --message-format=json | executable gpu)
  bench_bin=$(cargo bench --bench gpu --no-run --message-format=json | executable gpu)
  [[ -x "$test_bin" && -x "$bench_bin" ]] || { echo "could not locate the built binaries" >&2; exit 1; }
  cargo build --release --bin dircol
  cp "$test_bin" "$dir/gpu-tests"
  cp "$bench_bin" "$dir/gpu-bench"
  cp target/release/dircol "$dir/dircol"
  strip "$dir/gpu-tests" "$dir/gpu-bench" "$dir/dircol" 2>/dev/null || true
  loader=$(ldconfig -p | awk '/libvulkan\.so\.1 / {print $NF; exit}')
  if [[ -n "$loader" ]]; then cp -L "$loader" "$dir/lib/libvulkan.so.1"; fi
  ls -la "$dir" "$dir/lib"
  echo "built; run: scripts/device-check.sh $dir"
  exit 0
fi

dir=${1:-target/device-check}
[[ -x "$dir/gpu-tests" && -x "$dir/gpu-bench" && -x "$dir/dircol" ]] || {
  echo "no binaries in $dir: run 'scripts/device-check.sh --build' on a machine with Rust first" >&2
  exit 1
}
step_timeout=${DIRCOL_DEVICE_TIMEOUT:-110}
export DIRCOL_ROOT="$root" DIRCOL_REQUIRE_GPU=1
# Use the system's Vulkan loader when there is one, else the one copied at build time.
if ! ldconfig -p 2>/dev/null | grep -q 'libvulkan\.so\.1 '; then
  case "$dir" in /*) lib="$dir/lib" ;; *) lib="$root/$dir/lib" ;; esac
  export LD_LIBRARY_PATH="$lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
fi

echo "== machine"
nproc
command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader || echo "no nvidia-smi"
ls /usr/share/vulkan/icd.d /etc/vulkan/icd.d 2>/dev/null || echo "no Vulkan ICD files found"

status=0
echo "== GPU tests (DIRCOL_REQUIRE_GPU=1)"
timeout 90 "$dir/gpu-tests" --test-threads=1 --nocapture 2>&1 | grep -v XDG_RUNTIME_DIR || status=1

echo "== benchmark (knot evaluations per second; times in ms per iteration)"
batches=${DIRCOL_BENCH_BATCHES:-1,16,256,4096,65536}
models=${DIRCOL_BENCH_MODELS:-cartpole,arm7,walker}
for model in ${models//,/ }; do
  b=$batches
  if [[ "$model" == walker && "${DIRCOL_WALKER_65536:-0}" != 1 ]]; then b=${b//,65536/}; fi
  DIRCOL_BENCH_MODELS=$model DIRCOL_BENCH_BATCHES=$b \
    timeout "$step_timeout" "$dir/gpu-bench" 2>&1 | grep -v XDG_RUNTIME_DIR || status=1
done

# The shipped 1024-instance swing-up batch on both backends: the GPU's share of the knot
# evaluations, wall times, and the GPU's costs against the CPU's; one JSON of figures.
echo "== swing-up batch, --backend gpu and cpu"
out=${DIRCOL_DEVICE_OUT:-$dir/out}
mkdir -p "$out"
for backend in gpu cpu; do
  timeout 30 "$dir/dircol" solve examples/cartpole_swingup_batch.toml --backend "$backend" \
    --out "$out/batch_$backend.json" 2>&1 | grep -v XDG_RUNTIME_DIR || status=1
done
if command -v python3 >/dev/null && [[ -f "$out/batch_gpu.json" && -f "$out/batch_cpu.json" ]]; then
  python3 - "$out" <<'PY' || status=1
import json, sys
out = sys.argv[1]
g, c = (json.load(open(f"{out}/batch_{b}.json")) for b in ("gpu", "cpu"))
gi, ci = g["instances"], c["instances"]
e = g["evaluations"]
figures = {
    "instances": len(gi),
    "gpu_share": e["gpu_knots"] / max(1, e["gpu_knots"] + e["cpu_knots"]),
    "evaluations_gpu_backend": e,
    "evaluations_cpu_backend": c["evaluations"],
    "converged_gpu": sum(bool(i["converged"]) for i in gi),
    "max_relative_cost_difference": max(abs(a["cost"] - b["cost"]) / abs(b["cost"]) for a, b in zip(gi, ci)),
    "max_violation_gpu": max(i["constraint_violation"] for i in gi),
    "backend_gpu": g.get("backend"),
    "wall_s": {"gpu": g.get("wall_seconds"), "cpu": c.get("wall_seconds")},
}
json.dump(figures, open(f"{out}/figures.json", "w"), indent=1)
print(json.dumps(figures, indent=1))
PY
fi
exit $status
