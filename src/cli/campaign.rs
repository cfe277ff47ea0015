//! `bellows campaign`: many recordings on all cores (`validate::campaign`), with a
//! progress bar on stderr and a summary (or `--json`) on stdout.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

use anyhow::{Context, Result};
use clap::Args;
use validate::campaign::{CampaignConfig, Progress};

#[derive(Args, Debug)]
pub struct CampaignArgs {
    /// Recordings: .mcap files, folders (searched for *.mcap) or glob patterns
    /// ('rides/*.mcap', quoted so the shell leaves it).
    #[arg(required = true)]
    pub recordings: Vec<String>,
    /// Output folder: metrics.parquet, signals/, tables/, index.html. Run again with the
    /// same folder and only new or changed recordings are analysed.
    #[arg(long, short)]
    pub out: PathBuf,
    /// Recordings analysed at once (default: one per core).
    #[arg(long, short)]
    pub jobs: Option<usize>,
    /// Do not write the decoded signals as a Parquet dataset (signals/).
    #[arg(long)]
    pub no_signals: bool,
    /// Print the campaign's results as JSON.
    #[arg(long)]
    pub json: bool,
    /// local (threads on this machine) or ray (one Ray task per recording, through the
    /// Python package: `python -m bellows.ray`; docs/SCALING.md).
    #[arg(long, value_enum, default_value_t = Engine::Local)]
    pub engine: Engine,
    /// With --engine ray: the cluster's address (`auto`, or HOST:PORT) [default: a local
    /// Ray started for the run].
    #[arg(long, value_name = "ADDR")]
    pub ray_address: Option<String>,
    /// With --engine ray and an --out URI (s3://...): the local folder the campaign is
    /// worked on in before it is put there [default: one per URI under the temporary
    /// directory].
    #[arg(long, value_name = "DIR")]
    pub staging: Option<PathBuf>,
}

/// Where the recordings are analysed.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Engine {
    /// Threads on this machine.
    Local,
    /// Ray tasks, on a cluster or a local Ray.
    Ray,
}

pub fn run(a: CampaignArgs) -> Result<ExitCode> {
    if a.engine == Engine::Ray {
        return ray(a);
    }
    if a.ray_address.is_some() {
        anyhow::bail!("--ray-address is for --engine ray");
    }
    if a.staging.is_some() {
        anyhow::bail!("--staging is for --engine ray with an --out URI (s3://...)");
    }
    let shutdown = recording::Shutdown::new();
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, shutdown.flag()).context("cannot install signal handler")?;
    }
    let cfg = CampaignConfig {
        inputs: a.recordings,
        out: a.out,
        jobs: a.jobs.unwrap_or(0),
        signals: !a.no_signals,
        table_heights_m: Vec::new(),
        table_pressures_pa: Vec::new(),
    };
    let start = std::time::Instant::now();
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{elapsed:>4} [{bar:30}] {pos}/{len} recordings {msg}")
            .expect("a fixed template")
            .progress_chars("=> "),
    );
    let unchanged = AtomicUsize::new(0);
    let progress = |p: Progress| match p {
        Progress::Planned { recordings } => bar.set_length(recordings as u64),
        Progress::Analysed { path, skipped, reused } => {
            if let Some(why) = skipped {
                bar.println(format!("skipped {}: {why}", path.display()));
            }
            if reused {
                let n = unchanged.fetch_add(1, Relaxed) + 1;
                bar.set_message(format!("({n} unchanged since the last run)"));
            }
            bar.inc(1);
        }
        Progress::Step(what) => bar.set_message(what.to_string()),
    };
    let r = validate::campaign::run(&cfg, &shutdown, &progress);
    bar.finish_and_clear();
    let r = r?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(ExitCode::SUCCESS);
    }
    summary(&r.summary, start.elapsed().as_secs_f64());
    Ok(ExitCode::SUCCESS)
}

/// `--engine ray`: the package's Ray driver with the Python of `BELLOWS_PYTHON` (its
/// progress lines go to stderr as they come), its result printed as the local one is.
fn ray(a: CampaignArgs) -> Result<ExitCode> {
    if a.jobs.is_some() {
        anyhow::bail!("--jobs is for the local engine; Ray runs one task per recording on the cluster's CPUs");
    }
    let python = std::env::var("BELLOWS_PYTHON").unwrap_or_else(|_| "python3".into());
    let mut cmd = std::process::Command::new(&python);
    cmd.args(["-m", "bellows.ray"]).args(&a.recordings).arg("--out").arg(&a.out);
    if let Some(addr) = &a.ray_address {
        cmd.arg("--address").arg(addr);
    }
    if a.no_signals {
        cmd.arg("--no-signals");
    }
    if let Some(dir) = &a.staging {
        cmd.arg("--staging").arg(dir);
    }
    let start = std::time::Instant::now();
    let out = cmd.stderr(std::process::Stdio::inherit()).output().with_context(|| {
        format!("cannot run `{python} -m bellows.ray`: install the Python package (pip install ./python) and Ray, or set BELLOWS_PYTHON to the Python that has them")
    })?;
    if !out.status.success() {
        // The driver has said why on stderr (`error: ...`).
        return Ok(ExitCode::FAILURE);
    }
    if a.json {
        let r: serde_json::Value = serde_json::from_slice(&out.stdout)
            .with_context(|| format!("`{python} -m bellows.ray` did not print a campaign result"))?;
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        let r: validate::campaign::CampaignSummary = serde_json::from_slice(&out.stdout)
            .with_context(|| format!("`{python} -m bellows.ray` did not print a campaign result"))?;
        summary(&r, start.elapsed().as_secs_f64());
    }
    Ok(ExitCode::SUCCESS)
}

/// The campaign's result in a few lines (whichever engine made it).
fn summary(r: &validate::campaign::CampaignSummary, seconds: f64) {
    println!(
        "{} recordings in {seconds:.1} s: {} analysed, {} unchanged, {} skipped; {} metric rows",
        r.recordings,
        r.analysed,
        r.reused,
        r.skipped.len(),
        r.rows
    );
    println!("  {}  (open it in a browser)", r.index.display());
    println!("  {}", r.metrics.display());
    if let Some(signals) = &r.signals {
        println!("  {}/  (Parquet, partitioned bus=/message=/recording=)", signals.display());
    }
    for t in &r.tables {
        println!("  {}", t.display());
    }
    for s in &r.skipped {
        println!("  skipped {}: {}", s.path.display(), s.reason);
    }
    for w in &r.warnings {
        println!("  warning: {}", w);
    }
}
