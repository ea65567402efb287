#!/usr/bin/env bash
# paper5 across three hosts on loopback, plain TCP against QUIC with mutual TLS, ROUNDS rounds
# interleaved (BENCHMARKS.md, "With credentials"). Prints each bench's ticks/s; the JSON reports
# stay in WORK. Usage: scripts/bench-quic-vs-tcp.sh [ROUNDS] [WORK]
set -euo pipefail
cd "$(dirname "$0")/.."
ROUNDS=${1:-5}
WORK=${2:-/tmp/qs-bench-quic}
Q=${QS:-target/release/quadswarm}
CONFIG=$PWD/configs/paper5.toml
rm -rf "$WORK" && mkdir -p "$WORK"
for proto in tcp quic; do
  cat > "$WORK/$proto.toml" <<EOF
[[host]]
name = "ground"

[[host]]
name = "air1"
endpoint = "$proto/127.0.0.1:7451"
roles = ["agent:2", "plant:2", "agent:3", "plant:3"]

[[host]]
name = "air2"
endpoint = "$proto/127.0.0.1:7452"
roles = ["agent:4", "plant:4", "agent:5", "plant:5"]
EOF
done
"$Q" keys "$WORK/quic.toml" -o "$WORK/keys" > /dev/null
one() { # protocol round
  local k1=() k2=() ko=()
  if [ "$1" = quic ]; then
    k1=(--keys "$WORK/keys/air1"); k2=(--keys "$WORK/keys/air2"); ko=(--keys "$WORK/keys/ground")
  fi
  "$Q" host --listen "$1/127.0.0.1:7451" --name air1 --once "${k1[@]}" --dir "$WORK/h1" > /dev/null 2>&1 &
  "$Q" host --listen "$1/127.0.0.1:7452" --name air2 --once "${k2[@]}" --dir "$WORK/h2" > /dev/null 2>&1 &
  sleep 0.5
  "$Q" bench "$CONFIG" --rounds 0 --json --quiet --deploy "$WORK/$1.toml" "${ko[@]}" \
    --out "$WORK/out-$1-$2" > "$WORK/$1-$2.json"
  wait
  python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(sys.argv[2], round(d['ticks_per_s']), 'identical' if d['identical_to_inproc'] else 'DIFFERENT')" \
    "$WORK/$1-$2.json" "$1"
}
for r in $(seq "$ROUNDS"); do
  one tcp "$r"
  one quic "$r"
done
