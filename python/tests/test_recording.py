"""bellows.Recording: the signals into pyarrow, set against the CLI's Parquet export of
the same signals (values and times bit for bit), and its index against ``bellows info``."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pandas
import polars
import pyarrow.parquet as pq
import pytest

import bellows
from conftest import cli, cli_error, cli_json

SEAT = ["seat_front_x_m_s2", "seat_front_y_m_s2", "seat_front_z_m_s2"]


def exported(recording: Path, names: list[str], out: Path, *extra: str) -> dict[str, dict[str, np.ndarray]]:
    """``bellows export --format parquet`` of ``names``: per message, its columns by
    signal name (the ``[unit]`` cut off)."""
    cli("export", recording, "--format", "parquet", "-o", out, "--signals", ",".join(names), *extra)
    tables = {}
    for f in sorted(out.glob("*.parquet")):
        t = pq.read_table(f)
        tables[f.stem] = {c.split(" [")[0]: t[c].to_numpy() for c in t.column_names}
        tables[f.stem]["units"] = {c.split(" [")[0]: c.split(" [")[1].rstrip("]") for c in t.column_names if " [" in c}
    return tables


def test_signals_of_one_message_equal_the_cli_export(recs: dict[str, Path], tmp_path: Path) -> None:
    rec = bellows.Recording(recs["ride"])
    t = rec.signals(SEAT)
    (one,) = exported(recs["ride"], SEAT, tmp_path / "x").values()
    assert t.column_names == ["time_s", *SEAT]
    assert t.num_rows == len(one["time_s"]) > 30 * 1000, "30 s at 1280 Hz"
    np.testing.assert_array_equal(t["time_s"].to_numpy(), one["time_s"])
    for name in SEAT:
        assert t[name].null_count == 0
        np.testing.assert_array_equal(t[name].to_numpy(), one[name])
        field = t.schema.field(name)
        assert field.metadata[b"unit"].decode() == one["units"][name] == "m/s^2", "the DBC's unit"
        assert field.metadata[b"signal"].decode().endswith(f".{name}")
    # 1280 Hz within the receive-time jitter.
    dt = np.diff(t["time_s"].to_numpy())
    assert abs(np.median(dt) - 1 / 1280) < 1e-5


def test_a_window_equals_the_cli_window(recs: dict[str, Path], tmp_path: Path) -> None:
    t = bellows.Recording(recs["ride"]).signals("seat_rear_z_m_s2", start=5.0, end=7.5)
    (one,) = exported(recs["ride"], ["seat_rear_z_m_s2"], tmp_path / "w", "--start", "5", "--end", "7.5").values()
    np.testing.assert_array_equal(t["time_s"].to_numpy(), one["time_s"])
    np.testing.assert_array_equal(t["seat_rear_z_m_s2"].to_numpy(), one["seat_rear_z_m_s2"])
    times = t["time_s"].to_numpy()
    assert 5.0 <= times[0] < 5.01 and 7.49 < times[-1] <= 7.5


def test_signals_of_different_messages_share_one_time_axis(recs: dict[str, Path], tmp_path: Path) -> None:
    names = ["seat_front_z_m_s2", "seat_rear_z_m_s2"]
    t = bellows.Recording(recs["ride"]).signals(names)
    tables = exported(recs["ride"], names, tmp_path / "m")
    assert len(tables) == 2, "two messages"
    times = t["time_s"].to_numpy()
    assert np.all(np.diff(times) > 0), "the union of the times, sorted, each once"
    for name in names:
        (own,) = [m for m in tables.values() if name in m]
        own = {k: v for k, v in own.items() if k != "units"}
        col = t[name]
        # Each signal has a value exactly at its own times, and null elsewhere.
        assert col.null_count == t.num_rows - len(own["time_s"])
        have = ~np.isnan(col.to_numpy(zero_copy_only=False))
        np.testing.assert_array_equal(times[have], own["time_s"])
        np.testing.assert_array_equal(col.drop_null().to_numpy(), own[name])


def test_polars_and_pandas_take_the_table_as_it_is(recs: dict[str, Path]) -> None:
    t = bellows.Recording(recs["ride"]).signals(SEAT, end=2.0)
    df = polars.from_arrow(t)
    assert isinstance(df, polars.DataFrame)
    assert df.columns == t.column_names and df.height == t.num_rows
    assert df["seat_front_z_m_s2"].dtype == polars.Float64
    pdf = t.to_pandas()
    assert isinstance(pdf, pandas.DataFrame)
    assert list(pdf.columns) == t.column_names
    np.testing.assert_array_equal(pdf["seat_front_z_m_s2"].to_numpy(), df["seat_front_z_m_s2"].to_numpy())


def test_the_index_is_what_bellows_info_reads(recs: dict[str, Path]) -> None:
    rec = bellows.Recording(recs["ride"])
    info = cli_json("info", recs["ride"])
    assert rec.info() == info
    start, end = rec.time_range()
    assert start == info["start_ns"] / 1e9 and end == info["end_ns"] / 1e9
    assert math.isclose(end - start, 30.0, abs_tol=0.1)
    assert rec.metadata() == info["metadata"]
    assert rec.test_run()["speed_kmh"] == 50.0 and rec.test_run()["test_kind"] == "ride"
    assert rec.metadata()["bellows.test_run"]["speed_kmh"] == "50"
    names = rec.signal_names()
    assert "seat_front_z_m_s2" in {n.split(".")[-1] for n in names}
    channels = rec.channels()
    assert [c["topic"] for c in channels] == [c["topic"] for c in info["channels"]]
    decoded = [c for c in channels if "signals" in c]
    assert sum(len(c["signals"]) for c in decoded) == len(names)
    assert all(s["unit"] == "m/s^2" for c in decoded for s in c["signals"] if s["name"].endswith("_m_s2"))


def test_a_missing_signal_raises_with_the_cli_message(recs: dict[str, Path], tmp_path: Path) -> None:
    rec = bellows.Recording(recs["ride"])
    with pytest.raises(bellows.SignalNotFoundError) as e:
        rec.signals(["seat_front_z_m_s2", "seat_nowhere_z_m_s2"])
    assert isinstance(e.value, LookupError) and isinstance(e.value, bellows.BellowsError)
    # The CLI commands that read signals name them as Recording.signals does.
    want = cli_error("psd", recs["ride"], "--signal", "seat_nowhere_z_m_s2")
    assert str(e.value) == want
    assert "no signal `seat_nowhere_z_m_s2`" in str(e.value) and "seat_front_z_m_s2" in str(e.value)


def test_a_file_that_is_not_a_recording_raises_a_recording_error(tmp_path: Path) -> None:
    junk = tmp_path / "notes.mcap"
    junk.write_text("not a recording\n")
    with pytest.raises(bellows.RecordingError) as e:
        bellows.Recording(junk)
    assert str(e.value) == cli_error("info", junk)
    with pytest.raises(bellows.FileError) as e:
        bellows.Recording(tmp_path / "absent.mcap")
    assert isinstance(e.value, OSError)
    assert str(e.value) == cli_error("info", tmp_path / "absent.mcap")


def test_a_cut_recording_is_read_up_to_where_it_is_readable(recs: dict[str, Path], tmp_path: Path) -> None:
    data = recs["ride"].read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    rec = bellows.Recording(cut)
    # A vertical signal whose channel the part before the cut announces (which ones
    # depends on the order the messages' chunks filled).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        present = [s["name"] for c in rec.channels() for s in c.get("signals", []) if s["name"].endswith("_z_m_s2")]
    assert present, rec.channels()
    name = present[0]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        t = rec.signals(name)
    assert any(issubclass(w.category, bellows.BellowsWarning) and "bellows recover" in str(w.message) for w in caught)
    whole = bellows.Recording(recs["ride"]).signals(name)
    # What is there is the first part of the whole, exactly (the bus's chunks before
    # the cut).
    assert 0 < t.num_rows <= whole.num_rows
    np.testing.assert_array_equal(t[name].to_numpy(), whole[name].to_numpy()[: t.num_rows])
    # A signal whose channel the cut part never announced is not there, and the
    # message says why.
    with pytest.raises(bellows.SignalNotFoundError, match="the file is incomplete"):
        rec.signals("seat_nowhere_z_m_s2")
