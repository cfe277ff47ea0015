"""Bellows for Python: recordings into pyarrow, the analyses, campaigns.

The numbers come from the same Rust code as the ``bellows`` CLI, and each analysis
returns the fields its command prints with ``--json``::

    import bellows

    rec = bellows.Recording("ride-50kmh.mcap")
    table = rec.signals(["seat_rear_z_m_s2", "seat_front_z_m_s2"], start=10.0)
    df = polars.from_arrow(table)          # or table.to_pandas()

    r = bellows.leq(rec, z="seat_rear_z_m_s2")
    r["total_aw_m_s2"], r["total_leq_db"]

    # or on arrays, at a sample rate
    bellows.leq(z=acceleration, rate_hz=1280.0)

    bellows.campaign(["rides/", "rig/*.mcap"], "campaign-out")

Errors are :mod:`bellows.errors` exceptions with the CLI's messages.
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Optional, Union

import numpy as np
import pyarrow as pa

from . import _native, _staged, errors
from .errors import (
    BellowsError,
    BellowsWarning,
    DataError,
    FileError,
    RecordingError,
    SignalNotFoundError,
    UsageError,
)

if TYPE_CHECKING:
    from typing_extensions import Unpack

    from ._options import (
        AirspringOptions,
        AlignOptions,
        CompareOptions,
        FatigueOptions,
        FrfOptions,
        LeqOptions,
        NatfreqOptions,
        PsdOptions,
    )

__version__: str = _native.version()

PathLike = Union[str, "os.PathLike[str]"]
ArrayLike = Any  # anything numpy.asarray takes: a list, a numpy array, a pyarrow array


class Recording:
    """An MCAP recording written by Bellows (or any MCAP file with its channels).

    Opening it reads its index only (the summary of a complete file); reading
    signals decodes just the chunks of the channels asked for, on every core.
    """

    def __init__(self, path: PathLike) -> None:
        self._native = _native.Recording(os.fspath(path))

    @property
    def path(self) -> Path:
        """The file."""
        return Path(self._native.path)

    def __repr__(self) -> str:
        return f"bellows.Recording({str(self.path)!r})"

    def __fspath__(self) -> str:
        return str(self.path)

    def info(self) -> dict[str, Any]:
        """What ``bellows info --json`` prints: size, completeness, messages, time span,
        channels, metadata, attachments."""
        return json.loads(self._native.info())

    def channels(self) -> list[dict[str, Any]]:
        """Every channel: ``topic``, ``schema``, ``message_encoding``, ``messages``
        and, for decoded ones, ``bus``, ``message`` and ``signals`` (each a dict of
        ``name``, ``qualified`` and ``unit``)."""
        by_topic: dict[str, list[tuple[str, str, str, str]]] = {}
        for bus, message, signal, unit, topic in self._native.signal_refs():
            by_topic.setdefault(topic, []).append((bus, message, signal, unit))
        out = []
        for ch in self.info()["channels"]:
            entry = {k: ch[k] for k in ("topic", "schema", "message_encoding", "messages") if k in ch}
            refs = by_topic.get(ch["topic"])
            if refs:
                entry["bus"], entry["message"] = refs[0][0], refs[0][1]
                entry["signals"] = [
                    {"name": s, "qualified": f"{b}/{m}.{s}", "unit": u} for b, m, s, u in refs
                ]
            out.append(entry)
        return out

    def signal_names(self) -> list[str]:
        """Every decoded signal as ``bus/Message.signal`` (a shorter ``signal`` or
        ``Message.signal`` is accepted wherever it is not ambiguous)."""
        return [f"{b}/{m}.{s}" for b, m, s, _, _ in self._native.signal_refs()]

    def metadata(self) -> dict[str, dict[str, str]]:
        """The metadata records by name (``test_run`` among them: speed, road,
        pressure, height, rig, specimen, date)."""
        return json.loads(self._native.metadata())

    def test_run(self) -> dict[str, Any]:
        """The test-run metadata as Bellows reads it (kind, speed, road, settings)."""
        return json.loads(self._native.test_run())

    def time_range(self) -> Optional[tuple[float, float]]:
        """First and last message time, s since the Unix epoch (UTC); ``None`` for a
        file without messages. ``start``/``end`` of :meth:`signals` and the analyses
        count from the first (for a recording with a clock map, ``bellows align
        --write``, from its reference's time zero)."""
        info = self.info()
        if info.get("start_ns") is None:
            return None
        return info["start_ns"] / 1e9, info["end_ns"] / 1e9

    def signals(
        self,
        names: Union[str, Sequence[str], None] = None,
        start: Optional[float] = None,
        end: Optional[float] = None,
    ) -> pa.Table:
        """The signals ``names`` (every decoded signal when ``None``) from ``start`` to
        ``end`` (s since the recording's start), read in one pass, as a
        ``pyarrow.Table``: ``time_s`` and one float64 column per signal, named as
        asked, its unit in the field metadata (``unit``) with its qualified name
        (``signal``). ``polars.from_arrow`` and ``Table.to_pandas()`` take it as it
        is.

        Signals of one message share their rows. Signals of different messages are
        put on the union of their sample times, null where one has no sample; read
        them one message at a time to avoid that.

        A recording cut short is read up to where it is readable, with a
        :class:`BellowsWarning` that says where.
        """
        if isinstance(names, str):
            names = [names]
        time, columns, warns, start_ns = self._native.read(list(names or []), start, end)
        for w in warns:
            warnings.warn(w, BellowsWarning, stacklevel=2)
        n = len(time) // 8
        refs = {f"{b}/{m}.{s}": (b, m, s) for b, m, s, _, _ in self._native.signal_refs()}
        arrays = [pa.Array.from_buffers(pa.float64(), n, [None, pa.py_buffer(time)])]
        fields = [pa.field("time_s", pa.float64(), nullable=False, metadata={"unit": "s"})]
        for name, unit, values, valid, nulls in columns:
            buffers = [pa.py_buffer(valid) if valid is not None else None, pa.py_buffer(values)]
            arrays.append(pa.Array.from_buffers(pa.float64(), n, buffers, null_count=nulls))
            qualified = _qualified(name, refs)
            fields.append(pa.field(name, pa.float64(), metadata={"unit": unit, "signal": qualified}))
        meta = {"bellows.path": str(self.path), "bellows.start_ns": str(start_ns)}
        return pa.Table.from_arrays(arrays, schema=pa.schema(fields, metadata=meta))


def _qualified(name: str, refs: Mapping[str, tuple[str, str, str]]) -> str:
    """The ``bus/Message.signal`` a name given by the user stands for (as the reader
    resolved it, which refused an ambiguous one)."""
    if name in refs:
        return name
    for q, (bus, message, signal) in refs.items():
        if name in (signal, f"{message}.{signal}", f"{bus}/{signal}"):
            return q
    return name


# ------------------------------------------------------------------ inputs


def _is_array(x: Any) -> bool:
    return x is not None and not isinstance(x, (str, os.PathLike, Recording))


def _f64(name: str, x: ArrayLike) -> bytes:
    a = np.ascontiguousarray(np.asarray(x, dtype=np.float64))
    if a.ndim != 1:
        raise UsageError(f"{name}: give a one-dimensional array (it has shape {a.shape})")
    return a.tobytes()


def _table(name: str, columns: Mapping[str, ArrayLike], rate_hz: Optional[float], unit: str) -> Any:
    """Arrays as a table in memory: ``time_s`` at ``rate_hz`` and one column each."""
    if rate_hz is None or not rate_hz > 0:
        raise UsageError("arrays need their sample rate: give rate_hz (Hz, > 0)")
    data = {k: _f64(k, v) for k, v in columns.items()}
    n = {len(v) // 8 for v in data.values()}
    if len(n) != 1:
        raise UsageError(f"the arrays have different lengths: {sorted(len(v) // 8 for v in data.values())}")
    time = (np.arange(n.pop(), dtype=np.float64) / rate_hz).tobytes()
    return _native.Table(name, time, [(k, unit, v) for k, v in data.items()])


def _source(source: Any) -> Any:
    """A Recording, a path, or a table in memory, as the native functions take it."""
    if isinstance(source, Recording):
        return str(source.path)
    if isinstance(source, (str, os.PathLike)):
        return os.fspath(source)
    raise UsageError(
        f"give a bellows.Recording, a path to a recording or table, or arrays; not {type(source).__name__}"
    )


def _inputs(
    source: Any, signals: Mapping[str, Any], rate_hz: Optional[float], unit: str
) -> tuple[Any, dict[str, Optional[str]]]:
    """``(native source, names)`` for signal arguments that are either names in
    ``source`` or arrays (then ``source`` is ``None`` and the arrays become a table)."""
    given = {k: v for k, v in signals.items() if v is not None}
    arrays = {k: v for k, v in given.items() if _is_array(v)}
    if not arrays:
        if source is None:
            raise UsageError("give a recording or table, or the signals as arrays with rate_hz")
        return _source(source), {k: (os.fspath(v) if v is not None else None) for k, v in signals.items()}
    if len(arrays) != len(given):
        raise UsageError("give every signal as a name in a recording, or every signal as an array; not a mix")
    if source is not None:
        raise UsageError("the signals are arrays: leave the recording out (or give their names in it)")
    return _table("<arrays>", arrays, rate_hz, unit), {k: (k if k in arrays else None) for k in signals}


def options(analysis: str) -> dict[str, Any]:
    """The options of ``analysis`` (``"psd"``, ``"align"``, ``"natfreq"``, ``"leq"``,
    ``"fit_airspring"``, ``"compare"``) with their defaults: the keyword arguments
    its function takes beyond the signals, the same as the CLI's flags. They are
    declared once, in Rust (``validate::options``); nothing here repeats them.
    """
    return dict(json.loads(_native.defaults(analysis)))


def _plot(plot_dir: Optional[PathLike]) -> Optional[str]:
    return os.fspath(plot_dir) if plot_dir is not None else None


# ---------------------------------------------------------------- analyses


def psd(
    source: Any = None,
    signal: Union[str, ArrayLike, None] = None,
    *,
    rate_hz: Optional[float] = None,
    start: Optional[float] = None,
    end: Optional[float] = None,
    unit: str = "",
    plot_dir: Optional[PathLike] = None,
    **options: Unpack[PsdOptions],
) -> dict[str, Any]:
    """Welch power spectral density of one signal, with its peak in ``band_hz`` and
    its r.m.s.: the fields of ``bellows psd --json`` (``freq_hz``, ``density``,
    ``peak``, ``rms``, ``segments``, ``signal``, ``warnings``).

    ``source`` is a :class:`Recording` or a path (``signal`` is then a name), or
    ``None`` with ``signal`` an array sampled at ``rate_hz`` (in ``unit``). The
    options (``resolution_hz``, ``band_hz``) and their defaults:
    ``bellows.options("psd")``.
    """
    src, names = _inputs(source, {"signal": signal}, rate_hz, unit)
    if names["signal"] is None:
        raise UsageError("give the signal")
    return json.loads(_native.psd(src, names["signal"], start, end, rate_hz, _plot(plot_dir), **options))


def frf(
    source: Any = None,
    input: Union[str, ArrayLike, None] = None,
    output: Union[str, ArrayLike, None] = None,
    *,
    rate_hz: Optional[float] = None,
    start: Optional[float] = None,
    end: Optional[float] = None,
    unit: str = "",
    plot_dir: Optional[PathLike] = None,
    **options: Unpack[FrfOptions],
) -> dict[str, Any]:
    """The frequency response from ``input`` to ``output`` by Welch averaging: the
    fields of ``bellows frf --json`` (``freq_hz``, ``magnitude``, ``phase_deg``, their
    bands, ``coherence``, ``h1``/``h2``/``hv`` as ``[re, im]``, ``kind``: a force over a
    displacement is a ``dynamic_stiffness``, ``modal`` with ``modes``).

    ``source`` is a :class:`Recording` or a path (the signals are then names), or
    ``None`` with both signals arrays sampled at ``rate_hz`` (in ``unit``). The
    options and their defaults: ``bellows.options("frf")``.
    """
    src, names = _inputs(source, {"input": input, "output": output}, rate_hz, unit)
    if names["input"] is None or names["output"] is None:
        raise UsageError("give the input and the output")
    return json.loads(
        _native.frf(src, names["input"], names["output"], start, end, rate_hz, _plot(plot_dir), **options)
    )


def fatigue(
    source: Any = None,
    signal: Union[str, ArrayLike, None] = None,
    *,
    rate_hz: Optional[float] = None,
    start: Optional[float] = None,
    end: Optional[float] = None,
    unit: str = "",
    plot_dir: Optional[PathLike] = None,
    **options: Unpack[FatigueOptions],
) -> dict[str, Any]:
    """Durability of one signal: rainflow cycles (ASTM E1049-85 or four-point),
    Miner damage on a Basquin S-N curve, the damage-equivalent range, the rainflow
    matrices and level crossings: the fields of ``bellows fatigue --json``
    (``cycles``, ``half_cycles``, ``del_range``, ``pseudo_damage``, ``damage``,
    ``matrices``, ``damage_history``, ``signal``, ``warnings``).

    ``source`` is a :class:`Recording` or a path (``signal`` is then a name), or
    ``None`` with ``signal`` an array sampled at ``rate_hz`` (in ``unit``). The
    options (``method``, ``residue``, ``slope_m``, ``del_cycles``,
    ``reference_range``, ``reference_cycles``, ``bins``) and their defaults:
    ``bellows.options("fatigue")``.
    """
    src, names = _inputs(source, {"signal": signal}, rate_hz, unit)
    if names["signal"] is None:
        raise UsageError("give the signal")
    return json.loads(_native.fatigue(src, names["signal"], start, end, rate_hz, _plot(plot_dir), **options))


def align(
    first: Any,
    second: Any,
    signal: str,
    second_signal: Optional[str] = None,
    *,
    start: Optional[float] = None,
    end: Optional[float] = None,
    rate_hz: Optional[float] = None,
    plot_dir: Optional[PathLike] = None,
    write: bool = False,
    **options: Unpack[AlignOptions],
) -> dict[str, Any]:
    """The offset and drift between the clocks of two records of one motion: the
    fields of ``bellows align --json`` (``offset_s``, ``drift_ppm``, their
    ``offset_std_s`` and ``drift_std_ppm``, ``windows``, ``inverted``, ``warnings``).
    An event ``first`` stamps at ``t`` (s since its start), ``second`` stamps at
    ``t + offset_s + drift_ppm * 1e-6 * t``.

    ``first`` and ``second`` are each a :class:`Recording` or a path (a recording or
    a CSV/Parquet table with ``time_s``); ``signal`` is the name in the first, and in
    the second too unless ``second_signal`` is given. The options (``window_s``,
    ``windows``, ``max_drift_ppm``, ``min_correlation``) and their defaults:
    ``bellows.options("align")``. With ``write=True`` the map is stored in
    ``second`` (a recording), as ``bellows align --write`` does: every read of it
    from then on gives its times on ``first``'s clock (the report's ``written``).
    """
    return json.loads(
        _native.align(
            _source(first),
            _source(second),
            signal,
            second_signal,
            start,
            end,
            rate_hz,
            _plot(plot_dir),
            write,
            **options,
        )
    )


def natfreq(
    source: Any = None,
    signals: Union[str, ArrayLike, Sequence[str], Mapping[str, ArrayLike], None] = None,
    *,
    input: Union[str, ArrayLike, None] = None,
    rate_hz: Optional[float] = None,
    start: Optional[float] = None,
    end: Optional[float] = None,
    unit: str = "",
    plot_dir: Optional[PathLike] = None,
    **options: Unpack[NatfreqOptions],
) -> dict[str, Any]:
    """Natural frequency and damping of a free decay (the time-history method of Cai
    & Gu, the spectral peak, and with several signals the modal identification of
    several modes): the fields of ``bellows natfreq --json`` (``decay``,
    ``spectral``, ``modal``, ``signal``).

    ``signals`` is a name or a list of names in ``source``, or an array or a dict of
    name to array (sampled at ``rate_hz``) with ``source`` left out. ``input`` is
    the excitation below the body, for the FRF and an SDOF fit. The options
    (``modes``, ``method``, ``lowpass_hz``, ``band_hz``, ``resolution_hz``) and their
    defaults: ``bellows.options("natfreq")``.
    """
    if signals is None:
        raise UsageError("give the signal (or several)")
    if isinstance(signals, Mapping):
        named: dict[str, Any] = dict(signals)
    elif isinstance(signals, (list, tuple)) and signals and all(isinstance(s, str) for s in signals):
        named = {s: s for s in signals}
    else:
        # One name, or one array.
        named = {"signal": signals}
    if input is not None:
        named["input"] = input
    src, names = _inputs(source, named, rate_hz, unit)
    response = [names[k] or k for k in named if k != "input"]
    excitation = names.get("input")
    return json.loads(
        _native.natfreq(src, response, excitation, start, end, rate_hz, _plot(plot_dir), **options)
    )


def leq(
    source: Any = None,
    *,
    x: Union[str, ArrayLike, None] = None,
    y: Union[str, ArrayLike, None] = None,
    z: Union[str, ArrayLike, None] = None,
    floor: Union[str, ArrayLike, None] = None,
    rate_hz: Optional[float] = None,
    start: Optional[float] = None,
    end: Optional[float] = None,
    plot_dir: Optional[PathLike] = None,
    **options: Unpack[LeqOptions],
) -> dict[str, Any]:
    """ISO 2631-1 / GB/T 4970 ride values: per axis aw, Leq, VDV, MTVV and crest
    factor, the total, the comfort band, MSDV, the daily exposure against the EU
    directive, and SEAT % with ``floor``: the fields of ``bellows leq --json``.

    ``x``, ``y``, ``z`` (and ``floor``) are names in ``source``, or arrays at
    ``rate_hz`` with ``source`` left out; arrays are in m/s² unless ``unit="g"``.
    A recording's signal whose unit is not an acceleration is refused unless
    ``unit`` says what it is. The options (``posture``, ``unit``,
    ``exposure_hours``) and their defaults: ``bellows.options("leq")``.
    """
    axes = {"x": x, "y": y, "z": z, "floor": floor}
    arrays = any(_is_array(v) for v in axes.values())
    unit = options.get("unit")
    if arrays:
        # The arrays' unit goes on their table; the file-unit override has no file.
        options.pop("unit", None)
    src, names = _inputs(source, axes, rate_hz, (unit or "m/s²") if arrays else "")
    return json.loads(
        _native.leq(src, names["x"], names["y"], names["z"], names["floor"], start, end, rate_hz, _plot(plot_dir), **options)
    )


def fit_airspring(
    recordings: Optional[Iterable[Union[PathLike, Recording]]] = None,
    *,
    table: Optional[PathLike] = None,
    height_m: Optional[ArrayLike] = None,
    pressure_pa: Optional[ArrayLike] = None,
    load_n: Optional[ArrayLike] = None,
    rate_hz: Optional[float] = None,
    start: Optional[float] = None,
    end: Optional[float] = None,
    plot_dir: Optional[PathLike] = None,
    **options: Unpack[AirspringOptions],
) -> dict[str, Any]:
    """Air-spring characteristics, as ``bellows fit airspring --json``:

    - from MTS rig tests (``recordings``, one per test): per-test polynomials and,
      with ``model="physical"``, the joint gas-law and friction fit with its
      load-capacity table; ``model="dynamic"`` gives the dynamic stiffness of
      sinusoidal tests;
    - from a load table (``table``, a CSV or Parquet file with height, pressure and
      load columns in any unit its header names), or from the arrays ``height_m``,
      ``pressure_pa`` (gauge) and ``load_n``: the effective-area fit and the
      capacity table.

    The options (``model``, the signals ``height``, ``displacement``, ``load`` and
    ``pressure``, ``initial_height_m``, ``degree``, ``table_heights_m``,
    ``table_pressures_pa``) and their defaults: ``bellows.options("fit_airspring")``.
    """
    arrays = [v for v in (height_m, pressure_pa, load_n) if v is not None]
    if arrays:
        if len(arrays) != 3 or recordings is not None or table is not None:
            raise UsageError("give height_m, pressure_pa and load_n together, without recordings or a table")
        cols = {"height": height_m, "pressure": pressure_pa, "load": load_n}
        data = {k: _f64(k, v) for k, v in cols.items()}
        if len({len(v) for v in data.values()}) != 1:
            raise UsageError("height_m, pressure_pa and load_n have different lengths")
        n = len(data["height"]) // 8
        units = {"height": "m", "pressure": "Pa", "load": "N"}
        t = _native.Table("<arrays>", np.arange(n, dtype=np.float64).tobytes(), [(k, units[k], v) for k, v in data.items()])
        return json.loads(_native.fit_airspring_table(t, **options))
    if table is not None:
        if recordings is not None:
            raise UsageError("give rig-test recordings or a load table, not both")
        return json.loads(_native.fit_airspring_table(os.fspath(table), **options))
    if recordings is None:
        raise UsageError("give rig-test recordings, a load table, or height_m, pressure_pa and load_n")
    files = [_source(r) for r in recordings]
    return json.loads(
        _native.fit_airspring(files, start, end, rate_hz, _plot(plot_dir), **options)
    )


def compare(
    measured: Any,
    simulated: Any,
    signal: Optional[str] = None,
    *,
    sim_signal: Optional[str] = None,
    rate_hz: Optional[float] = None,
    unit: str = "",
    start: Optional[float] = None,
    end: Optional[float] = None,
    plot_dir: Optional[PathLike] = None,
    png: bool = False,
    **options: Unpack[CompareOptions],
) -> dict[str, Any]:
    """One simulated signal against a measured one: ISO/TS 18571 (corridor, phase,
    magnitude, slope), the classic error measures, band levels, and with
    ``decay_lowpass_hz`` the decays' frequency and damping, with ``damage_slope_m``
    both signals' rainflow pseudo-damage and their ratio; the fields of ``bellows
    compare --json``.

    ``measured`` and ``simulated`` are each a :class:`Recording`, a path (a
    recording, or a CSV/Parquet table from Adams or Simulink with ``time_s``), or
    an array at ``rate_hz`` (in ``unit``).
    """
    name = signal or "signal"

    def side(x: Any) -> Any:
        return _table("<arrays>", {name: x}, rate_hz, unit) if _is_array(x) else _source(x)

    if signal is None and not (_is_array(measured) and _is_array(simulated)):
        raise UsageError("give the signal to compare")
    return json.loads(
        _native.compare(
            side(measured),
            side(simulated),
            name,
            sim_signal if not _is_array(simulated) else None,
            png,
            start,
            end,
            rate_hz,
            _plot(plot_dir),
            **options,
        )
    )


# ---------------------------------------------------------------- campaigns


def campaign(
    paths: Union[PathLike, Iterable[Union[PathLike, Recording]]],
    out: PathLike,
    jobs: Optional[int] = None,
    *,
    signals: bool = True,
    engine: str = "local",
    address: Optional[str] = None,
    progress: Optional[Callable[[dict[str, Any]], None]] = None,
    staging: Optional[PathLike] = None,
) -> dict[str, Any]:
    """Every recording of a campaign analysed by its kind, then the campaign-level
    results, as ``bellows campaign --json``: ``out`` gets ``metrics.parquet``, the
    signals as a Hive-partitioned Parquet dataset (``signals/``, unless
    ``signals=False``), the tables, the joint air-spring fit and ``index.html``. Run
    again and only new or changed recordings are analysed.

    ``paths`` are files, folders or glob patterns. ``engine="local"`` uses ``jobs``
    threads (default: one per core); ``engine="ray"`` runs one Ray task per
    recording on the cluster at ``address`` (default: a local one), see
    :mod:`bellows.ray`. ``progress(event)`` gets ``{"event": "planned" |
    "analysed" | "step", ...}`` as the run goes.

    ``paths`` and ``out`` may also be pyarrow filesystem URIs, such as
    ``s3://bucket/rides/`` (every ``*.mcap`` under the prefix), an object, or a glob
    pattern; options go in the query string (``?endpoint_override=host:9000``) and
    credentials in the environment, as :func:`pyarrow.fs.FileSystem.from_uri` takes
    them. Recordings are then named by their URI; an unchanged object (same size
    and modification time as in the last run) is not fetched again. An output URI
    is worked on in the local folder ``staging`` (default: one under the temporary
    directory) and put to ``out`` file by file.
    """
    if isinstance(paths, (str, os.PathLike, Recording)):
        paths = [paths]
    inputs = [str(p.path) if isinstance(p, Recording) else os.fspath(p) for p in paths]
    out_s = os.fspath(out)
    stage = None if staging is None else os.fspath(staging)
    if engine == "local":
        if address is not None:
            raise UsageError("address is for engine='ray'")
        if stage is not None or any(_staged.is_uri(s) for s in [out_s, *inputs]):
            return _staged.campaign_local(inputs, out_s, jobs, signals, progress, stage)
        return json.loads(_native.campaign(inputs, out_s, jobs, signals, progress))
    if engine == "ray":
        from . import ray as _ray

        if jobs is not None:
            raise UsageError("jobs is for engine='local'; Ray runs one task per recording on the cluster's CPUs")
        return _ray.campaign(inputs, out_s, address=address, signals=signals, progress=progress, staging=stage)
    raise UsageError(f"engine `{engine}`: give local or ray")


__all__ = [
    "Recording",
    "psd",
    "frf",
    "fatigue",
    "align",
    "natfreq",
    "leq",
    "fit_airspring",
    "compare",
    "campaign",
    "options",
    "__version__",
    *errors.__all__,
]
