//! `bellows export --format mf4`: the chosen messages and every raw frame of the window
//! into one ASAM MDF 4.1 file, through `daq`'s writer (which knows the bus-logging
//! layout). One pass over the recording: the frames stream into the file as they are
//! read, the tables follow. The file is written under a temporary name and renamed when
//! complete, so an interrupted export never leaves a file that looks whole.

use std::io::BufWriter;
use std::path::Path;

use canlog::mdf::write::MdfWriter;

use crate::write::{self, ExportReport, Format, Selection, TableReport};
use crate::{ExportError, Result};

/// Write the messages `include` names (their chosen signals) and the recording's frames
/// to `dir` (the `.mf4` file, or its folder). A failed export removes what it wrote.
pub(crate) fn export(
    rec: &recording::Recording,
    input: &Path,
    dir: &Path,
    include: &dyn Fn(&str, &str) -> bool,
    known: &[recording::read::SignalRef],
    sel: &Selection,
) -> Result<ExportReport> {
    let path = write::one_file(dir, Format::Mf4)?;
    let partial = path.with_extension("mf4.partial");
    let r = write(rec, input, &path, &partial, include, known, sel);
    if r.is_err() {
        let _ = std::fs::remove_file(&partial);
    }
    r
}

fn write(
    rec: &recording::Recording,
    input: &Path,
    path: &Path,
    partial: &Path,
    include: &dyn Fn(&str, &str) -> bool,
    known: &[recording::read::SignalRef],
    sel: &Selection,
) -> Result<ExportReport> {
    let (path, partial) = (path.to_path_buf(), partial.to_path_buf());
    let io = |action: &'static str| {
        let p = partial.clone();
        move |source: std::io::Error| ExportError::Io { path: p, action, source }
    };
    let start_ns = rec.start_ns();
    let buses = rec.buses();
    let channels = canlog::bus_channels(&buses);
    if let Some(c) = channels.iter().find(|c| c.channel > u16::from(u8::MAX)) {
        return Err(ExportError::Selection(format!(
            "bus `{}` would be bus channel {}, beyond the 255 that MDF bus logging holds here; export one bus at a time",
            c.bus, c.channel
        )));
    }
    let file = std::fs::File::create(&partial).map_err(io("cannot create"))?;
    let mut w = MdfWriter::new(BufWriter::with_capacity(1 << 20, file), start_ns).map_err(io("cannot write"))?;
    let number: std::collections::BTreeMap<&str, u8> =
        channels.iter().map(|c| (c.bus.as_str(), c.channel as u8)).collect();
    // The tables' groups first, then frames and rows as the one pass reads them.
    let schemas = rec.table_schemas(include);
    let chosen = write::chosen_tables(&schemas, sel, known);
    let mut report = ExportReport::new(input, start_ns, None);
    let mut groups = Vec::new();
    for c in &chosen {
        let t = &schemas[c.table];
        let signals: Vec<(&str, &str)> =
            c.picked.iter().map(|&i| (t.signals[i].as_str(), t.units[i].as_str())).collect();
        let comment = format!("{}/{} from {}", t.bus, t.message, input.display());
        groups.push(w.open_group(&c.stem, &t.bus, &comment, &signals));
        let mut columns = vec!["time".to_string()];
        columns.extend(c.picked.iter().map(|&i| t.signals[i].clone()));
        report.tables.push(TableReport {
            file: path.clone(),
            bus: t.bus.clone(),
            message: t.message.clone(),
            rows: 0,
            columns,
        });
    }
    let w = std::cell::RefCell::new(w);
    let mut frame = |bus: &str, f: &recording::Frame| {
        let t = f.time_ns.saturating_sub(start_ns) as f64 / 1e9;
        if !sel.in_window(t) {
            return Ok(());
        }
        w.borrow_mut().frame(number[bus], f).map_err(|source| recording::RecordingError::Io {
            path: partial.clone(),
            action: "cannot write",
            source,
        })
    };
    let stopped =
        write::stream_rows(rec, include, &schemas, &chosen, start_ns, Some(&mut frame), &mut |k, time, cols| {
            // A sample the message did not carry (a multiplexed signal) is NaN.
            let values: Vec<Vec<f64>> =
                cols.iter().map(|c| c.iter().map(|x| x.unwrap_or(f64::NAN)).collect()).collect();
            let columns: Vec<&[f64]> = values.iter().map(Vec::as_slice).collect();
            report.tables[k].rows += time.len();
            w.borrow_mut().rows(groups[k], time, &columns).map_err(io("cannot write"))
        })?;
    let mut w = w.into_inner();
    report.stopped = write::stopped_text(input, stopped);
    report.frames = Some(w.frame_counts());
    let werr = io("cannot write");
    let mut properties = vec![
        ("source".to_string(), input.display().to_string()),
        ("start_ns".to_string(), start_ns.to_string()),
        ("start_utc".to_string(), recording::time::utc_text(start_ns)),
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
