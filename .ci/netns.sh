#!/usr/bin/env bash
# Three network namespaces, one per host of the cross-host tests, joined by veth pairs to a
# bridge in the root namespace: qs-ground 10.77.0.1, qs-air1 10.77.0.2, qs-air2 10.77.0.3
# (/24). `up` creates them (removing leftovers first), `down` removes them. Needs root and
# iproute2. The tests cut a host's link with `ip link set qsv-<host> down` (the root side).
set -euo pipefail
HOSTS=(ground air1 air2)
down() {
  for h in "${HOSTS[@]}"; do
    ip netns del "qs-$h" 2>/dev/null || true
    ip link del "qsv-$h" 2>/dev/null || true
  done
  ip link del qsbr0 2>/dev/null || true
}
up() {
  down
  ip link add qsbr0 type bridge
  ip link set qsbr0 up
  local i=1
  for h in "${HOSTS[@]}"; do
    ip netns add "qs-$h"
    ip link add "qsv-$h" type veth peer name eth0 netns "qs-$h"
    ip link set "qsv-$h" master qsbr0 up
    ip -n "qs-$h" addr add "10.77.0.$i/24" dev eth0
    ip -n "qs-$h" link set eth0 up
    ip -n "qs-$h" link set lo up
    i=$((i + 1))
  done
}
case "${1:-}" in
  up) up ;;
  down) down ;;
  *) echo "usage: $0 up|down" >&2; exit 2 ;;
esac
