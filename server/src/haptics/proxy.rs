//! The proxy: a small virtual tool coupled to the device by a spring-damper
//! and moved against the solver's local contact model (`docs/architecture.md`,
//! "The job").
//!
//! Each haptic tick the proxy (mass `m_p`, position `x_p`, velocity `v_p`)
//! is advanced by backward Euler under
//! `F = w·F_env(x_p, v_p) − k_c (x_p − x_d) − b_c (v_p − v_d)`, where
//! `F_env = f0 − K (x − x0) − B (v − v0) − M a` is the
//! [`ContactModel`] (`M` the fluid's added mass, in the proxy's inertia) and `w ∈
//! [0, 1]` fades the model in when it arrives and out when it goes stale.
//! The device renders the reaction of the coupling,
//! `k_c (x_p − x_d) + b_c (v_p − v_d)`, after the passivity controller,
//! the force clamp and the force-rate limit.

use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;
use sphaptic_proto::model::psd_part;
use sphaptic_proto::passivity::PassivityObserver;

use super::contact::ContactModel;
use super::device::{DeviceProfile, ProfileTable};

/// Gains of the virtual coupling between device and proxy. A field that is
/// zero (the default), negative or not finite is sized from the device
/// profile by [`CouplingGains::for_device`].
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CouplingGains {
    /// Coupling spring `k_c` (N/m). Default 0: half the device's
    /// `max_stiffness`.
    pub stiffness: f64,
    /// Coupling damper `b_c` (N·s/m). Default 0: damping ratio
    /// [`CouplingGains::DAMPING_RATIO`] for the proxy on the coupling spring,
    /// at most half the device's `max_damping`.
    pub damping: f64,
    /// Proxy mass `m_p` (kg). Default 0: the mass that puts the proxy's
    /// natural frequency on the coupling spring at
    /// [`CouplingGains::PROXY_FREQUENCY`].
    pub proxy_mass: f64,
}

impl Default for CouplingGains {
    /// All fields zero: every gain sized from the device profile.
    fn default() -> Self {
        Self {
            stiffness: 0.0,
            damping: 0.0,
            proxy_mass: 0.0,
        }
    }
}

impl CouplingGains {
    /// Fraction of the device's `max_stiffness` used as the default coupling
    /// spring. The user feels at most `k_c` (in series with the
    /// environment), so staying at half the limit keeps contact stable with
    /// margin for the sampled-data loop.
    pub const STIFFNESS_FRACTION: f64 = 0.5;
    /// Default natural frequency of the proxy on the coupling spring,
    /// `√(k_c/m_p) / 2π` (Hz): high enough that the proxy's inertia is hardly
    /// felt in free space, a tenth of the 1 kHz tick rate.
    pub const PROXY_FREQUENCY: f64 = 50.0;
    /// Default damping ratio of the proxy on the coupling spring.
    pub const DAMPING_RATIO: f64 = 0.7;

    /// Gains sized from a device profile: `k_c = 0.5 max_stiffness`,
    /// `m_p = k_c / (2π f)²` with `f = PROXY_FREQUENCY`,
    /// `b_c = min(2 ζ √(k_c m_p), 0.5 max_damping)` with `ζ = DAMPING_RATIO`.
    pub fn for_device(profile: &DeviceProfile) -> Self {
        let stiffness = Self::STIFFNESS_FRACTION * profile.max_stiffness;
        let omega = 2.0 * std::f64::consts::PI * Self::PROXY_FREQUENCY;
        let proxy_mass = stiffness / (omega * omega);
        let damping = (2.0 * Self::DAMPING_RATIO * (stiffness * proxy_mass).sqrt())
            .min(0.5 * profile.max_damping);
        Self {
            stiffness,
            damping,
            proxy_mass,
        }
    }

    /// These gains with every unset field (zero, negative or not finite)
    /// replaced by the one [`CouplingGains::for_device`] gives.
    pub fn resolved(&self, profile: &DeviceProfile) -> Self {
        let auto = Self::for_device(profile);
        let pick = |value: f64, default: f64| {
            if value.is_finite() && value > 0.0 {
                value
            } else {
                default
            }
        };
        Self {
            stiffness: pick(self.stiffness, auto.stiffness),
            damping: pick(self.damping, auto.damping),
            proxy_mass: pick(self.proxy_mass, auto.proxy_mass),
        }
    }
}

/// The `[haptics]` scene section.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HapticsConfig {
    /// Device profile name, one of [`DeviceProfile::NAMES`], or
    /// `"custom"` with the limits in [`HapticsConfig::profile`]. Default
    /// `"phantom_omni"`.
    pub device: String,
    /// The `[haptics.profile]` table: the device's limits, used with
    /// `device = "custom"` only (and required by it).
    pub profile: Option<ProfileTable>,
    /// Virtual coupling gains. Default: all sized from the device profile.
    pub coupling: CouplingGains,
    /// Age of the contact model (haptic clock) after which it counts as
    /// stale and its force relaxes to zero (s). Default 0.1.
    pub stale_after: f64,
    /// Time constant with which the model's force fades in when a model
    /// arrives and out when it goes stale (s); 0 switches at once. Default
    /// 0.05.
    pub relax_time: f64,
    /// Whether the passivity controller adds damping when the observer
    /// sees energy created. Default true.
    pub passivity_control: bool,
    /// Multiple of the model's added mass `M` the proxy carries. Default
    /// 3: served in real time, a 3 cm probe stirred 4 cm deep in a
    /// 10 cm DFSPH tank (2,520 particles) rang up to the device's force
    /// limit and dragged the solver to a twentieth of real time with the
    /// proxy carrying `M` (57 g), to a fifth with `2M`, and stayed within
    /// 1.5 N at real time with `3M` (the tank's walls and floor, 3 cm
    /// away, add to the unbounded fluid's `M`, and the model reaches the
    /// proxy up to two steps late). The proxy in air carries none.
    pub added_mass_factor: f64,
}

impl Default for HapticsConfig {
    fn default() -> Self {
        Self {
            device: "phantom_omni".to_owned(),
            profile: None,
            coupling: CouplingGains::default(),
            stale_after: 0.1,
            relax_time: 0.05,
            passivity_control: true,
            added_mass_factor: 3.0,
        }
    }
}

/// The configured device is not a usable profile.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DeviceError {
    /// `device` names no profile.
    #[error(
        "unknown haptic device `{name}`; known devices: {known}, or `custom` with a [haptics.profile] table",
        name = .0,
        known = DeviceProfile::NAMES.join(", ")
    )]
    Unknown(String),
    /// `device = "custom"` without a `[haptics.profile]` table.
    #[error(
        "device = \"custom\" needs a [haptics.profile] table with max_force, max_force_rate, \
         max_stiffness, max_damping and workspace_radius"
    )]
    CustomWithoutProfile,
    /// A `[haptics.profile]` table with a named device, which ignores it.
    #[error("the table is used only with device = \"custom\"; device `{0}` has its own limits")]
    ProfileWithoutCustom(String),
    /// A `[haptics.profile]` value that is not finite and positive.
    #[error("must be finite and positive, got {value}")]
    Invalid {
        /// Key inside `[haptics.profile]`.
        key: &'static str,
        /// The value written.
        value: f64,
    },
}

impl DeviceError {
    /// The dotted scene key the error is about.
    pub fn key(&self) -> String {
        match self {
            Self::Unknown(_) | Self::CustomWithoutProfile => "haptics.device".into(),
            Self::ProfileWithoutCustom(_) => "haptics.profile".into(),
            Self::Invalid { key, .. } => format!("haptics.profile.{key}"),
        }
    }
}

impl HapticsConfig {
    /// The profile `device` names, or with `"custom"` the one
    /// `[haptics.profile]` states.
    pub fn profile(&self) -> Result<DeviceProfile, DeviceError> {
        match (self.device.as_str(), &self.profile) {
            (DeviceProfile::CUSTOM, Some(table)) => match table.breach() {
                Some((key, value)) => Err(DeviceError::Invalid { key, value }),
                None => Ok(DeviceProfile::custom(table)),
            },
            (DeviceProfile::CUSTOM, None) => Err(DeviceError::CustomWithoutProfile),
            (name, Some(_)) => Err(DeviceError::ProfileWithoutCustom(name.to_owned())),
            (name, None) => {
                DeviceProfile::by_name(name).ok_or_else(|| DeviceError::Unknown(name.to_owned()))
            }
        }
    }
}

/// What one proxy step hands back to the haptic loop.
#[derive(Clone, Copy, Debug)]
pub struct ProxyOutput {
    /// Force for the device to render (N): always finite,
    /// `|force| ≤ max_force`, changed by at most `max_force_rate · dt` since
    /// the previous tick (except to zero on invalid input).
    pub force: Vector3<f64>,
    /// Proxy position after the step (m).
    pub proxy_position: Vector3<f64>,
    /// Proxy velocity after the step (m/s).
    pub proxy_velocity: Vector3<f64>,
    /// The current, fresh model reports contact.
    pub in_contact: bool,
    /// The force clamp or the rate limit changed the force this tick.
    pub clamped: bool,
    /// No model yet, or the model is older than `stale_after`.
    pub model_stale: bool,
    /// Passivity observer energy (J); stays ≥ 0 while the controller keeps
    /// up.
    pub observer_energy: f64,
}

/// Proxy with virtual coupling, force limits and passivity control. All
/// state is inline: nothing is allocated after [`Proxy::new`].
#[derive(Clone, Debug)]
pub struct Proxy {
    profile: DeviceProfile,
    /// The scene's coupling settings, resolved against `profile` into `gains`.
    coupling: CouplingGains,
    gains: CouplingGains,
    stale_after: f64,
    relax_time: f64,
    added_mass_factor: f64,
    position: Vector3<f64>,
    velocity: Vector3<f64>,
    /// Current model with `k` and `b` projected onto symmetric PSD matrices.
    model: ContactModel,
    /// Haptic clock time at which `model` was set; `None` before the first.
    model_time: Option<f64>,
    /// Fade weight `w` of the model's force.
    weight: f64,
    /// Force rendered at the previous tick (N).
    last_force: Vector3<f64>,
    observer: PassivityObserver,
    rejected_models: u64,
}

impl Proxy {
    /// A proxy at rest at the origin with no model, coupling gains
    /// [`CouplingGains::resolved`] against `profile`.
    pub fn new(config: &HapticsConfig, profile: DeviceProfile) -> Self {
        Self {
            profile,
            coupling: config.coupling,
            gains: config.coupling.resolved(&profile),
            stale_after: config.stale_after,
            relax_time: config.relax_time,
            added_mass_factor: config.added_mass_factor.max(0.0),
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
            model: ContactModel::default(),
            model_time: None,
            weight: 0.0,
            last_force: Vector3::zeros(),
            observer: PassivityObserver::new(profile.max_damping, config.passivity_control),
            rejected_models: 0,
        }
    }

    /// Renders within `profile` from the next step on (the scene's profile
    /// made [`DeviceProfile::stricter`] by a client's limits): the output
    /// clamp and rate limit take its `max_force` and `max_force_rate`, the
    /// coupling gains the scene leaves unset are sized from it again
    /// ([`CouplingGains::resolved`]), and the passivity controller's damping
    /// is bounded by its `max_damping`. A force held above a lowered
    /// `max_force` is scaled down to it at once (not rate-limited: towards
    /// zero is the safe side). Proxy state, model and observed energy are
    /// kept; the same profile again changes nothing.
    pub fn limit_to(&mut self, profile: DeviceProfile) {
        if profile == self.profile {
            return;
        }
        self.profile = profile;
        self.gains = self.coupling.resolved(&profile);
        self.observer.set_max_damping(profile.max_damping);
        // The rate limit moves the force from the previous one towards the
        // clamped one, so it stays in the `max_force` ball only if the
        // previous force is in it: a lowered limit takes effect at once.
        let last = self.last_force.norm();
        if last > profile.max_force {
            self.last_force *= profile.max_force / last;
        }
    }

    /// Puts the proxy at rest on the device, forgets the model, the force
    /// history and the observed energy. A non-finite position puts it at
    /// the origin.
    pub fn reset(&mut self, device_position: Vector3<f64>) {
        self.position = if is_finite(&device_position) {
            device_position
        } else {
            Vector3::zeros()
        };
        self.velocity = Vector3::zeros();
        self.model = ContactModel::default();
        self.model_time = None;
        self.weight = 0.0;
        self.last_force = Vector3::zeros();
        self.observer.reset();
    }

    /// Installs the solver's newest contact model, received at haptic clock
    /// time `now` (s). `k` and `b` are symmetrised and their negative
    /// eigenvalues dropped, so the step stays unconditionally stable even for
    /// a slightly indefinite linearisation. A model with a non-finite entry
    /// (or a non-finite `now`) is rejected and counted; the previous model
    /// stays and ages.
    pub fn set_model(&mut self, model: ContactModel, now: f64) {
        let finite = is_finite(&model.x0)
            && is_finite(&model.v0)
            && is_finite(&model.f0)
            && model.k.iter().all(|v| v.is_finite())
            && model.b.iter().all(|v| v.is_finite())
            && model.m.iter().all(|v| v.is_finite())
            && now.is_finite();
        if !finite {
            self.rejected_models += 1;
            return;
        }
        let (Some(k), Some(b), Some(m)) =
            (psd_part(&model.k), psd_part(&model.b), psd_part(&model.m))
        else {
            self.rejected_models += 1;
            return;
        };
        self.model = ContactModel { k, b, m, ..model };
        self.model_time = Some(now);
    }

    /// Advances the proxy one tick of `dt` seconds to haptic clock time
    /// `now`, with the device at `device_position` moving at
    /// `device_velocity`, and returns the force for the device.
    ///
    /// Non-finite input (or `dt ≤ 0`) leaves the proxy unchanged and returns
    /// zero force.
    pub fn step(
        &mut self,
        device_position: &Vector3<f64>,
        device_velocity: &Vector3<f64>,
        now: f64,
        dt: f64,
    ) -> ProxyOutput {
        let stale = self.is_stale(now);
        let valid = is_finite(device_position)
            && is_finite(device_velocity)
            && now.is_finite()
            && dt.is_finite()
            && dt > 0.0;
        if !valid {
            self.last_force = Vector3::zeros();
            return self.output(false, stale);
        }

        self.relax_weight(stale, dt);
        self.integrate(device_position, device_velocity, dt);
        if !is_finite(&self.position) || !is_finite(&self.velocity) {
            // Only reachable through overflow; restart on the device.
            self.position = *device_position;
            self.velocity = *device_velocity;
        }

        let coupling = self.gains.stiffness * (self.position - device_position)
            + self.gains.damping * (self.velocity - device_velocity);
        let alpha = self.observer.damping(&coupling, device_velocity, dt);
        let (force, clamped) = self.limit(coupling - alpha * device_velocity, dt);
        self.observer.observe(&force, device_velocity, dt);
        self.last_force = force;
        self.output(clamped, stale)
    }

    /// Proxy position (m).
    pub fn position(&self) -> Vector3<f64> {
        self.position
    }

    /// Proxy velocity (m/s).
    pub fn velocity(&self) -> Vector3<f64> {
        self.velocity
    }

    /// The coupling gains in use (after sizing from the profile).
    pub fn gains(&self) -> CouplingGains {
        self.gains
    }

    /// The device profile whose limits the output respects.
    pub fn profile(&self) -> DeviceProfile {
        self.profile
    }

    /// Age of a contact model after which it counts as stale (s).
    pub fn stale_after(&self) -> f64 {
        self.stale_after
    }

    /// The linearisation of the rendered force in the device's position and
    /// velocity at the current state, `(K_d, B_d)` with
    /// `K_d = −∂F/∂x_d`, `B_d = −∂F/∂v_d` (N/m, N·s/m), both symmetric PSD:
    /// the quasi-static answer of the proxy in series with the model. With
    /// the proxy at rest on the coupling spring against the faded model
    /// (`w K`), `(k_c I + w K)(x_p − …) = k_c x_d + …`, so
    /// `K_d = k_c (k_c I + w K)⁻¹ w K` (springs in series per direction:
    /// `k_c K / (k_c + K)`), and likewise `B_d = b_c (b_c I + w B)⁻¹ w B`
    /// for the dampers; out of contact both are zero (the proxy follows the
    /// device). The proxy's own inertia, the added mass, the passivity
    /// controller and the force limits are left out: this is what a client
    /// renders from for the few ticks until the next answer arrives, and
    /// `docs/protocol.md` ("The answer model") gives its measured error.
    pub fn device_gains(&self) -> (Matrix3<f64>, Matrix3<f64>) {
        let w = self.weight;
        (
            series(self.gains.stiffness, &(self.model.k * w)),
            series(self.gains.damping, &(self.model.b * w)),
        )
    }

    /// Number of models [`Proxy::set_model`] rejected as non-finite.
    pub fn rejected_models(&self) -> u64 {
        self.rejected_models
    }

    /// No model yet, or the model is older than `stale_after` at `now`.
    fn is_stale(&self, now: f64) -> bool {
        match self.model_time {
            None => true,
            Some(set_at) => {
                let age = now - set_at;
                age.is_nan() || age > self.stale_after
            }
        }
    }

    /// Moves the fade weight toward 1 (fresh) or 0 (stale) with time
    /// constant `relax_time`: `w += (target − w)(1 − e^{−dt/τ})`.
    fn relax_weight(&mut self, stale: bool, dt: f64) {
        let target = if stale { 0.0 } else { 1.0 };
        let rate = if self.relax_time > 0.0 {
            -(-dt / self.relax_time).exp_m1()
        } else {
            1.0
        };
        self.weight += (target - self.weight) * rate;
    }

    /// Backward Euler step of the proxy. With `S = wK + k_c I`,
    /// `D = wB + b_c I`, the inertia `I_p = m_p I + w c M` (`c` the
    /// [`HapticsConfig::added_mass_factor`]) and the total force
    /// `F(x, v)` at the current state and zero acceleration, the new
    /// velocity `v + Δv` solves
    /// `(I_p + Δt D + Δt² S) Δv = Δt (F(x, v) − Δt S v)`, then
    /// `x += Δt (v + Δv)`. The matrix is SPD for PSD `K`, `B`, so the
    /// Cholesky solve always succeeds and the step is stable for any of them.
    fn integrate(&mut self, xd: &Vector3<f64>, vd: &Vector3<f64>, dt: f64) {
        let (x, v) = (self.position, self.velocity);
        let g = self.gains;
        let w = self.weight;
        let identity = Matrix3::identity();
        let f_env = self.model.force_at(&x, &v) * w;
        let f_coupling = -g.stiffness * (x - xd) - g.damping * (v - vd);
        let stiffness = self.model.k * w + identity * g.stiffness;
        let damping = self.model.b * w + identity * g.damping;
        let inertia = identity * g.proxy_mass + self.model.m * (w * self.added_mass_factor);
        let system = inertia + damping * dt + stiffness * (dt * dt);
        let rhs = (f_env + f_coupling - stiffness * v * dt) * dt;
        let dv = match system.cholesky() {
            Some(cholesky) => cholesky.solve(&rhs),
            // Unreachable for finite PSD input; the coupling alone is SPD.
            None => rhs / (g.proxy_mass + dt * g.damping + dt * dt * g.stiffness),
        };
        self.velocity = v + dv;
        self.position = x + self.velocity * dt;
    }

    /// Clamps `desired` to `max_force`, then limits its change from the
    /// previous tick to `max_force_rate · dt`. Both the clamped force and the
    /// previous force lie in the ball of radius `max_force`, so the
    /// rate-limited force (on the segment between them) does too. Returns the
    /// force and whether either limit acted.
    fn limit(&self, desired: Vector3<f64>, dt: f64) -> (Vector3<f64>, bool) {
        let max_force = self.profile.max_force;
        let mut force = desired;
        let mut clamped = false;
        let magnitude = force.norm();
        if magnitude > max_force {
            force *= max_force / magnitude;
            clamped = true;
        }
        let change = force - self.last_force;
        let max_change = self.profile.max_force_rate * dt;
        let change_norm = change.norm();
        if change_norm > max_change {
            force = self.last_force + change * (max_change / change_norm);
            clamped = true;
        }
        (force, clamped)
    }

    fn output(&self, clamped: bool, stale: bool) -> ProxyOutput {
        ProxyOutput {
            force: self.last_force,
            proxy_position: self.position,
            proxy_velocity: self.velocity,
            in_contact: !stale && self.model.in_contact,
            clamped,
            model_stale: stale,
            observer_energy: self.observer.energy(),
        }
    }
}

fn is_finite(v: &Vector3<f64>) -> bool {
    v.iter().all(|c| c.is_finite())
}

/// A scalar gain `c ≥ 0` in series with a symmetric PSD gain `A`:
/// `c (c I + A)⁻¹ A`, symmetric PSD because `(c I + A)⁻¹` and `A` share
/// eigenvectors (eigenvalues `c a / (c + a)`). Zero when `c I + A` is
/// singular (then `c = 0`, and a zero gain in series passes nothing).
fn series(c: f64, a: &Matrix3<f64>) -> Matrix3<f64> {
    match (Matrix3::identity() * c + a).cholesky() {
        Some(cholesky) => {
            let g = cholesky.solve(a) * c;
            g * 0.5 + g.transpose() * 0.5
        }
        None => Matrix3::zeros(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1e-3;

    fn profiles() -> [DeviceProfile; 3] {
        [
            DeviceProfile::phantom_omni(),
            DeviceProfile::novint_falcon(),
            DeviceProfile::omega3(),
        ]
    }

    fn proxy_for(profile: DeviceProfile, passivity_control: bool) -> Proxy {
        let config = HapticsConfig {
            device: profile.name.to_owned(),
            passivity_control,
            ..HapticsConfig::default()
        };
        Proxy::new(&config, profile)
    }

    /// xorshift64*: a small deterministic generator for fuzzing inputs.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
        }
        /// Uniform in [-1, 1).
        fn unit(&mut self) -> f64 {
            (self.next() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
        fn vector(&mut self, scale: f64) -> Vector3<f64> {
            Vector3::new(self.unit(), self.unit(), self.unit()) * scale
        }
        /// A finite value most of the time, sometimes NaN or ±∞.
        fn poisoned(&mut self, value: f64) -> f64 {
            match self.next() % 40 {
                0 => f64::NAN,
                1 => f64::INFINITY,
                2 => f64::NEG_INFINITY,
                _ => value,
            }
        }
    }

    /// Contact model of the half-space `z < 0` with stiffness `k` and
    /// damping `b`, linearised at the proxy state the way the solver does.
    fn wall_model(x: &Vector3<f64>, v: &Vector3<f64>, k: f64, b: f64) -> ContactModel {
        let depth = -x.z;
        if depth <= 0.0 {
            return ContactModel {
                x0: *x,
                v0: *v,
                ..ContactModel::default()
            };
        }
        let nn = Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        ContactModel {
            x0: *x,
            v0: *v,
            f0: Vector3::new(0.0, 0.0, k * depth - b * v.z),
            k: nn * k,
            b: nn * b,
            in_contact: true,
            ..ContactModel::default()
        }
    }

    #[test]
    fn free_space_proxy_tracks_device_and_force_vanishes() {
        for profile in profiles() {
            let mut proxy = proxy_for(profile, true);
            let (amplitude, omega) = (0.02, 2.0 * std::f64::consts::PI * 2.0);
            let mut out = None;
            for n in 0..3000 {
                let t = n as f64 * DT;
                // Two periods of motion, then hold still.
                let (x, v) = if t < 1.0 {
                    let s = Vector3::new(1.0, 0.5, -0.3);
                    (
                        s * amplitude * (1.0 - (omega * t).cos()),
                        s * amplitude * omega * (omega * t).sin(),
                    )
                } else {
                    (Vector3::zeros(), Vector3::zeros())
                };
                let o = proxy.step(&x, &v, t, DT);
                assert!(o.model_stale && !o.in_contact);
                if t < 1.0 {
                    // Felt inertia is of order m_p·a; far below max force.
                    let accel = amplitude * omega * omega * 1.2;
                    assert!(o.force.norm() < 3.0 * proxy.gains().proxy_mass * accel + 1e-9);
                }
                out = Some(o);
            }
            let out = out.unwrap();
            assert!(
                out.force.norm() < 1e-6,
                "{}: {}",
                profile.name,
                out.force.norm()
            );
            assert!(out.proxy_position.norm() < 1e-8);
        }
    }

    #[test]
    fn felt_force_at_equilibrium_matches_series_spring_solution() {
        // Device held at x_d. At rest the proxy satisfies
        // k_c (x_p − x_d) = f0 − K (x_p − x0), so
        // (k_c I + K) x_p = f0 + K x0 + k_c x_d and the device feels
        // f = f0 − K (x_p − x0); with K = 0 it feels exactly f0.
        for profile in profiles() {
            let xd = Vector3::new(0.01, -0.02, 0.005);
            let f0 = Vector3::new(0.8, -0.5, 1.5);
            let k_env = [
                Matrix3::zeros(),
                Matrix3::new(300.0, 50.0, 0.0, 50.0, 200.0, 0.0, 0.0, 0.0, 900.0),
            ];
            for k in k_env {
                let mut proxy = proxy_for(profile, true);
                proxy.reset(xd);
                let model = ContactModel {
                    x0: Vector3::new(0.0, 0.0, 0.01),
                    f0,
                    k,
                    b: Matrix3::identity() * 2.0,
                    in_contact: true,
                    ..ContactModel::default()
                };
                let mut out = None;
                for n in 0..3000 {
                    let t = n as f64 * DT;
                    proxy.set_model(model, t);
                    out = Some(proxy.step(&xd, &Vector3::zeros(), t, DT));
                }
                let out = out.unwrap();
                let kc = proxy.gains().stiffness;
                let system = Matrix3::identity() * kc + k;
                let xp = system.lu().solve(&(f0 + k * model.x0 + xd * kc)).unwrap();
                let expected = f0 - k * (xp - model.x0);
                assert!(
                    (out.force - expected).norm() < 1e-6 * expected.norm(),
                    "{}: {:?} vs {:?}",
                    profile.name,
                    out.force,
                    expected
                );
                assert!(out.in_contact && !out.model_stale && !out.clamped);
            }
        }
    }

    /// Steady force on a device held at `xd` against `model` (3 s of ticks).
    fn steady_force(
        profile: DeviceProfile,
        model: ContactModel,
        xd: Vector3<f64>,
    ) -> (Proxy, Vector3<f64>) {
        let mut proxy = proxy_for(profile, true);
        proxy.reset(xd);
        let mut force = Vector3::zeros();
        for n in 0..3000 {
            let t = n as f64 * DT;
            proxy.set_model(model, t);
            force = proxy.step(&xd, &Vector3::zeros(), t, DT).force;
        }
        (proxy, force)
    }

    #[test]
    fn device_gains_are_the_derivative_of_the_steady_force() {
        // Against the steady force's finite difference in each direction
        // (the quasi-static answer the gains claim to be), and the series
        // springs k_c K / (k_c + K) along an eigenvector of K.
        let profile = DeviceProfile::phantom_omni();
        let k = Matrix3::new(300.0, 50.0, 0.0, 50.0, 200.0, 0.0, 0.0, 0.0, 900.0);
        let model = ContactModel {
            x0: Vector3::new(0.0, 0.0, 0.01),
            f0: Vector3::new(0.3, -0.2, 0.8),
            k,
            b: Matrix3::identity() * 2.0,
            in_contact: true,
            ..ContactModel::default()
        };
        let xd = Vector3::new(0.001, -0.002, 0.005);
        let (proxy, base) = steady_force(profile, model, xd);
        let (kd, bd) = proxy.device_gains();
        let h = 1e-4;
        for j in 0..3 {
            let mut moved = xd;
            moved[j] += h;
            let (_, f) = steady_force(profile, model, moved);
            let column = -(f - base) / h;
            assert!(
                (column - kd.column(j)).norm() < 1e-6 * kd.norm(),
                "column {j}: {column:?} vs {:?}",
                kd.column(j)
            );
        }
        let kc = proxy.gains().stiffness;
        assert!((kd[(2, 2)] - kc * 900.0 / (kc + 900.0)).abs() < 1e-9 * kc);
        let bc = proxy.gains().damping;
        assert!((bd - Matrix3::identity() * (bc * 2.0 / (bc + 2.0))).norm() < 1e-12);
        assert!((kd - kd.transpose()).norm() < 1e-12 * kd.norm());
        assert!(kd.symmetric_eigenvalues().min() >= 0.0);

        // Out of contact (no stiffness, no damping) nothing is felt.
        let (free, _) = steady_force(profile, ContactModel::default(), xd);
        let (kd, bd) = free.device_gains();
        assert_eq!((kd, bd), (Matrix3::zeros(), Matrix3::zeros()));
    }

    #[test]
    fn stiff_wall_is_stable_at_1khz_up_to_ten_times_max_stiffness() {
        // A hand-held device (mass m_d, pushed down by a constant hand force)
        // falls onto the wall z < 0; the solver rebuilds the wall model from
        // the proxy every 5 ticks (200 Hz). The loop must settle with the
        // device feeling the hand force back and the proxy at the wall's
        // static penetration F/K.
        for profile in profiles() {
            for factor in [1.0, 10.0] {
                let k_wall = factor * profile.max_stiffness;
                let b_wall = 0.5 * profile.max_damping;
                let mut proxy = proxy_for(profile, true);
                let (m_d, hand) = (0.1, -0.5 * profile.max_force);
                let mut x = Vector3::new(0.0, 0.0, 0.005);
                let mut v = Vector3::zeros();
                proxy.reset(x);
                let mut out = None;
                let mut lowest: f64 = x.z;
                for n in 0..3000 {
                    let t = n as f64 * DT;
                    if n % 5 == 0 {
                        proxy.set_model(
                            wall_model(&proxy.position(), &proxy.velocity(), k_wall, b_wall),
                            t,
                        );
                    }
                    let o = proxy.step(&x, &v, t, DT);
                    assert!(o.force.iter().all(|c| c.is_finite()));
                    assert!(o.force.norm() <= profile.max_force * (1.0 + 1e-12));
                    // Semi-implicit Euler for the device under hand + rendered force.
                    v.z += DT * (hand + o.force.z) / m_d;
                    x += v * DT;
                    lowest = lowest.min(x.z);
                    out = Some(o);
                }
                let out = out.unwrap();
                let label = format!("{} K = {factor}×", profile.name);
                assert!(
                    v.norm() < 1e-4,
                    "{label}: device still moving at {}",
                    v.norm()
                );
                assert!(
                    (out.force.z + hand).abs() < 1e-3 * hand.abs(),
                    "{label}: {}",
                    out.force.z
                );
                let penetration = -out.proxy_position.z;
                assert!(
                    (penetration - hand.abs() / k_wall).abs() < 0.05 * hand.abs() / k_wall,
                    "{label}: penetration {penetration}"
                );
                // Bounded: the device never leaves the workspace.
                assert!(
                    lowest > -profile.workspace_radius,
                    "{label}: lowest {lowest}"
                );
                assert!(out.observer_energy >= -1e-12);
            }
        }
    }

    #[test]
    fn force_is_finite_bounded_and_rate_limited_under_random_and_nan_input() {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        for profile in profiles() {
            let mut proxy = proxy_for(profile, true);
            let mut previous = Vector3::zeros();
            let mut t = 0.0;
            for _ in 0..20_000 {
                let jitter = 1.0 + 0.9 * rng.unit();
                let dt = rng.poisoned(DT * jitter);
                t += if dt.is_finite() { dt } else { DT };
                if rng.next().is_multiple_of(3) {
                    let scale = 10f64.powf(9.0 * rng.unit().abs());
                    let force_scale = rng.poisoned(100.0);
                    let model = ContactModel {
                        x0: rng.vector(0.1),
                        v0: rng.vector(1.0),
                        f0: rng.vector(force_scale),
                        // Deliberately not symmetric and not PSD.
                        k: Matrix3::from_fn(|_, _| rng.unit() * scale),
                        b: Matrix3::from_fn(|_, _| rng.unit() * scale * 1e-2),
                        in_contact: true,
                        ..ContactModel::default()
                    };
                    proxy.set_model(model, t);
                }
                let (position_scale, velocity_scale) = (rng.poisoned(0.5), rng.poisoned(5.0));
                let xd = rng.vector(position_scale);
                let vd = rng.vector(velocity_scale);
                let out = proxy.step(&xd, &vd, t, dt);
                assert!(out.force.iter().all(|c| c.is_finite()));
                assert!(out.force.norm() <= profile.max_force * (1.0 + 1e-12));
                assert!(is_finite(&out.proxy_position) && is_finite(&out.proxy_velocity));
                let valid = is_finite(&xd) && is_finite(&vd) && dt.is_finite() && dt > 0.0;
                if valid {
                    let change = (out.force - previous).norm();
                    assert!(change <= profile.max_force_rate * dt * (1.0 + 1e-9) + 1e-12);
                } else {
                    assert_eq!(out.force, Vector3::zeros());
                }
                previous = out.force;
            }
            assert!(proxy.rejected_models() > 0);
        }
    }

    #[test]
    fn stale_model_force_relaxes_smoothly_to_zero() {
        let profile = DeviceProfile::phantom_omni();
        let config = HapticsConfig::default();
        let mut proxy = Proxy::new(&config, profile);
        let f0 = Vector3::new(0.0, 1.0, 2.0);
        let model = ContactModel {
            f0,
            in_contact: true,
            ..ContactModel::default()
        };
        let xd = Vector3::zeros();
        let mut t = 0.0;
        // Fresh model, refreshed every tick, for one second.
        for _ in 0..1000 {
            proxy.set_model(model, t);
            proxy.step(&xd, &Vector3::zeros(), t, DT);
            t += DT;
        }
        let last_set = t - DT;
        let mut previous = proxy.step(&xd, &Vector3::zeros(), t, DT).force;
        assert!((previous - f0).norm() < 1e-6);
        // The model is no longer refreshed: it goes stale after stale_after
        // and its force decays with time constant relax_time. Per tick the
        // force may change at most by |f0| dt / relax_time (the exponential's
        // steepest slope) plus a small margin for the proxy's lag.
        let max_change = f0.norm() * DT / config.relax_time * 1.1;
        let mut largest: f64 = 0.0;
        for _ in 0..1000 {
            t += DT;
            let out = proxy.step(&xd, &Vector3::zeros(), t, DT);
            assert_eq!(out.model_stale, t - last_set > config.stale_after);
            largest = largest.max((out.force - previous).norm());
            previous = out.force;
        }
        assert!(largest <= max_change, "largest change per tick {largest}");
        assert!(largest > 0.2 * max_change, "the force did relax");
        assert!(previous.norm() < 1e-3 * f0.norm());
    }

    #[test]
    fn active_environment_is_made_passive_by_the_controller() {
        // An energy-creating environment: the model pushes the proxy along
        // its own velocity (negative damping β expressed through f0, which
        // the PSD projection cannot remove). The device is held firmly on a
        // sinusoidal path.
        let beta = 2.0;
        let run = |control: bool| {
            let profile = DeviceProfile::phantom_omni();
            let mut proxy = proxy_for(profile, control);
            let (amplitude, omega) = (0.01, 2.0 * std::f64::consts::PI * 3.0);
            let mut lowest: f64 = 0.0;
            for n in 0..2000 {
                let t = n as f64 * DT;
                let x = Vector3::new(amplitude * (omega * t).sin(), 0.0, 0.0);
                let v = Vector3::new(amplitude * omega * (omega * t).cos(), 0.0, 0.0);
                let model = ContactModel {
                    x0: proxy.position(),
                    v0: proxy.velocity(),
                    f0: proxy.velocity() * beta,
                    in_contact: true,
                    ..ContactModel::default()
                };
                proxy.set_model(model, t);
                lowest = lowest.min(proxy.step(&x, &v, t, DT).observer_energy);
            }
            lowest
        };
        let uncontrolled = run(false);
        let controlled = run(true);
        assert!(
            uncontrolled < -1e-3,
            "the environment is active: {uncontrolled}"
        );
        // The controller cancels the deficit up to what its damping bound
        // cannot reach at the path's turning points (|v_d| → 0).
        assert!(
            controlled >= -1e-6 * uncontrolled.abs(),
            "controller keeps E ≥ 0: {controlled}"
        );
    }

    #[test]
    fn passive_wall_deficit_is_bounded_by_sampled_spring_activity() {
        // Device pressed in and out of a damped wall along a prescribed path
        // (2 Hz, half of each period inside the wall). The wall is passive;
        // what the observer still sees is the activity of the coupling spring
        // rendered with zero-order hold (Colgate & Schenkel 1997): an
        // effective negative damping of at most k_c T / 2, i.e. a deficit of
        // at most (k_c T / 2) ∫ |v_d|² dt. The controller, whose damping is
        // bounded, cannot cancel that deficit while the wall unloads at low
        // speed, but restores E ≥ 0 by the end of every contact.
        for profile in profiles() {
            let (k_wall, b_wall) = (profile.max_stiffness, 0.2 * profile.max_damping);
            // Deep enough to load the wall to 60 % of max force (series
            // springs k_c and K): the force never saturates, where no
            // controller could add damping.
            let k_c = CouplingGains::for_device(&profile).stiffness;
            let amplitude = 0.6 * profile.max_force * (1.0 / k_c + 1.0 / k_wall);
            let omega = 2.0 * std::f64::consts::PI * 2.0;
            let run = |control: bool| {
                let mut proxy = proxy_for(profile, control);
                let mut lowest: f64 = 0.0;
                let mut lowest_out_of_contact: f64 = 0.0;
                let mut speed2_integral = 0.0;
                for n in 0..2000 {
                    let t = n as f64 * DT;
                    let x = Vector3::new(0.0, 0.0, -amplitude * (omega * t).sin());
                    let v = Vector3::new(0.0, 0.0, -amplitude * omega * (omega * t).cos());
                    proxy.set_model(
                        wall_model(&proxy.position(), &proxy.velocity(), k_wall, b_wall),
                        t,
                    );
                    let out = proxy.step(&x, &v, t, DT);
                    lowest = lowest.min(out.observer_energy);
                    // Shortly before each re-entry into the wall.
                    let phase = omega * t;
                    if phase.sin() < 0.0 && phase.sin() > -0.3 && phase.cos() > 0.0 {
                        lowest_out_of_contact = lowest_out_of_contact.min(out.observer_energy);
                    }
                    speed2_integral += v.norm_squared() * DT;
                }
                let zoh_bound = k_c * DT / 2.0 * speed2_integral;
                (lowest, lowest_out_of_contact, zoh_bound)
            };
            let (lowest_off, _, zoh_bound) = run(false);
            let (lowest_on, settled_on, _) = run(true);
            let label = profile.name;
            assert!(
                lowest_off >= -zoh_bound,
                "{label}: {lowest_off} below −{zoh_bound}"
            );
            assert!(
                lowest_on >= lowest_off,
                "{label}: {lowest_on} < {lowest_off}"
            );
            assert!(settled_on >= -1e-12, "{label}: {settled_on}");
        }
    }

    #[test]
    fn backward_euler_is_stable_for_huge_stiffness_damping_and_tiny_mass() {
        // K = 10⁹ N/m, B = 10⁶ N·s/m, m_p = 1 mg at dt = 1 ms: explicit
        // integration would diverge at once. The implicit step stays
        // bounded (never overshoots the device) and converges to the static
        // split of the series springs, x_p = k_c x_d / (k_c + K).
        let profile = DeviceProfile::phantom_omni();
        let config = HapticsConfig {
            coupling: CouplingGains {
                proxy_mass: 1e-6,
                ..CouplingGains::default()
            },
            ..HapticsConfig::default()
        };
        let mut proxy = Proxy::new(&config, profile);
        let xd = Vector3::new(0.01, 0.0, 0.0);
        proxy.reset(xd);
        let model = ContactModel {
            k: Matrix3::identity() * 1e9,
            b: Matrix3::identity() * 1e6,
            in_contact: true,
            ..ContactModel::default()
        };
        for n in 0..2000 {
            let t = n as f64 * DT;
            proxy.set_model(model, t);
            let out = proxy.step(&xd, &Vector3::zeros(), t, DT);
            assert!(out.proxy_position.x >= -1e-12 && out.proxy_position.x <= xd.x * (1.0 + 1e-12));
        }
        let kc = proxy.gains().stiffness;
        let expected = kc * xd.x / (kc + 1e9);
        assert!((proxy.position().x - expected).abs() < 1e-6 * expected);
        assert!(proxy.velocity().norm() < 1e-9);
    }

    #[test]
    fn proxy_can_move_to_the_haptic_thread() {
        fn assert_send<T: Send>() {}
        assert_send::<Proxy>();
    }

    #[test]
    fn indefinite_model_is_projected_to_psd_and_stays_bounded() {
        let profile = DeviceProfile::novint_falcon();
        let mut proxy = proxy_for(profile, true);
        let model = ContactModel {
            k: Matrix3::identity() * -1e6,
            b: Matrix3::identity() * -1e3,
            in_contact: true,
            ..ContactModel::default()
        };
        for n in 0..2000 {
            let t = n as f64 * DT;
            proxy.set_model(model, t);
            let out = proxy.step(&Vector3::new(0.01, 0.0, 0.0), &Vector3::zeros(), t, DT);
            assert!(out.proxy_position.norm() < 0.1);
        }
        // The projection leaves K = B = 0: the proxy settles on the device.
        assert!((proxy.position() - Vector3::new(0.01, 0.0, 0.0)).norm() < 1e-8);
    }

    #[test]
    fn limit_to_a_stricter_profile_clamps_a_press_into_a_stiff_wall() {
        // The device is held 10 mm inside a wall of the Omni's stiffness
        // (1020 N/m). A client stating 1 N, 100 N/s and 400 N/m gets the
        // coupling sized from 400 N/m (k_c = 200 N/m), so the steady press
        // asks for k_c k_w / (k_c + k_w) · 10 mm = 1.67 N: the output must
        // never exceed 1 N, change no faster than 100 N/s, and settle on
        // the clamp at 1 N.
        let omni = DeviceProfile::phantom_omni();
        let limits = sphaptic_proto::DeviceLimits {
            max_force: 1.0,
            max_force_rate: 100.0,
            max_stiffness: 400.0,
            max_damping: 2.0,
        };
        let mut proxy = proxy_for(omni, true);
        proxy.limit_to(omni.stricter(&limits));
        assert_eq!(proxy.profile().max_force, 1.0);
        assert_eq!(
            proxy.gains().stiffness,
            CouplingGains::STIFFNESS_FRACTION * 400.0
        );
        let xd = Vector3::new(0.0, 0.0, -0.01);
        proxy.reset(Vector3::zeros());
        let mut last = Vector3::zeros();
        for n in 0..2000 {
            let t = n as f64 * DT;
            if n % 5 == 0 {
                proxy.set_model(
                    wall_model(
                        &proxy.position(),
                        &proxy.velocity(),
                        omni.max_stiffness,
                        1.0,
                    ),
                    t,
                );
            }
            let out = proxy.step(&xd, &Vector3::zeros(), t, DT);
            assert!(out.force.norm() <= 1.0 + 1e-12, "tick {n}: {}", out.force);
            assert!((out.force - last).norm() <= 100.0 * DT * (1.0 + 1e-9) + 1e-12);
            last = out.force;
        }
        assert!((last.norm() - 1.0).abs() < 1e-9 && last.z > 0.0, "{last}");
    }

    #[test]
    fn unknown_device_name_is_an_error_naming_the_known_ones() {
        let config = HapticsConfig {
            device: "joystick".to_owned(),
            ..HapticsConfig::default()
        };
        let message = config.profile().unwrap_err().to_string();
        assert!(message.contains("joystick") && message.contains("omega3"));
        assert_eq!(
            HapticsConfig::default().profile(),
            Ok(DeviceProfile::phantom_omni())
        );
    }

    #[test]
    fn haptics_section_parses_from_toml_with_defaults() {
        let config: HapticsConfig =
            toml::from_str("device = \"omega3\"\n[coupling]\nstiffness = 2000.0\n").unwrap();
        let gains = config.coupling.resolved(&config.profile().unwrap());
        assert_eq!(gains.stiffness, 2000.0);
        assert_eq!(
            gains.proxy_mass,
            CouplingGains::for_device(&DeviceProfile::omega3()).proxy_mass
        );
        assert!(toml::from_str::<HapticsConfig>("devise = \"omega3\"").is_err());
        let custom: HapticsConfig = toml::from_str(
            "device = \"custom\"\n[profile]\nmax_force = 7.9\nmax_force_rate = 1580.0\n\
             max_stiffness = 2500.0\nmax_damping = 12.0\nworkspace_radius = 0.05\n",
        )
        .unwrap();
        assert_eq!(custom.profile().unwrap().max_stiffness, 2500.0);
        let missing: HapticsConfig = toml::from_str("device = \"custom\"\n").unwrap();
        assert_eq!(missing.profile(), Err(DeviceError::CustomWithoutProfile));
    }
}
