//! `bellows campaign`: the analyses that fit each recording of a campaign, on all
//! cores, then the campaign-level results, into one folder.
//!
//! - Each recording is classified by its test-run metadata (`test_kind`, `road`,
//!   `program`), or, without metadata, by the signals it has: rig tests get the
//!   per-test air-spring fit (quasi-static) or the dynamic stiffness (sinusoidal), ride
//!   tests ISO 2631-1 values per seat and the peak vertical acceleration, free decays
//!   (drop tests) the natural frequency by the time-history method and the body modes
//!   by the modal identification; every recording's load cell and vertical
//!   accelerations get a `fatigue` row (rainflow pseudo-damage and the
//!   damage-equivalent range, `bellows fatigue`'s defaults).
//! - Results are kept per recording in `DIR/.campaign/recordings/<sha256>.json`, keyed
//!   by the SHA-256 of the file's content: a second run analyses only recordings that
//!   are new or changed, and a run killed half-way resumes where it was. Every file is
//!   written under a temporary name and renamed, so nothing is ever half-written.
//! - `DIR/metrics.parquet` (one row per recording and subject: a seat, a mode, the
//!   test), `DIR/signals/` (every decoded message as a Hive-partitioned Parquet
//!   dataset, `bus=/message=/recording=`), the campaign tables (`DIR/tables/`), the
//!   joint air-spring fit and `DIR/index.html`.
//!
//! An unreadable or incomplete recording is reported with its reason and skipped: it
//! never stops the campaign.

use std::collections::{BTreeMap, BTreeSet};
use std::io::Read as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use export::dataset::Values;
use identify::model::ride::Road;
use maud::html;
use recording::layout::test_run::{Key, TestKind, TestRun, key};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::analyze::{self, AirspringOptions, Band, LeqOptions, NatfreqMethod, NatfreqOptions, SpringModel, Window};
use crate::{Result, ValidateError};

/// Bumped when an analysis changes what it computes: results kept by an older version
/// are analysed again.
pub const ANALYSIS_VERSION: u32 = 2;

/// What `bellows campaign` does.
#[derive(Debug, Clone)]
pub struct CampaignConfig {
    /// Recordings: files, folders (searched for `*.mcap`) or glob patterns.
    pub inputs: Vec<String>,
    /// The folder it writes.
    pub out: PathBuf,
    /// Recordings analysed at once; 0 for one per core.
    pub jobs: usize,
    /// Write the decoded signals as a Parquet dataset (`DIR/signals/`).
    pub signals: bool,
    /// Heights of the load-capacity table, m (empty: the rig tests' initial heights).
    pub table_heights_m: Vec<f64>,
    /// Pressures of the load-capacity table, Pa (empty: the rig tests' initial
    /// pressures).
    pub table_pressures_pa: Vec<f64>,
}

/// What kind of analysis a recording gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// A quasi-static rig test (a triangle or sweep): the per-test air-spring fit, and
    /// a part of the joint fit.
    RigQuasiStatic,
    /// A sinusoidal rig test: dynamic stiffness and loss angle.
    RigSine,
    /// A ride on a road: ISO 2631-1 values per seat, peak accelerations.
    Ride,
    /// A free decay (a drop test): natural frequency, damping, body modes.
    FreeDecay,
    /// A drive file played on the rig (a durability test), or a sine sweep or random
    /// excitation in displacement control: the rainflow rows of its load cell.
    RigDrive,
    /// Nothing Bellows knows how to analyse: listed, with its signals in the dataset.
    Other,
}

impl Kind {
    fn text(self) -> &'static str {
        match self {
            Kind::RigQuasiStatic => "rig_quasi_static",
            Kind::RigSine => "rig_sine",
            Kind::Ride => "ride",
            Kind::FreeDecay => "free_decay",
            Kind::RigDrive => "rig_drive",
            Kind::Other => "other",
        }
    }
}

/// One row of the metrics: a recording's results for one subject.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricRow {
    /// `airspring`, `dynamic_stiffness`, `iso2631`, `peak`, `natfreq`, `modal`, `fatigue`.
    pub analysis: String,
    /// What the values are of: a seat (`seat_front`), a mode (`mode_1`), the
    /// specimen of a rig test (`air_spring`).
    pub subject: String,
    /// The numbers, named with their units (`aw_z_m_s2`, `natural_freq_hz`).
    pub values: BTreeMap<String, f64>,
    /// Why a value is missing, or what to be careful about.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// One recording's results, as kept between runs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RecordingResult {
    /// [`ANALYSIS_VERSION`] when it was analysed.
    pub version: u32,
    /// The file, as found.
    pub path: PathBuf,
    /// SHA-256 of its content, hex.
    pub sha256: String,
    /// The name of its partitions in the signals dataset (`recording=`).
    pub key: String,
    /// Its size, bytes.
    pub bytes: u64,
    /// What it was analysed as.
    pub kind: Kind,
    /// Its test-run metadata, as stored.
    pub metadata: BTreeMap<String, String>,
    /// Why it was skipped (unreadable, incomplete); then it has no rows.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skipped: Option<String>,
    /// The results.
    pub rows: Vec<MetricRow>,
    /// Decoded messages written to the signals dataset.
    pub partitions: usize,
    /// Whether the signals dataset was asked for (a run with it redoes one without).
    pub signals: bool,
    /// Seconds the analysis took.
    pub seconds: f64,
}

/// What became of one file of the campaign.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub enum Outcome {
    /// Analysed in this run.
    Analysed(Hashed, RecordingResult),
    /// Its content's result was kept from an earlier run.
    Reused(Hashed, RecordingResult),
    /// Another file of the same content was taken instead.
    Duplicate(Hashed),
    /// It could not be read to be hashed.
    Unreadable(String),
}

impl Outcome {
    /// Why the recording was skipped, if it was.
    pub fn skipped(&self) -> Option<&str> {
        match self {
            Outcome::Analysed(_, r) | Outcome::Reused(_, r) => r.skipped.as_deref(),
            Outcome::Unreadable(why) => Some(why),
            Outcome::Duplicate(_) => None,
        }
    }
}

/// A recording the campaign skipped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Skipped {
    /// The file.
    pub path: PathBuf,
    /// Why.
    pub reason: String,
}

/// What `bellows campaign` made.
#[derive(Debug, Clone, Serialize)]
pub struct CampaignReport {
    /// Its folder.
    pub out: PathBuf,
    /// What it made, in brief (its fields are this report's in the JSON).
    #[serde(flatten)]
    pub summary: CampaignSummary,
    /// Every recording's results, in path order.
    pub results: Vec<RecordingResult>,
    /// The joint air-spring fit of the quasi-static rig tests.
    pub airspring: Option<analyze::AirspringReport>,
    /// Why the joint fit was not made, when there were rig tests.
    pub airspring_error: Option<String>,
}

/// What a campaign made, in brief: the fields of [`CampaignReport`]'s JSON that the
/// CLI's summary shows, read back from either engine's result (the Ray driver prints
/// the same JSON as `bellows campaign --json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignSummary {
    /// The summary page.
    pub index: PathBuf,
    /// The metrics table.
    pub metrics: PathBuf,
    /// The signals dataset, when written.
    pub signals: Option<PathBuf>,
    /// Recordings found.
    pub recordings: usize,
    /// Recordings analysed in this run.
    pub analysed: usize,
    /// Recordings whose kept results were used.
    pub reused: usize,
    /// Recordings skipped, with why.
    pub skipped: Vec<Skipped>,
    /// Rows of the metrics table.
    pub rows: usize,
    /// The campaign tables written.
    pub tables: Vec<PathBuf>,
    /// What to be careful about.
    pub warnings: Vec<String>,
}

/// What the campaign is doing, for a progress bar.
#[derive(Debug, Clone)]
pub enum Progress<'a> {
    /// The recordings were found.
    Planned {
        /// How many.
        recordings: usize,
    },
    /// One recording is done (analysed, or its kept result taken).
    Analysed {
        /// The file.
        path: &'a Path,
        /// Why it was skipped, if it was.
        skipped: Option<&'a str>,
        /// Whether an earlier run's result was used (or another file of the same
        /// content's).
        reused: bool,
    },
    /// A campaign-level step started.
    Step(&'a str),
}

fn io<'a>(path: &'a Path, action: &'static str) -> impl FnOnce(std::io::Error) -> ValidateError + 'a {
    move |e| ValidateError::io(path, action, e)
}

/// A mutex's data, also after a worker panicked (what it holds stays consistent:
/// pushes and one assignment).
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// Write `text` to `path` through a temporary file renamed into place.
fn write_atomic(path: &Path, text: &[u8]) -> Result<()> {
    Ok(export::dataset::write_bytes(path, text)?)
}

/// The recordings `inputs` name: files as given, folders searched (recursively) for
/// `*.mcap`, glob patterns expanded; sorted, each once, the campaign's own folder left
/// out. A name that matches nothing is an error.
pub fn find_recordings(inputs: &[String], out: &Path) -> Result<Vec<PathBuf>> {
    let own = std::fs::canonicalize(out).ok();
    let mut found = BTreeSet::new();
    let mut add = |p: PathBuf| {
        let real = std::fs::canonicalize(&p).unwrap_or(p);
        if own.as_ref().is_none_or(|o| !real.starts_with(o)) {
            found.insert(real);
        }
    };
    for input in inputs {
        let path = Path::new(input);
        if input.contains("://") && !path.exists() {
            return Err(ValidateError::Usage(format!(
                "{input}: object-storage URIs are read by the Python package's campaign: \
                 `bellows campaign --engine ray ...`, or `bellows.campaign(...)` in Python (docs/SCALING.md)"
            )));
        }
        if path.is_dir() {
            let mut stack = vec![path.to_path_buf()];
            while let Some(dir) = stack.pop() {
                for e in std::fs::read_dir(&dir).map_err(io(&dir, "cannot list"))?.flatten() {
                    let p = e.path();
                    if p.is_dir() {
                        stack.push(p);
                    } else if export::input::FileKind::of(&p) == Some(export::input::FileKind::Recording) {
                        add(p);
                    }
                }
            }
        } else if path.exists() {
            add(path.to_path_buf());
        } else if input.contains(['*', '?', '[']) {
            let paths =
                glob::glob(input).map_err(|e| ValidateError::Usage(format!("`{input}` is not a glob pattern: {e}")))?;
            let mut any = false;
            for p in paths.flatten() {
                if p.is_file() {
                    any = true;
                    add(p);
                }
            }
            if !any {
                return Err(ValidateError::Usage(format!("`{input}` matches no file")));
            }
        } else {
            return Err(ValidateError::Usage(format!("{input}: no such file or folder")));
        }
    }
    Ok(found.into_iter().collect())
}

/// SHA-256 of a file's content, hex.
pub fn sha256_file(path: &Path) -> Result<String> {
    let mut f = std::fs::File::open(path).map_err(io(path, "cannot open"))?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf).map_err(io(path, "cannot read"))?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// A file's content hash as kept between runs: the hash is computed again only when
/// its size or modification time changed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hashed {
    bytes: u64,
    modified_ns: u128,
    sha256: String,
}

fn stat(path: &Path) -> Result<(u64, u128)> {
    let m = std::fs::metadata(path).map_err(io(path, "cannot read the metadata of"))?;
    let modified = m.modified().ok().and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok());
    Ok((m.len(), modified.map_or(0, |d| d.as_nanos())))
}

/// The partition name of a recording: its file stem (letters, digits, `.`, `_`, `-`)
/// and the start of its hash, so two files of the same name stay apart.
fn partition_key(path: &Path, sha256: &str) -> String {
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let clean: String =
        stem.chars().map(|c| if c.is_ascii_alphanumeric() || "._-".contains(c) { c } else { '_' }).collect();
    format!("{}-{}", clean, &sha256[..12])
}

/// Run the campaign on this machine's cores; `progress` is told what happens (from
/// the worker threads too). Other engines (Ray, from the Python package) run the same
/// three steps: [`plan`], [`run_task`] for each of [`Plan::tasks`] wherever the
/// recordings are readable, then [`Plan::finish`] with the outcomes.
pub fn run(
    c: &CampaignConfig,
    shutdown: &recording::Shutdown,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<CampaignReport> {
    let plan = plan(c)?;
    progress(Progress::Planned { recordings: plan.files.len() });
    let tasks = plan.tasks();
    // Each file on one of `jobs` threads. A content is claimed by the first file that
    // has it, so two files of the same content are analysed once.
    let jobs = if c.jobs == 0 { std::thread::available_parallelism().map_or(1, |n| n.get()) } else { c.jobs };
    let next = AtomicUsize::new(0);
    let claimed = Mutex::new(BTreeSet::new());
    let claim = |sha: &str| lock(&claimed).insert(sha.to_string());
    let outcomes: Mutex<Vec<(PathBuf, Outcome)>> = Mutex::new(Vec::new());
    let failed: Mutex<Option<ValidateError>> = Mutex::new(None);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    std::thread::scope(|s| {
        for _ in 0..jobs.min(tasks.len()) {
            s.spawn(|| {
                // Each job's reads get its share of the cores.
                recording::read::set_threads_for_this_thread((cores / jobs).max(1));
                loop {
                    if shutdown.requested() || lock(&failed).is_some() {
                        return;
                    }
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(task) = tasks.get(k) else { return };
                    match run_task(task, Some(&claim)).and_then(|o| plan.note(&task.path, &o).map(|()| o)) {
                        Ok(o) => {
                            progress(Progress::Analysed {
                                path: &task.path,
                                skipped: o.skipped(),
                                reused: !matches!(o, Outcome::Analysed(..)),
                            });
                            lock(&outcomes).push((task.path.clone(), o));
                        }
                        // Only writing the campaign's own files can fail here.
                        Err(e) => *lock(&failed) = Some(e),
                    }
                }
            });
        }
    });
    if let Some(e) = failed.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(e);
    }
    if shutdown.requested() {
        return Err(ValidateError::Usage(
            "interrupted: the recordings finished so far are kept; run the same command again to go on".into(),
        ));
    }
    plan.finish(outcomes.into_inner().unwrap_or_else(|p| p.into_inner()), progress)
}

/// A campaign's folder, locked for this run (the lock goes with the process, however
/// it ends), with its recordings found: what every engine starts from.
#[derive(Debug)]
pub struct Plan {
    config: CampaignConfig,
    /// The recordings, each once, sorted.
    pub files: Vec<PathBuf>,
    /// Content hashes of the last run, by file.
    old: BTreeMap<PathBuf, Hashed>,
    hashes_path: PathBuf,
    /// This run's hashes so far, and when they were last written (see [`Plan::note`]).
    noted: Mutex<(BTreeMap<PathBuf, Hashed>, Option<std::time::Instant>)>,
    _lock: std::fs::File,
}

/// How often [`Plan::note`] writes the hash cache while a campaign runs.
const NOTE_EVERY: std::time::Duration = std::time::Duration::from_secs(5);

/// One recording's work, as any engine hands it to a worker (it serializes, for a
/// worker in another process or on another machine that sees the same folders).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Task {
    /// The recording.
    pub path: PathBuf,
    /// The campaign's folder.
    pub out: PathBuf,
    /// Write its signals into the dataset.
    pub signals: bool,
    /// Its hash from the last run, used when its size and modification time are the
    /// same.
    last: Option<Hashed>,
    /// Where to read it when `path` is only its name (an object's URI): a local copy
    /// with the object's size and modification time. Results name `path`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub local: Option<PathBuf>,
}

/// Lock the campaign's folder, clear what a killed run left half-written and find
/// the recordings.
pub fn plan(c: &CampaignConfig) -> Result<Plan> {
    plan_with(c, || find_recordings(&c.inputs, &c.out))
}

/// [`plan`] for recordings another engine found, each named as it will be reported
/// (the Python package names objects in object storage by their URI, `s3://...`, and
/// its workers read a copy); `c.inputs` is not searched.
pub fn plan_named(c: &CampaignConfig, names: Vec<PathBuf>) -> Result<Plan> {
    plan_with(c, || Ok(names.into_iter().collect::<BTreeSet<_>>().into_iter().collect()))
}

fn plan_with(c: &CampaignConfig, find: impl FnOnce() -> Result<Vec<PathBuf>>) -> Result<Plan> {
    if c.out.to_string_lossy().contains("://") {
        return Err(ValidateError::Usage(format!(
            "--out {}: an object-storage URI is written by the Python package's campaign: \
             `bellows campaign --engine ray ...`, or `bellows.campaign(...)` in Python (docs/SCALING.md)",
            c.out.display()
        )));
    }
    let state = c.out.join(".campaign");
    let kept = state.join("recordings");
    std::fs::create_dir_all(&kept).map_err(io(&kept, "cannot create"))?;
    let lock_path = state.join("lock");
    let lock_file = std::fs::File::create(&lock_path).map_err(io(&lock_path, "cannot create"))?;
    if lock_file.try_lock().is_err() {
        return Err(ValidateError::Usage(format!(
            "{}: another `bellows campaign` is writing this folder; wait for it or give another --out",
            c.out.display()
        )));
    }
    // What a killed run was writing when it died.
    remove_temporaries(&c.out)?;
    let files = find()?;
    if files.is_empty() {
        return Err(ValidateError::Usage("no recordings found: give .mcap files, folders or glob patterns".into()));
    }
    // Content hashes are kept with each file's size and modification time, so an
    // unchanged file is not read again to be hashed.
    let hashes_path = state.join("hashes.json");
    let old: BTreeMap<PathBuf, Hashed> =
        std::fs::read(&hashes_path).ok().and_then(|b| serde_json::from_slice(&b).ok()).unwrap_or_default();
    Ok(Plan { config: c.clone(), files, old, hashes_path, noted: Mutex::default(), _lock: lock_file })
}

/// Hash one recording (unless unchanged since the last run), then take its content's
/// kept result or analyse it and keep the result. `claim`, when given, is asked
/// first whether this content is still unclaimed (a content is analysed once).
/// Only writing the campaign's own files is an error; an unreadable recording is an
/// outcome.
pub fn run_task(t: &Task, claim: Option<&(dyn Fn(&str) -> bool + Sync)>) -> Result<Outcome> {
    let file = t.local.as_deref().unwrap_or(&t.path);
    let h = match stat(file).and_then(|(bytes, modified_ns)| match &t.last {
        Some(h) if h.bytes == bytes && h.modified_ns == modified_ns => Ok(h.clone()),
        _ => Ok(Hashed { bytes, modified_ns, sha256: sha256_file(file)? }),
    }) {
        Ok(h) => h,
        Err(e) => return Ok(Outcome::Unreadable(e.to_string())),
    };
    if claim.is_some_and(|claim| !claim(&h.sha256)) {
        return Ok(Outcome::Duplicate(h));
    }
    if let Some(o) = t.reuse(&h) {
        return Ok(o);
    }
    let kept = t.out.join(".campaign").join("recordings");
    let signals_root = t.out.join("signals");
    let r = analyse_and_keep(&t.path, file, &h, t.signals.then_some(signals_root.as_path()), &kept)?;
    Ok(Outcome::Analysed(h, r))
}

impl Task {
    /// The result an earlier run kept for the content `h` (in `out/.campaign/`), when
    /// it is still good for this task: made by this analysis version, with the
    /// signals dataset if this task writes it.
    pub fn reuse(&self, h: &Hashed) -> Option<Outcome> {
        let kept = self.out.join(".campaign").join("recordings").join(format!("{}.json", h.sha256));
        let r: RecordingResult = serde_json::from_slice(&std::fs::read(kept).ok()?).ok()?;
        (r.version == ANALYSIS_VERSION && (r.signals || !self.signals)).then(|| Outcome::Reused(h.clone(), r))
    }

    /// The hash the last run kept for this recording, if any: an engine that sees the
    /// file's size and modification time elsewhere (an object store) compares them
    /// with it before fetching the file.
    pub fn last(&self) -> Option<&Hashed> {
        self.last.as_ref()
    }
}

impl Plan {
    /// Take note of one task's outcome as it comes (from any thread): the hash cache is
    /// written with it now and then (at the first outcome, then at most every 5 s), so a
    /// run that is killed leaves its successor the hashes it computed, and the next run
    /// hashes only what this one had not reached (hashing reads the whole file).
    pub fn note(&self, path: &Path, outcome: &Outcome) -> Result<()> {
        let h = match outcome {
            Outcome::Analysed(h, _) | Outcome::Reused(h, _) | Outcome::Duplicate(h) => h,
            Outcome::Unreadable(_) => return Ok(()),
        };
        let mut noted = lock(&self.noted);
        noted.0.insert(path.to_path_buf(), h.clone());
        if noted.1.is_some_and(|t| t.elapsed() < NOTE_EVERY) {
            return Ok(());
        }
        noted.1 = Some(std::time::Instant::now());
        // The last run's hashes of the files not reached yet stay: they are still right
        // for the files that did not change.
        let mut all = self.old.clone();
        all.extend(noted.0.iter().map(|(p, h)| (p.clone(), h.clone())));
        write_atomic(&self.hashes_path, serde_json::to_string_pretty(&all).expect("plain data").as_bytes())
    }

    /// The work, one task per recording.
    pub fn tasks(&self) -> Vec<Task> {
        self.files
            .iter()
            .map(|f| Task {
                path: f.clone(),
                out: self.config.out.clone(),
                signals: self.config.signals,
                last: self.old.get(f).cloned(),
                local: None,
            })
            .collect()
    }

    /// Gather the outcomes (in any order; one per task) into the campaign's files:
    /// the hash cache, the metrics table, the campaign-level fits and tables, the
    /// summary page.
    pub fn finish(
        self,
        outcomes: Vec<(PathBuf, Outcome)>,
        progress: &(dyn Fn(Progress) + Sync),
    ) -> Result<CampaignReport> {
        self.finish_with_copies(outcomes, &BTreeMap::new(), progress)
    }

    /// [`Plan::finish`] for recordings that are not files here (objects named by their
    /// URI): `copies` gives a local copy of each quasi-static rig test, which the joint
    /// air-spring fit reads again. A rig test without a copy is read at its name.
    pub fn finish_with_copies(
        self,
        outcomes: Vec<(PathBuf, Outcome)>,
        copies: &BTreeMap<PathBuf, PathBuf>,
        progress: &(dyn Fn(Progress) + Sync),
    ) -> Result<CampaignReport> {
        let c = &self.config;
        let (mut hashes, mut results, mut unreadable) = (BTreeMap::new(), BTreeMap::new(), Vec::new());
        let (mut analysed, mut reused) = (0, 0);
        for (path, o) in outcomes {
            match o {
                Outcome::Analysed(h, r) => {
                    analysed += 1;
                    results.insert(h.sha256.clone(), r);
                    hashes.insert(path, h);
                }
                Outcome::Reused(h, r) => {
                    reused += 1;
                    results.insert(h.sha256.clone(), r);
                    hashes.insert(path, h);
                }
                Outcome::Duplicate(h) => {
                    hashes.insert(path, h);
                }
                Outcome::Unreadable(reason) => unreadable.push(Skipped { path, reason }),
            }
        }
        unreadable.sort_by(|a, b| a.path.cmp(&b.path));
        write_atomic(&self.hashes_path, serde_json::to_string_pretty(&hashes).expect("plain data").as_bytes())?;
        // Each file found, with its content's result (the path it has now).
        let mut per_file: Vec<RecordingResult> = hashes
            .iter()
            .filter_map(|(f, h)| results.get(&h.sha256).map(|r| RecordingResult { path: f.clone(), ..r.clone() }))
            .collect();
        per_file.sort_by(|a, b| a.path.cmp(&b.path));
        // Two files of the same content are analysed once and listed once.
        let mut seen = BTreeSet::new();
        let mut duplicates = Vec::new();
        per_file.retain(|r| {
            let first = seen.insert(r.sha256.clone());
            if !first {
                duplicates.push(r.path.clone());
            }
            first
        });
        if c.signals {
            prune_partitions(&c.out.join("signals"), &per_file)?;
        }
        let counts = Counts { found: self.files.len(), analysed, reused };
        campaign_level(c, counts, per_file, unreadable, duplicates, copies, progress)
    }
}

/// Remove the files a killed run left half-written (`*.tmp-<pid>`) under `dir`.
fn remove_temporaries(dir: &Path) -> Result<()> {
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else { continue };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if export::dataset::is_temporary(&e.file_name().to_string_lossy()) {
                std::fs::remove_file(&p).map_err(io(&p, "cannot remove"))?;
            }
        }
    }
    Ok(())
}

/// Remove the dataset's partitions of recordings that are no longer in the campaign
/// (removed, or changed: a new content has a new key).
fn prune_partitions(root: &Path, results: &[RecordingResult]) -> Result<()> {
    let keys: BTreeSet<&str> = results.iter().map(|r| r.key.as_str()).collect();
    let Ok(buses) = std::fs::read_dir(root) else { return Ok(()) };
    for bus in buses.flatten() {
        let Ok(messages) = std::fs::read_dir(bus.path()) else { continue };
        for m in messages.flatten() {
            let Ok(recs) = std::fs::read_dir(m.path()) else { continue };
            for r in recs.flatten() {
                let name = r.file_name().to_string_lossy().into_owned();
                if name.strip_prefix("recording=").is_some_and(|k| !keys.contains(k)) {
                    std::fs::remove_dir_all(r.path()).map_err(io(&r.path(), "cannot remove"))?;
                }
            }
        }
    }
    Ok(())
}

/// Analyse one recording, named `path` and read from `file` (the same, or a local
/// copy of an object), and keep its result (written last, so a kill before it leaves
/// the recording to be done again).
fn analyse_and_keep(
    path: &Path,
    file: &Path,
    h: &Hashed,
    signals: Option<&Path>,
    kept: &Path,
) -> Result<RecordingResult> {
    let start = std::time::Instant::now();
    let key = partition_key(path, &h.sha256);
    let mut r = analyse_recording(file);
    let mut partitions = 0;
    if let Some(root) = signals
        && r.skipped.is_none()
    {
        export::dataset::remove_partitions(root, &key)?;
        match export::dataset::write_partitions(file, &path.display().to_string(), root, &key) {
            Ok(p) => partitions = p.len(),
            Err(e) => r.rows.push(MetricRow {
                analysis: "signals".into(),
                subject: "dataset".into(),
                values: BTreeMap::new(),
                note: Some(format!("not written to the signals dataset: {e}")),
            }),
        }
    }
    if file != path {
        // Messages name the recording, not the copy read.
        let (copy, name) = (file.display().to_string(), path.display().to_string());
        let rename = |m: &mut String| *m = m.replace(&copy, &name);
        r.skipped.iter_mut().for_each(rename);
        r.rows.iter_mut().filter_map(|x| x.note.as_mut()).for_each(rename);
    }
    let result = RecordingResult {
        version: ANALYSIS_VERSION,
        path: path.to_path_buf(),
        sha256: h.sha256.clone(),
        key,
        bytes: h.bytes,
        kind: r.kind,
        metadata: r.metadata,
        skipped: r.skipped,
        rows: r.rows,
        partitions,
        signals: signals.is_some(),
        seconds: start.elapsed().as_secs_f64(),
    };
    let file = kept.join(format!("{}.json", h.sha256));
    write_atomic(&file, serde_json::to_string_pretty(&result).expect("plain data").as_bytes())?;
    Ok(result)
}

/// A recording's analysis before it is kept.
struct Analysed {
    kind: Kind,
    metadata: BTreeMap<String, String>,
    skipped: Option<String>,
    rows: Vec<MetricRow>,
}

/// The kind of a recording: from its metadata, else from its signals' names.
pub fn classify(run: &TestRun, signals: &[String]) -> Kind {
    let has = |s: &str| signals.iter().any(|n| n == s);
    let program_kind = run
        .program
        .as_deref()
        .and_then(|p| serde_json::from_str::<serde_json::Value>(p).ok())
        .and_then(|v| v.get("kind").and_then(|k| k.as_str()).map(str::to_string));
    let road = run.road.as_deref().and_then(|r| serde_json::from_str::<Road>(r).ok());
    match &run.test_kind {
        Some(TestKind::Rig) => match program_kind.as_deref() {
            Some("sine") => Kind::RigSine,
            // The air in the spring changes: no closed-spring fit applies.
            Some("levelling") => Kind::Other,
            Some("drive" | "sweep" | "random") => Kind::RigDrive,
            _ => Kind::RigQuasiStatic,
        },
        Some(TestKind::Ride) => match road {
            Some(Road::Drop { .. }) => Kind::FreeDecay,
            _ => Kind::Ride,
        },
        // The rig signals the air-spring analyses read by default (the MTS rig DBC's).
        _ if {
            let d = AirspringOptions::default();
            has(&d.load) && has(&d.pressure) && has(&d.displacement)
        } =>
        {
            Kind::RigQuasiStatic
        }
        _ if !seats(signals).is_empty() => Kind::Ride,
        _ => Kind::Other,
    }
}

/// The subject of a rig test's rows: the specimen.
const SPRING: &str = "air_spring";

/// Seats with a vertical accelerometer (`seat_<where>_z_m_s2`), by name.
fn seats(signals: &[String]) -> Vec<String> {
    let mut out: Vec<String> = signals
        .iter()
        .filter_map(|s| s.strip_suffix("_z_m_s2").filter(|p| p.starts_with("seat_")).map(str::to_string))
        .collect();
    out.sort();
    out.dedup();
    out
}

fn row(analysis: &str, subject: &str, values: Vec<(&str, f64)>, note: Option<String>) -> MetricRow {
    MetricRow {
        analysis: analysis.into(),
        subject: subject.into(),
        values: values.into_iter().filter(|(_, v)| v.is_finite()).map(|(k, v)| (k.to_string(), v)).collect(),
        note,
    }
}

fn analyse_recording(path: &Path) -> Analysed {
    let skipped = |reason: String| Analysed {
        kind: Kind::Other,
        metadata: BTreeMap::new(),
        skipped: Some(reason),
        rows: Vec::new(),
    };
    let rec = match recording::Recording::open(path) {
        Ok(r) => r,
        Err(e) => return skipped(e.to_string()),
    };
    if !rec.complete() {
        return skipped(format!(
            "{}: incomplete (no summary section: the recorder did not finish it); `bellows recover {} OUT.mcap` rebuilds what is readable, then add that",
            path.display(),
            path.display()
        ));
    }
    let run = rec.test_run().clone();
    let signals: Vec<String> = rec.signal_refs().into_iter().map(|r| r.signal).collect();
    let kind = classify(&run, &signals);
    let rows = match kind {
        Kind::RigQuasiStatic => rig_quasi_static(path, &run),
        Kind::RigSine => rig_sine(path),
        Kind::Ride => ride(path, &signals),
        Kind::FreeDecay => {
            let mut rows = free_decay(path, &signals, None).1;
            rows.extend(ride_peaks(path, &signals));
            rows
        }
        Kind::RigDrive | Kind::Other => Vec::new(),
    };
    let mut rows = rows;
    rows.extend(durability(path, &signals));
    Analysed { kind, metadata: run.to_map(), skipped: None, rows }
}

/// The air-spring analysis settings the campaign uses for a rig test.
fn airspring_config(files: Vec<PathBuf>, model: SpringModel) -> analyze::AirspringConfig {
    analyze::AirspringConfig {
        files,
        window: Window::default(),
        options: AirspringOptions {
            model,
            // The campaign's table is at the rig tests' own heights and pressures
            // unless the campaign config names them (set by the caller).
            table_heights_m: Vec::new(),
            table_pressures_pa: Vec::new(),
            ..AirspringOptions::default()
        },
        plot_dir: None,
    }
}

fn rig_quasi_static(path: &Path, run: &TestRun) -> Vec<MetricRow> {
    match analyze::airspring(&airspring_config(vec![path.to_path_buf()], SpringModel::Poly)) {
        Ok(r) => r
            .empirical
            .iter()
            .map(|e| {
                let h0 = run.initial_height_m.unwrap_or(e.load.x0);
                // Stiffness: load per compression, so minus the slope against height.
                let dh = 1e-4;
                let k = -(e.load.eval(h0 + dh) - e.load.eval(h0 - dh)) / (2.0 * dh);
                row(
                    "airspring",
                    SPRING,
                    vec![
                        ("height_m", h0),
                        ("load_n", e.load.eval(h0)),
                        ("pressure_pa", e.pressure.eval(h0)),
                        ("stiffness_n_m", k),
                        ("loop_area_j", e.loop_area_j.unwrap_or(f64::NAN)),
                        ("load_r_squared", e.load.r_squared),
                        ("load_rms_residual_n", e.load.rms_residual),
                    ],
                    None,
                )
            })
            .collect(),
        Err(e) => vec![row("airspring", SPRING, vec![], Some(e.to_string()))],
    }
}

fn rig_sine(path: &Path) -> Vec<MetricRow> {
    match analyze::airspring(&airspring_config(vec![path.to_path_buf()], SpringModel::Dynamic)) {
        Ok(r) => r
            .dynamic
            .iter()
            .map(|d| {
                row(
                    "dynamic_stiffness",
                    SPRING,
                    vec![
                        ("freq_hz", d.freq_hz),
                        ("amplitude_m", d.amplitude_m),
                        ("dynamic_stiffness_n_m", d.magnitude_n_m),
                        ("loss_angle_deg", d.loss_angle_deg),
                        ("loss_factor", d.loss_factor),
                        ("cycles", d.cycles as f64),
                    ],
                    None,
                )
            })
            .collect(),
        Err(e) => vec![row("dynamic_stiffness", SPRING, vec![], Some(e.to_string()))],
    }
}

fn ride(path: &Path, signals: &[String]) -> Vec<MetricRow> {
    let mut rows = Vec::new();
    let has = |s: &String| signals.contains(s);
    for seat in seats(signals) {
        let axes = ["x", "y", "z"].map(|a| Some(format!("{seat}_{a}_m_s2")).filter(has));
        // SEAT % where a floor accelerometer is under the seat (`floor_front` under
        // `seat_front`), with the seat's z.
        let floor =
            seat.strip_prefix("seat_").map(|p| format!("floor_{p}_z_m_s2")).filter(|f| has(f) && axes[2].is_some());
        let r = analyze::leq(&analyze::LeqConfig {
            file: path.into(),
            axes,
            window: Window::default(),
            options: LeqOptions::default(),
            plot_dir: None,
            floor,
        });
        rows.push(match r {
            Ok(r) => {
                let note = (!r.warnings.is_empty()).then(|| r.warnings.join("; "));
                let mut values = vec![
                    ("aw_total_m_s2".to_string(), r.total_aw_m_s2),
                    ("leq_db".to_string(), r.total_leq_db),
                    ("msdv_z_m_s1_5".to_string(), r.msdv_z_m_s1_5.unwrap_or(f64::NAN)),
                ];
                if let Some(t) = &r.seat {
                    values.push(("seat_vdv_pct".to_string(), t.seat_vdv_pct.unwrap_or(f64::NAN)));
                    values.push(("seat_rms_pct".to_string(), t.seat_rms_pct.unwrap_or(f64::NAN)));
                    values.push(("floor_aw_z_m_s2".to_string(), t.floor_aw_m_s2));
                    values.push(("floor_vdv_z_m_s1_75".to_string(), t.floor_vdv_m_s1_75));
                }
                for a in &r.axes {
                    let x = a.axis;
                    values.push((format!("aw_{x}_m_s2"), a.aw_m_s2));
                    values.push((format!("vdv_{x}_m_s1_75"), a.vdv_m_s1_75));
                    values.push((format!("mtvv_{x}_m_s2"), a.mtvv_m_s2));
                    values.push((format!("crest_factor_{x}"), a.crest_factor));
                }
                let values = values.into_iter().filter(|(_, v)| v.is_finite()).collect();
                MetricRow { analysis: "iso2631".into(), subject: seat.clone(), values, note }
            }
            Err(e) => row("iso2631", &seat, vec![], Some(e.to_string())),
        });
    }
    rows.extend(ride_peaks(path, signals));
    rows
}

/// The channels a campaign counts cycles in: the rig's load cell and every vertical
/// acceleration (seats, floors, axles), with the unit their columns are named in.
fn durability_channels(signals: &[String]) -> Vec<(&str, &'static str)> {
    let load = AirspringOptions::default().load;
    signals
        .iter()
        .filter_map(|s| {
            if *s == load {
                Some((s.as_str(), "n"))
            } else if s.ends_with("_z_m_s2") {
                Some((s.as_str(), "m_s2"))
            } else {
                None
            }
        })
        .collect()
}

/// Rainflow pseudo-damage and the damage-equivalent range of each durability channel
/// (`bellows fatigue`'s defaults: ASTM, the residue as half cycles, slope 5, 10⁶
/// cycles), one `fatigue` row per channel.
fn durability(path: &Path, signals: &[String]) -> Vec<MetricRow> {
    let o = analyze::FatigueOptions::default();
    let slope = o.slope_m;
    durability_channels(signals)
        .into_iter()
        .map(|(name, unit)| {
            let r = analyze::fatigue(&analyze::FatigueConfig {
                file: path.into(),
                signal: name.to_string(),
                window: Window::default(),
                options: o.clone(),
                plot_dir: None,
            });
            match r {
                Ok(r) => MetricRow {
                    analysis: "fatigue".into(),
                    subject: name.to_string(),
                    values: [
                        (format!("pseudo_damage_m{slope}"), r.pseudo_damage),
                        (format!("del_range_{unit}"), r.del_range),
                        (format!("max_range_{unit}"), r.max_range),
                        ("cycles".to_string(), r.cycles),
                    ]
                    .into_iter()
                    .filter(|(_, v)| v.is_finite())
                    .collect(),
                    note: (!r.warnings.is_empty()).then(|| r.warnings.join("; ")),
                },
                Err(e) => row("fatigue", name, vec![], Some(e.to_string())),
            }
        })
        .collect()
}

/// The largest |vertical acceleration| of each seat (Cai & Gu Table 3).
fn ride_peaks(path: &Path, signals: &[String]) -> Vec<MetricRow> {
    let names: Vec<String> = seats(signals).iter().map(|s| format!("{s}_z_m_s2")).collect();
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let read = export::input::Input::open(path)
        .map_err(ValidateError::from)
        .and_then(|i| analyze::load_many(&i, &refs, &Window::default()));
    match read {
        Ok(sigs) => sigs
            .iter()
            .zip(seats(signals))
            .map(|(s, seat)| {
                let peak = s.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                row("peak", &seat, vec![("peak_z_m_s2", peak)], None)
            })
            .collect(),
        Err(e) => vec![row("peak", "seats", vec![], Some(e.to_string()))],
    }
}

/// The natural frequency settings for a bus drop test: the seat above the rear axle
/// (or the first seat) by the time-history method, and the modal identification over
/// every seat, floor and axle.
pub fn free_decay_config(path: &Path, signals: &[String], plot_dir: Option<PathBuf>) -> Option<analyze::NatfreqConfig> {
    let z: Vec<String> = signals
        .iter()
        .filter(|s| s.ends_with("_z_m_s2") && ["seat_", "floor_", "axle_"].iter().any(|p| s.starts_with(p)))
        .cloned()
        .collect();
    let first =
        z.iter().find(|s| s.as_str() == "seat_middle_z_m_s2").or_else(|| z.iter().find(|s| s.starts_with("seat_")))?;
    let others: Vec<String> = z.iter().filter(|s| *s != first).cloned().collect();
    Some(analyze::NatfreqConfig {
        file: path.into(),
        signal: first.clone(),
        options: NatfreqOptions {
            modes: (!others.is_empty()).then_some(2),
            method: NatfreqMethod::Decay,
            // Cai & Gu low-pass at 20 Hz; on seat acceleration after a drop that keeps
            // the axle hop (7 to 8 Hz), which then dominates. 4 Hz leaves the body modes.
            lowpass_hz: 4.0,
            band_hz: Band(0.5, 3.0),
            resolution_hz: 0.1,
        },
        others,
        input: None,
        window: Window::default(),
        plot_dir,
    })
}

/// The free-decay analysis of a recording, and its rows.
pub fn free_decay(
    path: &Path,
    signals: &[String],
    plot_dir: Option<PathBuf>,
) -> (Option<analyze::NatfreqReport>, Vec<MetricRow>) {
    let Some(cfg) = free_decay_config(path, signals, plot_dir) else {
        return (None, vec![row("natfreq", "decay", vec![], Some("no seat acceleration (seat_*_z_m_s2)".into()))]);
    };
    let r = match analyze::natfreq(&cfg) {
        Ok(r) => r,
        Err(e) => return (None, vec![row("natfreq", &cfg.signal, vec![], Some(e.to_string()))]),
    };
    let mut rows = vec![match &r.decay {
        Some(d) => row(
            "natfreq",
            &cfg.signal,
            vec![
                ("natural_freq_hz", d.natural_freq_hz),
                ("damped_freq_hz", d.damped_freq_hz),
                ("damping_ratio", d.damping_ratio),
                ("cycles", d.cycles as f64),
            ],
            (!d.warnings.is_empty()).then(|| d.warnings.join("; ")),
        ),
        None => row("natfreq", &cfg.signal, vec![], r.decay_error.clone()),
    }];
    match &r.modal {
        Some(m) => {
            for (i, mode) in m.modes.iter().enumerate() {
                rows.push(row(
                    "modal",
                    &format!("mode_{}", i + 1),
                    vec![
                        ("natural_freq_hz", mode.natural_freq_hz),
                        ("natural_freq_se_hz", mode.natural_freq_se_hz),
                        ("damping_ratio", mode.damping_ratio),
                        ("damping_ratio_se", mode.damping_ratio_se),
                        ("energy_share", mode.energy_share),
                    ],
                    None,
                ));
            }
        }
        None if !cfg.others.is_empty() => rows.push(row("modal", "modes", vec![], r.modal_error.clone())),
        None => {}
    }
    (Some(r), rows)
}

// ------------------------------------------------------------ the campaign level

/// The recording's road, as a partition-friendly word (`random_b`, `pulse`, `drop`).
fn road_kind(run: &TestRun) -> Option<String> {
    let road: Road = serde_json::from_str(run.road.as_deref()?).ok()?;
    Some(
        match road {
            Road::Random { class } => format!("random_{class:?}"),
            Road::Pulse { .. } => "pulse".into(),
            Road::Drop { .. } => "drop".into(),
        }
        .to_lowercase(),
    )
}

/// How many recordings a campaign found, analysed and reused.
struct Counts {
    found: usize,
    analysed: usize,
    reused: usize,
}

fn campaign_level(
    c: &CampaignConfig,
    Counts { found, analysed, reused }: Counts,
    results: Vec<RecordingResult>,
    mut skipped: Vec<Skipped>,
    duplicates: Vec<PathBuf>,
    copies: &BTreeMap<PathBuf, PathBuf>,
    progress: &(dyn Fn(Progress) + Sync),
) -> Result<CampaignReport> {
    let mut warnings: Vec<String> = duplicates
        .iter()
        .map(|d| format!("{}: the same content as another recording, listed once", d.display()))
        .collect();
    skipped.extend(
        results.iter().filter_map(|r| r.skipped.clone().map(|reason| Skipped { path: r.path.clone(), reason })),
    );
    progress(Progress::Step("metrics table"));
    let metrics = c.out.join("metrics.parquet");
    let rows = write_metrics(&metrics, &results)?;

    // The joint air-spring fit over every quasi-static rig test that gave its own fit.
    let rig: Vec<&RecordingResult> = results
        .iter()
        .filter(|r| {
            r.kind == Kind::RigQuasiStatic && r.rows.iter().any(|x| x.analysis == "airspring" && x.note.is_none())
        })
        .collect();
    let (mut airspring, mut airspring_error) = (None, None);
    if !rig.is_empty() {
        progress(Progress::Step("joint air-spring fit of the rig tests"));
        let distinct = |k: Key<f64>| {
            let mut v: Vec<f64> = rig.iter().filter_map(|r| k.get(&TestRun::from_map(&r.metadata))).collect();
            v.sort_by(|a, b| b.total_cmp(a));
            v.dedup();
            v
        };
        let files = rig.iter().map(|r| copies.get(&r.path).unwrap_or(&r.path).clone()).collect();
        let mut cfg = airspring_config(files, SpringModel::Physical);
        cfg.options.table_heights_m =
            if c.table_heights_m.is_empty() { distinct(key::initial_height_m) } else { c.table_heights_m.clone() };
        cfg.options.table_pressures_pa = if c.table_pressures_pa.is_empty() {
            distinct(key::initial_pressure_pa).into_iter().rev().collect()
        } else {
            c.table_pressures_pa.clone()
        };
        let plots = c.out.join("plots");
        std::fs::create_dir_all(&plots).map_err(io(&plots, "cannot create"))?;
        cfg.plot_dir = Some(plots);
        match analyze::airspring(&cfg) {
            Ok(r) => airspring = Some(r),
            Err(e) => {
                warnings.push(format!("the joint air-spring fit: {e}"));
                airspring_error = Some(e.to_string());
            }
        }
    }
    progress(Progress::Step("campaign tables and summary"));
    let tables = write_tables(&c.out.join("tables"), &results, airspring.as_ref())?;
    if let Some(a) = &airspring {
        write_atomic(&c.out.join("airspring.json"), serde_json::to_string_pretty(a).expect("plain data").as_bytes())?;
    }
    let index = c.out.join("index.html");
    let report = CampaignReport {
        out: c.out.clone(),
        summary: CampaignSummary {
            index: index.clone(),
            metrics,
            signals: c.signals.then(|| c.out.join("signals")),
            recordings: found,
            analysed,
            reused,
            skipped,
            rows,
            tables,
            warnings,
        },
        results,
        airspring,
        airspring_error,
    };
    write_atomic(&index, index_html(&report).as_bytes())?;
    let json = c.out.join("campaign.json");
    write_atomic(&json, serde_json::to_string_pretty(&report).expect("plain data").as_bytes())?;
    Ok(report)
}

/// The metrics table: one row per recording and subject, the recording's metadata,
/// path and hash on each; every value column named with its unit. Returns the rows.
fn write_metrics(path: &Path, results: &[RecordingResult]) -> Result<usize> {
    let rows: Vec<(&RecordingResult, &MetricRow)> =
        results.iter().flat_map(|r| r.rows.iter().map(move |m| (r, m))).collect();
    let value_names: BTreeSet<&str> = rows.iter().flat_map(|(_, m)| m.values.keys().map(String::as_str)).collect();
    let text = |f: &dyn Fn(&RecordingResult, &MetricRow) -> Option<String>| {
        Values::Text(rows.iter().map(|(r, m)| f(r, m)).collect())
    };
    let mut cols: Vec<(String, Values)> = vec![
        ("recording".into(), text(&|r, _| Some(r.key.clone()))),
        ("kind".into(), text(&|r, _| Some(r.kind.text().into()))),
        ("analysis".into(), text(&|_, m| Some(m.analysis.clone()))),
        ("subject".into(), text(&|_, m| Some(m.subject.clone()))),
    ];
    for v in &value_names {
        cols.push((v.to_string(), Values::Numbers(rows.iter().map(|(_, m)| m.values.get(*v).copied()).collect())));
    }
    cols.push(("note".into(), text(&|_, m| m.note.clone())));
    let runs: Vec<TestRun> = rows.iter().map(|(r, _)| TestRun::from_map(&r.metadata)).collect();
    let number = |k: Key<f64>| (k.name.to_string(), Values::Numbers(runs.iter().map(|t| k.get(t)).collect()));
    let words = |k: Key<String>| (k.name.to_string(), Values::Text(runs.iter().map(|t| k.get(t)).collect()));
    cols.push(number(key::speed_kmh));
    cols.push((key::road.name.into(), Values::Text(runs.iter().map(road_kind).collect())));
    cols.push(number(key::initial_pressure_pa));
    cols.push(number(key::initial_height_m));
    for k in [key::test, key::rig, key::specimen, key::operator] {
        cols.push(words(k));
    }
    cols.push((
        key::test_kind.name.into(),
        Values::Text(runs.iter().map(|t| t.test_kind.clone().map(String::from)).collect()),
    ));
    cols.push((
        "start_utc".into(),
        Values::Text(runs.iter().map(|t| t.start_time_ns.map(recording::time::utc_text)).collect()),
    ));
    cols.push(("path".into(), text(&|r, _| Some(r.path.display().to_string()))));
    cols.push(("sha256".into(), text(&|r, _| Some(r.sha256.clone()))));
    cols.push(("bytes".into(), Values::Integers(rows.iter().map(|(r, _)| i64::try_from(r.bytes).ok()).collect())));
    export::dataset::write_table(
        path,
        cols,
        vec![
            ("bellows.analysis_version".into(), ANALYSIS_VERSION.to_string()),
            ("bellows.version".into(), env!("CARGO_PKG_VERSION").into()),
        ],
    )?;
    Ok(rows.len())
}

/// A campaign table: rows by speed, one column per seat.
struct SeatTable {
    title: String,
    file: &'static str,
    unit: &'static str,
    speeds: Vec<f64>,
    seats: Vec<String>,
    cells: BTreeMap<(u64, String), f64>,
}

fn seat_table(results: &[RecordingResult], road: &dyn Fn(&str) -> bool, analysis: &str, value: &str) -> SeatTable {
    let mut t = SeatTable {
        title: String::new(),
        file: "",
        unit: "",
        speeds: Vec::new(),
        seats: Vec::new(),
        cells: BTreeMap::new(),
    };
    for r in results {
        let run = TestRun::from_map(&r.metadata);
        let (Some(speed), Some(kind)) = (run.speed_kmh, road_kind(&run)) else {
            continue;
        };
        if !road(&kind) {
            continue;
        }
        for m in r.rows.iter().filter(|m| m.analysis == analysis) {
            if let Some(v) = m.values.get(value) {
                if !t.speeds.contains(&speed) {
                    t.speeds.push(speed);
                }
                if !t.seats.contains(&m.subject) {
                    t.seats.push(m.subject.clone());
                }
                t.cells.insert((speed.to_bits(), m.subject.clone()), *v);
            }
        }
    }
    t.speeds.sort_by(f64::total_cmp);
    t.seats.sort_by_key(|s| seat_order(s));
    t
}

/// Front to rear.
fn seat_order(s: &str) -> (usize, String) {
    let rank = ["front", "middle", "rear"].iter().position(|w| s.ends_with(w)).unwrap_or(3);
    (rank, s.to_string())
}

fn seat_tables(results: &[RecordingResult]) -> Vec<SeatTable> {
    let mut leq = seat_table(results, &|k| k.starts_with("random"), "iso2631", "leq_db");
    leq.title = "Weighted vibration level Leq, dB (GB/T 4970; Cai & Gu Table 2 layout), random roads".into();
    (leq.file, leq.unit) = ("leq_db.csv", "dB");
    let mut aw = seat_table(results, &|k| k.starts_with("random"), "iso2631", "aw_total_m_s2");
    aw.title = "Total weighted r.m.s. acceleration aw, m/s² (ISO 2631-1), random roads".into();
    (aw.file, aw.unit) = ("aw_total_m_s2.csv", "m/s²");
    let mut peak = seat_table(results, &|k| k == "pulse", "peak", "peak_z_m_s2");
    peak.title = "Maximum vertical seat acceleration, m/s² (Cai & Gu Table 3 layout), pulse road".into();
    (peak.file, peak.unit) = ("pulse_peak_z_m_s2.csv", "m/s²");
    [leq, aw, peak].into_iter().filter(|t| !t.cells.is_empty()).collect()
}

fn write_tables(
    dir: &Path,
    results: &[RecordingResult],
    airspring: Option<&analyze::AirspringReport>,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(io(dir, "cannot create"))?;
    let mut out = Vec::new();
    for t in seat_tables(results) {
        let mut csv = format!("speed_kmh,{}\n", t.seats.join(","));
        for s in &t.speeds {
            let cells: Vec<String> = t
                .seats
                .iter()
                .map(|seat| t.cells.get(&(s.to_bits(), seat.clone())).map_or(String::new(), |v| format!("{v}")))
                .collect();
            csv.push_str(&format!("{s},{}\n", cells.join(",")));
        }
        let path = dir.join(t.file);
        write_atomic(&path, csv.as_bytes())?;
        out.push(path);
    }
    if let Some(ch) = airspring.and_then(|a| a.characteristics.as_ref()) {
        let mut csv = format!(
            "height_m,{}\n",
            ch.pressures_pa.iter().map(|p| format!("load_kg_at_{:.0}_kpa", p / 1e3)).collect::<Vec<_>>().join(",")
        );
        for (i, h) in ch.heights_m.iter().enumerate() {
            csv.push_str(&format!(
                "{h},{}\n",
                ch.load_kg[i].iter().map(|v| format!("{v}")).collect::<Vec<_>>().join(",")
            ));
        }
        let path = dir.join("airspring_load_capacity_kg.csv");
        write_atomic(&path, csv.as_bytes())?;
        out.push(path);
    }
    Ok(out)
}

fn index_html(r: &CampaignReport) -> String {
    let rel = |p: &Path| p.strip_prefix(&r.out).unwrap_or(p).display().to_string();
    let mut kinds: BTreeMap<&str, usize> = BTreeMap::new();
    for x in &r.results {
        *kinds.entry(x.kind.text()).or_default() += 1;
    }
    let body = html! {
        h1 { "Bellows campaign" }
        p { (r.summary.recordings) " recordings: " (r.summary.analysed) " analysed in this run, " (r.summary.reused)
            " unchanged since an earlier run, " (r.summary.skipped.len()) " skipped. "
            (r.summary.rows) " rows in " a href="metrics.parquet" { "metrics.parquet" }
            @if let Some(s) = &r.summary.signals { "; the decoded signals in " a href=(rel(s)) { (rel(s)) "/" } " (Hive partitions bus=/message=/recording=)" }
            "." }
        table {
            tr { th { "kind" } th { "recordings" } }
            @for (k, n) in &kinds { tr { td { (k) } td.num { (n) } } }
        }
        @if !r.summary.skipped.is_empty() {
            h2 { "Skipped" }
            ul { @for s in &r.summary.skipped { li { (s.path.display()) ": " (s.reason) } } }
        }
        @for w in &r.summary.warnings { p.warn { (w) } }
        @for t in seat_tables(&r.results) {
            h2 { (t.title) }
            table {
                tr { th { "speed" } @for s in &t.seats { th { (s) } } }
                @for sp in &t.speeds {
                    tr {
                        td { (format!("{sp:.0} km/h")) }
                        @for s in &t.seats {
                            td.num { @match t.cells.get(&(sp.to_bits(), s.clone())) { Some(v) => (format!("{v:.2}")), None => "-" } }
                        }
                    }
                }
            }
            p { small { "As CSV: " a href=(format!("tables/{}", t.file)) { (t.file) } " (" (t.unit) ")" } }
        }
        @if let Some(a) = &r.airspring {
            h2 { "Air spring: joint fit of " (a.tests.len()) " quasi-static rig tests" }
            @if let Some(p) = &a.physical {
                p { (p.points) " points; load r.m.s. residual " (format!("{:.1}", p.load_rms_n)) " N." }
                table {
                    tr { th { "parameter" } th { "fitted" } th { "± s.e." } }
                    @for e in &p.parameters {
                        tr { td { (e.name) " [" (e.unit) "]" } td.num { (format!("{:.5e}", e.value)) } td.num { (format!("{:.2e}", e.std_error)) } }
                    }
                }
            }
            @if let Some(ch) = &a.characteristics {
                h3 { "Load capacity, kg (Cai & Gu Table 1 layout)" }
                table {
                    tr { th { "height" } @for p in &ch.pressures_pa { th { (format!("{:.2} MPa", p / 1e6)) } } }
                    @for (i, h) in ch.heights_m.iter().enumerate() {
                        tr { td { (format!("{:.0} mm", h * 1e3)) } @for v in &ch.load_kg[i] { td.num { (format!("{v:.0}")) } } }
                    }
                }
            }
            @for p in &a.plots { p { img src=(rel(p)); } }
        }
        @if let Some(e) = &r.airspring_error { p.warn { "The joint air-spring fit: " (e) } }
        h2 { "Recordings" }
        table {
            tr { th { "file" } th { "kind" } th { "rows" } th { "notes" } }
            @for x in &r.results {
                tr {
                    td { (x.path.display()) }
                    td { (x.kind.text()) }
                    td.num { (x.rows.len()) }
                    td { @for n in x.rows.iter().filter_map(|m| m.note.as_deref()) { (n) br; } }
                }
            }
        }
        p { "All numbers: " a href="campaign.json" { "campaign.json" } "." }
    };
    crate::html::page("Bellows campaign", body)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(s: &[&str]) -> Vec<String> {
        s.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn recordings_are_classified_by_metadata_then_by_signals() {
        let ride = TestRun {
            test_kind: Some(TestKind::Ride),
            road: Some(r#"{"kind":"drop","height_m":0.06}"#.into()),
            ..TestRun::default()
        };
        assert_eq!(classify(&ride, &[]), Kind::FreeDecay);
        let ride = TestRun { road: Some(r#"{"kind":"random","class":"B"}"#.into()), ..ride };
        assert_eq!(classify(&ride, &[]), Kind::Ride);
        let rig = TestRun {
            test_kind: Some(TestKind::Rig),
            program: Some(r#"{"kind":"sine","amplitude_m":0.01,"freq_hz":1.0,"cycles":5}"#.into()),
            ..TestRun::default()
        };
        assert_eq!(classify(&rig, &[]), Kind::RigSine);
        let none = TestRun::default();
        assert_eq!(
            classify(&none, &names(&["load_n", "spring_pressure_pa", "actuator_displacement_m"])),
            Kind::RigQuasiStatic
        );
        assert_eq!(
            classify(&none, &names(&["seat_rear_z_m_s2", "seat_front_z_m_s2", "axle_front_z_m_s2"])),
            Kind::Ride
        );
        assert_eq!(classify(&none, &names(&["engine_rpm"])), Kind::Other);
        assert_eq!(
            seats(&names(&["seat_rear_z_m_s2", "seat_front_x_m_s2", "seat_front_z_m_s2"])),
            ["seat_front", "seat_rear"]
        );
    }

    #[test]
    fn partition_keys_are_plain_and_keep_same_named_files_apart() {
        let sha = "0123456789abcdef".repeat(4);
        let k = partition_key(Path::new("/x/ride (B) 50kmh.mcap"), &sha);
        assert_eq!(k, "ride__B__50kmh-0123456789ab");
        assert!(export::dataset::plain_partition_value(&k), "{k}");
    }

    #[test]
    fn a_task_named_by_a_uri_reads_its_copy_and_names_the_uri() {
        let dir = std::env::temp_dir().join(format!("bellows-campaign-named-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let copy = dir.join("notes.mcap");
        std::fs::write(&copy, b"not a recording\n").unwrap();
        let c = CampaignConfig {
            inputs: Vec::new(),
            out: dir.join("out"),
            jobs: 1,
            signals: false,
            table_heights_m: Vec::new(),
            table_pressures_pa: Vec::new(),
        };
        let name = PathBuf::from("s3://bench/rides/notes.mcap");
        let plan = plan_named(&c, vec![name.clone(), name.clone()]).unwrap();
        assert_eq!(plan.files, std::slice::from_ref(&name), "each name once");
        let mut task = plan.tasks().remove(0);
        assert_eq!(task.path, name);
        // Without its copy, the name is not a file here.
        assert!(matches!(run_task(&task, None).unwrap(), Outcome::Unreadable(_)));
        task.local = Some(copy.clone());
        let Outcome::Analysed(h, r) = run_task(&task, None).unwrap() else { panic!("not analysed") };
        // The hash is the copy's content's (SHA-256 of the 16 bytes, from sha256sum).
        assert_eq!(h.sha256, "e3f053ae24085ff8d462e4deaf91bbaf586327c311eb25a659aa56a275ceeb91");
        assert_eq!(r.path, name);
        assert!(r.key.starts_with("notes-"), "{}", r.key);
        let why = r.skipped.expect("not a recording");
        assert!(why.contains("s3://bench/rides/notes.mcap") && !why.contains(&*copy.to_string_lossy()), "{why}");
        // Unchanged (the same size and time as the last hash): the kept result.
        task.last = Some(h.clone());
        assert!(matches!(task.reuse(&h), Some(Outcome::Reused(..))));
        drop(plan);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn uris_are_refused_with_the_way_to_run_them() {
        let err = find_recordings(&["s3://bench/rides/".into()], Path::new("out")).unwrap_err().to_string();
        assert!(err.contains("s3://bench/rides/") && err.contains("--engine ray"), "{err}");
        let c = CampaignConfig {
            inputs: vec![".".into()],
            out: PathBuf::from("s3://bench/out"),
            jobs: 1,
            signals: false,
            table_heights_m: Vec::new(),
            table_pressures_pa: Vec::new(),
        };
        let err = plan(&c).unwrap_err().to_string();
        assert!(err.contains("--out s3://bench/out") && err.contains("bellows.campaign"), "{err}");
        assert!(!Path::new("s3:").exists(), "no local folder named after the URI");
    }
}
