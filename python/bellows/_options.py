"""The analyses' keyword options, for type checkers: names and types only.

The options and their defaults are declared once, in Rust (``validate::options``);
``bellows.options(name)`` gives the defaults, and python/tests checks that these
dictionaries name the same options with types their defaults have.
"""

from __future__ import annotations

from typing import Optional, TypedDict


class PsdOptions(TypedDict, total=False):
    resolution_hz: float
    band_hz: tuple[float, float]


class FrfOptions(TypedDict, total=False):
    estimator: str
    resolution_hz: float
    window: str
    overlap: float
    band_hz: tuple[float, float]
    confidence: float
    modes: int


class AlignOptions(TypedDict, total=False):
    window_s: float
    windows: int
    max_drift_ppm: float
    min_correlation: float


class NatfreqOptions(TypedDict, total=False):
    modes: Optional[int]
    method: str
    lowpass_hz: float
    band_hz: tuple[float, float]
    resolution_hz: float


class LeqOptions(TypedDict, total=False):
    posture: str
    unit: Optional[str]
    exposure_hours: float


class AirspringOptions(TypedDict, total=False):
    model: str
    height: Optional[str]
    displacement: str
    initial_height_m: Optional[float]
    load: str
    pressure: str
    degree: int
    table_heights_m: list[float]
    table_pressures_pa: list[float]


class CompareOptions(TypedDict, total=False):
    align: bool
    decay_lowpass_hz: Optional[float]
    damage_slope_m: Optional[float]


class FatigueOptions(TypedDict, total=False):
    method: str
    residue: str
    slope_m: float
    del_cycles: float
    reference_range: Optional[float]
    reference_cycles: float
    sn_file: Optional[str]
    bins: int
    psd_resolution_hz: float


#: The options dictionary of each analysis, by the name ``bellows.options`` takes.
BY_ANALYSIS = {
    "psd": PsdOptions,
    "frf": FrfOptions,
    "align": AlignOptions,
    "natfreq": NatfreqOptions,
    "leq": LeqOptions,
    "fit_airspring": AirspringOptions,
    "compare": CompareOptions,
    "fatigue": FatigueOptions,
}
