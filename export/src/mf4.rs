//! `bellows export --format mf4`: the chosen messages and every raw frame of the window
//! into one ASAM MDF 4.1 file, through `daq`'s writer (which knows the bus-logging
//! layout). The file is written under a temporary name and renamed when complete, so an
//! interrupted export never leaves a file that looks whole.

use std::io::BufWriter;
use std::path::Path;

use daq::series::Table;
use daq::source::mdf::write::{MdfWriter, Signal};

use crate::{ExportError, ExportReport, Format, Result, Selection, TableReport};

/// Write `chosen` and the recording's frames to `dir` (the `.mf4` file, or its folder).
pub(crate) fn export(
    rec: &daq::Recording,
    input: &Path,
    dir: &Path,
    chosen: &[&Table],
    known: &[daq::recording::read::SignalRef],
    sel: &Selection,
    stopped: Option<String>,
) -> Result<ExportReport> {
    let path = crate::one_file(dir, Format::Mf4)?;
    let partial = path.with_extension("mf4.partial");
    let io = |action: &'static str| {
        let p = partial.clone();
        move |source: std::io::Error| ExportError::Io { path: p, action, source }
    };
    let start_ns = rec.start_ns();
    let buses = rec.buses();
    let channels = daq::recording::bus_channels(&buses);
    if let Some(c) = channels.iter().find(|c| c.channel > u16::from(u8::MAX)) {
        return Err(ExportError::Selection(format!(
            "bus `{}` would be bus channel {}, beyond the 255 that MDF bus logging holds here; export one bus at a time",
            c.bus, c.channel
        )));
    }
    let file = std::fs::File::create(&partial).map_err(io("cannot create"))?;
    let mut w = MdfWriter::new(BufWriter::with_capacity(1 << 20, file), start_ns).map_err(io("cannot write"))?;
    let mut report = ExportReport { source: input.to_path_buf(), start_ns, tables: Vec::new(), frames: None, stopped };
    for t in chosen {
        let own = sel.for_table(t);
        let (times, rows) = crate::window_rows(t, start_ns, &own)?;
        let time: Vec<f64> = rows.iter().map(|&k| times[k]).collect();
        let picked: Vec<usize> = (0..t.signals.len()).filter(|&i| own.wants(t, &t.signals[i])).collect();
        // A sample the message did not carry (a multiplexed signal) is NaN.
        let values: Vec<Vec<f64>> =
            picked.iter().map(|&i| rows.iter().map(|&k| t.columns[i][k].unwrap_or(f64::NAN)).collect()).collect();
        let signals: Vec<Signal<'_>> = picked
            .iter()
            .zip(&values)
            .map(|(&i, v)| Signal { name: &t.signals[i], unit: &t.units[i], values: v })
            .collect();
        let name = crate::table_stem(t, known);
        let comment = format!("{}/{} from {}", t.bus, t.message, input.display());
        w.signal_group(&name, &t.bus, &comment, &time, &signals).map_err(io("cannot write"))?;
        let mut columns = vec!["time".to_string()];
        columns.extend(picked.iter().map(|&i| t.signals[i].clone()));
        report.tables.push(TableReport {
            file: path.clone(),
            bus: t.bus.clone(),
            message: t.message.clone(),
            rows: rows.len(),
            columns,
        });
    }
    let number: std::collections::BTreeMap<&str, u8> =
        channels.iter().map(|c| (c.bus.as_str(), c.channel as u8)).collect();
    let werr = io("cannot write");
    let frame_stop = rec.for_each_frame(None, &mut |bus, f| {
        let t = f.time_ns.saturating_sub(start_ns) as f64 / 1e9;
        if !sel.in_window(t) {
            return Ok(());
        }
        w.frame(number[bus], f).map_err(|source| daq::DaqError::Io {
            path: partial.clone(),
            action: "cannot write",
            source,
        })
    })?;
    if let (None, Some(st)) = (&report.stopped, frame_stop) {
        let text = format!(
            "{}: frames readable up to byte {} ({}); the file holds what came before",
            input.display(),
            st.offset,
            st.reason
        );
        tracing::warn!("{text}");
        report.stopped = Some(text);
    }
    report.frames = Some(w.frame_counts());
    let mut properties = vec![
        ("source".to_string(), input.display().to_string()),
        ("start_ns".to_string(), start_ns.to_string()),
        ("start_utc".to_string(), daq::config::utc_text(start_ns)),
    ];
    properties.extend(channels.iter().map(|c| (format!("bus_channel.{}", c.channel), c.bus.clone())));
    let trees = rec.metadata().iter().map(|(name, map)| (name.clone(), map.clone().into_iter().collect())).collect();
    w.comment(&format!("written by Bellows from {}", input.display()), properties, trees);
    for a in rec.attachments() {
        if let Some(bytes) = rec.attachment(&a.name)? {
            w.attach(&a.name, &a.media_type, bytes);
        }
    }
    let out = w.finish().map_err(werr)?;
    out.into_inner().map_err(|e| ExportError::Io {
        path: partial.clone(),
        action: "cannot write",
        source: e.into_error(),
    })?;
    std::fs::rename(&partial, &path).map_err(|source| ExportError::Io {
        path: path.clone(),
        action: "cannot move the finished file to",
        source,
    })?;
    Ok(report)
}
