//! Text helpers shared by the importers: preamble key/value lines,
//! sampling-rate keys with units, header names with embedded units, time
//! column names.

/// Keys (normalised: lower case, `_`/`-` as spaces, units stripped) that
/// state a sampling frequency.
const RATE_KEYS: &[&str] = &[
    "sample rate",
    "sampling rate",
    "sampling frequency",
    "sample frequency",
    "samplerate",
    "sample rate hz",
    "sampling rate hz",
    "fs",
    "sr",
    "hz",
    "sample freq",
    "samples per second",
    "scan rate",
    "acquisition rate",
    "采样频率",
    "采样率",
];

/// Keys that state a sampling interval instead (rate = 1 / interval).
const INTERVAL_KEYS: &[&str] = &[
    "sample interval",
    "sampling interval",
    "sample period",
    "sampling period",
    "dt",
    "delta t",
    "time step",
    // Memory recorders and oscilloscopes (Yokogawa/Hioki "INTERVAL", LabVIEW
    // "Delta_X", Tektronix/Rigol "Sample Interval", Keysight "XINC"/"X Increment").
    "interval",
    "delta x",
    "x increment",
    "xincrement",
    "xinc",
    "increment",
    "time interval",
    "time resolution",
    "horizontal interval",
    "采样间隔",
];

/// Keys stating the unit of the horizontal (time) axis, which an interval
/// without a unit of its own is in ("HORZUNITS", "S").
const HORIZONTAL_UNIT_KEYS: &[&str] = &[
    "horzunits",
    "horz units",
    "horizontal units",
    "horizontal unit",
    "x unit",
    "x units",
    "x unit label",
    "xunits",
];

/// Lines that only mark where the data starts (neither header nor metadata).
const DATA_MARKERS: &[&str] = &[
    "data",
    "[data]",
    "data:",
    "#data",
    "begin data",
    "start data",
    "[measurement data]",
    "***end_of_header***",
];

/// True when a line is a data marker (`DATA`, `"DATA"`, `[Data]`, ...),
/// optionally quoted and followed by empty cells.
pub(crate) fn is_data_marker(line: &[u8]) -> bool {
    let text = String::from_utf8_lossy(line);
    let t = text
        .trim()
        .trim_end_matches([',', ';', '\t', ' '])
        .trim()
        .trim_matches('"')
        .trim()
        .to_ascii_lowercase();
    DATA_MARKERS.contains(&t.as_str())
}

/// Keys (normalised as [`RATE_KEYS`]) stating the unit of the samples, for
/// every channel without one of its own ("VERTUNITS", "G").
const VERTICAL_UNIT_KEYS: &[&str] = &[
    "vertunits",
    "vert units",
    "vertical units",
    "vertical unit",
    "y unit",
    "y units",
    "y unit label",
    "yunits",
    "unit",
    "units",
];

/// If `key: value` names the unit of the samples, that unit.
pub(crate) fn vertical_unit(key: &str, value: &str) -> Option<String> {
    let v = value.trim().trim_matches('"').trim();
    (VERTICAL_UNIT_KEYS.contains(&normalise_key(key).as_str())
        && !v.is_empty()
        && looks_like_unit(v))
    .then(|| v.to_string())
}

/// If `key: value` names the unit of the time axis, the multiplier to s.
pub(crate) fn horizontal_unit_s(key: &str, value: &str) -> Option<f64> {
    HORIZONTAL_UNIT_KEYS
        .contains(&normalise_key(key).as_str())
        .then(|| time_unit_s(value))
        .flatten()
}

/// Splits a trailing unit off a name: `x [m/s^2]`, `x (g)`, `x in g`.
pub(crate) fn split_unit(name: &str) -> (String, Option<String>) {
    let t = name.trim();
    for (open, close) in [('[', ']'), ('(', ')'), ('{', '}')] {
        if let Some(stripped) = t.strip_suffix(close) {
            if let Some(i) = stripped.rfind(open) {
                let base = stripped[..i].trim();
                let unit = stripped[i + open.len_utf8()..].trim();
                if !base.is_empty() && !unit.is_empty() {
                    return (base.to_string(), Some(unit.to_string()));
                }
            }
        }
    }
    (t.to_string(), None)
}

/// Normalises a key for matching: lower case, `_`, `-`, `.` as spaces,
/// collapsed whitespace, a trailing `:` removed.
fn normalise_key(key: &str) -> String {
    let lower: String = key
        .trim()
        .trim_end_matches(':')
        .chars()
        .map(|c| match c {
            '_' | '-' | '.' => ' ',
            c => c.to_ascii_lowercase(),
        })
        .collect();
    lower.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Multiplier from a frequency unit to Hz.
fn freq_unit_hz(unit: &str) -> Option<f64> {
    match unit.trim().to_ascii_lowercase().as_str() {
        "" | "hz" | "s/s" | "sa/s" | "sps" | "1/s" | "samples/s" => Some(1.0),
        "khz" | "ks/s" | "ksa/s" | "ksps" => Some(1e3),
        "mhz" | "ms/s" | "msa/s" | "msps" => Some(1e6),
        _ => None,
    }
}

/// Multiplier from a time unit to s.
pub(crate) fn time_unit_s(unit: &str) -> Option<f64> {
    match unit.trim().to_ascii_lowercase().as_str() {
        "" | "s" | "sec" | "secs" | "second" | "seconds" => Some(1.0),
        "ms" | "msec" => Some(1e-3),
        "us" | "µs" | "μs" | "usec" => Some(1e-6),
        "ns" => Some(1e-9),
        _ => None,
    }
}

/// Splits `"10 kHz"`, `"10kHz"`, `"10,5 Hz"` into a number and a unit.
fn number_and_unit(value: &str) -> Option<(f64, String)> {
    let v = value.trim();
    let end = v
        .char_indices()
        .find(|&(_, c)| !(c.is_ascii_digit() || matches!(c, '.' | ',' | '+' | '-' | 'e' | 'E')))
        .map_or(v.len(), |(i, _)| i);
    // An 'e' may start a unit word rather than an exponent; back off until it parses.
    let mut cut = end;
    while cut > 0 {
        let num = v[..cut].replace(',', ".");
        if let Ok(x) = num.parse::<f64>() {
            return Some((x, v[cut..].trim().to_string()));
        }
        cut -= 1;
        while cut > 0 && !v.is_char_boundary(cut) {
            cut -= 1;
        }
    }
    None
}

/// If `key: value` states the sampling rate (or interval), returns the rate
/// in Hz, or `Err(text)` when the key is a rate key but the value is not a
/// number with a known unit. `None` for other keys.
///
/// Keys are matched case-insensitively with `_`/`-` as spaces: "Sample
/// rate", "sampling frequency", "sampling rate", "fs", "sample_rate_hz",
/// "采样频率", or an interval ("dt", "sample interval"). Units in the key
/// (`Fs [kHz]`) or the value (`12.8 kHz`, `1 ms`) are applied.
///
/// ```
/// use gearfault::recording::parse_rate_entry;
/// assert_eq!(parse_rate_entry("Sampling Frequency", "12.8 kHz"), Some(Ok(12800.0)));
/// assert_eq!(parse_rate_entry("sample_rate_hz", "512"), Some(Ok(512.0)));
/// assert_eq!(parse_rate_entry("dt [ms]", "2"), Some(Ok(500.0)));
/// assert_eq!(parse_rate_entry("operator", "J. Smith"), None);
/// ```
pub fn parse_rate_entry(key: &str, value: &str) -> Option<Result<f64, String>> {
    parse_rate_entry_in(key, value, 1.0)
}

/// [`parse_rate_entry`] with the time unit (multiplier to s) that an
/// interval without a unit of its own is in (from a `HORZUNITS` line).
pub(crate) fn parse_rate_entry_in(
    key: &str,
    value: &str,
    default_interval_s: f64,
) -> Option<Result<f64, String>> {
    let (base, key_unit) = split_unit(key);
    let mut k = normalise_key(&base);
    let mut key_unit = key_unit.unwrap_or_default();
    let is_rate = |k: &str| RATE_KEYS.contains(&k);
    let is_interval = |k: &str| INTERVAL_KEYS.contains(&k);
    if !is_rate(&k) && !is_interval(&k) {
        // "sample rate hz", "dt s": a unit written as the last word of the key.
        if let Some((head, last)) = k.rsplit_once(' ') {
            if (is_rate(head) && freq_unit_hz(last).is_some())
                || (is_interval(head) && time_unit_s(last).is_some())
            {
                key_unit = last.to_string();
                k = head.to_string();
            }
        }
    }
    let interval = is_interval(&k);
    if !is_rate(&k) && !interval {
        return None;
    }
    let bad = || Err(value.trim().to_string());
    let Some((x, value_unit)) = number_and_unit(value) else {
        return Some(bad());
    };
    let unit = if value_unit.is_empty() {
        key_unit.as_str()
    } else {
        value_unit.as_str()
    };
    Some(if interval {
        let default = if unit.is_empty() {
            Some(default_interval_s)
        } else {
            None
        };
        match default.or_else(|| time_unit_s(unit)) {
            Some(s) => Ok(1.0 / (x * s)),
            None => bad(),
        }
    } else {
        match freq_unit_hz(unit) {
            Some(hz) => Ok(x * hz),
            None => bad(),
        }
    })
}

/// True if a header name denotes a time column; returns the multiplier to s.
/// Names: time, t, times, time_s, seconds, sec, s, timestamp, zeit, temps,
/// 时间, with the unit from the name (`time_ms`, `time [ms]`).
pub(crate) fn time_column_scale(name: &str, unit: Option<&str>) -> Option<f64> {
    let k = normalise_key(name);
    let (base, suffix_unit) = match k.rsplit_once(' ') {
        Some((h, u)) if time_unit_s(u).is_some() => (h.to_string(), u.to_string()),
        _ => (k.clone(), String::new()),
    };
    let named = matches!(
        base.as_str(),
        "time" | "t" | "times" | "timestamp" | "zeit" | "temps" | "tiempo" | "时间"
    ) || matches!(k.as_str(), "seconds" | "sec" | "s" | "time s");
    if !named {
        return None;
    }
    let u = unit.unwrap_or(suffix_unit.as_str());
    time_unit_s(u)
}

/// Splits a preamble line (comment marker already removed) into key and
/// value at the first `:` or `=`, else the first tab, `;` or `,`. A line
/// with no separator is stored as (`comment`, line).
pub(crate) fn split_key_value(line: &str) -> (String, String) {
    let t = line.trim();
    let unquote = |s: &str| s.trim().trim_matches('"').trim().to_string();
    let first = |seps: &[char]| t.find(seps);
    if let Some(i) = first(&[':', '=', '：']) {
        let sep_len = t[i..].chars().next().map_or(1, char::len_utf8);
        return (unquote(&t[..i]), unquote(&t[i + sep_len..]));
    }
    if let Some(i) = first(&['\t', ';', ',']) {
        let rest = t[i + 1..].trim_matches(|c| c == ',' || c == ';' || c == '\t');
        return (unquote(&t[..i]), unquote(rest));
    }
    ("comment".to_string(), t.to_string())
}

/// True when a line is a key/value pair with `:` or `=` (so not a header).
pub(crate) fn has_key_value_separator(line: &str) -> bool {
    line.find([':', '=', '：']).is_some_and(|i| i > 0)
}

/// True when a cell of a row after the header looks like a unit: empty, or
/// a short token of unit characters, optionally bracketed.
pub(crate) fn looks_like_unit(cell: &str) -> bool {
    let c = cell.trim();
    let c = c
        .strip_prefix(['[', '('])
        .and_then(|s| s.strip_suffix([']', ')']))
        .unwrap_or(c);
    c.chars().count() <= 16
        && c.chars()
            .all(|ch| ch.is_alphanumeric() || "/^*·.%°µμ²³-_ ".contains(ch))
}

/// Content sniff for extension-less files: mostly printable text.
pub(crate) fn looks_like_text(bytes: &[u8]) -> bool {
    let head = &bytes[..bytes.len().min(4096)];
    let text = head
        .iter()
        .filter(|&&b| b >= 0x20 || b == b'\n' || b == b'\r' || b == b'\t' || b >= 0x80)
        .count();
    !head.contains(&0) && text * 100 >= head.len() * 95
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_keys_and_units() {
        for (k, v, hz) in [
            ("Sample Rate", "512 Hz", 512.0),
            ("sampling rate", "12,8 kHz", 12800.0),
            ("FS", "2048", 2048.0),
            ("Sampling frequency (kHz)", "25.6", 25600.0),
            ("采样频率", "1000Hz", 1000.0),
            ("sample_rate_hz", "1e3", 1000.0),
            ("dt", "0.5 ms", 2000.0),
        ] {
            assert_eq!(parse_rate_entry(k, v), Some(Ok(hz)), "{k}: {v}");
        }
        assert_eq!(parse_rate_entry("fs", "fast"), Some(Err("fast".into())));
        assert_eq!(
            parse_rate_entry("fs", "5 parsecs"),
            Some(Err("5 parsecs".into()))
        );
        assert_eq!(parse_rate_entry("date", "2024"), None);
    }

    #[test]
    fn units_in_names() {
        assert_eq!(split_unit("x [m/s^2]"), ("x".into(), Some("m/s^2".into())));
        assert_eq!(split_unit(" y (g) "), ("y".into(), Some("g".into())));
        assert_eq!(split_unit("a1"), ("a1".into(), None));
        assert_eq!(split_unit("(g)"), ("(g)".into(), None));
    }

    #[test]
    fn time_names() {
        assert_eq!(time_column_scale("Time", None), Some(1.0));
        assert_eq!(time_column_scale("time_ms", None), Some(1e-3));
        assert_eq!(time_column_scale("t", Some("ms")), Some(1e-3));
        assert_eq!(time_column_scale("x", None), None);
        assert_eq!(time_column_scale("time", Some("furlongs")), None);
    }
}
