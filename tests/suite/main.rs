//! The integration tests, one test binary (`cargo test --test suite`).
//!
//! Each file here was its own test binary, each linking the whole library
//! and instantiating the generic code it used (rustfft's planners alone
//! cost about a minute per binary that called them) again: folded into one
//! binary the suite compiles that once and links once. A test's path is
//! its old file name, so `cargo test --test suite detection_rates::` runs
//! what `cargo test --test detection_rates` ran, and one ignored test is
//! `cargo test --test suite -- --ignored --exact detection_rates::rates_table`.
//!
//! The helpers are declared here once: `common` (the binary, repository
//! paths, synthetic recordings), `generator` (the independent recording
//! generator of issue 9), `tracking_support` (speed-profile signals) and
//! `plots_support` (the SVG/HTML well-formedness checker).

mod common;
mod generator;
mod plots_support;
mod tracking_support;

mod analysis_dynamics;
mod baseline_cli;
mod baseline_nrel;
mod baseline_rates;
mod denoise_cli;
mod denoise_props;
mod denoise_pywt;
mod detection_rates;
mod diagnose_batch;
mod diagnose_cli;
mod diagnose_decision_rule;
mod diagnose_library;
mod diagnose_nrel;
mod evidence_null;
mod evidence_time_domain;
mod fixtures_examples;
mod fixtures_recording;
mod fixtures_regenerate;
mod html_chromium;
mod html_report;
mod indicators_analytic;
mod indicators_errors;
mod indicators_reference;
mod model_cli;
mod model_integrator;
mod model_orbit;
mod model_orbit_cli;
mod model_paper;
mod model_params;
mod model_periodic;
mod model_scipy;
mod model_tiled;
mod paper_claims;
mod plots_extremes;
mod plots_render;
mod recording_cli;
mod recording_csv;
mod recording_formats;
mod recording_fuzz;
mod recording_malformed;
mod recording_outputs;
mod recording_recorder;
mod recording_roundtrip;
mod recording_units;
mod recording_wav;
mod recording_window;
mod report_diagnosis_html;
mod sidebands_am;
mod sidecar_precedence;
mod simulate_cli;
mod spectrum_oracle;
mod synthesis_filters;
mod synthesis_recording;
mod tracking_diagnose;
mod tracking_estimate;
mod tracking_resample;
mod tracking_tacho;
mod validate_fixtures;
mod validate_model;
mod validate_rates;
mod validate_windowed;
