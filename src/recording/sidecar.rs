//! Per-recording settings in a sidecar file next to the recording:
//! `FILE.gearfault.json` beside `FILE` (the whole file name, extension
//! included, so `a.csv` and `a.wav` in one folder each have their own).
//!
//! A sidecar says what the recording itself cannot: which gearbox file
//! describes the machine, the sampling rate of a headerless export, the
//! input speed and load, the channels to use.
//!
//! # Precedence (one rule, [`resolve_settings`])
//! For every setting a sidecar can carry (gearbox file, sample rate,
//! channels, input speed, input torque): **a value typed explicitly on the
//! command line wins over the sidecar, and the sidecar wins over the
//! built-in default** (a rate stated in the file itself, the estimated
//! speed, the gearbox file's torque, all channels). In a batch an explicit
//! flag applies to every recording and wins over each one's sidecar. A
//! sidecar's sample rate therefore acts as `--sample-rate` when no flag is
//! typed (a file's own rate that disagrees with it is overridden as the
//! flag would, see [`super`]). Both the import path
//! ([`Sidecar::import_options`]) and `gearfault diagnose`
//! (`crate::diagnose::batch`) resolve through [`resolve_settings`].
//!
//! ```json
//! { "format_version": 1, "gearbox": "../nrel-gfd-gearbox.json",
//!   "sample_rate_hz": 12905, "input_speed_rpm": 1800,
//!   "note": "rate inferred from the spectrum, not documented" }
//! ```

use super::ImportOptions;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Appended to a recording's file name to name its sidecar.
pub const SIDECAR_SUFFIX: &str = ".gearfault.json";
/// Sidecar format version this build reads.
pub const SIDECAR_FORMAT_VERSION: u32 = 1;

/// The contents of a sidecar file; every setting optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sidecar {
    /// [`SIDECAR_FORMAT_VERSION`].
    pub format_version: u32,
    /// Gearbox file; a relative path is relative to the sidecar's folder
    /// (resolved by [`read_sidecar`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gearbox: Option<PathBuf>,
    /// Sampling rate, Hz, for files that do not state it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sample_rate_hz: Option<f64>,
    /// Input shaft speed, r/min.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input_speed_rpm: Option<f64>,
    /// Input torque, N m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input_torque_n_m: Option<f64>,
    /// Channels to use, by name or 0-based index (empty: all).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub channels: Vec<String>,
    /// Free text: provenance, what is a hypothesis.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub note: String,
}

/// Errors reading a sidecar; each names the sidecar file.
#[derive(Debug, thiserror::Error)]
pub enum SidecarError {
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: line {line}, column {column}: {message}", path.display())]
    Json {
        path: PathBuf,
        line: usize,
        column: usize,
        message: String,
    },
    #[error("{}: {field} = {found}: expected {expected}", path.display())]
    Invalid {
        path: PathBuf,
        field: &'static str,
        found: String,
        expected: &'static str,
    },
}

/// The sidecar path of a recording: its file name plus [`SIDECAR_SUFFIX`].
///
/// ```
/// use gearfault::recording::sidecar::sidecar_path;
/// use std::path::Path;
/// assert_eq!(sidecar_path(Path::new("data/a.csv.gz")), Path::new("data/a.csv.gz.gearfault.json"));
/// ```
pub fn sidecar_path(recording: &Path) -> PathBuf {
    let mut name = recording.as_os_str().to_owned();
    name.push(SIDECAR_SUFFIX);
    PathBuf::from(name)
}

impl Sidecar {
    /// Parses and validates sidecar JSON; `path` is used in messages only
    /// (relative gearbox paths are left as written).
    ///
    /// # Errors
    /// [`SidecarError::Json`] with line and column, [`SidecarError::Invalid`]
    /// for a wrong version or a non-finite or non-positive rate or speed.
    pub fn from_json_str(text: &str, path: &Path) -> Result<Self, SidecarError> {
        let s: Sidecar = serde_json::from_str(text).map_err(|e| SidecarError::Json {
            path: path.to_path_buf(),
            line: e.line(),
            column: e.column(),
            message: e.to_string(),
        })?;
        let invalid = |field, found: String, expected| SidecarError::Invalid {
            path: path.to_path_buf(),
            field,
            found,
            expected,
        };
        if s.format_version != SIDECAR_FORMAT_VERSION {
            return Err(invalid("format_version", s.format_version.to_string(), "1"));
        }
        let positive = |v: Option<f64>| v.is_none_or(|x| x.is_finite() && x > 0.0);
        if !positive(s.sample_rate_hz) {
            return Err(invalid(
                "sample_rate_hz",
                format!("{:?}", s.sample_rate_hz.unwrap_or_default()),
                "a finite rate above 0 Hz",
            ));
        }
        if !positive(s.input_speed_rpm) {
            return Err(invalid(
                "input_speed_rpm",
                format!("{:?}", s.input_speed_rpm.unwrap_or_default()),
                "a finite speed above 0 r/min",
            ));
        }
        if s.input_torque_n_m.is_some_and(|t| !t.is_finite()) {
            return Err(invalid(
                "input_torque_n_m",
                format!("{:?}", s.input_torque_n_m.unwrap_or_default()),
                "a finite torque",
            ));
        }
        Ok(s)
    }

    /// The settings this sidecar gives (unset fields `None` or empty).
    pub fn settings(&self) -> RecordingSettings {
        RecordingSettings {
            gearbox: self.gearbox.clone(),
            sample_rate_hz: self.sample_rate_hz,
            input_speed_rpm: self.input_speed_rpm,
            input_torque_n_m: self.input_torque_n_m,
            channels: self.channels.clone(),
        }
    }

    /// Import options for a recording with this sidecar: `flags`' rate and
    /// channels where given, else the sidecar's ([`resolve_settings`]: an
    /// explicit flag wins over the sidecar, the sidecar over the default).
    /// `wav_full_scale` has no sidecar key and is taken from `flags`.
    pub fn import_options(&self, flags: &ImportOptions) -> ImportOptions {
        let typed = RecordingSettings {
            sample_rate_hz: flags.sample_rate_hz,
            channels: flags.channels.clone(),
            ..RecordingSettings::default()
        };
        let resolved = resolve_settings(&typed, Some(self)).values;
        ImportOptions {
            sample_rate_hz: resolved.sample_rate_hz,
            channels: resolved.channels,
            ..flags.clone()
        }
    }
}

/// Where a resolved per-recording setting came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SettingSource {
    /// Typed explicitly on the command line.
    Flag,
    /// The recording's sidecar.
    Sidecar,
    /// Neither: the built-in default (the file's own rate, the estimated
    /// speed, the gearbox file's torque, all channels).
    Default,
}

/// The per-recording settings that a command-line flag and a sidecar can
/// both give; `None` (empty for `channels`) means "not given".
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecordingSettings {
    /// Gearbox file (`--gearbox`, sidecar `gearbox`).
    pub gearbox: Option<PathBuf>,
    /// Sampling rate, Hz (`--sample-rate`, `sample_rate_hz`).
    pub sample_rate_hz: Option<f64>,
    /// Input shaft speed, r/min (`--input-rpm`, `input_speed_rpm`).
    pub input_speed_rpm: Option<f64>,
    /// Input torque, N m (`--input-torque`, `input_torque_n_m`).
    pub input_torque_n_m: Option<f64>,
    /// Channels by name or 0-based index (`--channels`, `channels`).
    pub channels: Vec<String>,
}

/// Where each field of a [`ResolvedSettings`] came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SettingSources {
    /// Of [`RecordingSettings::gearbox`].
    pub gearbox: SettingSource,
    /// Of [`RecordingSettings::sample_rate_hz`].
    pub sample_rate_hz: SettingSource,
    /// Of [`RecordingSettings::input_speed_rpm`].
    pub input_speed_rpm: SettingSource,
    /// Of [`RecordingSettings::input_torque_n_m`].
    pub input_torque_n_m: SettingSource,
    /// Of [`RecordingSettings::channels`].
    pub channels: SettingSource,
}

/// The settings of one recording after [`resolve_settings`]; a field still
/// `None` (empty) takes its built-in default downstream.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedSettings {
    /// The winning values.
    pub values: RecordingSettings,
    /// Where each came from.
    pub sources: SettingSources,
}

/// The first given of an explicit flag and a sidecar value, with its source.
fn pick<T>(flag: Option<T>, sidecar: Option<T>) -> (Option<T>, SettingSource) {
    match (flag, sidecar) {
        (Some(v), _) => (Some(v), SettingSource::Flag),
        (None, Some(v)) => (Some(v), SettingSource::Sidecar),
        (None, None) => (None, SettingSource::Default),
    }
}

/// The one precedence rule for per-recording settings, field by field:
/// **an explicit command-line flag wins over the sidecar; the sidecar wins
/// over the built-in default** (a field neither gives stays `None`/empty
/// and takes its default downstream: the file's own rate, the estimated
/// speed, the gearbox file's torque, all channels).
///
/// `flags` holds only what the user typed (no clap defaults: an untyped
/// flag is `None`), the same for every recording of a batch. `sidecar` is
/// the recording's sidecar, if it has one.
pub fn resolve_settings(flags: &RecordingSettings, sidecar: Option<&Sidecar>) -> ResolvedSettings {
    let side = sidecar.map(Sidecar::settings).unwrap_or_default();
    let non_empty = |v: &Vec<String>| (!v.is_empty()).then(|| v.clone());
    let (gearbox, gearbox_src) = pick(flags.gearbox.clone(), side.gearbox);
    let (sample_rate_hz, rate_src) = pick(flags.sample_rate_hz, side.sample_rate_hz);
    let (input_speed_rpm, speed_src) = pick(flags.input_speed_rpm, side.input_speed_rpm);
    let (input_torque_n_m, torque_src) = pick(flags.input_torque_n_m, side.input_torque_n_m);
    let (channels, channels_src) = pick(non_empty(&flags.channels), non_empty(&side.channels));
    ResolvedSettings {
        values: RecordingSettings {
            gearbox,
            sample_rate_hz,
            input_speed_rpm,
            input_torque_n_m,
            channels: channels.unwrap_or_default(),
        },
        sources: SettingSources {
            gearbox: gearbox_src,
            sample_rate_hz: rate_src,
            input_speed_rpm: speed_src,
            input_torque_n_m: torque_src,
            channels: channels_src,
        },
    }
}

/// Reads the sidecar of `recording` if there is one, with a relative
/// gearbox path resolved against the sidecar's folder.
///
/// # Errors
/// As [`Sidecar::from_json_str`]; [`SidecarError::Io`] when the sidecar
/// exists but cannot be read. A missing sidecar is `Ok(None)`.
pub fn read_sidecar(recording: &Path) -> Result<Option<Sidecar>, SidecarError> {
    let path = sidecar_path(recording);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => return Err(SidecarError::Io { path, source }),
    };
    let mut s = Sidecar::from_json_str(&text, &path)?;
    if let Some(g) = &s.gearbox {
        if g.is_relative() {
            let dir = path.parent().unwrap_or(Path::new(""));
            s.gearbox = Some(dir.join(g));
        }
    }
    Ok(Some(s))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Settings with every field given, each value derived from `base` so
    /// that flag and sidecar values differ in every field.
    fn all_given(base: f64, tag: &str) -> RecordingSettings {
        RecordingSettings {
            gearbox: Some(PathBuf::from(format!("{tag}.json"))),
            sample_rate_hz: Some(base),
            input_speed_rpm: Some(base + 1.0),
            input_torque_n_m: Some(base + 2.0),
            channels: vec![tag.to_string()],
        }
    }

    fn sidecar_of(s: &RecordingSettings) -> Sidecar {
        Sidecar {
            format_version: SIDECAR_FORMAT_VERSION,
            gearbox: s.gearbox.clone(),
            sample_rate_hz: s.sample_rate_hz,
            input_speed_rpm: s.input_speed_rpm,
            input_torque_n_m: s.input_torque_n_m,
            channels: s.channels.clone(),
            note: String::new(),
        }
    }

    fn all_sources(src: SettingSource) -> SettingSources {
        SettingSources {
            gearbox: src,
            sample_rate_hz: src,
            input_speed_rpm: src,
            input_torque_n_m: src,
            channels: src,
        }
    }

    #[test]
    fn flag_wins_over_sidecar_in_every_field() {
        let flags = all_given(512.0, "flag");
        let side = sidecar_of(&all_given(256.0, "sidecar"));
        let r = resolve_settings(&flags, Some(&side));
        assert_eq!(r.values, flags);
        assert_eq!(r.sources, all_sources(SettingSource::Flag));
    }

    #[test]
    fn sidecar_wins_over_default_in_every_field() {
        let given = all_given(256.0, "sidecar");
        let r = resolve_settings(&RecordingSettings::default(), Some(&sidecar_of(&given)));
        assert_eq!(r.values, given);
        assert_eq!(r.sources, all_sources(SettingSource::Sidecar));
    }

    #[test]
    fn neither_leaves_the_default() {
        let empty = sidecar_of(&RecordingSettings::default());
        for sidecar in [None, Some(&empty)] {
            let r = resolve_settings(&RecordingSettings::default(), sidecar);
            assert_eq!(r.values, RecordingSettings::default());
            assert_eq!(r.sources, all_sources(SettingSource::Default));
        }
    }

    #[test]
    fn fields_resolve_independently() {
        // Flag gives the rate only, sidecar the speed and channels only.
        let flags = RecordingSettings {
            sample_rate_hz: Some(512.0),
            ..Default::default()
        };
        let side = sidecar_of(&RecordingSettings {
            sample_rate_hz: None,
            input_speed_rpm: Some(35.0),
            channels: vec!["y".into()],
            ..Default::default()
        });
        let r = resolve_settings(&flags, Some(&side));
        assert_eq!(r.values.sample_rate_hz, Some(512.0));
        assert_eq!(r.values.input_speed_rpm, Some(35.0));
        assert_eq!(r.values.channels, ["y"]);
        assert_eq!(r.values.gearbox, None);
        assert_eq!(r.values.input_torque_n_m, None);
        assert_eq!(
            r.sources,
            SettingSources {
                gearbox: SettingSource::Default,
                sample_rate_hz: SettingSource::Flag,
                input_speed_rpm: SettingSource::Sidecar,
                input_torque_n_m: SettingSource::Default,
                channels: SettingSource::Sidecar,
            }
        );
    }

    #[test]
    fn a_zero_torque_flag_is_explicit() {
        // 0 N m is a value (no load), not "unset": it must win.
        let flags = RecordingSettings {
            input_torque_n_m: Some(0.0),
            ..Default::default()
        };
        let side = sidecar_of(&all_given(256.0, "sidecar"));
        let r = resolve_settings(&flags, Some(&side));
        assert_eq!(r.values.input_torque_n_m, Some(0.0));
        assert_eq!(r.sources.input_torque_n_m, SettingSource::Flag);
    }

    #[test]
    fn import_options_follow_the_same_rule() {
        let side = sidecar_of(&all_given(256.0, "sidecar"));
        let typed = ImportOptions {
            sample_rate_hz: Some(512.0),
            channels: vec!["x".into()],
            wav_full_scale: Some(2.0),
            ..ImportOptions::default()
        };
        assert_eq!(side.import_options(&typed), typed);
        let untyped = side.import_options(&ImportOptions::default());
        assert_eq!(untyped.sample_rate_hz, Some(256.0));
        assert_eq!(untyped.channels, ["sidecar"]);
        assert_eq!(untyped.wav_full_scale, None);
    }
}
