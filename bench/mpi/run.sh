#!/usr/bin/env bash
# MPI benchmark (issue 14): time per step of the 10^5-particle LDPM box (bench/mpi/box-1e5.ron,
# 20 CD steps of DamageLattice on 6.7e6 facets) on 1 rank x 1 thread, 1 rank x 2 threads and
# 2 ranks x 1 thread (and CONFIGS="1x1 2x1" for a subset; REBALANCE=N passes --rebalance-every N to the
# distributed runs, 0 for none, unset for the default); median of REPEAT runs (default 3) of the time loop's wall time (the
# summary's wall_s, mesh generation and set-up excluded) and rank 0's CPU time in it (cpu_s: on
# a machine shared with other work the wall time of 2 ranks waits for CPU), with the load.
# LDPM_DIST_REPLICATED=1: the distributed runs advance every particle on every rank (the path
# before owner-computes), for comparison. Needs the
# feature build: cargo build --release --features mpi (BIN=path: another binary). Run from the project root.
set -euo pipefail
repeat=${REPEAT:-3}
scene=${SCENE:-bench/mpi/box-1e5.ron}
bin=${BIN:-target/release/ldpm}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
per_step() { python3 -c 'import json,sys; s=json.load(open(sys.argv[1])); print(s[sys.argv[2]]/s["steps"])' "$1" "$2"; }
median() { python3 -c 'import sys,statistics; v=[float(x) for x in sys.argv[1:]]; print("%.4f (%s)" % (statistics.median(v), ", ".join("%.4f" % x for x in v)))' "$@"; }
echo "load at start: $(uptime)"
for config in ${CONFIGS:-1x1 1x2 2x1}; do
  ranks=${config%x*}; threads=${config#*x}
  times=(); cpus=()
  for k in $(seq "$repeat"); do
    out="$tmp/$config-$k"
    # /usr/bin/time -f: each process's peak resident memory (every rank holds the whole model).
    if [ "$ranks" = 1 ]; then
      /usr/bin/time -f "peak RSS %M kB" "$bin" --threads "$threads" run "$scene" --out "$out" --summary "$out.json" >/dev/null 2>"$out.err"
    else
      mpirun --oversubscribe ${LDPM_DIST_REPLICATED:+-x LDPM_DIST_REPLICATED} -np "$ranks" /usr/bin/time -f "peak RSS %M kB" "$bin" --threads "$threads" run "$scene" --out "$out" --summary "$out.json" ${REBALANCE:+--rebalance-every "$REBALANCE"} >/dev/null 2>"$out.err"
      grep '^distributed' "$out.err" | sed "s/^/  run $k: /"
    fi
    if [ "$k" = 1 ]; then grep '^peak RSS' "$out.err" | sed "s/^/  run $k: /" || true; fi
    times+=("$(per_step "$out.json" wall_s)"); cpus+=("$(per_step "$out.json" cpu_s)")
    cmp -s "$tmp/1x1-1/history.csv" "$out/history.csv" || echo "  run $k: history differs from 1x1!"
  done
  echo "$ranks rank(s) x $threads thread(s): wall s per step, median (runs): $(median "${times[@]}"); CPU s per step of rank 0: $(median "${cpus[@]}")"
done
echo "load at end: $(uptime)"
