//! Runs the HTTP fixtures of `tests/http/*.json` against live servers on 127.0.0.1:0.
//!
//! A fixture is one request (method, path, headers, body from `../shared/` or inline) and the
//! expected status, problem `code` and content type. `"engine": "fake"` fixtures run against
//! the fake engine (HTTP-layer behaviour); `"engine": "model"` fixtures need the real engine
//! and the tiny test model, and cover every file of `../shared/music/`.

use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use duodance_e2e::{repo_root, shared_music, tiny_model_engine, FakeEngine, TestServer};
use serde::Deserialize;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Fixture {
    description: String,
    engine: Engine,
    server: Profile,
    request: FixtureRequest,
    expect: Expect,
}

#[derive(Debug, Deserialize, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
enum Engine {
    Fake,
    Model,
}

/// Server configurations the fixtures run against.
#[derive(Debug, Deserialize, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
#[serde(rename_all = "kebab-case")]
enum Profile {
    Default,
    /// `--api-keys test-key-1,test-key-2`.
    Auth,
    /// `--max-body-bytes 10000`.
    SmallLimits,
}

impl Profile {
    fn args(self) -> &'static [&'static str] {
        match self {
            Profile::Default => &[],
            Profile::Auth => &["--api-keys", "test-key-1,test-key-2"],
            Profile::SmallLimits => &["--max-body-bytes", "10000"],
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FixtureRequest {
    method: String,
    path: String,
    #[serde(default)]
    headers: BTreeMap<String, String>,
    body: Option<Body>,
}

#[derive(Debug, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
enum Body {
    /// A file under `../shared/`, as the raw body.
    File(String),
    /// A file under `../shared/`, as the multipart field `audio`.
    MultipartFile(String),
    /// A multipart form with one text field of this name (and no `audio`).
    MultipartTextField(String),
    Text(String),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Expect {
    status: u16,
    code: Option<String>,
    content_type: Option<String>,
}

fn shared_file(relative: &str) -> PathBuf {
    shared_music().join("..").join(relative)
}

fn load_fixtures() -> Vec<(String, Fixture)> {
    let dir = repo_root().join("tests/http");
    let mut fixtures: Vec<(String, Fixture)> = std::fs::read_dir(&dir)
        .expect("tests/http")
        .map(|entry| entry.expect("dir entry").path())
        .filter(|path| path.extension().is_some_and(|e| e == "json"))
        .map(|path| {
            let text = std::fs::read_to_string(&path).expect("fixture readable");
            let fixture = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            (path.file_stem().unwrap().to_string_lossy().into_owned(), fixture)
        })
        .collect();
    fixtures.sort_by(|a, b| a.0.cmp(&b.0));
    fixtures
}

async fn send(server: &TestServer, request: &FixtureRequest) -> reqwest::Response {
    let method = reqwest::Method::from_bytes(request.method.as_bytes()).expect("method");
    let mut builder = server.client.request(method, server.url(&request.path));
    for (name, value) in &request.headers {
        builder = builder.header(name, value);
    }
    builder = match &request.body {
        None => builder,
        Some(Body::File(path)) => builder.body(std::fs::read(shared_file(path)).expect("shared file")),
        Some(Body::Text(text)) => builder.body(text.clone()),
        Some(Body::MultipartFile(path)) => {
            let bytes = std::fs::read(shared_file(path)).expect("shared file");
            let name = Path::new(path).file_name().unwrap().to_string_lossy().into_owned();
            let part = reqwest::multipart::Part::bytes(bytes).file_name(name);
            builder.multipart(reqwest::multipart::Form::new().part("audio", part))
        }
        Some(Body::MultipartTextField(field)) => {
            builder.multipart(reqwest::multipart::Form::new().text(field.clone(), "not audio"))
        }
    };
    builder.send().await.expect("request sent")
}

/// Checks one answer; `Err` describes the mismatch.
async fn check(name: &str, fixture: &Fixture, response: reqwest::Response) -> Result<(), String> {
    let status = response.status().as_u16();
    let content_type = response.headers().get("content-type").and_then(|v| v.to_str().ok()).unwrap_or("").to_owned();
    let has_request_id = response.headers().contains_key("x-request-id");
    let body = response.bytes().await.map_err(|e| format!("{name}: body: {e}"))?;
    let describe = || {
        format!(
            "{name} ({}): got {status} {content_type} {}",
            fixture.description,
            String::from_utf8_lossy(&body[..body.len().min(300)])
        )
    };
    if status != fixture.expect.status {
        return Err(describe());
    }
    if !has_request_id {
        return Err(format!("{name}: no x-request-id"));
    }
    if let Some(expected) = &fixture.expect.content_type {
        if &content_type != expected {
            return Err(describe());
        }
    }
    if let Some(code) = &fixture.expect.code {
        let problem: serde_json::Value = serde_json::from_slice(&body).map_err(|_| describe())?;
        if problem["code"] != code.as_str() || problem["status"] != status {
            return Err(describe());
        }
    }
    if status == 200 && content_type == "application/json" && fixture.request.path.starts_with("/v1/dances") {
        let dance: serde_json::Value = serde_json::from_slice(&body).map_err(|_| describe())?;
        if !dance["fps"].as_f64().is_some_and(|fps| fps > 0.0) {
            return Err(format!("{name}: a 200 dance without fps: {}", describe()));
        }
    }
    Ok(())
}

async fn run_fixtures(engine: Engine, service: impl Fn() -> Arc<dyn duodance::http::DanceService>) {
    let fixtures: Vec<_> = load_fixtures().into_iter().filter(|(_, f)| f.engine == engine).collect();
    assert!(!fixtures.is_empty());
    let mut profiles: Vec<Profile> = fixtures.iter().map(|(_, f)| f.server).collect();
    profiles.sort();
    profiles.dedup();
    let mut failures = Vec::new();
    for profile in profiles {
        let data = tempfile::tempdir().unwrap();
        let server = TestServer::start(service(), data.path(), profile.args()).await;
        for (name, fixture) in fixtures.iter().filter(|(_, f)| f.server == profile) {
            let response = send(&server, &fixture.request).await;
            if let Err(failure) = check(name, fixture, response).await {
                failures.push(failure);
            }
        }
        server.stop().await.expect("clean stop");
    }
    assert!(failures.is_empty(), "{} fixture(s) failed:\n{}", failures.len(), failures.join("\n"));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn fixtures_of_the_http_layer() {
    run_fixtures(Engine::Fake, || FakeEngine::new(1, 8, Duration::from_millis(1))).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn fixtures_of_every_shared_music_file() {
    run_fixtures(Engine::Model, || tiny_model_engine(2, 8)).await;
}

#[test]
fn every_shared_music_file_has_a_fixture() {
    let referenced: HashSet<PathBuf> = load_fixtures()
        .iter()
        .filter_map(|(_, f)| match &f.request.body {
            Some(Body::File(p) | Body::MultipartFile(p)) if f.engine == Engine::Model => {
                Some(shared_file(p).canonicalize().expect("fixture file exists"))
            }
            _ => None,
        })
        .collect();
    let mut missing = Vec::new();
    for folder in ["tracks", "edge"] {
        for entry in std::fs::read_dir(shared_music().join(folder)).expect("../shared/music") {
            let path = entry.unwrap().path().canonicalize().unwrap();
            if !referenced.contains(&path) {
                missing.push(path.display().to_string());
            }
        }
    }
    assert!(missing.is_empty(), "files of ../shared/music without a model fixture: {missing:?}");
}

#[test]
fn every_fixture_names_a_plausible_expectation() {
    for (name, fixture) in load_fixtures() {
        let status = fixture.expect.status;
        assert!((200..600).contains(&status), "{name}");
        // An error must say which one; a success must not claim a code.
        assert_eq!(status >= 400, fixture.expect.code.is_some(), "{name}");
    }
}
