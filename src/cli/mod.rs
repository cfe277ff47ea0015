//! Argument definitions and the dispatch to library `run` functions.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use daq::config::{BusConfig, RecorderConfig, parse_source_spec};
use daq::control::{self, Request};

#[derive(Parser, Debug)]
#[command(name = "bellows", version, about = "Air-suspension test rigs: record CAN into MCAP, identify air springs, validate models", long_about = None)]
pub struct Cli {
    /// Only print warnings and errors on stderr (BELLOWS_LOG overrides, e.g. BELLOWS_LOG=debug).
    #[arg(short, long, global = true)]
    pub quiet: bool,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Record CAN buses into MCAP files (runs in the foreground; SIGINT/SIGTERM finish the file).
    Record(RecordArgs),
    /// Talk to a running recorder.
    Ctl(CtlArgs),
    /// Describe an MCAP recording: channels, counts, time range, metadata, completeness.
    Info {
        /// The MCAP file.
        file: PathBuf,
        /// Read every record and check every CRC (chunks, attachments, data section,
        /// summary) instead of reading the summary alone.
        #[arg(long)]
        verify: bool,
        /// Machine-readable output.
        #[arg(long)]
        json: bool,
    },
    /// Rebuild a truncated recording (what a crash leaves) into a complete, indexed file.
    Recover {
        /// The truncated recording (left as it is).
        input: PathBuf,
        /// The complete file to write (must not exist).
        output: PathBuf,
        /// Print what was recovered as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Import a CAN log into MCAP: candump .log, Vector .asc or .blf, python-can .csv, ASAM
    /// MDF 4 .mf4 (its CAN bus logging). With a DBC it also writes decoded /signals
    /// channels. A malformed line stops the import there: what came before is kept, and
    /// the error names the line. An MTS RPC III time history (.rsp, .drv, .tim, .rpc)
    /// becomes one decoded channel, /signals/rpc3/<file>.
    Import {
        /// The CAN log or RPC III file.
        file: PathBuf,
        /// The MCAP file to write.
        #[arg(short, long)]
        output: PathBuf,
        /// Decode with this DBC too (it is attached to the file).
        #[arg(long)]
        dbc: Option<PathBuf>,
        /// Format, when the extension does not say.
        #[arg(long, value_enum)]
        format: Option<canlog::LogFormat>,
        /// Raw frames one per message (bellows.CanFrame), as files before batches were,
        /// for a Foxglove panel that shows single raw frames (bigger, slower files).
        #[arg(long)]
        one_frame_per_message: bool,
        /// Print the import's run summary (per bus, and any error that stopped it) as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Decode the raw frames of a recording with a DBC into a new file with
    /// /signals/<bus>/<Message> channels (everything else is copied).
    Decode {
        /// The raw recording.
        input: PathBuf,
        /// The DBC to decode with (it is attached to the new file).
        #[arg(long)]
        dbc: PathBuf,
        /// Only this bus (default: every bus).
        #[arg(long)]
        bus: Option<String>,
        /// The MCAP file to write.
        #[arg(short, long)]
        output: PathBuf,
        /// Print the decode summary as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Export decoded signals to tables: one CSV or Parquet file per message, with a
    /// time_s column (seconds since the recording's start) and one column per signal;
    /// or one MATLAB file, or one MDF 4 file with the raw frames as bus logging too.
    Export {
        /// A recording with decoded /signals channels (see import and decode); for mf4
        /// a raw one will do.
        input: PathBuf,
        /// Table format.
        #[arg(long, value_enum, default_value_t = export::Format::Csv)]
        format: export::Format,
        /// Output directory (one table per message); for mat and mf4, the file (or the
        /// folder of recording.mat or recording.mf4).
        #[arg(short, long)]
        output: PathBuf,
        /// Only these signals (comma-separated; name, Message.signal or bus/Message.signal).
        #[arg(long, value_delimiter = ',')]
        signals: Vec<String>,
        /// From this many seconds after the recording's start.
        #[arg(long)]
        start: Option<f64>,
        /// Up to this many seconds after the recording's start.
        #[arg(long)]
        end: Option<f64>,
        /// Rebuild time_s from each message's sample counter at this nominal rate (Hz)
        /// instead of using the jittering receive times.
        #[arg(long)]
        counter_rate_hz: Option<f64>,
        /// rpc3: put the chosen signals on one time grid at this rate (linear
        /// interpolation); without it they must be one message's.
        #[arg(long)]
        resample_hz: Option<f64>,
        /// Print what was written (one entry per table) as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Write the raw frames of a recording as a log that CANoe, python-can and
    /// canplayer replay: candump (to standard output unless -o), Vector ASC or BLF.
    Dump {
        /// The MCAP file.
        file: PathBuf,
        /// Only this bus.
        #[arg(long)]
        bus: Option<String>,
        /// candump (bus names kept), asc or blf (buses as channel numbers: canN is N+1,
        /// others the next free number; printed on standard error).
        #[arg(long, value_enum, default_value_t = canlog::DumpFormat::Candump)]
        format: canlog::DumpFormat,
        /// The log to write (BLF needs one).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Print what was written as JSON on standard error (frames, channels, where a
        /// damaged recording stopped).
        #[arg(long)]
        json: bool,
    },
    /// Write seeded, sequence-counted reference traffic as a candump log (for bus and
    /// recorder checks: every frame carries its stream and sequence number).
    Gen {
        /// Output log file.
        #[arg(short, long, required_unless_present = "serve")]
        out: Option<PathBuf>,
        /// Buses (named can0, can1, ...).
        #[arg(long, default_value_t = 1)]
        buses: usize,
        /// CAN ids per bus (0x100, 0x101, ...).
        #[arg(long, default_value_t = 4)]
        ids: usize,
        /// Frames per second per id.
        #[arg(long, default_value_t = 1000.0)]
        rate_hz: f64,
        /// Duration in seconds.
        #[arg(long, default_value_t = 10.0)]
        seconds: f64,
        /// Seed of the payloads: the same seed gives the same log.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Instead of a log, serve the traffic in real time as a socketcand server on
        /// this address (e.g. 127.0.0.1:29536); it starts once --wait-clients are in.
        #[arg(long, value_name = "ADDR", conflicts_with = "out")]
        serve: Option<String>,
        /// With --serve: clients to wait for before sending (at most 60 s).
        #[arg(long, default_value_t = 1)]
        wait_clients: usize,
    },
    /// Simulate the rig or the vehicle and emit its CAN traffic (log, MCAP, socketcand, SocketCAN).
    #[command(subcommand)]
    Sim(crate::cli::sim::SimCommand),
    /// Road simulation by drive-file iteration on the simulated servo-hydraulic rig:
    /// identify its FRF, then iterate a drive until it reproduces a target response.
    #[command(subcommand)]
    Drive(crate::cli::drive::DriveCommand),
    /// Power spectral density of a signal (Welch), with its peak.
    Psd(crate::cli::analyze::PsdArgs),
    /// Frequency response between two signals (Welch: H1, H2, Hv) with coherence and
    /// confidence bands: the dynamic stiffness and loss angle of a spring (force over
    /// displacement), a seat's transmissibility (seat over floor), and modes by LSCF.
    Frf(crate::cli::analyze::FrfArgs),
    /// Durability of one signal: rainflow cycles (ASTM E1049-85), Miner damage on a
    /// Basquin S-N curve, the damage-equivalent range, rainflow matrices and level
    /// crossings; streams, so an eight-hour channel costs its residue.
    Fatigue(crate::cli::analyze::FatigueArgs),
    /// The offset and drift between the clocks of two records of one motion (a rig
    /// controller and a vehicle logger), from the motion itself.
    Align(crate::cli::analyze::AlignArgs),
    /// Natural frequency and damping: time-history method on a free decay (Cai & Gu)
    /// and/or the spectral peak, with an SDOF fit when the input is given.
    Natfreq(crate::cli::analyze::NatfreqArgs),
    /// ISO 2631-1 / GB/T 4970 weighted vibration: aw, Leq, VDV, MTVV per axis and combined.
    Leq(crate::cli::analyze::LeqArgs),
    /// Analyse a campaign: every recording (files, folders, globs) with the analyses its
    /// kind gets, on all cores, then the joint air-spring fit and the tables over speeds
    /// and seats; metrics.parquet, the signals as a Parquet dataset, index.html. Only new
    /// or changed recordings are analysed again.
    Campaign(crate::cli::campaign::CampaignArgs),
    /// Compare a simulated signal with a measured one: ISO/TS 18571, NRMSE, Sprague &
    /// Geers, Russell, peaks, Leq and one-third-octave band differences.
    Compare(crate::cli::analyze::CompareArgs),
    /// Validate simulations against measurements from a config (pairs, metrics,
    /// tolerances): HTML, JSON and Markdown report. Exits 3 when a check fails.
    Validate {
        /// Validation config (TOML): pairs, metrics, tolerances; see docs/ANALYSIS.md.
        #[arg(long, short, required_unless_present = "seeds")]
        config: Option<PathBuf>,
        /// Recompute the seed papers' numbers with the built-in models instead, and
        /// report them against the papers (seeds.html, .json, .md).
        #[arg(long, conflicts_with = "config")]
        seeds: bool,
        /// Report folder.
        #[arg(short, long, default_value = "validation")]
        output: PathBuf,
        /// Write every plot as PNG too, beside its SVG (bundled font, no system fonts).
        #[arg(long)]
        png: bool,
        /// Print the report's results as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Fit characteristics to test data.
    #[command(subcommand)]
    Fit(crate::cli::analyze::FitCommand),
    /// Run the whole job on built-in data and write everything to one folder.
    Demo {
        /// Output folder.
        #[arg(long, default_value = "bellows-demo")]
        out: PathBuf,
        /// Seconds of each random-road run (GB/T 4970 asks for about 180).
        #[arg(long, default_value_t = 60.0)]
        ride_seconds: f64,
        /// Seed of the simulated rig and vehicle: the same seed gives the same results.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Print the results as JSON.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Args, Debug)]
pub struct RecordArgs {
    /// Recorder config (TOML); see docs/RECORDING.md.
    #[arg(long, short)]
    pub config: Option<PathBuf>,
    /// A source without a config file: socketcan:IFACE, socketcand:HOST[:PORT]/BUS or candump:FILE. Repeatable.
    #[arg(long = "source", short = 's')]
    pub sources: Vec<String>,
    /// Replay candump sources at the pace of their timestamps.
    #[arg(long)]
    pub realtime: bool,
    /// Output directory (overrides the config).
    #[arg(long, short)]
    pub out: Option<PathBuf>,
    /// File name prefix (overrides the config).
    #[arg(long)]
    pub prefix: Option<String>,
    /// Flush interval in ms: the most a crash can lose (default 1000).
    #[arg(long)]
    pub flush_ms: Option<u64>,
    /// Rotate files at this size in MB.
    #[arg(long)]
    pub rotate_mb: Option<u64>,
    /// Rotate files after this many seconds.
    #[arg(long)]
    pub rotate_s: Option<f64>,
    /// Raw frames one per message (bellows.CanFrame) instead of in batches
    /// (`batch_frames = false` in `[output]`).
    #[arg(long)]
    pub one_frame_per_message: bool,
    /// Control socket path (overrides the config).
    #[arg(long)]
    pub socket: Option<PathBuf>,
    /// Do not open the control socket.
    #[arg(long)]
    pub no_control: bool,
    /// Test-run metadata KEY=VALUE (rig, specimen, operator or any key). Repeatable.
    #[arg(long = "meta", short = 'm')]
    pub meta: Vec<String>,
    /// DBC for every bus that has none in the config: adds decoded /signals channels.
    #[arg(long)]
    pub dbc: Option<PathBuf>,
    /// Serve a live view on IP:PORT (Foxglove WebSocket; open ws://IP:PORT in Foxglove
    /// or Lichtblick). An address other than loopback needs --live-token.
    #[arg(long, value_name = "IP:PORT")]
    pub live: Option<String>,
    /// The token viewers must give (ws://HOST:PORT/?token=...); overrides [live] token.
    #[arg(long, value_name = "TOKEN")]
    pub live_token: Option<String>,
    /// Print the run summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct CtlArgs {
    /// The recorder's control socket (default as `bellows record` uses).
    #[arg(long, global = true)]
    pub socket: Option<PathBuf>,
    #[command(subcommand)]
    pub command: CtlCommand,
}

#[derive(Subcommand, Debug)]
pub enum CtlCommand {
    /// Per bus: frames, frames/s, errors, drops, last frame; the current file and its
    /// size; every decoded signal's last value, minimum and maximum; the live view's viewers.
    Status {
        /// Machine-readable output.
        #[arg(long)]
        json: bool,
    },
    /// Put an operator mark into the recording.
    Mark {
        /// The mark's text, e.g. "valve change".
        text: String,
    },
    /// Close the current file and continue in a new one.
    Split,
    /// Stop recording and close the file.
    Stop,
    /// Start the signals' minima and maxima (in `status`) again from now.
    ResetStats,
}

pub fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Record(a) => record(a),
        Command::Ctl(a) => ctl(a),
        Command::Info { file, verify, json } => {
            let info = recording::info(&file, verify)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&info)?);
            } else {
                print!("{}", crate::cli::report::info_text(&info));
            }
            // A check that finds damage, or a file not closed, says so in its exit
            // status too (scripts check files this way).
            Ok(if verify && !info.is_sound() { ExitCode::from(2) } else { ExitCode::SUCCESS })
        }
        Command::Recover { input, output, json } => {
            let r = recording::rewrite::recover(&input, &output)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                print!("{}", report::recover_text(&r));
            }
            // Never a success after losing what could be read: damaged chunks passed
            // over, or fewer messages than the input's own summary counts.
            if r.lost_readable() {
                eprintln!(
                    "recover lost readable records: {} of the input's messages are not in {} ({} damaged chunk(s))",
                    r.lost_messages(),
                    r.output.display(),
                    r.damaged.len()
                );
                return Ok(ExitCode::from(3));
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Import { file, output, dbc, format, one_frame_per_message, json }
            if format.is_none() && export::input::FileKind::of(&file) == Some(export::input::FileKind::Rpc3) =>
        {
            if dbc.is_some() || one_frame_per_message {
                bail!(
                    "{}: an RPC III file holds no CAN frames: --dbc and --one-frame-per-message do not apply",
                    file.display()
                );
            }
            let r = export::rpc3::import(&file, &output)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                eprintln!(
                    "imported {} channels of {} points at {} Hz from {} into {} (start from {})",
                    r.signals.len(),
                    r.samples,
                    r.rate_hz,
                    file.display(),
                    r.output.display(),
                    r.time_source
                );
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Import { file, output, dbc, format, one_frame_per_message, json } => {
            import(&daq::import::ImportConfig { log: file, output, dbc, format, one_frame_per_message }, json)
        }
        Command::Decode { input, dbc, bus, output, json } => {
            let db = std::sync::Arc::new(recording::dbc::Database::load(&dbc)?);
            let r = recording::rewrite::decode(&input, &output, recording::rewrite::Decode { db, bus })?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                println!(
                    "decoded {} frames into {} ({} frames had ids {} does not define)",
                    r.decoded,
                    r.output.display(),
                    r.unknown_ids,
                    dbc.display()
                );
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Export { input, format, output, signals, start, end, counter_rate_hz, resample_hz, json } => {
            let r = export::export(
                &input,
                format,
                &output,
                &export::Selection { signals, start_s: start, end_s: end, counter_rate_hz, resample_hz },
            )?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                for t in &r.tables {
                    println!("{}: {} rows, {}", t.file.display(), t.rows, t.columns.join(", "));
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Dump { file, bus, format, output, json } => {
            let r = canlog::dump(&file, bus.as_deref(), format, output.as_deref())?;
            if json {
                eprintln!("{}", serde_json::to_string_pretty(&r)?);
            } else if !r.channels.is_empty() {
                let map: Vec<String> =
                    r.channels.iter().map(|c| format!("{} = channel {}", c.bus, c.channel)).collect();
                eprintln!("{} frames; {}", r.frames, map.join(", "));
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Demo { out, ride_seconds, seed, json } => crate::cli::demo::run(out, ride_seconds, seed, json),
        Command::Sim(c) => crate::cli::sim::run(c),
        Command::Drive(c) => crate::cli::drive::run(c),
        Command::Psd(a) => crate::cli::analyze::psd(a),
        Command::Frf(a) => crate::cli::analyze::frf(a),
        Command::Fatigue(a) => crate::cli::analyze::fatigue(a),
        Command::Align(a) => crate::cli::analyze::align(a),
        Command::Natfreq(a) => crate::cli::analyze::natfreq(a),
        Command::Leq(a) => crate::cli::analyze::leq(a),
        Command::Campaign(a) => crate::cli::campaign::run(a),
        Command::Fit(c) => crate::cli::analyze::fit(c),
        Command::Compare(a) => crate::cli::analyze::compare(a),
        Command::Validate { seeds: true, output, json, .. } => {
            let rows = validate::seeds::regression();
            let files = validate::seeds::write(&rows, &output)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                for r in &rows {
                    println!(
                        "{}  {}: {}: paper {}, ours {} ({:+.2} {})",
                        match (r.held, r.pass) {
                            (false, _) => "GAP ",
                            (true, true) => "PASS",
                            (true, false) => "FAIL",
                        },
                        r.paper,
                        r.quantity,
                        validate::number::given(r.paper_value, r.unit),
                        validate::number::quantity(r.ours, r.unit),
                        r.difference,
                        r.difference_unit
                    );
                }
                println!("report: {}", files[0].display());
            }
            // Known gaps (rows not held) are reported, never failures.
            Ok(if rows.iter().all(|r| r.pass || !r.held) { ExitCode::SUCCESS } else { ExitCode::from(3) })
        }
        Command::Validate { config, output, png, json, .. } => {
            let config = config.context("--config is required without --seeds")?;
            let r = validate::report::run(&config, &output, png)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                for p in &r.pairs {
                    let failed: Vec<&str> = p.checks.iter().filter(|c| !c.pass).map(|c| c.metric).collect();
                    if failed.is_empty() {
                        println!("PASS  {}", p.name);
                    } else {
                        println!("FAIL  {}: {}", p.name, failed.join(", "));
                    }
                }
                println!("{}: {}", if r.pass { "PASS" } else { "FAIL" }, r.html.display());
            }
            Ok(if r.pass { ExitCode::SUCCESS } else { ExitCode::from(3) })
        }
        Command::Gen { out, buses, ids, rate_hz, seconds, seed, serve, wait_clients } => {
            let positive = |x: f64| x > 0.0 && x.is_finite();
            if !positive(rate_hz) || !positive(seconds) || buses == 0 || ids == 0 || buses * ids > 255 {
                bail!("--rate-hz and --seconds must be positive, and buses x ids between 1 and 255");
            }
            let plan = datasets::traffic::Plan::uniform(buses, ids, rate_hz, seconds, seed);
            if let Some(addr) = serve {
                let shutdown = recording::Shutdown::new();
                for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
                    signal_hook::flag::register(sig, shutdown.flag()).context("cannot install signal handler")?;
                }
                // In real time from now: frame times are shifted so the first is the
                // current wall-clock time, as on a live bus.
                let traffic = daq::deliver::Traffic {
                    name: "gen".into(),
                    buses: plan.buses.clone(),
                    frames: Box::new(plan.frames().map(|f| (f.bus, f.frame()))),
                    dbc: None,
                    test_run: Default::default(),
                };
                let target = daq::deliver::Target::Socketcand { addr, clients: wait_clients };
                let d = daq::deliver::deliver(traffic, &target, true, &shutdown, &mut |m| eprintln!("{m}"))?;
                eprintln!("sent {} frames", d.frames);
                return Ok(ExitCode::SUCCESS);
            }
            let out = out.context("--out is required without --serve")?;
            let file = std::fs::File::create(&out).with_context(|| format!("cannot create {}", out.display()))?;
            let mut w = std::io::BufWriter::with_capacity(1 << 20, file);
            let n = plan.write_candump(&mut w).with_context(|| format!("cannot write {}", out.display()))?;
            std::io::Write::flush(&mut w).with_context(|| format!("cannot write {}", out.display()))?;
            eprintln!("wrote {n} frames to {}", out.display());
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn record(a: RecordArgs) -> Result<ExitCode> {
    let mut config = match &a.config {
        Some(path) => RecorderConfig::load(path)?,
        None => RecorderConfig::default(),
    };
    for spec in &a.sources {
        config.buses.push(parse_source_spec(spec, a.realtime)?);
    }
    if a.realtime {
        for b in &mut config.buses {
            if let BusConfig::Log(c) = b {
                c.realtime = true;
            }
        }
    }
    if let Some(dbc) = &a.dbc {
        for b in &mut config.buses {
            b.dbc_mut().get_or_insert_with(|| dbc.clone());
        }
    }
    if let Some(o) = a.out {
        config.output.dir = o;
    }
    if let Some(p) = a.prefix {
        config.output.prefix = p;
    }
    if let Some(f) = a.flush_ms {
        config.output.flush_interval_ms = f;
    }
    if let Some(m) = a.rotate_mb {
        config.output.rotate_bytes = Some(m * 1_000_000);
    }
    if a.rotate_s.is_some() {
        config.output.rotate_seconds = a.rotate_s;
    }
    if a.one_frame_per_message {
        config.output.batch_frames = false;
    }
    if let Some(s) = a.socket {
        config.control.socket = Some(s);
    }
    if a.no_control {
        config.control.disabled = true;
    }
    if a.live.is_some() {
        config.live.listen = a.live;
    }
    if a.live_token.is_some() {
        config.live.token = a.live_token;
    }
    for kv in &a.meta {
        let (k, v) = kv.split_once('=').with_context(|| format!("--meta `{kv}` is not KEY=VALUE"))?;
        config.metadata.extra.insert(k.to_string(), daq::config::meta_value(v));
    }
    config.validate(a.config.as_deref().unwrap_or(std::path::Path::new("command line")))?;

    let shutdown = recording::Shutdown::new();
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, shutdown.flag()).context("cannot install signal handler")?;
    }
    let summary = daq::run(config, shutdown)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        eprint!("{}", report::summary_text(&summary));
    }
    if let Some(e) = &summary.writer_error {
        bail!("recording stopped early: {e}");
    }
    Ok(if summary.source_errors.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(2) })
}

fn import(config: &daq::import::ImportConfig, json: bool) -> Result<ExitCode> {
    let r = daq::import::run(config, recording::Shutdown::new())?;
    if json {
        println!("{}", serde_json::to_string_pretty(&r.summary)?);
    } else {
        eprintln!("imported {} frames from {} into {}", r.frames, config.log.display(), r.output.display());
        for e in &r.summary.source_errors {
            eprintln!("stopped early: {e}");
        }
    }
    if let Some(e) = &r.summary.writer_error {
        bail!("import stopped: {e}");
    }
    Ok(if r.summary.source_errors.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(2) })
}

fn ctl(a: CtlArgs) -> Result<ExitCode> {
    let path = a.socket.unwrap_or_else(control::default_socket_path);
    let (req, json) = match a.command {
        CtlCommand::Status { json } => (Request::Status, json),
        CtlCommand::Mark { text } => (Request::Mark { text }, false),
        CtlCommand::Split => (Request::Split, false),
        CtlCommand::Stop => (Request::Stop, false),
        CtlCommand::ResetStats => (Request::ResetStats, false),
    };
    if req == Request::Status {
        let reply = control::status(&path)?;
        if json {
            println!("{}", serde_json::to_string_pretty(&reply)?);
        } else {
            print!("{}", report::status_text(&reply));
        }
    } else {
        control::request(&path, &req)?;
    }
    Ok(ExitCode::SUCCESS)
}

pub mod analyze;
pub mod campaign;
pub mod demo;
pub mod drive;
pub mod report;
pub mod sim;

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    /// Every argument of every command, nested ones included, says in `--help` what it
    /// is: a user should never meet a bare `--json` or `<FILE>`.
    #[test]
    fn every_argument_has_help() {
        fn walk(cmd: &clap::Command, path: &str, missing: &mut Vec<String>) {
            for arg in cmd.get_arguments() {
                let documented = arg.get_help().is_some_and(|h| !h.to_string().trim().is_empty());
                if !documented && !matches!(arg.get_id().as_str(), "help" | "version") {
                    missing.push(format!("{path} {}", arg.get_id()));
                }
            }
            for sub in cmd.get_subcommands() {
                walk(sub, &format!("{path} {}", sub.get_name()), missing);
            }
        }
        let cli = super::Cli::command();
        let mut missing = Vec::new();
        walk(&cli, "bellows", &mut missing);
        assert!(missing.is_empty(), "arguments without help: {missing:#?}");
        // The walk reaches nested commands (`fit airspring`, `sim ride`, `ctl mark`).
        let names: Vec<_> = cli.get_subcommands().flat_map(|c| c.get_subcommands()).map(|c| c.get_name()).collect();
        assert!(["airspring", "ride", "mark"].iter().all(|n| names.contains(n)), "{names:?}");
    }
}
