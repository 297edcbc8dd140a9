#!/bin/bash
# Before a session's device call (the device tool, docs/gpu.md): builds here what
# benches/device/run.sh runs there, since the device machine has no network and no
# cargo. Writes stripped release binaries of the GPU tests, the gpu_step and ensemble
# benches and wetdem into target/device-bin (name it in the call's `carry`), with the path the tests
# were built at (they find configs/ through it).
set -euo pipefail
cd "$(dirname "$0")/../.."
out=target/device-bin
rm -rf "$out" && mkdir -p "$out"
cargo build --release --quiet
cp target/release/wetdem "$out/"
exes() { python3 -c 'import json,sys
for l in sys.stdin:
    m = json.loads(l)
    if m.get("reason") == "compiler-artifact" and m.get("executable"):
        print(m["target"]["name"], m["executable"])'; }
{
    cargo test --release --no-run --message-format=json 2>/dev/null
    cargo bench --bench gpu_step --no-run --message-format=json 2>/dev/null
    cargo bench --bench ensemble --no-run --message-format=json 2>/dev/null
} | exes | while read -r name exe; do
    case "$name" in
        gpu_* | ensemble) cp "$exe" "$out/$name" ;;
    esac
done
strip "$out"/*
# The ensemble bench's settled paper-mm bed, so that the device machine need not settle it.
BEDS=$out/beds STEPS=20 "$out/ensemble" 1 >/dev/null 2>&1 || echo "note: the ensemble bench did not run here (no adapter?)"
pwd > "$out/built_at"
du -sh "$out"
