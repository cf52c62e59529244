#!/usr/bin/env bash
# The attacks of the hardening issue, one case each, against a built gnrel: prints a Markdown
# row per case — the attack, the exit status, and what was left on disk (the output directory's
# listing, or a planted file's state). Every case must exit 0 or 2, never 1 or 101, never hang.
# usage: tools/reports/attacks.sh [GNREL]      (default ./target/release/gnrel; run from the root)
set -uo pipefail
g="${1:-./target/release/gnrel}"
t="$(mktemp -d)"
trap 'rm -rf "$t"' EXIT
hc=policies/half_cheetah.gnrl
row() { # CASE EXPECT LEFT -- command...
  local case="$1" left="$2"; shift 3
  local code
  timeout 120 "$@" >"$t/out" 2>"$t/err"; code=$?
  local said; said="$(tr '\n' ' ' <"$t/err" | sed 's/MuJoCo warning: [^:]*: [^:]*model //; s/|/\\|/g' | cut -c1-150)"
  printf '| %s | %s | %s | %s |\n' "$case" "$code" "$(eval "$left" 2>&1 | tr '\n' ' ' | cut -c1-90)" "$said"
}
echo "| attack | exit | left on disk | what gnrel said |"
echo "|---|---|---|---|"
# A planted commit journal naming a file outside the directory.
mkdir -p "$t/o1"; echo keep >"$t/victim"; printf '%s\n%s\n' "$t/victim" "$t/o1/moved" >"$t/o1/.tmp-99999-gnrel-commit"
row "planted commit journal (a dead process's, naming a file outside)" "ls -A $t/o1; cat $t/victim" -- "$g" explain --policy "$hc" --episodes 1 --out "$t/o1"
# A lock that is a symlink to a file of the user's.
mkdir -p "$t/o2"; echo precious >"$t/precious"; ln -s "$t/precious" "$t/o2/.lock"
row ".lock a symlink to a user's file" "cat $t/precious" -- "$g" explain --policy "$hc" --episodes 1 --out "$t/o2"
# MJCF control ranges that are not numbers.
for v in nan inf 1e308; do
  sed "s/ctrlrange=\"-1 1\"/ctrlrange=\"-1 $v\"/" examples/robots/crawler/crawler.xml >"$t/c-$v.xml"
  sed "s#mjcf = \"crawler.xml\"#mjcf = \"$t/c-$v.xml\"#" examples/robots/crawler/crawler.toml >"$t/c-$v.toml"
  row "MJCF ctrlrange -1 $v, trace --policy random" "ls $t/o3-$v 2>&1" -- "$g" --robot "$t/c-$v.toml" trace --policy random --steps 5 --out "$t/o3-$v"
done
# An include that is a FIFO.
mkfifo "$t/fifo.xml"; sed 's#<worldbody>#<include file="'"$t"'/fifo.xml"/><worldbody>#' examples/robots/crawler/crawler.xml >"$t/c-fifo.xml"
sed "s#mjcf = \"crawler.xml\"#mjcf = \"$t/c-fifo.xml\"#" examples/robots/crawler/crawler.toml >"$t/c-fifo.toml"
row "an <include> naming a FIFO" "true" -- "$g" --robot "$t/c-fifo.toml" graph
# Two writers of one output file.
"$g" trace --policy "$hc" --steps 3000 --out "$t/one.jsonl" >/dev/null 2>&1 &
sleep 0.5
row "a second trace --out into the file a first is writing" "true" -- "$g" trace --policy "$hc" --steps 10 --out "$t/one.jsonl" --force
wait
row "(after the first finished: its lines)" "wc -l <$t/one.jsonl" -- true
# The input blob's manifest as an output.
cp "$hc" "$t/b.gnrl"; cp policies/half_cheetah.manifest.json "$t/b.manifest.json" 2>/dev/null || echo '{}' >"$t/b.manifest.json"
row "export B.gnrl --weights f16 --json B.manifest.json --force" "sha256sum <$t/b.manifest.json | cut -c1-16" -- "$g" export "$t/b.gnrl" --weights f16 --out "$t/c.gnrl" --json "$t/b.manifest.json" --force
# --force over a device node.
row "--force over /dev/null" "ls -l /dev/null | cut -c1-10" -- "$g" trace --policy "$hc" --steps 5 --out /dev/null --force
# Bad flags after nothing is made.
row "faults --threads 0" "ls -A $t/o4 2>&1" -- "$g" faults --policy "$hc" --threads 0 --out "$t/o4"
row "detect --kappa nan" "ls -A $t/o5 2>&1" -- "$g" detect --policy "$hc" --kappa nan --refit --out "$t/o5"
row "detect --refit --cap 0" "ls -A $t/o6 2>&1" -- "$g" detect --policy "$hc" --refit --cap 0 --out "$t/o6"
row "detect --kappa 3 without --refit on a profiled blob" "ls -A $t/o7 2>&1" -- "$g" detect --policy "$hc" --kappa 3 --out "$t/o7"
# Over-long arrays and physically wrong MJCF.
sed 's/open = \[-0.3, 0.5\]/open = [-0.3, 0.5, 0.7]/' examples/robots/crawler/crawler.toml >"$t/long.toml"
sed -i "s#mjcf = \"crawler.xml\"#mjcf = \"$PWD/examples/robots/crawler/crawler.xml\"#" "$t/long.toml"
row "robot file with a three-value range" "true" -- "$g" --robot "$t/long.toml" graph
for ts in 0 -0.01; do
  sed "s/timestep=\"0.01\"/timestep=\"$ts\"/" examples/robots/crawler/crawler.xml >"$t/ts$ts.xml"
  sed "s#mjcf = \"crawler.xml\"#mjcf = \"$t/ts$ts.xml\"#" examples/robots/crawler/crawler.toml >"$t/ts$ts.toml"
  row "MJCF timestep=$ts" "true" -- "$g" --robot "$t/ts$ts.toml" trace --policy random --steps 5
done
sed 's/gear="40" joint="fl_hip"/gear="nan" joint="fl_hip"/' examples/robots/crawler/crawler.xml >"$t/gear.xml"
sed "s#mjcf = \"crawler.xml\"#mjcf = \"$t/gear.xml\"#" examples/robots/crawler/crawler.toml >"$t/gear.toml"
row "MJCF gear NaN" "true" -- "$g" --robot "$t/gear.toml" trace --policy random --steps 5
# Degenerate sweeps as tables (the shipped HalfCheetah's sweep, doctored).
untabled=results/runs/half-cheetah-gn/policy.gnrl
"$g" faults --policy "$untabled" --episodes 1 --thesis-modes --out "$t/sweep" >/dev/null 2>&1
sweep="$t/sweep/faults.json"
python3 -c "import json,sys; d=json.load(open('$sweep')); d['random']['return_mean']=d['nominal']['return_mean']; json.dump(d,open('$t/flat.json','w'))"
python3 -c "import json,sys; d=json.load(open('$sweep')); d['faults']=[]; json.dump(d,open('$t/none.json','w'))"
for f in flat none; do
  row "calibrate --table: its own sweep doctored to $f" "ls $t/t-$f.gnrl 2>&1" -- "$g" calibrate --policy "$untabled" --table "$t/$f.json" --out "$t/t-$f.gnrl"
done
row "faults --onset 18446744073709551615" "ls -A $t/o8 2>&1" -- "$g" faults --policy "$hc" --onset 18446744073709551615 --out "$t/o8"
row "demo --heatmap x.jpg" "ls $t/x.jpg 2>&1" -- "$g" demo --policy "$hc" --steps 50 --heatmap "$t/x.jpg"
# An edited MJCF under an unchanged robot file: the model digest (blob format 6).
mkdir -p "$t/crawler"; cp examples/robots/crawler/crawler.toml examples/robots/crawler/crawler.xml "$t/crawler/"
"$g" --robot "$t/crawler/crawler.toml" train --width 8 --critic-hidden 16,16 --batch-size 16 --eval-every 0 --final-eval-episodes 1 \
  --learning-starts 100 --steps 200 --out "$t/run" >/dev/null 2>&1
sed -i 's/<motor gear="40" joint="fl_hip"/<motor gear="400" joint="fl_hip"/' "$t/crawler/crawler.xml"
row "a format 6 blob run on its MJCF with a hip gear × 10 (eval)" "true" -- "$g" --robot "$t/crawler/crawler.toml" eval --policy "$t/run/policy.gnrl" --episodes 1
row "train --resume of that run on the edited MJCF" "true" -- "$g" --robot "$t/crawler/crawler.toml" train --width 8 --critic-hidden 16,16 --batch-size 16 --eval-every 0 --final-eval-episodes 1 --learning-starts 100 --steps 300 --out "$t/run" --resume
