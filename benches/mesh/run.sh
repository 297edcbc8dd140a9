#!/bin/sh
# The cost of a drum from a mesh against the built-in drum (issue 38, part 3; BENCHMARKS.md
# "Drums from meshes"): configs/lifter-drum.toml's bed (3000 spheres of 1-2 mm, wetted)
# for 0.3 settling and 1 measured rotation in the same 40 mm x 24 mm drum, built in
# (48 facets), as its STL (192 triangles), as finer STLs of the same cylinder (500 facets x
# 10 rings, 2000 x 25: 11 000 and 104 000 triangles) and with four 4 mm lifters. On a quiet
# machine; prints each run's particle-steps a second (2 threads) and its ratio to the
# built-in drum's, and the phases' shares.
# With --gpu, the same on the GPU engine (any adapter; 0.2 settling and 0.3 rotations).
#   benches/mesh/run.sh [--gpu] [WETDEM]
set -e
root=$(cd "$(dirname "$0")/../.." && pwd)
backend="--backend cpu --set numerics.threads=2"
span="--set bed.settle_rotations=0.3 --set time.rotations=1"
if [ "$1" = "--gpu" ]; then
  backend="--backend gpu"
  span="--set bed.settle_rotations=0.2 --set time.rotations=0.3"
  shift
fi
wetdem=${1:-$root/target/release/wetdem}
work=$(mktemp -d /tmp/wetdem-mesh-bench.XXXXXX)
mkdir -p "$work/meshes"
gen="$root/configs/meshes/lifter-drum.py"
python3 "$gen" --height 0 "$work/meshes/stl-48.stl"
python3 "$gen" --height 0 --facets 500 --rings 10 "$work/meshes/stl-11k.stl"
python3 "$gen" --height 0 --facets 2000 --rings 25 "$work/meshes/stl-104k.stl"
cp "$root/configs/meshes/lifters-4mm.stl" "$work/meshes/lifters.stl"
sed 's|^mesh = .*|diameter = 0.04\nlength = 0.024\nfacets = 48|' "$root/configs/lifter-drum.toml" > "$work/built-in.toml"
for m in stl-48 stl-11k stl-104k lifters; do
  sed "s|^mesh = .*|mesh = \"meshes/$m.stl\"|" "$root/configs/lifter-drum.toml" > "$work/$m.toml"
done
base=""
printf '%-10s %12s %8s  %s\n' drum "p-steps/s" ratio "phases"
for s in built-in stl-48 stl-11k stl-104k lifters; do
  out=$("$wetdem" run "$work/$s.toml" --out "$work/run-$s" $span $backend \
        --set output.vtk=false --set output.state_every=0 2>&1)
  rate=$(echo "$out" | sed -n 's/.*(\([0-9.e+]*\) particle-steps\/s).*/\1/p' | tail -1)
  phases=$(echo "$out" | sed -n 's/.*time by phase: //p' | tail -1)
  [ -z "$base" ] && base=$rate
  ratio=$(python3 -c "print(f'{$rate / $base:.3f}')")
  printf '%-10s %12s %8s  %s\n' "$s" "$rate" "$ratio" "$phases"
done
rm -rf "$work"
