//! `kill -9` of the real service at random points while it writes jobs and results: after each
//! restart on the same data directory, everything it had acknowledged is still there. A job
//! answered 202 exists (finished, or honestly marked `interrupted`), a job seen `succeeded`
//! serves its result intact, and a synchronous dance answered 200 is answered again with the
//! same bytes. Loopback only; a bounded number of rounds.

mod common;

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use common::{clip, start};
use serde_json::Value;

const ROUNDS: usize = 5;

/// What the service acknowledged before a crash.
#[derive(Default)]
struct Acknowledged {
    /// Job id → whether it was seen `succeeded`.
    jobs: BTreeMap<String, bool>,
    /// The body of a synchronous dance answered 200.
    dance: Option<Vec<u8>>,
}

async fn check_survivors(client: &reqwest::Client, url: &str, seen: &Acknowledged, failures: &mut Vec<String>) {
    for (id, succeeded) in &seen.jobs {
        let job = client.get(format!("{url}/v1/jobs/{id}")).send().await.unwrap();
        if job.status() != 200 {
            failures.push(format!("job {id}: {} after the crash", job.status()));
            continue;
        }
        let job: Value = job.json().await.unwrap();
        let state = job["state"].as_str().unwrap_or("?").to_owned();
        let honest = state == "succeeded" || (state == "failed" && job["error"]["retryable"] == true);
        if !honest && !matches!(state.as_str(), "queued" | "running") {
            failures.push(format!("job {id}: {job}"));
        }
        if *succeeded {
            let result = client.get(format!("{url}/v1/jobs/{id}/result?format=json")).send().await.unwrap();
            let status = result.status();
            let body = result.bytes().await.unwrap();
            let ok = status == 200
                && serde_json::from_slice::<Value>(&body)
                    .is_ok_and(|dance| dance["frame_count"].as_u64().unwrap_or(0) > 0);
            if !ok {
                failures.push(format!(
                    "job {id}: its result is lost or damaged after the crash: {status} {} / job {job}",
                    String::from_utf8_lossy(&body[..body.len().min(300)])
                ));
            }
        }
    }
    if let Some(before) = &seen.dance {
        let again = client.post(format!("{url}/v1/dances?steps=2&seed=5")).body(clip()).send().await.unwrap();
        if again.status() != 200 || again.bytes().await.unwrap() != before[..] {
            failures.push("the synchronous dance is not answered with the same bytes after the crash".into());
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn nothing_acknowledged_is_lost_to_kill_9() {
    let data = std::env::temp_dir().join(format!("duodance-kill9-{}", std::process::id()));
    let client = reqwest::Client::builder().timeout(Duration::from_secs(30)).build().unwrap();
    let mut seen = Acknowledged::default();
    let mut failures = Vec::new();
    for round in 0..ROUNDS {
        let (mut server, url) = start(&data, &[]);
        check_survivors(&client, &url, &seen, &mut failures).await;
        let sync = client.post(format!("{url}/v1/dances?steps=2&seed=5")).body(clip()).send().await.unwrap();
        if sync.status() == 200 {
            let body = sync.bytes().await.unwrap().to_vec();
            if seen.dance.as_ref().is_some_and(|before| *before != body) {
                failures.push(format!("round {round}: the same request answered other bytes"));
            }
            seen.dance = Some(body);
        }
        // Jobs keep being created and finished (records and results written) until the kill,
        // which falls at a different point of that work each round.
        // On a busy machine the round also waits (up to 30 s) for one more job to be seen
        // succeeded, so that every round leaves a finished job to check after the crash.
        let kill_at = Instant::now() + Duration::from_millis(150 + 170 * round as u64);
        let give_up_at = Instant::now() + Duration::from_secs(30);
        let succeeded_before = seen.jobs.values().filter(|done| **done).count();
        let mut seed = 0;
        while Instant::now() < kill_at
            || (seen.jobs.values().filter(|done| **done).count() == succeeded_before && Instant::now() < give_up_at)
        {
            seed += 1;
            let created = client.post(format!("{url}/v1/jobs?steps=2&seed={seed}")).body(clip()).send().await;
            if let Ok(created) = created {
                if created.status() == 202 {
                    let job: Value = created.json().await.unwrap();
                    seen.jobs.insert(job["id"].as_str().unwrap().to_owned(), false);
                }
            }
            for (id, succeeded) in seen.jobs.iter_mut().filter(|(_, done)| !**done) {
                let job = client.get(format!("{url}/v1/jobs/{id}")).send().await;
                if let Ok(job) = job {
                    if let Ok(job) = job.json::<Value>().await {
                        *succeeded = job["state"] == "succeeded";
                    }
                }
            }
        }
        server.kill().unwrap(); // SIGKILL
        server.wait().unwrap();
    }
    let (mut server, url) = start(&data, &[]);
    check_survivors(&client, &url, &seen, &mut failures).await;
    server.kill().unwrap();
    server.wait().unwrap();
    let _ = std::fs::remove_dir_all(&data);
    let succeeded = seen.jobs.values().filter(|done| **done).count();
    println!("{} jobs acknowledged over {ROUNDS} crashes, {succeeded} seen succeeded", seen.jobs.len());
    assert!(succeeded >= ROUNDS, "too few finished jobs to test anything: {succeeded}");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
