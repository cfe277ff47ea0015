"""The analyses' options are declared once, in Rust: the CLI's flags, the keyword
arguments and the type checkers' dictionaries (bellows/_options.py) all name the
same options, with the same defaults."""

from __future__ import annotations

import re
import typing
from typing import Any

import pytest

import bellows
from bellows import _options
from conftest import cli

# The CLI command of each analysis.
COMMANDS = {"psd": ["psd"], "frf": ["frf"], "align": ["align"], "natfreq": ["natfreq"], "leq": ["leq"], "fit_airspring": ["fit", "airspring"], "compare": ["compare"], "fatigue": ["fatigue"]}


def fits(value: Any, hint: Any) -> bool:
    """Whether a default (as JSON gives it) is of the annotated type."""
    if value is None:
        return type(None) in typing.get_args(hint)
    origin = typing.get_origin(hint)
    if origin is typing.Union:
        return any(fits(value, h) for h in typing.get_args(hint) if h is not type(None))
    if origin in (tuple, list):
        return isinstance(value, list) and all(isinstance(v, (int, float)) for v in value)
    if hint is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    return isinstance(value, hint)


@pytest.mark.parametrize("analysis", sorted(COMMANDS))
def test_the_typed_options_name_what_the_binding_takes(analysis: str) -> None:
    defaults = bellows.options(analysis)
    hints = typing.get_type_hints(_options.BY_ANALYSIS[analysis])
    assert sorted(hints) == sorted(defaults)
    for name, value in defaults.items():
        assert fits(value, hints[name]), f"{analysis}: {name} = {value!r} is not {hints[name]}"


def numbers(text: str) -> list[float]:
    return [float(x) for x in re.split(r"[,\s]+", text.strip()) if x]


@pytest.mark.parametrize("analysis", sorted(COMMANDS))
def test_the_cli_shows_the_same_defaults(analysis: str) -> None:
    help = cli(*COMMANDS[analysis], "--help").stdout
    for name, value in bellows.options(analysis).items():
        flag = "--" + name.replace("_", "-")
        assert flag in help, f"{flag} not in `bellows {' '.join(COMMANDS[analysis])} --help`"
        if value is None or value is False:
            continue
        # The help of the flag runs to the next flag; its default is in it.
        part = help[help.index(flag) :].split("\n      --")[0]
        shown = re.search(r"\[default: ([^\]]*)\]", part)
        assert shown, f"{flag} shows no default:\n{part}"
        if isinstance(value, str):
            assert shown.group(1) == value
        else:
            assert numbers(shown.group(1)) == pytest.approx(value if isinstance(value, list) else [value])


def test_an_unknown_option_names_the_ones_there_are() -> None:
    with pytest.raises(bellows.UsageError, match=r"psd has no option `resolution`; its options are band_hz, resolution_hz"):
        bellows.psd(signal=[0.0] * 1000, rate_hz=100.0, resolution=0.1)  # type: ignore[call-arg]
    with pytest.raises(bellows.UsageError, match=r"0 <= low < high"):
        bellows.psd(signal=[0.0] * 1000, rate_hz=100.0, band_hz=(5.0, 1.0))
