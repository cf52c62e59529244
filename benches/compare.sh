#!/usr/bin/env bash
# The whole comparison table of issue #15 in one command, measured in one run on a shipped
# policy: the no_std runtime's act and act + full ε-relevance, the f64 reference model's act
# and relevance, and — when PEERS_PYTHON names a Python with torch, zennit, onnx and
# onnxruntime (benchmark-only, outside the project's set-up) — PyTorch eager act, PyTorch
# gradient × input of all actions (batched), Zennit's ε-LRP of all actions (batched) and ONNX
# Runtime act, all built from the same policy's JSON dump and checked against the runtime's
# actions and relevance first (benches/python/peers.py).
#
# Rounds alternate between the Rust process and the Python one (R P R P …) so that a shared
# machine's drift hits both; each row: µs per call, median (min–max) over the rounds, the
# ratio to the runtime (act rows to runtime act, explanation rows to runtime act + relevance),
# the process's peak RSS, and for the runtime its dense-FLOP rate.
#
# usage: benches/compare.sh [half_cheetah|walker2d] [ROUNDS]      (defaults: half_cheetah, 7)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
policy="${1:-half_cheetah}"
rounds="${2:-7}"
target="${CARGO_TARGET_DIR:-target}"
cargo build --release --quiet -p gnrel-benches --bin compare --bin dims
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
load_before="$(cut -d' ' -f1-3 /proc/loadavg)"
"$target/release/compare" "$policy" 1 1 --dump "$out/check.json" >/dev/null 2>&1
peers=""
if [[ -n "${PEERS_PYTHON:-}" ]] && "$PEERS_PYTHON" -c "import torch, zennit, onnx, onnxruntime" 2>/dev/null; then
  peers="$PEERS_PYTHON"
fi
for r in $(seq "$rounds"); do
  "$target/release/compare" "$policy" 1 4000 2>/dev/null >>"$out/rows.jsonl"
  if [[ -n $peers ]]; then
    "$peers" -W ignore benches/python/peers.py "policies/$policy.json" "$out/check.json" 1 400 2>/dev/null >>"$out/rows.jsonl"
  fi
done
load_after="$(cut -d' ' -f1-3 /proc/loadavg)"
robot=$([[ $policy == half_cheetah ]] && echo half-cheetah || echo walker2d)
dims="$("$target/release/dims" "$robot" 32 2>/dev/null || true)"
python3 - "$out/rows.jsonl" "$policy" "$rounds" "$load_before" "$load_after" "${peers:-}" "$dims" <<'EOF'
import json, statistics, sys
rows_file, policy, rounds, before, after, peers, dims = sys.argv[1:8]
rows, rss, check = {}, {}, None
for line in open(rows_file):
    v = json.loads(line)
    if v.get("check"):
        check = v
        continue
    rows.setdefault(v["row"], []).extend(v["us"])
    rss[v["row"]] = max(rss.get(v["row"], 0), v["rss_kb"])
flop = dict(kv.split("=") for kv in dims.split() if "=" in kv)
med = {k: statistics.median(v) for k, v in rows.items()}
act, rel = med["runtime act"], med["runtime act + relevance (ε, all actions)"]
print(f"policies/{policy}.gnrl, {rounds} interleaved rounds, load average {before} before, {after} after")
print(f"{'':52} {'µs per call: median (min–max)':>32} {'÷ runtime':>10} {'peak RSS':>10}")
for name, v in rows.items():
    explains = any(w in name for w in ("relevance", "gradient", "LRP"))
    base = rel if explains else act
    ratio = med[name] / base
    print(f"{name:52} {med[name]:>12.2f} ({min(v):.2f}–{max(v):.2f}){'':>4} {ratio:>9.2f}× {rss[name] / 1024:>8.1f} MB")
if "act_flop" in flop:
    a_f, r_f = float(flop["act_flop"]), float(flop["relevance_flop"]) + float(flop["act_flop"])
    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?")
    mhz = next((float(l.split(":", 1)[1]) for l in open("/proc/cpuinfo") if l.startswith("cpu MHz")), 0.0)
    print(f"runtime dense FLOP rate: act {a_f / act / 1e3:.2f} GFLOP/s, act + relevance {r_f / rel / 1e3:.2f} GFLOP/s "
          f"on {cpu} at {mhz:.0f} MHz (its peak per core: benches/README.md, \"Host SIMD\")")
if check:
    print(f"peers checked against the runtime: actions to {check['action_max_abs_err']:.1e}, μ to {check['mu_max_abs_err']:.1e}, "
          f"Zennit's relevance to {check['zennit_relevance_max_err_over_max_abs']:.1e} of max |R|")
elif not peers:
    print("Python peers skipped: set PEERS_PYTHON to a Python with torch, zennit, onnx and onnxruntime (see benches/README.md)")
EOF
