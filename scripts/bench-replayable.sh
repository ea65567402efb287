#!/usr/bin/env bash
# What `run --replayable` costs: wall time and replay.mcap's size, over processes and in
# process, on paper5 (120 s, 5 UAVs) and on a generated 40-UAV ring (30 s), interleaved runs
# without and with it
# (`--outputs none` for both, so only replay.mcap differs), then the time to replay one agent
# from tick 0 and from a late keyframe. Usage: scripts/bench-replayable.sh [ROUNDS]
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-2}
bin=target/release/quadswarm
cargo build --release --quiet
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
$bin new --uavs 40 --graph ring --duration 30 --seed 1 --name ring40 -o "$dir/ring40.toml" --force >/dev/null
wall() { python3 -c 'import json,sys; print(round(json.load(open(sys.argv[1]))["wall_time_s"], 2))' "$1/summary.json"; }
for config in configs/paper5.toml "$dir/ring40.toml"; do
  name=$(basename "$config" .toml)
  for runtime in processes inproc; do
    for r in $(seq "$rounds"); do
      for mode in plain replayable; do
        out="$dir/$name-$runtime-$mode-$r"
        extra=()
        [ "$mode" = replayable ] && extra+=(--replayable)
        [ "$runtime" = inproc ] && extra+=(--inproc)
        $bin run "$config" --quiet --outputs none "${extra[@]}" --out "$out" >/dev/null || true
        size=$( [ -f "$out/replay.mcap" ] && stat -c %s "$out/replay.mcap" || echo 0)
        echo "$name $runtime $mode round $r: wall $(wall "$out") s, replay.mcap $size bytes"
      done
    done
  done
  last="$dir/$name-processes-replayable-$rounds"
  ticks=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["ticks_run"])' "$last/summary.json")
  $bin replay "$last" agent:3
  $bin replay "$last" agent:3 --from-tick $((ticks - 1000)) --to-tick $((ticks - 1000))
done
