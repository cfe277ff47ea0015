#!/usr/bin/env bash
# Export benchmark (the architecture issue, §6: export in bounded memory): a simulated
# ride of HOURS, exported to CSV, Parquet, MAT and MF4 (three seat signals, and for
# Parquet every signal), by this tree's build and, with BEFORE_BIN, by another build
# in the same run, interleaved. Wall time, CPU time (user + system) and peak RSS of each,
# from /usr/bin/time; the outputs of the two builds are compared (Parquet and CSV by
# their values through pyarrow, MAT through scipy, MF4 through asammdf) so that a
# faster export that writes something else shows.
#
# Usage: BEFORE_BIN=/path/to/old/bellows [BIN=/path/to/new] [ALL=1] bench/export.sh [HOURS=1]
# ALL=1 adds a Parquet export of every signal (an in-memory build needs about 5 GB of
# RAM per hour of ride for it).
# The files go to BENCH_DIR (default: a fresh directory under /var/tmp, removed at
# the end); an hour of ride is about 1.6 GB of MCAP, its exports about 1 GB more.
set -euo pipefail
cd "$(dirname "$0")/.."
hours=${1:-1}
# BIN: a build to measure instead of this tree's (which is built first otherwise).
if [ -z "${BIN:-}" ]; then
  cargo test --workspace --release --no-run --quiet
fi
bin=${BIN:-${CARGO_TARGET_DIR:-target}/release/bellows}
py=${PYTHON:-.venv/bin/python}
if [ -n "${BENCH_DIR:-}" ]; then
  work=$BENCH_DIR
  mkdir -p "$work"
else
  work=$(mktemp -d /var/tmp/bellows-export.XXXXXX)
  trap 'rm -rf "$work"' EXIT
fi
seat=seat_front
sigs="${seat}_x_m_s2,${seat}_y_m_s2,${seat}_z_m_s2"

run() {
  local label=$1
  shift
  /usr/bin/time -f "%e %U %S %M" -o "$work/time" "$@" > "$work/out" 2> "$work/err" || {
    echo "$label: FAILED"
    cat "$work/err"
    exit 1
  }
  read -r wall user sys rss_kb < "$work/time"
  awk -v l="$label" -v w="$wall" -v u="$user" -v s="$sys" -v r="$rss_kb" \
    'BEGIN {printf "%-52s %7.2f s wall %7.2f s CPU %7.0f MB peak RSS\n", l, w, u + s, r / 1024}'
}

ride=$work/ride_${hours}h.mcap
if [ ! -f "$ride" ]; then
  run "sim ride --seconds $((hours * 3600))" $bin -q sim ride --seconds $((hours * 3600)) --speed-kmh 50 --to "$ride"
fi
ls -l "$ride" | awk '{printf "  %s: %.2f GB\n", $9, $5/1e9}'
sync

builds=(new)
[ -n "${BEFORE_BIN:-}" ] && builds=(before new)
for b in "${builds[@]}"; do
  [ "$b" = new ] && exe=$bin || exe=$BEFORE_BIN
  rm -rf "$work/$b"
  mkdir -p "$work/$b"
  run "$b: csv, 3 signals" $exe -q export "$ride" --format csv -o "$work/$b/csv" --signals "$sigs"
  run "$b: parquet, 3 signals" $exe -q export "$ride" --format parquet -o "$work/$b/pq" --signals "$sigs"
  if [ -n "${ALL:-}" ]; then
    run "$b: parquet, every signal" $exe -q export "$ride" --format parquet -o "$work/$b/pq_all"
  fi
  run "$b: mat, 3 signals" $exe -q export "$ride" --format mat -o "$work/$b/ride.mat" --signals "$sigs"
  run "$b: mf4, 3 signals and every raw frame" $exe -q export "$ride" --format mf4 -o "$work/$b/ride.mf4" --signals "$sigs"
  # The every-signal Parquet is the largest output; keep the disk for the next build.
  du -sh "$work/$b"/* | awk '{printf "  %s %s\n", $2, $1}'
done

if [ -n "${BEFORE_BIN:-}" ]; then
  "$py" - "$work/before" "$work/new" <<'PY'
import pathlib, sys
import numpy as np, pyarrow.csv, pyarrow.parquet, scipy.io
a, b = map(pathlib.Path, sys.argv[1:3])
def same(x, y, what):
    assert x.shape == y.shape, f"{what}: {x.shape} against {y.shape}"
    assert np.array_equal(x, y, equal_nan=True), f"{what}: values differ"
n = 0
for kind, read in [("csv", pyarrow.csv.read_csv), ("pq", pyarrow.parquet.read_table), ("pq_all", pyarrow.parquet.read_table)]:
    if not (a / kind).exists():
        continue
    for f in sorted((a / kind).glob("*.*")):
        if f.suffix == ".json":
            continue
        ta, tb = read(f), read(b / kind / f.name)
        assert ta.column_names == tb.column_names, f"{f.name}: columns differ"
        for c in ta.column_names:
            same(ta[c].to_numpy(zero_copy_only=False), tb[c].to_numpy(zero_copy_only=False), f"{kind}/{f.name}:{c}")
            n += 1
ma, mb = (scipy.io.loadmat(p / "ride.mat", squeeze_me=True, struct_as_record=False) for p in (a, b))
for k in [k for k in ma if not k.startswith("__") and k != "recording"]:
    for f in ma[k]._fieldnames:
        x, y = getattr(ma[k], f), getattr(mb[k], f)
        if isinstance(x, np.ndarray) and x.dtype.kind == "f":
            same(x, y, f"mat/{k}.{f}")
            n += 1
from asammdf import MDF
fa, fb = MDF(a / "ride.mf4"), MDF(b / "ride.mf4")
for g in range(len(fa.groups)):
    for c in fa.groups[g].channels:
        if c.name.startswith("CAN_DataFrame") or c.name == "time":
            continue
        same(fa.get(c.name, group=g).samples, fb.get(c.name, group=g).samples, f"mf4/{c.name}")
        n += 1
print(f"  the two builds' exports hold the same values ({n} columns compared)")
PY
fi
