//! The wire layout of every message type as data: its size, alignment,
//! iceoryx2 type name, and each field's offset, size and Rust type, in
//! declaration order. `docs/protocol.md` states the same tables
//! (`proto/tests/protocol_doc.rs` checks them against these), and a client
//! written in another language can check its mirrors against them (the
//! Python client's test does).

use std::mem::{align_of, offset_of, size_of};

use iceoryx2::prelude::ZeroCopySend;

use crate::view::{ViewCell, ViewHeader, ViewMeshHeader, ViewPart, ViewPoint, ViewProbe};
use crate::*;

/// One field of a wire type.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldLayout {
    /// Field name.
    pub name: &'static str,
    /// Offset from the start of the type (bytes).
    pub offset: usize,
    /// Size (bytes).
    pub size: usize,
    /// Rust type without module paths, e.g. `[f64; 3]`, `[ViewProbe; 4]`.
    pub rust_type: String,
}

/// One wire type.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TypeLayout {
    /// Rust name, e.g. `ProbePose`.
    pub name: &'static str,
    /// The iceoryx2 type name services check, e.g. `sphaptic_v4_ProbePose`.
    pub type_name: &'static str,
    /// Size (bytes).
    pub size: usize,
    /// Alignment (bytes).
    pub align: usize,
    /// Every field, in declaration order.
    pub fields: Vec<FieldLayout>,
}

/// Rust's type name without module paths:
/// `[sphaptic_proto::view::ViewProbe; 4]` → `[ViewProbe; 4]`.
fn short_type_name(full: &str) -> String {
    let mut out = String::new();
    let mut word = String::new();
    for c in full.chars().chain(std::iter::once(' ')) {
        if c.is_alphanumeric() || c == '_' || c == ':' {
            word.push(c);
        } else {
            out.push_str(word.rsplit("::").next().unwrap_or(""));
            word.clear();
            out.push(c);
        }
    }
    out.trim_end().to_owned()
}

fn field_type<T, F>(_: fn(&T) -> &F) -> (usize, String) {
    (size_of::<F>(), short_type_name(std::any::type_name::<F>()))
}

fn iceoryx_name<T: ZeroCopySend>() -> &'static str {
    // SAFETY: type_name only returns a static string.
    unsafe { <T as ZeroCopySend>::type_name() }
}

/// The [`TypeLayout`] of `$t` with the listed fields.
macro_rules! layout {
    ($t:ty { $($f:ident),* $(,)? }) => {{
        let fields = vec![$({
            let (size, rust_type) = field_type(|s: &$t| &s.$f);
            FieldLayout {
                name: stringify!($f),
                offset: offset_of!($t, $f),
                size,
                rust_type,
            }
        }),*];
        TypeLayout {
            name: stringify!($t),
            type_name: iceoryx_name::<$t>(),
            size: size_of::<$t>(),
            align: align_of::<$t>(),
            fields,
        }
    }};
}

/// Every wire type of the protocol, the pose, force, status, control and
/// hello services' first, then the view services'.
pub fn wire_types() -> Vec<TypeLayout> {
    vec![
        layout!(ProbePose {
            seq,
            client_time_ns,
            position,
            orientation,
            linear_velocity,
            angular_velocity,
            max_force,
            max_force_rate,
            max_stiffness,
            max_damping,
            probe_id,
            buttons,
            flags,
            _reserved
        }),
        layout!(ContactForce {
            seq,
            server_time_ns,
            solver_step,
            sim_time,
            observer_energy,
            force,
            torque,
            proxy_position,
            device_position,
            device_velocity,
            stiffness,
            damping,
            max_force,
            model_valid_s,
            probe_id,
            flags
        }),
        layout!(ServerStatus {
            server_time_ns,
            particle_count,
            solver_steps,
            poses_answered,
            rejected_poses,
            stale_answers,
            version_mismatches,
            sim_time,
            solver_rate_hz,
            haptic_rate_hz,
            real_time_factor,
            pressure_iterations,
            density_error,
            stage_seconds,
            effect_names,
            stage_names,
            fluid_method,
            protocol_version,
            connected_probes,
            max_probes,
            effect_count,
            stage_count,
            flags
        }),
        layout!(ControlRequest {
            command,
            _reserved,
            key,
            value
        }),
        layout!(ControlReply {
            status,
            _reserved,
            message
        }),
        layout!(HelloRequest {
            magic,
            protocol_version,
            client_pid,
            probe_id
        }),
        layout!(HelloReply {
            magic,
            protocol_version,
            accepted,
            max_probes
        }),
        layout!(ViewPoint {
            position,
            speed,
            pressure
        }),
        layout!(ViewProbe {
            position,
            proxy,
            device,
            force,
            radius,
            contacts,
            active
        }),
        layout!(ViewHeader {
            frame,
            server_time_ns,
            mesh_generation,
            sim_time,
            solver_rate_hz,
            real_time_factor,
            haptic_rate_hz,
            answer_latency_mean_us,
            answer_latency_max_us,
            fluid_total,
            fluid_points,
            stride,
            mesh_points,
            probe_count,
            dimension,
            probes
        }),
        layout!(ViewPart {
            name,
            kind,
            first_vertex,
            vertex_count,
            first_cell,
            cell_count,
            moving
        }),
        layout!(ViewMeshHeader {
            generation,
            part_count,
            dimension,
            parts
        }),
        layout!(ViewCell { vertices }),
    ]
}
