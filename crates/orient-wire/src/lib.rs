//! orientd's wire types: the JSON bodies of CONTRACT.md and the protobuf messages of
//! `proto/orient.proto`, and nothing else.
//!
//! Key design decision: this crate is the *serializable counterpart* of the engine's
//! types, not a re-export of them. It depends on no other orientd crate and holds
//! plain arrays (`[f64; 3]` vectors, `[x, y, z, w]` quaternions as `[f64; 4]`,
//! row-major `[[f64; 3]; 3]` matrices), so the core and the engine never derive
//! `Serialize`, and a client (the load harness) can speak to the daemon with this
//! crate alone. Adapters translate between these types and the engine's.
//!
//! - [`json`]: serde DTOs, field names exactly as in CONTRACT.md.
//! - [`pb`]: prost messages generated at build time from `proto/orient.proto`
//!   (the single source of truth for protobuf bodies; see `build.rs`).
//! - [`samples`]: conversions between the packed protobuf columns and plain
//!   samples, and the shape and finiteness checks that go with them.
//! - [`strict`]: the one reader of the JSON sample bodies (objects only, one pass),
//!   used by the daemon and the clients alike.
//! - `shm` (feature `shm`): the `#[repr(C)]` iceoryx2 payloads of `proto/shm.md`
//!   and their service names.
//!
//! Validation that needs a stream's state or config (monotonic `t_ns`, `max_rate`)
//! is the engine's; this crate only checks what the bytes alone can tell.

pub mod json;
pub mod samples;
#[cfg(feature = "shm")]
pub mod shm;
pub mod strict;
pub mod time;

/// Protobuf messages of package `orientd.v1`, generated from `proto/orient.proto`.
///
/// Field documentation comes from the comments in the `.proto` file; bracketed
/// text there is not an intra-doc link, hence the `rustdoc` allowance.
#[allow(missing_docs, rustdoc::broken_intra_doc_links)]
pub mod pb {
    include!(concat!(env!("OUT_DIR"), "/orientd.v1.rs"));

    /// Media type of protobuf request and response bodies.
    pub const CONTENT_TYPE: &str = "application/x-protobuf";

    /// The encoded `google.protobuf.FileDescriptorSet` of `proto/orient.proto`
    /// (with source info), as compiled at build time. Useful for reflection and
    /// for drift tests.
    pub const FILE_DESCRIPTOR_SET: &[u8] =
        include_bytes!(concat!(env!("OUT_DIR"), "/orient_descriptor.bin"));
}

pub use samples::{NonFinite, Sample, ShapeError, samples_from_pb, samples_iter, samples_to_pb};

/// Plain 3-vector `[x, y, z]` (units given by the field that holds it).
pub type Vec3 = [f64; 3];

/// Quaternion `[x, y, z, w]` (tf2 convention, body → world).
pub type Quat = [f64; 4];

/// Rotation matrix as 3 rows, `v_world = R · v_body`.
pub type Mat3 = [[f64; 3]; 3];

/// Largest number of samples one batch may hold (CONTRACT.md: more is 413).
pub const MAX_BATCH_SAMPLES: usize = 100_000;

/// Default limit on a request body, bytes (CONTRACT.md: 8 MiB; more is 413).
pub const DEFAULT_MAX_BODY_BYTES: usize = 8 * 1024 * 1024;
