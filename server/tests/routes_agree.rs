//! The command line and the HTTP service are two routes to one engine: the same song, seed,
//! model and options give byte-identical dance documents, the model's guidance schedule (its
//! `early_guidance` for the first steps) included. Runs the real binary on a shipped model, copied
//! with an early guidance added to its manifest's sampler (no shipped model has one).

mod common;

use std::time::Duration;

use common::{repo, start_serving};
use serde_json::Value;

const MODEL: &str = "salsa-mel-rhythm-tempo";
const SONG: &str = "../shared/music/tracks/short_6s_22k_mono_chromium-bsu_music-game.wav";

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cli_and_http_give_the_same_dance_with_the_models_schedule() {
    let song = repo().join(SONG);
    let work = std::env::temp_dir().join(format!("duodance-routes-{}", std::process::id()));
    let models = work.join("models");
    let model = models.join(MODEL);
    std::fs::create_dir_all(&model).unwrap();
    for entry in std::fs::read_dir(repo().join("server/models").join(MODEL)).unwrap() {
        let path = entry.unwrap().path();
        std::fs::copy(&path, model.join(path.file_name().unwrap())).unwrap();
    }
    let manifest_path = model.join("manifest.json");
    let mut manifest: Value = serde_json::from_slice(&std::fs::read(&manifest_path).unwrap()).unwrap();
    manifest["sampler"]["early_guidance"] = serde_json::json!({ "min_t": 700, "weight": 9.0 });
    std::fs::write(&manifest_path, serde_json::to_vec(&manifest).unwrap()).unwrap();
    let cli_out = work.join("cli.json");
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_duodance"))
        .args(["generate", "--model", MODEL, "--steps", "4", "--seed", "3", "--threads", "1", "--models-dir"])
        .arg(&models)
        .arg("--out")
        .arg(&cli_out)
        .arg(&song)
        .current_dir(repo())
        .stderr(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let from_cli = std::fs::read(&cli_out).unwrap();

    let (mut server, url) = start_serving(&models, &work.join("data"), &["--intra-op-threads", "1"]);
    let client = reqwest::Client::builder().timeout(Duration::from_secs(120)).build().unwrap();
    let answer = client
        .post(format!("{url}/v1/dances?model={MODEL}&steps=4&seed=3"))
        .body(std::fs::read(&song).unwrap())
        .send()
        .await
        .unwrap();
    let status = answer.status();
    let from_http = answer.bytes().await.unwrap().to_vec();
    server.kill().unwrap();
    server.wait().unwrap();
    let _ = std::fs::remove_dir_all(&work);
    assert_eq!(status, 200, "{}", String::from_utf8_lossy(&from_http));

    let sampler = |bytes: &[u8]| serde_json::from_slice::<Value>(bytes).unwrap()["generation"]["sampler"].clone();
    assert!(sampler(&from_http)["early_guidance"].is_object(), "HTTP dropped the schedule: {}", sampler(&from_http));
    assert_eq!(sampler(&from_http), sampler(&from_cli));
    assert!(from_http == from_cli, "the two routes gave different dances for the same inputs");
}
