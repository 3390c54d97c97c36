//! Delimited text (CSV, TSV, acquisition-unit exports) import and export.
//!
//! # Layout read
//! ```text
//! # Sample rate: 12.8 kHz        <- preamble: `key: value`, `key = value`,
//! Operator = J. Smith            <-   `key,value` or `# comment` lines
//! time,x [g],y,z                 <- header (optional), units in brackets
//! s,,g,g                         <- units row (optional)
//! 0.0,0.1,0.2,0.3                <- data
//! ```
//! The first row whose cells are all numbers (under one of the delimiters
//! tab, `;`, `,` or whitespace, the one giving most cells) starts the data
//! and fixes the delimiter. The non-comment text line just before it is the
//! header when it has as many cells and none is a number; a second such line
//! directly before that makes the first the header and the second a units
//! row when every cell looks like a unit. Everything earlier is preamble.
//! Decimal commas are accepted when the delimiter is not a comma. A UTF-8
//! BOM, CRLF line ends, blank lines, `#` comment lines and one trailing
//! `,`/`;` per line (`1,2,3,`) are tolerated. The time column is not a
//! channel: channel index 0 is the first column after it.
//!
//! Known ambiguity: with N columns, a preamble line of N comma-separated
//! words directly above a headerless table is taken as the header; prefix
//! preamble lines with `#` or use `key: value` to avoid it.
//!
//! # Why a hand-written parser
//! The `csv` crate does not detect delimiters, handle whitespace runs,
//! decimal commas, preambles or physical line numbers, and its record
//! iteration costs a copy per row. The data loop here is a single pass over
//! the bytes with `memchr` and one float parse per cell, no allocation per
//! row (see `benches/import.rs`).

use super::{
    check_rate, default_names, meta, rates_agree, select_channels, Channel, ImportOptions,
    Imported, RateSource, Recording, RecordingError,
};
use std::fmt::Write as _;
use std::path::Path;

/// Cell delimiter of a text table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delimiter {
    /// `\t`.
    Tab,
    /// `;`.
    Semicolon,
    /// `,`.
    Comma,
    /// Runs of spaces and tabs.
    Whitespace,
}

impl Delimiter {
    const DETECTION_ORDER: [Delimiter; 4] = [
        Delimiter::Tab,
        Delimiter::Semicolon,
        Delimiter::Comma,
        Delimiter::Whitespace,
    ];

    fn byte(self) -> Option<u8> {
        match self {
            Delimiter::Tab => Some(b'\t'),
            Delimiter::Semicolon => Some(b';'),
            Delimiter::Comma => Some(b','),
            Delimiter::Whitespace => None,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Delimiter::Tab => "tab",
            Delimiter::Semicolon => "semicolon",
            Delimiter::Comma => "comma",
            Delimiter::Whitespace => "whitespace",
        }
    }
}

/// Marker the writer puts in the preamble when a channel's name would
/// otherwise be taken for a time column.
const NO_TIME_COLUMN_KEY: &str = "time_column";

/// Fewest rows for a headerless first column to be taken for time: with
/// fewer, any rising column would qualify.
const MIN_HEADERLESS_TIME_ROWS: usize = 4;

/// Largest deviation of a headerless time column from a straight line
/// `t0 + i * step`, relative to the largest |t| (issue 11: "a constant step
/// to 1e-6 relative"). Relative to |t| rather than to the step, so times
/// printed with 7 significant digits (`1.953125E-03`, `%g`) qualify while
/// no measured signal does.
const HEADERLESS_TIME_LINEARITY: f64 = 1e-6;

/// Longest numeric cell accepted with a decimal comma (bytes; copied to a
/// stack buffer to swap `,` for `.`). Shortest round-trip f64 text is < 32.
const MAX_DECIMAL_COMMA_CELL: usize = 64;

fn trim_ascii(mut s: &[u8]) -> &[u8] {
    while let [first, rest @ ..] = s {
        if first.is_ascii_whitespace() {
            s = rest;
        } else {
            break;
        }
    }
    while let [rest @ .., last] = s {
        if last.is_ascii_whitespace() {
            s = rest;
        } else {
            break;
        }
    }
    s
}

/// Trims a line of spaces and `\r` but not tabs (a trailing tab delimits
/// an empty cell of a tab-separated row).
fn trim_line(mut s: &[u8]) -> &[u8] {
    while let [b' ' | b'\r', rest @ ..] = s {
        s = rest;
    }
    while let [rest @ .., b' ' | b'\r'] = s {
        s = rest;
    }
    s
}

/// Parses an f64 from bytes, correctly rounded (fast-float2: Eisel-Lemire
/// with a big-decimal fallback, like std's parser but without the UTF-8
/// check std's `&str` API needs, which cost a fifth of import time).
/// Accepts `inf`/`nan`; the caller checks finiteness.
#[inline]
fn parse_f64(bytes: &[u8]) -> Option<f64> {
    fast_float2::parse::<f64, _>(bytes).ok()
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum CellError {
    NotNumber,
    NotFinite,
}

/// Parses one data cell: surrounding spaces and one pair of quotes removed;
/// with `decimal_comma`, a `,` is read as the decimal point.
#[inline]
pub(crate) fn parse_cell(cell: &[u8], decimal_comma: bool) -> Result<f64, CellError> {
    let mut c = trim_ascii(cell);
    if c.len() >= 2 && c[0] == b'"' && c[c.len() - 1] == b'"' {
        c = trim_ascii(&c[1..c.len() - 1]);
    }
    let value = if decimal_comma && memchr::memchr(b',', c).is_some() {
        if c.len() > MAX_DECIMAL_COMMA_CELL {
            return Err(CellError::NotNumber);
        }
        let mut buf = [0u8; MAX_DECIMAL_COMMA_CELL];
        for (dst, &src) in buf.iter_mut().zip(c) {
            *dst = if src == b',' { b'.' } else { src };
        }
        parse_f64(&buf[..c.len()])
    } else {
        parse_f64(c)
    };
    match value {
        Some(v) if v.is_finite() => Ok(v),
        Some(_) => Err(CellError::NotFinite),
        None => Err(CellError::NotNumber),
    }
}

/// Splits a data line into cells (no quote handling beyond `parse_cell`).
fn split_cells(line: &[u8], delimiter: Delimiter) -> Vec<&[u8]> {
    match delimiter.byte() {
        Some(d) => line.split(|&b| b == d).collect(),
        None => line
            .split(|&b| b == b' ' || b == b'\t')
            .filter(|c| !c.is_empty())
            .collect(),
    }
}

/// A text cell of a header/units row, quotes removed.
struct TextCell {
    text: String,
    quoted: bool,
}

/// Splits a header or units line, honouring double quotes (`""` escapes).
fn split_text_cells(line: &[u8], delimiter: Delimiter) -> Vec<TextCell> {
    let text = String::from_utf8_lossy(line);
    let mut cells = Vec::new();
    match delimiter.byte() {
        None => {
            for w in text.split_whitespace() {
                let quoted = w.len() >= 2 && w.starts_with('"') && w.ends_with('"');
                let t = if quoted { &w[1..w.len() - 1] } else { w };
                cells.push(TextCell {
                    text: t.to_string(),
                    quoted,
                });
            }
        }
        Some(d) => {
            let d = d as char;
            let mut cur = String::new();
            let mut quoted = false;
            let mut in_quotes = false;
            let mut chars = text.chars().peekable();
            while let Some(c) = chars.next() {
                if in_quotes {
                    if c == '"' {
                        if chars.peek() == Some(&'"') {
                            cur.push('"');
                            chars.next();
                        } else {
                            in_quotes = false;
                        }
                    } else {
                        cur.push(c);
                    }
                } else if c == '"' && cur.trim().is_empty() {
                    cur.clear();
                    in_quotes = true;
                    quoted = true;
                } else if c == d {
                    cells.push(TextCell {
                        text: if quoted {
                            cur.clone()
                        } else {
                            cur.trim().to_string()
                        },
                        quoted,
                    });
                    cur.clear();
                    quoted = false;
                } else {
                    cur.push(c);
                }
            }
            cells.push(TextCell {
                text: if quoted { cur } else { cur.trim().to_string() },
                quoted,
            });
        }
    }
    cells
}

fn is_comment(line: &[u8]) -> bool {
    line.starts_with(b"#") || line.starts_with(b"%") || line.starts_with(b"//")
}

fn strip_comment(line: &[u8]) -> &[u8] {
    let l = line
        .strip_prefix(b"//")
        .or_else(|| line.strip_prefix(b"#"))
        .or_else(|| line.strip_prefix(b"%"))
        .unwrap_or(line);
    let mut l = l;
    while let Some(rest) = l.strip_prefix(b"#") {
        l = rest;
    }
    trim_ascii(l)
}

/// Removes one trailing delimiter (`1,2,3,` exports) for char delimiters.
fn strip_trailing_delimiter(line: &[u8], delimiter: Delimiter) -> &[u8] {
    match delimiter.byte() {
        Some(d) if line.len() > 1 && line.ends_with(&[d]) => &line[..line.len() - 1],
        _ => line,
    }
}

/// If every cell of `line` is a number under some delimiter, the delimiter
/// giving most cells, the cell count, and whether one trailing delimiter
/// had to be dropped (`1,2,3,`).
fn detect_numeric_row(line: &[u8], allow_quoted: bool) -> Option<(Delimiter, usize, bool)> {
    let mut best: Option<(Delimiter, usize, bool)> = None;
    for d in Delimiter::DETECTION_ORDER {
        for trailing in [false, true] {
            let l = if trailing {
                let stripped = strip_trailing_delimiter(line, d);
                if stripped.len() == line.len() {
                    continue;
                }
                stripped
            } else {
                line
            };
            let cells = split_cells(l, d);
            if cells.is_empty() {
                continue;
            }
            let decimal_comma = d != Delimiter::Comma;
            let all_numeric = cells.iter().all(|c| {
                let t = trim_ascii(c);
                (allow_quoted || !t.starts_with(b"\""))
                    && !matches!(parse_cell(c, decimal_comma), Err(CellError::NotNumber))
            });
            if all_numeric && best.is_none_or(|(_, n, _)| cells.len() > n) {
                best = Some((d, cells.len(), trailing));
            }
        }
    }
    best
}

/// The cells of a header-like line: as many as the data has, none a number,
/// not all empty, and not a `key: value` line.
fn header_like(
    line: &[u8],
    delimiter: Delimiter,
    count: usize,
    trailing: bool,
) -> Option<Vec<TextCell>> {
    let line = if trailing {
        strip_trailing_delimiter(line, delimiter)
    } else {
        line
    };
    let text = String::from_utf8_lossy(line);
    if meta::has_key_value_separator(&text) {
        return None;
    }
    let cells = split_text_cells(line, delimiter);
    let ok = cells.len() == count
        && cells.iter().any(|c| !c.text.is_empty())
        && cells.iter().all(|c| {
            c.quoted || c.text.is_empty() || parse_f64(c.text.trim().as_bytes()).is_none()
        });
    ok.then_some(cells)
}

/// One physical line: 1-based number and its bytes without the line end.
#[derive(Clone, Copy)]
struct Line<'a> {
    number: usize,
    text: &'a [u8],
}

/// Where the table starts.
struct Start<'a> {
    /// Non-blank lines before the first data row.
    before: Vec<Line<'a>>,
    /// Byte offset of the first data row.
    offset: usize,
    line_number: usize,
    delimiter: Delimiter,
    columns: usize,
    /// Rows end with one extra delimiter.
    trailing: bool,
}

fn find_start<'a>(bytes: &'a [u8], allow_quoted: bool) -> Result<Start<'a>, Vec<Line<'a>>> {
    let mut before = Vec::new();
    let mut pos = 0;
    let mut number = 0;
    while pos < bytes.len() {
        number += 1;
        let end = memchr::memchr(b'\n', &bytes[pos..]).map_or(bytes.len(), |i| pos + i);
        let line = trim_line(&bytes[pos..end]);
        if !trim_ascii(line).is_empty() {
            if !is_comment(line) {
                if let Some((delimiter, columns, trailing)) = detect_numeric_row(line, allow_quoted)
                {
                    return Ok(Start {
                        before,
                        offset: pos,
                        line_number: number,
                        delimiter,
                        columns,
                        trailing,
                    });
                }
            }
            before.push(Line { number, text: line });
        }
        pos = end + 1;
    }
    Err(before)
}

/// Reads delimited text already in memory (decompressed). `path` names the
/// file in errors; `gzip` only shows in the format description.
///
/// # Errors
/// [`RecordingError`] with the 1-based physical line and what was expected.
pub fn read_bytes(
    path: &Path,
    bytes: &[u8],
    options: &ImportOptions,
    gzip: bool,
) -> Result<Imported, RecordingError> {
    read_impl(path, bytes, None, options, gzip)
}

/// Bytes per read when streaming a plain text file (1 MiB: large enough
/// that the per-read cost vanishes, small beside any decoded recording).
pub(crate) const STREAM_BLOCK_BYTES: usize = 1 << 20;

/// Smallest block of data rows parsed as two halves side by side (bytes):
/// a 256 KiB half is about 0.5 ms of parsing, against some 20 us to hand
/// it to another thread.
const PARALLEL_PARSE_MIN_BYTES: usize = 1 << 19;

/// The rest of a file being streamed: `head` (already read) is followed
/// by what `reader` yields; `total_len` is the file's size, bytes.
pub(crate) struct Stream<'r> {
    pub reader: &'r mut dyn std::io::Read,
    pub total_len: u64,
}

/// True when `head` (the first bytes of a file, ending at a line end) is
/// plain UTF-8 text holding the preamble, header and first data row, so
/// [`read_stream`] can read the file; else the caller reads it whole
/// (UTF-16, CR-only line ends, a preamble longer than the head).
pub(crate) fn streamable(head: &[u8]) -> bool {
    if super::text::is_utf16(head) || memchr::memchr(b'\n', head).is_none() {
        return false;
    }
    let body = head
        .strip_prefix(b"\xEF\xBB\xBF".as_slice())
        .unwrap_or(head);
    find_start(body, false).is_ok()
}

/// Reads plain text whose first bytes `head` are in memory and whose rest
/// comes from `stream`, so memory holds the decoded samples and one block
/// of text (see [`streamable`]).
///
/// # Errors
/// As [`read_bytes`].
pub(crate) fn read_stream(
    path: &Path,
    head: &[u8],
    stream: Stream<'_>,
    options: &ImportOptions,
) -> Result<Imported, RecordingError> {
    read_impl(path, head, Some(stream), options, false)
}

/// Fills `buf` from `r` until it is full or the reader ends; the bytes read.
fn read_full(r: &mut dyn std::io::Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// Parses data rows, whole lines at a time, into one column per slot,
/// with no allocation per row. `skip`/`keep` cut a window in rows.
struct RowParser<'a> {
    path: &'a Path,
    names: &'a [String],
    slot_of: &'a [Option<usize>],
    columns: usize,
    delimiter: Delimiter,
    trailing: bool,
    decimal_comma: bool,
    first_line: usize,
    /// Record the line of every row (for time-column errors).
    record_lines: bool,
    data: Vec<Vec<f64>>,
    row_lines: Vec<u32>,
    /// Physical line number of the next line.
    line: usize,
    /// Data rows passed over unparsed before the window.
    skip: usize,
    /// Data rows kept; `None` for all.
    keep: Option<usize>,
    /// Data rows met so far (skipped ones included).
    rows_seen: usize,
}

impl RowParser<'_> {
    fn cell_error(&self, e: CellError, k: usize, cell: &[u8]) -> RecordingError {
        let found = String::from_utf8_lossy(trim_ascii(cell)).into_owned();
        let (path, line, column, name) = (
            self.path.to_path_buf(),
            self.line,
            k + 1,
            self.names[k].clone(),
        );
        match e {
            CellError::NotNumber => RecordingError::NotANumber {
                path,
                line,
                column,
                name,
                found,
            },
            CellError::NotFinite => RecordingError::NotFinite {
                path,
                line,
                column,
                name,
                found,
            },
        }
    }

    /// [`Self::feed`], the two halves of a large chunk side by side when no
    /// row is skipped or counted for a window (the common case: the whole
    /// file). The second half's parser starts at the physical line after
    /// the first half's, so errors name the same line as a serial parse,
    /// and the first half's error wins, as it would serially.
    fn feed_parallel(&mut self, chunk: &[u8]) -> Result<bool, RecordingError> {
        let serial = chunk.len() < PARALLEL_PARSE_MIN_BYTES
            || self.rows_seen < self.skip
            || self.keep.is_some();
        let split = match memchr::memchr(b'\n', &chunk[chunk.len() / 2..]) {
            Some(i) if !serial => chunk.len() / 2 + i + 1,
            _ => return self.feed(chunk),
        };
        let (head, tail) = chunk.split_at(split);
        let mut second = RowParser {
            path: self.path,
            names: self.names,
            slot_of: self.slot_of,
            columns: self.columns,
            delimiter: self.delimiter,
            trailing: self.trailing,
            decimal_comma: self.decimal_comma,
            first_line: self.first_line,
            record_lines: self.record_lines,
            data: self
                .data
                .iter()
                .map(|_| Vec::with_capacity(tail.len() / (16 * self.data.len().max(1))))
                .collect(),
            row_lines: Vec::new(),
            line: self.line + memchr::memchr_iter(b'\n', head).count(),
            skip: 0,
            keep: None,
            rows_seen: 0,
        };
        let (first_result, second_result) = rayon::join(|| self.feed(head), || second.feed(tail));
        first_result?;
        second_result?;
        for (d, more) in self.data.iter_mut().zip(second.data) {
            d.extend_from_slice(&more);
        }
        self.row_lines.extend_from_slice(&second.row_lines);
        self.rows_seen += second.rows_seen;
        self.line = second.line;
        Ok(true)
    }

    /// Parses the lines of `chunk` (whole lines; the last may lack its
    /// line end only at the end of the file). False once the window is
    /// full: the caller stops reading.
    fn feed(&mut self, chunk: &[u8]) -> Result<bool, RecordingError> {
        let mut pos = 0;
        while pos < chunk.len() {
            let end = memchr::memchr(b'\n', &chunk[pos..]).map_or(chunk.len(), |i| pos + i);
            let mut row = trim_line(&chunk[pos..end]);
            if self.trailing {
                row = strip_trailing_delimiter(row, self.delimiter);
            }
            pos = end + 1;
            if trim_ascii(row).is_empty() || is_comment(row) {
                self.line += 1;
                continue;
            }
            if self.rows_seen < self.skip {
                self.rows_seen += 1;
                self.line += 1;
                continue;
            }
            if self.keep.is_some_and(|n| self.rows_seen - self.skip >= n) {
                return Ok(false);
            }
            let mut k = 0usize;
            match self.delimiter.byte() {
                Some(d) => {
                    let mut rest = row;
                    loop {
                        let (cell, next) = match memchr::memchr(d, rest) {
                            Some(i) => (&rest[..i], Some(&rest[i + 1..])),
                            None => (rest, None),
                        };
                        if let Some(Some(slot)) = self.slot_of.get(k) {
                            let v = parse_cell(cell, self.decimal_comma)
                                .map_err(|e| self.cell_error(e, k, cell))?;
                            self.data[*slot].push(v);
                        }
                        k += 1;
                        match next {
                            Some(n) => rest = n,
                            None => break,
                        }
                    }
                }
                None => {
                    for cell in row.split(|&b| b == b' ' || b == b'\t') {
                        if cell.is_empty() {
                            continue;
                        }
                        if let Some(Some(slot)) = self.slot_of.get(k) {
                            let v = parse_cell(cell, self.decimal_comma)
                                .map_err(|e| self.cell_error(e, k, cell))?;
                            self.data[*slot].push(v);
                        }
                        k += 1;
                    }
                }
            }
            if k != self.columns {
                return Err(RecordingError::RaggedRow {
                    path: self.path.to_path_buf(),
                    line: self.line,
                    expected: self.columns,
                    found: k,
                    first_line: self.first_line,
                });
            }
            if self.record_lines {
                self.row_lines
                    .push(u32::try_from(self.line).unwrap_or(u32::MAX));
            }
            self.rows_seen += 1;
            self.line += 1;
        }
        Ok(true)
    }
}

fn read_impl(
    path: &Path,
    bytes: &[u8],
    source: Option<Stream<'_>>,
    options: &ImportOptions,
    gzip: bool,
) -> Result<Imported, RecordingError> {
    let p = || path.to_path_buf();
    let (normalised, encoding, cr_only) = super::text::normalise(path, bytes)?;
    let bytes: &[u8] = &normalised;
    if trim_ascii(bytes).is_empty() {
        return Err(RecordingError::Empty { path: p() });
    }
    let start = match find_start(bytes, false) {
        Ok(s) => s,
        Err(_) => find_start(bytes, true).map_err(|before| RecordingError::NoData {
            path: p(),
            last_line: before.last().map(|l| l.number),
        })?,
    };
    let Start {
        before,
        offset,
        line_number: first_line,
        delimiter,
        columns,
        trailing,
    } = start;

    // Header, units row and preamble.
    // Data markers ("DATA", "***End_of_Header***") are not header lines;
    // with text lines after the last marker the header is among those (the
    // block above the marker is preamble), else it is the line above it.
    let last_marker = before.iter().rposition(|l| meta::is_data_marker(l.text));
    let candidates = |from: usize| -> Vec<usize> {
        (from..before.len())
            .filter(|&i| !is_comment(before[i].text) && !meta::is_data_marker(before[i].text))
            .collect()
    };
    let texts = match last_marker.map(|m| candidates(m + 1)) {
        Some(after) if !after.is_empty() => after,
        _ => candidates(0),
    };
    let data_marker = last_marker.is_some();
    // A header naming one more column than the data has, the first being a
    // row label ("SIGNAL","TIME","CH 1" over `time, ch1` rows): the label
    // cell is dropped. Both its first and last cells must be non-empty (a
    // header with a trailing delimiter is not a label header).
    let header_cells = |i: usize| -> Option<(Vec<TextCell>, Option<String>)> {
        header_like(before[i].text, delimiter, columns, trailing)
            .map(|c| (c, None))
            .or_else(|| {
                let mut c = header_like(before[i].text, delimiter, columns + 1, trailing)?;
                if c[0].text.is_empty() || c[columns].text.is_empty() {
                    return None;
                }
                let label = c.remove(0).text;
                Some((c, Some(label)))
            })
    };
    let mut header: Option<(usize, Vec<TextCell>)> = None;
    let mut units_row: Option<(usize, Vec<TextCell>)> = None;
    let mut label_column: Option<String> = None;
    if let Some(&last) = texts.last() {
        if let Some((cells, label)) = header_cells(last) {
            let above = texts
                .len()
                .checked_sub(2)
                .map(|k| texts[k])
                .and_then(|i| header_cells(i).map(|c| (i, c)));
            match above {
                Some((i, (h, above_label)))
                    if cells.iter().all(|c| meta::looks_like_unit(&c.text)) =>
                {
                    header = Some((i, h));
                    units_row = Some((last, cells));
                    label_column = above_label;
                }
                _ => {
                    header = Some((last, cells));
                    label_column = label;
                }
            }
        }
    }
    let mut entries: Vec<(String, String, usize)> = Vec::new();
    for (i, line) in before.iter().enumerate() {
        if header.as_ref().is_some_and(|(h, _)| *h == i)
            || units_row.as_ref().is_some_and(|(u, _)| *u == i)
            || meta::is_data_marker(line.text)
        {
            continue;
        }
        let body = String::from_utf8_lossy(if is_comment(line.text) {
            strip_comment(line.text)
        } else {
            line.text
        });
        if body.trim().is_empty() {
            continue;
        }
        let (key, value) = meta::split_key_value(&body);
        entries.push((key, value, line.number));
    }
    // The time unit an interval without its own unit is in ("HORZUNITS", "S").
    let horizontal_unit_s = entries
        .iter()
        .find_map(|(k, v, _)| meta::horizontal_unit_s(k, v))
        .unwrap_or(1.0);
    let mut metadata = Vec::new();
    let mut preamble_rate: Option<(Result<f64, String>, usize)> = None;
    let mut no_time_column = false;
    let preamble_unit = entries
        .iter()
        .find_map(|(k, v, _)| meta::vertical_unit(k, v));
    for (key, value, number) in entries {
        if preamble_rate.is_none() {
            if let Some(rate) = meta::parse_rate_entry_in(&key, &value, horizontal_unit_s) {
                preamble_rate = Some((rate, number));
            }
        }
        if key.eq_ignore_ascii_case(NO_TIME_COLUMN_KEY) && value.eq_ignore_ascii_case("none") {
            no_time_column = true;
        }
        metadata.push((key, value));
    }

    // Column names and units.
    let mut names = Vec::with_capacity(columns);
    let mut units: Vec<Option<String>> = vec![None; columns];
    match &header {
        Some((_, cells)) => {
            for (k, c) in cells.iter().enumerate() {
                let (name, unit) = meta::split_unit(&c.text);
                names.push(if name.is_empty() {
                    format!("column{}", k + 1)
                } else {
                    name
                });
                units[k] = unit;
            }
        }
        None => names = default_names(columns),
    }
    if let Some((_, cells)) = &units_row {
        for (k, c) in cells.iter().enumerate() {
            let u = c
                .text
                .trim()
                .trim_start_matches(['[', '('])
                .trim_end_matches([']', ')'])
                .trim();
            if !u.is_empty() {
                units[k] = Some(u.to_string());
            }
        }
    }
    let mut time = if header.is_some() && !no_time_column {
        (0..columns)
            .find_map(|k| meta::time_column_scale(&names[k], units[k].as_deref()).map(|s| (k, s)))
    } else {
        None
    };
    // Without a header the first column may be time: all columns are parsed
    // and the choice (and the channel selection) is made after the data.
    let tentative_time = header.is_none() && !no_time_column && columns >= 2;
    let channels_of = |time: Option<(usize, f64)>, names: &[String]| {
        let channel_cols: Vec<usize> = (0..columns)
            .filter(|&k| Some(k) != time.map(|t| t.0))
            .collect();
        if channel_cols.is_empty() {
            return Err(RecordingError::NoChannels { path: p() });
        }
        let channel_names: Vec<String> = channel_cols.iter().map(|&k| names[k].clone()).collect();
        let selected = select_channels(path, &channel_names, &options.channels)?;
        Ok((channel_cols, selected))
    };

    // Slots: the columns actually parsed (time first if present).
    let mut slot_of: Vec<Option<usize>> = vec![None; columns];
    let mut slot_cols: Vec<usize> = Vec::new();
    if tentative_time {
        for (k, slot) in slot_of.iter_mut().enumerate() {
            *slot = Some(k);
            slot_cols.push(k);
        }
    } else {
        let (channel_cols, selected) = channels_of(time, &names)?;
        if let Some((k, _)) = time {
            slot_of[k] = Some(0);
            slot_cols.push(k);
        }
        for &s in &selected {
            let k = channel_cols[s];
            if slot_of[k].is_none() {
                slot_of[k] = Some(slot_cols.len());
                slot_cols.push(k);
            }
        }
    }
    let decimal_comma = delimiter != Delimiter::Comma;
    // The window is cut while parsing when the rate is known before the
    // data (flag or preamble) and no column may be time; otherwise the
    // whole table is parsed and cut afterwards.
    let rate_before_data = match (options.sample_rate_hz, &preamble_rate) {
        (Some(r), _) => Some(r),
        (None, Some((Ok(r), _))) => Some(*r),
        _ => None,
    };
    let early_window = match rate_before_data {
        Some(rate) if time.is_none() && !tentative_time && rate.is_finite() && rate > 0.0 => {
            super::window::resolve(path, options.start_s, options.duration_s, rate)?
                .map(|w| (w, rate))
        }
        _ => None,
    };
    // Rows to expect: the bytes after the first data row over its length.
    let total_len = source.as_ref().map_or(bytes.len() as u64, |s| s.total_len) as usize;
    let first_len = memchr::memchr(b'\n', &bytes[offset..]).map_or(bytes.len() - offset, |i| i + 1);
    let estimate = total_len.saturating_sub(offset) / first_len.max(1) + 1;
    let capacity = match early_window {
        Some((w, _)) => w
            .len
            .map_or(estimate.saturating_sub(w.start), |n| n.min(estimate)),
        None => estimate,
    };
    let mut rows = RowParser {
        path,
        names: &names,
        slot_of: &slot_of,
        columns,
        delimiter,
        trailing,
        decimal_comma,
        first_line,
        record_lines: time.is_some() || tentative_time,
        data: (0..slot_cols.len())
            .map(|_| Vec::with_capacity(capacity))
            .collect(),
        row_lines: Vec::new(),
        line: first_line,
        skip: early_window.map_or(0, |(w, _)| w.start),
        keep: early_window.and_then(|(w, _)| w.len),
        rows_seen: 0,
    };
    // False once the window is full (reading stops there).
    let mut open = rows.feed_parallel(&bytes[offset..])?;
    if let Some(src) = source {
        let reader = src.reader;
        // Stream the rest in blocks of whole lines.
        let mut buf: Vec<u8> = Vec::with_capacity(STREAM_BLOCK_BYTES);
        let mut eof = false;
        while open && !eof {
            let filled = buf.len();
            buf.resize(
                filled.max(STREAM_BLOCK_BYTES / 2) + STREAM_BLOCK_BYTES / 2,
                0,
            );
            let n = read_full(&mut *reader, &mut buf[filled..])
                .map_err(|source| RecordingError::Io { path: p(), source })?;
            buf.truncate(filled + n);
            eof = n == 0;
            let cut = if eof {
                buf.len()
            } else {
                match memchr::memrchr(b'\n', &buf) {
                    Some(i) => i + 1,
                    None => continue, // one long line: read more
                }
            };
            open = rows.feed_parallel(&buf[..cut])?;
            buf.drain(..cut);
        }
    }
    let windowed = early_window.map(|(w, rate)| (w, rate, rows.rows_seen));
    let RowParser {
        mut data,
        row_lines,
        ..
    } = rows;
    if let Some((w, rate, seen)) = windowed {
        // Stopped early: the window is full and the file goes on. At the
        // end of the file: the window must lie within the rows seen.
        let r = match (open, w.len) {
            (false, Some(n)) => w.start..w.start + n,
            _ => super::window::range(path, w, seen, rate)?,
        };
        let (k, v) = super::window::note(&r, seen, rate);
        metadata.push(if !open {
            (
                k,
                format!(
                    "samples {}..{} ({} s to {} s), reading stopped at the window's end; time 0 of the recording is sample {}",
                    r.start,
                    r.end,
                    r.start as f64 / rate,
                    r.end as f64 / rate,
                    r.start
                ),
            )
        } else {
            (k, v)
        });
        for d in &mut data {
            d.shrink_to_fit();
        }
    }

    // A headerless first column rising with a constant step is time.
    let mut headerless_time = false;
    if tentative_time {
        match classify_first_column(&data[0]) {
            FirstColumn::Time => {
                time = Some((0, 1.0));
                headerless_time = true;
                names = std::iter::once("time".to_string())
                    .chain(default_names(columns - 1))
                    .collect();
                units[0] = Some("s".into());
            }
            FirstColumn::Counter => metadata.push((
                "note".into(),
                "column 1 counts 0, 1, 2, ... like a sample index: kept as a channel, not taken for time".into(),
            )),
            FirstColumn::Rising => metadata.push((
                "note".into(),
                "column 1 rises but not with a constant step (to 1e-6 of |t|): kept as a channel, not taken for time".into(),
            )),
            FirstColumn::Other => {}
        }
    }
    let (channel_cols, selected) = channels_of(time, &names)?;

    // Sample rate.
    let time_rate = match time {
        Some((k, scale)) => {
            let t = &data[0];
            time_rate_hz(path, t, scale, &row_lines)?.map(|r| (r, names[k].clone()))
        }
        None => None,
    };
    let preamble_origin = |line: usize| format!("the preamble (line {line})");
    let (sample_rate_hz, rate_source) = if let Some(flag) = options.sample_rate_hz {
        let flag = check_rate(path, flag, "--sample-rate")?;
        if let Some((tr, name)) = &time_rate {
            if !rates_agree(flag, *tr) {
                return Err(RecordingError::SampleRateConflict {
                    path: p(),
                    a_hz: flag,
                    a_origin: "--sample-rate".into(),
                    b_hz: *tr,
                    b_origin: format!("time column {name}"),
                });
            }
        }
        if let Some((pr, line)) = &preamble_rate {
            let differs = match pr {
                Ok(r) => *r != flag,
                Err(_) => true,
            };
            if differs {
                let stated = match pr {
                    Ok(r) => format!("{r} Hz"),
                    Err(text) => format!("{text:?}"),
                };
                metadata.push((
                    "note".to_string(),
                    format!(
                        "sample rate {flag} Hz from --sample-rate overrides {stated} in the preamble (line {line})"
                    ),
                ));
            }
        }
        (flag, RateSource::Flag)
    } else if let Some((tr, name)) = &time_rate {
        if let Some((Ok(pr), line)) = &preamble_rate {
            if !rates_agree(*pr, *tr) {
                return Err(RecordingError::SampleRateConflict {
                    path: p(),
                    a_hz: *pr,
                    a_origin: preamble_origin(*line),
                    b_hz: *tr,
                    b_origin: format!("time column {name}"),
                });
            }
        }
        (*tr, RateSource::TimeColumn)
    } else if let Some((pr, line)) = &preamble_rate {
        match pr {
            Ok(r) => (
                check_rate(path, *r, &preamble_origin(*line))?,
                RateSource::Preamble,
            ),
            Err(text) => {
                return Err(RecordingError::InvalidSampleRate {
                    path: p(),
                    found: format!("{text:?}"),
                    origin: preamble_origin(*line),
                })
            }
        }
    } else {
        let reason = if header.is_some() {
            "no time column and no sampling-rate line in the preamble"
        } else {
            "no header, no time column and no sampling-rate line in the preamble"
        };
        return Err(RecordingError::MissingSampleRate {
            path: p(),
            reason: reason.into(),
        });
    };

    // Move each parsed column out on its last use; clone only repeats.
    let mut uses = vec![0usize; slot_cols.len()];
    for &s in &selected {
        uses[slot_of[channel_cols[s]].unwrap_or(0)] += 1;
    }
    let channels = selected
        .iter()
        .map(|&s| {
            let k = channel_cols[s];
            let slot = slot_of[k].unwrap_or(0);
            uses[slot] -= 1;
            let samples = if uses[slot] == 0 {
                std::mem::take(&mut data[slot])
            } else {
                data[slot].clone()
            };
            Channel {
                name: names[k].clone(),
                unit: units[k].clone().or_else(|| preamble_unit.clone()),
                samples,
            }
        })
        .collect();
    let mut format = format!("delimited text ({}", delimiter.name());
    if let Some(e) = encoding.describe() {
        let _ = write!(format, ", {e}");
    }
    if cr_only {
        format.push_str(", CR line ends");
    }
    if decimal_comma && delimiter != Delimiter::Comma {
        format.push_str(", decimal comma accepted");
    }
    format.push_str(if header.is_some() {
        ", header"
    } else {
        ", no header"
    });
    if let Some(label) = &label_column {
        let _ = write!(format, ", label column {label:?} not in the data");
    }
    if data_marker {
        format.push_str(", data marker");
    }
    if units_row.is_some() {
        format.push_str(", units row");
    }
    if headerless_time {
        format.push_str(", headerless time column 1 (constant step), dropped from the channels");
    } else if let Some((k, _)) = time {
        let _ = write!(format, ", time column {}", names[k]);
    }
    if gzip {
        format.push_str(", gzip");
    }
    format.push(')');
    let mut imported = Imported {
        recording: Recording {
            sample_rate_hz,
            channels,
            source: path.display().to_string(),
            metadata,
        },
        format,
        rate_source,
    };
    if early_window.is_none() {
        super::window::apply(path, &mut imported, options.start_s, options.duration_s)?;
    }
    Ok(imported)
}

/// What the first column of a headerless table is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FirstColumn {
    /// Rises with a constant step: time, s.
    Time,
    /// 0, 1, 2, ... (or 1, 2, 3, ...): a sample index, kept as a channel.
    Counter,
    /// Rises, but not with a constant step.
    Rising,
    /// Anything else.
    Other,
}

/// Classifies a headerless first column: time when it has at least
/// [`MIN_HEADERLESS_TIME_ROWS`] values, rises strictly, every interval is
/// within [`super::RATE_AGREEMENT_TOLERANCE`] of the mean step and every
/// value within [`HEADERLESS_TIME_LINEARITY`] × max |t| of the line
/// `t0 + i * step`. An integer column with step 1 is a counter.
fn classify_first_column(t: &[f64]) -> FirstColumn {
    let n = t.len();
    if n < MIN_HEADERLESS_TIME_ROWS || t.windows(2).any(|w| w[1] <= w[0]) {
        return FirstColumn::Other;
    }
    let step = (t[n - 1] - t[0]) / (n - 1) as f64;
    if step == 1.0 && t.iter().all(|v| v.fract() == 0.0) {
        return FirstColumn::Counter;
    }
    let scale = t[0].abs().max(t[n - 1].abs());
    let linear = t
        .iter()
        .enumerate()
        .all(|(i, &v)| (v - (t[0] + i as f64 * step)).abs() <= HEADERLESS_TIME_LINEARITY * scale);
    let even = t
        .windows(2)
        .all(|w| ((w[1] - w[0]) - step).abs() <= super::RATE_AGREEMENT_TOLERANCE * step);
    if linear && even {
        FirstColumn::Time
    } else {
        FirstColumn::Rising
    }
}

/// Rate from a time column (values in units of `scale` seconds): intervals
/// must be positive and within 1 % of the median interval. `None` for a single row.
fn time_rate_hz(
    path: &Path,
    t: &[f64],
    scale_s: f64,
    lines: &[u32],
) -> Result<Option<f64>, RecordingError> {
    if t.len() < 2 {
        return Ok(None);
    }
    for i in 1..t.len() {
        if t[i] <= t[i - 1] {
            return Err(RecordingError::TimeNotMonotonic {
                path: path.to_path_buf(),
                line: lines[i] as usize,
                previous_s: t[i - 1] * scale_s,
                found_s: t[i] * scale_s,
            });
        }
    }
    // Jitter is judged against the median interval (robust to the one bad
    // interval being reported); the rate comes from the mean interval.
    let mut intervals: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let mid = intervals.len() / 2;
    let median = *intervals.select_nth_unstable_by(mid, f64::total_cmp).1;
    let mean = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    for i in 1..t.len() {
        let dt = t[i] - t[i - 1];
        let deviation = (dt - median).abs() / median;
        if deviation > super::RATE_AGREEMENT_TOLERANCE {
            return Err(RecordingError::TimeJitter {
                path: path.to_path_buf(),
                line: lines[i] as usize,
                interval_s: dt * scale_s,
                median_interval_s: median * scale_s,
                deviation_percent: deviation * 100.0,
            });
        }
    }
    let rate = 1.0 / (mean * scale_s);
    Ok(rate.is_finite().then_some(rate))
}

/// Shortest text that parses back to exactly `x`, as Rust's `Display`
/// prints it for magnitudes in [1e-5, 1e16) and 0, and as `LowerExp` does
/// outside (exponent form keeps very small and very large cells short).
///
/// Formatted by `zmij` (Schubfach: the same shortest round-trip digits as
/// std and `ryu`, ~1.7x faster than `ryu` and ~5x std's on the bench
/// recording's values; CSV output of a 50 s recording was a fifth of
/// `simulate -o`). It prints decimal notation exactly for decimal
/// exponents in [-5, 16] (`0.00001` up to `1234567890123456.0`) and
/// `1.5e-7` / `1e+16` outside, which is std's split at 1e-5 and 1e16; its
/// `.0` on whole numbers is cut and its `e+` printed `e`. It differs from
/// std only on exact ties, when `x` lies exactly halfway between the two
/// nearest shortest candidates (it rounds the digit to even, std up), which
/// needs an exact decimal value of at most 18 significant digits: such `x`
/// ([`may_be_a_shortest_tie`]: whole numbers, short binary fractions as
/// 1 + 2^-17, time stamps k / 512) take [`format_short_exact`] when their
/// exact value is short enough to be its own unique shortest text, and std
/// otherwise. Simulated and measured samples have full 53-bit
/// significands, whose exact values have tens of digits, and take `zmij`
/// (`format_f64_matches_std` checks all three paths on 400k values, the
/// ties and a recording's time column).
pub fn format_f64(x: f64, out: &mut String) {
    let mut buf = [0u8; FORMAT_F64_MAX_BYTES];
    let n = format_f64_bytes(x, &mut buf);
    // ASCII: digits, sign, point, exponent, "NaN", "inf".
    out.push_str(std::str::from_utf8(&buf[..n]).unwrap_or_default());
}

/// Room [`format_f64_bytes`] needs, bytes: its longest text is 25 (a sign,
/// "0.0000" and 19 more digits of an exact short decimal; a shortest
/// round-trip text is at most 24, "-1.2345678901234567e-308").
pub const FORMAT_F64_MAX_BYTES: usize = 32;

/// [`format_f64`] into the start of `out`, returning the length written:
/// the same text as bytes, for writers that keep a cursor into a buffer of
/// their own and copy the fixed-size `out` (a few register moves) instead
/// of a string of variable length (a `memcpy` call per cell: with the
/// `String` pushes, ~5 % of a 50 s `simulate -o`, docs/model.md "Speed").
pub fn format_f64_bytes(x: f64, out: &mut [u8; FORMAT_F64_MAX_BYTES]) -> usize {
    if !x.is_finite() || may_be_a_shortest_tie(x) {
        if let Some(n) = format_short_exact(x, out) {
            return n;
        }
        let a = x.abs();
        let text = if a == 0.0 || (1e-5..1e16).contains(&a) {
            format!("{x}")
        } else {
            format!("{x:e}")
        };
        out[..text.len()].copy_from_slice(text.as_bytes());
        return text.len();
    }
    let mut buffer = zmij::Buffer::new();
    let s = buffer.format_finite(x).as_bytes();
    if (1e-5..1e16).contains(&x.abs()) {
        // Decimal notation.
        let n = if s.ends_with(b".0") {
            s.len() - 2
        } else {
            s.len()
        };
        copy_short(out, &s[..n]);
        return n;
    }
    match s.iter().position(|&b| b == b'+') {
        Some(i) => {
            out[..i].copy_from_slice(&s[..i]);
            out[i..s.len() - 1].copy_from_slice(&s[i + 1..]);
            s.len() - 1
        }
        None => {
            copy_short(out, s);
            s.len()
        }
    }
}

/// Copies `src` (at most [`FORMAT_F64_MAX_BYTES`] bytes, no longer than
/// `dst`) to the start of `dst` by two overlapping fixed-size copies (16, 8 or 4 bytes, as
/// `memcpy` does for short lengths), which compile to register moves
/// instead of a library call. Written here because `copy_from_slice` of a
/// variable length always calls `memcpy`.
#[inline(always)]
fn copy_short(dst: &mut [u8], src: &[u8]) {
    let n = src.len();
    if n >= 16 {
        dst[..16].copy_from_slice(&src[..16]);
        dst[n - 16..n].copy_from_slice(&src[n - 16..]);
    } else if n >= 8 {
        dst[..8].copy_from_slice(&src[..8]);
        dst[n - 8..n].copy_from_slice(&src[n - 8..]);
    } else if n >= 4 {
        dst[..4].copy_from_slice(&src[..4]);
        dst[n - 4..n].copy_from_slice(&src[n - 4..]);
    } else {
        for (d, &b) in dst.iter_mut().zip(src) {
            *d = b;
        }
    }
}

/// Writes finite `x` as std's `Display` does and returns its length when `x`
/// (non-zero, 1e-5 <= |x| < 1e16) has an exact decimal value `M 10^-j` with
/// `M < 2^53`: no shorter text reads back as `x` (a text with fewer
/// fractional digits is at least `10^-j` away, more than half an ulp of
/// `x`, `x 2^-54`, when `M < 2^53`), and no other text of `j` fractional
/// digits is within `10^-j` of it, so the exact digits are the unique
/// shortest text, which std prints. Integer arithmetic only; `None` (and
/// nothing of use written) otherwise.
fn format_short_exact(x: f64, out: &mut [u8; FORMAT_F64_MAX_BYTES]) -> Option<usize> {
    const LIMIT: u64 = 1 << 53;
    let a = x.abs();
    if !(a.is_finite() && (1e-5..1e16).contains(&a)) {
        return None;
    }
    let bits = a.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i64;
    if biased == 0 {
        return None;
    }
    let significand = (bits & ((1u64 << 52) - 1)) | (1u64 << 52);
    let zeros = significand.trailing_zeros();
    let m = significand >> zeros;
    // a = m 2^e2, m odd.
    let e2 = biased - 1075 + i64::from(zeros);
    let (digits, frac) = if e2 >= 0 {
        if e2 > 53 {
            return None;
        }
        match m.checked_shl(e2 as u32) {
            Some(v) if v < LIMIT && (v >> e2) == m => (v, 0usize),
            _ => return None,
        }
    } else {
        // a = m 5^j 10^-j.
        let j = (-e2) as u32;
        if j > 22 {
            return None;
        }
        match 5u64.checked_pow(j).and_then(|p| p.checked_mul(m)) {
            Some(v) if v < LIMIT => (v, j as usize),
            _ => return None,
        }
    };
    // The digits of `digits`, a point `frac` places from the right, and at
    // least one digit before it: the integer part, then the fraction
    // padded to `frac` digits, written two digits at a time.
    let (whole, fraction) = match 10u64.checked_pow(frac as u32) {
        Some(p) => (digits / p, digits % p),
        // 10^frac > 2^64 > digits.
        None => (0, digits),
    };
    let mut buf = [0u8; 48];
    let mut n = buf.len();
    if frac > 0 {
        n = digits_right(fraction, frac, &mut buf, n);
        n -= 1;
        buf[n] = b'.';
    }
    n = digits_right(whole, 1, &mut buf, n);
    let sign = usize::from(x < 0.0);
    out[0] = b'-';
    let text = &buf[n..];
    let len = sign + text.len();
    if len > FORMAT_F64_MAX_BYTES {
        return None;
    }
    copy_short(&mut out[sign..], text);
    Some(len)
}

/// "00" to "99": two decimal digits per table look-up.
const DIGIT_PAIRS: [u8; 200] = {
    let mut t = [0u8; 200];
    let mut i = 0;
    while i < 100 {
        t[2 * i] = b'0' + (i / 10) as u8;
        t[2 * i + 1] = b'0' + (i % 10) as u8;
        i += 1;
    }
    t
};

/// Writes `v` in decimal, at least `min_digits` digits (zero-padded on the
/// left), so that it ends just before `buf[end]`; returns where it starts.
/// Two digits per division (the time column's ~13 digits per cell were a
/// division loop of ~5 % of `simulate -o`'s instructions).
fn digits_right(mut v: u64, min_digits: usize, buf: &mut [u8; 48], end: usize) -> usize {
    let stop = end - min_digits;
    let mut n = end;
    while v >= 100 {
        let r = (v % 100) as usize * 2;
        v /= 100;
        n -= 2;
        buf[n..n + 2].copy_from_slice(&DIGIT_PAIRS[r..r + 2]);
    }
    if v >= 10 {
        let r = v as usize * 2;
        n -= 2;
        buf[n..n + 2].copy_from_slice(&DIGIT_PAIRS[r..r + 2]);
    } else if v > 0 {
        n -= 1;
        buf[n] = b'0' + v as u8;
    }
    while n > stop {
        n -= 1;
        buf[n] = b'0';
    }
    n
}

/// Whether the exact decimal value of finite `x` may have at most 19
/// significant digits (one more than the at most 17 of a shortest
/// round-trip text, plus a digit of margin for the estimate), so that it
/// can sit exactly halfway between two shortest candidates. `x = m 2^-j`
/// with `m` odd has the exact value `m 5^j 10^-j`, of about
/// `log10(m) + j log10(5)` digits; whole numbers (`j <= 0`) count as
/// possible ties. Zero counts too (std prints it).
fn may_be_a_shortest_tie(x: f64) -> bool {
    const FRACTION_BITS: u32 = 52;
    const EXPONENT_BIAS: i64 = 1075; // 1023 + 52: x = significand 2^(e - 1075)
    const LOG10_5: f64 = 1.0 - std::f64::consts::LOG10_2;
    let bits = x.to_bits();
    let fraction = bits & ((1u64 << FRACTION_BITS) - 1);
    let biased = ((bits >> FRACTION_BITS) & 0x7ff) as i64;
    let significand = if biased == 0 {
        fraction
    } else {
        fraction | (1u64 << FRACTION_BITS)
    };
    if significand == 0 {
        return true;
    }
    let zeros = significand.trailing_zeros();
    let odd_bits = 64 - significand.leading_zeros() - zeros;
    let j = EXPONENT_BIAS - biased.max(1) - i64::from(zeros);
    j <= 0 || f64::from(odd_bits) * std::f64::consts::LOG10_2 + j as f64 * LOG10_5 <= 19.0
}

/// Quotes a header cell when it would not read back as the same name.
fn header_cell(name: &str, delimiter: u8) -> String {
    let clean: String = name
        .chars()
        .map(|c| if c == '\n' || c == '\r' { ' ' } else { c })
        .collect();
    let needs_quotes = clean.is_empty()
        || clean.trim() != clean
        || clean.contains(delimiter as char)
        || clean.contains('"')
        || clean.contains([':', '=', '：'])
        || clean.starts_with(['#', '%'])
        || clean.starts_with("//")
        || parse_f64(clean.as_bytes()).is_some();
    if needs_quotes {
        format!("\"{}\"", clean.replace('"', "\"\""))
    } else {
        clean
    }
}

fn one_line(s: &str) -> String {
    s.chars()
        .map(|c| if c == '\n' || c == '\r' { ' ' } else { c })
        .collect::<String>()
        .trim()
        .to_string()
}

/// Serialises a recording as delimited text that [`read_bytes`] reads back
/// bit-identically (samples, names, units, rate). The caller has checked
/// the samples are finite and the channels of equal length.
pub fn to_bytes(recording: &Recording, delimiter: u8) -> Vec<u8> {
    let d = delimiter as char;
    let mut out = String::new();
    out.push_str("# sample_rate_hz: ");
    format_f64(recording.sample_rate_hz, &mut out);
    out.push('\n');
    let time_like = recording
        .channels
        .iter()
        .any(|c| meta::time_column_scale(&c.name, c.unit.as_deref()).is_some());
    if time_like {
        let _ = writeln!(out, "# {NO_TIME_COLUMN_KEY}: none");
    }
    for (k, v) in &recording.metadata {
        if meta::parse_rate_entry(k, v).is_some() || k.eq_ignore_ascii_case(NO_TIME_COLUMN_KEY) {
            continue;
        }
        let key = one_line(k).replace([':', '=', '：'], "_");
        let key = if key.is_empty() {
            "comment".into()
        } else {
            key
        };
        let _ = writeln!(out, "# {key}: {}", one_line(v));
    }
    let units_as_row = recording.channels.iter().any(|c| c.unit.is_some())
        && recording.channels.iter().all(|c| {
            c.unit.as_deref().is_none_or(|u| {
                meta::looks_like_unit(u)
                    && !u.contains(d)
                    && parse_f64(u.trim().as_bytes()).is_none()
            })
        });
    let header: Vec<String> = recording
        .channels
        .iter()
        .map(|c| match (&c.unit, units_as_row) {
            (Some(u), false) => header_cell(
                &format!("{} [{}]", c.name, one_line(u).replace(']', ")")),
                delimiter,
            ),
            _ => header_cell(&c.name, delimiter),
        })
        .collect();
    out.push_str(&header.join(&d.to_string()));
    out.push('\n');
    if units_as_row {
        let units: Vec<String> = recording
            .channels
            .iter()
            .map(|c| c.unit.as_deref().map(one_line).unwrap_or_default())
            .collect();
        out.push_str(&units.join(&d.to_string()));
        out.push('\n');
    }
    let mut bytes = out.into_bytes();
    let n = recording.len_samples();
    let mut cell = [0u8; FORMAT_F64_MAX_BYTES];
    bytes.reserve(n * recording.channels.len() * 20);
    for i in 0..n {
        for (j, c) in recording.channels.iter().enumerate() {
            if j > 0 {
                bytes.push(delimiter);
            }
            let n = format_f64_bytes(c.samples[i], &mut cell);
            bytes.extend_from_slice(&cell[..n]);
        }
        bytes.push(b'\n');
    }
    bytes
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The std formatting `format_f64` replaced (Display inside [1e-5, 1e16)
    /// and for 0, LowerExp outside).
    fn format_f64_std(x: f64) -> String {
        let a = x.abs();
        if a == 0.0 || (1e-5..1e16).contains(&a) {
            format!("{x}")
        } else {
            format!("{x:e}")
        }
    }

    #[test]
    fn format_f64_matches_std() {
        let mut edges = vec![
            0.0,
            -0.0,
            1.0,
            -3.0,
            0.1,
            1e-5,
            1e-5f64.next_down(),
            1e-5f64.next_up(),
            1e16,
            1e16f64.next_down(),
            1e15,
            123456789012345.6,
            5e-324,
            f64::MIN_POSITIVE,
            f64::MAX,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            0.00001234,
            2.5e-7,
            // Exact ties between two shortest candidates (ryu and std round
            // them differently): 1 + 2^-17 = 1.00000762939453125.
            1.0 + 2f64.powi(-17),
            f64::from_bits(0x42ee_fd01_0aa2_00b4),
            12.001953125,
            // Short exact decimals (whole numbers, k / 512 time stamps).
            4096.0,
            -7.5,
            0.001953125,
            9007199254740991.0,
            9007199254740992.0,
            2f64.powi(-16),
            2f64.powi(-17),
            3.0 * 2f64.powi(-17),
        ];
        // Exact decimals with 20-22 fractional digits (10^frac beyond u64
        // in `format_short_exact`) and with whole parts of many digits.
        for k in 0..2_000 {
            edges.push((2 * k + 43) as f64 * 2f64.powi(-22));
            edges.push(1.0 + k as f64 * 2f64.powi(-20));
            edges.push(-(123_456_789.0 + k as f64 * 2f64.powi(-9)));
        }
        for k in 0..30_000 {
            edges.push(k as f64 / 512.0);
            edges.push(-(k as f64) / 4096.0);
            edges.push(k as f64 * 0.25 + 1e6);
        }
        // Random bit patterns (every exponent) and random values at the
        // magnitudes recordings hold, from a fixed LCG seed.
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..200_000 {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            edges.push(f64::from_bits(state));
            let u = (state >> 11) as f64 / (1u64 << 53) as f64;
            edges.push((u - 0.5) * 10f64.powi((state % 24) as i32 - 8));
        }
        let mut out = String::new();
        for x in edges {
            out.clear();
            format_f64(x, &mut out);
            assert_eq!(out, format_f64_std(x), "bits {:#x}", x.to_bits());
        }
    }

    #[test]
    fn cells_parse() {
        assert_eq!(parse_cell(b" 1.5 ", false), Ok(1.5));
        assert_eq!(parse_cell(b"\"2\"", false), Ok(2.0));
        assert_eq!(parse_cell(b"1,25", true), Ok(1.25));
        assert_eq!(parse_cell(b"1,25", false), Err(CellError::NotNumber));
        assert_eq!(parse_cell(b"NaN", false), Err(CellError::NotFinite));
        assert_eq!(parse_cell(b"-inf", false), Err(CellError::NotFinite));
        assert_eq!(parse_cell(b"", false), Err(CellError::NotNumber));
        assert!(parse_cell(b"-0", false).unwrap().is_sign_negative());
    }

    #[test]
    fn delimiter_detection() {
        assert_eq!(
            detect_numeric_row(b"1,2,3", false),
            Some((Delimiter::Comma, 3, false))
        );
        assert_eq!(
            detect_numeric_row(b"1;2;3", false),
            Some((Delimiter::Semicolon, 3, false))
        );
        assert_eq!(
            detect_numeric_row(b"1,5;2,5", false),
            Some((Delimiter::Semicolon, 2, false))
        );
        assert_eq!(
            detect_numeric_row(b"1\t2,5", false),
            Some((Delimiter::Tab, 2, false))
        );
        assert_eq!(
            detect_numeric_row(b"1  2   3", false),
            Some((Delimiter::Whitespace, 3, false))
        );
        assert_eq!(
            detect_numeric_row(b"1, 2, 3", false),
            Some((Delimiter::Comma, 3, false))
        );
        assert_eq!(detect_numeric_row(b"x,y", false), None);
        assert_eq!(
            detect_numeric_row(b"1,2,", false),
            Some((Delimiter::Comma, 2, true))
        );
        assert_eq!(detect_numeric_row(b"\"1\",\"2\"", false), None);
        assert_eq!(
            detect_numeric_row(b"\"1\",\"2\"", true),
            Some((Delimiter::Comma, 2, false))
        );
    }

    #[test]
    fn shortest_formatting_round_trips() {
        for x in [
            0.0,
            -0.0,
            1.0,
            -1.5,
            0.1,
            1e-300,
            5e-324,
            1e300,
            f64::MAX,
            123456.789,
            1e-5,
            9.99e-6,
        ] {
            let mut s = String::new();
            format_f64(x, &mut s);
            let y: f64 = s.parse().unwrap();
            assert_eq!(x.to_bits(), y.to_bits(), "{x} -> {s}");
        }
    }
}
