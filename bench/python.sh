#!/usr/bin/env bash
# Python package benchmark (figures for the campaigns issue and docs/PYTHON.md,
# docs/SCALING.md), on the release build installed into .venv (python/test.sh):
#  1. a ride of HOURS (21 accelerometer channels at 1280 Hz): one seat's three signals
#     read into pyarrow by bellows.Recording.signals, against `bellows export` of the
#     same signals to Parquet (the CLI's way into Python until now) and against reading
#     that Parquet with pyarrow;
#  2. N simulated 60 s rides: bellows.campaign on the local engine (two jobs) and on a
#     local Ray cluster of two workers (ray.init(num_cpus=2)): Ray's overhead;
#  3. the same rides in object storage (moto's S3 server, in its own process on
#     localhost): the campaign from s3:// to s3:// on the local engine, then again
#     from a fresh staging folder (nothing changed: nothing analysed, no ride fetched).
# Wall time, CPU time and peak RSS of each, from /usr/bin/time.
#
# Usage: bench/python.sh [HOURS=1] [N=100]   (HOURS=0 skips the ride, N=0 the campaigns)
set -euo pipefail
cd "$(dirname "$0")/.."
hours=${1:-1}
n=${2:-100}
cargo build --release -q
bin=${CARGO_TARGET_DIR:-target}/release/bellows
py=$PWD/.venv/bin/python
"$py" -c 'import bellows' 2> /dev/null || { echo "bellows is not installed in .venv: run python/test.sh first" >&2; exit 1; }
work=$(mktemp -d /var/tmp/bellows-python.XXXXXX)
trap 'rm -rf "$work"' EXIT

run() { # LABEL CMD...
  local label=$1
  shift
  /usr/bin/time -f "%e %U %S %M" -o "$work/time" "$@" > "$work/out" 2> "$work/err" || {
    echo "$label: FAILED"
    cat "$work/err"
    exit 1
  }
  read -r wall user sys rss_kb < "$work/time"
  echo "$wall" > "$work/wall.$label"
  awk -v l="$label" -v w="$wall" -v u="$user" -v s="$sys" -v r="$rss_kb" \
    'BEGIN {printf "%-44s %7.2f s wall %7.2f s CPU %7.0f MB peak RSS\n", l, w, u + s, r / 1024}'
}

if [ "$hours" -gt 0 ]; then
  ride=$work/ride_${hours}h.mcap
  "$bin" -q sim ride --seconds $((hours * 3600)) --speed-kmh 50 --to "$ride" > /dev/null
  echo "== $hours-hour ride: $(du -m "$ride" | cut -f1) MB"
  sigs=seat_front_x_m_s2,seat_front_y_m_s2,seat_front_z_m_s2
  sync
  run "bellows export --format parquet (3 signals)" "$bin" export "$ride" --format parquet -o "$work/pq" --signals "$sigs"
  run "pyarrow.parquet.read_table of that export" "$py" -c "
import sys, pyarrow.parquet as pq, glob
t = pq.read_table(glob.glob('$work/pq/*.parquet')[0]); print(t.num_rows)"
  run "bellows.Recording(...).signals (3 signals)" "$py" -c "
import bellows
t = bellows.Recording('$ride').signals('$sigs'.split(',')); print(t.num_rows)"
  echo "  rows: $(cat "$work/out")"
fi

if [ "$n" -gt 0 ]; then
  mkdir -p "$work/rides"
  speeds=(30 40 50 60 70 80)
  for k in $(seq 1 "$n"); do
    v=${speeds[$((k % ${#speeds[@]}))]}
    "$bin" -q sim ride --road random --speed-kmh "$v" --seconds 60 --seed "$k" --to "$work/rides/ride_${k}_${v}kmh.mcap" > /dev/null
  done
  echo "== $n rides of 60 s, $(du -sm "$work/rides" | cut -f1) MB of MCAP"
  run local_engine "$py" -c "
import bellows
r = bellows.campaign('$work/rides', '$work/local', jobs=2); print(r['rows'])"
  run ray_engine "$py" -c "
import ray, bellows
ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
r = bellows.campaign('$work/rides', '$work/ray', engine='ray'); print(r['rows'])"
  run ray_start_and_stop_only "$py" -c "
import ray
ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False); ray.shutdown()"
  "$py" - "$work/local" "$work/ray" <<'PY'
import sys, pyarrow.parquet as pq
a, b = (sorted(pq.read_table(f"{d}/metrics.parquet").to_pylist(), key=lambda r: (r["path"], r["analysis"], r["subject"])) for d in sys.argv[1:])
print(f"metrics rows: local {len(a)}, ray {len(b)}, equal: {a == b}")
PY
  awk -v a="$(cat "$work/wall.local_engine")" -v b="$(cat "$work/wall.ray_engine")" -v c="$(cat "$work/wall.ray_start_and_stop_only")" -v n="$n" \
    'BEGIN {printf "ray over local: %+.2f s (%.2f times); of it starting and stopping Ray %.2f s; per recording %+.3f s beyond that\n", b - a, b / a, c, (b - a - c) / n}'

  # 3. Object storage: moto's S3 server in its own process, the rides put there.
  port=$("$py" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
  "$PWD/.venv/bin/moto_server" -H 127.0.0.1 -p "$port" > "$work/moto.log" 2>&1 &
  moto=$!
  trap 'kill $moto 2> /dev/null; rm -rf "$work"' EXIT
  export AWS_ACCESS_KEY_ID=bench AWS_SECRET_ACCESS_KEY=bench AWS_DEFAULT_REGION=us-east-1 AWS_EC2_METADATA_DISABLED=true
  q="?endpoint_override=127.0.0.1:$port&scheme=http&region=us-east-1"
  "$py" - "$work/rides" "$port" <<'PY'
import sys, time, pathlib, pyarrow.fs as fs
for _ in range(100):
    try:
        s3 = fs.S3FileSystem(endpoint_override=f"127.0.0.1:{sys.argv[2]}", scheme="http", region="us-east-1", allow_bucket_creation=True)
        s3.create_dir("bench")
        break
    except OSError:
        time.sleep(0.1)
for f in sorted(pathlib.Path(sys.argv[1]).iterdir()):
    with s3.open_output_stream(f"bench/rides/{f.name}") as o:
        o.write(f.read_bytes())
PY
  run s3_local_engine "$py" -c "
import bellows
r = bellows.campaign('s3://bench/rides/$q', 's3://bench/out$q', jobs=2, staging='$work/staging'); print(r['rows'])"
  run s3_again_from_a_fresh_staging "$py" -c "
import bellows
r = bellows.campaign('s3://bench/rides/$q', 's3://bench/out$q', jobs=2, staging='$work/staging2'); print(r['analysed'], r['reused'])"
  echo "  analysed, reused: $(cat "$work/out")"
  awk -v a="$(cat "$work/wall.local_engine")" -v b="$(cat "$work/wall.s3_local_engine")" -v n="$n" \
    'BEGIN {printf "s3 over local files: %+.2f s (%.2f times), %+.3f s per recording\n", b - a, b / a, (b - a) / n}'
fi
