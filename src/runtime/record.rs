//! Recording: one row per plant step (step index, sim time, applied command, outputs — the
//! outputs include the actual deflections `delta_<surface>`), handed from the real-time thread
//! through a bounded wait-free SPSC ring (rtrb) to a writer thread that writes CSV and MCAP.
//!
//! The real-time side ([`RecordProducer::push`]) never blocks or allocates: when the ring is
//! full the row is dropped and counted. The writer thread owns all file I/O; files are created
//! (and errors reported) in [`start_recorder`], flushed and closed by
//! [`RecorderHandle::finish`].
//!
//! # Formats
//!
//! * **CSV**: one header line `step_index,sim_time_s [s],cmd:<surface> [rad]…,<output> [unit]…` (`cmd:throttle [1]`
//!   for the engine's channel)
//!   (name, a space, the unit in brackets), then one line per row. Floats are written in Rust's
//!   shortest round-trip form, so the CSV reproduces the f64 values bit for bit.
//! * **MCAP** (uncompressed chunks, with summary/index): the plant's Foxglove channels
//!   ([`crate::channels`]: `/aeroplant/state`, `/modal`, `/surfaces`, `/sensors`, `/gust`,
//!   `/command`, `/info`; JSON messages with JSON Schemas), the same topics and schemas the live
//!   bridge (`aeroplant foxglove`) serves, so a recording opens in Foxglove exactly like a live
//!   run. One message per step on each output channel and on `command` (the command held over
//!   the preceding step, `seq` 0), and the plant's Info once at the start. Log and publish time
//!   are the simulated time in ns, continued across resets ([`crate::channels::Timeline`]), so
//!   players show one timeline; messages carry `epoch` (resets since the start of the
//!   recording), `step_index` and `sim_time_s`.
//!
//! A row's `step_index` is the number of steps completed since the last reset, as in the
//! protocol's State: its outputs are at t = step_index·dt and `cmd` is the command that was
//! held over the preceding step. A reset shows as a step index that does not increase; the
//! MCAP messages number the epochs from 0 at the start of the recording.

use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

use rtrb::{Consumer, Producer, RingBuffer};

use crate::channels::{document_spec, ChannelSpec, Channels, Kind, Timeline};
use crate::plant::DiscretePlant;
use crate::statespace::Signal;

/// Names and units of what is recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordLayout {
    pub plant_id: String,
    pub dt_s: f64,
    pub surfaces: Vec<String>,
    pub outputs: Vec<Signal>,
    /// The plant's protocol Info, written once to the MCAP `info` channel.
    pub info: aeroplant_proto::Info,
}

impl RecordLayout {
    /// The layout of `plant` run as `plant_id`; its Info says mode `batch` (an offline run)
    /// until [`with_info`](Self::with_info) gives the running plant's own.
    pub fn from_plant(plant: &DiscretePlant, plant_id: &str) -> Self {
        Self {
            plant_id: plant_id.to_string(),
            dt_s: plant.dt_s(),
            surfaces: plant.surfaces().to_vec(),
            outputs: plant.outputs_signals().to_vec(),
            info: crate::runtime::info::protocol_info(plant, plant_id, aeroplant_proto::Mode::Batch, ""),
        }
    }

    /// The same layout with the Info the plant publishes.
    pub fn with_info(mut self, info: aeroplant_proto::Info) -> Self {
        self.info = info;
        self
    }

    /// The Foxglove channels of this layout.
    pub fn channels(&self) -> Channels {
        let outputs: Vec<_> = self.outputs.iter().map(crate::runtime::info::output_info).collect();
        Channels::new(&self.plant_id, &self.surfaces, &outputs)
    }

    /// f64 slots per row in the ring: step, time, commands, outputs.
    pub fn row_width(&self) -> usize {
        2 + self.surfaces.len() + self.outputs.len()
    }
}

/// Where to record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecorderSettings {
    pub csv: Option<PathBuf>,
    pub mcap: Option<PathBuf>,
    /// Ring capacity in rows.
    pub ring_rows: usize,
}

impl Default for RecorderSettings {
    fn default() -> Self {
        Self { csv: None, mcap: None, ring_rows: crate::defaults::RING_ROWS }
    }
}

/// Recording errors (always name the file).
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{}: {err}", path.display())]
    Io { path: PathBuf, err: std::io::Error },
    #[error("{path}: MCAP: {message}")]
    Mcap { path: PathBuf, message: String },
    #[error("recorder thread panicked")]
    Panicked,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RecordError + '_ {
    move |err| RecordError::Io { path: path.to_path_buf(), err }
}

/// An owned row (offline simulation output, writer-thread scratch).
#[derive(Debug, Clone, PartialEq)]
pub struct RecordRow {
    pub step_index: u64,
    pub sim_time_ns: u64,
    pub cmd: Vec<f64>,
    pub y: Vec<f64>,
}

/// Shortest round-trip float text; non-finite values (never produced by the plant) as `nan` /
/// `inf`.
fn push_f64(s: &mut String, v: f64) {
    if v.is_finite() {
        let _ = write!(s, "{v:?}");
    } else {
        let _ = write!(s, "{v}");
    }
}

/// CSV + MCAP writers for rows (used by the writer thread and by offline runs).
pub struct RowWriter {
    layout: RecordLayout,
    csv: Option<(PathBuf, BufWriter<File>)>,
    mcap: Option<McapSink>,
    line: String,
    rows: u64,
    /// Reset bookkeeping (see the module docs): the last row's step, the epoch, the timeline.
    last_step: Option<u64>,
    epoch: u32,
    timeline: Timeline,
}

/// The MCAP side of a [`RowWriter`]: the channels and their ids (output channels in
/// [`Channels::output_specs`] order, then command).
struct McapSink {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: Channels,
    output_ids: Vec<u16>,
    command_id: u16,
    seq: u32,
}

impl McapSink {
    fn add(
        mw: &mut mcap::Writer<BufWriter<File>>,
        spec: &ChannelSpec,
        merr: &impl Fn(mcap::McapError) -> RecordError,
    ) -> Result<u16, RecordError> {
        let sid =
            mw.add_schema(spec.schema_name, crate::channels::SCHEMA_ENCODING, spec.schema.as_bytes()).map_err(merr)?;
        mw.add_channel(sid, &spec.topic, crate::channels::MESSAGE_ENCODING, &spec.metadata).map_err(merr)
    }

    fn write(&mut self, channel_id: u16, log_time: u64, msg: &[u8]) -> Result<(), RecordError> {
        let header = mcap::records::MessageHeader { channel_id, sequence: self.seq, log_time, publish_time: log_time };
        self.writer
            .write_to_known_channel(&header, msg)
            .map_err(|e| RecordError::Mcap { path: self.path.clone(), message: e.to_string() })?;
        self.seq = self.seq.wrapping_add(1);
        Ok(())
    }
}

impl RowWriter {
    /// Creates the files and writes the CSV header and the MCAP header/schema/channel.
    pub fn create(csv: Option<&Path>, mcap_path: Option<&Path>, layout: &RecordLayout) -> Result<Self, RecordError> {
        let mut w = Self {
            layout: layout.clone(),
            csv: None,
            mcap: None,
            line: String::with_capacity(64 * layout.row_width()),
            rows: 0,
            last_step: None,
            epoch: 0,
            timeline: Timeline::default(),
        };
        if let Some(p) = csv {
            let mut f = BufWriter::new(File::create(p).map_err(io_err(p))?);
            let mut h = String::from("step_index,sim_time_s [s]");
            for (k, s) in layout.surfaces.iter().enumerate() {
                // The channel's unit: rad for a surface, 1 for the engine's throttle.
                let unit = layout.info.surfaces.get(k).map_or("rad", |i| i.unit.as_str());
                let _ = write!(h, ",cmd:{s} [{unit}]");
            }
            for o in &layout.outputs {
                let _ = write!(h, ",{} [{}]", o.name, o.unit);
            }
            h.push('\n');
            f.write_all(h.as_bytes()).map_err(io_err(p))?;
            w.csv = Some((p.to_path_buf(), f));
        }
        if let Some(p) = mcap_path {
            let merr = |e: mcap::McapError| RecordError::Mcap { path: p.to_path_buf(), message: e.to_string() };
            let f = BufWriter::new(File::create(p).map_err(io_err(p))?);
            let mut mw = mcap::WriteOptions::new().compression(None).profile("").create(f).map_err(merr)?;
            let channels = layout.channels();
            let output_ids = channels
                .output_specs()
                .map(|spec| McapSink::add(&mut mw, spec, &merr))
                .collect::<Result<Vec<_>, _>>()?;
            let command_id = McapSink::add(&mut mw, channels.command_spec(), &merr)?;
            let info = serde_json::to_value(&layout.info)
                .map_err(|e| RecordError::Mcap { path: p.to_path_buf(), message: format!("Info: {e}") })?;
            let info_id = McapSink::add(&mut mw, &document_spec(Kind::Info, &layout.plant_id, &info), &merr)?;
            let mut sink = McapSink { path: p.to_path_buf(), writer: mw, channels, output_ids, command_id, seq: 0 };
            sink.write(info_id, 0, info.to_string().as_bytes())?;
            w.mcap = Some(sink);
        }
        Ok(w)
    }

    /// Appends one row to every open file.
    pub fn write_row(&mut self, step_index: u64, sim_time_ns: u64, cmd: &[f64], y: &[f64]) -> Result<(), RecordError> {
        let t_s = sim_time_ns as f64 * 1e-9;
        // Steps increase within an epoch; a step that does not follows a reset.
        let new_epoch = self.last_step.is_some_and(|prev| step_index <= prev);
        if new_epoch {
            self.epoch = self.epoch.wrapping_add(1);
        }
        self.last_step = Some(step_index);
        let log_time = self.timeline.log_time(new_epoch, sim_time_ns);
        if let Some((p, f)) = &mut self.csv {
            self.line.clear();
            let _ = write!(self.line, "{step_index},");
            push_f64(&mut self.line, t_s);
            for &v in cmd.iter().chain(y) {
                self.line.push(',');
                push_f64(&mut self.line, v);
            }
            self.line.push('\n');
            f.write_all(self.line.as_bytes()).map_err(io_err(p))?;
        }
        if let Some(m) = &mut self.mcap {
            for k in 0..m.output_ids.len() {
                m.channels.output_message(k, self.epoch, step_index, sim_time_ns, y, &mut self.line);
                m.write(m.output_ids[k], log_time, self.line.as_bytes())?;
            }
            m.channels.command_message(self.epoch, step_index, sim_time_ns, 0, cmd, &mut self.line);
            m.write(m.command_id, log_time, self.line.as_bytes())?;
        }
        self.rows += 1;
        Ok(())
    }

    /// Rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Flushes the CSV, writes the MCAP summary and footer, closes both.
    pub fn finish(mut self) -> Result<u64, RecordError> {
        if let Some((p, mut f)) = self.csv.take() {
            f.flush().map_err(io_err(&p))?;
        }
        if let Some(mut m) = self.mcap.take() {
            let p = m.path.clone();
            m.writer.finish().map_err(|e| RecordError::Mcap { path: p.clone(), message: e.to_string() })?;
            let mut inner = m.writer.into_inner();
            inner.flush().map_err(io_err(&p))?;
        }
        Ok(self.rows)
    }

    pub fn layout(&self) -> &RecordLayout {
        &self.layout
    }
}

/// Writes already computed rows (offline simulation) to CSV and/or MCAP.
pub fn write_rows(
    csv: Option<&Path>,
    mcap_path: Option<&Path>,
    layout: &RecordLayout,
    rows: &[RecordRow],
) -> Result<u64, RecordError> {
    let mut w = RowWriter::create(csv, mcap_path, layout)?;
    for r in rows {
        w.write_row(r.step_index, r.sim_time_ns, &r.cmd, &r.y)?;
    }
    w.finish()
}

/// Real-time side of the recorder: pushes rows into the ring, never blocks.
pub struct RecordProducer {
    tx: Producer<f64>,
    n_cmd: usize,
    n_y: usize,
    dropped: Arc<AtomicU64>,
    pushed: u64,
}

impl RecordProducer {
    /// Pushes one row; returns false (and counts it as dropped) if the ring has no room or the
    /// row has the wrong shape. Allocation-free, wait-free.
    #[inline]
    pub fn push(&mut self, step_index: u64, sim_time_ns: u64, cmd: &[f64], y: &[f64]) -> bool {
        let w = 2 + self.n_cmd + self.n_y;
        if cmd.len() != self.n_cmd || y.len() != self.n_y {
            self.dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        match self.tx.write_chunk_uninit(w) {
            Ok(chunk) => {
                let it = [f64::from_bits(step_index), f64::from_bits(sim_time_ns)]
                    .into_iter()
                    .chain(cmd.iter().copied())
                    .chain(y.iter().copied());
                chunk.fill_from_iter(it);
                self.pushed += 1;
                true
            }
            Err(_) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Rows dropped so far (ring full).
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Rows handed to the writer so far.
    pub fn pushed(&self) -> u64 {
        self.pushed
    }
}

/// What a finished recording contains.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordSummary {
    pub rows_written: u64,
    pub rows_dropped: u64,
    pub csv: Option<PathBuf>,
    pub mcap: Option<PathBuf>,
}

/// Writer-thread handle.
pub struct RecorderHandle {
    stop: Arc<AtomicBool>,
    dropped: Arc<AtomicU64>,
    thread: Option<JoinHandle<Result<u64, RecordError>>>,
    csv: Option<PathBuf>,
    mcap: Option<PathBuf>,
}

impl RecorderHandle {
    /// Stops the writer after it has drained the ring, flushes and closes the files. Rows pushed
    /// after this call are dropped (and counted).
    pub fn finish(mut self) -> Result<RecordSummary, RecordError> {
        self.stop.store(true, Ordering::Release);
        let rows = match self.thread.take().map(|t| t.join()) {
            Some(Ok(r)) => r?,
            Some(Err(_)) => return Err(RecordError::Panicked),
            None => 0,
        };
        Ok(RecordSummary {
            rows_written: rows,
            rows_dropped: self.dropped.load(Ordering::Relaxed),
            csv: self.csv.clone(),
            mcap: self.mcap.clone(),
        })
    }
}

impl Drop for RecorderHandle {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn writer_loop(
    mut rx: Consumer<f64>,
    mut w: RowWriter,
    n_cmd: usize,
    n_y: usize,
    stop: Arc<AtomicBool>,
) -> Result<u64, RecordError> {
    let width = 2 + n_cmd + n_y;
    let mut row = vec![0.0; width];
    loop {
        // Read the stop flag before draining so that rows pushed before finish() are written.
        let stopping = stop.load(Ordering::Acquire) || rx.is_abandoned();
        let mut any = false;
        while let Ok(chunk) = rx.read_chunk(width) {
            let (a, b) = chunk.as_slices();
            row[..a.len()].copy_from_slice(a);
            row[a.len()..].copy_from_slice(b);
            chunk.commit_all();
            let (step, t) = (row[0].to_bits(), row[1].to_bits());
            w.write_row(step, t, &row[2..2 + n_cmd], &row[2 + n_cmd..])?;
            any = true;
        }
        if stopping {
            break;
        }
        if !any {
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
    }
    w.finish()
}

/// Creates the files, the ring (`settings.ring_rows` rows) and the writer thread.
pub fn start_recorder(
    settings: &RecorderSettings,
    layout: &RecordLayout,
) -> Result<(RecordProducer, RecorderHandle), RecordError> {
    let writer = RowWriter::create(settings.csv.as_deref(), settings.mcap.as_deref(), layout)?;
    let (n_cmd, n_y) = (layout.surfaces.len(), layout.outputs.len());
    let width = layout.row_width();
    let (tx, rx) = RingBuffer::new(settings.ring_rows.max(1) * width);
    let stop = Arc::new(AtomicBool::new(false));
    let dropped = Arc::new(AtomicU64::new(0));
    let st = stop.clone();
    let thread = std::thread::Builder::new()
        .name("aeroplant-rec".into())
        .spawn(move || writer_loop(rx, writer, n_cmd, n_y, st))
        .map_err(|err| RecordError::Io { path: PathBuf::from("<recorder thread>"), err })?;
    Ok((
        RecordProducer { tx, n_cmd, n_y, dropped: dropped.clone(), pushed: 0 },
        RecorderHandle { stop, dropped, thread: Some(thread), csv: settings.csv.clone(), mcap: settings.mcap.clone() },
    ))
}
