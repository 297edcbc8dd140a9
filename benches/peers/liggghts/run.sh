#!/usr/bin/env bash
# Side by side, same machine, same run: LIGGGHTS 3.8 (Debian package, installed here when
# missing) and wetdem's CPU engine on the dry drum of configs/bench/dry-5k.toml, for 5000
# and 50 000 particles on 1 and 2 cores. Prints particle-steps per second of each (the
# timed loop only: LIGGGHTS's "Loop time" of the second run, wetdem's wall_seconds) and
# the ratio. Usage: run.sh [--wet | --hertz] [N...]   (default: 5000 50000; with --wet or
# --hertz: 5000)
# With WETDEM_BEFORE=/path/to/an/older/wetdem, that binary runs the same scenes right after
# the current one, for a before/after ratio in the same run.
#
# --wet: every particle wet on both sides, LIGGGHTS with cohesion easo/capillary/viscous
# (pair.wet says how its model differs), wetdem with docs/model.md's bridges (bed.granule +
# bed.free_wet = N, liquid_content 0.09); both codes settle dry and wet the bed for the
# timed 5000 steps.
#
# --hertz: both codes under Hertz-Mindlin with restitution damping and epsd2 rolling
# friction (in.hertz, configs/bench/hertz-5k.toml: E 5 MPa, nu 0.3, e 0.5, mu 0.5, mu_r
# 0.1), and each code's dynamic angle of repose (angle.py: the bed's principal axis over
# ten frames of the timed run, mean and standard deviation) beside its rate.
#
# Same particles (monodisperse 10 um, density 3500), stiffness-equivalent contact
# (LIGGGHTS hooke/stiffness with absolute damping: kn 100, kt 28.57 N/m, gamma_n = gamma_t
# = 4.12e-6 N s/m), friction 0.5, dt 1e-7 s, a 64-facet drum (same STL geometry as
# wetdem's facets, end caps turning with it), L = D/3, 20 % fill, Fr 0.5. Differences: the
# beds are poured differently (LIGGGHTS insert/pack in a cylinder, wetdem random
# sequential addition in the whole drum), so the states differ after the same settling;
# LIGGGHTS's mesh walls handle edges its own way.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../../.." && pwd)
wet=0
hertz=0
if [ "${1:-}" = "--wet" ]; then wet=1; shift; fi
if [ "${1:-}" = "--hertz" ]; then hertz=1; shift; fi
sizes=("$@")
if [ ${#sizes[@]} -eq 0 ]; then
    if [ $wet = 1 ] || [ $hertz = 1 ]; then sizes=(5000); else sizes=(5000 50000); fi
fi
scene="$root/configs/bench/$( [ $hertz = 1 ] && echo hertz-5k || echo dry-5k).toml"
input=$( [ $hertz = 1 ] && echo in.hertz || echo in.drum)

if ! command -v liggghts >/dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq && apt-get install -y -qq liggghts >/dev/null
fi
command -v mpirun >/dev/null || { echo "mpirun missing (package mpi-default-bin)"; exit 1; }
cargo build --release --quiet --manifest-path "$root/Cargo.toml"
wetdem="$root/target/release/wetdem"
work=$(mktemp -d)
before="${WETDEM_BEFORE:-}"
if [ $hertz = 1 ]; then
    echo "| particles | settle steps | timed steps | cores | LIGGGHTS 3.8 | wetdem CPU | wetdem / LIGGGHTS | angle of repose LIGGGHTS | wetdem |"
    echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"
elif [ -n "$before" ]; then
    echo "| particles | settle steps | timed steps | cores | LIGGGHTS 3.8 | wetdem CPU | wetdem / LIGGGHTS | wetdem before | before / LIGGGHTS |"
    echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"
else
    echo "| particles | settle steps | timed steps | cores | LIGGGHTS 3.8 | wetdem CPU | wetdem / LIGGGHTS |"
    echo "| --- | --- | --- | --- | --- | --- | --- |"
fi
# wetdem ($1 the binary, $2 the output name) on size n's drum with `cores` threads; prints
# its particle-steps per second.
run_wetdem() {
    "$1" run "$scene" -q --force --threads "$cores" --out "$dir/$2.$cores" \
        --set bed.count="$n" --set drum.diameter="$D" --set drum.length="$L" --set drum.facets=64 \
        --set bed.settle_rotations="$ROT" --set time.steps="$STEPS" "${wetsets[@]}" > /dev/null
    python3 -c "import json; print(json.load(open('$dir/$2.$cores/summary.json'))['particle_steps_per_second'])"
}
for n in "${sizes[@]}"; do
    read -r D L PERIOD SETTLE STEPS ROT < <(python3 - "$n" "$wet" <<'PY'
import math, sys
n = int(sys.argv[1]); wet = sys.argv[2] == "1"; d = 1e-5
vol = n * math.pi / 6 * d**3 / 0.6 / 0.2          # drum volume for a 20 % fill
D = (12 * vol / math.pi) ** (1 / 3)                 # pi D^2/4 * D/3 = vol
omega = math.sqrt(2 * 9.81 * 0.5 / D)
period = 2 * math.pi / omega
settle, steps = (125000, 20000) if n <= 10000 else (20000, 2000)
if wet:
    steps = 5000
print(D, D / 3, period, settle, steps, settle * 1e-7 / period)
PY
)
    dir="$work/$n"; mkdir -p "$dir"; cp "$here/$input" "$here/pair.dry" "$here/pair.wet" "$dir/"
    python3 "$here/drum_stl.py" "$D" "$L" 64 > "$dir/drum.stl"
    vars=(-var N "$n" -var R "$(python3 -c "print(0.53*$D)")" -var H "$(python3 -c "print($L/2+1e-5)")"
          -var RI "$(python3 -c "print(0.45*$D)")" -var HI "$(python3 -c "print($L/2-7.5e-6)")"
          -var PERIOD "$PERIOD" -var SETTLE "$SETTLE" -var STEPS "$STEPS" -var PAIR "pair.$( [ $wet = 1 ] && echo wet || echo dry)")
    wetsets=()
    [ $wet = 1 ] && wetsets=(--set bed.granule=100 --set bed.free_wet=$((n - 100)))
    [ $hertz = 1 ] && wetsets=(--set output.state_every=2000)
    for cores in 1 2; do
        rm -f "$dir"/frame.*.dump
        (cd "$dir" && mpirun --allow-run-as-root --oversubscribe -np "$cores" liggghts -in "$input" "${vars[@]}" > "log.$cores" 2>&1)
        lig=$(grep "^Loop time" "$dir/log.$cores" | tail -1 | awk -v n="$n" -v s="$STEPS" '{print n * s / $4}')
        wd=$(run_wetdem "$wetdem" wetdem)
        if [ $hertz = 1 ]; then
            read -r la ls lf < <(python3 "$here/angle.py" "$dir"/frame.*.dump)
            frames=$(ls "$dir/wetdem.$cores"/state_*.csv | grep -v state_0.csv)
            read -r wa ws wf < <(python3 "$here/angle.py" $frames)
            python3 -c "print(f'| $n | $SETTLE | $STEPS | $cores | {$lig:.3e} | {$wd:.3e} | {$wd/$lig:.2f} | $la +- $ls deg ($lf frames) | $wa +- $ws deg ($wf frames) |')"
        elif [ -n "$before" ]; then
            wb=$(run_wetdem "$before" before)
            python3 -c "print(f'| $n | $SETTLE | $STEPS | $cores | {$lig:.3e} | {$wd:.3e} | {$wd/$lig:.2f} | {$wb:.3e} | {$wb/$lig:.2f} |')"
        else
            python3 -c "print(f'| $n | $SETTLE | $STEPS | $cores | {$lig:.3e} | {$wd:.3e} | {$wd/$lig:.2f} |')"
        fi
    done
done
echo "(logs in $work)"
