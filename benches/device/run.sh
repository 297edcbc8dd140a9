#!/bin/bash
# On a device machine, in one call of under 8 minutes (prebuilt binaries, no cargo, no
# network): what the adapter is, the GPU tests (the kernels held to the CPU engine), the
# GPU-against-CPU benchmark over the sizes given, the ensemble bench (ENSEMBLES members,
# default 1 2 4 8 16 32 64) and the quick study on the GPU, all into one folder, $OUT.
# Prepared here by benches/device/prepare.sh; a call (the device tool's `run`) is, with
# carry ["target/device-bin", ".gl"]:
#   bash benches/device/run.sh 5000 100000 1000000
# Sizes default to 5000 100000 1000000; STUDY_ROTATIONS (default 10) sets the study's
# length (configs/study/quick.toml: alpha 1, 3, 5 x 2 replicas of 1000 particles, with 64
# GPU slots a particle: at alpha 3 a large sphere's row overflows the default 32), 0
# skips it. Each part has its own time limit (TESTS_S, BENCH_S, STUDY_S seconds) so that one
# slow part cannot take the others' time. The Vulkan loader's packages in .gl (the
# device tool's README says how to fetch them) are unpacked first when present.
set -uo pipefail
cd "$(dirname "$0")/../.."
bin=target/device-bin
out=${OUT:-/tmp/device-out}
mkdir -p "$out"
if ls .gl/*.deb >/dev/null 2>&1; then
    for f in .gl/*.deb; do dpkg -x "$f" /; done
    ldconfig
fi
# Where the device tool's README says the NVIDIA Vulkan driver may hide.
icd=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
if [ -z "${VK_DRIVER_FILES:-}" ] && [ -e "$icd" ]; then
    export VK_DRIVER_FILES=$icd
fi

# The tests read configs/ through the path they were built at.
built=$(cat "$bin/built_at")
[ -e "$built" ] || { mkdir -p "$(dirname "$built")" && ln -s "$PWD" "$built"; }
{
    date -u
    nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv 2>&1 || true
    "$bin/wetdem" info
} 2>&1 | tee "$out/info.txt"
tests_s=${TESTS_S:-90}
bench_s=${BENCH_S:-150}
ensemble_s=${ENSEMBLE_S:-100}
study_s=${STUDY_S:-120}
for t in gpu_laws gpu_kernels gpu_closed_form gpu_engine; do
    echo "== $t"
    timeout "$tests_s" "$bin/$t" --nocapture --test-threads 4 2>&1 |
        grep -E "^test |test result|vs CPU|worst|cases on|panicked|assert|10 um|resting|mixed"
done 2>&1 | tee "$out/tests.txt"
sizes=${*:-5000 100000 1000000}
# shellcheck disable=SC2086
timeout "$bench_s" "$bin/gpu_step" $sizes 2>&1 | grep -v XDG_RUNTIME | tee "$out/bench.txt"
# Ensembles: M paper-mm drums of 5000 particles in one engine against M solo runs and the
# CPU engine (the bed prepare.sh settled).
# shellcheck disable=SC2086
BEDS=$bin/beds timeout "$ensemble_s" "$bin/ensemble" ${ENSEMBLES:-1 2 4 8 16 32 64} 2>&1 | grep -v XDG_RUNTIME | tee "$out/ensemble.txt"
rot=${STUDY_ROTATIONS:-10}
if [ "$rot" != 0 ]; then
    printf '[study]\nbase = "quick"\nreplicas = 2\nrotations = %s\n[set]\n"bed.count" = 1000\n"bed.settle_rotations" = 0.5\n[sweep]\n"bed.size_ratio" = [1.0, 3.0, 5.0]\n' \
        "$rot" >"$out/quick-study.toml"
    start=$(date +%s)
    timeout "$study_s" "$bin/wetdem" study "$out/quick-study.toml" --backend gpu --out "$out/study" -q 2>&1 |
        tail -20 | tee "$out/study.txt"
    echo "study: $(($(date +%s) - start)) s wall, exit ${PIPESTATUS[0]}" | tee -a "$out/study.txt"
    # The runs' engines and speeds, from their summaries.
    for s in "$out"/study/*/summary.json; do
        [ -e "$s" ] && python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); print(sys.argv[1].split("/")[-2], d["backend"], d["precision"], d["adapter"], d["wall_seconds"], "s", d["particle_steps_per_second"], "particle-steps/s")' "$s"
    done 2>&1 | tee -a "$out/study.txt"
fi
date -u | tee -a "$out/info.txt"
