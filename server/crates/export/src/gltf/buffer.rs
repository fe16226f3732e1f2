//! The one binary buffer of a glTF asset and the buffer views and accessors that slice it.

use gltf_json::accessor::{ComponentType, GenericComponentType, Type};
use gltf_json::buffer::Target;
use gltf_json::validation::{Checked, USize64};
use gltf_json::{Accessor, Index, Root};

/// glTF requires vertex attributes to start on 4-byte boundaries; every view is aligned so.
const VIEW_ALIGNMENT: usize = 4;

/// Bytes of buffer 0, appended to as accessors are created.
#[derive(Default)]
pub struct BufferBuilder {
    pub bytes: Vec<u8>,
}

/// What the values of an accessor are for, which decides its buffer-view target and bounds.
#[derive(Clone, Copy, PartialEq)]
pub enum Usage {
    /// A vertex attribute (`ARRAY_BUFFER`).
    Vertex,
    /// Triangle indices (`ELEMENT_ARRAY_BUFFER`).
    Index,
    /// Animation keyframes, inverse bind matrices: no GPU target.
    Other,
}

impl BufferBuilder {
    /// Float accessor of `values.len() / components(kind)` elements. `with_bounds` writes
    /// `min`/`max` (required for `POSITION` and animation inputs).
    pub fn push_f32(
        &mut self,
        root: &mut Root,
        values: &[f32],
        kind: Type,
        usage: Usage,
        with_bounds: bool,
    ) -> Index<Accessor> {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let bounds = with_bounds.then(|| bounds(values, kind.multiplicity()));
        self.push(root, &bytes, values.len() / kind.multiplicity(), ComponentType::F32, kind, usage, bounds)
    }

    /// `u16` triangle indices.
    pub fn push_indices(&mut self, root: &mut Root, indices: &[u16]) -> Index<Accessor> {
        let bytes: Vec<u8> = indices.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.push(root, &bytes, indices.len(), ComponentType::U16, Type::Scalar, Usage::Index, None)
    }

    /// `u8` joint indices, four per vertex (`JOINTS_0`).
    pub fn push_joints(&mut self, root: &mut Root, joints: &[[u8; 4]]) -> Index<Accessor> {
        let bytes: Vec<u8> = joints.iter().flatten().copied().collect();
        self.push(root, &bytes, joints.len(), ComponentType::U8, Type::Vec4, Usage::Vertex, None)
    }

    #[allow(clippy::too_many_arguments)]
    fn push(
        &mut self,
        root: &mut Root,
        bytes: &[u8],
        count: usize,
        component: ComponentType,
        kind: Type,
        usage: Usage,
        bounds: Option<(serde_json::Value, serde_json::Value)>,
    ) -> Index<Accessor> {
        self.pad_to(VIEW_ALIGNMENT);
        let view = root.push(gltf_json::buffer::View {
            buffer: Index::new(0),
            byte_length: USize64::from(bytes.len()),
            byte_offset: Some(USize64::from(self.bytes.len())),
            byte_stride: None,
            name: None,
            target: match usage {
                Usage::Vertex => Some(Checked::Valid(Target::ArrayBuffer)),
                Usage::Index => Some(Checked::Valid(Target::ElementArrayBuffer)),
                Usage::Other => None,
            },
            extensions: None,
            extras: Default::default(),
        });
        self.bytes.extend_from_slice(bytes);
        let (min, max) = bounds.unzip();
        root.push(Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(count),
            component_type: Checked::Valid(GenericComponentType(component)),
            extensions: None,
            extras: Default::default(),
            type_: Checked::Valid(kind),
            min,
            max,
            name: None,
            normalized: false,
            sparse: None,
        })
    }

    /// Zero bytes up to a multiple of `alignment` (GLB chunks and views need 4).
    pub fn pad_to(&mut self, alignment: usize) {
        let padded = self.bytes.len().div_ceil(alignment) * alignment;
        self.bytes.resize(padded, 0);
    }
}

/// Per-component `(min, max)` of interleaved `values`, as the JSON arrays glTF stores.
fn bounds(values: &[f32], components: usize) -> (serde_json::Value, serde_json::Value) {
    let mut min = vec![f32::INFINITY; components];
    let mut max = vec![f32::NEG_INFINITY; components];
    for element in values.chunks(components) {
        for (c, &v) in element.iter().enumerate() {
            min[c] = min[c].min(v);
            max[c] = max[c].max(v);
        }
    }
    (serde_json::json!(min), serde_json::json!(max))
}
