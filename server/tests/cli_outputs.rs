//! What the commands that write a dance put in a file: the extension names the format and the file
//! holds exactly that (one dancer's BVH for `.bvh`, both as `.zip` only when asked), impossible
//! combinations are refused before any work, and `duodance cleanup` reads the sampler's raw
//! `[frames, 524]` motion as the Python evaluation hands it over. Runs the real binary.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use common::repo;

const MOTION: &str = "tests/fixtures/golden/song_20s/motion.npy";
const SKELETON: &str = "tests/fixtures/models/tiny-test/skeleton.json";

fn cleanup_command(out: &Path, extra: &[&str]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_duodance"));
    command
        .arg("cleanup")
        .arg(repo().join(MOTION))
        .arg("--skeleton")
        .arg(repo().join(SKELETON))
        .arg("--out")
        .arg(out)
        .args(extra)
        .env("RUST_BACKTRACE", "0");
    command
}

fn cleanup(out: &Path, extra: &[&str]) -> Output {
    cleanup_command(out, extra).output().unwrap()
}

fn workdir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("duodance-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

#[test]
fn cleanup_reads_raw_motion_and_writes_world_positions_as_npy() {
    let dir = workdir("npy");
    let out = dir.join("clean.npy");
    let done = cleanup(&out, &[]);
    assert!(done.status.success(), "{}", stderr(&done));
    let report: serde_json::Value = serde_json::from_slice(&done.stdout).unwrap();
    assert_eq!(report["frames"], 601);
    assert_eq!(report["cleaned"]["under_floor"], 0.0, "{report}");
    let (shape, positions) = duodance_audio::npy::read_f32(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(shape, [601, 2, 22, 3]);
    // the JSON document of the same run holds the same lead pelvis on frame 10 (rounded to 1e-5 m)
    let json = dir.join("clean.json");
    assert!(cleanup(&json, &[]).status.success());
    let document: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let pelvis = &document["dancers"]["lead"]["positions"][10]; // [J × 3], joint-major
    let from_npy = &positions[10 * 132..10 * 132 + 3];
    for (axis, value) in from_npy.iter().enumerate() {
        assert!((pelvis[axis].as_f64().unwrap() - f64::from(*value)).abs() < 2e-5, "{pelvis} vs {from_npy:?}");
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn cleanup_writes_the_motion_it_cleaned_beside_the_cleaned_one() {
    let dir = workdir("raw-out");
    let (out, raw) = (dir.join("clean.npy"), dir.join("raw.npy"));
    let done = cleanup(&out, &["--raw-out", raw.to_str().unwrap()]);
    assert!(done.status.success(), "{}", stderr(&done));
    let report: serde_json::Value = serde_json::from_slice(&done.stdout).unwrap();
    let read = |path: &Path| duodance_audio::npy::read_f32(&std::fs::read(path).unwrap()).unwrap();
    let ((raw_shape, raw), (shape, cleaned)) = (read(&raw), read(&out));
    assert_eq!(raw_shape, shape);
    // The raw side is the decoded dance the report measured before: feet under the floor that the
    // cleaned side lifts (ankles and toes, joints 7, 8, 10, 11, of either dancer).
    let lowest = |positions: &[f32]| {
        positions
            .chunks(3)
            .enumerate()
            .filter(|(i, _)| [7, 8, 10, 11].contains(&(i % 22)))
            .map(|(_, p)| p[1])
            .fold(f32::MAX, f32::min)
    };
    assert!(report["raw"]["under_floor"].as_f64().unwrap() > 0.0, "{report}");
    assert!(lowest(&raw) < -0.01 && lowest(&cleaned) >= -0.01, "{} {}", lowest(&raw), lowest(&cleaned));
    // A raw output that could not be written is refused before any work, like --out.
    let refused = cleanup(&dir.join("clean2.npy"), &["--raw-out", dir.join("raw.txt").to_str().unwrap()]);
    assert!(!refused.status.success() && stderr(&refused).contains("unknown output extension"), "{}", stderr(&refused));
    assert!(!dir.join("clean2.npy").exists());
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn cleanup_with_the_songs_beats_moves_the_steps_onto_them_first() {
    let dir = workdir("beats");
    let (beats, bad) = (dir.join("beats.json"), dir.join("bad.json"));
    let at_120: Vec<f64> = (0..40).map(|k| 0.5 * f64::from(k)).collect();
    std::fs::write(&beats, serde_json::json!({ "tempo_bpm": 120.0, "beats_s": at_120 }).to_string()).unwrap();
    std::fs::write(&bad, r#"{"beats_s": [1.0, 0.5]}"#).unwrap();
    let done = cleanup(&dir.join("clean.npy"), &["--beats", beats.to_str().unwrap()]);
    assert!(done.status.success(), "{}", stderr(&done));
    let report: serde_json::Value = serde_json::from_slice(&done.stdout).unwrap();
    let sync = &report["beat_sync"];
    assert_eq!(sync["dance_bpm"], 120.0, "{report}");
    assert_eq!(sync["dance_beats"], 40);
    assert!(sync["aligned_beats"].as_u64().unwrap() > 0);
    assert!(sync["slowest"].as_f64().unwrap() >= 0.8 - 1e-6 && sync["fastest"].as_f64().unwrap() <= 1.25 + 1e-6);
    // Without --beats nothing moves the steps.
    let plain: serde_json::Value = serde_json::from_slice(&cleanup(&dir.join("plain.npy"), &[]).stdout).unwrap();
    assert!(plain["beat_sync"].is_null());
    let refused = cleanup(&dir.join("refused.npy"), &["--beats", bad.to_str().unwrap()]);
    assert!(!refused.status.success() && stderr(&refused).contains("ascending order"), "{}", stderr(&refused));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_file_holds_what_its_extension_says() {
    let dir = workdir("formats");
    let bvh = dir.join("follow.bvh");
    assert!(cleanup(&bvh, &["--dancer", "follow"]).status.success());
    let text = std::fs::read_to_string(&bvh).unwrap();
    assert!(text.starts_with("HIERARCHY") && text.contains("ROOT pelvis"), "{}", &text[..40]);
    let zip = dir.join("both.zip");
    assert!(cleanup(&zip, &[]).status.success());
    assert_eq!(&std::fs::read(&zip).unwrap()[..2], b"PK");
    // One character on the Mixamo rig: bare Mixamo bone names, no follow.
    let lead = dir.join("lead.glb");
    assert!(cleanup(&lead, &["--dancer", "lead", "--rig", "mixamo", "--root-bone"]).status.success());
    let glb = String::from_utf8_lossy(&std::fs::read(&lead).unwrap()).into_owned();
    assert!(glb.contains("\"mixamorig:Hips\"") && glb.contains("\"root\"") && !glb.contains("follow"));
    let in_place = dir.join("in-place.json");
    assert!(cleanup(&in_place, &["--in-place"]).status.success());
    let document: serde_json::Value = serde_json::from_slice(&std::fs::read(&in_place).unwrap()).unwrap();
    assert_eq!(document["root_motion"], "in_place");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn impossible_outputs_are_refused_before_any_work() {
    let dir = workdir("refused");
    for (out, extra, message) in [
        ("both.bvh", &[][..], "holds one dancer"),
        ("dance.json", &["--dancer", "lead"][..], "a .json holds both dancers"),
        ("both.zip", &["--dancer", "lead"][..], "--dancer is for .bvh"),
        ("dance.json", &["--rig", "vrm"][..], "`rig` does not apply to format `json`"),
        ("lead.bvh", &["--dancer", "lead", "--root-bone"][..], "`root_bone` does not apply to format `bvh`"),
        ("dance.txt", &[][..], "unknown output extension"),
        ("world.npy", &["--in-place"][..], "are for the animation formats"),
        ("world.npy", &["--rig", "mixamo"][..], "are for the animation formats"),
    ] {
        let done = cleanup(&dir.join(out), extra);
        assert!(!done.status.success() && stderr(&done).contains(message), "{out}: {}", stderr(&done));
        assert!(!dir.join(out).exists(), "{out} was written");
    }
    // generate refuses a BVH without a dancer before it reads the song or loads a model
    let done = Command::new(env!("CARGO_BIN_EXE_duodance"))
        .args(["generate", "/no/such/song.wav", "--out"])
        .arg(dir.join("dance.bvh"))
        .output()
        .unwrap();
    assert!(!done.status.success() && stderr(&done).contains("holds one dancer"), "{}", stderr(&done));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_reader_that_goes_away_ends_the_command_quietly() {
    // `duodance cleanup … | head -c 0`: the report meets a pipe whose reader has closed it.
    let dir = workdir("closed-stdout");
    let mut child =
        cleanup_command(&dir.join("dance.npy"), &[]).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    drop(child.stdout.take());
    let done = child.wait_with_output().unwrap();
    assert!(done.status.success() && !stderr(&done).contains("panicked"), "{}", stderr(&done));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_user_error_is_one_line_even_with_backtraces_asked_for() {
    let done = Command::new(env!("CARGO_BIN_EXE_duodance"))
        .args(["beats", "/no/such/song.wav"])
        .env("RUST_BACKTRACE", "1")
        .output()
        .unwrap();
    let text = stderr(&done);
    assert!(!done.status.success() && text.starts_with("error: ") && text.contains("/no/such/song.wav"), "{text}");
    assert!(!text.to_lowercase().contains("backtrace") && text.trim_end().lines().count() == 1, "{text}");
}
