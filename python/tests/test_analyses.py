"""The analyses from Python: on a recording they return exactly what the CLI's
``--json`` prints for the same file; on arrays they recover known values (ISO 8041-1
weighting factors, a damped oscillator's parameters, an effective-area law)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

import bellows
from conftest import cli_error, cli_json

# The drop test's responses, as the campaign takes them: the middle seat first, then
# the other seats and both axles.
SEATS_Z = ["seat_middle_z_m_s2", "seat_front_z_m_s2", "seat_rear_z_m_s2", "axle_front_z_m_s2", "axle_rear_z_m_s2"]


def test_leq_equals_the_cli(recs: dict[str, Path]) -> None:
    rec = bellows.Recording(recs["ride"])
    got = bellows.leq(rec, x="seat_rear_x_m_s2", y="seat_rear_y_m_s2", z="seat_rear_z_m_s2", start=2.0)
    want = cli_json(
        "leq", recs["ride"], "--x", "seat_rear_x_m_s2", "--y", "seat_rear_y_m_s2", "--z", "seat_rear_z_m_s2", "--start", "2"
    )
    assert got == want
    assert 0.05 < got["total_aw_m_s2"] < 2.0 and len(got["axes"]) == 3


def test_psd_equals_the_cli(recs: dict[str, Path]) -> None:
    got = bellows.psd(str(recs["ride"]), "seat_front_z_m_s2", resolution_hz=0.1, band_hz=(0.5, 20.0))
    want = cli_json("psd", recs["ride"], "--signal", "seat_front_z_m_s2", "--resolution-hz", "0.1", "--band-hz", "0.5,20")
    assert got == want
    assert 0.5 <= got["peak"]["freq_hz"] <= 20.0


def test_frf_equals_the_cli(recs: dict[str, Path]) -> None:
    args = dict(resolution_hz=0.25, band_hz=(0.5, 20.0))
    got = bellows.frf(recs["ride"], "floor_rear_z_m_s2", "seat_rear_z_m_s2", **args)
    want = cli_json(
        "frf", recs["ride"], "--input", "floor_rear_z_m_s2", "--output", "seat_rear_z_m_s2",
        "--resolution-hz", "0.25", "--band-hz", "0.5,20",
    )
    assert got == want
    assert got["kind"] == "transmissibility"


def test_frf_of_arrays_recovers_a_gain_and_its_modes_on_request() -> None:
    rng = np.random.default_rng(3)
    x = rng.standard_normal(40_000)
    r = bellows.frf(input=x, output=-2.5 * x, rate_hz=100.0, resolution_hz=0.5, band_hz=(1.0, 40.0))
    assert np.allclose(r["magnitude"], 2.5, rtol=1e-12)
    assert np.allclose(np.abs(r["phase_deg"]), 180.0, atol=1e-9)
    assert min(r["coherence"]) > 1 - 1e-12
    with pytest.raises(bellows.UsageError, match="frf has no option `windows`"):
        bellows.frf(input=x, output=x, rate_hz=100.0, windows="hann")  # type: ignore[call-arg]


def test_natfreq_equals_the_cli_with_the_body_modes(recs: dict[str, Path]) -> None:
    args = dict(method="decay", lowpass_hz=4.0, resolution_hz=0.1, modes=2)
    got = bellows.natfreq(recs["drop"], SEATS_Z, **args)
    want = cli_json(
        "natfreq", recs["drop"], *[a for s in SEATS_Z for a in ("--signal", s)],
        "--method", "decay", "--lowpass-hz", "4", "--resolution-hz", "0.1", "--modes", "2",
    )
    assert got == want
    freqs = sorted(m["natural_freq_hz"] for m in got["modal"]["modes"])
    # The half-car model's body modes (bounce 1.277 Hz, pitch 1.522 Hz; issue 18).
    assert len(freqs) == 2 and abs(freqs[0] - 1.277) / 1.277 < 0.02 and abs(freqs[1] - 1.522) / 1.522 < 0.02


def test_fit_airspring_equals_the_cli(recs: dict[str, Path]) -> None:
    files = sorted(recs["rig"].glob("*.mcap"))
    assert len(files) == 9
    got = bellows.fit_airspring(files)
    want = cli_json("fit", "airspring", *files)
    assert got == want
    assert got["physical"] is not None and len(got["empirical"]) == 9


def test_compare_equals_the_cli(recs: dict[str, Path]) -> None:
    # The rear seat against the front one of the same ride: a comparison with a real
    # difference, whose numbers the CLI gives too.
    got = bellows.compare(recs["ride"], recs["ride"], "seat_front_z_m_s2", sim_signal="seat_rear_z_m_s2", end=10.0)
    want = cli_json(
        "compare", recs["ride"], recs["ride"], "--signal", "seat_front_z_m_s2", "--sim-signal", "seat_rear_z_m_s2", "--end", "10"
    )
    assert got == want


def test_align_equals_the_cli_and_finds_a_known_clock(tmp_path: Path) -> None:
    # One motion (sinusoids 0.2 to 5 Hz) on two clocks, the second 250 ms ahead and
    # 100 ppm fast, at 200 and 100 Hz.
    def motion(t: np.ndarray) -> np.ndarray:
        return sum(np.sin(2 * np.pi * 0.2 * 1.25**k * t + 0.9 * k * k) for k in range(15))

    def table(path: Path, rate_hz: float, offset_s: float, drift: float) -> None:
        clock = np.arange(int(60 * rate_hz)) / rate_hz
        values = motion((clock - offset_s) / (1 + drift))
        np.savetxt(path, np.column_stack([clock, values]), delimiter=",", header="time_s,disp_m", comments="", fmt="%.6f")

    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    table(a, 200.0, 0.0, 0.0)
    table(b, 100.0, 0.25, 100e-6)
    got = bellows.align(a, b, "disp_m", window_s=5.0)
    want = cli_json("align", a, b, "--signal", "disp_m", "--window-s", "5")
    assert got == want
    assert abs(got["offset_s"] - 0.25) < 1e-4 and abs(got["drift_ppm"] - 100.0) < 2.0, got


def test_fatigue_of_an_array_equals_the_cli_on_its_table(tmp_path: Path) -> None:
    # The ASTM E1049-85 example (Table 4: 4 cycles, 6 of them half) and a random load.
    got = bellows.fatigue(signal=np.array([-2.0, 1, -3, 5, -1, 3, -4, 4, -2]), rate_hz=1.0, unit="N", slope_m=2.0)
    assert (got["cycles"], got["half_cycles"], got["pseudo_damage"]) == (4.0, 6, 151.0)
    # Miner on an S-N table through 10 N at 1e4 cycles (slope 2 in log-log): C = 1e6.
    sn = tmp_path / "sn.csv"
    sn.write_text("range_n,cycles\n1,1e6\n10,1e4\n")
    on_table = bellows.fatigue(signal=np.array([-2.0, 1, -3, 5, -1, 3, -4, 4, -2]), rate_hz=1.0, unit="N", sn_file=str(sn))
    assert on_table["damage"] == pytest.approx(151e-6, rel=1e-12)
    rng = np.random.default_rng(5)
    x = np.cumsum(rng.standard_normal(20000)) * 10.0
    table = tmp_path / "load.csv"
    t = np.arange(len(x)) / 200.0
    np.savetxt(table, np.column_stack([t, x]), delimiter=",", header="time_s,load_n", comments="", fmt="%.17g")
    got = bellows.fatigue(signal=x, rate_hz=200.0, unit="N", method="four-point", residue="repeat", slope_m=3.0)
    want = cli_json("fatigue", table, "--signal", "load_n", "--method", "four-point", "--residue", "repeat", "--slope-m", "3")
    for key in ["cycles", "half_cycles", "max_range", "pseudo_damage", "del_range", "max_residue"]:
        assert got[key] == want[key], key
    assert got["matrices"] == want["matrices"]


def test_align_write_puts_the_recording_on_the_tables_clock(recs: dict[str, Path], tmp_path: Path) -> None:
    # The ride's seat acceleration, as a logger on a clock 50 ms behind and 80 ppm
    # slow would have it: the table is the reference, the recording (a copy) gets the
    # map, and every read of it afterwards is on the table's clock.
    ride = tmp_path / "ride.mcap"
    shutil.copy(recs["ride"], ride)
    t = bellows.Recording(ride).signals("seat_front_z_m_s2")
    time, values = t["time_s"].to_numpy(), t["seat_front_z_m_s2"].to_numpy()
    ref = tmp_path / "logger.csv"
    clock = time - 0.05 - 80e-6 * time
    np.savetxt(ref, np.column_stack([clock, values]), delimiter=",", header="time_s,seat_front_z_m_s2", comments="", fmt="%.9f")
    with pytest.raises(bellows.UsageError) as e:
        bellows.align(ride, ref, "seat_front_z_m_s2", write=True)
    assert "is a table" in str(e.value)
    got = bellows.align(ref, ride, "seat_front_z_m_s2", window_s=5.0, write=True)
    # The recording's clock is ahead: 0.05 s at the table's zero, and fast by
    # 80 ppm (to first order).
    assert abs(got["offset_s"] - 0.05) < 1e-4 and abs(got["drift_ppm"] - 80.0) < 2.0, got
    assert got["written"]["offset_s"] == got["offset_s"]
    assert bellows.Recording(ride).info()["time_map"]["reference"] == "logger.csv"
    again = bellows.align(ref, ride, "seat_front_z_m_s2", window_s=5.0)
    assert abs(again["offset_s"]) < 1e-4 and abs(again["drift_ppm"]) < 2.0, again
    assert "written" not in again


def test_a_missing_signal_raises_the_cli_message(recs: dict[str, Path]) -> None:
    with pytest.raises(bellows.SignalNotFoundError) as e:
        bellows.leq(recs["ride"], z="seat_roof_z_m_s2")
    assert str(e.value) == cli_error("leq", recs["ride"], "--z", "seat_roof_z_m_s2")


def test_a_signal_that_is_no_acceleration_is_refused_as_the_cli_refuses_it(recs: dict[str, Path]) -> None:
    rig = sorted(recs["rig"].glob("*.mcap"))[0]
    with pytest.raises(bellows.DataError) as e:
        bellows.leq(rig, z="load_n")
    assert isinstance(e.value, ValueError)
    assert str(e.value) == cli_error("leq", rig, "--z", "load_n")


def test_leq_on_arrays_gives_the_iso_8041_weighting_of_a_sine() -> None:
    # ISO 8041-1:2017 Annex B: Wk = 1.054 at 10^0.8 Hz (6.31 Hz). A sine of amplitude
    # 1 m/s² there has aw = 1.054 / sqrt(2).
    rate, f = 1280.0, 10**0.8
    t = np.arange(int(60 * rate)) / rate
    r = bellows.leq(z=np.sin(2 * math.pi * f * t), rate_hz=rate)
    aw = 1.054 / math.sqrt(2)
    assert abs(r["total_aw_m_s2"] - aw) / aw < 0.005, r["total_aw_m_s2"]
    assert abs(r["total_leq_db"] - 20 * math.log10(aw / 1e-6)) < 0.05
    # The same acceleration in g is converted.
    g = bellows.leq(z=np.sin(2 * math.pi * f * t) / 9.80665, rate_hz=rate, unit="g")
    assert math.isclose(g["total_aw_m_s2"], r["total_aw_m_s2"], rel_tol=1e-9)


def test_psd_on_arrays_finds_the_sine_and_its_rms() -> None:
    rate, f, a = 200.0, 3.0, 2.0
    t = np.arange(int(120 * rate)) / rate
    rng = np.random.default_rng(7)
    x = a * np.sin(2 * math.pi * f * t) + 0.05 * rng.standard_normal(t.size)
    r = bellows.psd(signal=x, rate_hz=rate, resolution_hz=0.1, band_hz=(0.5, 50.0))
    assert abs(r["peak"]["freq_hz"] - f) <= 0.1
    want = math.sqrt(a**2 / 2 + 0.05**2)
    assert abs(r["rms"] - want) / want < 0.01


def test_natfreq_on_arrays_recovers_a_damped_oscillator() -> None:
    # A free decay of known natural frequency and damping ratio, with 1 % noise.
    rate, fn, zeta = 256.0, 1.4, 0.2
    t = np.arange(int(10 * rate)) / rate
    wn = 2 * math.pi * fn
    wd = wn * math.sqrt(1 - zeta**2)
    x = np.exp(-zeta * wn * t) * np.cos(wd * t)
    x += 0.01 * np.random.default_rng(3).standard_normal(t.size)
    r = bellows.natfreq(signals=x, rate_hz=rate, method="decay", lowpass_hz=4.0)
    assert abs(r["decay"]["natural_freq_hz"] - fn) / fn < 0.02, r["decay"]
    assert abs(r["decay"]["damping_ratio"] - zeta) / zeta < 0.15, r["decay"]


def test_compare_on_arrays_rates_a_copy_1_and_a_scaled_copy_lower() -> None:
    rate = 1000.0
    t = np.arange(int(2 * rate)) / rate
    x = np.sin(2 * math.pi * 2 * t) * np.exp(-t)
    same = bellows.compare(x, x.copy(), rate_hz=rate)
    assert same["iso18571"]["overall"] == pytest.approx(1.0, abs=1e-9)
    scaled = bellows.compare(x, 1.2 * x, rate_hz=rate)
    assert scaled["iso18571"]["magnitude"] < 1.0 and scaled["iso18571"]["overall"] < 1.0
    # Rig against road: every rainflow range scales with the load, so the
    # pseudo-damage ratio for slope 5 is 1.2^5.
    assert scaled.get("pseudo_damage") is None
    rated = bellows.compare(x, 1.2 * x, rate_hz=rate, damage_slope_m=5.0)
    assert rated["pseudo_damage"]["ratio"] == pytest.approx(1.2**5, rel=1e-9)


def test_fit_airspring_on_arrays_recovers_the_effective_area() -> None:
    # Load = p * Ae(h) with Ae = 0.06 - 0.05 h (m²): the fit's capacity at a table
    # point is that load over g.
    h = np.repeat([0.24, 0.29, 0.34, 0.415], 3)
    p = np.tile([0.3e6, 0.5e6, 0.8e6], 4)
    load = p * (0.06 - 0.05 * h)
    r = bellows.fit_airspring(height_m=h, pressure_pa=p, load_n=load, degree=1)
    heights, pressures = r["heights_m"], r["pressures_pa"]
    for i, hh in enumerate(heights):
        for j, pp in enumerate(pressures):
            want = pp * (0.06 - 0.05 * hh) / 9.80665
            assert abs(r["capacity_kg"][i][j] - want) / want < 1e-6


def test_nan_in_arrays_is_a_data_error_naming_the_sample() -> None:
    x = np.sin(np.arange(5000) / 50.0)
    x[1234] = np.nan
    with pytest.raises(bellows.DataError) as e:
        bellows.psd(signal=x, rate_hz=100.0)
    assert "<arrays>" in str(e.value) and "signal" in str(e.value)


def test_arrays_without_a_rate_are_a_usage_error() -> None:
    with pytest.raises(bellows.UsageError, match="rate_hz"):
        bellows.leq(z=np.zeros(100))
