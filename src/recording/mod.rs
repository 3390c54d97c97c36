//! Recordings: one type for every source (CSV/text exports, WAV, MAT,
//! LVM, UFF 58, TDMS).
//!
//! Importers live in [`csv`] (delimited text, optionally gzip-compressed;
//! plain files streamed), [`wav`] (PCM and float WAV through hound),
//! [`mat`], [`lvm`], [`uff`] and [`tdms`]. All produce a [`Recording`]: a
//! sample rate, named channels of equal length, and where the data came
//! from. After any importer, `window` cuts `--start`/`--duration` and
//! [`units`] applies `--scale`, `--unit` and the conversion of physical
//! units to SI, so every format behaves alike.
//!
//! # Sample-rate precedence (documented decision)
//! 1. `--sample-rate` ([`ImportOptions::sample_rate_hz`]) wins. If the file
//!    has a time column whose rate differs by more than
//!    [`RATE_AGREEMENT_TOLERANCE`] this is an error (the flag contradicts the
//!    data); a differing preamble rate is overridden and a `note` entry is
//!    appended to [`Recording::metadata`].
//! 2. Else a time column (CSV), whose intervals must be positive and within
//!    [`RATE_AGREEMENT_TOLERANCE`] of their median (the rate is 1 / mean interval); a preamble rate that
//!    disagrees with it is an error.
//! 3. Else a sampling-rate line in the preamble (CSV) or the WAV header.
//! 4. Else [`RecordingError::MissingSampleRate`].
//!
//! # Channel names without a header (documented decision)
//! Headerless CSV and WAV channels are named `x`, `y`, `z` when there are
//! exactly three (the triaxial accelerometer case), else `ch1`..`chN`.
//! WAV files written by [`write_path`] carry the real names and units in a
//! `gfmd` chunk and read back with them.

pub mod csv;
pub mod lvm;
pub mod mat;
mod meta;
pub mod sidecar;
pub mod tdms;
mod text;
pub mod uff;
pub mod units;
pub mod wav;
mod window;

use serde::Serialize;
use std::path::{Path, PathBuf};

pub use meta::parse_rate_entry;

/// Relative tolerance (dimensionless, 1 %) for sample intervals in a time
/// column around their mean, and for agreement of two stated sample rates.
/// Source: issue 2 ("reject non-monotonic or jittery time, above 1 %").
pub const RATE_AGREEMENT_TOLERANCE: f64 = 0.01;

/// One channel of a recording.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Channel {
    /// Channel name as the file calls it ("x", "a1", ...).
    pub name: String,
    /// Physical unit when the file says ("m/s^2", "g", "mV"), else `None`.
    pub unit: Option<String>,
    /// Samples, in `unit`.
    pub samples: Vec<f64>,
}

/// A multichannel recording sampled uniformly.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Recording {
    /// Sampling rate, Hz.
    pub sample_rate_hz: f64,
    /// Channels, all of the same length.
    pub channels: Vec<Channel>,
    /// Where the data came from (file path, or "simulated: ...").
    pub source: String,
    /// Key/value metadata read from a file preamble, in file order.
    pub metadata: Vec<(String, String)>,
}

impl Recording {
    /// Number of samples per channel.
    pub fn len_samples(&self) -> usize {
        self.channels.first().map_or(0, |c| c.samples.len())
    }

    /// Duration, s.
    pub fn duration_s(&self) -> f64 {
        self.len_samples() as f64 / self.sample_rate_hz
    }

    /// Channel by name.
    pub fn channel(&self, name: &str) -> Option<&Channel> {
        self.channels.iter().find(|c| c.name == name)
    }
}

/// Options for importing a recording (CLI flags map onto these).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ImportOptions {
    /// Sampling rate, Hz, for files that do not carry one (required then).
    pub sample_rate_hz: Option<f64>,
    /// Channels to keep, by name or 0-based index, in the order given.
    pub channels: Vec<String>,
    /// WAV only: physical value of digital full scale (default 1.0).
    pub wav_full_scale: Option<f64>,
    /// MAT only: the variable holding the samples (`--var`); needed when
    /// the file holds more than one numeric array.
    pub var: Option<String>,
    /// TDMS only: the group whose channels are read (`--group`); needed
    /// when more than one group holds channels.
    pub group: Option<String>,
    /// Factor every sample is multiplied by (`--scale`: a sensor
    /// sensitivity or calibration), before the SI conversion; see [`units`].
    pub scale: Option<f64>,
    /// Unit of channels the file gives none (`--unit`); with `scale`, the
    /// unit of the scaled values for every channel. See [`units`].
    pub unit: Option<String>,
    /// Start of the window to read, s from the first sample (`--start`).
    pub start_s: Option<f64>,
    /// Length of the window to read, s (`--duration`); to the end if absent.
    pub duration_s: Option<f64>,
}

/// Where the sample rate of an imported recording came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RateSource {
    /// [`ImportOptions::sample_rate_hz`] (`--sample-rate`).
    Flag,
    /// The mean interval of a CSV time column.
    TimeColumn,
    /// A sampling-rate line in the CSV preamble.
    Preamble,
    /// The WAV `fmt` chunk (or the exact rate in gearfault's `gfmd` chunk).
    WavHeader,
    /// The metadata of a binary or structured format: a MAT scalar such as
    /// `fs`, LVM `Delta_X`, UFF 58 abscissa spacing, TDMS `wf_increment`.
    FormatHeader,
}

impl std::fmt::Display for RateSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            RateSource::Flag => "--sample-rate",
            RateSource::TimeColumn => "time column",
            RateSource::Preamble => "preamble",
            RateSource::WavHeader => "WAV header",
            RateSource::FormatHeader => "format header",
        })
    }
}

/// A recording with a description of how it was read (for `gearfault info`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Imported {
    /// The recording.
    pub recording: Recording,
    /// Human-readable format, e.g. "CSV (comma-delimited, header, gzip)".
    pub format: String,
    /// Where [`Recording::sample_rate_hz`] came from.
    pub rate_source: RateSource,
}

/// Errors importing or exporting a recording. Every variant names the file;
/// `line` is the 1-based physical line in the (decompressed) file, `column`
/// is 1-based, `sample`/`frame` are 0-based.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: not valid gzip data: {message}", path.display())]
    Gzip { path: PathBuf, message: String },
    #[error("{}: the file is empty (expected a CSV/text table or a WAV file)", path.display())]
    Empty { path: PathBuf },
    #[error("{}: unknown format: the extension is not one gearfault reads (.csv .txt .tsv .dat, optionally .gz; .wav .mat .lvm .uff .unv .tdms) and the content is none of text, WAV, MAT, LVM, UFF or TDMS", path.display())]
    UnknownFormat { path: PathBuf },
    #[error("{}: no data rows{}: expected at least one row of numbers", path.display(), match last_line { Some(l) => format!(" after line {l}"), None => String::new() })]
    NoData {
        path: PathBuf,
        last_line: Option<usize>,
    },
    #[error("{}: line {line}: expected {expected} fields (as in line {first_line}), found {found}", path.display())]
    RaggedRow {
        path: PathBuf,
        line: usize,
        expected: usize,
        found: usize,
        first_line: usize,
    },
    #[error("{}: line {line}, column {column} ({name}): expected a number, found {found:?}", path.display())]
    NotANumber {
        path: PathBuf,
        line: usize,
        column: usize,
        name: String,
        found: String,
    },
    #[error("{}: line {line}, column {column} ({name}): expected a finite number, found {found:?}", path.display())]
    NotFinite {
        path: PathBuf,
        line: usize,
        column: usize,
        name: String,
        found: String,
    },
    #[error("{}: line {line}: time {found_s} s does not increase (previous row: {previous_s} s); expected strictly increasing time", path.display())]
    TimeNotMonotonic {
        path: PathBuf,
        line: usize,
        previous_s: f64,
        found_s: f64,
    },
    #[error("{}: line {line}: sample interval {interval_s} s deviates {deviation_percent:.3} % from the median interval {median_interval_s} s; expected uniform sampling within 1 %", path.display())]
    TimeJitter {
        path: PathBuf,
        line: usize,
        interval_s: f64,
        median_interval_s: f64,
        deviation_percent: f64,
    },
    #[error("{}: the sample rate is unknown ({reason}); expected --sample-rate HZ", path.display())]
    MissingSampleRate { path: PathBuf, reason: String },
    #[error("{}: invalid sample rate {found} from {origin}: expected a finite rate above 0 Hz", path.display())]
    InvalidSampleRate {
        path: PathBuf,
        found: String,
        origin: String,
    },
    #[error("{}: sample rates disagree by more than 1 %: {a_hz} Hz from {a_origin} vs {b_hz} Hz from {b_origin}", path.display())]
    SampleRateConflict {
        path: PathBuf,
        a_hz: f64,
        a_origin: String,
        b_hz: f64,
        b_origin: String,
    },
    #[error("{}: no channel {requested:?}: expected a name or 0-based index of {}", path.display(), available.join(", "))]
    UnknownChannel {
        path: PathBuf,
        requested: String,
        available: Vec<String>,
    },
    #[error("{}: no data channels (only a time column)", path.display())]
    NoChannels { path: PathBuf },
    #[error("{}: invalid --scale {found}: expected a finite, non-zero factor", path.display())]
    InvalidScale { path: PathBuf, found: f64 },
    #[error("{}: corrupt or unsupported WAV: {message}", path.display())]
    WavFormat { path: PathBuf, message: String },
    #[error("{}: truncated or corrupt WAV data at sample frame {frame} (channel {channel}) of {frames} declared in the header: {message}", path.display())]
    WavData {
        path: PathBuf,
        frame: u64,
        channel: u16,
        frames: u64,
        message: String,
    },
    #[error("{}: cannot write: {message}", path.display())]
    Unwritable { path: PathBuf, message: String },
    #[error("{}: channel {channel}, sample {sample}: expected a finite number, found {found}", path.display())]
    NonFiniteSample {
        path: PathBuf,
        channel: String,
        sample: usize,
        found: f64,
    },
    #[error("{}: byte {offset}: {message}", path.display())]
    Encoding {
        path: PathBuf,
        offset: u64,
        message: String,
    },
    /// A binary format (MAT, TDMS, UFF 58b) that is corrupt at `offset`.
    #[error("{}: {format}: byte {offset}: {message}", path.display())]
    Binary {
        path: PathBuf,
        format: &'static str,
        offset: u64,
        message: String,
    },
    /// A text format (LVM, UFF 58) that is wrong at a 1-based line.
    #[error("{}: {format}: line {line}: {message}", path.display())]
    TextFormat {
        path: PathBuf,
        format: &'static str,
        line: usize,
        message: String,
    },
    /// `--start`/`--duration` invalid or outside the recording.
    #[error("{}: {message}", path.display())]
    InvalidWindow { path: PathBuf, message: String },
    /// A TDMS group that is absent, or none given when several hold channels.
    #[error("{}: {}: expected --group with one of {}", path.display(), match requested { Some(g) => format!("no group {g:?}"), None => format!("{} groups hold channels", available.len()) }, available.join(", "))]
    UnknownGroup {
        path: PathBuf,
        requested: Option<String>,
        available: Vec<String>,
    },
    /// A recognised format gearfault does not read, with how to convert it.
    #[error("{}: {format} is not supported: {advice}", path.display())]
    Unsupported {
        path: PathBuf,
        format: &'static str,
        advice: String,
    },
}

/// The file kinds [`read_path`] knows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Text,
    Wav,
    Mat,
    Lvm,
    Uff,
    Tdms,
}

/// Chooses the importer from the extension (after stripping `.gz`).
fn kind_from_extension(path: &Path) -> (Option<Kind>, bool) {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    let (stem, gz) = match name.strip_suffix(".gz") {
        Some(s) => (s.to_string(), true),
        None => (name, false),
    };
    let ext = stem.rsplit_once('.').map(|(_, e)| e.to_string());
    let kind = match ext.as_deref() {
        Some("csv" | "txt" | "tsv" | "dat") => Some(Kind::Text),
        Some("wav" | "wave") => Some(Kind::Wav),
        Some("mat") => Some(Kind::Mat),
        Some("lvm") => Some(Kind::Lvm),
        Some("uff" | "unv") => Some(Kind::Uff),
        Some("tdms" | "tdms_index") => Some(Kind::Tdms),
        _ => None,
    };
    (kind, gz)
}

const GZIP_MAGIC: [u8; 2] = [0x1f, 0x8b];

fn gunzip(path: &Path, bytes: &[u8]) -> Result<Vec<u8>, RecordingError> {
    use std::io::Read;
    let mut out = Vec::with_capacity(bytes.len().saturating_mul(3));
    flate2::read::MultiGzDecoder::new(bytes)
        .read_to_end(&mut out)
        .map_err(|e| RecordingError::Gzip {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
    Ok(out)
}

/// The path that means standard input.
pub const STDIN_PATH: &str = "-";
/// How standard input is named in errors and [`Recording::source`]; it has
/// no extension, so the format is sniffed from the content.
pub const STDIN_NAME: &str = "<stdin>";

/// Reads a recording, choosing the importer by extension
/// (`.csv`, `.txt`, `.tsv`, `.dat`, optionally `.gz`; `.wav`). Unknown
/// extensions (and standard input, path `-`) are sniffed: gzip magic,
/// `RIFF`/`WAVE`, a UTF-16 BOM or mostly printable text.
///
/// # Errors
/// [`RecordingError`] naming the file, the line or sample, and what was expected.
pub fn read_path(path: &Path, options: &ImportOptions) -> Result<Recording, RecordingError> {
    import_path(path, options).map(|i| i.recording)
}

/// Like [`read_path`], also saying which format was read and where the
/// sample rate came from.
///
/// # Errors
/// As [`read_path`].
pub fn import_path(path: &Path, options: &ImportOptions) -> Result<Imported, RecordingError> {
    if path == Path::new(STDIN_PATH) {
        use std::io::Read;
        let name = Path::new(STDIN_NAME);
        let mut raw = Vec::new();
        std::io::stdin()
            .lock()
            .read_to_end(&mut raw)
            .map_err(|source| RecordingError::Io {
                path: name.to_path_buf(),
                source,
            })?;
        return import_bytes(name, &raw, options);
    }
    let io = |source| RecordingError::Io {
        path: path.to_path_buf(),
        source,
    };
    if let (Some(Kind::Text), false) = kind_from_extension(path) {
        // Plain text streams: the head is parsed for the layout, the rest
        // read block by block (memory: the decoded samples kept + a block).
        use std::io::Read;
        units::check_scale(path, options)?;
        let mut file = std::fs::File::open(path).map_err(io)?;
        let total_len = file.metadata().map_err(io)?.len();
        let mut head = Vec::with_capacity(STREAM_HEAD_BYTES);
        (&mut file)
            .take(STREAM_HEAD_BYTES as u64)
            .read_to_end(&mut head)
            .map_err(io)?;
        let cut = if head.len() < STREAM_HEAD_BYTES {
            head.len()
        } else {
            memchr::memrchr(b'\n', &head).map_or(0, |i| i + 1)
        };
        let plain = !head.starts_with(&GZIP_MAGIC) && !lvm::looks_like_lvm(&head);
        if plain && cut > 0 && csv::streamable(&head[..cut]) {
            let mut reader = std::io::Read::chain(&head[cut..], &mut file);
            let mut imported = csv::read_stream(
                path,
                &head[..cut],
                csv::Stream {
                    reader: &mut reader,
                    total_len,
                },
                options,
            )?;
            units::apply(path, &mut imported, options)?;
            return Ok(imported);
        }
        file.read_to_end(&mut head).map_err(io)?;
        return import_bytes(path, &head, options);
    }
    let raw = std::fs::read(path).map_err(io)?;
    import_bytes(path, &raw, options)
}

/// Bytes of a text file read before streaming the rest: enough for any
/// preamble and header seen in exports (a few KiB), so a longer one falls
/// back to reading the file whole.
const STREAM_HEAD_BYTES: usize = 1 << 20;

/// Imports a recording from bytes already in memory; `path` names it in
/// errors and chooses the importer by extension as [`read_path`] does.
///
/// # Errors
/// As [`read_path`].
pub fn import_bytes(
    path: &Path,
    raw: &[u8],
    options: &ImportOptions,
) -> Result<Imported, RecordingError> {
    if raw.is_empty() {
        return Err(RecordingError::Empty {
            path: path.to_path_buf(),
        });
    }
    units::check_scale(path, options)?;
    let (kind, gz_ext) = kind_from_extension(path);
    let gz = gz_ext || raw.starts_with(&GZIP_MAGIC);
    let decompressed;
    let bytes: &[u8] = if gz {
        decompressed = gunzip(path, raw)?;
        &decompressed
    } else {
        raw
    };
    let kind = match kind {
        Some(k) => k,
        None if wav::looks_like_wav(bytes) => Kind::Wav,
        None if mat::looks_like_mat(bytes) => Kind::Mat,
        None if lvm::looks_like_lvm(bytes) => Kind::Lvm,
        None if uff::looks_like_uff(bytes) => Kind::Uff,
        None if tdms::looks_like_tdms(bytes) => Kind::Tdms,
        None if text::is_utf16(bytes) => Kind::Text,
        None if meta::looks_like_text(bytes) => Kind::Text,
        None => {
            return Err(RecordingError::UnknownFormat {
                path: path.to_path_buf(),
            })
        }
    };
    let mut imported = match kind {
        // LVM saved as .txt/.csv is still LVM.
        Kind::Text if lvm::looks_like_lvm(bytes) => lvm::read_bytes(path, bytes, options),
        // The CSV reader applies the window itself (while parsing if it can).
        Kind::Text => {
            let mut imported = csv::read_bytes(path, bytes, options, gz)?;
            units::apply(path, &mut imported, options)?;
            return Ok(imported);
        }
        Kind::Wav => wav::read_bytes(path, bytes, options),
        Kind::Mat => mat::read_bytes(path, bytes, options),
        Kind::Lvm => lvm::read_bytes(path, bytes, options),
        Kind::Uff => uff::read_bytes(path, bytes, options),
        Kind::Tdms => tdms::read_bytes(path, bytes, options),
    }?;
    window::apply(path, &mut imported, options.start_s, options.duration_s)?;
    units::apply(path, &mut imported, options)?;
    Ok(imported)
}

/// Checks a sample rate is finite and positive.
fn check_rate(path: &Path, rate_hz: f64, origin: &str) -> Result<f64, RecordingError> {
    if rate_hz.is_finite() && rate_hz > 0.0 {
        Ok(rate_hz)
    } else {
        Err(RecordingError::InvalidSampleRate {
            path: path.to_path_buf(),
            found: format!("{rate_hz} Hz"),
            origin: origin.to_string(),
        })
    }
}

fn rates_agree(a_hz: f64, b_hz: f64) -> bool {
    (a_hz - b_hz).abs() <= RATE_AGREEMENT_TOLERANCE * a_hz.abs().max(b_hz.abs())
}

/// Resolves channel selectors (name first, then 0-based index) into indices
/// of `names`, in the order given; all channels when `selectors` is empty.
fn select_channels(
    path: &Path,
    names: &[String],
    selectors: &[String],
) -> Result<Vec<usize>, RecordingError> {
    if selectors.is_empty() {
        return Ok((0..names.len()).collect());
    }
    selectors
        .iter()
        .map(|sel| {
            let s = sel.trim();
            names
                .iter()
                .position(|n| n == s)
                .or_else(|| names.iter().position(|n| n.eq_ignore_ascii_case(s)))
                .or_else(|| s.parse::<usize>().ok().filter(|&i| i < names.len()))
                .ok_or_else(|| RecordingError::UnknownChannel {
                    path: path.to_path_buf(),
                    requested: sel.clone(),
                    available: names.to_vec(),
                })
        })
        .collect()
}

/// Builds an [`Imported`] from the columns a structured reader decoded:
/// resolves the rate (`--sample-rate` wins over `file_rate`, with a note
/// when they differ), applies the channel selection, and checks samples
/// are finite and channels of equal length (`location` names a channel and
/// sample in errors, e.g. "dataset 3").
pub(crate) struct Decoded {
    pub names: Vec<String>,
    pub units: Vec<Option<String>>,
    pub data: Vec<Vec<f64>>,
    /// Rate, Hz, and where in the file it was found.
    pub file_rate: Option<(f64, String)>,
    pub metadata: Vec<(String, String)>,
    pub format: String,
}

pub(crate) fn finish_decoded(
    path: &Path,
    decoded: Decoded,
    options: &ImportOptions,
    format_name: &'static str,
) -> Result<Imported, RecordingError> {
    let Decoded {
        names,
        units,
        mut data,
        file_rate,
        mut metadata,
        format,
    } = decoded;
    if data.is_empty() {
        return Err(RecordingError::NoChannels {
            path: path.to_path_buf(),
        });
    }
    let n = data[0].len();
    for (k, d) in data.iter().enumerate() {
        if d.len() != n {
            return Err(RecordingError::Binary {
                path: path.to_path_buf(),
                format: format_name,
                offset: 0,
                message: format!(
                    "channel {} has {} samples, channel {} has {n}: expected channels of equal length",
                    names[k],
                    d.len(),
                    names[0]
                ),
            });
        }
        if let Some(i) = d.iter().position(|v| !v.is_finite()) {
            return Err(RecordingError::NonFiniteSample {
                path: path.to_path_buf(),
                channel: names[k].clone(),
                sample: i,
                found: d[i],
            });
        }
    }
    if n == 0 {
        return Err(RecordingError::NoData {
            path: path.to_path_buf(),
            last_line: None,
        });
    }
    let (sample_rate_hz, rate_source) = match (options.sample_rate_hz, &file_rate) {
        (Some(flag), file) => {
            let flag = check_rate(path, flag, "--sample-rate")?;
            if let Some((r, origin)) = file {
                if *r != flag {
                    metadata.push((
                        "note".into(),
                        format!("sample rate {flag} Hz from --sample-rate overrides {r} Hz from {origin}"),
                    ));
                }
            }
            (flag, RateSource::Flag)
        }
        (None, Some((r, origin))) => (check_rate(path, *r, origin)?, RateSource::FormatHeader),
        (None, None) => {
            return Err(RecordingError::MissingSampleRate {
                path: path.to_path_buf(),
                reason: format!("the {format_name} file states none"),
            })
        }
    };
    let selected = select_channels(path, &names, &options.channels)?;
    let mut uses = vec![0usize; names.len()];
    for &k in &selected {
        uses[k] += 1;
    }
    let channels = selected
        .iter()
        .map(|&k| {
            uses[k] -= 1;
            Channel {
                name: names[k].clone(),
                unit: units[k].clone(),
                samples: if uses[k] == 0 {
                    std::mem::take(&mut data[k])
                } else {
                    data[k].clone()
                },
            }
        })
        .collect();
    Ok(Imported {
        recording: Recording {
            sample_rate_hz,
            channels,
            source: path.display().to_string(),
            metadata,
        },
        format,
        rate_source,
    })
}

/// Default channel names when the file has none: `x, y, z` for three
/// channels, else `ch1..chN`.
fn default_names(count: usize) -> Vec<String> {
    if count == 3 {
        vec!["x".into(), "y".into(), "z".into()]
    } else {
        (1..=count).map(|i| format!("ch{i}")).collect()
    }
}

/// Writes a recording atomically, CSV or WAV by extension, in a form
/// [`read_path`] reads back unchanged (when its units are SI or not
/// recognised: a channel in `g` reads back in m/s^2, see [`units`]).
///
/// * `.csv`, `.txt`, `.tsv`, `.dat` (optionally `.gz`): a `# key: value`
///   preamble starting with `sample_rate_hz`, then the other metadata (rate
///   keys skipped), a header, a units row when any unit is known, and the
///   samples in Rust's shortest round-trip notation, so f64 values read back
///   bit-identically (including `-0`). `.tsv` is tab-delimited, the others
///   comma-delimited.
/// * `.wav`: 32-bit IEEE float (f64 samples are rounded to f32; exact for
///   f32 data), integer sample rate in the header plus a `gfmd` chunk with
///   the exact rate, channel names, units and metadata.
///
/// # Errors
/// [`crate::Error::Recording`] with [`RecordingError::Unwritable`] for an
/// unknown extension, non-finite samples, channels of unequal length or a
/// rate WAV cannot hold; [`crate::Error::Output`] when the file cannot be
/// written.
pub fn write_path(path: &Path, recording: &Recording) -> Result<(), crate::Error> {
    let unwritable = |message: String| RecordingError::Unwritable {
        path: path.to_path_buf(),
        message,
    };
    let n = recording.len_samples();
    if let Some(c) = recording.channels.iter().find(|c| c.samples.len() != n) {
        return Err(unwritable(format!(
            "channel {} has {} samples, expected {n} like the first channel",
            c.name,
            c.samples.len()
        ))
        .into());
    }
    for c in &recording.channels {
        if let Some(i) = c.samples.iter().position(|v| !v.is_finite()) {
            return Err(unwritable(format!(
                "channel {} sample {i} is {}: expected finite samples",
                c.name, c.samples[i]
            ))
            .into());
        }
    }
    if !(recording.sample_rate_hz.is_finite() && recording.sample_rate_hz > 0.0) {
        return Err(unwritable(format!(
            "sample rate {} Hz: expected a finite rate above 0",
            recording.sample_rate_hz
        ))
        .into());
    }
    match kind_from_extension(path) {
        (Some(Kind::Text), gz) => {
            let lower = path.to_string_lossy().to_ascii_lowercase();
            let delimiter = if lower.ends_with(".tsv") || lower.ends_with(".tsv.gz") {
                b'\t'
            } else {
                b','
            };
            let text = csv::to_bytes(recording, delimiter);
            crate::output::write_atomically(path, |w| {
                if gz {
                    let mut enc = flate2::write::GzEncoder::new(w, flate2::Compression::default());
                    std::io::Write::write_all(&mut enc, &text)?;
                    enc.finish()?;
                    Ok(())
                } else {
                    w.write_all(&text)
                }
            })
        }
        (Some(Kind::Wav), false) => {
            let bytes = wav::to_bytes(recording).map_err(unwritable)?;
            crate::output::write_atomically(path, |w| w.write_all(&bytes))
        }
        _ => Err(unwritable(
            "unknown extension: expected .csv, .txt, .tsv, .dat (optionally .gz) or .wav".into(),
        )
        .into()),
    }
}

/// Writes a recording as gearfault's commands output it: `.csv`, `.txt`,
/// `.dat` as a plain comma-delimited table (a `time_s` column, then one
/// `name [unit]` column per channel; see [`crate::output::write_csv_table`])
/// with the rate, units and metadata in a JSON file beside it; `.wav`,
/// `.tsv` and compressed text as [`write_path`] does (WAV: 32-bit float).
///
/// The table reads back through [`read_path`] with the rate from its time
/// column (1 / mean interval: exact to a few ulp, not bit-identical for
/// every rate; [`write_path`] keeps a `#` preamble for that).
///
/// # Errors
/// As [`write_path`].
pub fn write_output(path: &Path, recording: &Recording) -> Result<(), crate::Error> {
    let tsv = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("tsv"));
    match kind_from_extension(path) {
        (Some(Kind::Text), false) if !tsv => {
            let n = recording.len_samples();
            let unwritable = |message: String| RecordingError::Unwritable {
                path: path.to_path_buf(),
                message,
            };
            if let Some(c) = recording.channels.iter().find(|c| c.samples.len() != n) {
                return Err(unwritable(format!(
                    "channel {} has {} samples, expected {n} like the first channel",
                    c.name,
                    c.samples.len()
                ))
                .into());
            }
            let fs = recording.sample_rate_hz;
            if !(fs.is_finite() && fs > 0.0) {
                return Err(unwritable(format!(
                    "sample rate {fs} Hz: expected a finite rate above 0"
                ))
                .into());
            }
            let mut columns = vec![crate::output::ColumnMeta {
                name: "time_s".into(),
                unit: None,
            }];
            columns.extend(
                recording
                    .channels
                    .iter()
                    .map(|c| crate::output::ColumnMeta {
                        name: c.name.clone(),
                        unit: c.unit.clone(),
                    }),
            );
            let meta = crate::output::OutputMeta {
                schema: crate::output::OUTPUT_META_SCHEMA,
                file: path
                    .file_name()
                    .map(|f| f.to_string_lossy().into_owned())
                    .unwrap_or_default(),
                kind: "recording".into(),
                sample_rate_hz: Some(fs),
                freq_step_hz: None,
                rows: n,
                columns,
                source: recording.source.clone(),
                metadata: recording.metadata.clone(),
            };
            let data: Vec<&[f64]> = recording
                .channels
                .iter()
                .map(|c| c.samples.as_slice())
                .collect();
            crate::output::write_csv_table(path, &|k| k as f64 / fs, &data, &meta)
        }
        _ => write_path(path, recording),
    }
}

impl Recording {
    /// Channel names with their units, `x [m/s^2]`, for report headers.
    pub fn channel_labels(&self) -> Vec<String> {
        self.channels
            .iter()
            .map(|c| match &c.unit {
                Some(u) => format!("{} [{u}]", c.name),
                None => c.name.clone(),
            })
            .collect()
    }
}
