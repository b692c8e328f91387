#!/usr/bin/env bash
# Rebalancing benchmark (issue 14): the time loop's wall time of SCENE (default
# bench/mpi/box-mixed.ron; the main job: SCENE=scenarios/dogbone.ron) on 1 rank x 1 thread,
# 1 rank x 2 threads, and 2 ranks x 1 thread without (--rebalance-every 0) and with
# (--rebalance-every 5, the default) rebalancing, in ROUNDS interleaved rounds (default 5: the
# machine's speed drifts within minutes, so each round runs all four within a minute);
# medians, the rebalancing reports of the last round and a check that every history.csv is the
# 1 x 1 file. Needs the feature build: cargo build --release --features mpi. Run from the
# project root.
set -euo pipefail
rounds=${ROUNDS:-5}
scene=${SCENE:-bench/mpi/box-mixed.ron}
bin=target/release/ldpm
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
wall() { python3 -c 'import json,sys; s=json.load(open(sys.argv[1])); print("%.4f" % s["wall_s"])' "$1"; }
median() { python3 -c 'import sys,statistics; v=[float(x) for x in sys.argv[1:]]; print("%.3f (%s)" % (statistics.median(v), ", ".join("%.3f" % x for x in v)))' "$@"; }
declare -A times
configs="1x1 1x2 2x1/r0 2x1/r5"
echo "$scene; load at start: $(uptime)"
for k in $(seq "$rounds"); do
  for config in $configs; do
    rt=${config%/*}; ranks=${rt%x*}; threads=${rt#*x}
    out="$tmp/${config/\//-}-$k"
    if [ "$ranks" = 1 ]; then
      "$bin" --threads "$threads" run "$scene" --out "$out" --summary "$out.json" >/dev/null 2>"$out.err"
    else
      mpirun --oversubscribe -np "$ranks" "$bin" --threads "$threads" run "$scene" --out "$out" --summary "$out.json" --rebalance-every "${config#*/r}" >/dev/null 2>"$out.err"
    fi
    times[$config]="${times[$config]:-} $(wall "$out.json")"
    cmp -s "$tmp/1x1-1/history.csv" "$out/history.csv" || echo "  round $k $config: history differs from 1x1!"
  done
done
for config in $configs; do
  echo "$config: wall s of the time loop, median (rounds): $(median ${times[$config]})"
done
grep -h '^distributed' "$tmp/2x1-r5-$rounds.err" | sed 's/^/  last round, 2x1 r5: /'
grep -h '^distributed: rank 0' "$tmp/2x1-r0-$rounds.err" | sed 's/^/  last round, 2x1 r0: /'
echo "load at end: $(uptime)"
