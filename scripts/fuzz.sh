#!/usr/bin/env bash
# Fuzz every target for SECONDS each (default 60), one per core at a time, with libFuzzer through
# cargo-fuzz (docs/fuzzing.md). Corpora grow in fuzz/corpus/TARGET (the checked-in seeds are the start),
# crashes land in fuzz/artifacts/TARGET and fail the run. Needs cargo-fuzz (`cargo install
# cargo-fuzz --locked`); the nightly toolchain if there is one, else stable with RUSTC_BOOTSTRAP
# (cargo-fuzz passes -Z flags).
#   scripts/fuzz.sh            # 60 s per target
#   scripts/fuzz.sh 600 mcap   # one target for 10 minutes
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-60}
shift || true
if rustup run nightly rustc --version >/dev/null 2>&1; then
    toolchain=(+nightly)
else
    toolchain=()
    export RUSTC_BOOTSTRAP=1
fi
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    mapfile -t targets < <(cargo "${toolchain[@]}" fuzz list)
fi
# Debug assertions on (overflow checks), ASan, release optimisation: cargo-fuzz's defaults.
cargo "${toolchain[@]}" fuzz build
# One target per core at a time (FUZZ_JOBS to change it): each still fuzzes for SECONDS of its own
# core, and the CI's nine targets take half the wall time they took one after the other.
jobs=${FUZZ_JOBS:-$(nproc)}
logs=$(mktemp -d)
fuzz_one() { # fuzz_one TARGET: its verdict line in $logs/TARGET.out, its exit status in .rc
    local t=$1 work start runs
    mkdir -p "fuzz/corpus/$t" "fuzz/artifacts/$t"
    work=$(mktemp -d)
    start=$(date +%s)
    # New inputs go to a scratch corpus: the checked-in seeds stay small.
    # The built binary itself: `cargo fuzz run` would rebuild whenever a source changed meanwhile.
    if ! ASAN_OPTIONS=detect_odr_violation=0:detect_leaks=0 "fuzz/target/x86_64-unknown-linux-gnu/release/$t" "$work" "fuzz/corpus/$t" \
        -max_total_time="$secs" -timeout=10 -rss_limit_mb=4096 -max_len=65536 -print_final_stats=1 \
        -artifact_prefix="fuzz/artifacts/$t/" >"$work.log" 2>&1; then
        { grep -E "panicked|ERROR: |SUMMARY|Test unit written" "$work.log" | head -8 || tail -40 "$work.log"
          echo "fuzz $t: FAILED (crash input in fuzz/artifacts/$t)"; } > "$logs/$t.out"
        rm -rf "$work" "$work.log"
        echo 1 > "$logs/$t.rc"
        return
    fi
    runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$work.log" | tail -1)
    echo "fuzz $t: ${runs:-?} inputs in $(( $(date +%s) - start )) s, no crash (corpus $(ls "$work" | wc -l) new)" > "$logs/$t.out"
    rm -rf "$work" "$work.log"
    echo 0 > "$logs/$t.rc"
}
for t in "${targets[@]}"; do
    while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do wait -n || true; done
    fuzz_one "$t" &
done
wait
failed=()
for t in "${targets[@]}"; do
    cat "$logs/$t.out" 2>/dev/null || echo "fuzz $t: no verdict"
    [ "$(cat "$logs/$t.rc" 2>/dev/null)" = 0 ] || failed+=("$t")
done
rm -rf "$logs"
if [ ${#failed[@]} -gt 0 ]; then
    echo "fuzz: ${#failed[@]} target(s) failed: ${failed[*]}"
    exit 1
fi
