#!/usr/bin/env bash
# Bounded fuzzing for CI: every cargo-fuzz target of fuzz/ (frame decoders, E2E checker) and
# fuzz/config/ (config parsers) runs for FUZZ_SECONDS (default 20) on the stable toolchain
# (RUSTC_BOOTSTRAP=1 lets cargo-fuzz pass its -Z flags; no sanitizer: `-s none`, the targets are
# safe Rust and libFuzzer's own checks catch panics, overflows (debug assertions) and timeouts).
# Seed corpora: the shipped configs (deploy/...) for the config targets. Any crash, panic or
# timeout fails the script (non-zero exit) and leaves the reproducer under fuzz/**/artifacts/.
#
#   fuzz/ci.sh                   # everything
#   FUZZ_SECONDS=60 fuzz/ci.sh   # longer
#   FUZZ_TARGETS="decode_frame fault_plan" fuzz/ci.sh
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
seconds=${FUZZ_SECONDS:-20}
export RUSTC_BOOTSTRAP=1
export CARGO_TERM_COLOR=never

if ! cargo fuzz --version >/dev/null 2>&1; then
    cargo install cargo-fuzz --locked
fi

# target -> fuzz dir, seed files
declare -A dir=(
    [decode_frame]=fuzz [e2e_checker]=fuzz
    [fault_plan]=fuzz/config [bus_config]=fuzz/config [scenario]=fuzz/config
    [node_config]=fuzz/config [manifest]=fuzz/config [fault_matrix]=fuzz/config
    [register_map]=fuzz/config [bridge_config]=fuzz/config
)
declare -A seeds=(
    [fault_plan]="deploy/faults/*.toml"
    [bus_config]="deploy/nodes/*.toml"
    [scenario]="deploy/scenarios/*.toml"
    [node_config]="deploy/nodes/*.toml"
    [manifest]="deploy/launch/*.toml"
    [fault_matrix]="deploy/faults/matrix.toml"
    [register_map]="deploy/bridge/*map*.toml"
    [bridge_config]="deploy/bridge/*.toml"
)
targets=${FUZZ_TARGETS:-"decode_frame e2e_checker fault_plan bus_config scenario node_config manifest fault_matrix register_map bridge_config"}

# Build flags per fuzz dir: the decoders in release (fast, a minute to build); the config
# parsers pull iceoryx2, Zenoh and the sbw library, whose instrumented release build
# (codegen-units=1) takes more than half an hour on a loaded 2-core machine: a dev build
# (debug assertions on) compiles several times faster and is plenty for parsers.
declare -A flags=([fuzz]="--release --debug-assertions" [fuzz/config]="--dev")
start=$(date +%s)
# The config targets build the workspace crates: start from the workspace's tested versions.
[[ -f fuzz/config/Cargo.lock ]] || cp Cargo.lock fuzz/config/Cargo.lock
for fd in fuzz fuzz/config; do
    want=0
    for t in $targets; do [[ ${dir[$t]} == "$fd" ]] && want=1; done
    (( want )) || continue
    echo "fuzz/ci.sh: building the targets of $fd" >&2
    # shellcheck disable=SC2086
    cargo fuzz build --fuzz-dir "$fd" -s none ${flags[$fd]}
done
echo "fuzz/ci.sh: built in $(( $(date +%s) - start )) s" >&2

failed=()
for t in $targets; do
    fd=${dir[$t]:?unknown target $t}
    corpus="$root/$fd/corpus/$t"
    mkdir -p "$corpus"
    if [[ -n ${seeds[$t]:-} ]]; then
        # shellcheck disable=SC2086
        for f in ${seeds[$t]}; do [[ -f $f ]] && cp -f "$f" "$corpus/seed-$(basename "$f")"; done
    fi
    echo "fuzz/ci.sh: $t for ${seconds} s" >&2
    # shellcheck disable=SC2086
    if ! cargo fuzz run --fuzz-dir "$fd" -s none ${flags[$fd]} "$t" "$corpus" -- \
        -max_total_time="$seconds" -timeout=10 -rss_limit_mb=4096 -print_final_stats=1 2>"$root/$fd/$t.log"; then
        failed+=("$t")
        tail -40 "$root/$fd/$t.log" >&2
    else
        grep -E "^stat::number_of_executed_units|^Done" "$root/$fd/$t.log" | sed "s/^/fuzz\/ci.sh: $t: /" >&2 || true
    fi
done
echo "fuzz/ci.sh: total $(( $(date +%s) - start )) s" >&2
if (( ${#failed[@]} )); then
    echo "fuzz/ci.sh: FAILED: ${failed[*]} (reproducers in fuzz/**/artifacts/)" >&2
    exit 1
fi
echo "fuzz/ci.sh: every target ran ${seconds} s without a failure" >&2
