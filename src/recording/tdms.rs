//! NI TDMS (LabVIEW, DAQmx loggers, VeriStand): groups of channels with
//! properties, raw data in segments.
//!
//! Layout (NI, "TDMS File Format Internal Structure"): the file is a run of
//! segments, each a 28-byte lead-in (`TDSm`, a table-of-contents mask, the
//! version, the byte length of the rest of the segment and of its metadata,
//! both counted from the end of the lead-in), metadata (objects `/`,
//! `/'group'`, `/'group'/'channel'` with a raw-data index and properties)
//! and raw data: chunks, each holding every active channel's values in
//! object order, channel after channel or interleaved value by value. A
//! segment without metadata, or whose objects say "same as previous",
//! reuses the previous segment's object list and indexes; without the
//! new-object-list flag its objects update or extend that list. The
//! big-endian flag applies to everything after the table-of-contents mask.
//!
//! What is read: numeric channels (i8..i64, u8..u64, f32, f64; 64-bit
//! integers beyond 2^53 round to the nearest f64) of one group (`--group`,
//! needed when several groups hold channels); the rate from each channel's
//! `wf_increment` (s), which must agree within
//! [`super::RATE_AGREEMENT_TOLERANCE`]; the unit from `unit_string`; NI
//! scaling (`NI_Number_Of_Scales`, `NI_Scale[i]_Scale_Type` `Linear`, with
//! input-source chains) looked up on the channel, then its group, then the
//! file, as nptdms does, unless `NI_Scaling_Status` is `scaled`.
//! String, boolean, timestamp and complex channels are skipped and listed
//! in the metadata. DAQmx raw data, incomplete final segments (next-segment
//! offset all ones) and a raw-data block that is not a whole number of
//! chunks are refused with the byte offset: never a partial read.
//!
//! Hand-written: the `tdms` crate (0.3) reads only from a path (no stdin or
//! gzip bytes), `unwrap`s lengths taken from the file (a lying file
//! panics), has no NI scaling and reports no byte offsets; nothing else on
//! crates.io reads TDMS. Test vectors: nptdms writes and reads them
//! (fixtures/formats/make.py).

use super::{check_rate, rates_agree, Decoded, ImportOptions, Imported, RecordingError};
use std::collections::HashMap;
use std::path::Path;

const FORMAT: &str = "TDMS";
/// Segment tag of a data file (`TDSh` starts a `.tdms_index` file).
const TAG: &[u8; 4] = b"TDSm";
const INDEX_TAG: &[u8; 4] = b"TDSh";
/// Lead-in: tag 4, ToC 4, version 4, next-segment offset 8, raw offset 8.
const LEAD_IN_BYTES: usize = 28;
/// Table-of-contents bits (NI spec, "Lead In").
const TOC_META_DATA: u32 = 1 << 1;
const TOC_NEW_OBJ_LIST: u32 = 1 << 2;
const TOC_RAW_DATA: u32 = 1 << 3;
const TOC_INTERLEAVED: u32 = 1 << 5;
const TOC_BIG_ENDIAN: u32 = 1 << 6;
const TOC_DAQMX_RAW_DATA: u32 = 1 << 7;
/// Versions 4712 (TDMS 1.0) and 4713 (2.0) share this layout.
const VERSIONS: [u32; 2] = [4712, 4713];
/// Next-segment offset of a segment the writer never finished.
const INCOMPLETE_SEGMENT: u64 = u64::MAX;
/// Raw-data index words with a meaning of their own.
const NO_RAW_DATA: u32 = 0xFFFF_FFFF;
const SAME_AS_PREVIOUS: u32 = 0;
/// DAQmx format-changing and digital-line scaler indexes.
const DAQMX_INDEXES: [u32; 2] = [0x0000_1269, 0x0000_126A];
/// Raw-data index lengths (including the length word): fixed-size types,
/// and strings (which add the total byte size).
const INDEX_FIXED_BYTES: u32 = 20;
const INDEX_STRING_BYTES: u32 = 28;
/// Input source meaning "the raw data" in an NI_Scale chain.
const RAW_INPUT_SOURCE: f64 = 4_294_967_295.0;

/// True for the `TDSm` (or index-file `TDSh`) tag.
pub(crate) fn looks_like_tdms(bytes: &[u8]) -> bool {
    bytes.starts_with(TAG) || bytes.starts_with(INDEX_TAG)
}

fn err(path: &Path, offset: usize, message: String) -> RecordingError {
    RecordingError::Binary {
        path: path.to_path_buf(),
        format: FORMAT,
        offset: offset as u64,
        message,
    }
}

/// TDMS data types (codes from the NI spec, `tdsDataType`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum DataType {
    Void,
    I8,
    I16,
    I32,
    I64,
    U8,
    U16,
    U32,
    U64,
    F32,
    F64,
    String,
    Bool,
    Timestamp,
    ComplexF32,
    ComplexF64,
}

impl DataType {
    fn from_code(code: u32) -> Option<Self> {
        Some(match code {
            0 => DataType::Void,
            1 => DataType::I8,
            2 => DataType::I16,
            3 => DataType::I32,
            4 => DataType::I64,
            5 => DataType::U8,
            6 => DataType::U16,
            7 => DataType::U32,
            8 => DataType::U64,
            // 0x19/0x1A: float with unit, stored as a plain float.
            9 | 0x19 => DataType::F32,
            10 | 0x1A => DataType::F64,
            0x20 => DataType::String,
            0x21 => DataType::Bool,
            0x44 => DataType::Timestamp,
            0x08_000C => DataType::ComplexF32,
            0x10_000D => DataType::ComplexF64,
            _ => return None,
        })
    }

    /// Bytes per value; `None` for strings (variable size).
    fn size(self) -> Option<usize> {
        Some(match self {
            DataType::Void => 0,
            DataType::I8 | DataType::U8 | DataType::Bool => 1,
            DataType::I16 | DataType::U16 => 2,
            DataType::I32 | DataType::U32 | DataType::F32 => 4,
            DataType::I64 | DataType::U64 | DataType::F64 | DataType::ComplexF32 => 8,
            DataType::Timestamp | DataType::ComplexF64 => 16,
            DataType::String => return None,
        })
    }

    fn is_numeric(self) -> bool {
        !matches!(
            self,
            DataType::Void
                | DataType::String
                | DataType::Bool
                | DataType::Timestamp
                | DataType::ComplexF32
                | DataType::ComplexF64
        )
    }

    fn name(self) -> &'static str {
        match self {
            DataType::Void => "void",
            DataType::I8 => "i8",
            DataType::I16 => "i16",
            DataType::I32 => "i32",
            DataType::I64 => "i64",
            DataType::U8 => "u8",
            DataType::U16 => "u16",
            DataType::U32 => "u32",
            DataType::U64 => "u64",
            DataType::F32 => "f32",
            DataType::F64 => "f64",
            DataType::String => "string",
            DataType::Bool => "boolean",
            DataType::Timestamp => "timestamp",
            DataType::ComplexF32 => "complex f32",
            DataType::ComplexF64 => "complex f64",
        }
    }

    /// Decodes one numeric value (`b` holds exactly `size()` bytes).
    #[inline]
    fn decode(self, b: &[u8], big: bool) -> f64 {
        macro_rules! num {
            ($t:ty) => {{
                let a = b.try_into().expect("caller slices size() bytes");
                (if big {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }) as f64
            }};
        }
        match self {
            DataType::I8 => b[0] as i8 as f64,
            DataType::U8 => b[0] as f64,
            DataType::I16 => num!(i16),
            DataType::U16 => num!(u16),
            DataType::I32 => num!(i32),
            DataType::U32 => num!(u32),
            DataType::I64 => num!(i64),
            DataType::U64 => num!(u64),
            DataType::F32 => num!(f32),
            DataType::F64 => num!(f64),
            _ => f64::NAN,
        }
    }
}

/// A property value: numbers as f64, strings, anything else by type name.
#[derive(Debug, Clone)]
enum Prop {
    Num(f64),
    Str(String),
    Other(&'static str),
}

impl Prop {
    fn display(&self) -> String {
        match self {
            Prop::Num(v) => v.to_string(),
            Prop::Str(s) => s.clone(),
            Prop::Other(t) => format!("<{t}>"),
        }
    }
}

/// A raw-data index: values per chunk of one object.
#[derive(Debug, Clone, Copy)]
struct RawIndex {
    dtype: DataType,
    count: u64,
    /// Bytes per chunk (strings: the declared total size).
    bytes: u64,
}

/// A bounds-checked reader over one segment's metadata.
struct Cursor<'a> {
    bytes: &'a [u8],
    pos: usize,
    end: usize,
    big: bool,
    path: &'a Path,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], RecordingError> {
        if self.end - self.pos < n {
            return Err(err(
                self.path,
                self.pos,
                format!(
                    "truncated metadata: expected {n} bytes of {what}, the segment's metadata ends at byte {}",
                    self.end
                ),
            ));
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn u32(&mut self, what: &str) -> Result<u32, RecordingError> {
        let a = self.take(4, what)?.try_into().expect("4 bytes");
        Ok(if self.big {
            u32::from_be_bytes(a)
        } else {
            u32::from_le_bytes(a)
        })
    }

    fn u64(&mut self, what: &str) -> Result<u64, RecordingError> {
        let a = self.take(8, what)?.try_into().expect("8 bytes");
        Ok(if self.big {
            u64::from_be_bytes(a)
        } else {
            u64::from_le_bytes(a)
        })
    }

    fn string(&mut self, what: &str) -> Result<String, RecordingError> {
        let at = self.pos;
        let n = self.u32(what)? as usize;
        let b = self.take(n, what)?;
        String::from_utf8(b.to_vec())
            .map_err(|_| err(self.path, at, format!("{what} is not valid UTF-8")))
    }

    fn property(&mut self) -> Result<(String, Prop), RecordingError> {
        let name = self.string("a property name")?;
        let at = self.pos;
        let code = self.u32("a property type")?;
        let dtype = DataType::from_code(code).ok_or_else(|| {
            err(
                self.path,
                at,
                format!(
                    "property {name:?} has unknown data type 0x{code:X}: expected a TDMS type code"
                ),
            )
        })?;
        let value = match dtype {
            DataType::String => Prop::Str(self.string("a property value")?),
            t if t.is_numeric() => {
                let size = t.size().expect("numeric types have a size");
                let b = self.take(size, "a property value")?;
                Prop::Num(t.decode(b, self.big))
            }
            t => {
                let size = t.size().expect("non-string types have a size");
                self.take(size, "a property value")?;
                Prop::Other(t.name())
            }
        };
        Ok((name, value))
    }
}

/// Splits an object path into its quoted components: `/` is the file,
/// `/'g'` a group, `/'g'/'c'` a channel (a quote inside a name is doubled).
fn split_object_path(s: &str) -> Option<Vec<String>> {
    let mut parts = Vec::new();
    if s == "/" {
        return Some(parts);
    }
    let mut chars = s.chars().peekable();
    while let Some(c) = chars.next() {
        if c != '/' || chars.next() != Some('\'') {
            return None;
        }
        let mut name = String::new();
        loop {
            match chars.next()? {
                '\'' if chars.peek() == Some(&'\'') => {
                    chars.next();
                    name.push('\'');
                }
                '\'' => break,
                ch => name.push(ch),
            }
        }
        parts.push(name);
    }
    (parts.len() <= 2).then_some(parts)
}

/// Everything known about one object so far.
#[derive(Debug, Default)]
struct Object {
    props: Vec<(String, Prop)>,
    index: Option<RawIndex>,
    /// Decoded values (channels of numeric type).
    values: Vec<f64>,
    /// Data type of the channel's raw data, once seen.
    dtype: Option<DataType>,
}

impl Object {
    fn prop(&self, name: &str) -> Option<&Prop> {
        self.props
            .iter()
            .rev()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v)
    }

    fn num(&self, name: &str) -> Option<f64> {
        match self.prop(name) {
            Some(Prop::Num(v)) => Some(*v),
            _ => None,
        }
    }

    fn set_prop(&mut self, name: String, value: Prop) {
        match self.props.iter_mut().find(|(k, _)| *k == name) {
            Some(slot) => slot.1 = value,
            None => self.props.push((name, value)),
        }
    }
}

/// The objects of a file by path, in order of first appearance.
#[derive(Default)]
struct Objects {
    order: Vec<String>,
    by_path: HashMap<String, Object>,
}

impl Objects {
    fn get_mut(&mut self, path: &str) -> &mut Object {
        if !self.by_path.contains_key(path) {
            self.order.push(path.to_string());
        }
        self.by_path.entry(path.to_string()).or_default()
    }
}

/// Reads a TDMS file from memory.
///
/// # Errors
/// [`RecordingError::Binary`] with the byte offset for a truncated or
/// inconsistent segment, an unknown data type or object path;
/// [`RecordingError::Unsupported`] for DAQmx raw data, non-linear scaling
/// or a `.tdms_index` file; [`RecordingError::UnknownGroup`] when the group
/// is ambiguous or absent; the errors of the common checks (rate, channels).
pub fn read_bytes(
    path: &Path,
    bytes: &[u8],
    options: &ImportOptions,
) -> Result<Imported, RecordingError> {
    if bytes.starts_with(INDEX_TAG) {
        return Err(RecordingError::Unsupported {
            path: path.to_path_buf(),
            format: "a TDMS index file (.tdms_index)",
            advice: "it holds no samples; read the .tdms file beside it".into(),
        });
    }
    let mut objects = Objects::default();
    // Paths of the objects with raw data in the current segment, in order.
    let mut active: Vec<String> = Vec::new();
    let mut segments = 0usize;
    let mut any_interleaved = false;
    let mut pos = 0usize;
    while pos < bytes.len() {
        let remaining = bytes.len() - pos;
        if remaining < LEAD_IN_BYTES {
            return Err(err(
                path,
                pos,
                format!("truncated segment lead-in: {remaining} bytes, expected {LEAD_IN_BYTES}"),
            ));
        }
        let lead = &bytes[pos..pos + LEAD_IN_BYTES];
        if &lead[..4] != TAG {
            return Err(err(
                path,
                pos,
                format!(
                    "expected a segment tag \"TDSm\", found {:?}",
                    String::from_utf8_lossy(&lead[..4])
                ),
            ));
        }
        let toc = u32::from_le_bytes(lead[4..8].try_into().expect("4 bytes"));
        let big = toc & TOC_BIG_ENDIAN != 0;
        let mut cur = Cursor {
            bytes,
            pos: pos + 8,
            end: pos + LEAD_IN_BYTES,
            big,
            path,
        };
        let version = cur.u32("the version")?;
        let next_offset = cur.u64("the next-segment offset")?;
        let raw_offset = cur.u64("the raw-data offset")?;
        if !VERSIONS.contains(&version) {
            return Err(err(
                path,
                pos + 8,
                format!("segment version {version}: expected 4712 or 4713"),
            ));
        }
        let body = pos + LEAD_IN_BYTES;
        if next_offset == INCOMPLETE_SEGMENT {
            return Err(err(
                path,
                pos + 12,
                "the segment is incomplete (next-segment offset is all ones: the writer stopped before finishing it); expected a closed file".into(),
            ));
        }
        let available = (bytes.len() - body) as u64;
        if next_offset > available {
            return Err(err(
                path,
                pos + 12,
                format!("the segment declares {next_offset} bytes after its lead-in, but {available} remain: truncated file or wrong length"),
            ));
        }
        if raw_offset > next_offset {
            return Err(err(
                path,
                pos + 20,
                format!(
                    "raw-data offset {raw_offset} lies beyond the segment's {next_offset} bytes"
                ),
            ));
        }
        let seg_end = body + next_offset as usize;
        let raw_start = body + raw_offset as usize;
        if toc & TOC_META_DATA != 0 {
            if toc & TOC_NEW_OBJ_LIST != 0 {
                active.clear();
            }
            let mut cur = Cursor {
                bytes,
                pos: body,
                end: raw_start,
                big,
                path,
            };
            read_metadata(&mut cur, &mut objects, &mut active)?;
        }
        if toc & TOC_RAW_DATA != 0 && raw_start < seg_end {
            if toc & TOC_DAQMX_RAW_DATA != 0 {
                return Err(RecordingError::Unsupported {
                    path: path.to_path_buf(),
                    format: "TDMS with DAQmx raw data",
                    advice: format!("segment at byte {pos} holds DAQmx raw data; export the channels as scaled data (e.g. with nptdms or DIAdem) first"),
                });
            }
            let interleaved = toc & TOC_INTERLEAVED != 0;
            any_interleaved |= interleaved;
            read_raw(
                path,
                &bytes[raw_start..seg_end],
                raw_start,
                big,
                interleaved,
                &active,
                &mut objects,
            )?;
        }
        segments += 1;
        pos = seg_end;
    }
    finish(path, objects, segments, any_interleaved, options)
}

/// Reads one segment's object list into `objects` and `active`.
fn read_metadata(
    cur: &mut Cursor<'_>,
    objects: &mut Objects,
    active: &mut Vec<String>,
) -> Result<(), RecordingError> {
    let count = cur.u32("the object count")?;
    for _ in 0..count {
        let at = cur.pos;
        let obj_path = cur.string("an object path")?;
        if split_object_path(&obj_path).is_none() {
            return Err(err(
                cur.path,
                at,
                format!("object path {obj_path:?}: expected /, /'group' or /'group'/'channel'"),
            ));
        }
        let index_at = cur.pos;
        let word = cur.u32("a raw-data index")?;
        let index = match word {
            NO_RAW_DATA => None,
            SAME_AS_PREVIOUS => {
                let prev = objects.by_path.get(&obj_path).and_then(|o| o.index);
                Some(prev.ok_or_else(|| {
                    err(
                        cur.path,
                        index_at,
                        format!("object {obj_path}: raw-data index \"same as previous\" but no earlier segment gave one"),
                    )
                })?)
            }
            w if DAQMX_INDEXES.contains(&w) => {
                return Err(RecordingError::Unsupported {
                    path: cur.path.to_path_buf(),
                    format: "TDMS with DAQmx raw data",
                    advice: format!("object {obj_path} (byte {index_at}) holds DAQmx raw data; export the channels as scaled data (e.g. with nptdms or DIAdem) first"),
                });
            }
            len => Some(read_index(cur, &obj_path, index_at, len)?),
        };
        let obj = objects.get_mut(&obj_path);
        match index {
            Some(ix) => {
                if obj.dtype.is_some_and(|t| t != ix.dtype) {
                    return Err(err(
                        cur.path,
                        index_at,
                        format!(
                            "channel {obj_path} changes data type from {} to {}: expected one type per channel",
                            obj.dtype.map_or("", DataType::name),
                            ix.dtype.name()
                        ),
                    ));
                }
                obj.index = Some(ix);
                obj.dtype = Some(ix.dtype);
                if !active.contains(&obj_path) {
                    active.push(obj_path.clone());
                }
            }
            None => {
                // No data in this segment: keep its place, drop its index.
                if active.contains(&obj_path) {
                    obj.index = None;
                }
            }
        }
        let props = cur.u32("a property count")?;
        for _ in 0..props {
            let (name, value) = cur.property()?;
            objects.get_mut(&obj_path).set_prop(name, value);
        }
    }
    Ok(())
}

/// Reads a raw-data index whose length word `len` was at `at`.
fn read_index(
    cur: &mut Cursor<'_>,
    obj_path: &str,
    at: usize,
    len: u32,
) -> Result<RawIndex, RecordingError> {
    let type_at = cur.pos;
    let code = cur.u32("a raw-data type")?;
    let dtype = DataType::from_code(code).ok_or_else(|| {
        err(
            cur.path,
            type_at,
            format!(
                "channel {obj_path} has unknown data type 0x{code:X}: expected a TDMS type code"
            ),
        )
    })?;
    let expected_len = if dtype == DataType::String {
        INDEX_STRING_BYTES
    } else {
        INDEX_FIXED_BYTES
    };
    if len != expected_len {
        return Err(err(
            cur.path,
            at,
            format!("channel {obj_path}: raw-data index length {len}, expected {expected_len} for {} data", dtype.name()),
        ));
    }
    let dim_at = cur.pos;
    let dimension = cur.u32("the array dimension")?;
    if dimension != 1 {
        return Err(err(
            cur.path,
            dim_at,
            format!("channel {obj_path}: array dimension {dimension}, expected 1"),
        ));
    }
    let count = cur.u64("the value count")?;
    let bytes = match dtype.size() {
        Some(size) => count.checked_mul(size as u64),
        None => Some(cur.u64("the string data size")?),
    }
    .ok_or_else(|| {
        err(
            cur.path,
            dim_at + 4,
            format!("channel {obj_path}: {count} values overflow the byte count"),
        )
    })?;
    Ok(RawIndex {
        dtype,
        count,
        bytes,
    })
}

/// Decodes one segment's raw data (`raw` starts at file byte `start`).
fn read_raw(
    path: &Path,
    raw: &[u8],
    start: usize,
    big: bool,
    interleaved: bool,
    active: &[String],
    objects: &mut Objects,
) -> Result<(), RecordingError> {
    let entries: Vec<(&String, RawIndex)> = active
        .iter()
        .filter_map(|p| {
            objects.by_path[p]
                .index
                .filter(|ix| ix.count > 0)
                .map(|ix| (p, ix))
        })
        .collect();
    let chunk_bytes = entries
        .iter()
        .try_fold(0u64, |acc, (_, ix)| acc.checked_add(ix.bytes))
        .filter(|&b| b > 0)
        .ok_or_else(|| {
            err(
                path,
                start,
                format!("{} bytes of raw data but the channel indexes declare no (or overflowing) chunk size", raw.len()),
            )
        })?;
    let raw_len = raw.len() as u64;
    if !raw_len.is_multiple_of(chunk_bytes) {
        return Err(err(
            path,
            start,
            format!("raw data of {raw_len} bytes is not a whole number of chunks of {chunk_bytes} bytes (as the channel indexes declare): truncated data or wrong lengths"),
        ));
    }
    let chunks = (raw_len / chunk_bytes) as usize;
    if interleaved {
        let count = entries[0].1.count;
        if let Some((p, ix)) = entries
            .iter()
            .find(|(_, ix)| ix.count != count || ix.dtype.size().is_none())
        {
            return Err(err(
                path,
                start,
                format!("interleaved data: channel {p} has {} {} values per chunk, expected {count} fixed-size values like {}", ix.count, ix.dtype.name(), entries[0].0),
            ));
        }
        let sizes: Vec<usize> = entries
            .iter()
            .map(|(_, ix)| ix.dtype.size().expect("checked fixed size"))
            .collect();
        let stride: usize = sizes.iter().sum();
        let rows = chunks * count as usize;
        let mut offset = 0usize;
        for (k, (p, ix)) in entries.iter().enumerate() {
            let obj = objects.by_path.get_mut(*p).expect("active objects exist");
            if ix.dtype.is_numeric() {
                obj.values.reserve(rows);
                let size = sizes[k];
                obj.values.extend(
                    raw.chunks_exact(stride)
                        .map(|row| ix.dtype.decode(&row[offset..offset + size], big)),
                );
            }
            offset += sizes[k];
        }
    } else {
        for (p, ix) in &entries {
            if ix.dtype.is_numeric() {
                let obj = objects.by_path.get_mut(*p).expect("active objects exist");
                obj.values.reserve(ix.count as usize * chunks);
            }
        }
        let mut at = 0usize;
        for _ in 0..chunks {
            for (p, ix) in &entries {
                let n = ix.bytes as usize;
                let block = &raw[at..at + n];
                let obj = objects.by_path.get_mut(*p).expect("active objects exist");
                if ix.dtype.is_numeric() {
                    let size = ix.dtype.size().expect("numeric types have a size");
                    obj.values
                        .extend(block.chunks_exact(size).map(|b| ix.dtype.decode(b, big)));
                }
                at += n;
            }
        }
    }
    Ok(())
}

/// The scaled samples of a channel: NI_Scale from the channel, else its
/// group, else the file (as nptdms looks them up).
fn scaled(
    path: &Path,
    chan_path: &str,
    values: Vec<f64>,
    owners: [Option<&Object>; 3],
) -> Result<Vec<f64>, RecordingError> {
    let Some(owner) = owners
        .into_iter()
        .flatten()
        .find(|o| o.num("NI_Number_Of_Scales").is_some_and(|n| n > 0.0))
    else {
        return Ok(values);
    };
    if matches!(owner.prop("NI_Scaling_Status"), Some(Prop::Str(s)) if s == "scaled") {
        return Ok(values);
    }
    let n = owner.num("NI_Number_Of_Scales").expect("found above") as usize;
    // (slope, intercept, input source) per scale, applied from the last.
    let mut scales = Vec::with_capacity(n);
    for i in 0..n {
        let kind = match owner.prop(&format!("NI_Scale[{i}]_Scale_Type")) {
            Some(Prop::Str(s)) => s.clone(),
            _ => "(missing)".into(),
        };
        if kind != "Linear" {
            return Err(RecordingError::Unsupported {
                path: path.to_path_buf(),
                format: "TDMS NI scaling other than Linear",
                advice: format!("channel {chan_path}: NI_Scale[{i}] is {kind}; save scaled data (NI_Scaling_Status \"scaled\") or export with nptdms"),
            });
        }
        let get = |name: &str| {
            owner
                .num(&format!("NI_Scale[{i}]_Linear_{name}"))
                .ok_or_else(|| RecordingError::Unsupported {
                    path: path.to_path_buf(),
                    format: "TDMS NI scaling",
                    advice: format!(
                        "channel {chan_path}: NI_Scale[{i}] is Linear but has no numeric {name}"
                    ),
                })
        };
        let source = owner
            .num(&format!("NI_Scale[{i}]_Linear_Input_Source"))
            .unwrap_or(RAW_INPUT_SOURCE);
        scales.push((get("Slope")?, get("Y_Intercept")?, source));
    }
    // Follow the chain from the final scale back to the raw data.
    let mut chain = Vec::new();
    let mut i = n - 1;
    loop {
        chain.push(i);
        let source = scales[i].2;
        if source == RAW_INPUT_SOURCE {
            break;
        }
        match (source >= 0.0 && source.fract() == 0.0 && (source as usize) < n)
            .then_some(source as usize)
        {
            Some(j) if chain.len() <= n => i = j,
            _ => {
                return Err(RecordingError::Unsupported {
                    path: path.to_path_buf(),
                    format: "TDMS NI scaling",
                    advice: format!("channel {chan_path}: NI_Scale[{i}] input source {source} is neither raw data nor another scale (or forms a loop)"),
                })
            }
        }
    }
    let mut values = values;
    for &i in chain.iter().rev() {
        let (slope, intercept, _) = scales[i];
        for v in &mut values {
            *v = *v * slope + intercept;
        }
    }
    Ok(values)
}

fn finish(
    path: &Path,
    mut objects: Objects,
    segments: usize,
    interleaved: bool,
    options: &ImportOptions,
) -> Result<Imported, RecordingError> {
    // Groups that hold channels with raw data, in file order.
    let mut groups: Vec<String> = Vec::new();
    let mut channels: Vec<(String, String, String)> = Vec::new(); // (object path, group, name)
    for p in &objects.order {
        if let Some(parts) = split_object_path(p) {
            if parts.len() == 2 && objects.by_path[p].dtype.is_some() {
                if !groups.contains(&parts[0]) {
                    groups.push(parts[0].clone());
                }
                channels.push((p.clone(), parts[0].clone(), parts[1].clone()));
            }
        }
    }
    let group = match &options.group {
        Some(g) => groups
            .iter()
            .find(|x| *x == g)
            .or_else(|| groups.iter().find(|x| x.eq_ignore_ascii_case(g)))
            .cloned()
            .ok_or_else(|| RecordingError::UnknownGroup {
                path: path.to_path_buf(),
                requested: Some(g.clone()),
                available: groups.clone(),
            })?,
        None if groups.len() == 1 => groups[0].clone(),
        None => {
            return Err(RecordingError::UnknownGroup {
                path: path.to_path_buf(),
                requested: None,
                available: groups,
            })
        }
    };
    let group_path = format!("/'{}'", group.replace('\'', "''"));
    let mut metadata = vec![("tdms group".to_string(), group.clone())];
    for owner in ["/", group_path.as_str()] {
        if let Some(o) = objects.by_path.get(owner) {
            for (k, v) in &o.props {
                metadata.push((k.clone(), v.display()));
            }
        }
    }
    let (mut names, mut units, mut data) = (Vec::new(), Vec::new(), Vec::new());
    let mut file_rate: Option<(f64, String)> = None;
    for (p, _, name) in channels.iter().filter(|c| c.1 == group) {
        let dtype = objects.by_path[p].dtype.expect("channels have a type");
        if !dtype.is_numeric() {
            metadata.push((
                "skipped channel".into(),
                format!("{name} ({})", dtype.name()),
            ));
            continue;
        }
        let values = std::mem::take(&mut objects.by_path.get_mut(p).expect("listed").values);
        let chan = &objects.by_path[p];
        let values = scaled(
            path,
            p,
            values,
            [
                Some(chan),
                objects.by_path.get(&group_path),
                objects.by_path.get("/"),
            ],
        )?;
        if let Some(inc) = chan.num("wf_increment") {
            let origin = format!("TDMS wf_increment of channel {name}");
            let rate = check_rate(path, 1.0 / inc, &origin)?;
            match &file_rate {
                Some((r, o)) if !rates_agree(*r, rate) => {
                    return Err(RecordingError::SampleRateConflict {
                        path: path.to_path_buf(),
                        a_hz: *r,
                        a_origin: o.clone(),
                        b_hz: rate,
                        b_origin: origin,
                    })
                }
                Some(_) => {}
                None => file_rate = Some((rate, origin)),
            }
        }
        units.push(match chan.prop("unit_string") {
            Some(Prop::Str(s)) if !s.trim().is_empty() => Some(s.trim().to_string()),
            _ => None,
        });
        names.push(name.clone());
        data.push(values);
    }
    let format = format!(
        "TDMS (group {group}, {} channel(s), {segments} segment(s){}{})",
        names.len(),
        if interleaved { ", interleaved" } else { "" },
        match &file_rate {
            Some((_, o)) => format!(", rate from {o}"),
            None => String::new(),
        }
    );
    super::finish_decoded(
        path,
        Decoded {
            names,
            units,
            data,
            file_rate,
            metadata,
            format,
        },
        options,
        FORMAT,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn object_paths_split_with_doubled_quotes() {
        assert_eq!(split_object_path("/"), Some(vec![]));
        assert_eq!(split_object_path("/'g'"), Some(vec!["g".to_string()]));
        assert_eq!(
            split_object_path("/'it''s'/'c/1'"),
            Some(vec!["it's".to_string(), "c/1".to_string()])
        );
        assert_eq!(split_object_path("/g"), None);
        assert_eq!(split_object_path("/'g"), None);
        assert_eq!(split_object_path("/'a'/'b'/'c'"), None);
    }

    #[test]
    fn decode_both_byte_orders() {
        assert_eq!(DataType::I16.decode(&[0xFE, 0xFF], false), -2.0);
        assert_eq!(DataType::I16.decode(&[0xFF, 0xFE], true), -2.0);
        assert_eq!(DataType::F64.decode(&1.5f64.to_be_bytes(), true), 1.5);
        assert_eq!(DataType::U8.decode(&[200], false), 200.0);
    }
}
