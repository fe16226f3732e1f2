//! `loop=true` over HTTP, on the real engine (tiny test model): the dance comes back one frame
//! shorter, closed into a loop whose seam is measured in the document and no larger than the
//! largest step inside the clip; refused with a given lead.

use duodance_e2e::{post_dance, short_clip, tiny_model_engine, TestServer};
use duodance_export::read_json;
use duodance_motion::looping::seam_and_largest_step;
use reqwest::multipart::{Form, Part};
use serde_json::Value;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_looped_dance_has_a_seam_no_larger_than_its_largest_step() {
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(tiny_model_engine(1, 4), data.path(), &[]).await;
    let free = post_dance(&server, "steps=2&seed=4").await;
    let looped = post_dance(&server, "steps=2&seed=4&loop=true").await;

    let document: Value = serde_json::from_slice(&looped).unwrap();
    let record = &document["generation"]["loop"];
    let (seam, step) = (record["seam_m"].as_f64().unwrap(), record["largest_step_m"].as_f64().unwrap());
    println!("{record}");
    assert!(seam <= step, "{record}");
    let free_document: Value = serde_json::from_slice(&free).unwrap();
    assert!(free_document["generation"].get("loop").is_none(), "an unlooped dance records no loop");
    assert!(document["generation"]["cleanup"].is_object(), "the closed motion is cleaned");

    let (free, looped) = (read_json(&free, 100_000).unwrap(), read_json(&looped, 100_000).unwrap());
    assert_eq!(looped.frame_count(), free.frame_count() - 1);
    // A loop lasts its period, frame_count / fps (the glTF animations' closing key): as long as
    // the unlooped dance of the same song.
    assert_eq!(document["duration_s"].as_f64().unwrap() as f32, looped.frame_count() as f32 / looped.fps);
    assert_eq!(document["duration_s"], free_document["duration_s"]);
    // The record is the measure of the motion as written (to its 1e-5 m rounding).
    let (measured_seam, measured_step) = seam_and_largest_step(&looped);
    assert!((measured_seam as f64 - seam).abs() < 1e-4 && (measured_step as f64 - step).abs() < 1e-4);

    // A given lead comes back as sent, so it cannot be closed into a loop.
    let form = Form::new()
        .part("audio", Part::bytes(short_clip()).file_name("clip.wav"))
        .part("lead", Part::bytes(serde_json::to_vec(&free_document).unwrap()).file_name("lead.json"));
    let refused =
        server.client.post(server.url("/v1/dances?steps=2&seed=5&loop=true")).multipart(form).send().await.unwrap();
    assert_eq!(refused.status(), 400);
    let problem: Value = refused.json().await.unwrap();
    assert_eq!(problem["code"], "invalid_parameter", "{problem}");
    assert!(problem["detail"].as_str().unwrap().contains("loop"), "{problem}");
    server.stop().await.unwrap();
}
