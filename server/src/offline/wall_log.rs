//! Wall reactions over time (issue 3, item 3): `DIR/walls.csv` holds, per
//! frame interval, the time-averaged force of the fluid on every wall
//! ([`World::wall_forces`], the opposite of the contact forces, section 3.3)
//! and, for compliant walls, the mean pressure on it (total normal force
//! over area, [`crate::sim::world::CompliantWalls::wall_pressures`]).
//! Averaging over the steps of an interval, weighted by their time step,
//! removes the step-to-step chatter of single particle contacts.

use crate::output::csv::{CsvError, CsvWriter};
use crate::sim::world::World;
use std::path::Path;

/// Accumulates the wall loads of every step and writes their interval means.
pub struct WallLog {
    csv: CsvWriter,
    /// Whether each wall has compliant surfaces (and hence a pressure).
    compliant: Vec<bool>,
    sums: Vec<f64>,
    elapsed: f64,
}

impl WallLog {
    /// Creates `out_dir/walls.csv` for the walls of `world`, or `None` when
    /// the world has no wall. Columns: `time`, then per wall
    /// `<name>.fx`, `<name>.fy` (, `<name>.fz`) in N (N/m in 2D) and, for a
    /// compliant wall, `<name>.p` in Pa (N/m in 2D).
    pub fn create<const D: usize>(
        out_dir: &Path,
        world: &World<D>,
    ) -> Result<Option<Self>, CsvError> {
        if world.wall_names.is_empty() {
            return Ok(None);
        }
        let mut compliant = vec![false; world.wall_names.len()];
        if let Some(c) = &world.compliant {
            for &w in &c.wall_of {
                compliant[w] = true;
            }
        }
        let mut columns = vec!["time".to_string()];
        for (name, &has_pressure) in world.wall_names.iter().zip(&compliant) {
            columns.extend(
                ["fx", "fy", "fz"][..D]
                    .iter()
                    .map(|c| format!("{name}.{c}")),
            );
            if has_pressure {
                columns.push(format!("{name}.p"));
            }
        }
        let refs: Vec<&str> = columns.iter().map(String::as_str).collect();
        let csv = CsvWriter::create(out_dir.join("walls.csv"), &refs)?;
        Ok(Some(Self {
            csv,
            sums: vec![0.0; columns.len() - 1],
            compliant,
            elapsed: 0.0,
        }))
    }

    /// Adds the loads of the step just taken, of length `dt` (s).
    pub fn accumulate<const D: usize>(&mut self, world: &World<D>, dt: f64) {
        let pressures = world
            .compliant
            .as_ref()
            .map(|c| c.wall_pressures(world.wall_names.len()));
        let mut k = 0;
        for (w, force) in world.wall_forces.iter().enumerate() {
            for c in force.iter() {
                self.sums[k] += *c as f64 * dt;
                k += 1;
            }
            if self.compliant[w] {
                let p = pressures.as_ref().map_or(0.0, |p| p[w] as f64);
                self.sums[k] += p * dt;
                k += 1;
            }
        }
        self.elapsed += dt;
    }

    /// Writes the means since the last row at time `time` (s) and restarts
    /// the averages; nothing is written when no step was accumulated.
    pub fn record(&mut self, time: f64) -> Result<(), CsvError> {
        if self.elapsed <= 0.0 {
            return Ok(());
        }
        let mut row = Vec::with_capacity(self.sums.len() + 1);
        row.push(time);
        row.extend(self.sums.iter().map(|s| s / self.elapsed));
        self.csv.row(&row)?;
        self.sums.fill(0.0);
        self.elapsed = 0.0;
        Ok(())
    }

    /// Flushes the file.
    pub fn finish(mut self) -> Result<(), CsvError> {
        self.csv.flush()
    }
}
