"""Read an exported table independently: CSV with the csv module, Parquet with pyarrow.
Prints {"columns": [...], "rows": [[...]], "metadata": {...}}; empty CSV cells and
Parquet nulls are null."""
import csv
import json
import sys

path = sys.argv[1]
if path.endswith(".csv"):
    with open(path, newline="") as f:
        r = list(csv.reader(f))
    cols, rows = r[0], [[float(v) if v != "" else None for v in row] for row in r[1:]]
    meta = {}
else:
    import pyarrow.parquet as pq
    t = pq.read_table(path)
    cols = t.column_names
    rows = [list(r) for r in zip(*[t.column(c).to_pylist() for c in cols])]
    # File-level key-value metadata (the Parquet footer), where the writer puts it.
    kv = pq.ParquetFile(path).metadata.metadata or {}
    meta = {k.decode(): v.decode() for k, v in kv.items() if k != b"ARROW:schema"}
json.dump({"columns": cols, "rows": rows, "metadata": meta}, sys.stdout)
