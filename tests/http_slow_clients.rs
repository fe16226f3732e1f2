//! Clients that are slow or careless on purpose: bodies trickled a few bytes at a time,
//! connections that never finish their headers, oversized request heads and part names,
//! `If-None-Match: *`, clients that leave. Against the fake engine, on 127.0.0.1 with short
//! limits so each test takes a few seconds.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use duodance_e2e::{problem_code, short_clip, FakeEngine, TestServer};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

fn address(server: &TestServer) -> SocketAddr {
    server.base.trim_start_matches("http://").parse().unwrap()
}

async fn post(server: &TestServer, path: &str) -> reqwest::Response {
    server.client.post(server.url(path)).header("content-type", "audio/wav").body(short_clip()).send().await.unwrap()
}

async fn metric(server: &TestServer, name: &str) -> f64 {
    let text = server.client.get(server.url("/metrics")).send().await.unwrap().text().await.unwrap();
    text.lines()
        .find_map(|line| line.strip_prefix(name).and_then(|rest| rest.strip_prefix(' ')))
        .map_or(0.0, |value| value.trim().parse().unwrap())
}

/// The status of the response read from `stream`, or `None` if it closed without one.
async fn read_status(stream: &mut (impl AsyncReadExt + Unpin)) -> Option<u16> {
    let mut head = Vec::new();
    let mut buf = [0u8; 1024];
    while !head.windows(2).any(|w| w == b"\r\n") {
        match stream.read(&mut buf).await {
            Ok(0) | Err(_) => return None,
            Ok(n) => head.extend_from_slice(&buf[..n]),
        }
    }
    std::str::from_utf8(&head).ok()?.split(' ').nth(1)?.parse().ok()
}

/// Sends the head of a 100 kB upload, then its body at 100 B/s (10 B every 100 ms), until the
/// server answers or closes, or `limit` passes (`Err`). `Ok(None)`: closed without an answer.
async fn trickle(address: SocketAddr, limit: Duration) -> Result<Option<u16>, ()> {
    let mut stream = TcpStream::connect(address).await.unwrap();
    let head =
        "POST /v1/dances HTTP/1.1\r\nhost: 127.0.0.1\r\ncontent-type: audio/wav\r\ncontent-length: 100000\r\n\r\n";
    stream.write_all(head.as_bytes()).await.unwrap();
    let (mut reader, mut writer) = stream.into_split();
    let writing = async {
        loop {
            tokio::time::sleep(Duration::from_millis(100)).await;
            if writer.write_all(&[0u8; 10]).await.is_err() {
                // Closed by the server: the reader sees how.
                std::future::pending::<()>().await;
            }
        }
    };
    let answered = async {
        tokio::select! {
            status = read_status(&mut reader) => status,
            () = writing => unreachable!("the writer never ends"),
        }
    };
    tokio::time::timeout(limit, answered).await.map_err(|_| ())
}

/// Clients trickling uploads at 100 B/s at once.
const SLOW_CLIENTS: usize = 50;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn trickling_uploads_are_cut_off_while_normal_uploads_keep_succeeding() {
    let engine = FakeEngine::new(1, 8, Duration::from_millis(1));
    let data = tempfile::tempdir().unwrap();
    let args = [
        "--max-concurrent-uploads",
        "4",
        "--max-uploads-per-ip",
        "3",
        "--min-upload-bytes-per-s",
        "1000",
        "--upload-rate-grace-s",
        "2",
    ];
    let server = TestServer::start(engine, data.path(), &args).await;
    let address = address(&server);
    // 50 slow clients on one address, far more than its slots and than all slots.
    let slow: Vec<_> = (0..SLOW_CLIENTS).map(|_| tokio::spawn(trickle(address, Duration::from_secs(8)))).collect();
    tokio::time::sleep(Duration::from_millis(300)).await;
    // Normal uploads beside them, from their address and from another, are admitted at once.
    let other =
        reqwest::Client::builder().local_address("127.0.0.2".parse::<std::net::IpAddr>().unwrap()).build().unwrap();
    for seed in 0..4 {
        let started = Instant::now();
        let path = format!("/v1/dances?seed={seed}");
        assert_eq!(post(&server, &path).await.status(), 200, "an upload beside the trickling ones");
        let response = other.post(server.url(&path)).header("content-type", "audio/wav").body(short_clip());
        assert_eq!(response.send().await.unwrap().status(), 200, "an upload from another address");
        assert!(started.elapsed() < Duration::from_secs(1));
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    let mut statuses = Vec::new();
    for client in slow {
        statuses.push(client.await.unwrap().expect("every trickling upload ends within the grace period"));
    }
    assert!(statuses.iter().all(|s| *s == Some(408)), "each is cut off with 408: {statuses:?}");
    assert_eq!(metric(&server, "duodance_slow_uploads_cut_total").await, SLOW_CLIENTS as f64);
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_upload_refused_at_the_slot_gate_counts_as_overloaded() {
    let engine = FakeEngine::new(1, 8, Duration::from_millis(1));
    let data = tempfile::tempdir().unwrap();
    let args = ["--max-concurrent-uploads", "1", "--min-upload-bytes-per-s", "0"];
    let server = TestServer::start(engine, data.path(), &args).await;
    // Past the 64 KiB that need no slot, then stalled: it holds the only slot.
    let mut stalled = TcpStream::connect(address(&server)).await.unwrap();
    let head =
        "POST /v1/dances HTTP/1.1\r\nhost: 127.0.0.1\r\ncontent-type: audio/wav\r\ncontent-length: 1000000\r\n\r\n";
    stalled.write_all(head.as_bytes()).await.unwrap();
    stalled.write_all(&[0u8; 100 * 1024]).await.unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await;
    let response = post(&server, "/v1/dances").await;
    assert_eq!(response.headers()["retry-after"], "2");
    assert_eq!(problem_code(response).await, (503, "overloaded".into()));
    assert_eq!(metric(&server, "duodance_generations_total{outcome=\"overloaded\"}").await, 1.0);
    drop(stalled);
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert_eq!(post(&server, "/v1/dances").await.status(), 200, "the slot is free again");
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn connections_that_never_finish_their_headers_are_closed() {
    let data = tempfile::tempdir().unwrap();
    let args = ["--header-read-timeout-s", "1", "--max-connections-per-ip", "30"];
    let server = TestServer::start(FakeEngine::new(1, 4, Duration::from_millis(1)), data.path(), &args).await;
    let address = address(&server);
    let started = Instant::now();
    let mut streams = Vec::new();
    for _ in 0..60 {
        let mut stream = TcpStream::connect(address).await.unwrap();
        // A request head that never ends.
        stream.write_all(b"POST /v1/dances HTTP/1.1\r\nhost: 127.0.0.1\r\n").await.unwrap();
        streams.push(stream);
    }
    let closed = streams.into_iter().map(|mut stream| async move {
        let mut buf = [0u8; 256];
        // EOF or reset: either way the server let go of it.
        while let Ok(n) = stream.read(&mut buf).await {
            if n == 0 {
                break;
            }
        }
        started.elapsed()
    });
    let ages = tokio::time::timeout(Duration::from_secs(5), futures_util::future::join_all(closed))
        .await
        .expect("every header-less connection is closed");
    let longest = ages.iter().max().unwrap();
    assert!(*longest < Duration::from_millis(2500), "held for {longest:?} with a 1 s header timeout");
    // Those beyond the address's 30 were closed at accept.
    assert_eq!(metric(&server, "duodance_connections_refused_total").await, 30.0);
    assert_eq!(server.client.get(server.url("/healthz")).send().await.unwrap().status(), 200);
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn oversized_request_heads_and_part_names_get_short_problem_answers() {
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(FakeEngine::new(1, 4, Duration::from_millis(1)), data.path(), &[]).await;

    // A 100 kB query: beyond what hyper parses, answered before any route.
    let mut stream = TcpStream::connect(address(&server)).await.unwrap();
    let request = format!("POST /v1/dances?{} HTTP/1.1\r\nhost: 127.0.0.1\r\n\r\n", "a".repeat(100 * 1024));
    stream.write_all(request.as_bytes()).await.unwrap();
    let mut response = Vec::new();
    stream.read_to_end(&mut response).await.unwrap();
    let response = String::from_utf8(response).unwrap();
    let (head, body) = response.split_once("\r\n\r\n").unwrap();
    assert!(head.starts_with("HTTP/1.1 414 "), "{head}");
    assert!(head.to_ascii_lowercase().contains("content-type: application/problem+json"), "{head}");
    let problem: serde_json::Value = serde_json::from_str(body).unwrap();
    assert_eq!(problem["code"], "uri_too_long");
    assert_eq!(problem["status"], 414);

    // A 1 MB part name is not echoed back.
    let name = "n".repeat(1024 * 1024);
    let form =
        reqwest::multipart::Form::new().part(name, reqwest::multipart::Part::bytes(short_clip()).file_name("a.wav"));
    let response = server.client.post(server.url("/v1/dances")).multipart(form).send().await.unwrap();
    assert_eq!(response.status(), 400);
    assert!(response.bytes().await.unwrap().len() < 1024);
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn if_none_match_star_is_not_modified_only_once_the_result_exists() {
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(FakeEngine::new(1, 4, Duration::from_millis(1)), data.path(), &[]).await;
    let conditional = || {
        server
            .client
            .post(server.url("/v1/dances?seed=5"))
            .header("content-type", "audio/wav")
            .header("if-none-match", "*")
            .body(short_clip())
            .send()
    };
    let first = conditional().await.unwrap();
    assert_eq!(first.status(), 200, "never made: generated");
    assert_eq!(first.headers()["x-duodance-cache"], "miss");
    assert_eq!(conditional().await.unwrap().status(), 304);
    server.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_leaves_a_synchronous_generation_is_counted() {
    let engine = FakeEngine::new(1, 4, Duration::from_millis(100));
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(engine, data.path(), &[]).await;
    let impatient = post(&server, "/v1/dances?steps=100");
    assert!(tokio::time::timeout(Duration::from_millis(400), impatient).await.is_err());
    let deadline = Instant::now() + Duration::from_secs(2);
    while metric(&server, "duodance_client_disconnects_total").await < 1.0 && Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert_eq!(metric(&server, "duodance_client_disconnects_total").await, 1.0);
    // A request that ends by itself is no disconnect.
    assert_eq!(problem_code(post(&server, "/v1/dances?steps=201").await).await, (400, "invalid_parameter".into()));
    assert_eq!(post(&server, "/v1/dances?steps=1").await.status(), 200);
    assert_eq!(metric(&server, "duodance_client_disconnects_total").await, 1.0);
    server.stop().await.unwrap();
}
