//! `docs/manifest.schema.json` and the server's manifest loader agree: every shipped manifest
//! passes both, and a manifest broken in a field both check is refused by both (model-export
//! validates every manifest it writes against the same schema).

use duodance_inference::manifest::Manifest;
use duodance_test_support::repo_root;
use serde_json::{json, Value};

fn schema() -> jsonschema::Validator {
    let text = std::fs::read_to_string(repo_root().join("docs/manifest.schema.json")).unwrap();
    jsonschema::draft202012::new(&serde_json::from_str(&text).unwrap()).expect("a valid JSON Schema")
}

fn manifests() -> Vec<(String, Value)> {
    let mut dirs: Vec<_> =
        std::fs::read_dir(repo_root().join("server/models")).unwrap().map(|e| e.unwrap().path()).collect();
    dirs.sort();
    dirs.push(repo_root().join("tests/fixtures/models/tiny-test"));
    dirs.iter()
        .map(|dir| {
            let text = std::fs::read_to_string(dir.join("manifest.json")).unwrap();
            (dir.file_name().unwrap().to_string_lossy().into_owned(), serde_json::from_str(&text).unwrap())
        })
        .collect()
}

#[test]
fn every_shipped_manifest_passes_the_schema_and_the_loader() {
    let schema = schema();
    for (name, manifest) in manifests() {
        let errors: Vec<String> = schema.iter_errors(&manifest).map(|e| format!("{}: {e}", e.instance_path)).collect();
        assert!(errors.is_empty(), "{name}: {errors:?}");
        Manifest::from_json(&manifest.to_string()).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

#[test]
fn a_field_broken_for_both_is_refused_by_both() {
    let schema = schema();
    let (_, tiny) = manifests().pop().unwrap();
    let cases: [(&str, Value); 9] = [
        ("/format_version", json!(2)),
        ("/features/fps", json!(25)),
        ("/motion/dims_per_dancer", json!(261)),
        ("/motion/dancers", json!(["follow", "lead"])),
        ("/sampler/eta", json!(1.5)),
        ("/sampler/steps", json!(0)),
        ("/diffusion/prediction", json!("eps")),
        ("/normalizer/motion_std", json!(vec![1.0; 523])),
        ("/graphs/denoiser/outputs", json!({})),
    ];
    for (pointer, value) in cases {
        let mut broken = tiny.clone();
        *broken.pointer_mut(pointer).unwrap() = value;
        assert!(!schema.is_valid(&broken), "the schema accepts {pointer}");
        assert!(Manifest::from_json(&broken.to_string()).is_err(), "the loader accepts {pointer}");
    }
}
