//! Recordings: a world's [`Snapshot`]s turned into a ParaView series and
//! handed to the frame-writer thread (`output/frames.rs`) through a bounded
//! channel, so the thread that offers a frame never waits on the disk (a
//! full channel drops the frame and counts it). `simulate` records from its
//! stepping loop, `serve --record` from the daemon's view thread.
//!
//! Parts of the series (`DIR/<name>.pvd`, files under `DIR/frames/`):
//! - `fluid` (`.vtu`): particles with `velocity`, `density`, `pressure`;
//! - `boundary` (`.vtu`, static): boundary particles with their `wall`;
//! - `wall_<name>` (`.vtp`): every wall's surface (all its faces; lines in
//!   2D), written once if it stands still, every frame if it moves;
//! - `body_<name>` (`.vtp`): each body's triangles with `velocity` and
//!   `pressure` per vertex;
//! - `probes` (`.vtu`): one point per probe at the probe body, with `force`
//!   (the fluid's force on it, N), `proxy` and `device` positions, `radius`,
//!   `active` and `contacts`; `probe_<i>` (`.vtp`): its sphere;
//! - `wall_forces` (`.vtu`): one point per wall at its vertices' centroid,
//!   with `force` (N; N/m in 2D) and `wall` (its index);
//! - `DIR/frames.csv`: per frame, the simulated and wall time, solver rate,
//!   real-time factor, haptic rate and answer latency ([`FrameStats`]).

use std::path::Path;
use std::thread::JoinHandle;

use anyhow::{Context, Result};

use crate::output::frames::{Frame, FrameSender, FrameWriter, Part, WriterStats};
use crate::output::vtk::{Dataset, PointArray};
use crate::output::write::WriteError;
use crate::sim::body::icosphere::{Icosphere, icosphere};
use crate::sim::snapshot::{Snapshot, SnapshotLayout, SurfaceKind};

/// How many frames may wait for the writer before new ones are dropped.
const QUEUE: usize = 8;
/// Subdivision of the icosphere drawn for a spherical probe (320 triangles).
const PROBE_SPHERE_SUBDIVISION: u32 = 2;

/// Rates over the interval since the previous frame, and when it was taken.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameStats {
    /// Wall-clock seconds since the recording started.
    pub wall_time: f64,
    /// Solver steps per wall second (Hz).
    pub solver_rate_hz: f64,
    /// Simulated seconds per wall second.
    pub real_time_factor: f64,
    /// Poses answered per wall second (Hz); zero offline.
    pub haptic_rate_hz: f64,
    /// Mean answer latency of the poses answered in the interval (µs), from
    /// the client's send time to the server's answer; zero if none.
    pub answer_latency_mean_us: f64,
    /// Largest answer latency in the interval (µs).
    pub answer_latency_max_us: f64,
}

/// Solver rate and real-time factor between successive frames.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RateWindow {
    start: f64,
    wall: f64,
    sim: f64,
    steps: u64,
}

impl RateWindow {
    /// Starts measuring at wall time `wall` (s), sim time `sim`, `steps` taken.
    pub fn new(wall: f64, sim: f64, steps: u64) -> Self {
        Self {
            start: wall,
            wall,
            sim,
            steps,
        }
    }

    /// The [`FrameStats`] from the previous call (or the start) to now,
    /// without the haptic fields.
    pub fn advance(&mut self, wall: f64, sim: f64, steps: u64) -> FrameStats {
        let elapsed = wall - self.wall;
        let per_second = |x: f64| if elapsed > 0.0 { x / elapsed } else { 0.0 };
        let stats = FrameStats {
            wall_time: wall - self.start,
            solver_rate_hz: per_second(steps.saturating_sub(self.steps) as f64),
            real_time_factor: per_second(sim - self.sim),
            ..FrameStats::default()
        };
        // A reset moves sim time back: start the window afresh.
        *self = Self {
            start: self.start,
            wall,
            sim,
            steps,
        };
        stats
    }
}

/// A part name from a wall or body name: characters a file name cannot
/// hold become `_`.
fn part_name(prefix: &str, name: &str) -> String {
    let clean: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("{prefix}_{clean}")
}

/// Writes the snapshots of one world as a ParaView series.
pub struct Recorder {
    sender: FrameSender,
    writer: JoinHandle<Result<WriterStats, WriteError>>,
    layout: SnapshotLayout,
    names: Vec<String>,
    sphere: Icosphere,
}

impl Recorder {
    /// Starts the writer for `DIR/<name>.pvd`, writing the parts that stand
    /// still once: the boundary particles (`boundary`: positions and wall
    /// index) and the still walls, as `first` shows them.
    pub fn create(
        out_dir: &Path,
        name: &str,
        layout: SnapshotLayout,
        first: &Snapshot,
        boundary: Option<(Vec<[f32; 3]>, Vec<f32>)>,
    ) -> Result<Self> {
        let names: Vec<String> = layout
            .surfaces
            .iter()
            .map(|s| match s.kind {
                SurfaceKind::Wall => part_name("wall", &s.name),
                SurfaceKind::Body => part_name("body", &s.name),
            })
            .collect();
        let mut statics = Vec::new();
        if let Some((positions, wall)) = boundary {
            statics.push(Part::new(
                "boundary",
                Dataset::Points {
                    positions,
                    arrays: vec![PointArray::scalars("wall", wall)],
                },
            ));
        }
        let recorder_sphere = icosphere(PROBE_SPHERE_SUBDIVISION);
        for (i, s) in layout.surfaces.iter().enumerate() {
            if !s.moving {
                statics.push(Part::new(names[i].clone(), surface(&layout, first, i)));
            }
        }
        let (sender, writer) = FrameWriter::spawn(out_dir, name, QUEUE, &statics)
            .with_context(|| format!("cannot write the series into {}", out_dir.display()))?;
        Ok(Self {
            sender,
            writer,
            layout,
            names,
            sphere: recorder_sphere,
        })
    }

    /// The layout the recorder was created for.
    pub fn layout(&self) -> &SnapshotLayout {
        &self.layout
    }

    /// Offers `s` as a frame; dropped (and counted) if the writer is behind,
    /// so the caller never waits. False if it was dropped.
    pub fn offer(&mut self, s: &Snapshot, stats: &FrameStats) -> bool {
        let mut parts = Vec::new();
        let f = &s.fluid;
        if !f.positions.is_empty() {
            parts.push(Part::fluid(Dataset::Points {
                positions: f.positions.clone(),
                arrays: vec![
                    PointArray::vectors("velocity", &f.velocities),
                    PointArray::scalars("density", f.densities.clone()),
                    PointArray::scalars("pressure", f.pressures.clone()),
                ],
            }));
        }
        for (i, layout) in self.layout.surfaces.iter().enumerate() {
            if layout.moving && i < s.surfaces.len() {
                parts.push(Part::new(
                    self.names[i].clone(),
                    surface(&self.layout, s, i),
                ));
            }
        }
        if !s.probes.is_empty() {
            parts.push(Part::new("probes", probes(s)));
            for (i, p) in s.probes.iter().enumerate() {
                let positions = self
                    .sphere
                    .positions
                    .iter()
                    .map(|u| std::array::from_fn(|k| p.position[k] + p.radius * u[k]))
                    .collect();
                parts.push(Part::new(
                    format!("probe_{i}"),
                    Dataset::Poly {
                        positions,
                        polys: self.sphere.triangles.iter().map(|t| t.to_vec()).collect(),
                        arrays: vec![],
                    },
                ));
            }
        }
        if !s.wall_forces.is_empty() {
            let walls = s.wall_forces.len() as u32;
            parts.push(Part::new(
                "wall_forces",
                Dataset::Points {
                    positions: s.wall_centroids.clone(),
                    arrays: vec![
                        PointArray::vectors("force", &s.wall_forces),
                        PointArray::scalars("wall", (0..walls).map(|w| w as f32).collect()),
                    ],
                },
            ));
        }
        self.sender.try_send(Frame {
            time: s.time,
            parts,
            columns: vec![
                ("sim_time", s.time),
                ("wall_time", stats.wall_time),
                ("solver_rate_hz", stats.solver_rate_hz),
                ("real_time_factor", stats.real_time_factor),
                ("haptic_rate_hz", stats.haptic_rate_hz),
                ("answer_latency_mean_us", stats.answer_latency_mean_us),
                ("answer_latency_max_us", stats.answer_latency_max_us),
            ],
        })
    }

    /// Frames dropped so far because the writer was behind.
    pub fn dropped(&self) -> u64 {
        self.sender.dropped()
    }

    /// Waits for the writer to finish; returns (frames written, dropped).
    pub fn finish(self) -> Result<(u64, u64)> {
        let dropped = self.sender.dropped();
        drop(self.sender);
        let stats = self
            .writer
            .join()
            .map_err(|_| anyhow::anyhow!("the frame writer panicked"))??;
        Ok((stats.frames_written, dropped.max(stats.frames_dropped)))
    }
}

/// Surface `i` of the layout with its vertices in `s`.
fn surface(layout: &SnapshotLayout, s: &Snapshot, i: usize) -> Dataset {
    let values = &s.surfaces[i];
    let mut arrays = Vec::new();
    if layout.surfaces[i].kind == SurfaceKind::Body {
        arrays.push(PointArray::vectors("velocity", &values.velocities));
        arrays.push(PointArray::scalars("pressure", values.pressures.clone()));
    }
    Dataset::Poly {
        positions: values.positions.clone(),
        polys: layout.surfaces[i].cells.clone(),
        arrays,
    }
}

/// The probes as points with their force, proxy and device positions.
fn probes(s: &Snapshot) -> Dataset {
    let column = |f: &dyn Fn(&crate::sim::snapshot::ProbeSnapshot) -> f32| -> Vec<f32> {
        s.probes.iter().map(f).collect()
    };
    let vectors = |f: &dyn Fn(&crate::sim::snapshot::ProbeSnapshot) -> [f32; 3]| -> Vec<[f32; 3]> {
        s.probes.iter().map(f).collect()
    };
    Dataset::Points {
        positions: vectors(&|p| p.position),
        arrays: vec![
            PointArray::vectors("force", &vectors(&|p| p.force)),
            PointArray::vectors("proxy", &vectors(&|p| p.target)),
            PointArray::vectors("device", &vectors(&|p| p.device)),
            PointArray::scalars("radius", column(&|p| p.radius)),
            PointArray::scalars("active", column(&|p| f32::from(u8::from(p.active)))),
            PointArray::scalars("contacts", column(&|p| p.contacts as f32)),
        ],
    }
}
