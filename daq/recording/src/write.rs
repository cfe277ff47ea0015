//! The one writer of Bellows files: the layout (test-run metadata, attachments, the
//! frame and event schemas, a frames channel per bus, decoded channels per DBC message,
//! events) on top of the MCAP format writer [`McapWriter`].
//!
//! The recorder's writer thread creates files with [`RecordingWriter::create`];
//! `recover` and `decode` fill one record by record with
//! [`RecordingWriter::copying`], so a rewritten file goes through the same code, and
//! decoded channels are made by the same [`SignalChannels`], as a recorded one.

use std::collections::BTreeMap;
use std::io::Write;
use std::sync::Arc;

use mcap::McapResult;

use crate::dbc::Database;
use crate::frame::BusId;
use crate::frame::Frame;
use crate::layout::{self, EventKind, EventMsg, TestRun, Topic};
use crate::mcap_writer::{McapOptions, McapWriter};
use crate::signals::SignalChannels;

/// What goes at the head of every file: the test-run metadata and the attachments.
#[derive(Debug, Clone, Default)]
pub struct FileHeader {
    /// The `bellows.test_run` record.
    pub test_run: TestRun,
    /// (name, media type, bytes)
    pub attachments: Vec<(String, String, Vec<u8>)>,
    /// Raw frames in batches (`bellows.CanFrames`, up to [`layout::BATCH_MAX_FRAMES`]
    /// a message) rather than one `bellows.CanFrame` message each.
    pub batch_frames: bool,
}

/// One bus in the file being written.
struct BusOut {
    /// Its frames channel, once created (a copied file has the input's).
    frames: Option<u16>,
    /// Its decoder, with a DBC.
    signals: Option<SignalChannels>,
}

/// A Bellows file being written.
pub struct RecordingWriter<W: Write> {
    mcap: McapWriter<W>,
    frame_schema: Option<u16>,
    /// Whether new frames channels batch their frames.
    batch_frames: bool,
    /// Schemas of this file that are `bellows.CanFrames`.
    batch_schemas: Vec<u16>,
    /// Frames written to each batched frames channel: topic and count, written as the
    /// `bellows.frames` metadata record when the file is finished.
    batched: BTreeMap<u16, (String, u64)>,
    events: Option<u16>,
    /// `/bellows/log`, beside the events channel.
    log: Option<u16>,
    buses: Vec<Option<BusOut>>,
    sequence: u32,
}

impl<W: Write> RecordingWriter<W> {
    /// A new recording: the metadata record and attachments (between chunks), then the
    /// frame and event schemas and the events channel, which open the first chunk.
    pub fn create(out: W, options: &McapOptions, header: &FileHeader) -> McapResult<Self> {
        let mut w = RecordingWriter::copying(out, options)?;
        w.mcap.write_metadata(layout::TEST_RUN_METADATA, &header.test_run.to_map())?;
        let t = crate::time::now_ns();
        for (name, media_type, data) in &header.attachments {
            w.mcap.attach(t, t, name, media_type, data)?;
        }
        w.batch_frames = header.batch_frames;
        w.frame_schema = Some(w.add_frame_schema()?);
        let event_schema = w.mcap.add_schema(layout::EVENT_SCHEMA, layout::ENCODING, &layout::event_schema())?;
        w.events =
            Some(w.mcap.add_channel(event_schema, &Topic::Events.to_string(), layout::ENCODING, &BTreeMap::new())?);
        let log_schema = w.mcap.add_schema(layout::LOG_SCHEMA, layout::ENCODING, &layout::log_schema())?;
        w.log = Some(w.mcap.add_channel(log_schema, &Topic::Log.to_string(), layout::ENCODING, &BTreeMap::new())?);
        Ok(w)
    }

    /// A file that the caller fills with the records of another (`recover`, `decode`):
    /// only the MCAP header is written.
    pub fn copying(out: W, options: &McapOptions) -> McapResult<Self> {
        Ok(RecordingWriter {
            mcap: McapWriter::new(out, options)?,
            frame_schema: None,
            batch_frames: false,
            batch_schemas: Vec::new(),
            batched: BTreeMap::new(),
            events: None,
            log: None,
            buses: Vec::new(),
            sequence: 0,
        })
    }

    /// The raw frames' schema, batched or not.
    fn add_frame_schema(&mut self) -> McapResult<u16> {
        if self.batch_frames {
            let s = self.mcap.add_schema(layout::FRAMES_SCHEMA, layout::ENCODING, &layout::frames_schema())?;
            self.batch_schemas.push(s);
            Ok(s)
        } else {
            self.mcap.add_schema(layout::FRAME_SCHEMA, layout::ENCODING, &layout::frame_schema())
        }
    }

    fn slot(&mut self, bus: BusId) -> &mut Option<BusOut> {
        let i = bus as usize;
        if self.buses.len() <= i {
            self.buses.resize_with(i + 1, || None);
        }
        &mut self.buses[i]
    }

    /// Whether `bus` has been added.
    pub fn has_bus(&self, bus: BusId) -> bool {
        self.buses.get(bus as usize).is_some_and(Option::is_some)
    }

    /// Add a bus: its frames channel (with the source and its clock in the channel
    /// metadata) and, with a DBC, its decoder (decoded channels appear with each
    /// message's first frame).
    pub fn add_bus(
        &mut self,
        bus: BusId,
        name: &str,
        source: Option<&str>,
        clock: Option<layout::signals::Clock>,
        dbc: Option<Arc<Database>>,
    ) -> McapResult<()> {
        let schema = match self.frame_schema {
            Some(s) => s,
            None => {
                let s = self.add_frame_schema()?;
                self.frame_schema = Some(s);
                s
            }
        };
        let meta = layout::signals::frames_metadata(name, source, clock);
        let topic = Topic::frames(name).to_string();
        let frames = self.mcap.add_channel(schema, &topic, layout::ENCODING, &meta)?;
        if self.batch_frames {
            self.batched.insert(frames, (topic, 0));
        }
        *self.slot(bus) = Some(BusOut { frames: Some(frames), signals: dbc.map(|db| SignalChannels::new(db, name)) });
        Ok(())
    }

    /// Decode the frames of a copied bus (`decode`): decoded channels only, the raw
    /// frames being copied with [`RecordingWriter::copy_message`].
    pub fn add_decoder(&mut self, bus: BusId, decoder: SignalChannels) {
        *self.slot(bus) = Some(BusOut { frames: None, signals: Some(decoder) });
    }

    /// The decoder of `bus`, if it has a DBC.
    pub fn decoder(&mut self, bus: BusId) -> Option<&mut SignalChannels> {
        self.buses.get_mut(bus as usize)?.as_mut()?.signals.as_mut()
    }

    /// Every bus's decoder.
    pub fn decoders(&self) -> impl Iterator<Item = (BusId, &SignalChannels)> {
        self.buses.iter().enumerate().filter_map(|(i, b)| Some((i as BusId, b.as_ref()?.signals.as_ref()?)))
    }

    /// Write frames of an added bus: each raw, then decoded when the DBC knows it.
    /// Returns how many (not error frames) the DBC does not define.
    pub fn write_frames(&mut self, bus: BusId, frames: &[Frame]) -> McapResult<u64> {
        let Some(Some(b)) = self.buses.get_mut(bus as usize) else {
            return Err(mcap::McapError::UnknownChannel(self.sequence, bus));
        };
        let Some(channel) = b.frames else {
            return Err(mcap::McapError::UnknownChannel(self.sequence, bus));
        };
        let mut unknown = 0;
        if let Some((_, count)) = self.batched.get_mut(&channel) {
            // Batches, each followed by its frames' decoded messages.
            let mut rest = frames;
            while let Some(first) = rest.first() {
                let t0 = first.time_ns;
                let n = rest
                    .iter()
                    .take(layout::BATCH_MAX_FRAMES)
                    .position(|f| f.time_ns < t0 || f.time_ns - t0 > layout::BATCH_MAX_SPAN_NS)
                    .unwrap_or(rest.len().min(layout::BATCH_MAX_FRAMES));
                let (batch, after) = rest.split_at(n);
                rest = after;
                self.sequence = self.sequence.wrapping_add(1);
                self.mcap.write_message_with(channel, self.sequence, t0, t0, |buf| {
                    for fr in batch {
                        layout::encode_batched_frame(fr, t0, buf);
                    }
                })?;
                *count += batch.len() as u64;
                if let Some(sig) = b.signals.as_mut() {
                    for fr in batch {
                        self.sequence = self.sequence.wrapping_add(1);
                        if !sig.write(&mut self.mcap, fr, self.sequence)? && !fr.is_error() {
                            unknown += 1;
                        }
                    }
                }
            }
            return Ok(unknown);
        }
        for fr in frames {
            self.sequence = self.sequence.wrapping_add(1);
            self.mcap.write_message_with(channel, self.sequence, fr.time_ns, fr.time_ns, |buf| {
                layout::encode_frame(fr, buf)
            })?;
            if let Some(sig) = b.signals.as_mut() {
                self.sequence = self.sequence.wrapping_add(1);
                if !sig.write(&mut self.mcap, fr, self.sequence)? && !fr.is_error() {
                    unknown += 1;
                }
            }
        }
        Ok(unknown)
    }

    /// Decode one frame of a copied bus into its decoded channel, with the raw
    /// message's sequence number. Returns whether the DBC knew it.
    pub fn decode_frame(&mut self, bus: BusId, frame: &Frame, sequence: u32) -> McapResult<bool> {
        match self.buses.get_mut(bus as usize).and_then(Option::as_mut).and_then(|b| b.signals.as_mut()) {
            Some(sig) => sig.write(&mut self.mcap, frame, sequence),
            None => Ok(false),
        }
    }

    /// Write an event on `/bellows/events`.
    pub fn write_event(&mut self, time_ns: u64, kind: EventKind, bus: &str, text: &str, count: u64) -> McapResult<()> {
        let Some(channel) = self.events else {
            return Err(mcap::McapError::UnknownChannel(self.sequence, 0));
        };
        let msg = EventMsg { kind: kind.as_str().into(), bus: bus.into(), text: text.into(), count };
        let data = prost::Message::encode_to_vec(&msg);
        self.sequence = self.sequence.wrapping_add(1);
        self.mcap.write_message(channel, self.sequence, time_ns, time_ns, &data)?;
        if let Some(log) = self.log {
            let data = prost::Message::encode_to_vec(&layout::LogMsg::of_event(time_ns, kind, bus, text));
            self.sequence = self.sequence.wrapping_add(1);
            self.mcap.write_message(log, self.sequence, time_ns, time_ns, &data)?;
        }
        Ok(())
    }

    /// Copy a schema; returns its id in this file.
    pub fn copy_schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> McapResult<u16> {
        let id = self.mcap.add_schema(name, encoding, data)?;
        if name == layout::FRAMES_SCHEMA && !self.batch_schemas.contains(&id) {
            self.batch_schemas.push(id);
        }
        Ok(id)
    }

    /// Copy a channel; returns its id in this file.
    pub fn copy_channel(
        &mut self,
        schema: u16,
        topic: &str,
        encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> McapResult<u16> {
        let id = self.mcap.add_channel(schema, topic, encoding, metadata)?;
        if self.batch_schemas.contains(&schema) && matches!(Topic::parse(topic), Some(Topic::Frames { .. })) {
            self.batched.entry(id).or_insert_with(|| (topic.to_string(), 0));
        }
        Ok(id)
    }

    /// Copy a message onto a channel of this file.
    pub fn copy_message(
        &mut self,
        channel: u16,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> McapResult<()> {
        self.mcap.write_message(channel, sequence, log_time, publish_time, data)?;
        if let Some((_, count)) = self.batched.get_mut(&channel) {
            // A batch that does not decode is copied as it is and counts no frames,
            // as a reader finds none in it.
            *count += layout::batch_len(data).unwrap_or(0);
        }
        Ok(())
    }

    /// A decoded channel `/signals/<bus>/<message>` that no DBC defines (an imported
    /// time history's channels, see [`layout::signals::values_message`]); its messages
    /// are written with [`RecordingWriter::write_values`].
    pub fn add_values_channel(&mut self, bus: &str, m: &crate::dbc::MessageDef, source: &str) -> McapResult<u16> {
        let (name, data) = layout::signals::schema(bus, m);
        let schema = self.mcap.add_schema(&name, layout::ENCODING, &data)?;
        let meta = layout::signals::values_metadata(m, source);
        self.mcap.add_channel(schema, &Topic::signals(bus, &m.name).to_string(), layout::ENCODING, &meta)
    }

    /// One sample of every signal of a channel from [`RecordingWriter::add_values_channel`].
    pub fn write_values(&mut self, channel: u16, time_ns: u64, values: &[f64]) -> McapResult<()> {
        self.sequence = self.sequence.wrapping_add(1);
        self.mcap.write_message_with(channel, self.sequence, time_ns, time_ns, |b| {
            for (i, v) in values.iter().enumerate() {
                layout::signals::encode_value(i, *v, b);
            }
        })
    }

    /// Write a metadata record.
    pub fn write_metadata(&mut self, name: &str, metadata: &BTreeMap<String, String>) -> McapResult<()> {
        self.mcap.write_metadata(name, metadata)
    }

    /// Write an attachment.
    pub fn attach(
        &mut self,
        log_time: u64,
        create_time: u64,
        name: &str,
        media_type: &str,
        data: &[u8],
    ) -> McapResult<()> {
        self.mcap.attach(log_time, create_time, name, media_type, data)
    }

    /// End the open chunk and flush, so everything so far is readable after a crash.
    pub fn flush(&mut self) -> McapResult<()> {
        self.mcap.flush()
    }

    /// Write the frame counts of batched channels (the `bellows.frames` metadata
    /// record, which `info` reads instead of every batch), the summary and the footer.
    pub fn finish(&mut self) -> McapResult<()> {
        if !self.batched.is_empty() {
            let mut counts: BTreeMap<String, String> = BTreeMap::new();
            for (topic, n) in self.batched.values() {
                let total = counts.get(topic).and_then(|c| c.parse::<u64>().ok()).unwrap_or(0) + n;
                counts.insert(topic.clone(), total.to_string());
            }
            self.mcap.write_metadata(layout::FRAME_COUNTS_METADATA, &counts)?;
        }
        self.mcap.finish()
    }

    /// Bytes handed to the output so far.
    pub fn bytes_written(&self) -> u64 {
        self.mcap.bytes_written()
    }

    /// What the file would be if the open chunk were written now (see
    /// [`McapWriter::bytes_estimate`]).
    pub fn bytes_estimate(&self) -> u64 {
        self.mcap.bytes_estimate()
    }

    /// The output.
    pub fn into_inner(self) -> W {
        self.mcap.into_inner()
    }
}
