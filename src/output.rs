//! Atomic output files: write to a temporary file beside the target, then
//! rename, so a failed run never leaves a half-written file and never
//! touches an existing one. Plain CSV tables with a JSON metadata file
//! beside them ([`write_csv_table`]) for what gearfault writes.

use serde::Serialize;
use std::io::{BufWriter, Write};
use std::path::Path;

/// Writes `path` atomically: `write` fills a buffered temporary file in the
/// same directory, which is renamed over `path` only if `write` succeeds.
///
/// # Errors
/// [`crate::Error::Output`] naming `path` when the directory is not writable,
/// `write` fails, or the rename fails; the target is then left untouched.
pub fn write_atomically<F>(path: &Path, write: F) -> Result<(), crate::Error>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    let fail = |message: String| crate::Error::Output {
        path: path.to_path_buf(),
        message,
    };
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let tmp = tempfile::Builder::new()
        .prefix(".gearfault-")
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(|e| {
            fail(format!(
                "cannot create a temporary file in {}: {e}",
                dir.display()
            ))
        })?;
    {
        let mut writer = BufWriter::new(tmp.as_file());
        write(&mut writer).map_err(|e| fail(format!("cannot write: {e}")))?;
        writer
            .flush()
            .map_err(|e| fail(format!("cannot write: {e}")))?;
    }
    set_default_permissions(tmp.as_file())
        .map_err(|e| fail(format!("cannot set permissions: {e}")))?;
    tmp.as_file()
        .sync_all()
        .map_err(|e| fail(format!("cannot sync: {e}")))?;
    tmp.persist(path)
        .map_err(|e| fail(format!("cannot rename into place: {}", e.error)))?;
    Ok(())
}

/// Appended to a CSV output's file name to name its JSON metadata file
/// (`out.csv` -> `out.csv.meta.json`): what a plain table cannot carry.
pub const META_SUFFIX: &str = ".meta.json";
/// Schema of the metadata file.
pub const OUTPUT_META_SCHEMA: &str = "gearfault.output/1";

/// One column of a CSV output.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ColumnMeta {
    /// Column name as in the header, without the unit.
    pub name: String,
    /// Unit of the values (also in the header as `name [unit]`).
    pub unit: Option<String>,
}

/// The JSON metadata written beside a CSV output ([`META_SUFFIX`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OutputMeta {
    /// [`OUTPUT_META_SCHEMA`].
    pub schema: &'static str,
    /// The CSV file's name.
    pub file: String,
    /// What the rows are: `"recording"` (one row per sample) or a spectrum
    /// kind (`"amplitude spectrum"`, ...; one row per frequency bin).
    pub kind: String,
    /// Sampling rate of a recording, Hz.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sample_rate_hz: Option<f64>,
    /// Bin spacing of a spectrum, Hz.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub freq_step_hz: Option<f64>,
    /// Data rows (the header excluded).
    pub rows: usize,
    /// The columns, the index column (time or frequency) first.
    pub columns: Vec<ColumnMeta>,
    /// Where the data came from.
    pub source: String,
    /// Key/value metadata of the input, in order.
    pub metadata: Vec<(String, String)>,
}

/// The metadata file of a CSV output: `path` with [`META_SUFFIX`] appended.
pub fn meta_path(path: &Path) -> std::path::PathBuf {
    let mut name = path.as_os_str().to_os_string();
    name.push(META_SUFFIX);
    name.into()
}

/// A header cell `name [unit]`, quoted when needed (RFC 4180).
fn header_cell(c: &ColumnMeta) -> String {
    let text = match &c.unit {
        Some(u) if !u.is_empty() => format!("{} [{u}]", c.name),
        _ => c.name.clone(),
    };
    let text: String = text
        .chars()
        .map(|ch| if ch == '\n' || ch == '\r' { ' ' } else { ch })
        .collect();
    if text.contains([',', '"']) || text.trim() != text || text.is_empty() {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text
    }
}

/// Writes a plain CSV table that `pandas.read_csv(path)` reads with its
/// defaults (and `numpy.loadtxt(path, delimiter=",", skiprows=1)`): one
/// header row (`name [unit]` cells), then one row per index value, comma
/// delimited, numbers in shortest round-trip notation, no comment or units
/// lines. Column 0 is `index(k)` (time or frequency); the other columns
/// are `columns`. The metadata goes to [`meta_path`] as JSON. Both files
/// are written atomically, the metadata first.
///
/// # Errors
/// [`crate::Error::Output`] naming the file; non-finite values and
/// columns of unequal length are refused before anything is written.
pub fn write_csv_table(
    path: &Path,
    index: &dyn Fn(usize) -> f64,
    columns: &[&[f64]],
    meta: &OutputMeta,
) -> Result<(), crate::Error> {
    let fail = |message: String| crate::Error::Output {
        path: path.to_path_buf(),
        message,
    };
    let rows = meta.rows;
    if meta.columns.len() != columns.len() + 1 {
        return Err(fail(format!(
            "{} column names for {} columns plus the index",
            meta.columns.len(),
            columns.len()
        )));
    }
    for (k, c) in columns.iter().enumerate() {
        if c.len() != rows {
            return Err(fail(format!(
                "column {} has {} rows, expected {rows}",
                meta.columns[k + 1].name,
                c.len()
            )));
        }
        if let Some(i) = c.iter().position(|v| !v.is_finite()) {
            return Err(fail(format!(
                "column {} row {i} is {}: expected finite values",
                meta.columns[k + 1].name,
                c[i]
            )));
        }
    }
    let json = serde_json::to_string_pretty(meta).map_err(|e| fail(e.to_string()))?;
    write_atomically(&meta_path(path), |w| {
        w.write_all(json.as_bytes())?;
        w.write_all(b"\n")
    })?;
    write_atomically(path, |w| {
        let header: Vec<String> = meta.columns.iter().map(header_cell).collect();
        w.write_all(header.join(",").as_bytes())?;
        w.write_all(b"\n")?;
        // Rows are formatted into one chunk written when full: a few large
        // writes instead of a buffered write per row (a 50 s recording is
        // 25,600 rows, 2.1 MB; BufWriter passes chunks this large straight
        // to the file). Each cell is formatted straight into the chunk at
        // a cursor, with room for the longest cell and its separator.
        const CELL: usize = crate::recording::csv::FORMAT_F64_MAX_BYTES;
        // Room checked before each cell: its separator, the cell and the
        // row's newline (2 bytes besides the cell).
        let mut chunk = vec![0u8; CSV_CHUNK_BYTES + CELL + 2];
        let mut pos = 0;
        for k in 0..rows {
            for (j, x) in std::iter::once(index(k))
                .chain(columns.iter().map(|c| c[k]))
                .enumerate()
            {
                if pos + CELL + 2 > chunk.len() {
                    w.write_all(&chunk[..pos])?;
                    pos = 0;
                }
                if j > 0 {
                    chunk[pos] = b',';
                    pos += 1;
                }
                let cell: &mut [u8; CELL] = (&mut chunk[pos..pos + CELL])
                    .try_into()
                    .expect("a slice of CELL bytes");
                pos += crate::recording::csv::format_f64_bytes(x, cell);
            }
            chunk[pos] = b'\n';
            pos += 1;
        }
        w.write_all(&chunk[..pos])
    })
}

/// Size at which [`write_csv_table`] writes its formatted rows, bytes: 64
/// KiB, 33 writes for a 50 s recording instead of 245 of BufWriter's 8
/// KiB (256 KiB, 9 writes, cost 48 more fresh pages, each a page fault,
/// than the 24 writes it saved: docs/model.md "Speed").
const CSV_CHUNK_BYTES: usize = 1 << 16;

/// Temporary files are created 0600; a finished output gets the mode an
/// ordinary `File::create` would give it (0666 less the umask, read here as
/// the conventional 022 since reading the umask would change it).
#[cfg(unix)]
fn set_default_permissions(file: &std::fs::File) -> std::io::Result<()> {
    use std::os::unix::fs::PermissionsExt;
    /// rw-r--r--: what `File::create` gives under the common umask 022.
    const OUTPUT_FILE_MODE: u32 = 0o644;
    file.set_permissions(std::fs::Permissions::from_mode(OUTPUT_FILE_MODE))
}

#[cfg(not(unix))]
fn set_default_permissions(_file: &std::fs::File) -> std::io::Result<()> {
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_write_leaves_existing_file_untouched() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.csv");
        std::fs::write(&target, "precious").unwrap();
        let result = write_atomically(&target, |w| {
            w.write_all(b"partial")?;
            Err(std::io::Error::other("simulated failure"))
        });
        assert!(result.is_err());
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "precious");
        let leftovers = std::fs::read_dir(dir.path()).unwrap().count();
        assert_eq!(leftovers, 1, "temporary file must be cleaned up");
    }

    #[test]
    fn successful_write_replaces_file() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.csv");
        write_atomically(&target, |w| w.write_all(b"new")).unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new");
    }
}
