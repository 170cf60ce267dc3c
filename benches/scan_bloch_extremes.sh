#!/usr/bin/env bash
# Scan of the Bloch solver over extreme parameters: every (lattice, zeta, rK, rD, Q, direction)
# sweep of log-spaced khat is solved by `grainwave bloch`, and the points whose completeness
# checks fail (the CLI's warning) and the rows with a backward error above 1e-13 are counted.
#
#   cargo build --release && bash benches/scan_bloch_extremes.sh [wide|extreme]
#
# wide (default): zeta 0, 1e-8, 0.01, 0.3, 1, 3; rK and rD 0, 0.1, 1, 10; Q 0.4; five
#   directions; 100 points per sweep (144,000 points).
# extreme: zeta 0.05-100, rK and rD 0-100, Q 0.1, 2/3, 5; three directions; 60 points.
set -euo pipefail
G="$(dirname "$0")/../target/release/grainwave"
grid="${1:-wide}"
if [ "$grid" = wide ]; then
  zetas="0 1e-8 0.01 0.3 1 3"; rks="0 0.1 1 10"; rds="0 0.1 1 10"; qs="0.4"
  dirs="0,0,1 0.3,-0.5,0.8 1,1,0 1,1,1 0.1,0.2,0.97"; n=100
else
  zetas="0.05 1 10 100"; rks="0 0.01 100"; rds="0 0.01 100"; qs="0.1 0.6666666666666666 5"
  dirs="0,0,1 0.3,-0.5,0.8 1,1,1"; n=60
fi
tmp=$(mktemp)
trap 'rm -f "$tmp"' EXIT
points=0; failing=0; loose=0
for lat in fcc bcc sc; do for z in $zetas; do for rk in $rks; do for rd in $rds; do
for q in $qs; do for d in $dirs; do
  err=$("$G" bloch --lattice "$lat" --zeta "$z" --rk "$rk" --rd "$rd" --q "$q" --dir "$d" \
    --khat "0.001:1:$n" --log 2>&1 >"$tmp")
  f=$(echo "$err" | sed -n 's/^warning: \([0-9]*\) point.*/\1/p')
  w=$(awk -F, 'NR > 1 && $8 + 0 > 1e-13 {c++} END {print c + 0}' "$tmp")
  points=$((points + n)); failing=$((failing + ${f:-0})); loose=$((loose + w))
  if [ -n "$f" ] || [ "$w" != 0 ]; then
    echo "$lat zeta $z rK $rk rD $rd Q $q dir $d: ${f:-0} failing points, $w rows with eta > 1e-13"
  fi
done; done; done; done; done; done
echo "$grid grid: $points points, $failing failing their checks, $loose rows with backward error > 1e-13"
