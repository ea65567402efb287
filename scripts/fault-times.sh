#!/usr/bin/env bash
# Measures how fast each fault of a process run is reported (README, "Faults"): from the
# fault's own log line (the process carries out the injected fault itself) to the
# orchestrator's `error:` line, and to its exit; then the orchestrator killed and Ctrl-C.
# Usage: scripts/fault-times.sh [path/to/quadswarm]   (default: target/release/quadswarm)
set -uo pipefail
cd "$(dirname "$0")/.."
Q=${1:-target/release/quadswarm}
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
short() { sed -e "s/^duration = 120.0/duration = $1/" -e "s/^settle_time = .*/settle_time = $2/" configs/paper5.toml; }
short 3.0 1.5 > "$W/short.toml"
short 2000.0 1000.0 > "$W/long.toml"
now() { date +%s.%N; }
for f in kill:agent:3@500 kill:plant:2@800 kill:leader@300 stop:agent:3@500 stop:plant:2@800 \
         hang:plant:2@800 fail:agent:2@300; do
  case "$f" in *leader*) p=leader ;; *) p=$(echo "$f" | cut -d: -f2)-$(echo "$f" | cut -d: -f3 | cut -d@ -f1) ;; esac
  for rep in 1 2 3; do
    out="$W/$f-$rep"
    "$Q" run --quiet --out "$out" "$W/short.toml" --inject "$f" \
      2> >(while IFS= read -r l; do case "$l" in error:*) now > "$out.head" ;; esac; done) >/dev/null
    code=$?
    end=$(now)
    sleep 0.2
    fault=$(date -d "$(grep -m1 'injected fault' "$out/logs/$p.log" | cut -d' ' -f1)" +%s.%N)
    echo "$f: exit $code, reported after $(echo "$(cat "$out.head") - $fault" | bc) s, exited after $(echo "$end - $fault" | bc) s"
  done
done
for rep in 1 2 3; do
  "$Q" run --quiet --out "$W/k$rep" "$W/long.toml" >/dev/null 2>&1 &
  pid=$!
  sleep 2
  kill -9 $pid
  t=$(now)
  while pgrep -P $pid >/dev/null || pgrep -f -- "--config $W/k$rep/" >/dev/null; do sleep 0.002; done
  echo "orchestrator SIGKILL: its children gone after $(echo "$(now) - $t" | bc) s"
  wait $pid 2>/dev/null
done
"$Q" clean | head -3
for mode in "" --inproc; do
  for rep in 1 2 3; do
    "$Q" run --quiet $mode --out "$W/i$rep$mode" "$W/long.toml" >/dev/null 2>&1 &
    pid=$!
    sleep 2
    kill -INT $pid
    t=$(now)
    wait $pid
    echo "Ctrl-C ${mode:-(processes)}: exit $? after $(echo "$(now) - $t" | bc) s"
  done
done
