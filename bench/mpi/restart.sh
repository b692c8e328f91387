#!/usr/bin/env bash
# MPI restart benchmark (issue 14): the 10^5-particle box (bench/mpi/box-1e5.ron) on 2 ranks
# writes a checkpoint after step 5 (--stop-after 5), then restarts from it REPEAT times
# (default 3) to its end (step 20); per restart the elapsed time of the whole job (set-up,
# restore, 15 steps), each rank's peak resident memory, and rank 0's line on the pieces read.
# BINS="a b": several binaries (feature builds: cargo build --release --features mpi), each with
# its own checkpoint, their restarts interleaved (the machine is shared). Run from the project
# root.
set -euo pipefail
repeat=${REPEAT:-3}
scene=${SCENE:-bench/mpi/box-1e5.ron}
bins=${BINS:-target/release/ldpm}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
echo "load at start: $(uptime)"
k=0
for bin in $bins; do
  k=$((k + 1))
  mpirun --oversubscribe -np 2 "$bin" run "$scene" --out "$tmp/ck$k" --stop-after 5 >/dev/null 2>"$tmp/ck$k.err" || true
  echo "binary $k ($bin): main file $(stat -c %s "$tmp/ck$k/checkpoint.ldpmck") B, pieces $(stat -c %s "$tmp/ck$k"/checkpoint.pieces/* | tr '\n' ' ')B"
done
for r in $(seq "$repeat"); do
  k=0
  for bin in $bins; do
    k=$((k + 1))
    out="$tmp/r$k"
    rm -rf "$out"
    cp -r "$tmp/ck$k" "$out"
    s=$(date +%s.%N)
    mpirun --oversubscribe -np 2 /usr/bin/time -f "peak RSS %M kB" "$bin" run "$scene" --out "$out" --restart "$out/checkpoint.ldpmck" >/dev/null 2>"$out.err"
    e=$(date +%s.%N)
    echo "binary $k run $r: $(python3 -c "print('%.2f' % ($e - $s))") s; $(grep -h '^peak RSS' "$out.err" | tr '\n' ' ')$(grep -h 'restart from' "$out.err" || true)"
  done
done
echo "load at end: $(uptime)"
