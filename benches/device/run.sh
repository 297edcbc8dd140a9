#!/bin/bash
# On a device machine, in one call: what the adapter is, the GPU tests (the kernels
# held to the CPU engine), and the GPU-against-CPU benchmark, into $OUT. Prepared here
# by benches/device/prepare.sh; a call (the device tool's `run`) is, with carry
# ["target/device-bin", ".gl"]:
#   bash benches/device/run.sh 5000 50000 200000 1000000
# The Vulkan loader's packages in .gl (the device tool's README says how to fetch them)
# are unpacked first when present. Sizes default to 5000 50000 200000 1000000.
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
for t in gpu_laws gpu_kernels gpu_closed_form gpu_engine; do
    echo "== $t"
    "$bin/$t" --nocapture --test-threads 4 2>&1 | grep -E "^test |test result|vs CPU|worst|cases on|panicked|assert"
done 2>&1 | tee "$out/tests.txt"
sizes=${*:-5000 50000 200000 1000000}
# shellcheck disable=SC2086
"$bin/gpu_step" $sizes 2>&1 | grep -v XDG_RUNTIME | tee "$out/bench.txt"
