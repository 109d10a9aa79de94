//! The frame: a fixed 32-byte little-endian header followed by the postcard body.
//!
//! ```text
//! off len type field
//!   0   1 u8   schema_version   (SCHEMA_VERSION)
//!   1   1 u8   data_id          (Signal::data_id)
//!   2   2 u16  body_len         (bytes after the header)
//!   4   4 u32  source           (source node id)
//!   8   4 u32  sequence         (per publisher, +1 per message, wraps)
//!  12   8 u64  sim_time_ns      (simulation time of the content)
//!  20   8 u64  mono_time_ns     (publisher's CLOCK_MONOTONIC at publish)
//!  28   4 u32  crc              (CRC-32/AUTOSAR over bytes 0..28 then the body)
//!  32   n      body             (postcard)
//! ```
//!
//! The header is fixed-width rather than postcard so that the CRC has a fixed place and a
//! receiver can check length and CRC before touching the body. Its layout and the CRC are the
//! same in every schema version; `schema_version` governs the body only.

use crc::{CRC_32_AUTOSAR, Crc, Table};

use crate::messages::{InvalidValue, MAX_BODY_LEN, Message, SCHEMA_VERSION};
use crate::topic::Signal;

/// Header length in bytes.
pub const HEADER_LEN: usize = 32;
/// Offset of the CRC in the header.
pub const CRC_OFFSET: usize = 28;
/// Largest frame of any message ([`HEADER_LEN`] + [`crate::MAX_BODY_LEN`]).
pub const MAX_FRAME_LEN: usize = HEADER_LEN + MAX_BODY_LEN;

/// CRC-32/AUTOSAR, the CRC of AUTOSAR E2E profile 4: polynomial 0xF4ACFB13, reflected in and
/// out, init 0xFFFFFFFF, xorout 0xFFFFFFFF, check("123456789") = 0x1697D06A. Slice-by-16
/// tables (16 KiB, built at compile time): the frame CRC without `std`, and the reference the
/// accelerated one is tested against.
pub const E2E_CRC: Crc<u32, Table<16>> = Crc::<u32, Table<16>>::new(&CRC_32_AUTOSAR);

/// The decoded header of a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Header {
    /// Schema version of the body.
    pub schema_version: u8,
    /// Data id of the topic kind ([`Signal::data_id`]).
    pub data_id: u8,
    /// Body length in bytes.
    pub body_len: u16,
    /// Source node id.
    pub source: u32,
    /// Sequence counter of the publisher.
    pub sequence: u32,
    /// Simulation time [ns].
    pub sim_time_ns: u64,
    /// Publisher's monotonic time [ns].
    pub mono_time_ns: u64,
    /// CRC as transmitted.
    pub crc: u32,
}

impl Header {
    /// Reads the 32 header bytes (no checks).
    #[inline]
    pub fn read(b: &[u8; HEADER_LEN]) -> Header {
        let u16_at = |o: usize| u16::from_le_bytes([b[o], b[o + 1]]);
        let u32_at = |o: usize| u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
        let u64_at = |o: usize| {
            let mut a = [0u8; 8];
            a.copy_from_slice(&b[o..o + 8]);
            u64::from_le_bytes(a)
        };
        Header {
            schema_version: b[0],
            data_id: b[1],
            body_len: u16_at(2),
            source: u32_at(4),
            sequence: u32_at(8),
            sim_time_ns: u64_at(12),
            mono_time_ns: u64_at(20),
            crc: u32_at(CRC_OFFSET),
        }
    }

    /// Writes the 32 header bytes as they are (the CRC field included).
    pub fn write(&self, b: &mut [u8; HEADER_LEN]) {
        b[0] = self.schema_version;
        b[1] = self.data_id;
        b[2..4].copy_from_slice(&self.body_len.to_le_bytes());
        b[4..8].copy_from_slice(&self.source.to_le_bytes());
        b[8..12].copy_from_slice(&self.sequence.to_le_bytes());
        b[12..20].copy_from_slice(&self.sim_time_ns.to_le_bytes());
        b[20..28].copy_from_slice(&self.mono_time_ns.to_le_bytes());
        b[28..32].copy_from_slice(&self.crc.to_le_bytes());
    }

    /// The signal of the data id, if known.
    pub fn signal(&self) -> Option<Signal> {
        Signal::from_data_id(self.data_id)
    }
}

/// What the publisher stamps on a frame besides the body.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FrameMeta {
    /// Source node id.
    pub source: u32,
    /// Sequence counter.
    pub sequence: u32,
    /// Simulation time [ns].
    pub sim_time_ns: u64,
    /// Monotonic time [ns].
    pub mono_time_ns: u64,
}

/// Encoding failed (only ever because the caller's buffer is too small).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum EncodeError {
    /// The buffer cannot hold the frame.
    #[error("buffer of {capacity} bytes too small for the frame (needs up to {needed})")]
    BufferTooSmall {
        /// Buffer length.
        capacity: usize,
        /// Worst-case frame length of the message type.
        needed: usize,
    },
}

/// Why a byte string is not a valid frame of the expected message type.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// Shorter than the header.
    #[error("frame of {len} bytes is shorter than the {HEADER_LEN}-byte header")]
    TooShort {
        /// Length received.
        len: usize,
    },
    /// `body_len` disagrees with the bytes received.
    #[error("header body_len = {declared} but {actual} body bytes received")]
    LengthMismatch {
        /// `body_len` in the header.
        declared: u16,
        /// Bytes after the header.
        actual: usize,
    },
    /// CRC check failed.
    #[error("crc mismatch: header says {transmitted:#010x}, computed {computed:#010x}")]
    CrcMismatch {
        /// CRC in the header.
        transmitted: u32,
        /// CRC computed over the received bytes.
        computed: u32,
    },
    /// The frame is intact but of another schema version.
    #[error("schema_version = {found}, this build speaks {expected}")]
    WrongVersion {
        /// Version in the header.
        found: u8,
        /// [`SCHEMA_VERSION`].
        expected: u8,
    },
    /// The frame is intact but belongs to another topic kind (misrouted or masquerading).
    #[error("data_id = {found}, expected {expected}")]
    WrongDataId {
        /// Data id in the header.
        found: u8,
        /// Data id of the expected message type.
        expected: u8,
    },
    /// The body is not a valid postcard encoding of the message, or has trailing bytes.
    #[error("body does not decode: {0}")]
    Body(postcard::Error),
    /// The body decodes but carries a forbidden value.
    #[error("body invalid: {0}")]
    Invalid(InvalidValue),
}

/// Computes the frame CRC: CRC-32/AUTOSAR over header bytes 0..28, then the body.
///
/// Both parts are copied next to each other first, so that the CRC runs once over the
/// 28 + n bytes: its fixed cost is paid once and whole blocks span the seam. The loop's frames
/// (sensor, command, reference) are joined in a short buffer, the rest in one for any message.
pub fn frame_crc(header: &[u8], body: &[u8]) -> u32 {
    let header = &header[..CRC_OFFSET];
    joined_crc::<{ CRC_OFFSET + SHORT_BODY_LEN }>(header, body)
        .or_else(|| joined_crc::<{ CRC_OFFSET + MAX_BODY_LEN }>(header, body))
        // A body longer than any message's: a corrupt frame, checked the slower way.
        .unwrap_or_else(|| {
            let mut d = E2E_CRC.digest();
            d.update(header);
            d.update(body);
            d.finalize()
        })
}

/// Bodies up to this length are joined to their header in a buffer of this size (less to
/// clear than the largest message's).
const SHORT_BODY_LEN: usize = 64;

/// The CRC of `header` then `body`, joined in an `N`-byte buffer; `None` if they do not fit.
fn joined_crc<const N: usize>(header: &[u8], body: &[u8]) -> Option<u32> {
    let mut joined = [0u8; N];
    let len = header.len() + body.len();
    let (head, tail) = joined.get_mut(..len)?.split_at_mut(header.len());
    head.copy_from_slice(header);
    tail.copy_from_slice(body);
    Some(crc32_autosar(&joined[..len]))
}

/// CRC-32/AUTOSAR of `bytes`. With `std`, by `crc-fast`: carry-less multiply where the CPU has
/// it (about half the time of [`E2E_CRC`]'s tables on 60 to 200 bytes), its own tables where
/// not; without `std`, by [`E2E_CRC`]. The same value either way.
#[cfg(feature = "std")]
fn crc32_autosar(bytes: &[u8]) -> u32 {
    // A CRC-32 fits the u64 that crc-fast returns for every width.
    crc_fast::checksum(crc_fast::CrcAlgorithm::Crc32Autosar, bytes) as u32
}

/// CRC-32/AUTOSAR of `bytes`, by [`E2E_CRC`]'s tables.
#[cfg(not(feature = "std"))]
fn crc32_autosar(bytes: &[u8]) -> u32 {
    E2E_CRC.checksum(bytes)
}

/// Encodes `msg` with `meta` into `buf` and returns the frame length. Never allocates.
/// `buf` must hold at least [`HEADER_LEN`] + `M::MAX_BODY_LEN` bytes.
pub fn encode<M: Message>(msg: &M, meta: &FrameMeta, buf: &mut [u8]) -> Result<usize, EncodeError> {
    let needed = HEADER_LEN + M::MAX_BODY_LEN;
    if buf.len() < needed {
        return Err(EncodeError::BufferTooSmall {
            capacity: buf.len(),
            needed,
        });
    }
    let capacity = buf.len();
    let too_small = EncodeError::BufferTooSmall { capacity, needed };
    let (head, rest) = buf.split_first_chunk_mut::<HEADER_LEN>().ok_or(too_small)?;
    // Cannot fail for our types: MAX_BODY_LEN is a tested upper bound and their serde is total.
    let body_len = postcard::to_slice(msg, rest).map_err(|_| too_small)?.len();
    let mut header = Header {
        schema_version: SCHEMA_VERSION,
        data_id: M::SIGNAL.data_id(),
        body_len: body_len as u16,
        source: meta.source,
        sequence: meta.sequence,
        sim_time_ns: meta.sim_time_ns,
        mono_time_ns: meta.mono_time_ns,
        crc: 0,
    };
    header.write(head);
    header.crc = frame_crc(head, &rest[..body_len]);
    head[CRC_OFFSET..].copy_from_slice(&header.crc.to_le_bytes());
    Ok(HEADER_LEN + body_len)
}

/// Checks length and CRC and splits a frame into its header and body. Does not look at the
/// version or data id.
#[inline]
pub fn split_frame(bytes: &[u8]) -> Result<(Header, &[u8]), DecodeError> {
    let (head, body) = bytes
        .split_first_chunk::<HEADER_LEN>()
        .ok_or(DecodeError::TooShort { len: bytes.len() })?;
    let header = Header::read(head);
    if usize::from(header.body_len) != body.len() {
        return Err(DecodeError::LengthMismatch {
            declared: header.body_len,
            actual: body.len(),
        });
    }
    let computed = frame_crc(head, body);
    if computed != header.crc {
        return Err(DecodeError::CrcMismatch {
            transmitted: header.crc,
            computed,
        });
    }
    Ok((header, body))
}

/// Checks a frame's integrity (length, CRC), version and data id against `signal`; returns the
/// header and the body bytes.
#[inline]
pub fn check_frame(bytes: &[u8], signal: Signal) -> Result<(Header, &[u8]), DecodeError> {
    let (header, body) = split_frame(bytes)?;
    if header.schema_version != SCHEMA_VERSION {
        return Err(DecodeError::WrongVersion {
            found: header.schema_version,
            expected: SCHEMA_VERSION,
        });
    }
    if header.data_id != signal.data_id() {
        return Err(DecodeError::WrongDataId {
            found: header.data_id,
            expected: signal.data_id(),
        });
    }
    Ok((header, body))
}

/// Decodes a body (no header) of message type `M`: postcard, no trailing bytes, then
/// [`Message::validate`].
pub fn decode_body<M: Message>(body: &[u8]) -> Result<M, DecodeError> {
    let (msg, rest) = postcard::take_from_bytes::<M>(body).map_err(DecodeError::Body)?;
    if !rest.is_empty() {
        return Err(DecodeError::Body(postcard::Error::DeserializeBadEncoding));
    }
    msg.validate().map_err(DecodeError::Invalid)?;
    Ok(msg)
}

/// Decodes a whole frame of message type `M`. Never panics, whatever the bytes.
pub fn decode<M: Message>(bytes: &[u8]) -> Result<(Header, M), DecodeError> {
    let (header, body) = check_frame(bytes, M::SIGNAL)?;
    Ok((header, decode_body(body)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_crc_is_the_crc_of_header_then_body_for_every_length() {
        let bytes: [u8; HEADER_LEN + MAX_BODY_LEN + 9] = core::array::from_fn(|i| (i * 37) as u8);
        let (header, rest) = bytes.split_at(HEADER_LEN);
        for n in 0..=rest.len() {
            let mut d = E2E_CRC.digest();
            d.update(&header[..CRC_OFFSET]);
            d.update(&rest[..n]);
            assert_eq!(
                frame_crc(header, &rest[..n]),
                d.finalize(),
                "body of {n} bytes"
            );
        }
    }

    proptest::proptest! {
        /// The accelerated CRC (with `std`) is the tables' CRC for any bytes of any length up
        /// to a few blocks past the largest frame, from any alignment.
        #[test]
        fn the_crc_of_any_bytes_is_the_tables_crc(
            bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..MAX_FRAME_LEN + 70),
            skip in 0usize..16,
        ) {
            let bytes = bytes.get(skip..).unwrap_or_default();
            proptest::prop_assert_eq!(crc32_autosar(bytes), E2E_CRC.checksum(bytes));
        }
    }
}
