//! Where and how the commands that make a dance (`generate`, `cleanup`) write it: the format
//! follows the file's extension, and a file holds exactly what its extension says (a `.bvh` is
//! one dancer's BVH, both dancers' BVH come as a `.zip` only when a `.zip` is asked for). The
//! options are the HTTP query's: `--dancer`, `--in-place`, `--rig`, `--root-bone`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context as _};
use duodance_export::{ExportOptions, Format, Rig, RootMotion};
use duodance_motion::Dance;

#[derive(Debug, Clone, clap::Args)]
pub struct Output {
    /// Where to write the dance; the extension picks the format: `.json` (the dance document),
    /// `.gltf` / `.glb` (both dancers in one scene, or one with --dancer), `.bvh` (one dancer: --dancer), `.zip` (both
    /// dancers' BVH), `.vrma` (one dancer's VRM animation, on the VRM rig: --dancer), `.npy` (world joint positions, float32 [frames, 2, 22, 3]: lead, follow;
    /// metres, SMPL joint order).
    #[arg(long)]
    pub out: PathBuf,
    /// The dancer a `.bvh` or `.vrma` holds (required for them), or the one character a `.gltf` / `.glb`
    /// holds (both without it; its bones then carry no `lead_`/`follow_` prefix). As HTTP `dancer`.
    #[arg(long, value_parser = ["lead", "follow"])]
    pub dancer: Option<String>,
    /// Keep the couple over the origin: the travel is taken out of the pelvis, as HTTP
    /// `in_place=true` (not for `.npy`, which is the world motion).
    #[arg(long)]
    pub in_place: bool,
    /// The skeleton `.gltf` / `.glb` / `.bvh` name and pose their bones on: `smpl` (ours), `vrm`
    /// (VRM 1.0 humanoid bone names, T-pose rest) or `mixamo` (Mixamo names, T-pose rest); bone
    /// maps in docs/rigs.md. A `.vrma` is always `vrm` (and refuses `mixamo`). As HTTP `rig`.
    #[arg(long, default_value = "smpl", value_parser = Rig::NAMES)]
    pub rig: String,
    /// `.gltf` / `.glb`: a ground-plane `root` bone above each pelvis carries the travel and the
    /// heading, for engines that drive characters by root motion. As HTTP `root_bone=true`.
    #[arg(long)]
    pub root_bone: bool,
    /// `.gltf` / `.glb`: the skeletons and their animations without the body meshes, for engines
    /// that bring their own characters. As HTTP `skeleton_only=true`.
    #[arg(long)]
    pub skeleton_only: bool,
}

/// What the extension asks for.
enum Target {
    Encoded(Format),
    Positions,
}

impl Output {
    fn target(&self) -> anyhow::Result<Target> {
        let extension = self.out.extension().map(|e| e.to_string_lossy().to_lowercase()).unwrap_or_default();
        let dancer = self.dancer.as_deref();
        let refuse_dancer = |format: &str| -> anyhow::Result<()> {
            match dancer {
                Some(_) => bail!("--dancer is for .bvh, .vrma, .gltf and .glb files; a .{format} holds both dancers"),
                None => Ok(()),
            }
        };
        let target = match extension.as_str() {
            "json" => {
                refuse_dancer("json")?;
                Target::Encoded(Format::Json)
            }
            "gltf" | "glb" => Target::Encoded(Format::parse(&extension, dancer)?),
            "bvh" => match dancer {
                Some(dancer) => Target::Encoded(Format::parse("bvh", Some(dancer))?),
                None => bail!(
                    "a .bvh file holds one dancer: pass --dancer lead or --dancer follow, or name a .zip for both"
                ),
            },
            "vrma" => match dancer {
                Some(dancer) => Target::Encoded(Format::parse("vrma", Some(dancer))?),
                None => bail!("a .vrma file holds one dancer: pass --dancer lead or --dancer follow"),
            },
            "zip" => {
                refuse_dancer("zip")?;
                Target::Encoded(Format::BvhZip)
            }
            "npy" => {
                refuse_dancer("npy")?;
                if self.in_place || self.rig != Rig::Smpl.name() || self.root_bone {
                    bail!("--in-place, --rig and --root-bone are for the animation formats; a .npy holds the world positions");
                }
                Target::Positions
            }
            other => {
                bail!(
                    "{}: unknown output extension {other:?} (json, gltf, glb, bvh, vrma, zip, npy)",
                    self.out.display()
                )
            }
        };
        if let Target::Encoded(format) = target {
            self.options()?.check(format)?;
        }
        Ok(target)
    }

    fn options(&self) -> anyhow::Result<ExportOptions> {
        let root_motion = if self.in_place { RootMotion::InPlace } else { RootMotion::World };
        Ok(ExportOptions {
            root_motion,
            rig: self.rig.parse()?,
            root_bone: self.root_bone,
            skeleton_only: self.skeleton_only,
        })
    }

    /// Refuses an output this command could not write, before any work is done.
    pub fn check(&self) -> anyhow::Result<()> {
        self.target().map(drop)
    }

    /// Writes `dance` to `--out` in the format its extension names.
    pub fn write(&self, dance: &Dance) -> anyhow::Result<()> {
        let bytes = match self.target()? {
            Target::Encoded(format) => duodance_export::encode(dance, format, &self.options()?)?,
            Target::Positions => positions_npy(dance)?,
        };
        write_file(&self.out, &bytes)
    }
}

/// `[frames, 2, 22, 3]` float32 `.npy` of both dancers' world joint positions.
fn positions_npy(dance: &Dance) -> anyhow::Result<Vec<u8>> {
    let frames = dance.frame_count();
    let joints = dance.lead.skeleton.joint_count();
    let mut values = Vec::with_capacity(frames * 2 * joints * 3);
    for frame in 0..frames {
        for dancer in [&dance.lead, &dance.follow] {
            values.extend(dancer.frame_positions(frame).iter().flatten().copied());
        }
    }
    let mut bytes = Vec::new();
    duodance_audio::npy::write_f32(&mut bytes, &[frames, 2, joints, 3], &values)?;
    Ok(bytes)
}

pub(super) fn write_file(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    std::fs::write(path, bytes).with_context(|| format!("cannot write {}", path.display()))
}
