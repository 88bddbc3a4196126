//! Turning a [`World`] into ParaView frames, written by the output thread.

use crate::output::frames::{Frame, FrameSender, FrameWriter, Part, WriterStats};
use crate::output::vtk::{Dataset, PointArray, to_xyz};
use crate::output::write::WriteError;
use crate::sim::Vec3;
use crate::sim::world::World;
use anyhow::{Context, Result};
use std::path::Path;
use std::thread::JoinHandle;

/// How many frames may wait for the writer before new ones are dropped.
const QUEUE: usize = 8;

/// Feeds frames of a running world to the writer thread.
pub struct FrameSink {
    sender: FrameSender,
    writer: JoinHandle<Result<WriterStats, WriteError>>,
}

impl FrameSink {
    /// Starts the writer for `DIR/<name>.pvd`, writing the static parts
    /// (boundary particles) once.
    pub fn create<const D: usize>(out_dir: &Path, name: &str, world: &World<D>) -> Result<Self> {
        let mut statics = Vec::new();
        if let Some(b) = &world.boundary {
            let wall: Vec<f32> = b.wall.iter().map(|&w| w as f32).collect();
            statics.push(Part::new(
                "boundary",
                Dataset::Points {
                    positions: to_xyz(&b.positions),
                    arrays: vec![PointArray::scalars("wall", wall)],
                },
            ));
        }
        let (sender, writer) = FrameWriter::spawn(out_dir, name, QUEUE, &statics)
            .with_context(|| format!("cannot write the series into {}", out_dir.display()))?;
        Ok(Self { sender, writer })
    }

    /// Offers the world's current state as a frame (fluid particles with
    /// velocity, density and pressure; each body's triangles with per-vertex
    /// velocity and border pressure); dropped (and counted)
    /// if the writer is behind, so the solver never waits.
    pub fn offer<const D: usize>(&mut self, world: &World<D>) {
        let mut parts = Vec::new();
        if let Some(sph) = &world.fluid {
            let p = &sph.particles;
            parts.push(Part::fluid(Dataset::Points {
                positions: to_xyz(&p.positions),
                arrays: vec![
                    PointArray::vectors("velocity", &to_xyz(&p.velocities)),
                    PointArray::scalars("density", p.densities.clone()),
                    PointArray::scalars("pressure", sph.pressures()),
                ],
            }));
        }
        let (origin, period) = world.periodic_box();
        for b in &world.bodies {
            let body = &b.body;
            // A body drifting along a periodic axis is drawn inside the domain.
            let shift = b.home_shift(origin, period);
            let positions: Vec<Vec3> = body.positions().iter().map(|x| x + shift).collect();
            parts.push(Part::body(
                body.name(),
                Dataset::Poly {
                    positions: to_xyz(&positions),
                    polys: body.triangles().iter().map(|t| t.to_vec()).collect(),
                    arrays: vec![
                        PointArray::vectors("velocity", &to_xyz(body.velocities())),
                        PointArray::scalars("pressure", body.vertex_pressure().to_vec()),
                    ],
                },
            ));
        }
        self.sender.try_send(Frame {
            time: world.time,
            parts,
        });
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
