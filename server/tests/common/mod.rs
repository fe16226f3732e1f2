//! Helpers of the tests that run the real `duodance` binary: paths, a clip, a live server.
#![allow(dead_code)] // each test binary uses a different subset

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use serde_json::Value;

pub use duodance_test_support::repo_root as repo;

/// A 7-second WAV of the shared music (tests may read `../shared`; the product never does).
pub fn clip() -> Vec<u8> {
    std::fs::read(duodance_test_support::shared_music().join("tracks/short_7s_u8_11k_mono_pygame_house-lo.wav"))
        .unwrap()
}

/// `duodance serve` on the tiny test model, a free loopback port and `data_dir`, with `args`;
/// its URL read from the JSON log.
pub fn start(data_dir: &Path, args: &[&str]) -> (Child, String) {
    start_serving(&repo().join("tests/fixtures/models"), data_dir, args)
}

/// [`start`] with the models of `models_dir`.
pub fn start_serving(models_dir: &Path, data_dir: &Path, args: &[&str]) -> (Child, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_duodance"))
        .args(["serve", "--listen", "127.0.0.1:0", "--workers", "1", "--models-dir"])
        .arg(models_dir)
        .arg("--data-dir")
        .arg(data_dir)
        .args(args)
        .current_dir(repo())
        .env("DUODANCE_LOG_FORMAT", "json")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the release binary starts");
    let stderr = BufReader::new(child.stderr.take().unwrap());
    let (sender, receiver) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in stderr.lines().map_while(Result::ok) {
            let entry: Value = serde_json::from_str(&line).unwrap_or(Value::Null);
            if entry["fields"]["message"] == "listening" {
                let _ = sender.send(entry["fields"]["address"].as_str().unwrap().to_owned());
            }
        }
    });
    let address = receiver.recv_timeout(Duration::from_secs(60)).expect("the server listens within 60 s");
    (child, format!("http://{address}"))
}
