"""bellows.campaign: the local engine equals the CLI's ``bellows campaign`` row for row,
and the Ray engine (a local Ray cluster of two worker processes, started here) equals
the local engine row for row."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest

import bellows
from conftest import BIN, cli_json, rows


def test_the_local_engine_equals_the_cli(inputs: Path, tmp_path: Path) -> None:
    want = cli_json("campaign", inputs, "--out", tmp_path / "cli")
    events: list[dict[str, Any]] = []
    got = bellows.campaign([inputs], tmp_path / "py", progress=events.append)
    for key in ("recordings", "analysed", "reused", "rows"):
        assert got[key] == want[key], key
    assert got["recordings"] == 7 and got["analysed"] == 7
    assert [s["reason"] for s in got["skipped"]] == [s["reason"] for s in want["skipped"]]
    assert rows(tmp_path / "py") == rows(tmp_path / "cli")
    assert events[0] == {"event": "planned", "recordings": 7}
    analysed = [e for e in events if e["event"] == "analysed"]
    assert len(analysed) == 7 and sum(e["skipped"] is not None for e in analysed) == 1
    # Run again: nothing is analysed, every result is the kept one.
    again = bellows.campaign(inputs, tmp_path / "py", jobs=1)
    assert (again["analysed"], again["reused"]) == (0, 7), "the file that is no recording too: its skip is kept"
    assert rows(tmp_path / "py") == rows(tmp_path / "cli")


def test_a_second_campaign_on_the_same_folder_is_refused(inputs: Path, tmp_path: Path) -> None:
    plan = bellows._native.CampaignPlan([str(inputs)], str(tmp_path / "out"), False)
    with pytest.raises(bellows.UsageError, match="another `bellows campaign` is writing this folder"):
        bellows.campaign(inputs, tmp_path / "out")
    del plan


def test_no_recordings_is_a_usage_error(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    with pytest.raises(bellows.UsageError, match="no recordings found"):
        bellows.campaign(tmp_path / "empty", tmp_path / "out")


def test_the_ray_engine_equals_the_local_engine(inputs: Path, tmp_path: Path) -> None:
    import ray

    local = bellows.campaign(inputs, tmp_path / "local")
    # A local Ray cluster: this driver and two worker processes.
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        events: list[dict[str, Any]] = []
        got = bellows.campaign(inputs, tmp_path / "ray", engine="ray", progress=events.append)
        nodes = ray.nodes()
    finally:
        ray.shutdown()
    assert len(nodes) == 1 and nodes[0]["Resources"]["CPU"] == 2
    for key in ("recordings", "analysed", "reused", "rows"):
        assert got[key] == local[key], key
    assert rows(tmp_path / "ray") == rows(tmp_path / "local")
    assert len([e for e in events if e["event"] == "analysed"]) == 7
    # The signals dataset is the same set of partitions, file for file.
    def parts(out: Path) -> list[Path]:
        return sorted(p.relative_to(out / "signals").parent for p in (out / "signals").rglob("data.parquet"))

    assert parts(tmp_path / "ray") == parts(tmp_path / "local") != []
    for p in parts(tmp_path / "local"):
        a = pq.read_table(tmp_path / "local" / "signals" / p / "data.parquet")
        b = pq.read_table(tmp_path / "ray" / "signals" / p / "data.parquet")
        assert a.equals(b), p


def test_the_cli_runs_the_ray_engine_through_the_package(inputs: Path, tmp_path: Path) -> None:
    import os
    import sys

    local = cli_json("campaign", inputs, "--out", tmp_path / "local")
    env = {**os.environ, "BELLOWS_PYTHON": sys.executable}
    p = subprocess.run(
        [BIN, "campaign", inputs, "--out", tmp_path / "ray", "--engine", "ray", "--json"],
        capture_output=True, text=True, env=env,
    )
    assert p.returncode == 0, p.stderr
    got = json.loads(p.stdout)
    assert (got["recordings"], got["analysed"], got["rows"]) == (local["recordings"], local["analysed"], local["rows"])
    assert rows(tmp_path / "ray") == rows(tmp_path / "local")
    # Its progress: one line per recording on stderr.
    assert len([l for l in p.stderr.splitlines() if l.startswith("[")]) == 7
    # A Python without the package is a clear error.
    bad = subprocess.run(
        [BIN, "campaign", inputs, "--out", tmp_path / "bad", "--engine", "ray"],
        capture_output=True, text=True, env={**os.environ, "BELLOWS_PYTHON": "/nonexistent/python3"},
    )
    assert bad.returncode == 1 and "install the Python package" in bad.stderr
