"""Read a campaign's outputs independently with pyarrow and hashlib: the metrics table,
and the signals dataset through pyarrow.dataset with Hive partitioning (the way DuckDB,
polars and Spark read it). Prints JSON:
  {"metrics": {"columns": [...], "rows": [{...}]},
   "sha256": {path: hex},                       # of every path in the metrics, by hashlib
   "partitions": {"<recording>/<bus>/<message>": rows},
   "pruned": {"recording": ..., "message": ..., "rows": n, "files": k, "columns": [...]}}
                                               # one message's folder, filtered on recording
"""
import hashlib
import json
import sys

import pyarrow.dataset as ds
import pyarrow.parquet as pq

out = sys.argv[1]
t = pq.read_table(f"{out}/metrics.parquet")
rows = t.to_pylist()
sha = {}
for r in rows:
    p = r["path"]
    if p not in sha:
        h = hashlib.sha256()
        with open(p, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
        sha[p] = h.hexdigest()
result = {"metrics": {"columns": t.column_names, "rows": rows}, "sha256": sha, "partitions": {}}
try:
    d = ds.dataset(f"{out}/signals", format="parquet", partitioning="hive")
except FileNotFoundError:
    d = None
if d is not None:
    for frag in d.get_fragments():
        keys = ds.get_partition_keys(frag.partition_expression)
        name = f"{keys['recording']}/{keys['bus']}/{keys['message']}"
        result["partitions"][name] = result["partitions"].get(name, 0) + frag.count_rows()
    if len(sys.argv) > 4:
        # One message's folder is one schema (a dataset over all of signals/ would take
        # the first file's); the recording is pruned by its partition key.
        rec, bus, msg = sys.argv[2], sys.argv[3], sys.argv[4]
        one = ds.dataset(f"{out}/signals/bus={bus}/message={msg}", format="parquet", partitioning="hive")
        f = ds.field("recording") == rec
        files = [fr.path for fr in one.get_fragments(filter=f)]
        table = one.to_table(filter=f)
        result["pruned"] = {"recording": rec, "message": msg, "rows": table.num_rows, "files": len(files),
                            "columns": table.column_names}
json.dump(result, sys.stdout, default=str)
