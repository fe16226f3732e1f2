//! Motion given with a request (multipart parts `lead` and `prefix`, query `prefix_s`): reactive
//! mode and continuation on the tiny test model, and every way a given dance is refused, on the
//! fake engine. Live servers on 127.0.0.1:0.

use std::time::{Duration, Instant};

use duodance_e2e::{short_clip, tiny_model_engine, FakeEngine, TestServer};
use duodance_export::{read_json, synthetic::synthetic_duet, ExportOptions, Format};
use duodance_motion::Dance;
use reqwest::multipart::{Form, Part};
use serde_json::{json, Value};

/// A multipart form: the clip as `audio`, then `parts` (name, JSON bytes).
fn form(parts: &[(&str, &[u8])]) -> Form {
    let audio = Part::bytes(short_clip()).file_name("clip.wav").mime_str("audio/wav").unwrap();
    parts.iter().fold(Form::new().part("audio", audio), |form, (name, bytes)| {
        let part = Part::bytes(bytes.to_vec()).file_name(format!("{name}.json")).mime_str("application/json").unwrap();
        form.part(name.to_string(), part)
    })
}

async fn post_form(server: &TestServer, path: &str, parts: &[(&str, &[u8])]) -> reqwest::Response {
    server.client.post(server.url(path)).multipart(form(parts)).send().await.unwrap()
}

/// `(status, code, detail)` of a problem+json answer.
async fn problem(response: reqwest::Response) -> (u16, String, String) {
    let status = response.status().as_u16();
    assert_eq!(response.headers()["content-type"], "application/problem+json", "status {status}");
    let body: Value = response.json().await.unwrap();
    (status, body["code"].as_str().unwrap().to_owned(), body["detail"].as_str().unwrap().to_owned())
}

fn read(bytes: &[u8]) -> Dance {
    read_json(bytes, 100_000).expect("the service writes readable dances")
}

/// The largest distance between corresponding points, metres.
fn farthest(a: &[[f32; 3]], b: &[[f32; 3]]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(p, q)| (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f32>().sqrt()).fold(0.0, f32::max)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn reactive_mode_dances_the_given_lead_and_generates_a_follow() {
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(tiny_model_engine(1, 4), data.path(), &[]).await;
    // 6 s: 181 frames, three stitched windows.
    let first = server
        .client
        .post(server.url("/v1/dances?seed=1&steps=2&duration_s=6"))
        .header("content-type", "audio/wav")
        .body(short_clip())
        .send()
        .await
        .unwrap();
    assert_eq!(first.status(), 200);
    let lead_document = first.bytes().await.unwrap();
    let given = read(&lead_document);

    let reactive = |seed: u32| {
        let (server, lead) = (&server, &lead_document[..]);
        async move { post_form(server, &format!("/v1/dances?seed={seed}&steps=2&duration_s=6"), &[("lead", lead)]).await }
    };
    let a = reactive(2).await;
    assert_eq!(a.status(), 200);
    assert_eq!(a.headers()["x-duodance-cache"], "miss");
    let a_bytes = a.bytes().await.unwrap();
    let (a, b) = (read(&a_bytes), read(&reactive(3).await.bytes().await.unwrap()));
    for dance in [&a, &b] {
        assert_eq!(dance.frame_count(), 181);
        // Exactly as sent, in the caller's frame (the JSON's 1e-5 m rounding aside).
        let moved = farthest(&dance.lead.positions, &given.lead.positions);
        assert!(moved < 2e-5, "the given lead moved by {moved} m");
    }
    let apart = farthest(&a.follow.positions, &b.follow.positions);
    assert!(apart > 0.01, "the follow must depend on the seed (differs by {apart} m)");
    // The given dance is part of the request's identity: the same request is the same result.
    let again = reactive(2).await;
    assert_eq!(again.headers()["x-duodance-cache"], "hit");
    assert_eq!(again.bytes().await.unwrap(), a_bytes);
    server.stop().await.unwrap();
}

/// Polls a job until it leaves queued/running (or 60 s pass: a test failure).
async fn finished(server: &TestServer, location: &str) -> Value {
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let job: Value = server.client.get(server.url(location)).send().await.unwrap().json().await.unwrap();
        if !matches!(job["state"].as_str(), Some("queued" | "running")) || Instant::now() > deadline {
            return job;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_continues_a_dance_from_its_last_seconds() {
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(tiny_model_engine(1, 4), data.path(), &[]).await;
    let before = server
        .client
        .post(server.url("/v1/dances?seed=5&steps=2&duration_s=3"))
        .header("content-type", "audio/wav")
        .body(short_clip())
        .send()
        .await
        .unwrap()
        .bytes()
        .await
        .unwrap();
    let created =
        post_form(&server, "/v1/jobs?seed=6&steps=2&duration_s=4&prefix_s=0.5", &[("prefix", &before[..])]).await;
    assert_eq!(created.status(), 202);
    let location = created.headers()["location"].to_str().unwrap().to_owned();
    let job = finished(&server, &location).await;
    assert_eq!(job["state"], "succeeded", "{job}");
    assert_eq!(job["options"]["prefix_s"], 0.5);
    let after = server.client.get(server.url(&format!("{location}/result?format=json"))).send().await.unwrap();
    let (before, after) = (read(&before), read(&after.bytes().await.unwrap()));
    assert_eq!(after.frame_count(), 121);
    // 0.5 s = the last 15 of the 91 frames start the new dance, where they were.
    for (kept, continued) in [(&before.lead, &after.lead), (&before.follow, &after.follow)] {
        let moved = farthest(&continued.positions[..15 * 22], &kept.positions[76 * 22..91 * 22]);
        assert!(moved < 1e-3, "the prefix moved by {moved} m");
    }
    server.stop().await.unwrap();
}

/// A JSON document of the synthetic duet, `frames` long, edited by `edit`.
fn document(frames: usize, edit: impl FnOnce(&mut Value)) -> Vec<u8> {
    let bytes = duodance_export::encode(&synthetic_duet(frames), Format::Json, &ExportOptions::default()).unwrap();
    let mut value: Value = serde_json::from_slice(&bytes).unwrap();
    edit(&mut value);
    serde_json::to_vec(&value).unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_unusable_dance_is_a_422_that_names_the_problem() {
    let data = tempfile::tempdir().unwrap();
    // 2 s of audio at most: given dances of up to 61 frames.
    let server =
        TestServer::start(FakeEngine::new(1, 8, Duration::from_millis(1)), data.path(), &["--max-audio-s", "2"]).await;
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("not JSON", short_clip(), "not JSON"),
        ("another JSON document", br#"{"asset": {"version": "2.0"}}"#.to_vec(), "not a dance document"),
        ("another format", document(10, |d| d["format"] = json!("bvh")), "`format`"),
        ("a newer version", document(10, |d| d["format_version"] = json!(2)), "format_version"),
        ("in place", document(10, |d| d["root_motion"] = json!("in_place")), "in_place"),
        ("60 fps", document(10, |d| d["fps"] = json!(60)), "`fps` is 60"),
        (
            "other joints",
            document(10, |d| d["dancers"]["lead"]["skeleton"]["joint_names"][0] = json!("hips")),
            "joint_names",
        ),
        (
            "a ragged row",
            document(10, |d| d["dancers"]["follow"]["positions"][3] = json!([0.0, 1.0])),
            "follow.positions row 3 has 2 numbers",
        ),
        ("a missing row", document(10, |d| d["frame_count"] = json!(11)), "has 10 rows, expected 11"),
        (
            "a number beyond f32",
            document(10, |d| d["dancers"]["lead"]["rotations"][1][0] = json!(1e39)),
            "out of range",
        ),
        (
            "a finite number no position can be",
            document(10, |d| d["dancers"]["lead"]["positions"][2][1] = json!(1e38)),
            "lead.positions row 2 has a number out of range",
        ),
        ("too many frames", document(62, |_| {}), "at most 61"),
    ];
    let mut failures = Vec::new();
    for (path, part) in [("/v1/dances", "lead"), ("/v1/jobs", "prefix")] {
        for (label, bytes, detail) in &cases {
            let answer = problem(post_form(&server, path, &[(part, bytes.as_slice())]).await).await;
            let named = answer.2.contains(&format!("`{part}`")) && answer.2.contains(detail);
            if answer.0 != 422 || answer.1 != "invalid_motion" || !named {
                failures
                    .push(format!("{path} {part}, {label}: {answer:?}, expected 422 invalid_motion naming {detail:?}"));
            }
        }
    }
    // A usable document is accepted by both.
    let longest = document(61, |_| {});
    assert_eq!(post_form(&server, "/v1/dances", &[("lead", longest.as_slice())]).await.status(), 200);
    assert_eq!(post_form(&server, "/v1/jobs", &[("prefix", longest.as_slice())]).await.status(), 202);
    server.stop().await.unwrap();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn parts_and_prefix_seconds_that_do_not_fit_together_are_refused() {
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(
        FakeEngine::new(1, 8, Duration::from_millis(1)),
        data.path(),
        &["--max-motion-bytes", "200000"],
    )
    .await;
    let short = document(10, |_| {});
    let dance = short.as_slice();
    let cases: Vec<(&str, Vec<(&str, &[u8])>, (u16, &str), &str)> = vec![
        ("/v1/dances", vec![("lead", dance), ("prefix", dance)], (400, "invalid_parameter"), "`prefix`"),
        ("/v1/dances?prefix_s=1", vec![], (400, "invalid_parameter"), "`prefix_s`"),
        ("/v1/jobs?prefix_s=1", vec![("lead", dance)], (400, "invalid_parameter"), "`prefix_s`"),
        ("/v1/dances?prefix_s=5.5", vec![("prefix", dance)], (400, "invalid_parameter"), "`prefix_s`"),
        ("/v1/jobs?prefix_s=0", vec![("prefix", dance)], (400, "invalid_parameter"), "`prefix_s`"),
        ("/v1/dances", vec![("leed", dance)], (400, "invalid_parameter"), "unknown part `leed`"),
        ("/v1/dances", vec![("lead", dance), ("lead", dance)], (400, "invalid_parameter"), "`lead`"),
    ];
    let mut failures = Vec::new();
    for (path, parts, (status, code), detail) in &cases {
        let answer = problem(post_form(&server, path, parts).await).await;
        if (answer.0, answer.1.as_str()) != (*status, *code) || !answer.2.contains(detail) {
            failures.push(format!("{path} {:?}: {answer:?}", parts.iter().map(|p| p.0).collect::<Vec<_>>()));
        }
    }
    // 200 kB per dance document: a 120-frame dance (about 280 kB) is too large.
    let large = document(120, |_| {});
    let answer = problem(post_form(&server, "/v1/dances", &[("lead", large.as_slice())]).await).await;
    assert_eq!((answer.0, answer.1.as_str()), (413, "payload_too_large"), "{answer:?}");
    // A prefix with the default prefix_s is well.
    assert_eq!(post_form(&server, "/v1/dances", &[("prefix", dance)]).await.status(), 200);
    server.stop().await.unwrap();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_idempotency_key_is_bound_to_the_given_dance_too() {
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(FakeEngine::new(1, 8, Duration::from_millis(1)), data.path(), &[]).await;
    let submit = |parts: Vec<(&'static str, Vec<u8>)>| {
        let borrowed: Vec<(&str, &[u8])> = parts.iter().map(|(n, b)| (*n, b.as_slice())).collect();
        server
            .client
            .post(server.url("/v1/jobs?seed=1"))
            .header("idempotency-key", "reactive-7")
            .multipart(form(&borrowed))
            .send()
    };
    let lead = document(20, |_| {});
    let first = submit(vec![("lead", lead.clone())]).await.unwrap();
    assert_eq!(first.status(), 202);
    let id = first.json::<Value>().await.unwrap()["id"].clone();
    let retry = submit(vec![("lead", lead.clone())]).await.unwrap();
    assert_eq!(retry.status(), 200);
    assert_eq!(retry.json::<Value>().await.unwrap()["id"], id);
    for other in [vec![("lead", document(21, |_| {}))], vec![("prefix", lead)], vec![]] {
        let answer = problem(submit(other).await.unwrap()).await;
        assert_eq!((answer.0, answer.1.as_str()), (409, "idempotency_conflict"));
    }
    server.stop().await.unwrap();
}
