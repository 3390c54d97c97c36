//! Replays the malformed-input corpus in tests/malformed/ (made by
//! make_corpus.py there): every file must fail to import with a message
//! naming the file, the expected line or sample, and what was expected
//! (manifest.tsv). Every corpus file must be listed.

use gearfault::recording::{read_path, ImportOptions};
use std::collections::BTreeSet;
use std::path::Path;

fn options(spec: &str) -> ImportOptions {
    let mut o = ImportOptions::default();
    if spec == "-" {
        return o;
    }
    for pair in spec.split_whitespace() {
        let (k, v) = pair.split_once('=').expect("key=value");
        match k {
            "rate" => o.sample_rate_hz = Some(v.parse().unwrap()),
            "channels" => o.channels = v.split(';').map(String::from).collect(),
            "scale" => o.wav_full_scale = Some(v.parse().unwrap()),
            _ => panic!("unknown option {k}"),
        }
    }
    o
}

#[test]
fn every_malformed_file_gives_a_located_error() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/malformed");
    let manifest = std::fs::read_to_string(dir.join("manifest.tsv")).unwrap();
    let mut listed = BTreeSet::new();
    let mut checked = 0;
    for row in manifest
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
    {
        let cols: Vec<&str> = row.split('\t').collect();
        assert_eq!(cols.len(), 4, "manifest row {row:?}");
        let (file, opts, location, fragment) = (cols[0], cols[1], cols[2], cols[3]);
        listed.insert(file.to_string());
        let path = dir.join(file);
        let result = read_path(&path, &options(opts));
        let err = match result {
            Ok(r) => panic!(
                "{file}: imported {} samples, expected an error",
                r.len_samples()
            ),
            Err(e) => e.to_string(),
        };
        assert!(
            err.starts_with(&format!("{}: ", path.display())),
            "{file}: {err}"
        );
        if location != "-" {
            assert!(
                err.contains(&format!("{location}:"))
                    || err.contains(&format!("{location},"))
                    || err.contains(&format!("{location} "))
                    || err.contains(&format!("({location})")),
                "{file}: expected {location:?} in {err}"
            );
        }
        assert!(
            err.contains(fragment),
            "{file}: expected {fragment:?} in {err}"
        );
        checked += 1;
    }
    assert!(checked >= 25);
    for entry in std::fs::read_dir(&dir).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        if name != "manifest.tsv" && name != "make_corpus.py" {
            assert!(
                listed.contains(&name),
                "{name} is in the corpus but not in manifest.tsv"
            );
        }
    }
}
