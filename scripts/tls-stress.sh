#!/usr/bin/env bash
# Runs the TLS link stress reproducer (third_party/tls-stress) N times against the
# published zenoh-link-tls and N times against the vendored, patched one, and counts
# how each run ended: intact, a link failure (FAILED: …), or death by a signal.
#   scripts/tls-stress.sh [N] [SECONDS]   (default 30 runs of 10 s)
set -uo pipefail
n=${1:-30}
seconds=${2:-10}
cd "$(dirname "$0")/.."
cargo build --release --locked --manifest-path third_party/tls-stress/Cargo.toml \
  --target-dir target/tls-stress >/dev/null 2>&1 || { echo "build failed"; exit 2; }
exe=target/tls-stress/release/tls-stress
for variant in published patched; do
  intact=0; failed=0; signalled=0; times=()
  for i in $(seq 1 "$n"); do
    start=$(date +%s.%N)
    out=$("$exe" "$variant" "$seconds" 2>&1); rc=$?
    took=$(echo "$(date +%s.%N) - $start" | bc)
    if [ $rc -eq 0 ]; then intact=$((intact + 1));
    elif [ $rc -gt 128 ]; then signalled=$((signalled + 1)); times+=("$took");
      echo "$variant run $i: signal $((rc - 128)) after ${took} s"
    else failed=$((failed + 1)); times+=("$took");
      [ "$failed" -le 2 ] && echo "$variant run $i: $(echo "$out" | grep -o 'FAILED: .*' | cut -c1-100)"
    fi
  done
  worst=$(printf '%s\n' "${times[@]:-0}" | sort -g | tail -1)
  echo "$variant: $n runs of $seconds s — intact $intact, link failure $failed, signal $signalled (slowest failure ${worst} s)"
done
