//! `duodance generate SONG --lead-character A.glb --follow-character B.vrm --out dance.glb` on the
//! tiny test model: one GLB of both characters; a bad character or a non-GLB output is refused
//! before the song is decoded.

use clap::Parser as _;
use duodance::cli::Cli;
use duodance_e2e::{shared_music, tiny_model_dir};
use duodance_export::synthetic::synthetic_duet;
use duodance_export::{encode, vrm_model, Dancer, ExportOptions, Format, Rig};

fn run(args: &[&str]) -> anyhow::Result<()> {
    Cli::try_parse_from(["duodance", "generate"].iter().chain(args)).map_err(anyhow::Error::from)?.run()
}

#[test]
fn generate_dances_on_the_given_characters_and_refuses_bad_ones() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_owned();
    let mixamo = encode(
        &synthetic_duet(1),
        Format::Glb(Some(Dancer::Lead)),
        &ExportOptions { rig: Rig::Mixamo, ..Default::default() },
    )
    .unwrap();
    std::fs::write(path("lead.glb"), mixamo).unwrap();
    std::fs::write(path("follow.vrm"), vrm_model(&synthetic_duet(1), Dancer::Follow).unwrap()).unwrap();
    std::fs::write(path("cube.glb"), b"glTF not really").unwrap();
    let song = shared_music().join("tracks/short_7s_u8_11k_mono_pygame_house-lo.wav");
    let song = song.to_str().unwrap();
    let models = tiny_model_dir();
    let models = models.to_str().unwrap();
    let common = ["--models-dir", models, "--steps", "2", "--threads", "1"];

    let out = path("duet.glb");
    let args = [song, "--out", &out, "--lead-character", &path("lead.glb"), "--follow-character", &path("follow.vrm")];
    run(&[&args[..], &common[..]].concat()).unwrap();
    let glb = std::fs::read(&out).unwrap();
    assert_eq!(&glb[..4], b"glTF");
    let length = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let json: serde_json::Value = serde_json::from_slice(&glb[20..20 + length]).unwrap();
    assert_eq!(json["skins"].as_array().unwrap().len(), 2);
    assert_eq!(json["animations"][0]["name"], "dance");

    let bad =
        run(&[&[song, "--out", &path("bad.glb"), "--lead-character", &path("cube.glb")][..], &common[..]].concat());
    let message = format!("{:#}", bad.unwrap_err());
    assert!(message.contains("lead character") && message.contains("not a glTF character"), "{message}");
    let json_out =
        run(&[&[song, "--out", &path("x.json"), "--lead-character", &path("lead.glb")][..], &common[..]].concat());
    assert!(format!("{:#}", json_out.unwrap_err()).contains("FILE.glb"));
}
