//! BVH (Biovision hierarchy) for animators: one dancer per file, as Blender's importer reads it.
//!
//! - Units are metres (Blender's default import scale 1.0 gives a life-size character), Y-up.
//! - The root's `OFFSET` is zero and its position channels hold the world pelvis position, so the
//!   two readings of root translation in the wild (absolute, or added to `OFFSET`) agree.
//! - Rotation channels `Zrotation Xrotation Yrotation` in degrees, `R = Rz · Rx · Ry` (the CMU
//!   files' order); a joint's world transform is `parent · T(OFFSET) · R`.
//! - Leaf joints (head, wrists, toes) end in an `End Site` half their own bone length further on,
//!   so every joint has a visible bone in Blender.

use duodance_motion::rotation::{normalize_quat, quat_to_euler_zxy, scale};
use std::fmt::Write as _;
use std::io::{Cursor, Write as _};

use duodance_motion::{Dance, DancerMotion};

use crate::error::ExportError;
use crate::rig::{on_rig, Rig};
use crate::Dancer;

/// Decimal places of positions and offsets (metres): 1 µm.
const POSITION_DECIMALS: usize = 6;
/// Decimal places of Euler angles (degrees): 1e-4° moves a point 1 m away by 2 µm.
const ANGLE_DECIMALS: usize = 4;

/// One dancer's BVH text, its joints named and posed at rest as `rig` says.
pub fn encode(dance: &Dance, dancer: Dancer, rig: Rig) -> Result<Vec<u8>, ExportError> {
    let motion = match dancer {
        Dancer::Lead => &dance.lead,
        Dancer::Follow => &dance.follow,
    };
    let motion = on_rig(motion, rig)?;
    let mut text = String::new();
    let channel_order = write_hierarchy(&mut text, &motion);
    write_motion(&mut text, &motion, dance.fps, &channel_order);
    Ok(text.into_bytes())
}

/// `lead.bvh` and `follow.bvh`, deflated. The entries carry the zip epoch (1980-01-01) as their
/// time so that the same dance always gives the same bytes (responses are cached by content).
pub fn encode_zip(dance: &Dance, rig: Rig) -> Result<Vec<u8>, ExportError> {
    let mut archive = zip::ZipWriter::new(Cursor::new(Vec::new()));
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .last_modified_time(zip::DateTime::default());
    for dancer in [Dancer::Lead, Dancer::Follow] {
        archive.start_file(format!("{}.bvh", dancer.name()), options)?;
        archive.write_all(&encode(dance, dancer, rig)?).map_err(zip::result::ZipError::Io)?;
    }
    Ok(archive.finish()?.into_inner())
}

/// Writes `HIERARCHY` and returns the joints in the order their channels appear in each frame.
fn write_hierarchy(text: &mut String, motion: &DancerMotion) -> Vec<usize> {
    text.push_str("HIERARCHY\n");
    let mut channel_order = Vec::with_capacity(motion.skeleton.joint_count());
    write_joint(text, motion, 0, 0, &mut channel_order);
    channel_order
}

/// Writes `joint` and, depth first in index order, its descendants.
fn write_joint(text: &mut String, motion: &DancerMotion, joint: usize, depth: usize, channel_order: &mut Vec<usize>) {
    let skeleton = &motion.skeleton;
    channel_order.push(joint);
    let indent = "\t".repeat(depth);
    let (keyword, offset, channels) = if joint == 0 {
        ("ROOT", [0.0; 3], "6 Xposition Yposition Zposition Zrotation Xrotation Yrotation")
    } else {
        ("JOINT", skeleton.offsets[joint], "3 Zrotation Xrotation Yrotation")
    };
    let _ = writeln!(text, "{indent}{keyword} {}\n{indent}{{", skeleton.joint_names[joint]);
    let _ = writeln!(text, "{indent}\tOFFSET {}\n{indent}\tCHANNELS {channels}", vector(offset));
    let children: Vec<usize> =
        (joint + 1..skeleton.joint_count()).filter(|&c| skeleton.parents[c] == Some(joint)).collect();
    if children.is_empty() {
        let end = vector(scale(skeleton.offsets[joint], 0.5));
        let _ = writeln!(text, "{indent}\tEnd Site\n{indent}\t{{\n{indent}\t\tOFFSET {end}\n{indent}\t}}");
    }
    for child in children {
        write_joint(text, motion, child, depth + 1, channel_order);
    }
    let _ = writeln!(text, "{indent}}}");
}

fn write_motion(text: &mut String, motion: &DancerMotion, fps: f32, channel_order: &[usize]) {
    // Ten decimals of 1 / fps in f64: readers that take the rate as 1 / frame time get 30 fps to
    // 1e-8 (seven decimals read as 30.00003).
    let _ = writeln!(text, "MOTION\nFrames: {}\nFrame Time: {:.10}", motion.frame_count(), 1.0 / f64::from(fps));
    for frame in 0..motion.frame_count() {
        let rotations = motion.frame_rotations(frame);
        let mut line = vector(motion.root_translation[frame]);
        for &joint in channel_order {
            let [z, x, y] = quat_to_euler_zxy(normalize_quat(rotations[joint]));
            let _ = write!(
                line,
                " {:.p$} {:.p$} {:.p$}",
                z.to_degrees(),
                x.to_degrees(),
                y.to_degrees(),
                p = ANGLE_DECIMALS
            );
        }
        text.push_str(&line);
        text.push('\n');
    }
}

fn vector(v: [f32; 3]) -> String {
    format!("{:.p$} {:.p$} {:.p$}", v[0], v[1], v[2], p = POSITION_DECIMALS)
}
