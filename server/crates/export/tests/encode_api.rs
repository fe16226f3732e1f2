//! The public API: format parsing, the JSON document's shape and values, typed errors on
//! malformed dances, and the PNG preview.

use duodance_export::synthetic::synthetic_duet;
use duodance_export::{
    encode, render_preview_png, Dancer, ExportError, ExportOptions, Format, PreviewOptions, Rig, RootMotion,
};
use serde_json::Value;

#[test]
fn formats_parse_from_request_parameters() {
    assert_eq!(Format::parse("glb", None).unwrap(), Format::Glb(None));
    assert_eq!(Format::parse("gltf", Some("lead")).unwrap(), Format::Gltf(Some(Dancer::Lead)));
    assert_eq!(Format::parse("bvh", Some("follow")).unwrap(), Format::Bvh(Dancer::Follow));
    assert_eq!(Format::parse("bvh", None).unwrap(), Format::BvhZip);
    assert!(matches!(Format::parse("fbx", None), Err(ExportError::UnknownFormat(_))));
    assert!(matches!(Format::parse("bvh", Some("both")), Err(ExportError::UnknownDancer(_))));
    let refused = Format::parse("json", Some("lead")).unwrap_err();
    assert!(matches!(refused, ExportError::OptionNotApplicable { option: "dancer", .. }));
    assert_eq!(refused.code(), duodance_error_code::ErrorCode::InvalidParameter);
    assert_eq!(Format::Glb(Some(Dancer::Follow)).content_type(), "model/gltf-binary");
    assert_eq!(Format::BvhZip.extension(), "zip");
}

#[test]
fn a_vrm_animation_needs_a_dancer_and_takes_only_the_vrm_rig() {
    assert_eq!(Format::parse("vrma", Some("lead")).unwrap(), Format::Vrma(Dancer::Lead));
    let missing = Format::parse("vrma", None).unwrap_err();
    assert!(matches!(missing, ExportError::DancerRequired { format: "vrma" }), "{missing:?}");
    assert_eq!(missing.code(), duodance_error_code::ErrorCode::InvalidParameter);
    assert!(Format::NAMES.contains(&"vrma"));
    let vrma = Format::Vrma(Dancer::Follow);
    assert_eq!((vrma.extension(), vrma.content_type()), ("vrma", "model/gltf-binary"));
    for rig in [Rig::Smpl, Rig::Vrm] {
        assert!(ExportOptions { rig, ..Default::default() }.check(vrma).is_ok(), "{rig:?}");
    }
    let refused = [
        ExportOptions { rig: Rig::Mixamo, ..Default::default() },
        ExportOptions { root_bone: true, rig: Rig::Vrm, ..Default::default() },
    ];
    for options in refused {
        let error = encode(&synthetic_duet(3), vrma, &options).unwrap_err();
        assert!(matches!(error, ExportError::OptionNotApplicable { format: "vrma", .. }), "{error:?}");
    }
    // `smpl` (the default) and `vrm` give the same file: a .vrma is always on the VRM rig.
    let dance = synthetic_duet(12);
    let vrm = ExportOptions { rig: Rig::Vrm, ..Default::default() };
    assert_eq!(encode(&dance, vrma, &ExportOptions::default()).unwrap(), encode(&dance, vrma, &vrm).unwrap());
}

#[test]
fn the_json_document_holds_everything_the_dance_has() {
    let dance = synthetic_duet(64);
    let document: Value =
        serde_json::from_slice(&encode(&dance, Format::Json, &ExportOptions::default()).unwrap()).unwrap();
    assert_eq!(document["format_version"], 1);
    assert_eq!(document["frame_count"], 64);
    assert_eq!(document["fps"], 30.0);
    assert_eq!(document["root_motion"], "world");
    assert_eq!(document["music"]["tempo_bpm"], 120.0);
    assert_eq!(document["generation"]["model"], "synthetic");
    assert_eq!(document["warnings"][0], dance.warnings[0].as_str());
    for (role, motion) in dance.dancers() {
        let dancer = &document["dancers"][role];
        let parents: Vec<i64> =
            dancer["skeleton"]["parents"].as_array().unwrap().iter().map(|p| p.as_i64().unwrap()).collect();
        assert_eq!(parents, [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19]);
        let rows = |name: &str| dancer[name].as_array().unwrap().clone();
        assert_eq!(rows("positions").len(), 64);
        assert_eq!(rows("positions")[0].as_array().unwrap().len(), 22 * 3);
        assert_eq!(rows("rotations")[10].as_array().unwrap().len(), 22 * 4);
        assert_eq!(rows("root_translation")[63].as_array().unwrap().len(), 3);
        // Values survive the rounding: 0.01 mm for positions.
        let x = rows("positions")[40][3 * 18 + 2].as_f64().unwrap();
        assert!((x - f64::from(motion.frame_positions(40)[18][2])).abs() <= 0.5e-5 + 1e-7);
        for row in rows("rotations") {
            for q in row.as_array().unwrap().chunks(4) {
                let norm: f64 = q.iter().map(|c| c.as_f64().unwrap().powi(2)).sum::<f64>().sqrt();
                assert!((norm - 1.0).abs() < 1e-5);
            }
        }
        let contacts: Vec<u64> = rows("foot_contacts")
            .iter()
            .flat_map(|r| r.as_array().unwrap().clone())
            .map(|c| c.as_u64().unwrap())
            .collect();
        let expected: Vec<u64> = motion.foot_contacts.iter().flatten().map(|&c| u64::from(c)).collect();
        assert_eq!(contacts, expected);
    }
}

#[test]
fn in_place_json_says_so() {
    let dance = synthetic_duet(10);
    let options = ExportOptions { root_motion: RootMotion::InPlace, ..Default::default() };
    let document: Value = serde_json::from_slice(&encode(&dance, Format::Json, &options).unwrap()).unwrap();
    assert_eq!(document["root_motion"], "in_place");
}

const ALL_FORMATS: [Format; 7] = [
    Format::Json,
    Format::Gltf(None),
    Format::Glb(None),
    Format::Glb(Some(Dancer::Follow)),
    Format::Bvh(Dancer::Lead),
    Format::BvhZip,
    Format::Vrma(Dancer::Lead),
];

#[test]
fn encoding_is_deterministic_and_a_single_frame_is_enough() {
    // Results are cached and tagged by content: the same dance must give the same bytes.
    let dance = synthetic_duet(45);
    for format in ALL_FORMATS {
        let options = ExportOptions { root_motion: RootMotion::InPlace, ..Default::default() };
        assert_eq!(encode(&dance, format, &options).unwrap(), encode(&dance, format, &options).unwrap(), "{format:?}");
    }
    let still = synthetic_duet(1);
    for format in ALL_FORMATS {
        assert!(!encode(&still, format, &ExportOptions::default()).unwrap().is_empty(), "{format:?}");
    }
    assert!(render_preview_png(&still, &PreviewOptions::default()).is_ok());
}

#[test]
fn malformed_dances_are_typed_errors_in_every_format() {
    let mut short = synthetic_duet(20);
    short.follow.positions.truncate(10);
    let mut not_finite = synthetic_duet(20);
    not_finite.lead.local_rotations[5] = [f32::NAN, 0.0, 0.0, 1.0];
    let mut zero_quaternion = synthetic_duet(20);
    zero_quaternion.lead.local_rotations[7] = [0.0; 4];
    let mut empty = synthetic_duet(20);
    for motion in [&mut empty.lead, &mut empty.follow] {
        motion.positions.clear();
        motion.local_rotations.clear();
        motion.root_translation.clear();
        motion.foot_contacts.clear();
    }
    let mut cyclic = synthetic_duet(20);
    cyclic.lead.skeleton.parents[4] = Some(9);
    let mut bad_beat = synthetic_duet(20);
    bad_beat.music.beats_s.push(f32::INFINITY);
    for dance in [short, not_finite, zero_quaternion, empty, cyclic, bad_beat] {
        for format in ALL_FORMATS {
            let error = encode(&dance, format, &ExportOptions::default()).unwrap_err();
            assert!(matches!(error, ExportError::InvalidDance(_)), "{format:?}: {error}");
        }
        assert!(matches!(render_preview_png(&dance, &PreviewOptions::default()), Err(ExportError::InvalidDance(_))));
    }
}

#[test]
fn the_preview_is_a_png_with_both_dancers_colours() {
    let dance = synthetic_duet(90);
    let options = PreviewOptions { panels: 4, panel_px: 128 };
    let png = render_preview_png(&dance, &options).unwrap();
    let image = tiny_skia::Pixmap::decode_png(&png).expect("a PNG");
    assert_eq!((image.width(), image.height()), (4 * 128, 2 * 128));
    let count = |rgb: [u8; 3]| {
        image
            .pixels()
            .iter()
            .filter(|p| {
                let c = p.demultiply();
                [c.red(), c.green(), c.blue()] == rgb
            })
            .count()
    };
    // Every panel (4 instants × 2 views) draws both figures with opaque strokes.
    assert!(count([26, 77, 217]) > 8 * 20, "lead pixels");
    assert!(count([242, 102, 26]) > 8 * 20, "follow pixels");
    for bad in [PreviewOptions { panels: 0, panel_px: 128 }, PreviewOptions { panels: 6, panel_px: 10_000 }] {
        assert!(matches!(render_preview_png(&dance, &bad), Err(ExportError::InvalidPreviewOption { .. })));
    }
}

#[test]
fn json_and_gltf_give_the_animation_the_same_length() {
    // 601 frames at 30 fps span 20 s: the time of the last frame, not 601 / 30.
    let dance = synthetic_duet(601);
    let json: Value =
        serde_json::from_slice(&encode(&dance, Format::Json, &ExportOptions::default()).unwrap()).unwrap();
    let gltf: Value =
        serde_json::from_slice(&encode(&dance, Format::Gltf(None), &ExportOptions::default()).unwrap()).unwrap();
    let extras = &gltf["scenes"][0]["extras"];
    assert_eq!(json["duration_s"].as_f64().unwrap(), 20.0);
    assert_eq!(extras["duration_s"], json["duration_s"]);
    let music = |v: &Value| v.as_f64().unwrap() as f32;
    assert_eq!(music(&extras["music_duration_s"]), music(&json["music"]["duration_s"]));
    let sampler = &gltf["animations"][0]["samplers"][0];
    let keyframe_times = &gltf["accessors"][sampler["input"].as_u64().unwrap() as usize];
    assert!((keyframe_times["max"][0].as_f64().unwrap() - 20.0).abs() < 1e-4, "{keyframe_times}");
}
