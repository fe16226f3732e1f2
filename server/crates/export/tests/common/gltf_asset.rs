//! A glTF asset read back with the `gltf` crate (an independent reader), for forward kinematics
//! over its node hierarchy and one of its animations.

use std::collections::HashMap;

use gltf::animation::util::ReadOutputs;

use super::Rigid;

/// Per node: the parent and the local translation/rotation per frame (animated or static).
pub struct Asset {
    pub document: gltf::Document,
    pub parent: HashMap<usize, usize>,
    pub translations: HashMap<usize, Vec<[f64; 3]>>,
    pub rotations: HashMap<usize, Vec<[f64; 4]>>,
    pub key_times: Vec<f32>,
}

/// The asset with the keyframes of its animation `animation`.
pub fn read(bytes: &[u8], animation: &str) -> Asset {
    let (document, buffers, _) = gltf::import_slice(bytes).expect("the gltf crate reads the asset");
    let mut parent = HashMap::new();
    for node in document.nodes() {
        for child in node.children() {
            parent.insert(child.index(), node.index());
        }
    }
    let animation = document.animations().find(|a| a.name() == Some(animation)).expect("the animation");
    let mut translations = HashMap::new();
    let mut rotations = HashMap::new();
    let mut key_times = Vec::new();
    for channel in animation.channels() {
        let reader = channel.reader(|buffer| Some(&buffers[buffer.index()]));
        key_times = reader.read_inputs().expect("inputs").collect();
        let node = channel.target().node().index();
        match reader.read_outputs().expect("outputs") {
            ReadOutputs::Translations(values) => {
                translations.insert(node, values.map(|v| v.map(f64::from)).collect());
            }
            ReadOutputs::Rotations(values) => {
                rotations.insert(node, values.into_f32().map(|q| q.map(f64::from)).collect());
            }
            ReadOutputs::Scales(_) | ReadOutputs::MorphTargetWeights(_) => {
                panic!("only rotations and translations are animated")
            }
        }
    }
    Asset { document, parent, translations, rotations, key_times }
}

impl Asset {
    pub fn node(&self, name: &str) -> gltf::Node<'_> {
        self.document.nodes().find(|n| n.name() == Some(name)).unwrap_or_else(|| panic!("node {name}"))
    }

    /// World transform of `node` at keyframe `frame`.
    pub fn world(&self, node: usize, frame: usize) -> Rigid {
        let (translation, rotation, scale) = self.document.nodes().nth(node).expect("node").transform().decomposed();
        assert_eq!(scale, [1.0; 3], "no scaling is expected");
        let t = self.translations.get(&node).map_or(translation.map(f64::from), |v| v[frame]);
        let r = self.rotations.get(&node).map_or(rotation.map(f64::from), |v| v[frame]);
        let local = Rigid::from_translation_quaternion(t, r);
        match self.parent.get(&node) {
            Some(&parent) => self.world(parent, frame).then_local(&local),
            None => local,
        }
    }

    pub fn joint_positions(&self, names: &[String], frames: usize) -> Vec<Vec<[f64; 3]>> {
        let nodes: Vec<usize> = names.iter().map(|name| self.node(name).index()).collect();
        (0..frames).map(|f| nodes.iter().map(|&n| self.world(n, f).translation).collect()).collect()
    }
}
