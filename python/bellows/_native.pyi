# Type stubs of the Rust extension (python/src/). The public API is bellows/__init__.py;
# mypy's stubtest checks these against the built module (python/test.sh).
from os import PathLike
from collections.abc import Mapping, Sequence
from typing import Any, Callable, Optional, Union, final

from typing_extensions import Unpack

from bellows._options import (
    AirspringOptions,
    AlignOptions,
    CompareOptions,
    FatigueOptions,
    FrfOptions,
    LeqOptions,
    NatfreqOptions,
    PsdOptions,
)

__all__ = [
    "CampaignPlan",
    "Recording",
    "Table",
    "align",
    "campaign",
    "compare",
    "defaults",
    "fatigue",
    "find_recordings",
    "fit_airspring",
    "fit_airspring_table",
    "frf",
    "leq",
    "natfreq",
    "psd",
    "reuse",
    "run_task",
    "version",
]

_Path = Union[str, PathLike[str]]
_Source = Union[str, PathLike[str], "Table"]
_Column = tuple[str, str, bytes, Optional[bytes], int]

def version() -> str: ...

@final
class Table:
    def __new__(cls, name: str, time_s: bytes, columns: list[tuple[str, str, bytes]]) -> Table: ...
    def headers(self) -> list[str]: ...

@final
class Recording:
    def __new__(cls, path: _Path) -> Recording: ...
    @property
    def path(self) -> str: ...
    def info(self) -> str: ...
    def signal_refs(self) -> list[tuple[str, str, str, str, str]]: ...
    def metadata(self) -> str: ...
    def test_run(self) -> str: ...
    def read(
        self, names: list[str], start_s: Optional[float] = None, end_s: Optional[float] = None
    ) -> tuple[bytes, list[_Column], list[str], int]: ...

def psd(
    source: _Source,
    signal: str,
    start_s: Optional[float],
    end_s: Optional[float],
    rate_hz: Optional[float],
    plot_dir: Optional[_Path],
    **options: Unpack[PsdOptions],
) -> str: ...
def frf(
    source: _Source,
    input: str,
    output: str,
    start_s: Optional[float],
    end_s: Optional[float],
    rate_hz: Optional[float],
    plot_dir: Optional[_Path],
    **options: Unpack[FrfOptions],
) -> str: ...
def fatigue(
    source: _Source,
    signal: str,
    start_s: Optional[float],
    end_s: Optional[float],
    rate_hz: Optional[float],
    plot_dir: Optional[_Path],
    **options: Unpack[FatigueOptions],
) -> str: ...
def align(
    first: _Source,
    second: _Source,
    signal: str,
    second_signal: Optional[str],
    start_s: Optional[float],
    end_s: Optional[float],
    rate_hz: Optional[float],
    plot_dir: Optional[_Path],
    write: bool,
    **options: Unpack[AlignOptions],
) -> str: ...
def natfreq(
    source: _Source,
    signals: list[str],
    input: Optional[str],
    start_s: Optional[float],
    end_s: Optional[float],
    rate_hz: Optional[float],
    plot_dir: Optional[_Path],
    **options: Unpack[NatfreqOptions],
) -> str: ...
def leq(
    source: _Source,
    x: Optional[str],
    y: Optional[str],
    z: Optional[str],
    floor: Optional[str],
    start_s: Optional[float],
    end_s: Optional[float],
    rate_hz: Optional[float],
    plot_dir: Optional[_Path],
    **options: Unpack[LeqOptions],
) -> str: ...
def fit_airspring(
    files: list[_Path],
    start_s: Optional[float],
    end_s: Optional[float],
    rate_hz: Optional[float],
    plot_dir: Optional[_Path],
    **options: Unpack[AirspringOptions],
) -> str: ...
def fit_airspring_table(source: _Source, **options: Unpack[AirspringOptions]) -> str: ...
def compare(
    measured: _Source,
    simulated: _Source,
    signal: str,
    sim_signal: Optional[str],
    png: bool,
    start_s: Optional[float],
    end_s: Optional[float],
    rate_hz: Optional[float],
    plot_dir: Optional[_Path],
    **options: Unpack[CompareOptions],
) -> str: ...
def defaults(analysis: str) -> str: ...
def campaign(
    inputs: list[str],
    out: _Path,
    jobs: Optional[int],
    signals: bool,
    progress: Optional[Callable[[dict[str, Any]], Any]],
) -> str: ...

@final
class CampaignPlan:
    def __new__(
        cls, inputs: list[str], out: _Path, signals: bool, names: Optional[Sequence[_Path]] = None
    ) -> CampaignPlan: ...
    def tasks(self) -> list[str]: ...
    def note(self, path: _Path, outcome: str) -> None: ...
    def finish(
        self, outcomes: Sequence[tuple[_Path, str]], copies: Optional[Mapping[str, str]] = None
    ) -> str: ...

def run_task(task: str, threads: Optional[int] = None) -> str: ...
def reuse(task: str) -> Optional[str]: ...
def find_recordings(inputs: list[str], out: _Path) -> list[str]: ...
