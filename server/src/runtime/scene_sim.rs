//! The [`Simulation`] the daemon serves: a 3D scene's [`World`] with its
//! kinematic probes, rebuilt from the scene on reset.

use crate::haptics::contact::ContactModel;
use crate::runtime::Simulation;
use crate::scene::{LoadedScene, SceneError, build_world, load_str};
use crate::sim::fluid::{Method, PressureSolve};
use crate::sim::snapshot::{Snapshot, SnapshotLayout};
use crate::sim::world::World;
use crate::sim::{Real, Vec3};
use nalgebra::{Matrix3, Vector3};

/// A 3D scene being served.
pub struct SceneSimulation {
    loaded: LoadedScene,
    overrides: Vec<String>,
    world: World<3>,
}

impl SceneSimulation {
    /// Builds the scene's world; the scene must be 3D and have a `[probe]`.
    pub fn new(loaded: LoadedScene) -> Result<Self, SceneError> {
        let world = build_world::<3>(&loaded)?;
        if world.probes.is_empty() {
            return Err(SceneError::Invalid {
                file: loaded.origin.clone(),
                place: loaded.places.place("probe"),
                key: "probe".into(),
                message: "a served scene needs a [probe] section for the haptic device to drive"
                    .into(),
            });
        }
        Ok(Self {
            loaded,
            overrides: Vec::new(),
            world,
        })
    }

    /// The world being simulated.
    pub fn world(&self) -> &World<3> {
        &self.world
    }
}

fn to_f32(v: &Vector3<f64>) -> Vec3 {
    v.map(|x| x as Real)
}

/// Parameters that change the running world without a rebuild.
fn set_live(world: &mut World<3>, key: &str, value: f64) -> bool {
    let v = value as Real;
    match key {
        "solver.alpha" | "solver.beta" | "solver.cfl" => {
            let Some(fluid) = &mut world.fluid else {
                return false;
            };
            match (&mut fluid.method, key) {
                (Method::Wcsph(sph), "solver.alpha") => sph.params.alpha = v,
                (Method::Wcsph(sph), "solver.beta") => sph.params.beta = v,
                (Method::Wcsph(sph), _) => sph.params.cfl = v,
                (Method::Dfsph(m), "solver.cfl") => m.params.cfl = v,
                // α, β are WCSPH's artificial viscosity (eq. 7).
                (Method::Dfsph(_), _) => return false,
            }
            true
        }
        "probe.material.k_s" | "probe.material.b_s" | "probe.material.mu_k" => {
            for p in &mut world.probes {
                match key {
                    "probe.material.k_s" => p.law.k_s = v,
                    "probe.material.b_s" => p.law.b_s = v,
                    _ => p.law.mu_k = v,
                }
            }
            true
        }
        _ => false,
    }
}

impl Simulation for SceneSimulation {
    fn step(&mut self) -> f64 {
        self.world.step()
    }

    fn sim_time(&self) -> f64 {
        self.world.time
    }

    /// The proxy's velocity is not used: the probe takes the velocity
    /// that reaches the target within its step (`Probe::advance`).
    fn set_probe_target(&mut self, probe: usize, position: Vector3<f64>, _velocity: Vector3<f64>) {
        if let Some(p) = self.world.probes.get_mut(probe) {
            p.active = true;
            p.target = to_f32(&position);
        }
    }

    fn release_probe(&mut self, probe: usize) {
        if let Some(p) = self.world.probes.get_mut(probe) {
            p.active = false;
            p.target = p.rest_position;
        }
    }

    fn contact_model(&self, probe: usize) -> ContactModel {
        let Some(p) = self.world.probes.get(probe) else {
            return ContactModel::default();
        };
        let m = |a: &nalgebra::Matrix3<Real>| -> Matrix3<f64> { a.map(f64::from) };
        ContactModel {
            x0: p.position.map(f64::from),
            v0: p.velocity.map(f64::from),
            f0: p.contact.force.map(f64::from),
            k: m(&p.contact.stiffness),
            b: m(&p.contact.damping),
            m: Matrix3::identity() * f64::from(p.contact.added_mass),
            sim_time: self.world.time,
            step: self.world.steps,
            in_contact: p.contact.contacts > 0,
        }
    }

    fn max_probes(&self) -> usize {
        self.world.probes.len()
    }

    fn reset(&mut self) {
        if let Ok(world) = build_world::<3>(&self.loaded) {
            self.world = world;
        }
    }

    /// Every change is checked as the scene with it as an override would
    /// be at load (its value checks and every rule of the validator, such
    /// as WCSPH's least damping), so a running scene takes no value a scene
    /// file could not hold; a refused change leaves the world as it was.
    /// The few parameters of [`set_live`] then change the running world;
    /// any other rebuilds it (restarting the scene). Either way the change
    /// stays among the scene's overrides for the next rebuild.
    fn set_parameter(&mut self, key: &str, value: &str) -> Result<(), String> {
        let live = value.trim().parse::<f64>().ok();
        if live.is_some_and(|v| !v.is_finite()) {
            return Err(format!("{key}: value must be finite"));
        }
        let mut overrides = self.overrides.clone();
        overrides.push(format!("{key}={value}"));
        let loaded = load_str(&self.loaded.source, &self.loaded.origin, &overrides)
            .map_err(|e| e.to_string())?;
        let world = build_world::<3>(&loaded).map_err(|e| e.to_string())?;
        if live.is_some_and(|v| set_live(&mut self.world, key, v)) {
            self.overrides = overrides;
            return Ok(());
        }
        for w in &world.warnings {
            log::warn!("after `set {key}={value}`: {w}");
        }
        let probes = std::mem::take(&mut self.world.probes);
        self.world = world;
        // Keep the probes where their devices hold them.
        for (new, old) in self.world.probes.iter_mut().zip(probes) {
            new.active = old.active;
            new.position = old.position;
            new.target = old.target;
        }
        self.overrides = overrides;
        Ok(())
    }

    fn particle_count(&self) -> usize {
        self.world.fluid_particle_count()
    }

    fn active_effects(&self) -> Vec<String> {
        self.world
            .active_effects()
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    fn stage_seconds(&self) -> Vec<(String, f64)> {
        self.world
            .timers
            .report()
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect()
    }

    fn fluid_method(&self) -> &'static str {
        self.world
            .fluid
            .as_ref()
            .map_or("", |f| f.method.get().name())
    }

    fn pressure_solve(&self) -> Option<PressureSolve> {
        self.world.fluid.as_ref()?.method.get().pressure_solve()
    }

    fn diverged(&self) -> Option<String> {
        self.world.diverged().map(|d| d.to_string())
    }

    fn snapshot_layout(&self) -> Option<SnapshotLayout> {
        Some(self.world.snapshot_layout())
    }

    fn snapshot(&self, out: &mut Snapshot) {
        self.world.snapshot(out);
    }

    fn boundary_snapshot(&self) -> Option<(Vec<[f32; 3]>, Vec<f32>)> {
        self.world.boundary_snapshot()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::builtin;

    /// The paper's WCSPH scene as served.
    fn served() -> SceneSimulation {
        SceneSimulation::new(builtin("haptic_wcsph", &[]).unwrap()).unwrap()
    }

    /// The running scene's WCSPH Courant number.
    fn cfl(sim: &SceneSimulation) -> Real {
        match &sim.world.fluid.as_ref().unwrap().method {
            Method::Wcsph(sph) => sph.params.cfl,
            Method::Dfsph(_) => panic!("haptic_wcsph is WCSPH"),
        }
    }

    #[test]
    fn a_live_parameter_the_validator_refuses_is_refused_and_changes_nothing() {
        let mut sim = served();
        let before = cfl(&sim);
        // cfl 1 at the scene's α = 0.1 is below WCSPH's least damping.
        let refusal = sim.set_parameter("solver.cfl", "1").unwrap_err();
        assert!(refusal.contains("solver.cfl"), "{refusal}");
        assert_eq!(cfl(&sim), before);
        let refusal = sim.set_parameter("solver.alpha", "0").unwrap_err();
        assert!(refusal.contains("solver.alpha"), "{refusal}");
        // An accepted value changes the running world, without a rebuild.
        sim.world.steps = 7;
        sim.set_parameter("solver.cfl", "0.25").unwrap();
        assert_eq!((cfl(&sim), sim.world.steps), (0.25, 7));
        assert_eq!(sim.overrides, ["solver.cfl=0.25"]);
    }
}
