//! Which node of a user character is which humanoid bone: the VRM humanoid when the file has one
//! (VRM 1.0 `VRMC_vrm` or VRM 0.x `VRM`), else the node names, matched against the naming
//! families below (docs/characters.md lists them).
//!
//! Names are compared normalised: the part after the last `:` or `|` (Mixamo's `mixamorig:`
//! prefix, `Armature|` paths), lower case, letters and digits only. So `upperarm_l`,
//! `UpperArm.L` and `upperArm-L` are the same name. The family that names the most nodes wins,
//! and bones are taken from it alone (`spine1` is SMPL's lowest spine bone but Mixamo's middle
//! one).

use duodance_motion::skeleton::{JOINT_COUNT, JOINT_NAMES};
use serde_json::Value;

use super::CharacterError;
use crate::Rig;

/// A naming family: a display name and the accepted names of each SMPL joint (index order of
/// `JOINT_NAMES`; the first is the one error messages use).
struct Family {
    name: &'static str,
    bones: [&'static [&'static str]; JOINT_COUNT],
}

/// Unreal Engine's mannequin.
const UNREAL: [&[&str]; JOINT_COUNT] = [
    &["pelvis"],
    &["thigh_l"],
    &["thigh_r"],
    &["spine_01"],
    &["calf_l"],
    &["calf_r"],
    &["spine_02"],
    &["foot_l"],
    &["foot_r"],
    &["spine_03"],
    &["ball_l"],
    &["ball_r"],
    &["neck_01"],
    &["clavicle_l"],
    &["clavicle_r"],
    &["head"],
    &["upperarm_l"],
    &["upperarm_r"],
    &["lowerarm_l"],
    &["lowerarm_r"],
    &["hand_l"],
    &["hand_r"],
];

/// Blender's Rigify metarig (and its `DEF-` deform bones, whose prefix the names keep: they
/// normalise to `defthighl`, also listed).
const RIGIFY: [&[&str]; JOINT_COUNT] = [
    &["spine", "DEF-spine"],
    &["thigh.L", "DEF-thigh.L"],
    &["thigh.R", "DEF-thigh.R"],
    &["spine.001", "DEF-spine.001"],
    &["shin.L", "DEF-shin.L"],
    &["shin.R", "DEF-shin.R"],
    &["spine.002", "DEF-spine.002"],
    &["foot.L", "DEF-foot.L"],
    &["foot.R", "DEF-foot.R"],
    &["spine.003", "DEF-spine.003"],
    &["toe.L", "DEF-toe.L"],
    &["toe.R", "DEF-toe.R"],
    &["spine.004", "DEF-spine.004"],
    &["shoulder.L", "DEF-shoulder.L"],
    &["shoulder.R", "DEF-shoulder.R"],
    &["spine.006", "DEF-spine.006"],
    &["upper_arm.L", "DEF-upper_arm.L"],
    &["upper_arm.R", "DEF-upper_arm.R"],
    &["forearm.L", "DEF-forearm.L"],
    &["forearm.R", "DEF-forearm.R"],
    &["hand.L", "DEF-hand.L"],
    &["hand.R", "DEF-hand.R"],
];

/// Humanoid names with a side suffix, as Blender and Unity users often name bones
/// (`UpperArm.L`, `upper_arm_L`, `LowerLeg_R`).
const SUFFIXED: [&[&str]; JOINT_COUNT] = [
    &["Hips", "Pelvis"],
    &["UpperLeg.L", "Thigh.L", "UpLeg.L"],
    &["UpperLeg.R", "Thigh.R", "UpLeg.R"],
    &["Spine"],
    &["LowerLeg.L", "Shin.L", "Calf.L", "Knee.L"],
    &["LowerLeg.R", "Shin.R", "Calf.R", "Knee.R"],
    &["Chest", "Spine1"],
    &["Foot.L", "Ankle.L"],
    &["Foot.R", "Ankle.R"],
    &["UpperChest", "Spine2"],
    &["Toes.L", "Toe.L", "ToeBase.L"],
    &["Toes.R", "Toe.R", "ToeBase.R"],
    &["Neck"],
    &["Shoulder.L", "Clavicle.L", "Collar.L"],
    &["Shoulder.R", "Clavicle.R", "Collar.R"],
    &["Head"],
    &["UpperArm.L", "Arm.L"],
    &["UpperArm.R", "Arm.R"],
    &["LowerArm.L", "ForeArm.L", "Elbow.L"],
    &["LowerArm.R", "ForeArm.R", "Elbow.R"],
    &["Hand.L", "Wrist.L"],
    &["Hand.R", "Wrist.R"],
];

fn rig_family(rig: Rig) -> [&'static [&'static str]; JOINT_COUNT] {
    std::array::from_fn(|j| std::slice::from_ref(&rig.bone_names()[j]))
}

fn families() -> [Family; 6] {
    [
        Family { name: "VRM", bones: rig_family(Rig::Vrm) },
        Family { name: "Mixamo", bones: rig_family(Rig::Mixamo) },
        Family { name: "SMPL", bones: std::array::from_fn(|j| std::slice::from_ref(&JOINT_NAMES[j])) },
        Family { name: "Unreal", bones: UNREAL },
        Family { name: "Rigify", bones: RIGIFY },
        Family { name: "side-suffixed", bones: SUFFIXED },
    ]
}

/// SMPL joints a character may lack. A missing spine, chest, upper chest, neck or shoulder
/// (collar) follows its parent (its own motion is dropped, its children keep theirs); missing
/// toes are placed ahead of the ankle on the floor. Every other joint is required.
pub(super) const OPTIONAL: [usize; 8] = [3, 6, 9, 10, 11, 12, 13, 14];

/// The normalised form of a bone name (see the module documentation).
pub(super) fn normalise(name: &str) -> String {
    let tail = name.rsplit([':', '|']).next().unwrap_or(name);
    tail.chars().filter(|c| c.is_ascii_alphanumeric()).map(|c| c.to_ascii_lowercase()).collect()
}

/// The humanoid bones found: the node of each SMPL joint (`None`: absent, an optional joint),
/// and how they were found (`VRM 1.0 humanoid`, `Unreal names`, …).
#[derive(Debug, Clone)]
pub(super) struct Bones {
    pub nodes: [Option<usize>; JOINT_COUNT],
    pub source: String,
}

/// The VRM humanoid bone name of each SMPL joint, the names VRM 0.x and 1.0 share.
fn vrm_name(joint: usize) -> &'static str {
    Rig::Vrm.bone_names()[joint]
}

/// Finds the humanoid bones of a document with `node_count` nodes named `names`.
pub(super) fn find(json: &Value, names: &[Option<String>]) -> Result<Bones, CharacterError> {
    if let Some(bones) = from_vrm(json, names.len())? {
        return check(bones, &|j| vrm_name(j).to_string());
    }
    let normalised: Vec<Option<String>> = names.iter().map(|n| n.as_deref().map(normalise)).collect();
    let mut best: Option<(usize, Family, [Option<usize>; JOINT_COUNT])> = None;
    for family in families() {
        let nodes: [Option<usize>; JOINT_COUNT] = std::array::from_fn(|j| {
            let wanted: Vec<String> = family.bones[j].iter().map(|n| normalise(n)).collect();
            normalised.iter().position(|n| n.as_ref().is_some_and(|n| wanted.contains(n)))
        });
        let found = nodes.iter().flatten().count();
        if best.as_ref().is_none_or(|(most, _, _)| found > *most) {
            best = Some((found, family, nodes));
        }
    }
    let (found, family, nodes) = best.expect("there are families");
    if found == 0 {
        return Err(CharacterError::NoHumanoidBones);
    }
    let bones = Bones { nodes, source: format!("{} bone names", family.name) };
    check(bones, &|j| family.bones[j][0].to_string())
}

/// Required joints present, no node used twice.
fn check(bones: Bones, name: &dyn Fn(usize) -> String) -> Result<Bones, CharacterError> {
    let missing: Vec<String> =
        (0..JOINT_COUNT).filter(|j| bones.nodes[*j].is_none() && !OPTIONAL.contains(j)).map(name).collect();
    if !missing.is_empty() {
        return Err(CharacterError::MissingBones { found_by: bones.source, missing });
    }
    for a in 0..JOINT_COUNT {
        for b in a + 1..JOINT_COUNT {
            if bones.nodes[a].is_some() && bones.nodes[a] == bones.nodes[b] {
                return Err(CharacterError::Skeleton(format!(
                    "one node is both the {} and the {} bone",
                    name(a),
                    name(b)
                )));
            }
        }
    }
    Ok(bones)
}

/// The bones of a VRM humanoid, if the document has one.
fn from_vrm(json: &Value, node_count: usize) -> Result<Option<Bones>, CharacterError> {
    let extensions = &json["extensions"];
    let mut by_name: Vec<(String, Value)> = Vec::new();
    let source = if let Some(bones) = extensions["VRMC_vrm"]["humanoid"]["humanBones"].as_object() {
        by_name.extend(bones.iter().map(|(name, bone)| (name.clone(), bone["node"].clone())));
        "VRM 1.0 humanoid"
    } else if let Some(bones) = extensions["VRM"]["humanoid"]["humanBones"].as_array() {
        for bone in bones {
            if let Some(name) = bone["bone"].as_str() {
                by_name.push((name.to_string(), bone["node"].clone()));
            }
        }
        "VRM 0.x humanoid"
    } else {
        return Ok(None);
    };
    let mut nodes = [None; JOINT_COUNT];
    for (joint, node) in nodes.iter_mut().enumerate() {
        let Some((_, index)) = by_name.iter().find(|(name, _)| name == vrm_name(joint)) else { continue };
        let index = index.as_u64().map(|i| i as usize).filter(|&i| i < node_count).ok_or_else(|| {
            CharacterError::Skeleton(format!("the {source} names node {index} for {}, not a node", vrm_name(joint)))
        })?;
        *node = Some(index);
    }
    Ok(Some(Bones { nodes, source: source.to_string() }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn names_normalise_across_conventions() {
        assert_eq!(normalise("mixamorig:LeftForeArm"), "leftforearm");
        assert_eq!(normalise("Armature|UpperArm.L"), "upperarml");
        assert_eq!(normalise("upperarm_l"), normalise("upperArm-L"));
    }

    #[test]
    fn the_family_naming_most_nodes_wins() {
        let names: Vec<Option<String>> = UNREAL.iter().map(|n| Some(n[0].to_string())).collect();
        let bones = find(&Value::Null, &names).unwrap();
        assert_eq!(bones.source, "Unreal bone names");
        assert_eq!(bones.nodes[18], Some(18));
        let mixamo: Vec<Option<String>> =
            Rig::Mixamo.bone_names().iter().map(|n| Some(n.trim_start_matches("mixamorig:").into())).collect();
        assert_eq!(find(&Value::Null, &mixamo).unwrap().nodes[6], Some(6), "Spine1 is Mixamo's chest");
    }

    #[test]
    fn vrm_humanoids_name_the_nodes_whatever_their_names() {
        let names: Vec<Option<String>> = (0..30).map(|n| Some(format!("node{n}"))).collect();
        let bones: Vec<Value> = (0..JOINT_COUNT).map(|j| json!({ "bone": vrm_name(j), "node": j + 5 })).collect();
        let vrm0 = json!({ "extensions": { "VRM": { "humanoid": { "humanBones": bones } } } });
        let found = find(&vrm0, &names).unwrap();
        assert_eq!(found.source, "VRM 0.x humanoid");
        assert_eq!(found.nodes[18], Some(23));
        let map: serde_json::Map<String, Value> =
            (0..JOINT_COUNT).filter(|&j| j != 9).map(|j| (vrm_name(j).to_string(), json!({ "node": j }))).collect();
        let vrm1 = json!({ "extensions": { "VRMC_vrm": { "humanoid": { "humanBones": map } } } });
        let found = find(&vrm1, &names).unwrap();
        assert_eq!((found.source.as_str(), found.nodes[9], found.nodes[21]), ("VRM 1.0 humanoid", None, Some(21)));
        let broken =
            json!({ "extensions": { "VRMC_vrm": { "humanoid": { "humanBones": { "hips": { "node": 99 } } } } } });
        assert!(matches!(find(&broken, &names), Err(CharacterError::Skeleton(_))));
    }

    #[test]
    fn missing_bones_are_named() {
        let names: Vec<Option<String>> =
            UNREAL.iter().enumerate().map(|(j, n)| (j != 19 && j != 7).then(|| n[0].to_string())).collect();
        match find(&Value::Null, &names) {
            Err(CharacterError::MissingBones { missing, .. }) => assert_eq!(missing, ["foot_l", "lowerarm_r"]),
            other => panic!("{other:?}"),
        }
        let none = vec![Some("Cube".to_string()), None];
        assert!(matches!(find(&Value::Null, &none), Err(CharacterError::NoHumanoidBones)));
    }
}
