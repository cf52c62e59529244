#!/usr/bin/env bash
# Training throughput side by side, alternating A B A B … so that a shared machine's drift hits
# both: `gnrel train` (one gradient step per environment step, batch 256) with the GN actor and
# with the MLP actor, and — when a Python with torch and stable-baselines3 is given in
# SB3_PYTHON (installed outside the project's set-up) — Stable-Baselines3's SAC (MLP 256x256,
# PyTorch CPU) on the same task, and the same SAC update in PyTorch (benches/python).
#
# usage: benches/train_sps.sh [ROUNDS] [STEPS]      (defaults 3 rounds of 3,000 steps)
#        BASE_GNREL=/path/to/an/older/gnrel adds that build's GN run on 2 threads to every round
#        (a baseline build side by side with this one)
#        ROBOT=go1 measures MuJoCo Menagerie's Go1 instead of HalfCheetah: gnrel on
#        examples/robots/menagerie/go1.toml, SB3 on gymnasium's tutorial Go1 (Ant-v5 with the
#        Go1 scene, step for step the same task); the PyTorch update rounds are HalfCheetah's only
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
rounds="${1:-3}"
steps="${2:-3000}"
starts=1000
cargo build --release --quiet --bin gnrel -p gnrel --bin sac_update -p gnrel-benches
task=(--env half-cheetah)
sb3=(HalfCheetah-v5)
if [ "${ROBOT:-}" = go1 ]; then
  task=(--robot examples/robots/menagerie/go1.toml)
  sb3=(Go1 "${GNREL_MENAGERIE_DIR:-$root/.mujoco/menagerie}/unitree_go1/scene.xml")
fi
out="$(mktemp -d)"
sps() { # median charts/SPS after learning starts of a run directory
  python3 -c "import json,sys; v=sorted(json.loads(l)['charts/SPS'] for l in open(sys.argv[1]) if 'charts/SPS' in l and json.loads(l)['step'] > $starts + 250); print(f'{v[len(v)//2]:.1f}')" "$1/curve.jsonl"
}
runs=("./target/release/gnrel gn 1" "./target/release/gnrel gn 2" "./target/release/gnrel mlp 2")
[ -n "${BASE_GNREL:-}" ] && runs+=("$BASE_GNREL gn 2")
for r in $(seq "$rounds"); do
  for k in "${!runs[@]}"; do
    set -- ${runs[$k]}
    "$1" "${task[@]}" train --arch "$2" --width 32 --threads "$3" --steps "$steps" --learning-starts "$starts" \
      --eval-every 0 --final-eval-episodes 1 --checkpoint-every 0 --log-every 250 --out "$out/$k-$r" >/dev/null 2>&1
    echo "round $r $1 train --arch $2 --threads $3: $(sps "$out/$k-$r") env steps/s"
  done
  if [ -n "${SB3_PYTHON:-}" ]; then
    for t in 1 2; do echo "round $r $("$SB3_PYTHON" benches/python/sb3_sps.py "${sb3[0]}" "$steps" "$starts" "$t" "${sb3[@]:1}" 2>/dev/null)"; done
    [ "${ROBOT:-}" = go1 ] && continue
    "$SB3_PYTHON" benches/python/torch_sac_update.py policies/half_cheetah.json --rounds 3 --updates 10 | sed "s/^/round $r /"
    ./target/release/sac_update half-cheetah 3 10 0,1,2,3,6,7 2>/dev/null | sed "s/^/round $r /"
  fi
done
rm -rf "$out"
