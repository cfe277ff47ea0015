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
}

pub fn run(a: CampaignArgs) -> Result<ExitCode> {
    let shutdown = daq::Shutdown::new();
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
    println!(
        "{} recordings in {:.1} s: {} analysed, {} unchanged, {} skipped; {} metric rows",
        r.recordings,
        start.elapsed().as_secs_f64(),
        r.analysed,
        r.reused,
        r.skipped.len(),
        r.rows
    );
    println!("  {}  (open it in a browser)", r.index.display());
    println!("  {}", r.metrics.display());
    if let Some(s) = &r.signals {
        println!("  {}/  (Parquet, partitioned bus=/message=/recording=)", s.display());
    }
    for t in &r.tables {
        println!("  {}", t.display());
    }
    for s in &r.skipped {
        println!("  skipped {}: {}", s.path.display(), s.reason);
    }
    for w in &r.warnings {
        println!("  warning: {w}");
    }
    Ok(ExitCode::SUCCESS)
}
