//! The wire types as bytes on Zenoh: each sample carries one wire struct's
//! bytes exactly as `docs/protocol.md` lays them out, with the struct's
//! iceoryx2 type name as the sample's attachment. A far end accepts a sample
//! only if the name and the size are its own, the same check iceoryx2 makes
//! locally when it opens a service (`docs/protocol.md`, "Versioning").

use iceoryx2::prelude::ZeroCopySend;
use sphaptic_proto::{
    ContactForce, ControlReply, ControlRequest, HelloReply, HelloRequest, ProbePose, ServerStatus,
};

/// A wire struct: `#[repr(C)]`, fixed-size fields of plain numbers only, so
/// every byte pattern of its size is a value.
///
/// # Safety
/// Implement only for types of which every bit pattern of
/// `size_of::<Self>()` bytes is a valid value and that hold no pointers.
pub unsafe trait Wire: ZeroCopySend + Copy + Send + std::fmt::Debug + 'static {
    /// Its iceoryx2 type name (`sphaptic_v4_ProbePose`, `sphaptic_HelloRequest`).
    fn wire_name() -> &'static str {
        // SAFETY: reads the name the `#[type_name]` attribute gave the type.
        unsafe { <Self as ZeroCopySend>::type_name() }
    }

    /// Its bytes, as they lie in shared memory.
    fn as_bytes(&self) -> &[u8] {
        // SAFETY: `self` is `size_of::<Self>()` initialised bytes (the wire
        // types have explicit padding fields, no implicit padding).
        unsafe { std::slice::from_raw_parts((self as *const Self).cast::<u8>(), size_of::<Self>()) }
    }

    /// The value of `bytes` sent with type name `name`; `None` unless the
    /// name is this type's and `bytes` is exactly its size.
    fn from_wire(name: &[u8], bytes: &[u8]) -> Option<Self> {
        if name != Self::wire_name().as_bytes() || bytes.len() != size_of::<Self>() {
            return None;
        }
        // SAFETY: `bytes` holds `size_of::<Self>()` bytes and every bit
        // pattern is a valid `Self` (the trait's contract); the read is
        // unaligned because Zenoh's buffer need not be aligned.
        Some(unsafe { std::ptr::read_unaligned(bytes.as_ptr().cast::<Self>()) })
    }
}

// SAFETY: each is `#[repr(C)]` of integers, floats and byte arrays only
// (`proto/src/lib.rs`), with explicit `_reserved` padding.
unsafe impl Wire for ProbePose {}
// SAFETY: as above.
unsafe impl Wire for ContactForce {}
// SAFETY: as above.
unsafe impl Wire for ServerStatus {}
// SAFETY: as above.
unsafe impl Wire for ControlRequest {}
// SAFETY: as above.
unsafe impl Wire for ControlReply {}
// SAFETY: as above.
unsafe impl Wire for HelloRequest {}
// SAFETY: as above.
unsafe impl Wire for HelloReply {}

#[cfg(test)]
mod tests {
    use super::*;
    use sphaptic_proto::PROTOCOL_VERSION;

    #[test]
    fn a_struct_crosses_as_its_own_bytes_and_only_under_its_own_name() {
        let pose = ProbePose {
            seq: 7,
            client_time_ns: 123,
            position: [0.1, -0.2, 0.3],
            probe_id: 1,
            ..ProbePose::default()
        };
        let bytes = pose.as_bytes();
        assert_eq!(bytes.len(), 168);
        assert_eq!(&bytes[..8], &7u64.to_le_bytes());
        assert_eq!(&bytes[16..24], &0.1f64.to_le_bytes());
        let name = ProbePose::wire_name().as_bytes();
        assert_eq!(
            ProbePose::wire_name(),
            format!("sphaptic_v{PROTOCOL_VERSION}_ProbePose")
        );
        assert_eq!(ProbePose::from_wire(name, bytes), Some(pose));
        // Another version's name, or another size, is refused as iceoryx2
        // refuses to open a service of another type.
        assert_eq!(ProbePose::from_wire(b"sphaptic_v3_ProbePose", bytes), None);
        assert_eq!(ProbePose::from_wire(name, &bytes[..136]), None);
        assert_eq!(
            ContactForce::from_wire(ContactForce::wire_name().as_bytes(), bytes),
            None
        );
        assert_eq!(HelloRequest::wire_name(), "sphaptic_HelloRequest");
    }
}
