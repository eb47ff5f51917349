//! The model blob container: magic, format version, model kind, a table of tagged sections, their
//! payloads and a checksum. The files next to this one (one per [`ModelKind`]) read their sections
//! with a [`Reader`] and write them with a [`Writer`]; this module knows nothing about what a
//! section holds.
//!
//! # Layout
//!
//! All integers are little-endian. `n` is the section count and `L` the length of the whole blob.
//!
//! ```text
//!  offset        bytes  field
//!  ────────────  ─────  ──────────────────────────────────────────────────────────────────────
//!  0             4      magic, b"CPSE"                                           MAGIC
//!  4             2      format version, u16 = 1                                  FORMAT_VERSION
//!  6             2      model kind, u16: 1 cascades, 2 torus, 3 shape models     ModelKind
//!  8             4      section count n, u32, at most MAX_SECTIONS
//!  ────────────  ─────  section table, one 12-byte entry per section ───────────────────────
//!  12 + 12 i     4      tag of section i: 4 printable ASCII bytes (b'!'..=b'~'), unique
//!  16 + 12 i     4      offset of section i's payload from the start of the blob, u32
//!  20 + 12 i     4      length of section i's payload in bytes, u32
//!  ────────────  ─────  payloads ─────────────────────────────────────────────────────────────
//!  12 + 12 n     ...    the payloads in table order; each one starts at the first multiple of
//!                       SECTION_ALIGN (4) at or after the end of the previous one (the first
//!                       right after the table), and the 0..=3 padding bytes are zero
//!  ────────────  ─────  ──────────────────────────────────────────────────────────────────────
//!  L - 4         4      CRC-32 (IEEE, as in zlib and PNG) of bytes 0..L-4, u32   crc32
//! ```
//!
//! The layout is *canonical*: the lengths alone decide every offset, and the checksum comes right
//! after the last payload and its padding, so `L` is a multiple of 4 and one list of sections has
//! exactly one encoding, the one [`ContainerWriter::to_bytes`] produces. The offsets are stored
//! anyway so that a hex dump or a reader in another language can seek straight to a section; the
//! loader checks them against the rule instead of trusting them, so overlaps, gaps, sections out
//! of order, bytes after the last section and non-zero padding are all errors. The 4-byte
//! alignment costs at most 3 bytes a section and keeps every payload on a 4-byte boundary of the
//! blob, where `f32` and `u32` arrays line up in a hex dump (the [`Reader`] itself never needs
//! aligned bytes).
//!
//! # Validation
//!
//! [`Container::parse`] takes the bytes as untrusted input and either returns a validated
//! [`Container`], whose sections are known to be in bounds, disjoint and uniquely tagged, or a
//! named [`Error`]. The payload [`Reader`] checks every count against a caller-given cap and
//! against the bytes that remain *before* it allocates, so a hostile blob cannot make the loader
//! allocate more than a small multiple of its own length (itself capped at [`MAX_BLOB_BYTES`]).
//! Nothing in this module panics on any input.

pub mod cascades;
pub mod torus;

use crate::error::{Error, Result};

/// The first four bytes of every model blob.
pub const MAGIC: [u8; 4] = *b"CPSE";

/// The format version this build reads and writes. A published version is never rewritten: a
/// change to the layout above gets a new number (and the old loader stays, or rejects it by name).
pub const FORMAT_VERSION: u16 = 1;

/// Bytes of the fixed header: magic (4), format version (2), model kind (2), section count (4).
pub const HEADER_BYTES: usize = 12;

/// Bytes of one section table entry: tag (4), offset (4), length (4).
pub const SECTION_ENTRY_BYTES: usize = 12;

/// Bytes of the trailing CRC-32.
pub const CHECKSUM_BYTES: usize = 4;

/// The shortest possible blob: a header with zero sections, then the checksum.
pub const MIN_BLOB_BYTES: usize = HEADER_BYTES + CHECKSUM_BYTES;

/// Every payload starts at a multiple of this many bytes from the start of the blob, and the
/// checksum does too (see the module docs for why).
pub const SECTION_ALIGN: usize = 4;

/// The most sections a blob may have. A model kind uses a handful (a header, a tree, rejector
/// pools, weight matrices...); 64 is ten times that and keeps the table at most 768 bytes and the
/// pairwise check for duplicate tags at most 2016 comparisons. Checked before the table is read or
/// anything is allocated.
pub const MAX_SECTIONS: usize = 64;

/// The largest blob accepted or written: 16 MiB. The shipped models are hundreds of KB (cascades
/// of HOG rejectors with linear SVMs, a torus of kernel regressors), so this leaves over ten times
/// that as headroom while bounding the checksum's work and, through the payload caps, what a load
/// can allocate; a bigger input is almost surely the wrong file. It also keeps every offset well
/// inside the `u32` fields of the section table and the `usize` of a wasm32 build.
pub const MAX_BLOB_BYTES: usize = 16 * 1024 * 1024;

// Offsets and lengths are u32 in the file; they convert to `usize` without loss on every target
// this crate builds for (wasm32 and 64-bit hosts), and every offset of a valid blob fits a u32.
const _: () = assert!(usize::BITS >= 32);
const _: () = assert!(MAX_BLOB_BYTES <= u32::MAX as usize);
const _: () = assert!(HEADER_BYTES % SECTION_ALIGN == 0 && SECTION_ENTRY_BYTES % SECTION_ALIGN == 0);

/// The kinds of model a blob can hold, stored as a `u16` after the format version.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u16)]
pub enum ModelKind {
    /// The ensemble of randomized hierarchical cascades of HOG rejectors (the detector).
    Cascades = 1,
    /// The pose-viewpoint torus and its kernel regressors (3D pose, silhouette, 2D joints).
    Torus = 2,
    /// Point distribution models and the spatio-temporal shape framework.
    ShapeModels = 3,
}

/// The known kinds as text for [`Error::UnknownKind`]; a test keeps it in step with
/// [`ModelKind::ALL`].
const KNOWN_KINDS: &str = "1 (cascades), 2 (torus), 3 (shape models)";

impl ModelKind {
    /// Every kind, in ascending order of its stored value.
    pub const ALL: [ModelKind; 3] = [ModelKind::Cascades, ModelKind::Torus, ModelKind::ShapeModels];

    /// The kind stored as `value`.
    ///
    /// # Errors
    /// [`Error::UnknownKind`] if `value` is not one of the kinds above.
    pub fn from_u16(value: u16) -> Result<Self> {
        match value {
            1 => Ok(ModelKind::Cascades),
            2 => Ok(ModelKind::Torus),
            3 => Ok(ModelKind::ShapeModels),
            found => Err(Error::UnknownKind { found, known: KNOWN_KINDS }),
        }
    }

    /// The value stored in the blob for this kind.
    pub fn as_u16(self) -> u16 {
        self as u16
    }

    /// A short lowercase name for messages ("cascades", "torus", "shape models").
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Cascades => "cascades",
            ModelKind::Torus => "torus",
            ModelKind::ShapeModels => "shape models",
        }
    }
}

/// A section's place in a validated blob.
#[derive(Debug, Clone, Copy)]
struct SectionEntry<'a> {
    tag: [u8; 4],
    /// Offset of `bytes` from the start of the blob, for error messages.
    offset: usize,
    bytes: &'a [u8],
}

/// A validated model blob, borrowing its bytes: the header has been read, the checksum verified and
/// every section found in bounds, disjoint, in order and uniquely tagged. Model-kind code takes its
/// sections from here and decodes them with a [`Reader`].
#[derive(Debug, Clone)]
pub struct Container<'a> {
    version: u16,
    kind: ModelKind,
    /// At most [`MAX_SECTIONS`] entries, in table (and offset) order.
    sections: Vec<SectionEntry<'a>>,
}

impl<'a> Container<'a> {
    /// Validates `bytes` as a model blob of any known kind.
    ///
    /// The checks run in this order, each returning its error as soon as it fails:
    /// 1. the magic ([`Error::Truncated`] under 4 bytes, then [`Error::BadMagic`]);
    /// 2. the format version ([`Error::UnsupportedVersion`]; checked before the checksum because
    ///    another version may place it differently);
    /// 3. the length: at most [`MAX_BLOB_BYTES`] ([`Error::LimitExceeded`]), at least
    ///    [`MIN_BLOB_BYTES`] ([`Error::Truncated`]);
    /// 4. the CRC-32 of everything before the last 4 bytes ([`Error::ChecksumMismatch`]), so any
    ///    corruption past the version is reported as such rather than as whatever it broke;
    /// 5. the model kind ([`Error::UnknownKind`]);
    /// 6. the section count against [`MAX_SECTIONS`] ([`Error::LimitExceeded`]) and the table
    ///    against the length ([`Error::Truncated`]);
    /// 7. each section: a printable ASCII tag not seen before ([`Error::Malformed`]), its payload
    ///    inside the payload area ([`Error::Truncated`]), not overlapping the table or the previous
    ///    payload and starting exactly at the next 4-byte boundary after it with zero padding
    ///    ([`Error::Malformed`]);
    /// 8. the checksum right after the last payload and its zero padding ([`Error::Malformed`]).
    ///
    /// # Errors
    /// As listed above; every failure is an `Err`, never a panic.
    ///
    /// # Allocations
    /// One `Vec` of at most [`MAX_SECTIONS`] small entries, after the count has been checked. The
    /// payloads are borrowed, not copied.
    pub fn parse(bytes: &'a [u8]) -> Result<Self> {
        let mut header = Reader::new(bytes);
        let magic = header.array::<4>("magic")?;
        if magic != MAGIC {
            return Err(Error::BadMagic { found: magic, expected: MAGIC });
        }
        let version = header.u16("format version")?;
        if version != FORMAT_VERSION {
            return Err(Error::UnsupportedVersion { found: version, supported: FORMAT_VERSION });
        }
        if bytes.len() > MAX_BLOB_BYTES {
            return Err(Error::LimitExceeded {
                what: "model blob bytes",
                value: bytes.len() as u64,
                limit: MAX_BLOB_BYTES as u64,
            });
        }
        let too_short =
            Error::Truncated { what: "header and checksum", offset: 0, needed: MIN_BLOB_BYTES, available: bytes.len() };
        if bytes.len() < MIN_BLOB_BYTES {
            return Err(too_short);
        }
        let (body, stored) = bytes.split_last_chunk::<CHECKSUM_BYTES>().ok_or(too_short)?;
        let stored = u32::from_le_bytes(*stored);
        let computed = crc32(body);
        if stored != computed {
            return Err(Error::ChecksumMismatch { stored, computed });
        }

        // From here on `header` reads the checksummed body only.
        let mut header = Reader { bytes: body, pos: header.pos, base: 0 };
        let kind = ModelKind::from_u16(header.u16("model kind")?)?;
        let count = header.u32("section count")?;
        if count as usize > MAX_SECTIONS {
            return Err(Error::LimitExceeded {
                what: "section count",
                value: u64::from(count),
                limit: MAX_SECTIONS as u64,
            });
        }
        let count = count as usize;
        // count <= MAX_SECTIONS, so neither product nor sum can overflow.
        let table_bytes = count * SECTION_ENTRY_BYTES;
        let table_end = HEADER_BYTES + table_bytes;
        let payload_end = body.len();
        if table_end > payload_end {
            return Err(Error::Truncated {
                what: "section table",
                offset: HEADER_BYTES,
                needed: table_bytes,
                available: payload_end.saturating_sub(HEADER_BYTES),
            });
        }

        let mut sections: Vec<SectionEntry<'a>> = Vec::with_capacity(count);
        // End of the table or of the previous payload: where the next payload's padding begins.
        let mut cursor = table_end;
        for index in 0..count {
            let tag = header.array::<4>("section tag")?;
            let offset = header.u32("section offset")? as usize;
            let len = header.u32("section length")? as usize;

            check_tag(&tag, index)?;
            if let Some(first) = sections.iter().position(|s| s.tag == tag) {
                return Err(Error::Malformed {
                    reason: format!(
                        "section tag `{}` appears twice in the table (entries {first} and \
                         {index}); tags must be unique",
                        tag_text(&tag)
                    ),
                });
            }
            let in_bounds = offset.checked_add(len).filter(|&end| end <= payload_end);
            let Some(payload) = in_bounds.and_then(|end| body.get(offset..end)) else {
                return Err(Error::Truncated {
                    what: "section payload",
                    offset,
                    needed: len,
                    available: payload_end.saturating_sub(offset),
                });
            };
            if offset < cursor {
                let previous = match sections.last() {
                    Some(p) => format!("section `{}`", tag_text(&p.tag)),
                    None => "section table".to_string(),
                };
                return Err(Error::Malformed {
                    reason: format!(
                        "section `{}` starts at offset {offset}, before the end of the \
                         {previous} at {cursor}; sections must not overlap and must be stored \
                         in table order",
                        tag_text(&tag)
                    ),
                });
            }
            let expected = align_up(cursor)?;
            if offset != expected {
                return Err(Error::Malformed {
                    reason: format!(
                        "section `{}` starts at offset {offset}, but the data before it ends \
                         at {cursor} so it must start at {expected}; sections follow each \
                         other with zero padding to {SECTION_ALIGN}-byte alignment only",
                        tag_text(&tag)
                    ),
                });
            }
            check_padding(body, cursor, offset)?;
            sections.push(SectionEntry { tag, offset, bytes: payload });
            cursor = offset + len; // == the checked end above
        }

        let expected_end = align_up(cursor)?;
        if payload_end != expected_end {
            return Err(Error::Malformed {
                reason: format!(
                    "the checksum is at offset {payload_end}, but the last section ends at \
                     {cursor} so it must be at {expected_end}; only zero padding to \
                     {SECTION_ALIGN}-byte alignment may follow the last section"
                ),
            });
        }
        check_padding(body, cursor, payload_end)?;
        Ok(Container { version, kind, sections })
    }

    /// Validates `bytes` as [`Container::parse`] does and also requires the model kind `expected`.
    ///
    /// # Errors
    /// Those of [`Container::parse`], and [`Error::WrongKind`] for a valid blob of another kind.
    pub fn parse_kind(bytes: &'a [u8], expected: ModelKind) -> Result<Self> {
        let container = Container::parse(bytes)?;
        if container.kind != expected {
            return Err(Error::WrongKind { found: container.kind.as_u16(), expected: expected.as_u16() });
        }
        Ok(container)
    }

    /// The kind of model the blob holds.
    pub fn kind(&self) -> ModelKind {
        self.kind
    }

    /// The blob's format version (always [`FORMAT_VERSION`] for a parsed container).
    pub fn version(&self) -> u16 {
        self.version
    }

    /// The payload of the section tagged `tag`.
    ///
    /// # Errors
    /// [`Error::Malformed`] naming the tag and the tags present if the blob has no such section.
    pub fn section(&self, tag: &[u8; 4]) -> Result<&'a [u8]> {
        self.entry(tag).map(|s| s.bytes)
    }

    /// A [`Reader`] over the payload of the section tagged `tag`; the offsets in its errors count
    /// from the start of the blob, so they point into a hex dump of the file.
    ///
    /// # Errors
    /// As [`Container::section`].
    pub fn section_reader(&self, tag: &[u8; 4]) -> Result<Reader<'a>> {
        self.entry(tag).map(|s| Reader { bytes: s.bytes, pos: 0, base: s.offset })
    }

    /// The sections as `(tag, payload)` pairs, in table order (which is also offset order).
    pub fn sections(&self) -> impl ExactSizeIterator<Item = ([u8; 4], &'a [u8])> + '_ {
        self.sections.iter().map(|s| (s.tag, s.bytes))
    }

    fn entry(&self, tag: &[u8; 4]) -> Result<&SectionEntry<'a>> {
        self.sections.iter().find(|s| &s.tag == tag).ok_or_else(|| {
            let present: Vec<String> = self.sections.iter().map(|s| format!("`{}`", tag_text(&s.tag))).collect();
            Error::Malformed {
                reason: format!(
                    "the {} model has no `{}` section (it has {})",
                    self.kind.name(),
                    tag_text(tag),
                    if present.is_empty() { "none".to_string() } else { present.join(", ") }
                ),
            }
        })
    }
}

/// A tag is four printable, non-space ASCII bytes, so every message can show it as text.
fn check_tag(tag: &[u8; 4], index: usize) -> Result<()> {
    if tag.iter().all(u8::is_ascii_graphic) {
        Ok(())
    } else {
        Err(Error::Malformed {
            reason: format!(
                "section {index} has tag `{}`; a tag is 4 printable ASCII characters \
                 without spaces",
                tag_text(tag)
            ),
        })
    }
}

/// The tag as text, with any non-printable byte escaped.
fn tag_text(tag: &[u8; 4]) -> String {
    tag.escape_ascii().to_string()
}

/// `n` rounded up to a multiple of [`SECTION_ALIGN`].
fn align_up(n: usize) -> Result<usize> {
    n.checked_next_multiple_of(SECTION_ALIGN)
        .ok_or_else(|| Error::Malformed { reason: format!("offset {n} cannot be aligned") })
}

/// Requires the padding `body[start..end]` to exist and be all zeros.
fn check_padding(body: &[u8], start: usize, end: usize) -> Result<()> {
    let padding = body
        .get(start..end)
        .ok_or_else(|| Error::Malformed { reason: format!("padding {start}..{end} lies outside the blob") })?;
    match padding.iter().position(|&b| b != 0) {
        None => Ok(()),
        Some(i) => Err(Error::Malformed {
            reason: format!(
                "padding byte at offset {} is {:#04x}; padding between sections must be zero",
                start + i,
                padding.get(i).copied().unwrap_or(0)
            ),
        }),
    }
}

/// A cursor over a section's payload that decodes little-endian values, checking each read against
/// the bytes that remain. Every read names `what` it reads, and its errors carry that name and the
/// offset (from the start of the blob when the reader came from [`Container::section_reader`], from
/// the start of the slice for [`Reader::new`]). After an error the reader's position is unchanged.
#[derive(Debug, Clone)]
pub struct Reader<'a> {
    bytes: &'a [u8],
    /// Next byte to read; always `<= bytes.len()`.
    pos: usize,
    /// Offset of `bytes` in the blob, added to `pos` in error messages.
    base: usize,
}

impl<'a> Reader<'a> {
    /// A reader at the start of `bytes`; error offsets count from the start of `bytes`.
    pub fn new(bytes: &'a [u8]) -> Self {
        Reader { bytes, pos: 0, base: 0 }
    }

    /// How many bytes have been read.
    pub fn position(&self) -> usize {
        self.pos
    }

    /// How many bytes remain.
    pub fn remaining(&self) -> usize {
        self.bytes.len().saturating_sub(self.pos)
    }

    /// Whether every byte has been read.
    pub fn is_empty(&self) -> bool {
        self.remaining() == 0
    }

    fn truncated(&self, what: &'static str, needed: usize) -> Error {
        Error::Truncated { what, offset: self.base.saturating_add(self.pos), needed, available: self.remaining() }
    }

    /// The next `n` bytes, borrowed.
    ///
    /// # Errors
    /// [`Error::Truncated`] if fewer than `n` bytes remain.
    pub fn bytes(&mut self, n: usize, what: &'static str) -> Result<&'a [u8]> {
        let bytes = self.bytes;
        let end = self.pos.checked_add(n);
        let slice = end.and_then(|end| bytes.get(self.pos..end)).ok_or_else(|| self.truncated(what, n))?;
        self.pos += slice.len();
        Ok(slice)
    }

    /// The next `N` bytes, copied into an array.
    ///
    /// # Errors
    /// [`Error::Truncated`] if fewer than `N` bytes remain.
    pub fn array<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N]> {
        let bytes = self.bytes;
        let chunk =
            bytes.get(self.pos..).and_then(|rest| rest.first_chunk::<N>()).ok_or_else(|| self.truncated(what, N))?;
        self.pos += N;
        Ok(*chunk)
    }

    /// The next byte.
    ///
    /// # Errors
    /// [`Error::Truncated`] at the end.
    pub fn u8(&mut self, what: &'static str) -> Result<u8> {
        self.array::<1>(what).map(|[b]| b)
    }

    /// The next little-endian `u16`.
    ///
    /// # Errors
    /// [`Error::Truncated`] if fewer than 2 bytes remain.
    pub fn u16(&mut self, what: &'static str) -> Result<u16> {
        self.array(what).map(u16::from_le_bytes)
    }

    /// The next little-endian `u32`.
    ///
    /// # Errors
    /// [`Error::Truncated`] if fewer than 4 bytes remain.
    pub fn u32(&mut self, what: &'static str) -> Result<u32> {
        self.array(what).map(u32::from_le_bytes)
    }

    /// The next little-endian two's-complement `i32`.
    ///
    /// # Errors
    /// [`Error::Truncated`] if fewer than 4 bytes remain.
    pub fn i32(&mut self, what: &'static str) -> Result<i32> {
        self.array(what).map(i32::from_le_bytes)
    }

    /// The next little-endian `u64`.
    ///
    /// # Errors
    /// [`Error::Truncated`] if fewer than 8 bytes remain.
    pub fn u64(&mut self, what: &'static str) -> Result<u64> {
        self.array(what).map(u64::from_le_bytes)
    }

    /// The next little-endian IEEE 754 `f32`, any bit pattern (NaN and infinities included); use
    /// [`Reader::finite_f32`] for values that must be numbers.
    ///
    /// # Errors
    /// [`Error::Truncated`] if fewer than 4 bytes remain.
    pub fn f32(&mut self, what: &'static str) -> Result<f32> {
        self.array(what).map(f32::from_le_bytes)
    }

    /// The next little-endian `f32`, which must be finite.
    ///
    /// # Errors
    /// [`Error::Truncated`] if fewer than 4 bytes remain, [`Error::Malformed`] for NaN or an
    /// infinity (the position is then left before the value).
    pub fn finite_f32(&mut self, what: &'static str) -> Result<f32> {
        let offset = self.base.saturating_add(self.pos);
        let value = self.f32(what)?;
        if value.is_finite() {
            Ok(value)
        } else {
            self.pos -= 4;
            Err(not_finite(what, None, value, offset))
        }
    }

    /// The next `u32` as a count of things, which must be at most `limit`. Model-kind code reads
    /// every stored count with this (or checks it against a shape it already knows) before using
    /// it.
    ///
    /// # Errors
    /// [`Error::Truncated`] if fewer than 4 bytes remain, [`Error::LimitExceeded`] above `limit`
    /// (the position is then left before the count).
    pub fn count(&mut self, what: &'static str, limit: usize) -> Result<usize> {
        let count = self.u32(what)?;
        // usize has at least 32 bits (asserted above).
        let count = count as usize;
        if count > limit {
            self.pos -= 4;
            return Err(Error::LimitExceeded { what, value: count as u64, limit: limit as u64 });
        }
        Ok(count)
    }

    /// Checks `count <= limit` and that `count` values of `N` bytes remain, without allocating, and
    /// returns their bytes.
    fn array_bytes<const N: usize>(&mut self, count: usize, what: &'static str, limit: usize) -> Result<&'a [u8]> {
        if count > limit {
            return Err(Error::LimitExceeded { what, value: count as u64, limit: limit as u64 });
        }
        let needed = count.checked_mul(N).ok_or_else(|| self.truncated(what, usize::MAX))?;
        self.bytes(needed, what)
    }

    /// `count` values of `N` bytes each, decoded by `decode`, after the checks of `array_bytes`.
    fn vec<T, const N: usize>(
        &mut self,
        count: usize,
        what: &'static str,
        limit: usize,
        decode: fn([u8; N]) -> T,
    ) -> Result<Vec<T>> {
        let mut values = Reader { bytes: self.array_bytes::<N>(count, what, limit)?, pos: 0, base: 0 };
        let mut out = Vec::with_capacity(count);
        for _ in 0..count {
            out.push(decode(values.array::<N>(what)?));
        }
        Ok(out)
    }

    /// The next `count` little-endian `f32` values, any bit patterns.
    ///
    /// # Errors
    /// [`Error::LimitExceeded`] if `count > limit`, [`Error::Truncated`] if fewer than `4 * count`
    /// bytes remain; both are checked before anything is allocated.
    ///
    /// # Allocations
    /// One `Vec` of exactly `count` values, once the checks have passed.
    pub fn f32_vec(&mut self, count: usize, what: &'static str, limit: usize) -> Result<Vec<f32>> {
        self.vec(count, what, limit, f32::from_le_bytes)
    }

    /// The next `count` little-endian `f32` values, each of which must be finite.
    ///
    /// # Errors
    /// As [`Reader::f32_vec`], and [`Error::Malformed`] naming the index of the first NaN or
    /// infinity (the position is then left before the values).
    ///
    /// # Allocations
    /// As [`Reader::f32_vec`].
    pub fn finite_f32_vec(&mut self, count: usize, what: &'static str, limit: usize) -> Result<Vec<f32>> {
        let start = self.pos;
        let values = self.f32_vec(count, what, limit)?;
        if let Some((i, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            self.pos = start;
            let offset = self.base.saturating_add(start).saturating_add(i.saturating_mul(4));
            return Err(not_finite(what, Some(i), value, offset));
        }
        Ok(values)
    }

    /// The next `count` little-endian `u16` values.
    ///
    /// # Errors
    /// As [`Reader::f32_vec`], with `2 * count` bytes.
    ///
    /// # Allocations
    /// As [`Reader::f32_vec`].
    pub fn u16_vec(&mut self, count: usize, what: &'static str, limit: usize) -> Result<Vec<u16>> {
        self.vec(count, what, limit, u16::from_le_bytes)
    }

    /// The next `count` little-endian `u32` values.
    ///
    /// # Errors
    /// As [`Reader::f32_vec`].
    ///
    /// # Allocations
    /// As [`Reader::f32_vec`].
    pub fn u32_vec(&mut self, count: usize, what: &'static str, limit: usize) -> Result<Vec<u32>> {
        self.vec(count, what, limit, u32::from_le_bytes)
    }

    /// Ends reading: a section must be read to its last byte, so leftovers mean the writer and the
    /// reader disagree about the layout.
    ///
    /// # Errors
    /// [`Error::Malformed`] with the count and offset of the unread bytes.
    pub fn finish(self) -> Result<()> {
        match self.remaining() {
            0 => Ok(()),
            left => Err(Error::Malformed {
                reason: format!(
                    "{left} unread bytes at offset {} at the end of a section",
                    self.base.saturating_add(self.pos)
                ),
            }),
        }
    }
}

fn not_finite(what: &'static str, index: Option<usize>, value: f32, offset: usize) -> Error {
    let index = index.map(|i| format!("[{i}]")).unwrap_or_default();
    Error::Malformed { reason: format!("{what}{index} at offset {offset} is {value}, expected a finite number") }
}

/// A growing payload for one section, the mirror of [`Reader`]: every `put_*` appends the
/// little-endian encoding the matching [`Reader`] method decodes. Counts are not written
/// implicitly; write them with [`Writer::put_count`] before the values.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Writer {
    bytes: Vec<u8>,
}

impl Writer {
    /// An empty payload.
    pub fn new() -> Self {
        Writer::default()
    }

    /// How many bytes have been written.
    pub fn len(&self) -> usize {
        self.bytes.len()
    }

    /// Whether nothing has been written.
    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }

    /// The bytes written so far.
    pub fn as_bytes(&self) -> &[u8] {
        &self.bytes
    }

    /// The payload, for [`ContainerWriter::add_section`].
    pub fn into_bytes(self) -> Vec<u8> {
        self.bytes
    }

    /// Appends raw bytes (read back with [`Reader::bytes`] or [`Reader::array`]).
    pub fn put_bytes(&mut self, bytes: &[u8]) -> &mut Self {
        self.bytes.extend_from_slice(bytes);
        self
    }

    /// Appends a byte.
    pub fn put_u8(&mut self, value: u8) -> &mut Self {
        self.bytes.push(value);
        self
    }

    /// Appends a little-endian `u16`.
    pub fn put_u16(&mut self, value: u16) -> &mut Self {
        self.put_bytes(&value.to_le_bytes())
    }

    /// Appends a little-endian `u32`.
    pub fn put_u32(&mut self, value: u32) -> &mut Self {
        self.put_bytes(&value.to_le_bytes())
    }

    /// Appends a little-endian `i32`.
    pub fn put_i32(&mut self, value: i32) -> &mut Self {
        self.put_bytes(&value.to_le_bytes())
    }

    /// Appends a little-endian `u64`.
    pub fn put_u64(&mut self, value: u64) -> &mut Self {
        self.put_bytes(&value.to_le_bytes())
    }

    /// Appends a little-endian `f32`, bit for bit (NaN payloads included).
    pub fn put_f32(&mut self, value: f32) -> &mut Self {
        self.put_bytes(&value.to_le_bytes())
    }

    /// Appends a count as a `u32`, the mirror of [`Reader::count`]: what it rejects is rejected
    /// here, so a writer cannot produce a count its reader refuses.
    ///
    /// # Errors
    /// [`Error::LimitExceeded`] if `count > limit` or `count > u32::MAX`; nothing is written then.
    pub fn put_count(&mut self, count: usize, what: &'static str, limit: usize) -> Result<&mut Self> {
        let limit = limit.min(u32::MAX as usize);
        match u32::try_from(count) {
            Ok(stored) if count <= limit => Ok(self.put_u32(stored)),
            _ => Err(Error::LimitExceeded { what, value: count as u64, limit: limit as u64 }),
        }
    }

    /// Appends each value as a little-endian `f32` (no count; see [`Writer::put_count`]).
    pub fn put_f32_slice(&mut self, values: &[f32]) -> &mut Self {
        self.bytes.reserve(values.len().saturating_mul(4));
        for &v in values {
            self.put_f32(v);
        }
        self
    }

    /// Appends each value as a little-endian `u16` (no count).
    pub fn put_u16_slice(&mut self, values: &[u16]) -> &mut Self {
        self.bytes.reserve(values.len().saturating_mul(2));
        for &v in values {
            self.put_u16(v);
        }
        self
    }

    /// Appends each value as a little-endian `u32` (no count).
    pub fn put_u32_slice(&mut self, values: &[u32]) -> &mut Self {
        self.bytes.reserve(values.len().saturating_mul(4));
        for &v in values {
            self.put_u32(v);
        }
        self
    }
}

/// Builds a model blob: a kind and a list of tagged sections, written in the canonical layout of
/// the module docs. Every section is checked as it is added, so [`ContainerWriter::to_bytes`]
/// cannot fail and always produces a blob that [`Container::parse`] accepts, with the same sections
/// in the same order. The output depends only on the kind and the sections (no timestamps, no
/// padding garbage), so the same model always gives the same bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct ContainerWriter {
    kind: ModelKind,
    /// Unique valid tags, at most [`MAX_SECTIONS`], and a total encoded length of at most
    /// [`MAX_BLOB_BYTES`].
    sections: Vec<([u8; 4], Vec<u8>)>,
}

impl ContainerWriter {
    /// A blob of `kind` with no sections yet.
    pub fn new(kind: ModelKind) -> Self {
        ContainerWriter { kind, sections: Vec::new() }
    }

    /// The kind of model being written.
    pub fn kind(&self) -> ModelKind {
        self.kind
    }

    /// Appends a section; sections are stored in the order they are added.
    ///
    /// # Errors
    /// Nothing is added, and the error is the one the loader would give for the result:
    /// [`Error::Malformed`] for a tag that is not 4 printable ASCII characters without spaces or
    /// that is already used, [`Error::LimitExceeded`] for a section beyond [`MAX_SECTIONS`] or a
    /// blob that would exceed [`MAX_BLOB_BYTES`].
    pub fn add_section(&mut self, tag: &[u8; 4], bytes: Vec<u8>) -> Result<()> {
        check_tag(tag, self.sections.len())?;
        if self.sections.iter().any(|(t, _)| t == tag) {
            return Err(Error::Malformed {
                reason: format!("section tag `{}` is already used in this blob; tags must be unique", tag_text(tag)),
            });
        }
        if self.sections.len() >= MAX_SECTIONS {
            return Err(Error::LimitExceeded {
                what: "section count",
                value: self.sections.len() as u64 + 1,
                limit: MAX_SECTIONS as u64,
            });
        }
        let new_len = self.blob_len().saturating_add(SECTION_ENTRY_BYTES).saturating_add(padded_len(bytes.len()));
        if new_len > MAX_BLOB_BYTES {
            return Err(Error::LimitExceeded {
                what: "model blob bytes",
                value: new_len as u64,
                limit: MAX_BLOB_BYTES as u64,
            });
        }
        self.sections.push((*tag, bytes));
        Ok(())
    }

    /// The length of the blob [`ContainerWriter::to_bytes`] returns:
    /// `12 + 12 n + Σ (section length rounded up to 4) + 4`.
    pub fn blob_len(&self) -> usize {
        self.sections.iter().fold(HEADER_BYTES + CHECKSUM_BYTES, |len, (_, bytes)| {
            len.saturating_add(SECTION_ENTRY_BYTES).saturating_add(padded_len(bytes.len()))
        })
    }

    /// The blob: header, section table, payloads with zero padding, CRC-32.
    ///
    /// # Allocations
    /// One `Vec` of exactly [`ContainerWriter::blob_len`] bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.blob_len());
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&self.kind.as_u16().to_le_bytes());
        out.extend_from_slice(&table_u32(self.sections.len()));
        let mut offset = HEADER_BYTES + self.sections.len() * SECTION_ENTRY_BYTES;
        for (tag, bytes) in &self.sections {
            out.extend_from_slice(tag);
            out.extend_from_slice(&table_u32(offset));
            out.extend_from_slice(&table_u32(bytes.len()));
            offset = offset.saturating_add(padded_len(bytes.len()));
        }
        for (_, bytes) in &self.sections {
            out.extend_from_slice(bytes);
            out.resize(padded_len(out.len()), 0);
        }
        let checksum = crc32(&out);
        out.extend_from_slice(&checksum.to_le_bytes());
        out
    }
}

/// `n` rounded up to a multiple of [`SECTION_ALIGN`]; saturates, which the blob cap makes moot.
fn padded_len(n: usize) -> usize {
    n.checked_next_multiple_of(SECTION_ALIGN).unwrap_or(usize::MAX)
}

/// A table field. `ContainerWriter` keeps every offset and length under [`MAX_BLOB_BYTES`], which
/// fits a `u32`; were that broken, the saturated value would make the loader reject the blob.
fn table_u32(n: usize) -> [u8; 4] {
    u32::try_from(n).unwrap_or(u32::MAX).to_le_bytes()
}

/// The reflected CRC-32 polynomial of IEEE 802.3 (zlib, PNG, gzip).
const CRC32_POLY: u32 = 0xEDB8_8320;

/// `CRC32_TABLE[b]` is the CRC register after shifting the byte `b` through it, 8 bits at a time.
const CRC32_TABLE: [u32; 256] = crc32_table();

const fn crc32_table() -> [u32; 256] {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut bit = 0;
        while bit < 8 {
            c = if c & 1 != 0 { (c >> 1) ^ CRC32_POLY } else { c >> 1 };
            bit += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
}

/// The CRC-32 of `bytes` as zlib's `crc32`, PNG and gzip compute it (IEEE polynomial, reflected,
/// initial value and final xor `0xFFFF_FFFF`): `crc32(b"123456789") == 0xCBF4_3926`. It detects
/// every error burst of up to 32 bits, so in particular any single corrupted byte of a blob.
pub fn crc32(bytes: &[u8]) -> u32 {
    let crc = bytes.iter().fold(!0u32, |crc, &b| {
        // The index is a u8, so it is always inside the 256-entry table.
        CRC32_TABLE[usize::from(crc as u8 ^ b)] ^ (crc >> 8)
    });
    !crc
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test;

    /// A blob with an unaligned, an empty and an aligned section.
    fn sample_writer() -> ContainerWriter {
        let mut w = ContainerWriter::new(ModelKind::Torus);
        w.add_section(b"HEAD", vec![1, 2, 3, 4, 5]).unwrap();
        w.add_section(b"EMPT", Vec::new()).unwrap();
        w.add_section(b"DATA", (10..18).collect()).unwrap();
        w
    }

    fn sample() -> Vec<u8> {
        sample_writer().to_bytes()
    }

    /// A blob from raw fields: header, the given table entries, `payload` right after the table,
    /// then a correct CRC, so only the structure can be wrong.
    fn raw(version: u16, kind: u16, count: u32, entries: &[([u8; 4], u32, u32)], payload: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&version.to_le_bytes());
        out.extend_from_slice(&kind.to_le_bytes());
        out.extend_from_slice(&count.to_le_bytes());
        for (tag, offset, len) in entries {
            out.extend_from_slice(tag);
            out.extend_from_slice(&offset.to_le_bytes());
            out.extend_from_slice(&len.to_le_bytes());
        }
        out.extend_from_slice(payload);
        let crc = crc32(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        out
    }

    /// The table end for `n` sections, as a u32 offset.
    fn table_end(n: u32) -> u32 {
        12 + 12 * n
    }

    fn malformed_reason(result: Result<Container<'_>>) -> String {
        match result {
            Err(Error::Malformed { reason }) => reason,
            other => panic!("expected Malformed, got {other:?}"),
        }
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn crc32_matches_known_values() {
        assert_eq!(crc32(b""), 0);
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b"a"), 0xE8B7_BE43);
        assert_eq!(crc32(b"The quick brown fox jumps over the lazy dog"), 0x414F_A339);
        assert_eq!(crc32(&[0u8; 32]), 0x190A_55AD);
        // Spot checks of the table against the one printed in the PNG specification.
        assert_eq!(CRC32_TABLE[0], 0);
        assert_eq!(CRC32_TABLE[1], 0x7707_3096);
        assert_eq!(CRC32_TABLE[255], 0x2D02_EF8D);
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn model_kind_values_round_trip_and_nothing_else_is_known() {
        let mut known = Vec::new();
        for value in 0..=u16::MAX {
            match ModelKind::from_u16(value) {
                Ok(kind) => {
                    assert_eq!(kind.as_u16(), value);
                    known.push(kind);
                }
                Err(e) => assert_eq!(e, Error::UnknownKind { found: value, known: KNOWN_KINDS }),
            }
        }
        assert_eq!(known, ModelKind::ALL);
        let text: Vec<String> = ModelKind::ALL.iter().map(|k| format!("{} ({})", k.as_u16(), k.name())).collect();
        assert_eq!(KNOWN_KINDS, text.join(", "));
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn writer_produces_the_documented_layout_byte_for_byte() {
        let bytes = sample();
        let mut expected: Vec<u8> = Vec::new();
        expected.extend_from_slice(b"CPSE");
        expected.extend_from_slice(&[1, 0]); // version 1
        expected.extend_from_slice(&[2, 0]); // torus
        expected.extend_from_slice(&[3, 0, 0, 0]); // 3 sections; the table ends at 12 + 36 = 48
        expected.extend_from_slice(b"HEAD");
        expected.extend_from_slice(&[48, 0, 0, 0, 5, 0, 0, 0]);
        expected.extend_from_slice(b"EMPT");
        expected.extend_from_slice(&[56, 0, 0, 0, 0, 0, 0, 0]); // after 48 + 5 padded to 56
        expected.extend_from_slice(b"DATA");
        expected.extend_from_slice(&[56, 0, 0, 0, 8, 0, 0, 0]);
        expected.extend_from_slice(&[1, 2, 3, 4, 5, 0, 0, 0]);
        expected.extend(10u8..18);
        let crc = crc32(&expected);
        expected.extend_from_slice(&crc.to_le_bytes());
        assert_eq!(bytes, expected);
        assert_eq!(bytes.len(), 68);
        assert_eq!(sample_writer().blob_len(), 68);
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn round_trip_keeps_kind_version_and_sections() {
        let mut w = ContainerWriter::new(ModelKind::Cascades);
        let big: Vec<u8> = (0..1001u32).map(|i| (i * 7 % 251) as u8).collect();
        w.add_section(b"TREE", big.clone()).unwrap();
        w.add_section(b"NONE", Vec::new()).unwrap();
        w.add_section(b"SVM0", vec![0xAB; 3]).unwrap();
        let bytes = w.to_bytes();
        assert_eq!(bytes.len(), w.blob_len());
        assert_eq!(bytes.len() % SECTION_ALIGN, 0);

        let c = Container::parse(&bytes).unwrap();
        assert_eq!(c.kind(), ModelKind::Cascades);
        assert_eq!(c.version(), FORMAT_VERSION);
        assert_eq!(c.section(b"TREE").unwrap(), &big[..]);
        assert_eq!(c.section(b"NONE").unwrap(), &[] as &[u8]);
        assert_eq!(c.section(b"SVM0").unwrap(), &[0xAB; 3]);
        let listed: Vec<([u8; 4], &[u8])> = c.sections().collect();
        assert_eq!(listed, vec![(*b"TREE", &big[..]), (*b"NONE", &[][..]), (*b"SVM0", &[0xAB; 3][..])]);
        assert_eq!(c.sections().len(), 3);

        // Deterministic: the same content gives the same bytes, and re-writing a parse is identity.
        assert_eq!(w.clone().to_bytes(), bytes);
        let mut again = ContainerWriter::new(c.kind());
        for (tag, payload) in c.sections() {
            again.add_section(&tag, payload.to_vec()).unwrap();
        }
        assert_eq!(again.to_bytes(), bytes);
        assert!(Container::parse_kind(&bytes, ModelKind::Cascades).is_ok());
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn a_blob_without_sections_is_valid() {
        let bytes = ContainerWriter::new(ModelKind::ShapeModels).to_bytes();
        assert_eq!(bytes.len(), MIN_BLOB_BYTES);
        let c = Container::parse(&bytes).unwrap();
        assert_eq!(c.sections().len(), 0);
        assert_eq!(raw(1, 3, 0, &[], &[]), bytes);
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn every_flipped_bit_and_byte_is_rejected() {
        let bytes = sample();
        assert!(Container::parse(&bytes).is_ok());
        for i in 0..bytes.len() {
            for mask in (0..8).map(|bit| 1u8 << bit).chain([0xFF, 0x81, 0x3C]) {
                let mut corrupt = bytes.clone();
                corrupt[i] ^= mask;
                assert!(Container::parse(&corrupt).is_err(), "byte {i} ^ {mask:#04x} was accepted");
            }
        }
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn corruption_past_the_version_is_a_checksum_mismatch() {
        let mut bytes = sample();
        bytes[50] ^= 0x01; // inside the HEAD payload
        let stored = u32::from_le_bytes(bytes[64..68].try_into().unwrap());
        assert_eq!(
            Container::parse(&bytes).unwrap_err(),
            Error::ChecksumMismatch { stored, computed: crc32(&bytes[..64]) }
        );
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn every_truncation_and_every_extension_is_rejected() {
        let bytes = sample();
        for len in 0..bytes.len() {
            assert!(Container::parse(&bytes[..len]).is_err(), "prefix of {len} bytes was accepted");
        }
        for extra in 1..=8 {
            for fill in [0u8, 0xFF] {
                let mut longer = bytes.clone();
                longer.extend(std::iter::repeat_n(fill, extra));
                assert!(Container::parse(&longer).is_err(), "{extra} appended {fill:#04x} bytes were accepted");
            }
        }
        // Appending bytes and a checksum that covers them breaks the layout instead.
        let mut longer = bytes[..64].to_vec();
        longer.extend_from_slice(&[0, 0, 0, 0]);
        let crc = crc32(&longer);
        longer.extend_from_slice(&crc.to_le_bytes());
        assert!(malformed_reason(Container::parse(&longer)).contains("checksum is at offset 68"));
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn short_inputs_are_truncated() {
        assert_eq!(
            Container::parse(b"CP").unwrap_err(),
            Error::Truncated { what: "magic", offset: 0, needed: 4, available: 2 }
        );
        assert_eq!(
            Container::parse(b"CPSE\x01").unwrap_err(),
            Error::Truncated { what: "format version", offset: 4, needed: 2, available: 1 }
        );
        assert_eq!(
            Container::parse(b"CPSE\x01\x00\x01\x00").unwrap_err(),
            Error::Truncated { what: "header and checksum", offset: 0, needed: 16, available: 8 }
        );
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn bad_magic_wrong_version_unknown_and_wrong_kind_are_named() {
        assert_eq!(
            Container::parse(b"\x89PNG\r\n\x1a\n0000000000").unwrap_err(),
            Error::BadMagic { found: *b"\x89PNG", expected: MAGIC }
        );
        assert_eq!(
            Container::parse(&raw(2, 1, 0, &[], &[])).unwrap_err(),
            Error::UnsupportedVersion { found: 2, supported: 1 }
        );
        assert_eq!(
            Container::parse(&raw(0, 1, 0, &[], &[])).unwrap_err(),
            Error::UnsupportedVersion { found: 0, supported: 1 }
        );
        for kind in [0, 4, u16::MAX] {
            assert_eq!(
                Container::parse(&raw(1, kind, 0, &[], &[])).unwrap_err(),
                Error::UnknownKind { found: kind, known: KNOWN_KINDS }
            );
        }
        assert_eq!(
            Container::parse_kind(&sample(), ModelKind::Cascades).unwrap_err(),
            Error::WrongKind { found: 2, expected: 1 }
        );
        assert_eq!(Container::parse_kind(&sample(), ModelKind::Torus).unwrap().kind(), ModelKind::Torus);
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn oversized_blobs_are_rejected_before_the_checksum() {
        let mut bytes = raw(1, 1, 0, &[], &[]);
        bytes.resize(MAX_BLOB_BYTES + 4, 0);
        assert_eq!(
            Container::parse(&bytes).unwrap_err(),
            Error::LimitExceeded {
                what: "model blob bytes",
                value: (MAX_BLOB_BYTES + 4) as u64,
                limit: MAX_BLOB_BYTES as u64
            }
        );
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn section_counts_above_the_cap_are_rejected_before_the_table() {
        for count in [MAX_SECTIONS as u32 + 1, 1 << 20, u32::MAX] {
            assert_eq!(
                Container::parse(&raw(1, 1, count, &[], &[])).unwrap_err(),
                Error::LimitExceeded { what: "section count", value: u64::from(count), limit: MAX_SECTIONS as u64 }
            );
        }
        // At the cap the count is accepted, and the missing table is reported as such.
        assert_eq!(
            Container::parse(&raw(1, 1, MAX_SECTIONS as u32, &[], &[])).unwrap_err(),
            Error::Truncated { what: "section table", offset: 12, needed: 64 * 12, available: 0 }
        );
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn sections_past_the_end_are_truncated() {
        let t = table_end(1);
        // 4 payload bytes, the section claims 8.
        assert_eq!(
            Container::parse(&raw(1, 1, 1, &[(*b"AAAA", t, 8)], &[0; 4])).unwrap_err(),
            Error::Truncated { what: "section payload", offset: t as usize, needed: 8, available: 4 }
        );
        // Starting beyond the end, and an offset + length that overflows 32 bits.
        assert!(matches!(
            Container::parse(&raw(1, 1, 1, &[(*b"AAAA", 1000, 0)], &[0; 4])),
            Err(Error::Truncated { what: "section payload", offset: 1000, available: 0, .. })
        ));
        assert!(matches!(
            Container::parse(&raw(1, 1, 1, &[(*b"AAAA", u32::MAX, u32::MAX)], &[0; 4])),
            Err(Error::Truncated { what: "section payload", .. })
        ));
        // A section may not cover the checksum.
        assert!(matches!(Container::parse(&raw(1, 1, 1, &[(*b"AAAA", t, 8)], &[0; 4])), Err(Error::Truncated { .. })));
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn overlapping_or_reordered_sections_are_malformed() {
        let t = table_end(2);
        // B starts inside A.
        let overlapping = raw(1, 1, 2, &[(*b"AAAA", t, 8), (*b"BBBB", t + 4, 4)], &[0; 8]);
        let reason = malformed_reason(Container::parse(&overlapping));
        assert!(reason.contains("`BBBB`") && reason.contains("overlap"), "{reason}");
        // C is listed after A and B but stored where A is.
        let t3 = table_end(3);
        let reordered = raw(1, 1, 3, &[(*b"AAAA", t3, 4), (*b"BBBB", t3 + 4, 4), (*b"CCCC", t3, 4)], &[0; 8]);
        let reason = malformed_reason(Container::parse(&reordered));
        assert!(reason.contains("`CCCC` starts at offset 48, before the end of the section `BBBB` at 56"), "{reason}");
        // B listed first but stored second: B then leaves a gap where A is.
        let swapped = raw(1, 1, 2, &[(*b"BBBB", t + 4, 4), (*b"AAAA", t, 4)], &[0; 8]);
        assert!(malformed_reason(Container::parse(&swapped)).contains(&format!("`BBBB` starts at offset {}", t + 4)));
        // A section that covers the table.
        let over_table = raw(1, 1, 1, &[(*b"AAAA", 0, 4)], &[]);
        assert!(malformed_reason(Container::parse(&over_table)).contains("section table"));
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn gaps_misalignment_padding_and_trailing_bytes_are_malformed() {
        let t = table_end(2);
        // A gap of 4 bytes between A and B.
        let gap = raw(1, 1, 2, &[(*b"AAAA", t, 4), (*b"BBBB", t + 8, 4)], &[0; 12]);
        assert!(malformed_reason(Container::parse(&gap)).contains("must start at"));
        // B right after a 3-byte A, without the padding to 4 bytes.
        let unaligned = raw(1, 1, 2, &[(*b"AAAA", t, 3), (*b"BBBB", t + 3, 5)], &[0; 8]);
        assert!(malformed_reason(Container::parse(&unaligned)).contains(&format!("must start at {}", t + 4)));
        // Correct offsets but a non-zero padding byte.
        let padded = raw(1, 1, 2, &[(*b"AAAA", t, 3), (*b"BBBB", t + 4, 4)], &[1, 1, 1, 9, 2, 2, 2, 2]);
        assert!(malformed_reason(Container::parse(&padded)).contains("padding byte at offset 39 is 0x09"));
        let mut zero_padded = padded.clone();
        zero_padded.truncate(t as usize + 8);
        zero_padded[t as usize + 3] = 0;
        let crc = crc32(&zero_padded);
        zero_padded.extend_from_slice(&crc.to_le_bytes());
        assert!(Container::parse(&zero_padded).is_ok());
        // Non-zero padding after the last section.
        let t1 = table_end(1);
        let tail = raw(1, 1, 1, &[(*b"AAAA", t1, 2)], &[7, 7, 0, 5]);
        assert!(malformed_reason(Container::parse(&tail)).contains("is 0x05"));
        // Bytes nobody claims after the last section.
        let trailing = raw(1, 1, 1, &[(*b"AAAA", t1, 4)], &[0; 8]);
        let reason = malformed_reason(Container::parse(&trailing));
        assert!(reason.contains("checksum is at offset 32") && reason.contains("must be at 28"), "{reason}");
        // The checksum itself not 4-byte aligned (a 3-byte section and no padding).
        let short_pad = raw(1, 1, 1, &[(*b"AAAA", t1, 3)], &[0; 3]);
        assert!(malformed_reason(Container::parse(&short_pad)).contains("must be at 28"));
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn duplicate_and_unprintable_tags_are_malformed() {
        let t = table_end(2);
        let duplicate = raw(1, 1, 2, &[(*b"AAAA", t, 4), (*b"AAAA", t + 4, 4)], &[0; 8]);
        let reason = malformed_reason(Container::parse(&duplicate));
        assert!(reason.contains("`AAAA` appears twice"), "{reason}");
        for tag in [*b"AA A", *b"AA\0A", [b'A', b'A', b'A', 0xC3]] {
            let blob = raw(1, 1, 1, &[(tag, table_end(1), 0)], &[]);
            assert!(malformed_reason(Container::parse(&blob)).contains("printable ASCII"));
        }
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn a_missing_section_names_the_tag_and_the_ones_present() {
        let bytes = sample();
        let c = Container::parse(&bytes).unwrap();
        match c.section(b"TREE") {
            Err(Error::Malformed { reason }) => {
                assert!(reason.contains("`TREE`") && reason.contains("`HEAD`, `EMPT`, `DATA`"), "{reason}")
            }
            other => panic!("{other:?}"),
        }
        assert!(c.section_reader(b"TREE").is_err());
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn reader_decodes_little_endian_values() {
        let mut w = Writer::new();
        w.put_u8(0xFE).put_u16(0x1234).put_u32(0xDEAD_BEEF).put_i32(-2).put_u64(0x0102_0304_0506_0708).put_f32(1.5);
        w.put_bytes(b"xyz");
        w.put_count(3, "n", 3).unwrap();
        w.put_f32_slice(&[0.25, -1.0, f32::MAX]).put_u16_slice(&[1, 0xFFFF]).put_u32_slice(&[7, u32::MAX]);
        let bytes = w.into_bytes();
        assert_eq!(&bytes[..7], &[0xFE, 0x34, 0x12, 0xEF, 0xBE, 0xAD, 0xDE]);
        assert_eq!(&bytes[7..11], &[0xFE, 0xFF, 0xFF, 0xFF]);
        assert_eq!(&bytes[19..23], &[0x00, 0x00, 0xC0, 0x3F]); // 1.5f32

        let mut r = Reader::new(&bytes);
        assert_eq!(r.u8("a").unwrap(), 0xFE);
        assert_eq!(r.u16("b").unwrap(), 0x1234);
        assert_eq!(r.u32("c").unwrap(), 0xDEAD_BEEF);
        assert_eq!(r.i32("d").unwrap(), -2);
        assert_eq!(r.u64("e").unwrap(), 0x0102_0304_0506_0708);
        assert_eq!(r.finite_f32("f").unwrap(), 1.5);
        assert_eq!(r.bytes(3, "g").unwrap(), b"xyz");
        let n = r.count("n", 3).unwrap();
        assert_eq!(r.finite_f32_vec(n, "h", 3).unwrap(), vec![0.25, -1.0, f32::MAX]);
        assert_eq!(r.u16_vec(2, "i", 2).unwrap(), vec![1, 0xFFFF]);
        assert_eq!(r.position(), bytes.len() - 8);
        assert_eq!(r.u32_vec(2, "j", 2).unwrap(), vec![7, u32::MAX]);
        assert!(r.is_empty());
        r.finish().unwrap();
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn reader_short_data_is_truncated_and_leaves_the_position() {
        let mut r = Reader::new(&[1, 2, 3]);
        assert_eq!(
            r.u32("weight").unwrap_err(),
            Error::Truncated { what: "weight", offset: 0, needed: 4, available: 3 }
        );
        assert_eq!(r.u16("a").unwrap(), 0x0201);
        assert_eq!(r.u16("b").unwrap_err(), Error::Truncated { what: "b", offset: 2, needed: 2, available: 1 });
        assert_eq!(r.bytes(2, "c").unwrap_err(), Error::Truncated { what: "c", offset: 2, needed: 2, available: 1 });
        assert_eq!(
            r.bytes(usize::MAX, "d").unwrap_err(),
            Error::Truncated { what: "d", offset: 2, needed: usize::MAX, available: 1 }
        );
        assert_eq!(r.u64("e").unwrap_err(), Error::Truncated { what: "e", offset: 2, needed: 8, available: 1 });
        assert_eq!(r.remaining(), 1);
        assert_eq!(
            r.clone().finish().unwrap_err(),
            Error::Malformed { reason: "1 unread bytes at offset 2 at the end of a section".to_string() }
        );
        assert_eq!(r.u8("f").unwrap(), 3);
        assert_eq!(r.u8("g").unwrap_err(), Error::Truncated { what: "g", offset: 3, needed: 1, available: 0 });
        r.finish().unwrap();
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn reader_vectors_check_the_limit_then_the_length() {
        let data = [0u8; 16];
        let mut r = Reader::new(&data);
        // Above the limit: refused even though the bytes are there.
        assert_eq!(
            r.f32_vec(4, "weights", 3).unwrap_err(),
            Error::LimitExceeded { what: "weights", value: 4, limit: 3 }
        );
        // A count no allocation could hold is refused by the limit, and with no limit by the
        // length; allocating first would abort or panic with a capacity overflow here.
        assert_eq!(
            r.f32_vec(usize::MAX, "weights", 1000).unwrap_err(),
            Error::LimitExceeded { what: "weights", value: usize::MAX as u64, limit: 1000 }
        );
        for count in [usize::MAX, usize::MAX / 4, usize::MAX / 2 + 1, 5] {
            assert!(matches!(
                r.f32_vec(count, "w", usize::MAX),
                Err(Error::Truncated { what: "w", available: 16, .. })
            ));
            assert!(matches!(
                r.u32_vec(count, "w", usize::MAX),
                Err(Error::Truncated { what: "w", available: 16, .. })
            ));
        }
        assert!(matches!(r.u16_vec(9, "w", usize::MAX), Err(Error::Truncated { needed: 18, available: 16, .. })));
        assert_eq!(r.position(), 0);
        assert_eq!(r.u16_vec(8, "w", 8).unwrap().len(), 8);
        assert_eq!(r.u32_vec(0, "w", 0).unwrap(), Vec::<u32>::new());
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn reader_counts_are_capped() {
        let bytes = Writer::new().put_u32(65).put_u32(64).as_bytes().to_vec();
        let mut r = Reader::new(&bytes);
        assert_eq!(r.count("trees", 64).unwrap_err(), Error::LimitExceeded { what: "trees", value: 65, limit: 64 });
        assert_eq!(r.position(), 0);
        r.u32("skip").unwrap();
        assert_eq!(r.count("trees", 64).unwrap(), 64);

        let mut w = Writer::new();
        assert_eq!(
            w.put_count(65, "trees", 64).unwrap_err(),
            Error::LimitExceeded { what: "trees", value: 65, limit: 64 }
        );
        assert!(w.is_empty());
        #[cfg(target_pointer_width = "64")]
        assert!(matches!(
            w.put_count(1 << 32, "trees", usize::MAX),
            Err(Error::LimitExceeded { limit: 0xFFFF_FFFF, .. })
        ));
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn finite_reads_reject_nan_and_infinities() {
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let bytes = Writer::new().put_f32(1.0).put_f32(bad).as_bytes().to_vec();
            let mut r = Reader::new(&bytes);
            let reason = match r.finite_f32_vec(2, "bias", 2) {
                Err(Error::Malformed { reason }) => reason,
                other => panic!("{other:?}"),
            };
            assert!(reason.starts_with("bias[1] at offset 4 is"), "{reason}");
            assert_eq!(r.position(), 0);
            assert_eq!(r.finite_f32("x").unwrap(), 1.0);
            assert!(matches!(r.finite_f32("x"), Err(Error::Malformed { .. })));
            assert_eq!(r.position(), 4);
            // The unchecked read passes the bits through.
            assert_eq!(r.f32("x").unwrap().to_bits(), bad.to_bits());
        }
        let bytes = Writer::new().put_f32(f32::NAN).as_bytes().to_vec();
        assert!(Reader::new(&bytes).f32_vec(1, "x", 1).unwrap()[0].is_nan());
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn section_readers_report_offsets_in_the_blob() {
        let bytes = sample();
        let c = Container::parse(&bytes).unwrap();
        let mut r = c.section_reader(b"DATA").unwrap();
        assert_eq!(r.u32("x").unwrap(), u32::from_le_bytes([10, 11, 12, 13]));
        assert_eq!(r.u64("y").unwrap_err(), Error::Truncated { what: "y", offset: 60, needed: 8, available: 4 });
        let reason = match c.section_reader(b"HEAD").unwrap().finish() {
            Err(Error::Malformed { reason }) => reason,
            other => panic!("{other:?}"),
        };
        assert_eq!(reason, "5 unread bytes at offset 48 at the end of a section");
        c.section_reader(b"EMPT").unwrap().finish().unwrap();
    }

    #[cfg_attr(not(target_arch = "wasm32"), test)]
    #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test)]
    fn container_writer_rejects_what_the_loader_would() {
        let mut w = sample_writer();
        let before = w.clone();
        let reason = |result: Result<()>| match result {
            Err(Error::Malformed { reason }) => reason,
            other => panic!("expected Malformed, got {other:?}"),
        };
        assert!(reason(w.add_section(b"HEAD", vec![9])).contains("`HEAD` is already used"));
        assert!(reason(w.add_section(b"a b ", vec![])).contains("printable ASCII"));
        assert_eq!(w, before);

        let mut many = ContainerWriter::new(ModelKind::Cascades);
        for i in 0..MAX_SECTIONS {
            let tag = format!("S{i:03}");
            many.add_section(tag.as_bytes().try_into().unwrap(), vec![i as u8]).unwrap();
        }
        assert_eq!(
            many.add_section(b"LAST", vec![]).unwrap_err(),
            Error::LimitExceeded { what: "section count", value: 65, limit: 64 }
        );
        let bytes = many.to_bytes();
        assert_eq!(Container::parse(&bytes).unwrap().sections().len(), MAX_SECTIONS);

        // The size cap counts the header, table, padding and checksum.
        let mut big = ContainerWriter::new(ModelKind::Cascades);
        let fits = MAX_BLOB_BYTES - MIN_BLOB_BYTES - SECTION_ENTRY_BYTES;
        assert_eq!(
            big.add_section(b"HUGE", vec![0; fits + 1]).unwrap_err(),
            Error::LimitExceeded {
                what: "model blob bytes",
                value: MAX_BLOB_BYTES as u64 + 4,
                limit: MAX_BLOB_BYTES as u64
            }
        );
        big.add_section(b"HUGE", vec![0; fits]).unwrap();
        let bytes = big.to_bytes();
        assert_eq!(bytes.len(), MAX_BLOB_BYTES);
        assert_eq!(Container::parse(&bytes).unwrap().section(b"HUGE").unwrap().len(), fits);
        assert!(matches!(big.add_section(b"MORE", vec![]), Err(Error::LimitExceeded { what: "model blob bytes", .. })));
    }
}

#[cfg(all(test, not(target_arch = "wasm32")))]
mod proptests {
    use super::*;
    use proptest::collection::vec;
    use proptest::prelude::*;

    fn tag() -> impl Strategy<Value = [u8; 4]> {
        proptest::array::uniform4(b'!'..=b'~')
    }

    /// Up to 12 sections with unique tags and payloads of 0..70 bytes.
    fn sections() -> impl Strategy<Value = Vec<([u8; 4], Vec<u8>)>> {
        vec((tag(), vec(any::<u8>(), 0..70)), 0..12).prop_map(|mut s| {
            let mut seen = std::collections::HashSet::new();
            s.retain(|(t, _)| seen.insert(*t));
            s
        })
    }

    fn kind() -> impl Strategy<Value = ModelKind> {
        prop::sample::select(ModelKind::ALL.to_vec())
    }

    fn write(kind: ModelKind, sections: &[([u8; 4], Vec<u8>)]) -> Vec<u8> {
        let mut w = ContainerWriter::new(kind);
        for (t, b) in sections {
            w.add_section(t, b.clone()).unwrap();
        }
        w.to_bytes()
    }

    /// Appends the CRC of `body`, so that the structure checks run.
    fn with_crc(mut body: Vec<u8>) -> Vec<u8> {
        let crc = crc32(&body);
        body.extend_from_slice(&crc.to_le_bytes());
        body
    }

    /// An accepted blob is in canonical form: writing its sections back gives the same bytes.
    fn assert_canonical(bytes: &[u8]) -> std::result::Result<(), TestCaseError> {
        if let Ok(c) = Container::parse(bytes) {
            let again: Vec<([u8; 4], Vec<u8>)> = c.sections().map(|(t, b)| (t, b.to_vec())).collect();
            prop_assert_eq!(write(c.kind(), &again), bytes.to_vec());
        }
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

        #[test]
        fn random_bytes_never_panic(bytes in vec(any::<u8>(), 0..300)) {
            assert_canonical(&bytes)?;
        }

        #[test]
        fn random_headers_and_tables_with_a_valid_crc_never_panic(
            version in prop_oneof![Just(1u16), any::<u16>()],
            kind in prop_oneof![1u16..=3, any::<u16>()],
            count in prop_oneof![0u32..6, any::<u32>()],
            entries in vec(
                (
                    prop_oneof![tag(), any::<[u8; 4]>()],
                    0u32..160,
                    prop_oneof![0u32..40, any::<u32>()],
                ),
                0..6,
            ),
            payload in vec(prop_oneof![Just(0u8), any::<u8>()], 0..100),
        ) {
            let mut body = Vec::new();
            body.extend_from_slice(&MAGIC);
            body.extend_from_slice(&version.to_le_bytes());
            body.extend_from_slice(&kind.to_le_bytes());
            body.extend_from_slice(&count.to_le_bytes());
            for (t, o, l) in &entries {
                body.extend_from_slice(t);
                body.extend_from_slice(&o.to_le_bytes());
                body.extend_from_slice(&l.to_le_bytes());
            }
            body.extend_from_slice(&payload);
            assert_canonical(&with_crc(body))?;
        }

        #[test]
        fn random_section_sets_round_trip(kind in kind(), sections in sections()) {
            let bytes = write(kind, &sections);
            let c = Container::parse(&bytes).unwrap();
            prop_assert_eq!(c.kind(), kind);
            prop_assert_eq!(c.version(), FORMAT_VERSION);
            let parsed: Vec<([u8; 4], Vec<u8>)> =
                c.sections().map(|(t, b)| (t, b.to_vec())).collect();
            prop_assert_eq!(&parsed, &sections);
            for (t, b) in &sections {
                prop_assert_eq!(c.section(t).unwrap(), &b[..]);
            }
            prop_assert_eq!(bytes.len() % SECTION_ALIGN, 0);
        }

        #[test]
        fn mutated_blobs_with_a_fixed_crc_are_rejected_or_canonical(
            kind in kind(),
            sections in sections(),
            edits in vec((any::<prop::sample::Index>(), any::<u8>()), 1..4),
        ) {
            let bytes = write(kind, &sections);
            let mut body = bytes[..bytes.len() - CHECKSUM_BYTES].to_vec();
            for (at, value) in &edits {
                let i = at.index(body.len());
                body[i] = *value;
            }
            assert_canonical(&with_crc(body))?;
        }

        #[test]
        fn corrupting_a_valid_blob_is_always_detected(
            kind in kind(),
            sections in sections(),
            at in any::<prop::sample::Index>(),
            mask in 1u8..=255,
        ) {
            let mut bytes = write(kind, &sections);
            let i = at.index(bytes.len());
            bytes[i] ^= mask;
            prop_assert!(Container::parse(&bytes).is_err());
        }

        #[test]
        fn writer_and_reader_mirror_each_other(
            a in any::<u8>(), b in any::<u16>(), c in any::<u32>(), d in any::<i32>(),
            e in any::<u64>(), f in any::<f32>(),
            floats in vec(any::<f32>(), 0..20), shorts in vec(any::<u16>(), 0..20),
        ) {
            let mut w = Writer::new();
            w.put_u8(a).put_u16(b).put_u32(c).put_i32(d).put_u64(e).put_f32(f);
            w.put_count(floats.len(), "floats", 20).unwrap();
            w.put_f32_slice(&floats).put_u16_slice(&shorts);
            let bytes = w.into_bytes();
            let mut r = Reader::new(&bytes);
            prop_assert_eq!(r.u8("a").unwrap(), a);
            prop_assert_eq!(r.u16("b").unwrap(), b);
            prop_assert_eq!(r.u32("c").unwrap(), c);
            prop_assert_eq!(r.i32("d").unwrap(), d);
            prop_assert_eq!(r.u64("e").unwrap(), e);
            prop_assert_eq!(r.f32("f").unwrap().to_bits(), f.to_bits());
            let n = r.count("floats", 20).unwrap();
            let read = r.f32_vec(n, "floats", 20).unwrap();
            let read: Vec<u32> = read.iter().map(|v| v.to_bits()).collect();
            let written: Vec<u32> = floats.iter().map(|v| v.to_bits()).collect();
            prop_assert_eq!(read, written);
            prop_assert_eq!(r.u16_vec(shorts.len(), "shorts", 20).unwrap(), shorts);
            prop_assert!(r.finish().is_ok());
        }
    }
}
