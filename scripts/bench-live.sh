#!/bin/bash
# The live view's cost: paper5 over processes, --outputs none, unpaced (--realtime 10000),
# with and without --live (no viewer), interleaved.
Q=${QUADSWARM:-target/release/quadswarm}
for i in 1 2 3; do
  for mode in plain live; do
    rm -rf /tmp/bl-$mode
    extra=""; [ $mode = live ] && extra="--live 127.0.0.1:8790"
    s=$(date +%s.%N)
    $Q run --quiet --outputs none --realtime 10000 $extra --out /tmp/bl-$mode configs/paper5.toml >/dev/null 2>&1
    echo "$mode $(echo "$(date +%s.%N) - $s" | bc)"
  done
done
