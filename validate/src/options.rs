//! The options of each analysis, declared once. The CLI flattens them into its
//! arguments (the `clap` feature), configuration files deserialize them (serde, with
//! every field defaulted), and the Python binding fills them from keyword arguments
//! ([`defaults`] lists their names and defaults; the package's stub is checked against
//! it). A default written anywhere else is a second definition.
//!
//! What an analysis reads (the file, the signal names) and where it writes (plots)
//! are not options: they are the config's own fields.

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize};

use crate::ValidateError;
pub use identify::comfort::Posture;
pub use identify::spectral::{FrfEstimator, Taper};

/// A frequency band, Hz: `LOW,HIGH` on the command line, `[low, high]` in a config
/// file or from Python; `0 <= low < high` whichever way it comes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Band(pub f64, pub f64);

impl Band {
    /// The band as the numerics take it.
    pub fn hz(self) -> (f64, f64) {
        (self.0, self.1)
    }

    fn checked(low: f64, high: f64) -> Result<Band, String> {
        if low >= 0.0 && high > low && high.is_finite() {
            Ok(Band(low, high))
        } else {
            Err(format!("the band {low},{high} Hz needs 0 <= low < high"))
        }
    }
}

impl fmt::Display for Band {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{},{}", self.0, self.1)
    }
}

impl FromStr for Band {
    type Err = String;

    fn from_str(s: &str) -> Result<Band, String> {
        let (a, b) = s.split_once(',').ok_or("give the band as LOW,HIGH in Hz, e.g. 0.5,3")?;
        let num =
            |t: &str, what: &str| t.trim().parse::<f64>().map_err(|_| format!("{what} `{}` is not a number", t.trim()));
        Band::checked(num(a, "LOW")?, num(b, "HIGH")?)
    }
}

impl<'de> Deserialize<'de> for Band {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Band, D::Error> {
        let (low, high) = <(f64, f64)>::deserialize(d)?;
        Band::checked(low, high).map_err(serde::de::Error::custom)
    }
}

/// Which part of a signal to analyse.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct Window {
    /// Start of the analysed window, s since the recording's (or table's) start.
    #[cfg_attr(feature = "clap", arg(long = "start", value_name = "S"))]
    pub start_s: Option<f64>,
    /// End of the analysed window, s since the start.
    #[cfg_attr(feature = "clap", arg(long = "end", value_name = "S"))]
    pub end_s: Option<f64>,
    /// Sample rate to assume instead of the one the time stamps give, Hz.
    #[cfg_attr(feature = "clap", arg(long))]
    pub rate_hz: Option<f64>,
}

/// How `bellows psd` estimates the density.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct PsdOptions {
    /// Frequency resolution, Hz (sets the Welch segment length).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = PsdOptions::default().resolution_hz))]
    pub resolution_hz: f64,
    /// Band in which to report the peak, Hz, as LOW,HIGH.
    #[cfg_attr(feature = "clap", arg(long, alias = "band", value_name = "LOW,HIGH",
        default_value_t = PsdOptions::default().band_hz))]
    pub band_hz: Band,
}

impl Default for PsdOptions {
    fn default() -> PsdOptions {
        PsdOptions { resolution_hz: 0.05, band_hz: Band(0.3, 80.0) }
    }
}

/// How `bellows frf` estimates a frequency response.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct FrfOptions {
    /// The estimate reported (and plotted): h1 (noise on the output), h2 (noise on the
    /// input) or hv (on both); all three are in --json.
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value_t = FrfOptions::default().estimator))]
    pub estimator: FrfEstimator,
    /// Frequency resolution, Hz (sets the Welch segment length).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = FrfOptions::default().resolution_hz))]
    pub resolution_hz: f64,
    /// The window of each segment.
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value_t = FrfOptions::default().window))]
    pub window: Taper,
    /// Overlap of neighbouring segments, as a fraction of one.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = FrfOptions::default().overlap))]
    pub overlap: f64,
    /// Band reported (and fitted for modes), Hz, as LOW,HIGH.
    #[cfg_attr(feature = "clap", arg(long, alias = "band", value_name = "LOW,HIGH",
        default_value_t = FrfOptions::default().band_hz))]
    pub band_hz: Band,
    /// Probability of the confidence bands.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = FrfOptions::default().confidence))]
    pub confidence: f64,
    /// Modes to fit to the FRF (LSCF with a stabilisation diagram); 0: none.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = FrfOptions::default().modes))]
    pub modes: usize,
}

impl Default for FrfOptions {
    fn default() -> FrfOptions {
        FrfOptions {
            estimator: FrfEstimator::H1,
            resolution_hz: 0.1,
            window: Taper::Hann,
            overlap: 0.5,
            band_hz: Band(0.5, 25.0),
            confidence: 0.95,
            modes: 0,
        }
    }
}

/// How `bellows align` searches for the offset and drift between two clocks; the
/// defaults are [`identify::align::Settings`]'s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct AlignOptions {
    /// Length of each window compared, s (longer: steadier with noise; shorter: more
    /// windows, less of the drift within each).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = AlignOptions::default().window_s))]
    pub window_s: f64,
    /// Most windows spread over the overlap.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = AlignOptions::default().windows))]
    pub windows: usize,
    /// Largest drift between the clocks searched, ppm.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = AlignOptions::default().max_drift_ppm))]
    pub max_drift_ppm: f64,
    /// Windows whose correlation peak is lower are left out of the fit.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = AlignOptions::default().min_correlation))]
    pub min_correlation: f64,
}

impl Default for AlignOptions {
    fn default() -> AlignOptions {
        let s = identify::align::Settings::default();
        AlignOptions {
            window_s: s.window_s,
            windows: s.windows,
            max_drift_ppm: s.max_drift_ppm,
            min_correlation: s.min_correlation,
        }
    }
}

impl AlignOptions {
    /// The numerics' settings.
    pub fn settings(&self) -> identify::align::Settings {
        identify::align::Settings {
            window_s: self.window_s,
            windows: self.windows,
            max_drift_ppm: self.max_drift_ppm,
            min_correlation: self.min_correlation,
        }
    }
}

/// Which natural-frequency methods to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum NatfreqMethod {
    /// The time-history method on a free decay (Cai & Gu).
    Decay,
    /// The spectral peak, with an SDOF fit when the input is given.
    Spectral,
    /// Both.
    Both,
}

/// How `bellows natfreq` finds the modes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct NatfreqOptions {
    /// Modes the modal identification (ERA over all the signals given) reports: the
    /// stable ones in the band that carry the most of the decay [default: 2 with more
    /// than one signal; with one signal, the modal identification runs only when this
    /// is given].
    #[cfg_attr(feature = "clap", arg(long))]
    pub modes: Option<usize>,
    /// decay (time history of a free decay), spectral, or both.
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value_t = NatfreqOptions::default().method))]
    pub method: NatfreqMethod,
    /// Low-pass before peak picking, Hz (Cai & Gu: 20).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = NatfreqOptions::default().lowpass_hz))]
    pub lowpass_hz: f64,
    /// Where to look for the mode, Hz, as LOW,HIGH.
    #[cfg_attr(feature = "clap", arg(long, alias = "band", value_name = "LOW,HIGH",
        default_value_t = NatfreqOptions::default().band_hz))]
    pub band_hz: Band,
    /// Spectral resolution, Hz.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = NatfreqOptions::default().resolution_hz))]
    pub resolution_hz: f64,
}

impl Default for NatfreqOptions {
    fn default() -> NatfreqOptions {
        NatfreqOptions {
            modes: None,
            method: NatfreqMethod::Both,
            lowpass_hz: 20.0,
            band_hz: Band(0.5, 3.0),
            resolution_hz: 0.05,
        }
    }
}

/// How `bellows leq` weights and rates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct LeqOptions {
    /// seated (x, y Wd with k 1.4; z Wk) or standing (all k 1).
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value_t = LeqOptions::default().posture))]
    pub posture: Posture,
    /// The signals' unit (m/s2 or g), when the file gives none or a wrong one. Without
    /// it, a signal whose unit is not an acceleration is refused.
    #[cfg_attr(feature = "clap", arg(long))]
    pub unit: Option<String>,
    /// Daily exposure time, hours, for A(8) and the daily VDV against the EU
    /// directive's action and limit values (2002/44/EC). Hours, not seconds, because
    /// the directive and ISO 2631-1 state the day in hours.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = LeqOptions::default().exposure_hours))]
    pub exposure_hours: f64,
}

impl Default for LeqOptions {
    fn default() -> LeqOptions {
        LeqOptions {
            posture: Posture::Seated,
            unit: None,
            exposure_hours: identify::exposure::REFERENCE_DAY_S / 3600.0,
        }
    }
}

/// Which air-spring fit to make.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum SpringModel {
    /// The joint physical fit of quasi-static tests.
    Physical,
    /// Per-test polynomials only.
    Poly,
    /// Sinusoidal tests: dynamic stiffness and loss angle per test.
    Dynamic,
}

/// Which signals of a rig test `bellows fit airspring` reads, and how it fits them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct AirspringOptions {
    /// physical (joint gas-law and friction fit of quasi-static tests), poly (per-test
    /// polynomials only) or dynamic (sinusoidal tests: |K*| and loss angle per test).
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value_t = AirspringOptions::default().model))]
    pub model: SpringModel,
    /// Height signal, m (instead of the displacement and an initial height).
    #[cfg_attr(feature = "clap", arg(long, conflicts_with = "initial_height_m"))]
    pub height: Option<String>,
    /// Actuator displacement signal (compression positive, m), from the initial height.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = AirspringOptions::default().displacement))]
    pub displacement: String,
    /// Height at zero displacement, m (default: each recording's initial_height_m
    /// metadata).
    #[cfg_attr(feature = "clap", arg(long))]
    pub initial_height_m: Option<f64>,
    /// Load-cell signal, N.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = AirspringOptions::default().load))]
    pub load: String,
    /// Air-spring gauge pressure signal, Pa.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = AirspringOptions::default().pressure))]
    pub pressure: String,
    /// Degree of the per-test polynomials (and of a load table's area fit).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = AirspringOptions::default().degree))]
    pub degree: usize,
    /// Heights of the load-capacity table, m (Cai & Gu's Table 1 by default; empty for
    /// the rig tests' initial heights).
    #[cfg_attr(feature = "clap", arg(long, value_delimiter = ',', value_name = "M,...",
        default_values_t = AirspringOptions::default().table_heights_m))]
    pub table_heights_m: Vec<f64>,
    /// Gauge pressures of the load-capacity table, Pa (Table 1's by default; empty for
    /// the rig tests' initial pressures).
    #[cfg_attr(feature = "clap", arg(long, value_delimiter = ',', value_name = "PA,...",
        default_values_t = AirspringOptions::default().table_pressures_pa))]
    pub table_pressures_pa: Vec<f64>,
}

impl Default for AirspringOptions {
    fn default() -> AirspringOptions {
        AirspringOptions {
            model: SpringModel::Physical,
            height: None,
            displacement: "actuator_displacement_m".into(),
            initial_height_m: None,
            load: "load_n".into(),
            pressure: "spring_pressure_pa".into(),
            degree: 3,
            // Cai & Gu, Table 1: the heights and pressures of the load-capacity table.
            table_heights_m: vec![0.415, 0.340, 0.290, 0.240, 0.175],
            table_pressures_pa: vec![0.3e6, 0.5e6, 0.8e6],
        }
    }
}

/// Where a rig test's height comes from.
#[derive(Debug, Clone)]
pub enum HeightSource {
    /// A height signal, m.
    Height(String),
    /// An actuator displacement (compression positive, m) from an initial height; with
    /// none given, each MCAP recording's `initial_height_m` metadata (what the
    /// simulator and a configured recorder write).
    Displacement {
        /// The displacement signal.
        signal: String,
        /// Height at zero displacement, m.
        initial_height_m: Option<f64>,
    },
}

impl AirspringOptions {
    /// The height signal, or the displacement and its initial height.
    pub fn height_source(&self) -> HeightSource {
        match &self.height {
            Some(h) => HeightSource::Height(h.clone()),
            None => HeightSource::Displacement {
                signal: self.displacement.clone(),
                initial_height_m: self.initial_height_m,
            },
        }
    }
}

/// How `bellows compare` (and a validation pair) compares a simulated signal with a
/// measured one.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct CompareOptions {
    /// Shift the simulation by the lag of maximum cross-correlation first (off by
    /// default: ISO/TS 18571's phase score measures that lag).
    #[cfg_attr(feature = "clap", arg(long))]
    pub align: bool,
    /// The window is a free decay: compare natural frequency and damping by the
    /// time-history method after a zero-phase low-pass at this corner, Hz (about twice
    /// the mode's frequency: 4 for a bus body).
    #[cfg_attr(feature = "clap", arg(long, value_name = "HZ"))]
    pub decay_lowpass_hz: Option<f64>,
    /// Rig against road: the rainflow pseudo-damage Σ n·S^m of each signal over the
    /// window for this S-N slope m (5 for rubber and steel), and their ratio,
    /// simulated (the rig) over measured (the road).
    #[cfg_attr(feature = "clap", arg(long, value_name = "M"))]
    pub damage_slope_m: Option<f64>,
    /// Write plots here (an output, not an option: set by the caller).
    #[serde(skip)]
    #[cfg_attr(feature = "clap", arg(skip))]
    pub plot_dir: Option<PathBuf>,
    /// Also write each plot as PNG (an output setting, set by the caller).
    #[serde(skip)]
    #[cfg_attr(feature = "clap", arg(skip))]
    pub png: bool,
}

/// How `bellows fatigue` counts cycles and rates their damage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct FatigueOptions {
    /// How cycles are taken from the turning points: astm (ASTM E1049-85, three points
    /// at a time, the start counted as half cycles) or four-point.
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value_t = FatigueOptions::default().method))]
    pub method: identify::fatigue::Method,
    /// What the residue (the turning points no cycle closed) counts as: half-cycles, or
    /// repeat (the record played again: closed into whole cycles).
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value_t = FatigueOptions::default().residue))]
    pub residue: identify::fatigue::Residue,
    /// Slope m of the Basquin S-N curve in ranges, N = C·S^-m (3 welds, 5 steel and
    /// rubber, 10 and more composites).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = FatigueOptions::default().slope_m))]
    pub slope_m: f64,
    /// Cycles of the damage-equivalent range (DEL).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = FatigueOptions::default().del_cycles))]
    pub del_cycles: f64,
    /// A point of the S-N curve: this range (in the signal's SI unit) fails the part
    /// in the reference cycles below; with it the report gives Miner's damage and the
    /// life.
    #[cfg_attr(feature = "clap", arg(long))]
    pub reference_range: Option<f64>,
    /// Cycles to failure at --reference-range.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = FatigueOptions::default().reference_cycles))]
    pub reference_cycles: f64,
    /// Or an S-N curve from a file: a range and its cycles to failure per line (CSV,
    /// ranges in the signal's SI unit), interpolated in log-log; Miner's damage is
    /// then on it (the slope above still sets the pseudo-damage and the DEL).
    #[cfg_attr(feature = "clap", arg(long, value_name = "FILE"))]
    pub sn_file: Option<PathBuf>,
    /// Bins of the rainflow matrices and level crossings, across the signal's span.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = FatigueOptions::default().bins))]
    pub bins: usize,
    /// Frequency resolution of the PSD the spectral methods (narrow band, Dirlik,
    /// Tovo-Benasciutti) start from, Hz.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = FatigueOptions::default().psd_resolution_hz))]
    pub psd_resolution_hz: f64,
}

impl Default for FatigueOptions {
    fn default() -> FatigueOptions {
        FatigueOptions {
            method: identify::fatigue::Method::Astm,
            residue: identify::fatigue::Residue::HalfCycles,
            slope_m: 5.0,
            del_cycles: 1e6,
            reference_range: None,
            reference_cycles: 2e6,
            sn_file: None,
            bins: 64,
            psd_resolution_hz: 0.5,
        }
    }
}

/// The analyses with options, by the name the Python binding and [`defaults`] use.
pub const ANALYSES: [&str; 8] = ["psd", "frf", "align", "natfreq", "leq", "fit_airspring", "compare", "fatigue"];

/// The options of `analysis` (one of [`ANALYSES`]) with their defaults, as JSON: the
/// names and values the Python binding accepts as keyword arguments.
pub fn defaults(analysis: &str) -> Result<serde_json::Map<String, serde_json::Value>, ValidateError> {
    let v = match analysis {
        "psd" => serde_json::to_value(PsdOptions::default()),
        "frf" => serde_json::to_value(FrfOptions::default()),
        "align" => serde_json::to_value(AlignOptions::default()),
        "natfreq" => serde_json::to_value(NatfreqOptions::default()),
        "leq" => serde_json::to_value(LeqOptions::default()),
        "fit_airspring" => serde_json::to_value(AirspringOptions::default()),
        "compare" => serde_json::to_value(CompareOptions::default()),
        "fatigue" => serde_json::to_value(FatigueOptions::default()),
        other => {
            return Err(ValidateError::Usage(format!(
                "no analysis `{other}` has options; those that do: {}",
                ANALYSES.join(", ")
            )));
        }
    };
    match v {
        Ok(serde_json::Value::Object(m)) => Ok(m),
        _ => unreachable!("an options struct serializes to a JSON object"),
    }
}

/// Options of `analysis` from named values (Python's keyword arguments, a JSON object):
/// every name must be one of the options, each value of its type; the rest default.
pub fn from_named<O: serde::de::DeserializeOwned>(
    analysis: &str,
    named: serde_json::Map<String, serde_json::Value>,
) -> Result<O, ValidateError> {
    let known = defaults(analysis)?;
    if let Some(bad) = named.keys().find(|k| !known.contains_key(*k)) {
        let names: Vec<&str> = known.keys().map(String::as_str).collect();
        return Err(ValidateError::Usage(format!(
            "{analysis} has no option `{bad}`; its options are {}",
            names.join(", ")
        )));
    }
    serde_json::from_value(serde_json::Value::Object(named))
        .map_err(|e| ValidateError::Usage(format!("an option of {analysis}: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_band_is_checked_however_it_comes() {
        assert_eq!("0.5, 3".parse::<Band>(), Ok(Band(0.5, 3.0)));
        assert!("3,0.5".parse::<Band>().unwrap_err().contains("0 <= low < high"));
        assert!("x,3".parse::<Band>().unwrap_err().contains("`x` is not a number"));
        assert!(serde_json::from_str::<Band>("[2, 1]").unwrap_err().to_string().contains("0 <= low < high"));
        // What Display writes, FromStr reads: clap shows the default that way.
        let b = PsdOptions::default().band_hz;
        assert_eq!(b.to_string().parse::<Band>(), Ok(b));
    }

    #[test]
    fn options_by_name_refuse_what_they_do_not_know() {
        let named = |j: &str| serde_json::from_str::<serde_json::Map<_, _>>(j).unwrap();
        let o: PsdOptions = from_named("psd", named(r#"{"resolution_hz": 0.1}"#)).unwrap();
        assert_eq!(o, PsdOptions { resolution_hz: 0.1, ..PsdOptions::default() });
        let e = from_named::<PsdOptions>("psd", named(r#"{"resolution": 0.1}"#)).unwrap_err().to_string();
        assert!(e.contains("no option `resolution`") && e.contains("band_hz, resolution_hz"), "{e}");
        let e = from_named::<NatfreqOptions>("natfreq", named(r#"{"method": "fast"}"#)).unwrap_err().to_string();
        assert!(e.contains("unknown variant `fast`"), "{e}");
        // The outputs of compare are not options.
        assert!(!defaults("compare").unwrap().contains_key("png"));
        assert!(defaults("nothing").is_err());
    }

    #[test]
    fn a_config_file_names_the_options_as_python_does() {
        let o: AirspringOptions = toml::from_str("model = 'poly'\ntable_heights_m = [0.3]\ndegree = 2").unwrap();
        assert_eq!((o.model, o.degree, o.table_heights_m.clone()), (SpringModel::Poly, 2, vec![0.3]));
        assert_eq!(o.load, AirspringOptions::default().load);
    }
}
