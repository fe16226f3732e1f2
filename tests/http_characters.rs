//! `POST /v1/dances` with the multipart parts `lead_character` / `follow_character`: the dance
//! on the user's characters as one GLB, and every way a character is refused (422
//! `invalid_character` naming the dancer and what is wrong). Against the fake engine; live
//! servers on 127.0.0.1:0.

use std::time::Duration;

use duodance_e2e::{short_clip, FakeEngine, TestServer, UNREAL_BONE_NAMES};
use duodance_export::synthetic::synthetic_duet;
use duodance_export::{encode, vrm_model, Dancer, ExportOptions, Format, Rig};
use reqwest::multipart::{Form, Part};
use serde_json::Value;

/// The clip as `audio`, then `parts` (name, GLB bytes).
async fn post(server: &TestServer, path: &str, parts: Vec<(&str, Vec<u8>)>) -> reqwest::Response {
    let audio = Part::bytes(short_clip()).file_name("clip.wav").mime_str("audio/wav").unwrap();
    let form = parts.into_iter().fold(Form::new().part("audio", audio), |form, (name, bytes)| {
        let part = Part::bytes(bytes).file_name(format!("{name}.glb")).mime_str("model/gltf-binary").unwrap();
        form.part(name.to_string(), part)
    });
    server.client.post(server.url(path)).multipart(form).send().await.unwrap()
}

/// The mannequin of the synthetic lead with its bones named `name(joint)`, as a GLB.
fn named_mannequin(name: impl Fn(usize) -> String) -> Vec<u8> {
    let mut dance = synthetic_duet(1);
    dance.lead.skeleton.joint_names = (0..22).map(name).collect();
    encode(&dance, Format::Glb(Some(Dancer::Lead)), &ExportOptions::default()).unwrap()
}

/// The JSON chunk of a GLB.
fn glb_json(glb: &[u8]) -> Value {
    assert_eq!(&glb[..4], b"glTF");
    let length = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    serde_json::from_slice(&glb[20..20 + length]).unwrap()
}

async fn problem(response: reqwest::Response) -> (u16, String, String) {
    let status = response.status().as_u16();
    let body: Value = response.json().await.unwrap();
    (
        status,
        body["code"].as_str().unwrap_or_default().to_owned(),
        body["detail"].as_str().unwrap_or_default().to_owned(),
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_dance_on_the_users_characters_is_one_glb_and_bad_characters_are_422() {
    let data = tempfile::tempdir().unwrap();
    let server = TestServer::start(FakeEngine::new(1, 4, Duration::from_millis(1)), data.path(), &[]).await;
    let mixamo = encode(
        &synthetic_duet(1),
        Format::Glb(Some(Dancer::Lead)),
        &ExportOptions { rig: Rig::Mixamo, ..Default::default() },
    )
    .unwrap();
    let vrm = vrm_model(&synthetic_duet(1), Dancer::Follow).unwrap();

    let answer =
        post(&server, "/v1/dances?format=glb", vec![("lead_character", mixamo.clone()), ("follow_character", vrm)])
            .await;
    assert_eq!(answer.status(), 200);
    assert_eq!(answer.headers()["content-type"], "model/gltf-binary");
    let json = glb_json(&answer.bytes().await.unwrap());
    let animations: Vec<&str> =
        json["animations"].as_array().unwrap().iter().map(|a| a["name"].as_str().unwrap()).collect();
    assert_eq!(animations, ["dance", "lead", "follow"]);
    assert_eq!(json["skins"].as_array().unwrap().len(), 2);
    assert_eq!(json["scenes"][0]["extras"]["characters"], serde_json::json!(["Mixamo bone names", "VRM 1.0 humanoid"]));

    // One character: the other dancer is our mannequin.
    let answer = post(&server, "/v1/dances?format=glb", vec![("follow_character", mixamo.clone())]).await;
    assert_eq!(answer.status(), 200);

    let no_bones = named_mannequin(|j| format!("bone{j}"));
    let (status, code, detail) =
        problem(post(&server, "/v1/dances?format=glb", vec![("follow_character", no_bones)]).await).await;
    assert_eq!((status, code.as_str()), (422, "invalid_character"), "{detail}");
    assert!(detail.starts_with("follow character: no humanoid bones"), "{detail}");

    let missing = named_mannequin(|j| if j == 19 { "extra".into() } else { UNREAL_BONE_NAMES[j].into() });
    let (status, code, detail) =
        problem(post(&server, "/v1/dances?format=glb", vec![("lead_character", missing)]).await).await;
    assert_eq!((status, code.as_str()), (422, "invalid_character"), "{detail}");
    assert!(detail.contains("missing humanoid bones") && detail.contains("lowerarm_r"), "{detail}");

    let (status, code, _) =
        problem(post(&server, "/v1/dances?format=glb", vec![("lead_character", b"not a model".to_vec())]).await).await;
    assert_eq!((status, code.as_str()), (422, "invalid_character"));

    // Only the GLB of both can hold the characters; jobs do not take them.
    let (status, code, _) =
        problem(post(&server, "/v1/dances?format=json", vec![("lead_character", mixamo.clone())]).await).await;
    assert_eq!((status, code.as_str()), (400, "invalid_parameter"));
    let (status, code, _) = problem(post(&server, "/v1/jobs?format=glb", vec![("lead_character", mixamo)]).await).await;
    assert_eq!((status, code.as_str()), (400, "invalid_parameter"));
    server.stop().await.unwrap();
}
