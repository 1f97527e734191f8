//! Flat, versioned byte form of a learner, written into and read from caller-provided buffers
//! by [`crate::ActorCritic::export`] and [`crate::ActorCritic::restore`].
//!
//! # Format (all integers and `f32`s little-endian)
//! This crate writes and reads version 4 ([`VERSION`]) only; a snapshot of any other version
//! is refused ([`RestoreError::UnsupportedVersion`]).
//! ```text
//! offset  size  field
//!      0     4  magic "ECRL"
//!      4     2  version = 4
//!      6    10  SB, SC, AC, AD, NC               (u16 each)
//!     16     8  FA, FX                           (u32 each)
//!     24     4  feature digest: CRC-32 of the ranges and widths that define φ
//!     28     4  pending pair present (u8: 0/1), 3 zero bytes
//!     32    40  counters: decisions, updates, skipped_non_finite, skipped_by_caller,
//!               episodes                         (u64 each)
//!     72    16  xoshiro128++ state
//!     88    20  σ, α_critic, α_actor, α_compatible (current schedule values), trace scale c
//!    108     …  ω (FA·FX), ê (FA·FX; traces e = c·ê), θ, w (each FA·(AC + 2·AD)),
//!               pending decision (zeros when none): φ_s (FA), μ (AC), π(true) (AD), σ (1),
//!               E[φ_a] (FX), action drawn (AC values, AD as 0.0/1.0), its φ_a (FX),
//!               per continuous action the cycle credit ([`crate::cycle`]): latch present
//!               (0.0/1.0), latched μ, latched σ, advantage mean square, baseline started
//!               (0.0/1.0), latched φ_s (FA), baseline weights (FA), mirror open
//!               (0.0/1.0), mirrored standard score, the latched sample's standard score;
//!               an absent latch as μ = 0, σ = 1, φ_s = 0, z = 0, an unstarted baseline and
//!               a closed mirror as zeros
//!    N−4     4  CRC-32 (IEEE 802.3, reflected 0xEDB88320) of bytes 0..N−4
//! ```
//! This module owns the frame: bytes 0..108 and the checksum. The arrays from byte 108 on
//! are written and read by the parts of the learner that own them, in the order above.
//!
//! # Guarantees
//! Export and restore never allocate or panic. Restore validates the whole buffer (length,
//! magic, version, shape, feature digest, checksum, pending flag, every `f32` finite and
//! within the weight limit, σ ≥ [`crate::MIN_SIGMA`], trace scale positive) before the
//! learner changes anything, so a refused restore leaves the learner untouched.

use crate::codec::{Reader, Writer};
use crate::config::MIN_SIGMA;
use crate::critic::WEIGHT_LIMIT;
use crate::io::Counters;
use crate::math;
use core::fmt;

pub use crate::codec::crc32;

/// Magic bytes at the start of every snapshot.
pub const MAGIC: [u8; 4] = *b"ECRL";
/// Snapshot format version written and read by this crate.
pub const VERSION: u16 = 4;
/// Offset of the pending flag.
const PENDING_AT: usize = 28;
/// Offset of the counters.
const COUNTERS_AT: usize = 32;
/// Offset of the first `f32` (σ); the trace scale is the fifth.
const FLOATS_AT: usize = 88;
/// Offset of the trace scale.
const TRACE_SCALE_AT: usize = FLOATS_AT + 16;
/// Bytes before the arrays.
const HEADER_LEN: usize = 108;

/// Bytes of a snapshot whose arrays hold `arrays` `f32`s.
pub(crate) const fn len(arrays: usize) -> usize {
    HEADER_LEN + 4 * arrays + 4
}

/// The dimensions of a learner type, recorded in and checked against a snapshot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Shape {
    /// `SB, SC, AC, AD, NC` (each `< u16::MAX`, asserted at compile time by the learner).
    pub(crate) dims: [usize; 5],
    /// `FA, FX` (each `< u32::MAX`).
    pub(crate) grid: [usize; 2],
    /// Number of `f32`s in the arrays from byte 108 on.
    pub(crate) arrays: usize,
    /// Index among those arrays of the pending decision's σ (checked ≥ [`MIN_SIGMA`] when a
    /// decision is pending).
    pub(crate) pending_sigma: usize,
}

/// The values of the frame besides magic, version and shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Header {
    /// Feature digest.
    pub(crate) digest: u32,
    /// A decision is pending.
    pub(crate) pending: bool,
    /// Counters.
    pub(crate) counters: Counters,
    /// xoshiro128++ state.
    pub(crate) rng: [u8; 16],
    /// Current exploration σ.
    pub(crate) sigma: f32,
    /// Current learning rates: critic, actor, compatible.
    pub(crate) rates: [f32; 3],
    /// Trace scale.
    pub(crate) trace_scale: f32,
}

/// Why a snapshot could not be written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportError {
    /// The buffer is shorter than the snapshot.
    BufferTooSmall {
        /// Bytes the snapshot needs.
        needed: usize,
        /// Bytes the buffer has.
        got: usize,
    },
}

impl fmt::Display for ExportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BufferTooSmall { needed, got } => {
                write!(
                    f,
                    "snapshot buffer too small: need {needed} bytes, got {got}"
                )
            }
        }
    }
}

impl core::error::Error for ExportError {}

/// Why a snapshot was refused. The learner is unchanged in every case.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RestoreError {
    /// The buffer is shorter than a snapshot of this learner's shape.
    TooShort {
        /// Bytes a snapshot of this shape has.
        needed: usize,
        /// Bytes given.
        got: usize,
    },
    /// The first four bytes are not [`MAGIC`].
    BadMagic,
    /// The version field is not [`VERSION`].
    UnsupportedVersion {
        /// The version found in the buffer.
        found: u16,
    },
    /// Dimensions or feature counts differ from this learner's type.
    ShapeMismatch,
    /// Same shape, but the ranges or widths that define the features differ.
    FeatureMismatch,
    /// The CRC-32 does not match the content.
    BadChecksum {
        /// Checksum stored in the buffer.
        stored: u32,
        /// Checksum computed over the content.
        computed: u32,
    },
    /// A number is non-finite, outside the weight limit, or a σ is not positive.
    InvalidValue {
        /// Byte offset of the offending value.
        offset: usize,
    },
}

impl fmt::Display for RestoreError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::TooShort { needed, got } => {
                write!(f, "snapshot too short: need {needed} bytes, got {got}")
            }
            Self::BadMagic => write!(f, "not a learner snapshot (bad magic)"),
            Self::UnsupportedVersion { found } => {
                write!(
                    f,
                    "unsupported snapshot version {found} (this build reads {VERSION})"
                )
            }
            Self::ShapeMismatch => write!(f, "snapshot is for a learner of another shape"),
            Self::FeatureMismatch => {
                write!(f, "snapshot was learned with other ranges or RBF widths")
            }
            Self::BadChecksum { stored, computed } => write!(
                f,
                "snapshot checksum mismatch: stored {stored:#010x}, computed {computed:#010x}"
            ),
            Self::InvalidValue { offset } => {
                write!(f, "snapshot holds an invalid number at byte {offset}")
            }
        }
    }
}

impl core::error::Error for RestoreError {}

/// Writes the frame of `header` for a learner of `shape` into `buf`, the arrays through
/// `arrays` (which must write exactly `shape.arrays` `f32`s), then the checksum. Returns the
/// snapshot's length.
///
/// # Errors
/// [`ExportError::BufferTooSmall`] if `buf` is shorter than the snapshot; nothing is written.
pub(crate) fn write(
    buf: &mut [u8],
    shape: &Shape,
    header: &Header,
    arrays: impl FnOnce(&mut Writer<'_>),
) -> Result<usize, ExportError> {
    let needed = len(shape.arrays);
    let got = buf.len();
    let Some(buf) = buf.get_mut(..needed) else {
        return Err(ExportError::BufferTooSmall { needed, got });
    };
    let mut w = Writer::new(buf);
    w.bytes(&MAGIC);
    w.u16(VERSION);
    for v in shape.dims {
        w.u16(v as u16);
    }
    for v in shape.grid {
        w.u32(v as u32);
    }
    w.u32(header.digest);
    w.bytes(&[header.pending as u8, 0, 0, 0]);
    let c = &header.counters;
    for v in [
        c.decisions,
        c.updates,
        c.skipped_non_finite,
        c.skipped_by_caller,
        c.episodes,
    ] {
        w.u64(v);
    }
    w.bytes(&header.rng);
    w.f32(header.sigma);
    w.f32s(&header.rates);
    w.f32(header.trace_scale);
    arrays(&mut w);
    let body = needed - 4;
    let crc = crc32(buf.get(..body).unwrap_or(&[]));
    if let Some(tail) = buf.get_mut(body..) {
        tail.copy_from_slice(&crc.to_le_bytes());
    }
    Ok(needed)
}

/// Validates a snapshot for a learner of `shape` whose features have `digest`, and returns
/// its frame and a reader positioned at the arrays.
///
/// # Errors
/// [`RestoreError`] says which check failed, in this order: length, magic, version, shape,
/// digest, checksum, pending flag, then the first invalid `f32`.
pub(crate) fn read<'a>(
    buf: &'a [u8],
    shape: &Shape,
    digest: u32,
) -> Result<(Header, Reader<'a>), RestoreError> {
    let needed = len(shape.arrays);
    let Some(buf) = buf.get(..needed) else {
        return Err(RestoreError::TooShort {
            needed,
            got: buf.len(),
        });
    };
    let mut r = Reader::new(buf);
    if r.array::<4>() != MAGIC {
        return Err(RestoreError::BadMagic);
    }
    let version = r.u16();
    if version != VERSION {
        return Err(RestoreError::UnsupportedVersion { found: version });
    }
    let mut shape_ok = true;
    for v in shape.dims {
        shape_ok &= r.u16() as usize == v;
    }
    for v in shape.grid {
        shape_ok &= r.u32() as usize == v;
    }
    if !shape_ok {
        return Err(RestoreError::ShapeMismatch);
    }
    if r.u32() != digest {
        return Err(RestoreError::FeatureMismatch);
    }
    let body = needed - 4;
    let stored = u32_at(buf, body);
    let computed = crc32(buf.get(..body).unwrap_or(&[]));
    if stored != computed {
        return Err(RestoreError::BadChecksum { stored, computed });
    }
    let pending = match r.u8() {
        0 => false,
        1 => true,
        _ => return Err(RestoreError::InvalidValue { offset: PENDING_AT }),
    };
    // Every f32 finite and within the weight limit; σ and the trace scale positive, σ and
    // the pending σ (when a decision is pending) at least MIN_SIGMA.
    let pending_sigma = HEADER_LEN + 4 * shape.pending_sigma;
    r.seek(FLOATS_AT);
    while r.pos() < body {
        let off = r.pos();
        let x = r.f32();
        let sigma = off == FLOATS_AT || (pending && off == pending_sigma);
        let positive = sigma || off == TRACE_SCALE_AT;
        if !x.is_finite()
            || math::abs(x) > WEIGHT_LIMIT
            || (positive && x <= 0.0)
            || (sigma && x < MIN_SIGMA)
        {
            return Err(RestoreError::InvalidValue { offset: off });
        }
    }
    r.seek(COUNTERS_AT);
    let counters = Counters {
        decisions: r.u64(),
        updates: r.u64(),
        skipped_non_finite: r.u64(),
        skipped_by_caller: r.u64(),
        episodes: r.u64(),
    };
    let header = Header {
        digest,
        pending,
        counters,
        rng: r.array(),
        sigma: r.f32(),
        rates: [r.f32(), r.f32(), r.f32()],
        trace_scale: r.f32(),
    };
    Ok((header, r))
}

/// The `u32` at byte `at` (zero if the buffer is shorter).
fn u32_at(buf: &[u8], at: usize) -> u32 {
    let mut r = Reader::new(buf);
    r.seek(at);
    r.u32()
}
