//! Frame series on disk, written off the solver thread.
//!
//! Layout under the output directory `DIR`:
//! - `DIR/<series>.pvd`: the collection ParaView opens;
//! - `DIR/frames/<part>_NNNNNN.vtu|vtp`: per-frame parts, `NNNNNN` the
//!   index of the written frame (the fluid is part `fluid`, a body `b` is
//!   part `body_b`, see [`Part::fluid`], [`Part::body`]);
//! - `DIR/frames/<part>.vtu|vtp`: static parts (walls), written once and
//!   listed at every frame's time;
//! - `DIR/frames.csv`: the frames' scalars ([`Frame::columns`]), one row
//!   per frame written, flushed with the `.pvd`.
//!
//! The `.pvd` is rewritten atomically after the first frame, then at most
//! every [`PVD_REWRITE_INTERVAL`] (and when the channel has been idle that
//! long) and when the series ends, so a running or crashed series stays
//! readable without rewriting a growing file every frame.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam::channel::{self, Receiver, RecvTimeoutError, Sender};

use super::csv::CsvWriter;
use super::pvd::{PvdCollection, PvdEntry};
use super::vtk::Dataset;
use super::write::{WriteError, check_name};

/// Longest time the `.pvd` on disk lags behind the frames written.
pub const PVD_REWRITE_INTERVAL: Duration = Duration::from_secs(1);

/// A named dataset of a frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    /// Part name: ASCII letters, digits, `_`, `-`; unique within a frame.
    pub name: String,
    /// Its geometry and point data.
    pub dataset: Dataset,
}

impl Part {
    /// A part called `name`.
    pub fn new(name: impl Into<String>, dataset: Dataset) -> Self {
        Self {
            name: name.into(),
            dataset,
        }
    }

    /// The fluid particles, part `fluid` (`frames/fluid_NNNNNN.vtu`).
    pub fn fluid(dataset: Dataset) -> Self {
        Self::new("fluid", dataset)
    }

    /// Deformable body `name`, part `body_<name>`
    /// (`frames/body_<name>_NNNNNN.vtp`).
    pub fn body(name: &str, dataset: Dataset) -> Self {
        Self::new(format!("body_{name}"), dataset)
    }
}

/// Everything written for one instant.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Simulated time (s).
    pub time: f64,
    /// Parts that change from frame to frame.
    pub parts: Vec<Part>,
    /// Scalars of the frame, one row of `DIR/frames.csv` (named columns,
    /// the same in every frame of a series; none: no CSV).
    pub columns: Vec<(&'static str, f64)>,
}

/// Counters of a finished series.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WriterStats {
    /// Frames written to disk.
    pub frames_written: u64,
    /// Frames the senders dropped because the channel was full.
    pub frames_dropped: u64,
    /// Dataset files written (frames' parts and static parts).
    pub files_written: u64,
    /// Bytes of dataset files written.
    pub bytes_written: u64,
}

/// Writes a frame series synchronously; [`FrameWriter::spawn`] runs one on
/// its own thread behind a bounded channel.
#[derive(Debug)]
pub struct FrameWriter {
    frames_dir: PathBuf,
    pvd: PvdCollection,
    /// Static parts' names and files relative to the `.pvd`.
    statics: Vec<(String, String)>,
    stats: WriterStats,
    /// When the `.pvd` was last written, `None` if never or out of date.
    pvd_written: Option<Instant>,
    pvd_dirty: bool,
    /// `frames.csv`, created at the first frame that has columns.
    table: Option<CsvWriter>,
}

impl FrameWriter {
    /// Creates `out_dir/frames/`, writes the static parts there and
    /// prepares `out_dir/<series>.pvd`.
    pub fn create(
        out_dir: impl Into<PathBuf>,
        series: &str,
        static_parts: &[Part],
    ) -> Result<Self, WriteError> {
        check_name(series)?;
        check_unique(static_parts)?;
        let out_dir = out_dir.into();
        let frames_dir = out_dir.join("frames");
        std::fs::create_dir_all(&frames_dir).map_err(|e| WriteError::io(&frames_dir, e))?;
        let mut writer = Self {
            pvd: PvdCollection::new(out_dir.join(format!("{series}.pvd"))),
            frames_dir,
            statics: Vec::new(),
            stats: WriterStats::default(),
            pvd_written: None,
            pvd_dirty: false,
            table: None,
        };
        for part in static_parts {
            let file = format!("{}.{}", part.name, part.dataset.extension());
            writer.write_dataset(&part.dataset, &file)?;
            writer
                .statics
                .push((part.name.clone(), format!("frames/{file}")));
        }
        Ok(writer)
    }

    /// Path of the `.pvd` collection.
    pub fn pvd_path(&self) -> &Path {
        self.pvd.path()
    }

    /// Counters so far (`frames_dropped` is the senders' business).
    pub fn stats(&self) -> WriterStats {
        self.stats
    }

    /// Writes every part of `frame` as `frames/<part>_NNNNNN.<ext>` and adds
    /// them, with the static parts, to the collection at `frame.time`.
    pub fn write_frame(&mut self, frame: &Frame) -> Result<(), WriteError> {
        check_unique(&frame.parts)?;
        let index = self.stats.frames_written;
        for part in &frame.parts {
            let file = format!("{}_{index:06}.{}", part.name, part.dataset.extension());
            self.write_dataset(&part.dataset, &file)?;
            self.pvd.push(PvdEntry {
                time: frame.time,
                part: part.name.clone(),
                file: format!("frames/{file}"),
            });
        }
        self.push_statics(frame.time);
        self.write_row(&frame.columns)?;
        self.stats.frames_written += 1;
        self.pvd_dirty = true;
        let due = self
            .pvd_written
            .is_none_or(|at| at.elapsed() >= PVD_REWRITE_INTERVAL);
        if due {
            self.flush_pvd()?;
        }
        Ok(())
    }

    /// Appends the frame's scalars to `frames.csv`.
    fn write_row(&mut self, columns: &[(&'static str, f64)]) -> Result<(), WriteError> {
        if columns.is_empty() {
            return Ok(());
        }
        let csv_error = |e| WriteError::Csv(Box::new(e));
        if self.table.is_none() {
            let path = self.pvd.path().with_file_name("frames.csv");
            let names: Vec<&str> = columns.iter().map(|(name, _)| *name).collect();
            self.table = Some(CsvWriter::create(&path, &names).map_err(csv_error)?);
        }
        let values: Vec<f64> = columns.iter().map(|(_, v)| *v).collect();
        if let Some(table) = &mut self.table {
            table.row(&values).map_err(csv_error)?;
        }
        Ok(())
    }

    /// Rewrites the `.pvd` (and flushes `frames.csv`) if frames were added
    /// since it was last written.
    pub fn flush_pvd(&mut self) -> Result<(), WriteError> {
        if self.pvd_dirty {
            if let Some(table) = &mut self.table {
                table.flush().map_err(|e| WriteError::Csv(Box::new(e)))?;
            }
            self.pvd.write()?;
            self.pvd_dirty = false;
            self.pvd_written = Some(Instant::now());
        }
        Ok(())
    }

    /// Writes the final `.pvd` (listing the static parts at t = 0 if no
    /// frame came) and returns the counters.
    pub fn finish(mut self) -> Result<WriterStats, WriteError> {
        if self.stats.frames_written == 0 && !self.statics.is_empty() {
            self.push_statics(0.0);
            self.pvd_dirty = true;
        }
        self.flush_pvd()?;
        Ok(self.stats)
    }

    /// Starts a writer thread for the series (see [`FrameWriter::create`])
    /// fed by a channel of `capacity` frames. The thread ends when every
    /// [`FrameSender`] is dropped, or at the first write error, and returns
    /// the counters.
    pub fn spawn(
        out_dir: impl Into<PathBuf>,
        series: &str,
        capacity: usize,
        static_parts: &[Part],
    ) -> Result<(FrameSender, JoinHandle<Result<WriterStats, WriteError>>), WriteError> {
        let writer = Self::create(out_dir, series, static_parts)?;
        let (tx, rx) = channel::bounded(capacity);
        let dropped = Arc::new(AtomicU64::new(0));
        let sender = FrameSender {
            tx,
            dropped: Arc::clone(&dropped),
        };
        let frames_dir = writer.frames_dir.clone();
        let handle = std::thread::Builder::new()
            .name("sphaptic-output".to_owned())
            .spawn(move || writer.run(&rx, &dropped))
            .map_err(|e| WriteError::io(&frames_dir, e))?;
        Ok((sender, handle))
    }

    /// The writer thread: frames until the channel disconnects, the `.pvd`
    /// refreshed when the channel idles.
    fn run(mut self, rx: &Receiver<Frame>, dropped: &AtomicU64) -> Result<WriterStats, WriteError> {
        loop {
            match rx.recv_timeout(PVD_REWRITE_INTERVAL) {
                Ok(frame) => self.write_frame(&frame)?,
                Err(RecvTimeoutError::Timeout) => self.flush_pvd()?,
                Err(RecvTimeoutError::Disconnected) => break,
            }
        }
        let mut stats = self.finish()?;
        stats.frames_dropped = dropped.load(Ordering::Relaxed);
        Ok(stats)
    }

    fn push_statics(&mut self, time: f64) {
        for (name, file) in &self.statics {
            self.pvd.push(PvdEntry {
                time,
                part: name.clone(),
                file: file.clone(),
            });
        }
    }

    fn write_dataset(&mut self, dataset: &Dataset, file: &str) -> Result<(), WriteError> {
        let bytes = dataset.write(&self.frames_dir.join(file))?;
        self.stats.files_written += 1;
        self.stats.bytes_written += bytes as u64;
        Ok(())
    }
}

/// Hands frames to a [`FrameWriter`] thread without ever blocking.
#[derive(Clone, Debug)]
pub struct FrameSender {
    tx: Sender<Frame>,
    dropped: Arc<AtomicU64>,
}

impl FrameSender {
    /// Queues `frame` for writing; if the channel is full (or the writer
    /// has stopped) drops it, counts it and returns false.
    pub fn try_send(&self, frame: Frame) -> bool {
        let sent = self.tx.try_send(frame).is_ok();
        if !sent {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
        sent
    }

    /// Frames dropped so far by all senders of this writer.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

fn check_unique(parts: &[Part]) -> Result<(), WriteError> {
    for (i, part) in parts.iter().enumerate() {
        check_name(&part.name)?;
        if parts[..i].iter().any(|p| p.name == part.name) {
            return Err(WriteError::DuplicatePart {
                name: part.name.clone(),
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::vtk::PointArray;
    use crate::output::vtk::read_back::{assert_well_formed, attribute, floats};

    fn temp_dir(test: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("sphaptic-frames-{test}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    fn fluid(n: usize, time: f64) -> Dataset {
        let positions: Vec<[f32; 3]> = (0..n)
            .map(|i| [i as f32 * 0.01, time as f32, 0.0])
            .collect();
        Dataset::Points {
            arrays: vec![PointArray::scalars(
                "density",
                vec![1000.0 + time as f32; n],
            )],
            positions,
        }
    }

    fn triangle() -> Dataset {
        Dataset::Poly {
            positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            polys: vec![vec![0, 1, 2]],
            arrays: vec![],
        }
    }

    #[test]
    fn threaded_series_writes_every_frame_and_lists_it_in_the_pvd() {
        let dir = temp_dir("series");
        let walls = [Part::new("walls", triangle())];
        let (sender, handle) = FrameWriter::spawn(&dir, "run", 64, &walls).unwrap();
        let frames = 5;
        for k in 0..frames {
            let time = k as f64 * 0.01;
            let frame = Frame {
                time,
                parts: vec![Part::fluid(fluid(10, time)), Part::body("ball", triangle())],
                columns: vec![("sim_time", time), ("frame", k as f64)],
            };
            assert!(sender.try_send(frame));
        }
        drop(sender);
        let stats = handle.join().unwrap().unwrap();
        assert_eq!(stats.frames_written, frames);
        assert_eq!(stats.frames_dropped, 0);
        assert_eq!(stats.files_written, 1 + 2 * frames);

        let pvd = std::fs::read_to_string(dir.join("run.pvd")).unwrap();
        assert_well_formed(&pvd);
        assert_eq!(pvd.matches("<DataSet ").count() as u64, 3 * frames);
        for k in 0..frames {
            for file in [
                format!("frames/fluid_{k:06}.vtu"),
                format!("frames/body_ball_{k:06}.vtp"),
            ] {
                assert!(pvd.contains(&format!("file=\"{file}\"")), "{file} listed");
                assert!(dir.join(&file).is_file(), "{file} written");
            }
        }
        assert_eq!(
            pvd.matches("file=\"frames/walls.vtp\"").count() as u64,
            frames
        );
        assert_eq!(attribute(&pvd, "fluid_000003", "timestep"), "0.03");
        let xml = std::fs::read_to_string(dir.join("frames/fluid_000004.vtu")).unwrap();
        assert_eq!(floats(&xml, "Name=\"density\""), vec![1000.04; 10]);
        let table = std::fs::read_to_string(dir.join("frames.csv")).unwrap();
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(lines.len() as u64, 1 + frames, "{table}");
        assert_eq!(lines[0], "sim_time,frame");
        assert_eq!(lines[4], "0.03,3");
        std::fs::remove_dir_all(dir).unwrap();
    }

    /// Opens a written series in ParaView's own reader. Needs `pvpython`
    /// (Debian package `paraview`); run with `cargo test -p sphaptic-server
    /// --lib paraview -- --ignored`.
    #[test]
    #[ignore = "needs pvpython"]
    fn paraview_reads_the_series_back() {
        let dir = temp_dir("paraview");
        let walls = [Part::new("walls", triangle())];
        let mut writer = FrameWriter::create(&dir, "run", &walls).unwrap();
        for k in 0..3 {
            let time = k as f64 * 0.5;
            let parts = vec![Part::fluid(fluid(7, time)), Part::body("ball", triangle())];
            writer
                .write_frame(&Frame {
                    time,
                    parts,
                    columns: vec![],
                })
                .unwrap();
        }
        writer.finish().unwrap();
        let script = r#"
import sys
from paraview.simple import PVDReader, servermanager
reader = PVDReader(FileName=sys.argv[1])
assert list(reader.TimestepValues) == [0.0, 0.5, 1.0], reader.TimestepValues
reader.UpdatePipeline(1.0)
blocks = servermanager.Fetch(reader)
names = [blocks.GetMetaData(b).Get(blocks.NAME()) for b in range(blocks.GetNumberOfBlocks())]
assert names == ["fluid", "body_ball", "walls"], names
fluid = blocks.GetBlock(0).GetBlock(0)
assert fluid.GetNumberOfPoints() == 7 and fluid.GetNumberOfCells() == 7
density = fluid.GetPointData().GetArray("density").GetRange(0)
assert abs(density[0] - 1001.0) < 1e-3, density
print("paraview ok")
"#;
        let output = std::process::Command::new("pvpython")
            .arg("--force-offscreen-rendering")
            .arg("-c")
            .arg(script)
            .arg(dir.join("run.pvd"))
            .output()
            .expect("pvpython runs");
        let stdout = String::from_utf8_lossy(&output.stdout);
        assert!(
            stdout.contains("paraview ok"),
            "{stdout}{}",
            String::from_utf8_lossy(&output.stderr)
        );
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn full_channel_drops_and_counts_frames_without_blocking() {
        // A one-frame channel flooded with frames faster than they can be
        // written: every frame is either written or dropped and counted,
        // and try_send never waits.
        let dir = temp_dir("drops");
        let (sender, handle) = FrameWriter::spawn(&dir, "run", 1, &[]).unwrap();
        let sent = 200u64;
        let mut accepted = 0;
        let mut slowest = Duration::ZERO;
        for k in 0..sent {
            let frame = Frame {
                time: k as f64,
                parts: vec![Part::fluid(fluid(2000, k as f64))],
                columns: vec![],
            };
            let start = Instant::now();
            accepted += u64::from(sender.try_send(frame));
            slowest = slowest.max(start.elapsed());
        }
        assert_eq!(sender.dropped(), sent - accepted);
        drop(sender);
        let stats = handle.join().unwrap().unwrap();
        assert_eq!(stats.frames_written, accepted);
        assert_eq!(stats.frames_dropped, sent - accepted);
        assert!(stats.frames_dropped > 0, "the flood overflowed the channel");
        assert!(
            slowest < Duration::from_millis(50),
            "try_send took {slowest:?}"
        );
        let pvd = std::fs::read_to_string(dir.join("run.pvd")).unwrap();
        assert_eq!(pvd.matches("<DataSet ").count() as u64, accepted);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn static_parts_alone_make_a_readable_series() {
        let dir = temp_dir("static");
        let writer =
            FrameWriter::create(&dir, "walls_only", &[Part::new("walls", triangle())]).unwrap();
        writer.finish().unwrap();
        let pvd = std::fs::read_to_string(dir.join("walls_only.pvd")).unwrap();
        assert_eq!(pvd.matches("<DataSet ").count(), 1);
        assert!(dir.join("frames/walls.vtp").is_file());
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn duplicate_and_unsafe_part_names_are_rejected() {
        let dir = temp_dir("names");
        let mut writer = FrameWriter::create(&dir, "run", &[]).unwrap();
        let twice = Frame {
            time: 0.0,
            parts: vec![Part::fluid(fluid(1, 0.0)), Part::fluid(fluid(1, 0.0))],
            columns: vec![],
        };
        assert!(matches!(
            writer.write_frame(&twice),
            Err(WriteError::DuplicatePart { .. })
        ));
        let escape = Frame {
            time: 0.0,
            parts: vec![Part::new("../x", fluid(1, 0.0))],
            columns: vec![],
        };
        assert!(matches!(
            writer.write_frame(&escape),
            Err(WriteError::InvalidName { .. })
        ));
        assert!(FrameWriter::create(&dir, "a/b", &[]).is_err());
        std::fs::remove_dir_all(dir).unwrap();
    }
}
