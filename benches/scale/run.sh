#!/bin/sh
# Big beds (issue 37, part 3; BENCHMARKS.md "Big beds"): the dry drum of
# configs/bench/dry-50k.toml (10 um spheres, L = D/3, Fr 0.5) with its diameter from a 20 %
# fill, at 1e4, 1e5 and 1e6 particles. For each: the pour's time (`wetdem check`, which
# pours), the CPU run's peak memory (/usr/bin/time) and particle-steps a second on 2 threads
# over 1000 steps of the freshly poured bed (a gas at 12 % solid: few contacts, so the
# rates are the engine's per-particle floor, not a dense bed's), the estimate's memory, and
# what `wetdem check --backend gpu` says the GPU engine (f32) needs against the adapter.
# On a quiet machine.
#   benches/scale/run.sh [WETDEM]
set -e
root=$(cd "$(dirname "$0")/../.." && pwd)
wetdem=${1:-$root/target/release/wetdem}
work=$(mktemp -d /tmp/wetdem-scale.XXXXXX)
sed -e 's/^diameter = .*/aspect = 0.3333333333333333/' -e '/^length = /d' -e 's/^seed = 1/seed = 1\nfill = 0.2/' \
    "$root/configs/bench/dry-50k.toml" > "$work/scale.toml"
printf '| particles | drum D (m) | pour (s) | poured bed: particle-steps/s | peak memory (MiB) | GPU f32 (check --backend gpu) |\n'
printf '| --- | --- | --- | --- | --- | --- |\n'
for n in 10000 100000 1000000; do
  t0=$(date +%s.%N)
  d=$("$wetdem" check "$work/scale.toml" --set bed.count=$n | sed -n 's/.*drum D \([0-9.e+-]*\) m.*/\1/p')
  pour=$(python3 -c "print(f'{$(date +%s.%N) - $t0:.1f}')")
  gpu=$("$wetdem" check "$work/scale.toml" --set bed.count=$n --backend gpu 2>&1 | sed -n 's/^ *f32: //p')
  set -- $(/usr/bin/time -f 'rss %M' "$wetdem" run "$work/scale.toml" --out "$work/run-$n" --set bed.count=$n \
      --set bed.settle_rotations=0 --set time.steps=1000 --set numerics.threads=2 2>&1 \
      | sed -n 's/.*(\([0-9.e+]*\) particle-steps\/s).*/\1/p; s/^rss \([0-9]*\)/\1/p' | tr '\n' ' ')
  printf '| %s | %s | %s | %s | %s | %s |\n' $n "$d" "$pour" "$1" "$(($2 / 1024))" "$gpu"
  rm -rf "$work/run-$n"
done
rm -rf "$work"
