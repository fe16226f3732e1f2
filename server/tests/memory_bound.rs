//! Peak memory of the real service while 16 clients send hostile dance documents at once, read
//! from `/proc/<pid>/status` (VmHWM, the resident high-water mark) against the bound that
//! `--max-motion-bytes` documents: idle + uploads × (3 × audio limit + 7 × document limit): a
//! body arrives into a buffer that grows by doubling (≤ 3× while it moves), and a document is read
//! in at most 6 bytes per byte beside its own (duodance-export's tests/document_memory.rs).

mod common;

use std::time::Duration;

use common::{clip, start};
use serde_json::{json, Value};

const UPLOADS: usize = 16;
const MOTION_LIMIT: usize = 8 << 20;
const AUDIO_LIMIT: usize = 1 << 20;

fn status_kib(pid: u32, field: &str) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let line = status.lines().find(|line| line.starts_with(field)).unwrap();
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

/// `document` with the lead's `field` replaced by `rows` copies of `row`, as long as fits the limit.
fn hostile(document: &Value, field: &str, row: Value) -> Vec<u8> {
    let row_bytes = serde_json::to_vec(&row).unwrap().len() + 1;
    let rest = serde_json::to_vec(document).unwrap().len();
    let rows = (MOTION_LIMIT - rest - 4096) / row_bytes;
    let mut document = document.clone();
    document["dancers"]["lead"][field] = Value::Array(vec![row; rows]);
    serde_json::to_vec(&document).unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sixteen_hostile_documents_at_once_stay_within_the_documented_bound() {
    let data = tempfile_dir();
    let limits = [
        "--max-motion-bytes".to_string(),
        MOTION_LIMIT.to_string(),
        "--max-body-bytes".to_string(),
        AUDIO_LIMIT.to_string(),
        "--max-uploads-per-ip".to_string(),
        UPLOADS.to_string(),
    ];
    let (mut server, url) = start(&data, &limits.iter().map(String::as_str).collect::<Vec<_>>());
    let client = reqwest::Client::builder().timeout(Duration::from_secs(120)).build().unwrap();
    let real: Value =
        client.post(format!("{url}/v1/dances?steps=2")).body(clip()).send().await.unwrap().json().await.unwrap();
    let zeros = json!(vec![0; 88]);
    let shapes = [
        hostile(&real, "rotations", zeros),
        hostile(&real, "positions", json!([])),
        hostile(&real, "root_translation", json!([0, 0, 0])),
    ];
    let idle_kib = status_kib(server.id(), "VmRSS:");
    let requests = (0..UPLOADS).map(|i| {
        let form = reqwest::multipart::Form::new()
            .part("audio", reqwest::multipart::Part::bytes(clip()).file_name("clip.wav"))
            .part("lead", reqwest::multipart::Part::bytes(shapes[i % shapes.len()].clone()).file_name("lead.json"));
        client.post(format!("{url}/v1/dances?steps=2")).multipart(form).send()
    });
    let answers = futures_util::future::join_all(requests).await;
    let peak_kib = status_kib(server.id(), "VmHWM:");
    server.kill().unwrap();
    server.wait().unwrap();
    let _ = std::fs::remove_dir_all(&data);
    let statuses: Vec<u16> = answers.into_iter().map(|answer| answer.unwrap().status().as_u16()).collect();
    assert!(statuses.iter().all(|&s| s == 422 || s == 503), "{statuses:?}");
    let bound_kib = idle_kib + (UPLOADS * (3 * AUDIO_LIMIT + 7 * MOTION_LIMIT) / 1024) as u64;
    println!(
        "idle {idle_kib} KiB, peak {peak_kib} KiB (+{} MiB) under {UPLOADS} hostile 8 MiB documents; bound {bound_kib} KiB; answers {statuses:?}",
        (peak_kib - idle_kib) / 1024
    );
    assert!(peak_kib <= bound_kib, "peak {peak_kib} KiB over the bound {bound_kib} KiB");
}

fn tempfile_dir() -> std::path::PathBuf {
    std::env::temp_dir().join(format!("duodance-memory-{}", std::process::id()))
}
