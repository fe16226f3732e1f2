//! The service under storage faults: a full disk (a small tmpfs), damaged results and job
//! records, retries of failed jobs with their `Idempotency-Key`, and jobs of several API keys.
//! Against the fake engine, so no model is needed; live servers on 127.0.0.1:0.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use duodance_e2e::{problem_code, short_clip, wait_for_end, FakeEngine, TestServer};
use serde_json::Value;

fn post(server: &TestServer, path: &str) -> reqwest::RequestBuilder {
    server.client.post(server.url(path)).header("content-type", "audio/wav").body(short_clip())
}

async fn get(server: &TestServer, path: &str) -> reqwest::Response {
    server.client.get(server.url(path)).send().await.unwrap()
}

/// Polls `/readyz` until it answers `status` (or 10 s pass: a test failure).
async fn wait_for_readiness(server: &TestServer, status: u16) {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let answer = get(server, "/readyz").await.status().as_u16();
        if answer == status {
            return;
        }
        assert!(Instant::now() < deadline, "/readyz stayed {answer}, expected {status}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

fn result_file(data: &Path, result_key: &str) -> PathBuf {
    data.join(format!("results/{result_key}.dance.json"))
}

/// Every temporary file of the store under `dir`.
fn temp_files(dir: &Path) -> Vec<PathBuf> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let path = entry.path();
        if path.is_dir() {
            found.extend(temp_files(&path));
        } else if entry.file_name().to_string_lossy().starts_with(".tmp-") {
            found.push(path);
        }
    }
    found
}

/// A tmpfs of `size` mounted on a fresh directory, unmounted when dropped.
struct Tmpfs {
    dir: tempfile::TempDir,
}

impl Tmpfs {
    /// `None` where mounting is not allowed (not root, no CAP_SYS_ADMIN, a sandbox).
    fn mount(size: &str) -> Option<Self> {
        let dir = tempfile::tempdir().unwrap();
        let mounted = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(dir.path())
            .output()
            .map(|out| out.status.success())
            .unwrap_or(false);
        mounted.then_some(Self { dir })
    }

    fn path(&self) -> &Path {
        self.dir.path()
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(self.dir.path()).status();
    }
}

/// Fills the file system of `dir` to the last byte with the file `filler`.
fn fill(dir: &Path) -> PathBuf {
    let path = dir.join("filler");
    let mut file = std::fs::File::create(&path).unwrap();
    // Large writes until one fails, then ever smaller ones for the last partial page.
    let mut chunk = 64 * 1024;
    while chunk > 0 {
        if file.write_all(&vec![0; chunk]).is_err() {
            chunk /= 2;
        }
    }
    let _ = file.sync_all();
    path
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_disk_answers_503_fails_readiness_and_recovers_once_freed_without_a_restart() {
    let Some(tmpfs) = Tmpfs::mount("2m") else {
        // Written past the test harness's capture, so a run shows the skip.
        let _ = writeln!(
            std::io::stderr().lock(),
            "SKIPPED a_full_disk_answers_503_fails_readiness_and_recovers_once_freed_without_a_restart: \
             `mount -t tmpfs` is not allowed here (run as root to include the full-disk test)"
        );
        return;
    };
    let data = tmpfs.path();
    let engine = FakeEngine::new(1, 4, Duration::from_millis(1));
    let server = TestServer::start(engine.clone(), data, &[]).await;
    assert_eq!(post(&server, "/v1/dances?seed=1").send().await.unwrap().status(), 200);
    wait_for_readiness(&server, 200).await;

    let filler = fill(data);
    assert_eq!(problem_code(post(&server, "/v1/jobs?seed=3").send().await.unwrap()).await.1, "storage_unavailable");
    assert_eq!(temp_files(data), Vec::<PathBuf>::new(), "a failed write left its temporary file");
    wait_for_readiness(&server, 503).await;
    // Once the store is known to take no writes, a sync request is refused before it generates.
    let generated = engine.generated.load(Ordering::SeqCst);
    let refused = post(&server, "/v1/dances?seed=2").send().await.unwrap();
    assert_eq!(refused.headers().get("retry-after").map(|v| v.to_str().unwrap()), Some("2"));
    assert_eq!(problem_code(refused).await, (503, "storage_unavailable".into()));
    assert_eq!(engine.generated.load(Ordering::SeqCst), generated, "generated a dance it could not store");
    // What is stored is still served.
    assert_eq!(post(&server, "/v1/dances?seed=1").send().await.unwrap().headers()["x-duodance-cache"], "hit");

    // A restart on the full disk: the server starts, not ready.
    server.stop().await.unwrap();
    let server = TestServer::start(engine.clone(), data, &[]).await;
    assert_eq!(get(&server, "/healthz").await.status(), 200);
    wait_for_readiness(&server, 503).await;

    std::fs::remove_file(filler).unwrap();
    wait_for_readiness(&server, 200).await;
    let dance = post(&server, "/v1/dances?seed=2").send().await.unwrap();
    assert_eq!(dance.status(), 200);
    let job: Value = post(&server, "/v1/jobs?seed=3").send().await.unwrap().json().await.unwrap();
    assert_eq!(wait_for_end(&server, job["id"].as_str().unwrap()).await["state"], "succeeded");
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_damaged_result_is_never_served_and_the_same_request_makes_it_again() {
    let engine = FakeEngine::new(1, 4, Duration::from_millis(1));
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(engine.clone(), data.path(), &[]).await;

    // Synchronous: a truncated result is generated again, then served from the store.
    let first = post(&server, "/v1/dances?seed=5").send().await.unwrap();
    let key = first.headers()["x-duodance-result"].to_str().unwrap().to_owned();
    let body = first.bytes().await.unwrap();
    let file = result_file(data.path(), &key);
    let stored = std::fs::read(&file).unwrap();
    std::fs::write(&file, &stored[..stored.len() / 2]).unwrap();
    let again = post(&server, "/v1/dances?seed=5").send().await.unwrap();
    assert_eq!(again.status(), 200);
    assert_eq!(again.headers()["x-duodance-cache"], "miss");
    assert_eq!(again.bytes().await.unwrap(), body);
    assert_eq!(engine.generated.load(Ordering::SeqCst), 2);
    assert_eq!(post(&server, "/v1/dances?seed=5").send().await.unwrap().headers()["x-duodance-cache"], "hit");

    // A job: its damaged result fails it (retryable); its Idempotency-Key then makes a new one.
    let submit = || post(&server, "/v1/jobs?seed=6").header("idempotency-key", "order-6").send();
    let job: Value = submit().await.unwrap().json().await.unwrap();
    let id = job["id"].as_str().unwrap().to_owned();
    assert_eq!(wait_for_end(&server, &id).await["state"], "succeeded");
    let file = result_file(data.path(), job["result_key"].as_str().unwrap());
    let mut stored = std::fs::read(&file).unwrap();
    // The same length, one digit changed: still a dance, only the digest tells.
    let digit = stored.iter().rposition(|b| (b'1'..=b'8').contains(b)).unwrap();
    stored[digit] += 1;
    std::fs::write(&file, &stored).unwrap();
    let result = get(&server, &format!("/v1/jobs/{id}/result")).await;
    assert_eq!(problem_code(result).await, (409, "job_failed".into()));
    let failed: Value = get(&server, &format!("/v1/jobs/{id}")).await.json().await.unwrap();
    assert_eq!(failed["state"], "failed");
    assert_eq!(failed["error"]["code"], "result_damaged");
    assert_eq!(failed["error"]["retryable"], true);
    let retry = submit().await.unwrap();
    assert_eq!(retry.status(), 202);
    let retry: Value = retry.json().await.unwrap();
    assert_ne!(retry["id"], job["id"]);
    let retry_id = retry["id"].as_str().unwrap();
    assert_eq!(wait_for_end(&server, retry_id).await["state"], "succeeded");
    assert_eq!(get(&server, &format!("/v1/jobs/{retry_id}/result")).await.status(), 200);
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_interrupted_job_is_retried_with_its_idempotency_key() {
    let data = tempfile::tempdir().unwrap();
    // A job still running at shutdown (grace 2 s, the job needs 60 s).
    let server = TestServer::start(FakeEngine::new(1, 4, Duration::from_secs(1)), data.path(), &[]).await;
    let submit = |server: &TestServer| post(server, "/v1/jobs?seed=2&steps=60").header("idempotency-key", "k-1").send();
    let first: Value = submit(&server).await.unwrap().json().await.unwrap();
    server.stop().await.unwrap();

    let server = TestServer::start(FakeEngine::new(1, 4, Duration::from_millis(1)), data.path(), &[]).await;
    let interrupted = wait_for_end(&server, first["id"].as_str().unwrap()).await;
    assert_eq!(interrupted["error"]["code"], "interrupted");
    let retry = submit(&server).await.unwrap();
    assert_eq!(retry.status(), 202, "the key returned the interrupted job instead of a new attempt");
    let retry: Value = retry.json().await.unwrap();
    assert_ne!(retry["id"], first["id"]);
    let retry_id = retry["id"].as_str().unwrap().to_owned();
    assert_eq!(wait_for_end(&server, &retry_id).await["state"], "succeeded");
    // A job that succeeded answers for its key from then on.
    let again = submit(&server).await.unwrap();
    assert_eq!(again.status(), 200);
    assert_eq!(again.json::<Value>().await.unwrap()["id"], retry_id.as_str());
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_key_whose_record_cannot_be_written_starts_no_job() {
    let data = tempfile::tempdir().unwrap();
    let engine = FakeEngine::new(1, 4, Duration::from_millis(1));
    let server = TestServer::start(engine.clone(), data.path(), &[]).await;
    // A directory where the key's record goes (`idempotency/` + sha256 of the key's text): the
    // store reads it as no record and cannot write one there (a rename onto a directory fails,
    // as root too, which a read-only directory would not stop).
    let record = "28ec9a8ff249fd5fb2993734c026afbbe4dea76ec7a999c23d774236bbb86de7.json"; // "order-3"
    std::fs::create_dir_all(data.path().join("idempotency").join(record).join("occupied")).unwrap();
    let refused = post(&server, "/v1/jobs?seed=3").header("idempotency-key", "order-3").send().await.unwrap();
    assert!(refused.status().is_server_error(), "{}", refused.status());
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert_eq!(engine.generated.load(Ordering::SeqCst), 0, "a job ran that its key cannot find");
    // Without a key the same request runs.
    let accepted = post(&server, "/v1/jobs?seed=3").send().await.unwrap();
    assert_eq!(accepted.status(), 202);
    let id = accepted.json::<Value>().await.unwrap()["id"].as_str().unwrap().to_owned();
    assert_eq!(wait_for_end(&server, &id).await["state"], "succeeded");
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_several_api_keys_each_sees_only_its_own_jobs_and_idempotency_keys() {
    let data = tempfile::tempdir().unwrap();
    let engine = FakeEngine::new(1, 4, Duration::from_millis(1));
    let server = TestServer::start(engine, data.path(), &["--api-keys", "alice-key,bob-key"]).await;
    let submit = |key: &str, seed: u32| {
        post(&server, &format!("/v1/jobs?seed={seed}")).bearer_auth(key).header("idempotency-key", "order-1").send()
    };
    let alices = submit("alice-key", 1).await.unwrap();
    assert_eq!(alices.status(), 202);
    let alices: Value = alices.json().await.unwrap();
    let id = alices["id"].as_str().unwrap().to_owned();
    let as_key = |key: &'static str, method: reqwest::Method, path: String| {
        server.client.request(method, server.url(&path)).bearer_auth(key).send()
    };
    let deadline = Instant::now() + Duration::from_secs(20);
    while as_key("alice-key", reqwest::Method::GET, format!("/v1/jobs/{id}"))
        .await
        .unwrap()
        .json::<Value>()
        .await
        .unwrap()["state"]
        != "succeeded"
    {
        assert!(Instant::now() < deadline, "the job never succeeded");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    for (method, path) in [
        (reqwest::Method::GET, format!("/v1/jobs/{id}")),
        (reqwest::Method::GET, format!("/v1/jobs/{id}/result")),
        (reqwest::Method::GET, format!("/v1/jobs/{id}/events")),
        (reqwest::Method::DELETE, format!("/v1/jobs/{id}")),
    ] {
        let answer = as_key("bob-key", method.clone(), path.clone()).await.unwrap();
        assert_eq!(problem_code(answer).await, (404, "not_found".into()), "{method} {path}");
    }
    assert_eq!(as_key("alice-key", reqwest::Method::GET, format!("/v1/jobs/{id}/result")).await.unwrap().status(), 200);
    // The same Idempotency-Key text from another key is another request, not a conflict.
    let bobs = submit("bob-key", 2).await.unwrap();
    assert_eq!(bobs.status(), 202);
    assert_ne!(bobs.json::<Value>().await.unwrap()["id"], alices["id"]);
    let repeat = submit("alice-key", 1).await.unwrap();
    assert_eq!(repeat.status(), 200);
    assert_eq!(repeat.json::<Value>().await.unwrap()["id"], alices["id"]);
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn damaged_job_records_are_reported_as_such_and_do_not_stop_the_start() {
    let data = tempfile::tempdir().unwrap();
    let engine = FakeEngine::new(1, 4, Duration::from_millis(1));
    let server = TestServer::start(engine.clone(), data.path(), &[]).await;
    let job: Value = post(&server, "/v1/jobs?seed=1").send().await.unwrap().json().await.unwrap();
    let id = job["id"].as_str().unwrap().to_owned();
    assert_eq!(wait_for_end(&server, &id).await["state"], "succeeded");
    server.stop().await.unwrap();

    let record = data.path().join(format!("jobs/{id}.json"));
    let mut escaping: Value = serde_json::from_slice(&std::fs::read(&record).unwrap()).unwrap();
    escaping["result_key"] = "../../etc/passwd".into();
    let escaping_id = "0".repeat(32);
    escaping["id"] = escaping_id.as_str().into();
    std::fs::write(data.path().join(format!("jobs/{escaping_id}.json")), serde_json::to_vec(&escaping).unwrap())
        .unwrap();
    std::fs::write(&record, b"\x00garbage{").unwrap();
    let huge_id = "1".repeat(32);
    std::fs::write(data.path().join(format!("jobs/{huge_id}.json")), vec![b' '; 4 << 20]).unwrap();
    std::fs::create_dir_all(data.path().join(format!("jobs/{}.json", "2".repeat(32)))).unwrap();

    let server = TestServer::start(engine, data.path(), &[]).await;
    for damaged in [&id, &escaping_id, &huge_id] {
        for path in [format!("/v1/jobs/{damaged}"), format!("/v1/jobs/{damaged}/result")] {
            assert_eq!(problem_code(get(&server, &path).await).await, (410, "job_record_damaged".into()), "{path}");
        }
        let cancel = server.client.delete(server.url(&format!("/v1/jobs/{damaged}"))).send().await.unwrap();
        assert_eq!(problem_code(cancel).await.1, "job_record_damaged");
    }
    let folder = get(&server, &format!("/v1/jobs/{}", "2".repeat(32))).await;
    assert_eq!(problem_code(folder).await, (404, "not_found".into()));
    assert_eq!(post(&server, "/v1/dances?seed=9").send().await.unwrap().status(), 200);
    server.stop().await.unwrap();
}
