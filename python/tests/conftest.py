"""Fixtures of the Python package's tests: the ``bellows`` CLI (``BELLOWS_BIN``, which
python/test.sh builds), and recordings it simulates once per session, so that each
result of the package can be set against the CLI's on the same file."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq

import pytest

BIN = os.environ.get("BELLOWS_BIN") or shutil.which("bellows")


def cli(*args: Any, check: bool = True) -> subprocess.CompletedProcess[str]:
    """Run the CLI; with ``check``, fail the test on a non-zero exit."""
    assert BIN, "set BELLOWS_BIN to the bellows binary (python/test.sh does)"
    p = subprocess.run([BIN, *map(str, args)], capture_output=True, text=True)
    if check and p.returncode != 0:
        raise AssertionError(f"bellows {' '.join(map(str, args))} failed:\n{p.stderr}")
    return p


def cli_json(*args: Any) -> Any:
    """The CLI's ``--json`` output."""
    return json.loads(cli(*args, "--json").stdout)


def cli_error(*args: Any) -> str:
    """The message the CLI prints for a failing command (after ``error: ``)."""
    p = cli(*args, check=False)
    assert p.returncode != 0, f"bellows {args} succeeded"
    line = [l for l in p.stderr.splitlines() if l.startswith("error: ")]
    assert line, p.stderr
    return line[-1][len("error: ") :]


def sim(*args: Any, to: Path) -> Path:
    to.parent.mkdir(parents=True, exist_ok=True)
    cli("sim", *args, "--to", to)
    return to


@pytest.fixture(scope="session")
def recs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The simulator's recordings: the nine rig tests of Cai & Gu, a sine test, a
    random-road ride at 50 km/h, a drop test (a free decay of the bus body)."""
    d = tmp_path_factory.mktemp("recs")
    cli("sim", "rig", "--campaign", "--to", d / "rig")
    return {
        "rig": d / "rig",
        "sine": sim("rig", "--program", "sine", "--freq-hz", "2", "--amplitude-mm", "10", "--cycles", "8", to=d / "sine" / "rig_sine_2Hz.mcap"),
        "ride": sim("ride", "--road", "random", "--speed-kmh", "50", "--seconds", "30", "--seed", "3", to=d / "ride" / "ride_50kmh.mcap"),
        "drop": sim("ride", "--road", "drop", "--speed-kmh", "5", "--seconds", "12", "--seed", "6", to=d / "ride" / "drop.mcap"),
    }


def rows(out: Path) -> list[dict[str, Any]]:
    """metrics.parquet as rows, in a fixed order."""
    t = pq.read_table(out / "metrics.parquet").to_pylist()
    return sorted(t, key=lambda r: (r["path"], r["analysis"], r["subject"]))


@pytest.fixture(scope="session")
def inputs(recs: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Three rig tests, the sine test, the ride and the drop, and a file that is not a
    recording, in one folder."""
    d = tmp_path_factory.mktemp("campaign-in")
    for f in sorted(recs["rig"].glob("*.mcap"))[:3] + [recs["sine"], recs["ride"], recs["drop"]]:
        shutil.copy(f, d / f.name)
    (d / "notes.mcap").write_text("not a recording\n")
    return d
