"""bellows.campaign over object storage: recordings and the campaign's folder as
``s3://`` URIs. The S3 server is moto's, run on localhost in this process: it is the
one part mocked, as no object store exists on these machines; everything else (the
pyarrow S3 client, HTTP, the Ray workers) is what a cluster runs. The results equal
the local campaign's on the same files, row for row; a second run, from a fresh
staging folder as on another machine, fetches only the rig tests the joint fit reads."""

from __future__ import annotations

import json
import logging
import os
import re
import subprocess
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow.dataset as ds
import pyarrow.fs as pafs
import pyarrow.parquet as pq
import pytest

import bellows
from conftest import BIN, rows

_KEYS = ("AWS_ACCESS_KEY_ID", "AWS_SECRET_ACCESS_KEY", "AWS_DEFAULT_REGION", "AWS_EC2_METADATA_DISABLED")


@dataclass
class S3:
    fs: Any
    query: str
    requests: list[str]

    def uri(self, path: str) -> str:
        return f"s3://{path}{self.query}"

    def gets(self, prefix: str) -> set[str]:
        """The objects under ``prefix`` fetched (GET, of any range) since ``requests``
        was cleared."""
        out = set()
        for r in self.requests:
            parts = re.sub(r"\x1b\[[0-9;]*m", "", r).split('"')  # without the log's colours
            if len(parts) > 1 and parts[1].startswith(f"GET /{prefix}"):
                out.add(parts[1].split()[1].lstrip("/"))
        return out


class _Requests(logging.Handler):
    def __init__(self, into: list[str]) -> None:
        super().__init__(logging.INFO)
        self.into = into

    def emit(self, record: logging.LogRecord) -> None:
        self.into.append(record.getMessage())


@pytest.fixture(scope="module")
def s3() -> Iterator[S3]:
    from moto.server import ThreadedMotoServer

    saved = {k: os.environ.get(k) for k in _KEYS}
    # pyarrow's S3 client (here and in Ray's workers, which inherit the environment)
    # takes its credentials from the environment, as on a cluster.
    os.environ.update(
        AWS_ACCESS_KEY_ID="testing", AWS_SECRET_ACCESS_KEY="testing",
        AWS_DEFAULT_REGION="us-east-1", AWS_EC2_METADATA_DISABLED="true",
    )
    requests: list[str] = []
    log = logging.getLogger("werkzeug")  # the server's request log: one line per request
    handler = _Requests(requests)
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    log.propagate = False
    server = ThreadedMotoServer(ip_address="127.0.0.1", port=0, verbose=False)
    server.start()
    host, port = server.get_host_and_port()
    fs = pafs.S3FileSystem(
        endpoint_override=f"{host}:{port}", scheme="http", region="us-east-1", allow_bucket_creation=True
    )
    fs.create_dir("bench")
    try:
        yield S3(fs, f"?endpoint_override={host}:{port}&scheme=http&region=us-east-1", requests)
    finally:
        server.stop()
        log.removeHandler(handler)
        log.propagate = True
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def upload(s3: S3, folder: Path, prefix: str) -> None:
    for f in sorted(folder.iterdir()):
        with open(f, "rb") as src, s3.fs.open_output_stream(f"{prefix}/{f.name}") as dst:
            dst.write(src.read())


def named(rs: list[dict[str, Any]], prefix: str) -> list[dict[str, Any]]:
    """Rows with each path as its file name, after checking it starts with ``prefix``."""
    out = []
    for r in rs:
        assert r["path"].startswith(prefix), r["path"]
        out.append({**r, "path": r["path"][len(prefix) :].lstrip("/")})
    return sorted(out, key=lambda r: (r["path"], r["analysis"], r["subject"]))


def s3_rows(s3: S3, out: str) -> list[dict[str, Any]]:
    return list(pq.read_table(f"{out}/metrics.parquet", filesystem=s3.fs).to_pylist())


def partitions(fs: Any, root: str) -> list[str]:
    sel = pafs.FileSelector(root, recursive=True)
    return sorted(i.path[len(root) + 1 :] for i in fs.get_file_info(sel) if i.path.endswith("/data.parquet"))


def test_a_campaign_in_s3_equals_the_local_campaign(s3: S3, inputs: Path, tmp_path: Path) -> None:
    upload(s3, inputs, "bench/rides")
    local = bellows.campaign(inputs, tmp_path / "local")
    events: list[dict[str, Any]] = []
    got = bellows.campaign(
        s3.uri("bench/rides/"), s3.uri("bench/out"), staging=tmp_path / "staging", progress=events.append
    )
    for key in ("recordings", "analysed", "reused", "rows"):
        assert got[key] == local[key], key
    assert (got["recordings"], got["analysed"]) == (7, 7)
    assert got["out"] == "s3://bench/out" and got["metrics"] == "s3://bench/out/metrics.parquet"
    # Results name the objects, not the copies the tasks read.
    want = [s["reason"].replace(str(inputs), "s3://bench/rides") for s in local["skipped"]]
    assert [s["reason"] for s in got["skipped"]] == want and want != []
    assert [s["path"] for s in got["skipped"]] == ["s3://bench/rides/notes.mcap"]
    assert named(s3_rows(s3, "bench/out"), "s3://bench/rides") == named(rows(tmp_path / "local"), str(inputs))
    assert sorted(e["path"] for e in events if e["event"] == "analysed") == [
        f"s3://bench/rides/{f.name}" for f in sorted(inputs.iterdir())
    ]
    # The joint air-spring fit over the three rig tests, fetched for it.
    assert got["airspring"]["physical"] == local["airspring"]["physical"] is not None
    assert got["airspring"]["tests"] == local["airspring"]["tests"]
    # The signals dataset: the same partitions, equal tables, readable in place with
    # partition pruning; each names its source object.
    assert partitions(s3.fs, "bench/out/signals") == partitions(pafs.LocalFileSystem(), str(tmp_path / "local/signals")) != []
    for p in partitions(s3.fs, "bench/out/signals"):
        a = pq.read_table(f"bench/out/signals/{p}", filesystem=s3.fs)
        b = pq.read_table(tmp_path / "local" / "signals" / p)
        assert a.equals(b), p
        with s3.fs.open_input_file(f"bench/out/signals/{p}") as f:
            source = pq.ParquetFile(f).metadata.metadata[b"bellows.source"].decode()
        assert source.startswith("s3://bench/rides/") and source.endswith(".mcap"), source
    dataset = ds.dataset("bench/out/signals", filesystem=s3.fs, partitioning="hive")
    ride = dataset.to_table(filter=ds.field("message") == "AccelSeatRear")
    assert ride.num_rows > 0 and set(ride.column("recording").to_pylist()) == {
        r["key"] for r in got["results"] if r["kind"] in ("ride", "free_decay")
    }
    # The summary files are there, naming no local folder.
    text = s3.fs.open_input_stream("bench/out/campaign.json").read().decode()
    assert json.loads(text)["rows"] == got["rows"]
    assert str(tmp_path) not in text and "bellows-task-" not in text
    assert s3.fs.get_file_info("bench/out/index.html").type == pafs.FileType.File

    # Another machine (a fresh staging folder) runs it again: the objects are
    # unchanged, so only the rig tests are fetched, for the joint fit.
    s3.requests.clear()
    again = bellows.campaign(s3.uri("bench/rides/"), s3.uri("bench/out"), staging=tmp_path / "other")
    assert (again["analysed"], again["reused"]) == (0, 7)
    rig = sorted(f"bench/rides/{f.name}" for f in inputs.iterdir() if f.name.startswith("rig_triangle"))
    assert len(rig) == 3 and sorted(s3.gets("bench/rides/")) == rig
    assert named(s3_rows(s3, "bench/out"), "s3://bench/rides") == named(rows(tmp_path / "local"), str(inputs))

    # Recordings removed from the bucket leave the campaign, and their partitions go.
    drop = next(r for r in got["results"] if r["path"].endswith("/drop.mcap"))
    assert len(list((tmp_path / "staging" / ".inputs").iterdir())) == 3
    s3.fs.delete_file("bench/rides/drop.mcap")
    s3.fs.delete_file(rig[0])
    third = bellows.campaign(s3.uri("bench/rides/"), s3.uri("bench/out"), staging=tmp_path / "staging")
    assert (third["recordings"], third["analysed"]) == (5, 0)
    assert len(third["airspring"]["tests"]) == 2
    # The staging folder keeps copies of the rig tests still in the campaign only.
    assert len(list((tmp_path / "staging" / ".inputs").iterdir())) == 2
    left = partitions(s3.fs, "bench/out/signals")
    assert left and not any(f"recording={drop['key']}/" in p for p in left)
    assert len(left) < len(partitions(pafs.LocalFileSystem(), str(tmp_path / "local/signals")))


def test_the_ray_engine_reads_and_writes_s3(s3: S3, inputs: Path, tmp_path: Path) -> None:
    import ray

    upload(s3, inputs, "bench/ray-in")
    local = bellows.campaign(inputs, tmp_path / "local")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        s3.requests.clear()
        got = bellows.campaign(s3.uri("bench/ray-in"), s3.uri("bench/ray-out"), engine="ray", staging=tmp_path / "st")
    finally:
        ray.shutdown()
    assert (got["recordings"], got["analysed"], got["rows"]) == (7, 7, local["rows"])
    assert named(s3_rows(s3, "bench/ray-out"), "s3://bench/ray-in") == named(rows(tmp_path / "local"), str(inputs))
    # The workers fetched every recording (and the driver the rig tests again).
    assert s3.gets("bench/ray-in/") == {f"bench/ray-in/{f.name}" for f in inputs.iterdir()}


def test_uris_that_name_nothing_or_reach_the_cli_are_clear_errors(s3: S3, tmp_path: Path) -> None:
    with pytest.raises(bellows.UsageError, match=r"s3://bench/nothing.*: no such object or prefix"):
        bellows.campaign(s3.uri("bench/nothing/"), tmp_path / "out")
    with pytest.raises(bellows.UsageError, match="matches no object"):
        bellows.campaign(s3.uri("bench/rides/*.mf4"), tmp_path / "out")
    with pytest.raises(bellows.UsageError, match="not a URI pyarrow can open"):
        bellows.campaign("nosuchscheme://bucket/x", tmp_path / "out")
    assert BIN
    p = subprocess.run([BIN, "campaign", "s3://bench/rides/", "--out", tmp_path / "cli"], capture_output=True, text=True)
    assert p.returncode == 1 and "read by the Python package's campaign" in p.stderr, p.stderr
    p = subprocess.run([BIN, "campaign", tmp_path, "--out", "s3://bench/x"], capture_output=True, text=True)
    assert p.returncode == 1 and "written by the Python package's campaign" in p.stderr, p.stderr
    p = subprocess.run([BIN, "campaign", tmp_path, "--out", tmp_path / "o", "--staging", tmp_path], capture_output=True, text=True)
    assert p.returncode == 1 and "--staging is for --engine ray" in p.stderr, p.stderr
