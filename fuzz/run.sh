#!/usr/bin/env bash
# Runs one fuzz target for a fixed budget: fuzz/run.sh <scene_text|pose> <seconds>
#
# Seeds fuzz/corpus/<target>/ (not committed) from the committed seeds
# (fuzz/seeds/<target>/), the inputs earlier runs found
# (fuzz/regressions/<target>/) and, for scene_text, every shipped scene
# (server/scenes/*.toml), then runs libFuzzer at nice 19 on one process for
# <seconds>. A crash, hang (> 10 s) or out-of-memory (> 2 GiB) input is
# written to fuzz/artifacts/<target>/; copy it to fuzz/regressions/<target>/
# so that tests/tests/fuzz_regressions.rs replays it. Needs the nightly
# toolchain and `cargo install cargo-fuzz`; FUZZ_TARGET_DIR sets the
# build's target dir (default fuzz/target).
set -euo pipefail
target=${1:?usage: fuzz/run.sh <scene_text|pose> <seconds>}
seconds=${2:?usage: fuzz/run.sh <scene_text|pose> <seconds>}
fuzz=$(cd "$(dirname "$0")" && pwd)
repo=$(dirname "$fuzz")
corpus=$fuzz/corpus/$target
artifacts=$fuzz/artifacts/$target
mkdir -p "$corpus" "$artifacts"
for dir in "$fuzz/seeds/$target" "$fuzz/regressions/$target"; do
    [ -d "$dir" ] && cp -n "$dir"/* "$corpus"/ 2>/dev/null || true
done
extra=()
if [ "$target" = scene_text ]; then
    cp -n "$repo"/server/scenes/*.toml "$corpus"/
    # A dictionary of the shipped scenes' keys, sections and marker, so
    # that mutations write words the schema knows.
    dict=$artifacts/scene.dict
    {
        grep -ohE '^\s*\[+[a-z_.]+\]+' "$repo"/server/scenes/*.toml | tr -d ' '
        grep -ohE '^\s*[a-z_]+\s*=' "$repo"/server/scenes/*.toml | tr -d ' ='
        grep -ohE '"[a-z_+-]+"' "$repo"/server/scenes/*.toml | tr -d '"'
        printf '%s\n' '#--set' true false nan inf -inf 1e300 -1 0
    } | sort -u | sed 's/\\/\\\\/g; s/"/\\"/g; s/.*/"&"/' > "$dict"
    extra+=(-dict="$dict")
fi
cd "$fuzz"
exec nice -n 19 cargo +nightly fuzz run --sanitizer none --debug-assertions \
    --target-dir "${FUZZ_TARGET_DIR:-$fuzz/target}" "$target" "$corpus" -- \
    -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=16384 \
    -print_final_stats=1 -artifact_prefix="$artifacts/" "${extra[@]}"
