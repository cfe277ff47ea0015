//! `bellows._native`: the Rust half of the Python package (the Python half is
//! `python/bellows/`, which gives it its documented API).
//!
//! Thin on purpose: every function here converts its arguments, calls the same
//! library function as the CLI command of the same name, and hands back what the CLI's
//! `--json` prints (as JSON text, which the Python side parses), so the two cannot
//! drift apart. Errors become the `bellows.errors` exception the error's kind calls
//! for, with the CLI's message. The interpreter is released while Rust works.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;

use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use export::input::Source;
use export::table::{Cells, Table};
use validate::analyze::{self as an, Window};

mod campaign;
mod errors;

use errors::{Raise, usage};

/// A table of arrays in memory, analysed as a CSV or Parquet table would be: a
/// `time_s` column and one `name [unit]` column per signal.
#[pyclass(frozen, name = "Table", module = "bellows._native")]
struct PyTable {
    inner: Arc<Table>,
}

/// Native-endian float64s from a buffer the Python side made (`numpy.tobytes`).
fn floats(what: &str, b: &[u8]) -> PyResult<Vec<f64>> {
    if !b.len().is_multiple_of(8) {
        return Err(usage(format!("{what}: {} bytes is not a whole number of float64 values", b.len())));
    }
    Ok(b.chunks_exact(8).map(|c| f64::from_ne_bytes(c.try_into().expect("eight bytes"))).collect())
}

#[pymethods]
impl PyTable {
    /// `name` names the table in messages; `time_s` and each column's values are
    /// float64 buffers of one length.
    #[new]
    fn new(name: String, time_s: &[u8], columns: Vec<(String, String, Vec<u8>)>) -> PyResult<Self> {
        let time = floats("time_s", time_s)?;
        let mut headers = vec!["time_s".to_string()];
        let mut cells = vec![Cells::Numbers(time.clone())];
        for (column, unit, bytes) in &columns {
            let values = floats(column, bytes)?;
            if values.len() != time.len() {
                return Err(usage(format!(
                    "{name}: `{column}` has {} values and the time {}: give arrays of one length",
                    values.len(),
                    time.len()
                )));
            }
            headers.push(if unit.is_empty() { column.clone() } else { format!("{column} [{unit}]") });
            cells.push(Cells::Numbers(values));
        }
        let lines = (1..=time.len()).collect();
        Ok(PyTable { inner: Arc::new(Table { path: PathBuf::from(name), headers, columns: cells, lines }) })
    }

    /// The column headers, `time_s` first.
    fn headers(&self) -> Vec<String> {
        self.inner.headers.clone()
    }
}

/// Where an analysis reads: a path (a recording or a table file) or a [`PyTable`].
#[derive(FromPyObject)]
enum SourceArg {
    Table(Py<PyTable>),
    Path(PathBuf),
}

impl SourceArg {
    fn source(&self) -> Source {
        match self {
            SourceArg::Table(t) => Source::Memory(t.get().inner.clone()),
            SourceArg::Path(p) => Source::File(p.clone()),
        }
    }
}

/// An MCAP recording, opened (its index read) once.
#[pyclass(frozen, name = "Recording", module = "bellows._native")]
struct PyRecording {
    inner: recording::Recording,
}

/// One signal as [`PyRecording::read`] gives it: name, unit, float64 values, the
/// validity bitmap (Arrow's layout; `None` when every row has a value) and the
/// number of rows without one.
type Column<'py> = (String, String, Bound<'py, PyBytes>, Option<Bound<'py, PyBytes>>, usize);

#[pymethods]
impl PyRecording {
    #[new]
    fn new(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let inner = py.detach(|| recording::Recording::open(&path)).raise(py)?;
        Ok(PyRecording { inner })
    }

    /// The file.
    #[getter]
    fn path(&self) -> PathBuf {
        self.inner.path().to_path_buf()
    }

    /// What `bellows info --json` prints for it (from its summary, not a scan).
    fn info(&self) -> PyResult<String> {
        json(&self.inner.info())
    }

    /// The decoded signals as `[(bus, message, signal, unit, channel topic)]`.
    fn signal_refs(&self) -> Vec<(String, String, String, String, String)> {
        self.inner
            .signal_refs()
            .into_iter()
            .map(|s| {
                let topic = self.inner.channel(s.channel).map(|c| c.topic.clone()).unwrap_or_default();
                (s.bus, s.message, s.signal, s.unit, topic)
            })
            .collect()
    }

    /// Metadata records by name (what `info` shows under `metadata`).
    fn metadata(&self) -> PyResult<String> {
        let m: BTreeMap<&str, &BTreeMap<String, String>> =
            self.inner.metadata().iter().map(|(k, v)| (k.as_str(), v)).collect();
        json(&m)
    }

    /// The test-run metadata, key by key.
    fn test_run(&self) -> PyResult<String> {
        json(self.inner.test_run())
    }

    /// The signals `names` (all of them when empty) within `[start_s, end_s]` (s since
    /// the recording's start), in one pass: the union of their sample times and one
    /// column per signal, with where the readable part of a damaged file ends.
    #[allow(clippy::type_complexity)]
    #[pyo3(signature = (names, start_s=None, end_s=None))]
    fn read<'py>(
        &self,
        py: Python<'py>,
        names: Vec<String>,
        start_s: Option<f64>,
        end_s: Option<f64>,
    ) -> PyResult<(Bound<'py, PyBytes>, Vec<Column<'py>>, Vec<String>, u64)> {
        let names = if names.is_empty() { self.inner.signal_names() } else { names };
        let refs: Vec<&str> = names.iter().map(String::as_str).collect();
        let window = recording::read::Window { start_s, end_s };
        let read = py.detach(|| self.inner.read_signals(&refs, &window)).raise(py)?;
        let warnings: Vec<String> = an::damage_warning(self.inner.path(), read.stopped.as_ref()).into_iter().collect();
        let aligned = py.detach(|| recording::series::align(&read.series));
        let time = f64_bytes(py, &aligned.time_s)?;
        let mut columns = Vec::new();
        for ((name, s), (values, valid)) in names.iter().zip(&read.series).zip(aligned.columns) {
            let nulls = valid.as_ref().map_or(0, |v| v.iter().filter(|ok| !**ok).count());
            let bitmap = match &valid {
                Some(v) => Some(PyBytes::new_with(py, v.len().div_ceil(8), |buf| {
                    buf.fill(0);
                    for (k, _) in v.iter().enumerate().filter(|(_, ok)| **ok) {
                        buf[k / 8] |= 1 << (k % 8);
                    }
                    Ok(())
                })?),
                None => None,
            };
            columns.push((name.clone(), s.unit.clone(), f64_bytes(py, &values)?, bitmap, nulls));
        }
        Ok((time, columns, warnings, read.series.first().map_or(self.inner.origin_ns(), |s| s.start_ns)))
    }
}

/// `values` as native-endian float64 bytes, written straight into the Python object.
fn f64_bytes<'py>(py: Python<'py>, values: &[f64]) -> PyResult<Bound<'py, PyBytes>> {
    PyBytes::new_with(py, values.len() * 8, |buf| {
        for (out, v) in buf.chunks_exact_mut(8).zip(values) {
            out.copy_from_slice(&v.to_ne_bytes());
        }
        Ok(())
    })
}

fn lock<T>(m: &std::sync::Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

fn json<T: serde::Serialize>(value: &T) -> PyResult<String> {
    serde_json::to_string(value).map_err(|e| usage(format!("cannot put the result into JSON: {e}")))
}

/// A choice by the CLI's own spelling of it (`seated`, `both`, `physical`): the
/// library's serde names, which the CLI's value names are too.
/// A keyword argument's value as JSON: what the options types deserialize from.
fn to_json(name: &str, v: &Bound<'_, PyAny>) -> PyResult<serde_json::Value> {
    use pyo3::types::{PyBool, PyFloat, PyInt, PyList, PyString, PyTuple};
    use serde_json::Value;
    if v.is_none() {
        Ok(Value::Null)
    } else if v.is_instance_of::<PyBool>() {
        Ok(Value::Bool(v.extract()?))
    } else if v.is_instance_of::<PyInt>() {
        Ok(Value::from(v.extract::<i64>()?))
    } else if v.is_instance_of::<PyFloat>() {
        let x: f64 = v.extract()?;
        serde_json::Number::from_f64(x)
            .map(Value::Number)
            .ok_or_else(|| usage(format!("option {name}: {x} is not a finite number")))
    } else if v.is_instance_of::<PyString>() {
        Ok(Value::String(v.extract()?))
    } else if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        v.try_iter()?.map(|x| to_json(name, &x?)).collect::<PyResult<Vec<_>>>().map(Value::Array)
    } else {
        let ty = v.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
        Err(usage(format!("option {name}: a {ty} is not an option value (give a number, a string, a bool or a list)")))
    }
}

/// The options of `analysis` from the keyword arguments (`validate::options`: the
/// names, their types and their defaults are declared there, once).
fn options<O: serde::de::DeserializeOwned>(analysis: &str, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<O> {
    let mut named = serde_json::Map::new();
    for (k, v) in kwargs.into_iter().flatten() {
        let k: String = k.extract()?;
        let v = to_json(&k, &v)?;
        named.insert(k, v);
    }
    validate::options::from_named(analysis, named).map_err(|e| usage(e.to_string()))
}

/// The options of an analysis with their defaults, as JSON (`bellows.options`).
#[pyfunction]
fn defaults(analysis: &str) -> PyResult<String> {
    json(&validate::options::defaults(analysis).map_err(|e| usage(e.to_string()))?)
}

/// Welch PSD, as `bellows psd --json`.
#[pyfunction]
#[pyo3(signature = (source, signal, start_s, end_s, rate_hz, plot_dir, **options))]
#[allow(clippy::too_many_arguments)]
fn psd(
    py: Python<'_>,
    source: SourceArg,
    signal: String,
    start_s: Option<f64>,
    end_s: Option<f64>,
    rate_hz: Option<f64>,
    plot_dir: Option<PathBuf>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<String> {
    let c = an::PsdConfig {
        file: source.source(),
        signal,
        window: Window { start_s, end_s, rate_hz },
        options: self::options("psd", options)?,
        plot_dir,
    };
    let r = py.detach(|| an::psd(&c)).raise(py)?;
    json(&r)
}

/// The frequency response from `input` to `output`, as `bellows frf --json`.
#[pyfunction]
#[pyo3(signature = (source, input, output, start_s, end_s, rate_hz, plot_dir, **options))]
#[allow(clippy::too_many_arguments)]
fn frf(
    py: Python<'_>,
    source: SourceArg,
    input: String,
    output: String,
    start_s: Option<f64>,
    end_s: Option<f64>,
    rate_hz: Option<f64>,
    plot_dir: Option<PathBuf>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<String> {
    let c = validate::frf::FrfConfig {
        file: source.source(),
        input,
        output,
        window: Window { start_s, end_s, rate_hz },
        options: self::options("frf", options)?,
        plot_dir,
    };
    let r = py.detach(|| validate::frf::frf(&c)).raise(py)?;
    json(&r)
}

/// Rainflow cycles, damage and the damage-equivalent range, as `bellows fatigue --json`.
#[pyfunction]
#[pyo3(signature = (source, signal, start_s, end_s, rate_hz, plot_dir, **options))]
#[allow(clippy::too_many_arguments)]
fn fatigue(
    py: Python<'_>,
    source: SourceArg,
    signal: String,
    start_s: Option<f64>,
    end_s: Option<f64>,
    rate_hz: Option<f64>,
    plot_dir: Option<PathBuf>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<String> {
    let c = an::FatigueConfig {
        file: source.source(),
        signal,
        window: Window { start_s, end_s, rate_hz },
        options: self::options("fatigue", options)?,
        plot_dir,
    };
    let r = py.detach(|| an::fatigue(&c)).raise(py)?;
    json(&r)
}

/// The offset and drift between two records' clocks, as `bellows align --json`.
#[pyfunction]
#[pyo3(signature = (first, second, signal, second_signal, start_s, end_s, rate_hz, plot_dir, write, **options))]
#[allow(clippy::too_many_arguments)]
fn align(
    py: Python<'_>,
    first: SourceArg,
    second: SourceArg,
    signal: String,
    second_signal: Option<String>,
    start_s: Option<f64>,
    end_s: Option<f64>,
    rate_hz: Option<f64>,
    plot_dir: Option<PathBuf>,
    write: bool,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<String> {
    let c = an::AlignConfig {
        first: first.source(),
        second: second.source(),
        signal,
        second_signal,
        window: Window { start_s, end_s, rate_hz },
        options: self::options("align", options)?,
        plot_dir,
        write,
    };
    let r = py.detach(|| an::align(&c)).raise(py)?;
    json(&r)
}

/// Natural frequency, damping and body modes, as `bellows natfreq --json`.
#[pyfunction]
#[pyo3(signature = (source, signals, input, start_s, end_s, rate_hz, plot_dir, **options))]
#[allow(clippy::too_many_arguments)]
fn natfreq(
    py: Python<'_>,
    source: SourceArg,
    signals: Vec<String>,
    input: Option<String>,
    start_s: Option<f64>,
    end_s: Option<f64>,
    rate_hz: Option<f64>,
    plot_dir: Option<PathBuf>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<String> {
    let mut signals = signals.into_iter();
    let signal = signals.next().ok_or_else(|| usage("give at least one signal".into()))?;
    let c = an::NatfreqConfig {
        file: source.source(),
        signal,
        others: signals.collect(),
        input,
        window: Window { start_s, end_s, rate_hz },
        options: self::options("natfreq", options)?,
        plot_dir,
    };
    let r = py.detach(|| an::natfreq(&c)).raise(py)?;
    json(&r)
}

/// ISO 2631-1 / GB/T 4970 ride values, as `bellows leq --json`.
#[pyfunction]
#[pyo3(signature = (source, x, y, z, floor, start_s, end_s, rate_hz, plot_dir, **options))]
#[allow(clippy::too_many_arguments)]
fn leq(
    py: Python<'_>,
    source: SourceArg,
    x: Option<String>,
    y: Option<String>,
    z: Option<String>,
    floor: Option<String>,
    start_s: Option<f64>,
    end_s: Option<f64>,
    rate_hz: Option<f64>,
    plot_dir: Option<PathBuf>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<String> {
    let c = an::LeqConfig {
        file: source.source(),
        axes: [x, y, z],
        window: Window { start_s, end_s, rate_hz },
        options: self::options("leq", options)?,
        plot_dir,
        floor,
    };
    let r = py.detach(|| an::leq(&c)).raise(py)?;
    json(&r)
}

/// The air-spring fit over rig tests, as `bellows fit airspring --json`.
#[pyfunction]
#[pyo3(signature = (files, start_s, end_s, rate_hz, plot_dir, **options))]
fn fit_airspring(
    py: Python<'_>,
    files: Vec<PathBuf>,
    start_s: Option<f64>,
    end_s: Option<f64>,
    rate_hz: Option<f64>,
    plot_dir: Option<PathBuf>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<String> {
    let c = an::AirspringConfig {
        files,
        window: Window { start_s, end_s, rate_hz },
        options: self::options("fit_airspring", options)?,
        plot_dir,
    };
    let r = py.detach(|| an::airspring(&c)).raise(py)?;
    json(&r)
}

/// The effective-area fit of a load table, as `bellows fit airspring --table --json`
/// (of the options, it uses the degree).
#[pyfunction]
#[pyo3(signature = (source, **options))]
fn fit_airspring_table(py: Python<'_>, source: SourceArg, options: Option<&Bound<'_, PyDict>>) -> PyResult<String> {
    let o: an::AirspringOptions = self::options("fit_airspring", options)?;
    let r = py
        .detach(|| match source.source() {
            Source::File(p) => an::airspring_table(&p, o.degree),
            Source::Memory(t) => an::airspring_table_of(&t, o.degree),
        })
        .raise(py)?;
    json(&r)
}

/// One simulated signal against a measured one, as `bellows compare --json`.
#[pyfunction]
#[pyo3(signature = (measured, simulated, signal, sim_signal, png, start_s, end_s, rate_hz, plot_dir, **options))]
#[allow(clippy::too_many_arguments)]
fn compare(
    py: Python<'_>,
    measured: SourceArg,
    simulated: SourceArg,
    signal: String,
    sim_signal: Option<String>,
    png: bool,
    start_s: Option<f64>,
    end_s: Option<f64>,
    rate_hz: Option<f64>,
    plot_dir: Option<PathBuf>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<String> {
    let o: validate::compare::CompareOptions = self::options("compare", options)?;
    let c = validate::compare::CompareConfig {
        measured: measured.source(),
        simulated: simulated.source(),
        signal,
        sim_signal,
        window: Window { start_s, end_s, rate_hz },
        options: validate::compare::CompareOptions { plot_dir, png, ..o },
    };
    let r = py.detach(|| validate::compare::compare(&c)).raise(py)?;
    json(&r)
}

/// The version of the Bellows crates this module was built from.
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

/// The Rust half of the `bellows` package.
#[pymodule]
mod _native {
    #[pymodule_export]
    use super::{
        PyRecording, PyTable, align, compare, defaults, fatigue, fit_airspring, fit_airspring_table, frf, leq, natfreq,
        psd, version,
    };

    #[pymodule_export]
    use super::campaign::{CampaignPlan, campaign, find_recordings, reuse, run_task};
}
