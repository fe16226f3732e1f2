//! `openapi.yaml` is the HTTP contract: every documented path and method is routed, every
//! documented query parameter is accepted, and every answer has a documented status whose
//! schema it validates against. Against a live server with the fake engine.

use std::collections::BTreeSet;
use std::time::{Duration, Instant};

use duodance_e2e::{repo_root, short_clip, FakeEngine, TestServer};
use duodance_error_code::ErrorCode;
use serde_json::{json, Value};

fn openapi() -> Value {
    let text = std::fs::read_to_string(repo_root().join("openapi.yaml")).expect("openapi.yaml");
    serde_yaml::from_str(&text).expect("openapi.yaml is YAML")
}

/// Follows an OpenAPI `$ref` (`#/components/...`) of a response or parameter object.
fn resolve<'a>(doc: &'a Value, value: &'a Value) -> &'a Value {
    match value.get("$ref").and_then(Value::as_str) {
        Some(reference) => {
            let pointer = reference.strip_prefix('#').expect("local references only");
            resolve(doc, doc.pointer(pointer).unwrap_or_else(|| panic!("dangling {reference}")))
        }
        None => value,
    }
}

/// Validates `instance` against `schema`, its `$ref`s resolved inside the OpenAPI document
/// (the document itself is the root resource, so `#/components/schemas/X` resolves).
fn validate(doc: &Value, schema: &Value, instance: &Value) -> Result<(), String> {
    let mut root = doc.clone();
    let object = root.as_object_mut().unwrap();
    object.insert("$schema".into(), json!("https://json-schema.org/draft/2020-12/schema"));
    object.insert("allOf".into(), json!([schema]));
    let validator = jsonschema::validator_for(&root).map_err(|e| format!("schema: {e}"))?;
    let errors: Vec<String> =
        validator.iter_errors(instance).map(|e| format!("{} at {}", e, e.instance_path)).collect();
    if errors.is_empty() {
        Ok(())
    } else {
        Err(errors.join("; "))
    }
}

/// The clip as the multipart part `audio` and a short dance as the part `prefix`.
fn form_with_prefix() -> reqwest::multipart::Form {
    let dance = duodance_export::synthetic::synthetic_duet(30);
    let document = duodance_export::encode(&dance, duodance_export::Format::Json, &Default::default()).unwrap();
    reqwest::multipart::Form::new()
        .part("audio", reqwest::multipart::Part::bytes(short_clip()).file_name("clip.wav"))
        .part("prefix", reqwest::multipart::Part::bytes(document).file_name("prefix.json"))
}

/// Checks one answer against the operation's documented responses.
async fn check_response(
    doc: &Value,
    operation: &Value,
    label: &str,
    response: reqwest::Response,
) -> Result<u16, String> {
    let status = response.status().as_u16();
    let content_type = response.headers().get("content-type").and_then(|v| v.to_str().ok()).unwrap_or("").to_owned();
    let body = response.bytes().await.map_err(|e| e.to_string())?;
    let documented = operation["responses"]
        .get(status.to_string())
        .ok_or_else(|| format!("{label}: status {status} is not documented ({})", String::from_utf8_lossy(&body)))?;
    let documented = resolve(doc, documented);
    let Some(content) = documented.get("content").and_then(Value::as_object) else {
        return if body.is_empty() { Ok(status) } else { Err(format!("{label}: {status} documents no body")) };
    };
    let media = content_type.split(';').next().unwrap_or("").trim();
    let Some(entry) = content.get(media) else {
        return Err(format!("{label}: {status} with undocumented content type `{content_type}`"));
    };
    if media.ends_with("json") && media != "model/gltf+json" {
        let instance: Value = serde_json::from_slice(&body).map_err(|e| format!("{label}: not JSON: {e}"))?;
        validate(doc, &entry["schema"], &instance).map_err(|e| format!("{label}: {status}: {e}"))?;
    }
    Ok(status)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_documented_operation_is_routed_and_answers_as_documented() {
    let doc = openapi();
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(FakeEngine::new(1, 4, Duration::from_millis(1)), data.path(), &[]).await;

    // A finished job, so the `{id}` operations can succeed.
    let created: Value = server
        .client
        .post(server.url("/v1/jobs"))
        .header("content-type", "audio/wav")
        .body(short_clip())
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let id = created["id"].as_str().unwrap().to_owned();
    let deadline = Instant::now() + Duration::from_secs(10);
    while Instant::now() < deadline {
        let job: Value =
            server.client.get(server.url(&format!("/v1/jobs/{id}"))).send().await.unwrap().json().await.unwrap();
        if job["state"] == "succeeded" {
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }

    let mut failures = Vec::new();
    let mut operations = 0;
    for (path, item) in doc["paths"].as_object().unwrap() {
        for (method, operation) in item.as_object().unwrap() {
            if method == "parameters" {
                continue;
            }
            operations += 1;
            let label = format!("{} {path}", method.to_uppercase());
            let url = server.url(&path.replace("{id}", &id));
            let mut request = server.client.request(method.to_uppercase().parse().unwrap(), url);
            if operation.get("requestBody").is_some() {
                request = request.header("content-type", "audio/wav").body(short_clip());
            }
            let response = request.send().await.unwrap();
            match check_response(&doc, operation, &label, response).await {
                Ok(status) if status == 404 || status == 405 => {
                    failures.push(format!("{label}: not routed ({status})"))
                }
                Ok(status) if !(200..300).contains(&status) => {
                    failures.push(format!("{label}: {status} for a valid request"))
                }
                Ok(_) => {}
                Err(e) => failures.push(e),
            }
        }
    }
    assert!(operations >= 9, "only {operations} operations documented");
    server.stop().await.unwrap();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// A sample value of a parameter schema that the server must accept.
fn sample(schema: &Value) -> String {
    if let Some(first) = schema["enum"].get(0) {
        return first.as_str().unwrap().to_owned();
    }
    match schema["type"].as_str() {
        Some("boolean") => "true".into(),
        Some("integer") | Some("number") => schema["minimum"].as_f64().map_or("1".into(), |m| m.max(1.0).to_string()),
        _ => "fake".into(),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_documented_query_parameter_is_accepted_and_errors_are_documented_problems() {
    let doc = openapi();
    let data = tempfile::tempdir().unwrap();
    // A queue long enough for every documented parameter's job (each is submitted at once).
    let server = TestServer::start(FakeEngine::new(1, 32, Duration::from_millis(1)), data.path(), &[]).await;
    let mut failures = Vec::new();
    for (path, method) in [("/v1/dances", "post"), ("/v1/jobs", "post")] {
        let operation = &doc["paths"][path][method];
        for parameter in operation["parameters"].as_array().unwrap() {
            let parameter = resolve(&doc, parameter);
            if parameter["in"] != "query" {
                continue;
            }
            let name = parameter["name"].as_str().unwrap();
            let mut query = format!("{name}={}", sample(&parameter["schema"]));
            match name {
                "dancer" => query.push_str("&format=bvh"), // json, the default, holds both dancers
                "root_bone" => query.push_str("&format=glb"), // a glTF option
                _ => {}
            }
            let label = format!("{method} {path}?{query}");
            let request = server.client.post(server.url(&format!("{path}?{query}")));
            let response = if name == "prefix_s" {
                // It applies to a dance given as the part `prefix` only.
                request.multipart(form_with_prefix()).send().await.unwrap()
            } else {
                request.header("content-type", "audio/wav").body(short_clip()).send().await.unwrap()
            };
            match check_response(&doc, operation, &label, response).await {
                Ok(status) if (200..300).contains(&status) => {}
                Ok(status) => failures.push(format!("{label}: {status}")),
                Err(e) => failures.push(e),
            }
        }
        // Errors validate as documented problems too.
        let label = format!("{method} {path}?steps=0");
        let response = server
            .client
            .post(server.url(&format!("{path}?steps=0")))
            .header("content-type", "audio/wav")
            .body(short_clip())
            .send()
            .await
            .unwrap();
        if let Err(e) = check_response(&doc, operation, &label, response).await {
            failures.push(e);
        }
    }
    server.stop().await.unwrap();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The `enum` of a string property of a component schema.
fn schema_enum<'a>(doc: &'a Value, schema: &str, property: &str) -> BTreeSet<&'a str> {
    doc["components"]["schemas"][schema]["properties"][property]["enum"]
        .as_array()
        .unwrap_or_else(|| panic!("{schema}.{property} has an enum"))
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect()
}

#[test]
fn the_schema_and_the_contract_list_exactly_the_error_codes_of_the_service() {
    let doc = openapi();
    let all: BTreeSet<&str> = ErrorCode::ALL.iter().map(|code| code.as_str()).collect();
    let problem: BTreeSet<&str> =
        ErrorCode::ALL.iter().filter(|code| !code.is_job_only()).map(|code| code.as_str()).collect();
    assert_eq!(schema_enum(&doc, "Problem", "code"), problem, "openapi.yaml Problem.code");
    assert_eq!(schema_enum(&doc, "JobError", "code"), all, "openapi.yaml JobError.code");

    let contract = std::fs::read_to_string(repo_root().join("docs/contracts.md")).unwrap();
    let section = contract.split("## 6.").nth(1).expect("contracts §6");
    let section = section.split("\n## ").next().unwrap();
    // Every code-like `word` of §6 except the field's own name.
    let named: BTreeSet<&str> = section
        .split('`')
        .skip(1)
        .step_by(2)
        .filter(|c| *c != "code" && c.chars().all(|ch| ch.is_ascii_lowercase() || ch == '_'))
        .collect();
    assert_eq!(named, all, "docs/contracts.md §6");
}

#[test]
fn the_schema_check_rejects_bodies_that_break_the_contract() {
    let doc = openapi();
    let job = json!({ "$ref": "#/components/schemas/Job" });
    assert!(validate(&doc, &job, &json!({ "id": 5 })).is_err());
    let problem = json!({ "$ref": "#/components/schemas/Problem" });
    let valid =
        json!({ "type": "urn:x", "title": "Bad Request", "status": 400, "code": "invalid_parameter", "detail": "d" });
    assert!(validate(&doc, &problem, &valid).is_ok());
    let unknown_code = json!({ "type": "urn:x", "title": "Bad Request", "status": 400, "code": "oops", "detail": "d" });
    assert!(validate(&doc, &problem, &unknown_code).is_err());
}
