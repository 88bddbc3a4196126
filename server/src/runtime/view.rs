//! The view thread: takes the solver's snapshots at the view rate and
//! publishes them on the `view` and `view_mesh` services
//! (`sphaptic_proto::view`), and hands them to the recording of
//! `serve --record`. It is neither the solver nor the haptic thread: the
//! solver only copies its state into a recycled [`Snapshot`] and offers it
//! on a one-slot channel ([`FrameTap`]); when this thread is behind, the
//! frame is dropped and counted, and the solver never waits.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use crossbeam::channel::{self, Receiver, RecvTimeoutError, Sender, TrySendError};
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use nalgebra::Vector3;
use sphaptic_proto::view::{
    MAX_VIEW_PARTS, MAX_VIEW_PROBES, ViewCell, ViewHeader, ViewMeshHeader, ViewPart, ViewPoint,
    ViewProbe, part_kind,
};
use sphaptic_proto::{builders, encode_str_truncated};

use crate::recording::{FrameStats, RateWindow, Recorder};
use crate::runtime::shared::Counters;
use crate::runtime::solver::Simulation;
use crate::sim::snapshot::{Snapshot, SnapshotLayout, SurfaceKind};

/// One frame on its way from the solver to the view thread.
#[derive(Debug)]
pub struct TapFrame {
    /// The world's state.
    pub snapshot: Snapshot,
    /// Its surfaces.
    pub layout: Arc<SnapshotLayout>,
    /// Changes whenever `layout` does.
    pub generation: u64,
    /// Server monotonic clock when it was taken (ns).
    pub taken_ns: u64,
}

/// The solver's end: takes a snapshot when one is due and offers it.
#[derive(Debug)]
pub struct FrameTap {
    period_ns: u64,
    next_ns: u64,
    frames: Sender<TapFrame>,
    spare: Receiver<Snapshot>,
    layout: Arc<SnapshotLayout>,
    generation: u64,
    dropped: Arc<AtomicU64>,
}

/// The view thread's end of a [`FrameTap`].
#[derive(Debug)]
pub struct FrameFeed {
    frames: Receiver<TapFrame>,
    spare: Sender<Snapshot>,
    /// Frames the tap dropped because the view thread was behind.
    pub dropped: Arc<AtomicU64>,
}

/// A tap taking a frame every `period` of wall time, and its feed; `None`
/// if the simulation offers no snapshots.
pub fn frame_tap(sim: &dyn Simulation, period: Duration) -> Option<(FrameTap, FrameFeed)> {
    let layout = Arc::new(sim.snapshot_layout()?);
    let (frames_tx, frames_rx) = channel::bounded(1);
    // Two buffers in flight at most: one being filled, one being published.
    let (spare_tx, spare_rx) = channel::bounded(2);
    let dropped = Arc::new(AtomicU64::new(0));
    Some((
        FrameTap {
            period_ns: period.as_nanos().max(1) as u64,
            next_ns: 0,
            frames: frames_tx,
            spare: spare_rx,
            layout,
            generation: 0,
            dropped: Arc::clone(&dropped),
        },
        FrameFeed {
            frames: frames_rx,
            spare: spare_tx,
            dropped,
        },
    ))
}

impl FrameTap {
    /// After a reset or rebuild: takes the simulation's layout anew and
    /// moves to a new generation if it changed.
    pub fn refresh_layout(&mut self, sim: &dyn Simulation) {
        if let Some(layout) = sim.snapshot_layout()
            && layout != *self.layout
        {
            self.layout = Arc::new(layout);
            self.generation += 1;
        }
    }

    /// At server time `now_ns`, if a frame is due: copies the simulation's
    /// state (with the newest device position of each probe) and offers
    /// it; a frame the view thread has no room for is dropped and counted.
    pub fn maybe_take(
        &mut self,
        sim: &dyn Simulation,
        devices: &[Option<Vector3<f64>>],
        now_ns: u64,
    ) {
        if now_ns < self.next_ns {
            return;
        }
        self.next_ns = now_ns + self.period_ns;
        let mut snapshot = self.spare.try_recv().unwrap_or_default();
        sim.snapshot(&mut snapshot);
        for (probe, device) in snapshot.probes.iter_mut().zip(devices) {
            if let Some(d) = device {
                probe.device = [d.x as f32, d.y as f32, d.z as f32];
            }
        }
        let frame = TapFrame {
            snapshot,
            layout: Arc::clone(&self.layout),
            generation: self.generation,
            taken_ns: now_ns,
        };
        if let Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) =
            self.frames.try_send(frame)
        {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// What the view thread publishes and records.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewConfig {
    /// Frames per wall second (Hz); 0 turns the view and the recording off.
    /// Default 30.
    pub rate_hz: f64,
    /// Most fluid points in a frame: more particles are decimated to every
    /// `⌈n / max_points⌉`-th. Default 100,000.
    pub max_points: usize,
}

impl Default for ViewConfig {
    fn default() -> Self {
        Self {
            rate_hz: 30.0,
            max_points: 100_000,
        }
    }
}

/// What the view thread did, reported at shutdown.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ViewSummary {
    /// Frames published on `view`.
    pub published: u64,
    /// Frames the solver's tap dropped because this thread was behind.
    pub dropped_by_tap: u64,
    /// Frames written to the recording.
    pub recorded: u64,
    /// Frames the recording dropped because the disk was behind.
    pub dropped_by_recording: u64,
}

/// The iceoryx2 ports of the view thread.
struct ViewPorts {
    _node: Node<ipc::Service>,
    frames: iceoryx2::port::publisher::Publisher<ipc::Service, [ViewPoint], ViewHeader>,
    mesh: iceoryx2::port::publisher::Publisher<ipc::Service, [ViewCell], ViewMeshHeader>,
}

impl ViewPorts {
    fn create(
        iceoryx: &iceoryx2::config::Config,
        instance: &str,
        points: usize,
        cells: usize,
    ) -> Result<Self, String> {
        let err = |what: &str, e: &dyn std::fmt::Debug| format!("{what}: {e:?}");
        let node = NodeBuilder::new()
            .config(iceoryx)
            .create::<ipc::Service>()
            .map_err(|e| err("view node", &e))?;
        let frames = builders::view(&node, instance)
            .map_err(|e| err("view service name", &e))?
            .open_or_create()
            .map_err(|e| err("view service", &e))?
            .publisher_builder()
            .initial_max_slice_len(points.max(1))
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| err("view publisher", &e))?;
        let mesh = builders::view_mesh(&node, instance)
            .map_err(|e| err("view_mesh service name", &e))?
            .open_or_create()
            .map_err(|e| err("view_mesh service", &e))?
            .publisher_builder()
            .initial_max_slice_len(cells.max(1))
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| err("view_mesh publisher", &e))?;
        Ok(Self {
            _node: node,
            frames,
            mesh,
        })
    }

    /// Publishes the connectivity of `layout` as mesh `generation`.
    fn publish_mesh(&self, layout: &SnapshotLayout, generation: u64) -> Result<(), String> {
        let mut header = ViewMeshHeader {
            generation,
            dimension: layout.dimension as u32,
            ..ViewMeshHeader::default()
        };
        let mut cells = Vec::new();
        let mut first_vertex = 0u32;
        for (slot, s) in header.parts.iter_mut().zip(&layout.surfaces) {
            let vertex_count = s.vertices as u32;
            *slot = ViewPart {
                name: encode_str_truncated(&s.name),
                kind: match s.kind {
                    SurfaceKind::Wall => part_kind::WALL,
                    SurfaceKind::Body => part_kind::BODY,
                },
                first_vertex,
                vertex_count,
                first_cell: cells.len() as u32,
                cell_count: s.cells.len() as u32,
                moving: u32::from(s.moving),
            };
            first_vertex += vertex_count;
            cells.extend(s.cells.iter().map(|c| ViewCell {
                vertices: [c[0], c[1], *c.get(2).unwrap_or(&c[1])],
            }));
        }
        header.part_count = layout.surfaces.len().min(MAX_VIEW_PARTS) as u32;
        let mut sample = self
            .mesh
            .loan_slice_uninit(cells.len())
            .map_err(|e| format!("view_mesh loan: {e:?}"))?;
        *sample.user_header_mut() = header;
        sample
            .write_from_slice(&cells)
            .send()
            .map_err(|e| format!("view_mesh send: {e:?}"))?;
        Ok(())
    }
}

/// A frame's points: every `stride`-th fluid particle, then the vertices
/// of the first [`MAX_VIEW_PARTS`] surfaces.
fn frame_points(s: &Snapshot, stride: usize, out: &mut Vec<ViewPoint>) {
    out.clear();
    let f = &s.fluid;
    let speed = |v: &[f32; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    out.extend((0..f.positions.len()).step_by(stride).map(|i| ViewPoint {
        position: f.positions[i],
        speed: speed(&f.velocities[i]),
        pressure: f.pressures.get(i).copied().unwrap_or(0.0),
    }));
    for surface in s.surfaces.iter().take(MAX_VIEW_PARTS) {
        out.extend(
            surface
                .positions
                .iter()
                .zip(&surface.velocities)
                .zip(&surface.pressures)
                .map(|((&position, v), &pressure)| ViewPoint {
                    position,
                    speed: speed(v),
                    pressure,
                }),
        );
    }
}

/// The haptic side of [`FrameStats`] since the previous frame, from the
/// haptic thread's counters.
struct HapticWindow {
    answered: u64,
    timed: u64,
    latency_sum_ns: u64,
}

impl HapticWindow {
    fn new(c: &Counters) -> Self {
        Self {
            answered: c.poses_answered.load(Ordering::Relaxed),
            timed: c.answers_timed.load(Ordering::Relaxed),
            latency_sum_ns: c.answer_latency_sum_ns.load(Ordering::Relaxed),
        }
    }

    /// Fills the haptic fields of `stats` over `elapsed` wall seconds.
    fn advance(&mut self, c: &Counters, elapsed: f64, stats: &mut FrameStats) {
        let now = Self::new(c);
        let timed = now.timed.saturating_sub(self.timed);
        if elapsed > 0.0 {
            stats.haptic_rate_hz = now.answered.saturating_sub(self.answered) as f64 / elapsed;
        }
        if timed > 0 {
            stats.answer_latency_mean_us =
                now.latency_sum_ns.saturating_sub(self.latency_sum_ns) as f64 / timed as f64 * 1e-3;
        }
        stats.answer_latency_max_us =
            c.answer_latency_max_ns.swap(0, Ordering::Relaxed) as f64 * 1e-3;
        *self = now;
    }
}

/// The view thread: publishes (if `publish` names an instance) and records
/// (if `recorder` is given) every frame of `feed` until the solver's tap is
/// gone, then finishes the recording. Reports readiness (or the port
/// error) on `ready`.
pub fn run_view(
    feed: FrameFeed,
    publish: Option<(iceoryx2::config::Config, String)>,
    mut recorder: Option<Recorder>,
    config: ViewConfig,
    counters: Arc<Counters>,
    ready: Sender<Result<(), String>>,
) -> Result<ViewSummary, String> {
    let ports = match publish {
        Some((iceoryx, instance)) => match ViewPorts::create(&iceoryx, &instance, 1024, 1024) {
            Ok(p) => Some(p),
            Err(e) => {
                let _ = ready.send(Err(e.clone()));
                return Err(e);
            }
        },
        None => None,
    };
    let _ = ready.send(Ok(()));
    let mut summary = ViewSummary::default();
    let mut mesh_generation = None;
    let mut points = Vec::new();
    // The rates' window and the previous frame's time (ns).
    let mut rates: Option<(RateWindow, u64)> = None;
    let mut haptic = HapticWindow::new(&counters);
    let mut failed_sends = 0u64;
    loop {
        let frame = match feed.frames.recv_timeout(Duration::from_millis(50)) {
            Ok(frame) => frame,
            Err(RecvTimeoutError::Timeout) if !counters.stopping() => continue,
            Err(_) => break,
        };
        let s = &frame.snapshot;
        let wall = frame.taken_ns as f64 * 1e-9;
        if mesh_generation != Some(frame.generation) {
            if let Some(p) = &ports
                && p.publish_mesh(&frame.layout, frame.generation).is_err()
            {
                failed_sends += 1;
            }
            mesh_generation = Some(frame.generation);
            // Rates over a reset would mix two runs.
            rates = None;
        }
        let (window, previous_ns) =
            rates.get_or_insert((RateWindow::new(wall, s.time, s.steps), frame.taken_ns));
        let mut stats = window.advance(wall, s.time, s.steps);
        let elapsed = frame.taken_ns.saturating_sub(*previous_ns) as f64 * 1e-9;
        *previous_ns = frame.taken_ns;
        haptic.advance(&counters, elapsed, &mut stats);
        if let Some(p) = &ports {
            // A viewer that subscribed since the last frame gets the kept
            // mesh only when the publisher looks at its connections.
            if p.mesh.update_connections().is_err() {
                failed_sends += 1;
            }
            let n = s.fluid.positions.len();
            let stride = n.div_ceil(config.max_points.max(1)).max(1);
            frame_points(s, stride, &mut points);
            let mut header = ViewHeader {
                frame: summary.published,
                server_time_ns: frame.taken_ns,
                mesh_generation: frame.generation,
                sim_time: s.time,
                solver_rate_hz: stats.solver_rate_hz,
                real_time_factor: stats.real_time_factor,
                haptic_rate_hz: stats.haptic_rate_hz,
                answer_latency_mean_us: stats.answer_latency_mean_us,
                answer_latency_max_us: stats.answer_latency_max_us,
                fluid_total: n as u32,
                fluid_points: n.div_ceil(stride) as u32,
                stride: stride as u32,
                mesh_points: (points.len() - n.div_ceil(stride)) as u32,
                probe_count: s.probes.len().min(MAX_VIEW_PROBES) as u32,
                dimension: frame.layout.dimension as u32,
                ..ViewHeader::default()
            };
            let d = |v: [f32; 3]| v.map(f64::from);
            for (slot, probe) in header.probes.iter_mut().zip(&s.probes) {
                *slot = ViewProbe {
                    position: d(probe.position),
                    proxy: d(probe.target),
                    device: d(probe.device),
                    force: d(probe.force),
                    radius: f64::from(probe.radius),
                    contacts: probe.contacts,
                    active: u32::from(probe.active),
                };
            }
            let sent = p
                .frames
                .loan_slice_uninit(points.len())
                .map_err(|e| format!("{e:?}"))
                .and_then(|mut sample| {
                    *sample.user_header_mut() = header;
                    sample
                        .write_from_slice(&points)
                        .send()
                        .map_err(|e| format!("{e:?}"))
                });
            match sent {
                Ok(_) => summary.published += 1,
                Err(_) => failed_sends += 1,
            }
        }
        if let Some(r) = &mut recorder {
            r.offer(s, &stats);
        }
        // Hand the buffer back for the solver's next snapshot.
        let _ = feed.spare.try_send(frame.snapshot);
    }
    summary.dropped_by_tap = feed.dropped.load(Ordering::Relaxed);
    if failed_sends > 0 {
        log::warn!("view thread: {failed_sends} view messages could not be published");
    }
    if let Some(r) = recorder {
        let (written, dropped) = r.finish().map_err(|e| format!("recording: {e:#}"))?;
        summary.recorded = written;
        summary.dropped_by_recording = dropped;
    }
    Ok(summary)
}
