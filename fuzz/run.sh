#!/usr/bin/env bash
# Run every fuzz target for a bounded time (default 30 s each), starting from the
# committed corpus in fuzz/corpus/<target>; new inputs go to a scratch directory so the
# repository's corpus only changes by hand. A crash, a leak of more than 2 GiB RSS or a
# single allocation above 256 MiB (a length field taken on trust) fails the run, and
# libFuzzer leaves the input in fuzz/artifacts/<target>/.
#
#   fuzz/run.sh [SECONDS] [TARGET...]
#
# Needs cargo-fuzz (`cargo install cargo-fuzz`); builds without a sanitizer (-s none),
# which catches panics, aborts, timeouts and allocation bombs, on the stable toolchain.
set -euo pipefail
cd "$(dirname "$0")"
seconds=${1:-30}
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=(candump asc blf mdf trc csvlog dbc mcap socketcand config control live_request table mat rpc3)
fi
target_dir=${FUZZ_TARGET_DIR:-${CARGO_TARGET_DIR:-target}-fuzz}
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
cargo fuzz build -s none --target-dir "$target_dir"
for t in "${targets[@]}"; do
  mkdir -p "$scratch/$t"
  echo "== fuzz $t for ${seconds}s"
  cargo fuzz run -s none --target-dir "$target_dir" "$t" "$scratch/$t" "corpus/$t" -- \
    -max_total_time="$seconds" -rss_limit_mb=2048 -malloc_limit_mb=256 -timeout=10 -print_final_stats=1 2>&1 |
    grep -E "^(stat::number_of_executed_units|stat::peak_rss_mb|#[0-9]+ +DONE)|ERROR|panicked|SUMMARY|Done" || true
  if [ -n "$(ls -A "artifacts/$t" 2>/dev/null)" ]; then
    echo "fuzz $t found a failing input: $(ls "artifacts/$t")" >&2
    exit 1
  fi
done
