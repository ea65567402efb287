#!/usr/bin/env bash
# paper5 for 40 s (check window [30, 40] s) in process under link models: verdict and the
# worst window max, one row each. Usage: scripts/links-table.sh
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/release/quadswarm
cargo build --release --quiet
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
row() {
  cp configs/paper5.toml "$dir/l.toml"
  printf '\n[links]\n%b\n' "$1" >> "$dir/l.toml"
  $bin run "$dir/l.toml" --inproc --quiet --outputs none --set duration=40 \
    --set check.settle_time=30 --out "$dir/out" >/dev/null 2>&1 || true
  python3 - "$dir/out/summary.json" "$1" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
w = [u["window_max"] for u in s["uavs"] if u["window_max"] is not None]
print(f"| `{sys.argv[2]}` | {s['outcome']} | {max(w):.4f} |" if w else f"| `{sys.argv[2]}` | {s['outcome']} | - |".replace("\n", "; "))
PY
}
echo "| [links] | verdict | worst window max (m) |"
echo "|---|---|---|"
for l in 'seed = 0' 'delay = 5' 'delay = 20' 'delay = 40' 'delay = 50' 'drop = 0.1' 'drop = 0.3' \
  'delay = { min = 0, max = 20 }\ndrop = 0.1\nleader = { delay = 20 }' \
  'switching = { dwell = [1.0, 10.0] }' 'missing = "drop"\nswitching = { dwell = [1.0, 10.0] }' \
  'missing = "drop"\ndrop = 0.3'; do
  row "$l"
done
