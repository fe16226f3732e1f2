//! Uploads and parameters crafted to crash the service, sent to a live server running the real
//! engine (tiny test model, one worker): each is a typed 4xx, and the service keeps serving.

use duodance_e2e::{problem_code, shared_music, tiny_model_engine, wait_for_end, TestServer};
use serde_json::{json, Value};

fn aac_fixture() -> Vec<u8> {
    std::fs::read(shared_music().join("tracks/swing_openmsx_moo-moo-boogie_aac_30s.m4a")).unwrap()
}

/// The fixture with the entry count of its first `table` box set to 2³²−1 (a demuxer that
/// preallocates from it asks for 32 GiB and aborts the process).
fn huge_count(table: &[u8; 4]) -> Vec<u8> {
    let mut bytes = aac_fixture();
    let at = bytes.windows(4).position(|w| w == table).unwrap();
    bytes[at + 8..at + 12].copy_from_slice(&[0xff; 4]);
    bytes
}

/// A mono float WAV at 15,360 Hz, the feature rate (no resampler runs), of `samples`, with the
/// plain 44-byte `WAVE_FORMAT_IEEE_FLOAT` header (the test-support writer, hound, writes the
/// extensible one): non-finite samples must be refused whichever header carries them.
fn float_wav_at_feature_rate(samples: &[f32]) -> Vec<u8> {
    let rate = 15_360u32;
    let data: Vec<u8> = samples.iter().flat_map(|s| s.to_le_bytes()).collect();
    let mut out = b"RIFF".to_vec();
    out.extend_from_slice(&(36 + data.len() as u32).to_le_bytes());
    out.extend_from_slice(b"WAVEfmt ");
    for (value, bytes) in [(16u32, 4), (3, 2), (1, 2), (rate, 4), (rate * 4, 4), (4, 2), (32, 2)] {
        out.extend_from_slice(&value.to_le_bytes()[..bytes]);
    }
    out.extend_from_slice(b"data");
    out.extend_from_slice(&(data.len() as u32).to_le_bytes());
    out.extend_from_slice(&data);
    out
}

async fn post(server: &TestServer, path: &str, body: Vec<u8>) -> reqwest::Response {
    server
        .client
        .post(server.url(path))
        .header("content-type", "application/octet-stream")
        .body(body)
        .send()
        .await
        .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn crafted_uploads_are_typed_errors_and_the_service_survives_them() {
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(tiny_model_engine(1, 4), data.path(), &[]).await;
    let tone: Vec<f32> = (0..15_360 * 3).map(|i| (i as f32 * 0.18).sin() * 0.5).collect();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("M4A stts count 2^32-1", huge_count(b"stts"), "corrupt"),
        ("M4A stsc count 2^32-1", huge_count(b"stsc"), "corrupt"),
        ("all-NaN float WAV at 15,360 Hz", float_wav_at_feature_rate(&vec![f32::NAN; tone.len()]), "corrupt"),
        (
            "float WAV at 15,360 Hz × 1e38",
            float_wav_at_feature_rate(&tone.iter().map(|s| s * 1e38).collect::<Vec<_>>()),
            "corrupt",
        ),
    ];
    let mut failures = Vec::new();
    for (label, body, code) in &cases {
        let answer = problem_code(post(&server, "/v1/dances?steps=2", body.clone()).await).await;
        if answer != (422, code.to_string()) {
            failures.push(format!("/v1/dances, {label}: {answer:?}, expected 422 {code}"));
        }
        // A job decodes on the worker: accepted, then failed with the same code, not retryable.
        let created = post(&server, "/v1/jobs?steps=2", body.clone()).await;
        let ended = match created.status().as_u16() {
            202 => wait_for_end(&server, created.json::<Value>().await.unwrap()["id"].as_str().unwrap()).await,
            status => json!({"state": format!("HTTP {status}")}),
        };
        if ended["state"] != "failed" || ended["error"]["code"] != *code || ended["error"]["retryable"] != false {
            failures.push(format!("/v1/jobs, {label}: {ended}, expected failed {code}"));
        }
    }
    // A time past the song: finite, so it passes the parameter check, and once indexed past the
    // samples (a worker panic, 500).
    for start_s in ["1.3e15", "3.4e38"] {
        let answer =
            problem_code(post(&server, &format!("/v1/dances?steps=2&start_s={start_s}"), aac_fixture()).await).await;
        if answer.1 != "invalid_parameter" || answer.0 >= 500 {
            failures.push(format!("start_s={start_s}: {answer:?}, expected invalid_parameter"));
        }
    }
    // Still serving after all of it: the clean file dances.
    let dance = post(&server, "/v1/dances?steps=2&duration_s=3", aac_fixture()).await;
    assert_eq!(dance.status(), 200);
    let dance: Value = dance.json().await.unwrap();
    assert!(dance["frame_count"].as_u64().unwrap() >= 89, "{}", dance["frame_count"]);
    server.stop().await.unwrap();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
