#!/usr/bin/env bash
# Runs N secured launches (mutual TLS + access control) of two-arm-carry and counts
# how each ended: finished, tripped (the cell stopped itself: a control outcome), or a
# process that died of a signal (an abort: what Zenoh's unpatched TLS link did).
#   scripts/secure-launches.sh [N] [SIM]   (default 50, target/release/sim)
set -uo pipefail
n=${1:-50}
sim=${2:-target/release/sim}
out=$(mktemp -d /tmp/coop-secure-launches.XXXX)
finished=0; tripped=0; aborted=0; failed=0
for i in $(seq 1 "$n"); do
  dir="$out/run-$i"
  "$sim" launch config/scenarios/two-arm-carry.toml --secure --duration 3 --no-record \
    --quiet --out "$dir" >"$dir.txt" 2>&1
  rc=$?
  if grep -qE "signal|SIGABRT|SIGSEGV|memory allocation of|double free|corrupted" "$dir.txt" "$dir"/logs/*.log 2>/dev/null; then
    aborted=$((aborted + 1)); echo "run $i: a process died of a signal"
    grep -hE "signal|SIGABRT|SIGSEGV|memory allocation of|double free|corrupted" "$dir.txt" "$dir"/logs/*.log | head -2
  elif [ $rc -eq 0 ]; then
    finished=$((finished + 1))
  elif grep -q "tripped" "$dir.txt"; then
    tripped=$((tripped + 1))
  else
    failed=$((failed + 1)); echo "run $i: failed (rc $rc)"; tail -3 "$dir.txt"
  fi
done
echo "secured launches: $n — finished $finished, tripped $tripped, aborted $aborted, other failures $failed ($sim)"
rm -rf "$out"
[ "$aborted" -eq 0 ]
