//! Behaviour of the HTTP service that one request cannot show: caching, jobs, progress events,
//! cancellation, idempotency, backpressure, restarts, metrics. Against the fake engine, so no
//! model is needed; live servers on 127.0.0.1:0.

use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use duodance_e2e::{job, problem_code, short_clip, wait_for_end, FakeEngine, TestServer};
use futures_util::StreamExt;
use serde_json::Value;

async fn post(server: &TestServer, path: impl AsRef<str>, body: Vec<u8>) -> reqwest::Response {
    server.client.post(server.url(path.as_ref())).header("content-type", "audio/wav").body(body).send().await.unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_repeated_request_is_served_from_the_store_with_an_etag() {
    let engine = FakeEngine::new(1, 4, Duration::from_millis(1));
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(engine.clone(), data.path(), &[]).await;

    let first = post(&server, "/v1/dances?seed=7", short_clip()).await;
    assert_eq!(first.status(), 200);
    assert_eq!(first.headers()["x-duodance-cache"], "miss");
    assert!(first.headers()["cache-control"].to_str().unwrap().contains("immutable"));
    let etag = first.headers()["etag"].to_str().unwrap().to_owned();
    let first_body = first.bytes().await.unwrap();

    let second = post(&server, "/v1/dances?seed=7", short_clip()).await;
    assert_eq!(second.headers()["x-duodance-cache"], "hit");
    assert_eq!(second.headers()["etag"].to_str().unwrap(), etag);
    assert_eq!(second.bytes().await.unwrap(), first_body);
    assert_eq!(engine.generated.load(Ordering::SeqCst), 1, "the repeat must not generate again");

    let conditional = server
        .client
        .post(server.url("/v1/dances?seed=7"))
        .header("content-type", "audio/wav")
        .header("if-none-match", &etag)
        .body(short_clip())
        .send()
        .await
        .unwrap();
    assert_eq!(conditional.status(), 304);

    // Another seed is another dance; another format of the same dance is another entity.
    let other_seed = post(&server, "/v1/dances?seed=8", short_clip()).await;
    assert_ne!(other_seed.headers()["etag"].to_str().unwrap(), etag);
    let glb = post(&server, "/v1/dances?seed=7&format=glb", short_clip()).await;
    assert_eq!(glb.status(), 200);
    assert_eq!(glb.headers()["content-type"], "model/gltf-binary");
    assert_eq!(glb.headers()["x-duodance-cache"], "hit");
    assert_ne!(glb.headers()["etag"].to_str().unwrap(), etag);
    assert_eq!(engine.generated.load(Ordering::SeqCst), 2);
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_reports_progress_over_sse_and_serves_its_result() {
    let engine = FakeEngine::new(1, 4, Duration::from_millis(30));
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(engine, data.path(), &[]).await;

    let created = post(&server, "/v1/jobs?steps=6&format=bvh&dancer=lead", short_clip()).await;
    assert_eq!(created.status(), 202);
    let location = created.headers()["location"].to_str().unwrap().to_owned();
    let created: Value = created.json().await.unwrap();
    assert_eq!(location, format!("/v1/jobs/{}", created["id"].as_str().unwrap()));

    let events = server.client.get(server.url(&format!("{location}/events"))).send().await.unwrap();
    assert_eq!(events.headers()["content-type"], "text/event-stream");
    let text = events.text().await.unwrap(); // ends after the terminal state
    let states: Vec<Value> = text
        .lines()
        .filter_map(|line| line.strip_prefix("data: "))
        .map(|data| serde_json::from_str(data).unwrap())
        .collect();
    let progress: Vec<f64> = states.iter().map(|s| s["progress"].as_f64().unwrap()).collect();
    assert!(progress.windows(2).all(|w| w[0] <= w[1]), "progress went back: {progress:?}");
    assert_eq!(states.last().unwrap()["state"], "succeeded");
    assert!(states.iter().any(|s| s["state"] == "running"), "{text}");

    // The job's own format (one dancer's BVH) unless the query names another.
    let result = server.client.get(server.url(&format!("{location}/result"))).send().await.unwrap();
    assert_eq!(result.status(), 200);
    assert!(result.headers()["content-type"].to_str().unwrap().starts_with("text/plain"));
    let etag = result.headers()["etag"].to_str().unwrap().to_owned();
    assert!(result.text().await.unwrap().starts_with("HIERARCHY"));
    let json = server.client.get(server.url(&format!("{location}/result?format=json"))).send().await.unwrap();
    assert_eq!(json.headers()["content-type"], "application/json");
    let again = server
        .client
        .get(server.url(&format!("{location}/result")))
        .header("if-none-match", &etag)
        .send()
        .await
        .unwrap();
    assert_eq!(again.status(), 304);
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_canceled_job_stops_and_has_no_result() {
    let engine = FakeEngine::new(1, 4, Duration::from_millis(200));
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(engine.clone(), data.path(), &[]).await;
    let created: Value = post(&server, "/v1/jobs?steps=50", short_clip()).await.json().await.unwrap();
    let id = created["id"].as_str().unwrap();

    let not_yet = server.client.get(server.url(&format!("/v1/jobs/{id}/result"))).send().await.unwrap();
    assert_eq!(problem_code(not_yet).await, (409, "job_not_ready".into()));

    let canceled: Value =
        server.client.delete(server.url(&format!("/v1/jobs/{id}"))).send().await.unwrap().json().await.unwrap();
    assert_eq!(canceled["state"], "canceled");
    assert_eq!(wait_for_end(&server, id).await["state"], "canceled");
    let result = server.client.get(server.url(&format!("/v1/jobs/{id}/result"))).send().await.unwrap();
    assert_eq!(problem_code(result).await, (409, "job_failed".into()));
    // The worker is free again well before the 10 s the 50 steps would take.
    let deadline = Instant::now() + Duration::from_secs(2);
    while duodance::http::DanceService::in_flight(&*engine) > 0 && Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert_eq!(duodance::http::DanceService::in_flight(&*engine), 0);
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_idempotency_key_returns_the_first_job_and_refuses_another_request() {
    let engine = FakeEngine::new(1, 4, Duration::from_millis(1));
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(engine.clone(), data.path(), &[]).await;
    let submit = |seed: u32| {
        server
            .client
            .post(server.url(&format!("/v1/jobs?seed={seed}")))
            .header("content-type", "audio/wav")
            .header("idempotency-key", "order-42")
            .body(short_clip())
            .send()
    };
    let first = submit(1).await.unwrap();
    assert_eq!(first.status(), 202);
    let first: Value = first.json().await.unwrap();
    let retry = submit(1).await.unwrap();
    assert_eq!(retry.status(), 200);
    assert_eq!(retry.json::<Value>().await.unwrap()["id"], first["id"]);
    assert_eq!(problem_code(submit(2).await.unwrap()).await, (409, "idempotency_conflict".into()));
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn beyond_workers_and_queue_requests_are_refused_at_once() {
    // 1 worker, 1 waiting: of 4 simultaneous slow requests, 2 are refused immediately.
    let engine = FakeEngine::new(1, 1, Duration::from_millis(300));
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(engine, data.path(), &[]).await;
    let started = Instant::now();
    let requests = (0..4).map(|seed| post(&server, format!("/v1/dances?seed={seed}&steps=2"), short_clip()));
    let responses = futures_util::future::join_all(requests).await;
    let mut refused = 0;
    for response in responses {
        match response.status().as_u16() {
            200 => {}
            503 => {
                assert_eq!(response.headers()["retry-after"], "2");
                assert_eq!(problem_code(response).await.1, "overloaded");
                refused += 1;
            }
            other => panic!("unexpected status {other}"),
        }
    }
    assert_eq!(refused, 2);
    assert!(started.elapsed() < Duration::from_secs(5));
    // Recovers at once: with the queue empty again a request succeeds.
    assert_eq!(post(&server, "/v1/dances?seed=99&steps=1", short_clip()).await.status(), 200);
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_disconnects_cancels_its_generation() {
    let engine = FakeEngine::new(1, 4, Duration::from_millis(100));
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(engine.clone(), data.path(), &[]).await;
    let impatient = post(&server, "/v1/dances?steps=100", short_clip());
    assert!(tokio::time::timeout(Duration::from_millis(400), impatient).await.is_err());
    let deadline = Instant::now() + Duration::from_secs(2);
    while duodance::http::DanceService::in_flight(&*engine) > 0 && Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert_eq!(duodance::http::DanceService::in_flight(&*engine), 0, "the 10 s generation kept running");
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_synchronous_request_past_its_timeout_gets_504() {
    let engine = FakeEngine::new(1, 4, Duration::from_millis(200));
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(engine, data.path(), &["--request-timeout-s", "1"]).await;
    let response = post(&server, "/v1/dances?steps=50", short_clip()).await;
    assert_eq!(problem_code(response).await, (504, "timeout".into()));
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn finished_jobs_survive_a_restart_and_interrupted_ones_are_failed_and_retryable() {
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(FakeEngine::new(1, 4, Duration::from_millis(1)), data.path(), &[]).await;
    let done: Value = post(&server, "/v1/jobs?seed=1", short_clip()).await.json().await.unwrap();
    let done_id = done["id"].as_str().unwrap().to_owned();
    assert_eq!(wait_for_end(&server, &done_id).await["state"], "succeeded");
    server.stop().await.unwrap();

    // A job still running at shutdown (grace 2 s, the job needs 60 s).
    let server = TestServer::start(FakeEngine::new(1, 4, Duration::from_secs(1)), data.path(), &[]).await;
    let slow: Value = post(&server, "/v1/jobs?seed=2&steps=60", short_clip()).await.json().await.unwrap();
    let slow_id = slow["id"].as_str().unwrap().to_owned();
    server.stop().await.unwrap();

    let server = TestServer::start(FakeEngine::new(1, 4, Duration::from_millis(1)), data.path(), &[]).await;
    let done = job(&server, &done_id).await;
    assert_eq!(done["state"], "succeeded");
    let result = server.client.get(server.url(&format!("/v1/jobs/{done_id}/result"))).send().await.unwrap();
    assert_eq!(result.status(), 200);
    let slow = job(&server, &slow_id).await;
    assert_eq!(slow["state"], "failed");
    assert_eq!(slow["error"]["code"], "interrupted");
    assert_eq!(slow["error"]["retryable"], true);
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_replica_that_starts_leaves_another_replicas_running_job_alone_and_reports_its_progress() {
    // Two servers on one data directory stand for two replicas on one bucket.
    let data = tempfile::tempdir().unwrap();
    let owner = TestServer::start(FakeEngine::new(1, 4, Duration::from_millis(100)), data.path(), &[]).await;
    let created: Value = post(&owner, "/v1/jobs?seed=3&steps=40", short_clip()).await.json().await.unwrap();
    let id = created["id"].as_str().unwrap().to_owned();
    let deadline = Instant::now() + Duration::from_secs(10);
    while job(&owner, &id).await["state"] != "running" {
        assert!(Instant::now() < deadline, "the job never started");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }

    let other = TestServer::start(FakeEngine::new(1, 4, Duration::from_millis(1)), data.path(), &[]).await;
    let events = other.client.get(other.url(&format!("/v1/jobs/{id}/events"))).send().await.unwrap();
    // The owner writes state and progress to the store about once a second.
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let seen = job(&other, &id).await;
        assert_ne!(seen["state"], "failed", "the starting replica failed a live job: {seen}");
        if seen["state"] == "running" && seen["progress"].as_f64().unwrap() > 0.05 {
            break;
        }
        assert!(Instant::now() < deadline, "the other replica never saw progress: {seen}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert_eq!(wait_for_end(&other, &id).await["state"], "succeeded");
    // SSE on the replica that does not run the job follows the store to the end.
    let text = events.text().await.unwrap();
    let states: Vec<Value> = text
        .lines()
        .filter_map(|line| line.strip_prefix("data: "))
        .map(|data| serde_json::from_str(data).unwrap())
        .collect();
    assert_eq!(states.last().unwrap()["state"], "succeeded", "{text}");
    assert!(states.iter().any(|s| s["state"] == "running"), "{text}");
    other.stop().await.unwrap();
    owner.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stalled_upload_gets_408_and_frees_its_upload_slot() {
    let data = tempfile::tempdir().unwrap();
    let args = ["--upload-timeout-s", "1", "--max-concurrent-uploads", "1"];
    let server = TestServer::start(FakeEngine::new(1, 4, Duration::from_millis(1)), data.path(), &args).await;
    // The first kilobyte, then nothing more, ever.
    let head = short_clip()[..1024].to_vec();
    let stalled =
        futures_util::stream::once(async move { Ok::<_, std::io::Error>(head) }).chain(futures_util::stream::pending());
    let response = server
        .client
        .post(server.url("/v1/dances"))
        .header("content-type", "audio/wav")
        .body(reqwest::Body::wrap_stream(stalled))
        .send()
        .await
        .unwrap();
    assert_eq!(problem_code(response).await, (408, "upload_timeout".into()));
    // The only upload slot is free again.
    assert_eq!(post(&server, "/v1/dances", short_clip()).await.status(), 200);
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn metrics_count_requests_stages_and_the_queue() {
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(FakeEngine::new(1, 4, Duration::from_millis(1)), data.path(), &[]).await;
    assert_eq!(post(&server, "/v1/dances", short_clip()).await.status(), 200);
    let _ = server.client.get(server.url("/v1/jobs/0123456789abcdef0123456789abcdef")).send().await.unwrap();
    let text = server.client.get(server.url("/metrics")).send().await.unwrap().text().await.unwrap();
    for expected in [
        r#"duodance_http_requests_total{method="POST",route="/v1/dances",status="200"} 1"#,
        r#"duodance_http_requests_total{method="GET",route="/v1/jobs/{id}",status="404"} 1"#,
        r#"duodance_stage_duration_seconds_count{stage="denoise"} 1"#,
        r#"duodance_stage_duration_seconds_count{stage="encode"} 1"#,
        r#"duodance_generations_total{outcome="ok"} 1"#,
        "duodance_queue_depth 0",
        "duodance_in_flight 0",
    ] {
        assert!(text.contains(expected), "missing `{expected}` in\n{text}");
    }
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn health_readiness_and_models_answer() {
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(FakeEngine::new(1, 4, Duration::from_millis(1)), data.path(), &[]).await;
    let ready = server.client.get(server.url("/readyz")).send().await.unwrap();
    assert_eq!(ready.status(), 200);
    let health: Value = server.client.get(server.url("/healthz")).send().await.unwrap().json().await.unwrap();
    assert_eq!(health["status"], "ok");
    let models: Value = server.client.get(server.url("/v1/models")).send().await.unwrap().json().await.unwrap();
    assert_eq!(models["models"][0]["name"], "fake");
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_on_the_tiny_model_reports_progress_and_serves_every_format() {
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(duodance_e2e::tiny_model_engine(1, 4), data.path(), &[]).await;
    let created = post(&server, "/v1/jobs?steps=3&duration_s=3", short_clip()).await;
    assert_eq!(created.status(), 202);
    let location = created.headers()["location"].to_str().unwrap().to_owned();
    let events =
        server.client.get(server.url(&format!("{location}/events"))).send().await.unwrap().text().await.unwrap();
    let last: Value =
        serde_json::from_str(events.lines().filter_map(|l| l.strip_prefix("data: ")).last().unwrap()).unwrap();
    assert_eq!(last["state"], "succeeded", "{events}");
    assert_eq!(last["progress"], 1.0);
    assert_eq!(last["model"], "tiny-test");
    for (format, content_type) in
        [("json", "application/json"), ("glb", "model/gltf-binary"), ("bvh", "application/zip")]
    {
        let result = server.client.get(server.url(&format!("{location}/result?format={format}"))).send().await.unwrap();
        assert_eq!(result.status(), 200, "{format}");
        assert_eq!(result.headers()["content-type"], content_type);
        assert!(!result.bytes().await.unwrap().is_empty());
    }
    server.stop().await.unwrap();
}

/// The JSON chunk of a GLB (the first chunk, after the 12-byte header and its 8-byte chunk header).
fn glb_json(glb: &[u8]) -> Value {
    let length = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    serde_json::from_slice(&glb[20..20 + length]).unwrap()
}

fn node_names(document: &Value) -> Vec<String> {
    document["nodes"].as_array().unwrap().iter().filter_map(|n| n["name"].as_str().map(String::from)).collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn game_asset_options_shape_the_file_and_stay_with_the_job() {
    let engine = FakeEngine::new(1, 4, Duration::from_millis(1));
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(engine, data.path(), &[]).await;

    // One character on the Mixamo rig with a root bone: bare bone names, the follow absent.
    let lead = post(&server, "/v1/dances?seed=7&format=glb&dancer=lead&rig=mixamo&root_bone=true", short_clip()).await;
    assert_eq!(lead.status(), 200);
    let document = glb_json(&lead.bytes().await.unwrap());
    let names = node_names(&document);
    for expected in ["lead", "root", "mixamorig:Hips", "mixamorig:LeftForeArm", "lead_body"] {
        assert!(names.iter().any(|n| n == expected), "{expected} missing from {names:?}");
    }
    assert!(!names.iter().any(|n| n.starts_with("follow") || n.starts_with("lead_mixamorig")), "{names:?}");
    let animations: Vec<&str> =
        document["animations"].as_array().unwrap().iter().map(|a| a["name"].as_str().unwrap()).collect();
    assert_eq!(animations, ["lead"]);

    // Options a format cannot carry are refused by name.
    for bad in ["format=json&rig=vrm", "format=bvh&root_bone=true", "format=glb&rig=unreal", "format=json&dancer=lead"]
    {
        let refused = post(&server, format!("/v1/dances?seed=7&{bad}"), short_clip()).await;
        assert_eq!(problem_code(refused).await, (400, "invalid_parameter".into()), "{bad}");
    }

    // A job keeps its encoding: its result comes on the VRM rig unless the fetch names a format.
    let created: Value = post(&server, "/v1/jobs?seed=7&format=glb&rig=vrm", short_clip()).await.json().await.unwrap();
    let id = created["id"].as_str().unwrap();
    assert_eq!(created["format"]["rig"], "vrm");
    assert_eq!(wait_for_end(&server, id).await["state"], "succeeded");
    let result = server.client.get(server.url(&format!("/v1/jobs/{id}/result"))).send().await.unwrap();
    let names = node_names(&glb_json(&result.bytes().await.unwrap()));
    assert!(names.iter().any(|n| n == "lead_leftUpperArm") && names.iter().any(|n| n == "follow_hips"), "{names:?}");
    let mixamo = server.client.get(server.url(&format!("/v1/jobs/{id}/result?rig=mixamo"))).send().await.unwrap();
    assert!(node_names(&glb_json(&mixamo.bytes().await.unwrap())).iter().any(|n| n == "follow_mixamorig:Hips"));
    let bvh =
        server.client.get(server.url(&format!("/v1/jobs/{id}/result?format=bvh&dancer=follow"))).send().await.unwrap();
    assert!(
        bvh.text().await.unwrap().starts_with("HIERARCHY\nROOT pelvis"),
        "a fetch naming its format uses its own options"
    );
    server.stop().await.unwrap();
}
