#!/usr/bin/env bash
# How fast the CPU engine's step could be with its pair law, or its walls, for free: the
# ceiling that issue 14's targets are held against (BENCHMARKS.md, "The ceiling").
# Builds the cpu_step bench with law-and-walls.patch applied, in a temporary git worktree
# (the checkout stays as it is), then runs ROUNDS alternations of, on each scene:
#   plain     the step as it is
#   WD_NOLAW  the pair law left out (its output zero; the list, the scan and the gather
#             as they are); over a few thousand steps the bed barely moves, so the dry
#             and paper-mm beds keep their pairs (the all-wet bed does not: it collapses)
#   WD_LAW2   the law computed twice, the first result thrown away: its marginal cost
#             (a lower bound, as the two copies overlap in the processor)
#   WD_WALL2  the walls computed twice, likewise
# Usage: run.sh [ROUNDS] [STEPS] [SCENE...]   (default: 3 2000 dry-5k paper-mm all-wet)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
rounds=${1:-3}
steps=${2:-2000}
shift $(($# < 2 ? $# : 2))
scenes=("$@")
[ ${#scenes[@]} -gt 0 ] || scenes=(dry-5k paper-mm all-wet)

tree=$(mktemp -d)
trap 'git -C "$root" worktree remove --force "$tree" >/dev/null 2>&1 || true' EXIT
git -C "$root" worktree add --detach --quiet "$tree" HEAD
git -C "$tree" apply "$here/law-and-walls.patch"
export CARGO_TARGET_DIR="$root/target/probes"
bin=$(cargo bench --manifest-path "$tree/Cargo.toml" --bench cpu_step --no-run --message-format=json 2>/dev/null |
    python3 -c 'import json,sys
for l in sys.stdin:
    m = json.loads(l)
    if m.get("reason") == "compiler-artifact" and m.get("executable") and "cpu_step" in m["target"]["name"]:
        print(m["executable"])')
[ -x "$bin" ] || { echo "the probe build failed (cargo bench --bench cpu_step in $tree)"; exit 1; }
cd "$root" # the settled beds are kept in target/cpu_step-beds/

echo "| round | scene | probe | particle-steps/s | drift | lists | bonds | pairs | gather (walls) |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"
for r in $(seq "$rounds"); do
    for s in "${scenes[@]}"; do
        for p in plain WD_NOLAW WD_LAW2 WD_WALL2; do
            line=$(env "$p=1" "$bin" "$s" --threads 1 --steps "$steps" | grep '^| [a-z]' | grep -v '^| scene' | tail -1)
            # the bench's columns: scene, particles, threads, particle-steps/s, builds, then ns
            echo "$line" | awk -F'|' -v r="$r" -v s="$s" -v p="$p" \
                '{printf "| %s | %s | %s |%s|%s|%s|%s|%s|%s|\n", r, s, p, $5, $7, $8, $9, $10, $11}'
        done
    done
done
