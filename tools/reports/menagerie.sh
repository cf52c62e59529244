#!/usr/bin/env bash
# Every command on MuJoCo Menagerie robots nobody wrote a robot file for: for each scene given
# (`DIR/FILE` under .mujoco/menagerie/), a minimal robot file — locomotion, the first body as
# the trunk, no keyframe, 50-step episodes — then graph, trace, a 300-step train, export,
# explain, faults, detect, calibrate (table and detector) and demo with the first actuator
# locked at step 10. Prints each command's exit status; the products go to a temporary
# directory. Run after scripts/setup.sh and `cargo build --release`:
#
#   tools/reports/menagerie.sh boston_dynamics_spot/scene.xml unitree_g1/scene.xml
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
g=target/release/gnrel
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
for scene in "$@"; do
  name="$(echo "$scene" | tr '/.' '__')"
  d="$work/$name"
  mkdir -p "$d"
  trunk="$(.venv/bin/python -c "import mujoco; print(mujoco.MjModel.from_xml_path('.mujoco/menagerie/$scene').body(1).name)")"
  f="$d/robot.toml"
  cat > "$f" <<TOML
format = "gnrel-robot/1"
[robot]
name = "Unseen-$name"
mjcf = "menagerie:$scene"
[task]
template = "locomotion"
frame_skip = 10
episode_steps = 50
forward_reward = { weight = 1.0, velocity_of = "body:$trunk" }
ctrl_cost = { weight = 0.0 }
reset_noise = { scale = 0.01, qpos = "uniform", qvel = "uniform" }
[observation]
exclude_qpos = 0
TOML
  echo "== $scene: $($g --robot "$f" graph 2>&1 | head -1)"
  status() {
    local what=$1
    shift
    if "$@" > "$d/out" 2> "$d/err"; then echo "   0 $what"; else echo "   $? $what: $(tail -1 "$d/err")"; fi
  }
  actuator="$($g --robot "$f" graph | sed -n '/^action map/{n;p;q}' | awk '{print $2}')"
  status graph $g --robot "$f" graph
  status trace $g --robot "$f" trace --policy random --steps 30
  status train $g --robot "$f" train --arch gn --width 8 --critic-hidden 32,32 --batch-size 32 --learning-starts 100 \
    --buffer-size 2000 --eval-every 0 --final-eval-episodes 1 --log-every 100 --steps 300 --seed 1 --out "$d/run"
  status export $g export "$d/run" --out "$d/p.gnrl"
  status explain $g --robot "$f" explain --policy "$d/p.gnrl" --episodes 1 --out "$d/explain"
  status faults $g --robot "$f" faults --policy "$d/p.gnrl" --episodes 1 --out "$d/faults"
  status detect $g --robot "$f" detect --policy "$d/p.gnrl" --episodes 1 --shifts none --out "$d/detect"
  status calibrate $g --robot "$f" calibrate --policy "$d/p.gnrl" --table "$d/faults/faults.json" --detector --out "$d/t.gnrl"
  status demo $g --robot "$f" demo --policy "$d/t.gnrl" --steps 50 --fault "actuator:$actuator:locked@10" --heatmap "$d/h.png"
done
