//! `--lead-character` / `--follow-character`: the dance on the user's own humanoid characters
//! (glTF/GLB/VRM), written as one GLB holding both (docs/characters.md). A dancer without a
//! character of its own is our mannequin.

use std::path::PathBuf;

use anyhow::{bail, Context as _};
use duodance_export::Character;
use duodance_motion::Dance;

use super::output::{write_file, Output};

#[derive(Debug, clap::Args)]
pub struct Characters {
    /// Dance the lead on this humanoid character (`.glb`, `.vrm`, or `.gltf` with embedded
    /// buffers; bones found by its VRM humanoid or by name, docs/characters.md). Needs
    /// `--out FILE.glb`, which then holds both characters and their animations.
    #[arg(long, value_name = "CHARACTER.glb")]
    pub lead_character: Option<PathBuf>,
    /// Dance the follow on this humanoid character (as --lead-character).
    #[arg(long, value_name = "CHARACTER.glb")]
    pub follow_character: Option<PathBuf>,
}

/// The characters read, lead then follow (`None`: our mannequin).
pub struct Read(pub [Option<Character>; 2]);

impl Characters {
    /// Reads and checks the characters before any work is done; `None` when none is given.
    pub fn read(&self, output: &Output) -> anyhow::Result<Option<Read>> {
        if self.lead_character.is_none() && self.follow_character.is_none() {
            return Ok(None);
        }
        let glb = output.out.extension().is_some_and(|e| e.eq_ignore_ascii_case("glb"));
        if !glb {
            bail!("--lead-character / --follow-character write one GLB: give --out FILE.glb");
        }
        if output.dancer.is_some()
            || output.in_place
            || output.rig != "smpl"
            || output.root_bone
            || output.skeleton_only
        {
            bail!("--dancer, --in-place, --rig, --root-bone and --skeleton-only do not apply to a dance on characters");
        }
        let read = |role: &str, path: &Option<PathBuf>| -> anyhow::Result<Option<Character>> {
            let Some(path) = path else { return Ok(None) };
            let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
            let character = Character::parse(&bytes).with_context(|| format!("{role} character {}", path.display()))?;
            Ok(Some(character))
        };
        Ok(Some(Read([read("lead", &self.lead_character)?, read("follow", &self.follow_character)?])))
    }
}

impl Read {
    /// Writes `dance` on the characters to `output.out`.
    pub fn write(&self, dance: &Dance, output: &Output) -> anyhow::Result<()> {
        let [lead, follow] = &self.0;
        let (bytes, _) = duodance_export::encode_on_characters(dance, lead.as_ref(), follow.as_ref())?;
        write_file(&output.out, &bytes)
    }
}
