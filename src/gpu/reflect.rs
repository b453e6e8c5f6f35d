//! Reads what a compute kernel's SPIR-V declares: descriptor bindings, local size,
//! push-constant block size and specialization-constant ids, so the host can check what
//! it binds against what the shader expects when the pipeline is created.

use std::collections::HashMap;

/// The kind of a declared descriptor.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DescriptorKind {
    /// A storage buffer.
    StorageBuffer,
    /// A uniform buffer.
    UniformBuffer,
    /// A uniform texel buffer.
    UniformTexelBuffer,
    /// A sampled image with its sampler.
    CombinedImageSampler,
    /// A sampled image.
    SampledImage,
    /// A storage image.
    StorageImage,
    /// A sampler.
    Sampler,
}

/// What one kernel declares.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Reflection {
    /// (set, binding, kind), sorted.
    pub bindings: Vec<(u32, u32, DescriptorKind)>,
    /// The workgroup size (LocalSize).
    pub local_size: [u32; 3],
    /// Bytes of the push-constant block.
    pub push_constant_bytes: u32,
    /// The push-constant block's members in order: (name, offset, bytes); the name is empty
    /// where the module carries no debug names.
    pub push_constant_fields: Vec<(String, u32, u32)>,
    /// (constant_id, name) of each specialization constant, by id; the name is empty where
    /// the module carries no debug names.
    pub spec_constants: Vec<(u32, String)>,
    /// (binding, bytes) of each buffer block's fixed part (a trailing runtime array counts 0),
    /// so tests can hold the Rust mirrors of GLSL structs to what the compiler laid out.
    pub block_bytes: Vec<(u32, u32)>,
    /// (binding, stride) of each buffer block that ends in a runtime array: the size the
    /// compiler gave one element, for the Rust mirrors of arrays of structs.
    pub array_strides: Vec<(u32, u32)>,
}

const OP_NAME: u16 = 5;
const OP_MEMBER_NAME: u16 = 6;
const OP_ENTRY_POINT: u16 = 15;
const OP_EXECUTION_MODE: u16 = 16;
const OP_TYPE_INT: u16 = 21;
const OP_TYPE_FLOAT: u16 = 22;
const OP_TYPE_VECTOR: u16 = 23;
const OP_TYPE_MATRIX: u16 = 24;
const OP_TYPE_IMAGE: u16 = 25;
const OP_TYPE_SAMPLER: u16 = 26;
const OP_TYPE_SAMPLED_IMAGE: u16 = 27;
const OP_TYPE_ARRAY: u16 = 28;
const OP_TYPE_RUNTIME_ARRAY: u16 = 29;
const OP_TYPE_STRUCT: u16 = 30;
const OP_TYPE_POINTER: u16 = 32;
const OP_CONSTANT: u16 = 43;
const OP_FUNCTION_END: u16 = 56;
const OP_VARIABLE: u16 = 59;
const OP_DECORATE: u16 = 71;
const OP_MEMBER_DECORATE: u16 = 72;

const DECORATION_SPEC_ID: u32 = 1;
const DECORATION_BUFFER_BLOCK: u32 = 3;
const DECORATION_ARRAY_STRIDE: u32 = 6;
const DECORATION_BINDING: u32 = 33;
const DECORATION_DESCRIPTOR_SET: u32 = 34;
const DECORATION_OFFSET: u32 = 35;
const EXECUTION_MODE_LOCAL_SIZE: u32 = 17;
const DIM_BUFFER: u32 = 5;

const STORAGE_UNIFORM_CONSTANT: u32 = 0;
const STORAGE_UNIFORM: u32 = 2;
const STORAGE_PUSH_CONSTANT: u32 = 9;
const STORAGE_STORAGE_BUFFER: u32 = 12;

#[derive(Clone, Debug)]
enum Type {
    Scalar(u32),
    Vector(u32, u32),
    Matrix(u32, u32),
    Array(u32, u32),
    RuntimeArray,
    Struct(Vec<u32>),
    Image { sampled: u32, dim: u32 },
    Sampler,
    SampledImage(u32),
    Pointer(u32),
}

/// A SPIR-V literal string: UTF-8 bytes packed little-endian into words, NUL-terminated.
fn literal_string(words: &[u32]) -> String {
    let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).take_while(|&b| b != 0).collect();
    String::from_utf8_lossy(&bytes).into_owned()
}

/// Parses a SPIR-V module (as bytes, little-endian words).
pub fn reflect(kernel: &str, spirv: &[u8]) -> Result<Reflection, super::GpuError> {
    let bad = |problem: &str| super::GpuError::Spirv { kernel: kernel.into(), problem: problem.into() };
    if spirv.len() % 4 != 0 || spirv.len() < 20 {
        return Err(bad("length is not a whole number of words"));
    }
    let words: Vec<u32> = spirv.chunks_exact(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    if words[0] != 0x0723_0203 {
        return Err(bad("missing SPIR-V magic number"));
    }
    let mut types: HashMap<u32, Type> = HashMap::new();
    let mut constants: HashMap<u32, u32> = HashMap::new();
    let mut bindings: HashMap<u32, u32> = HashMap::new();
    let mut sets: HashMap<u32, u32> = HashMap::new();
    let mut buffer_blocks: Vec<u32> = Vec::new();
    let mut strides: HashMap<u32, u32> = HashMap::new();
    let mut offsets: HashMap<(u32, u32), u32> = HashMap::new();
    let mut member_names: HashMap<(u32, u32), String> = HashMap::new();
    let mut names: HashMap<u32, String> = HashMap::new();
    let mut spec_targets: Vec<(u32, u32)> = Vec::new();
    let mut variables: Vec<(u32, u32, u32)> = Vec::new();
    let mut reflection = Reflection::default();

    let mut at = 5;
    let mut last_opcode = 0u16;
    let mut entry_points = 0;
    while at < words.len() {
        let count = (words[at] >> 16) as usize;
        let opcode = (words[at] & 0xFFFF) as u16;
        if count == 0 || at + count > words.len() {
            return Err(bad("truncated instruction"));
        }
        let op = &words[at + 1..at + count];
        last_opcode = opcode;
        match opcode {
            OP_ENTRY_POINT => entry_points += 1,
            OP_NAME if op.len() >= 2 => {
                names.insert(op[0], literal_string(&op[1..]));
            }
            OP_MEMBER_NAME if op.len() >= 3 => {
                member_names.insert((op[0], op[1]), literal_string(&op[2..]));
            }
            OP_EXECUTION_MODE if op.len() >= 5 && op[1] == EXECUTION_MODE_LOCAL_SIZE => {
                reflection.local_size = [op[2], op[3], op[4]];
            }
            OP_TYPE_INT | OP_TYPE_FLOAT if op.len() >= 2 => {
                types.insert(op[0], Type::Scalar(op[1] / 8));
            }
            OP_TYPE_VECTOR if op.len() >= 3 => {
                types.insert(op[0], Type::Vector(op[1], op[2]));
            }
            OP_TYPE_MATRIX if op.len() >= 3 => {
                types.insert(op[0], Type::Matrix(op[1], op[2]));
            }
            OP_TYPE_IMAGE if op.len() >= 8 => {
                types.insert(op[0], Type::Image { sampled: op[6], dim: op[2] });
            }
            OP_TYPE_SAMPLER if !op.is_empty() => {
                types.insert(op[0], Type::Sampler);
            }
            OP_TYPE_SAMPLED_IMAGE if op.len() >= 2 => {
                types.insert(op[0], Type::SampledImage(op[1]));
            }
            OP_TYPE_ARRAY if op.len() >= 3 => {
                types.insert(op[0], Type::Array(op[1], op[2]));
            }
            OP_TYPE_RUNTIME_ARRAY if op.len() >= 2 => {
                types.insert(op[0], Type::RuntimeArray);
            }
            OP_TYPE_STRUCT if !op.is_empty() => {
                types.insert(op[0], Type::Struct(op[1..].to_vec()));
            }
            OP_TYPE_POINTER if op.len() >= 3 => {
                types.insert(op[0], Type::Pointer(op[2]));
            }
            OP_CONSTANT if op.len() >= 3 => {
                constants.insert(op[1], op[2]);
            }
            OP_VARIABLE if op.len() >= 3 => variables.push((op[0], op[1], op[2])),
            OP_DECORATE if op.len() >= 2 => match op[1] {
                DECORATION_BINDING if op.len() >= 3 => {
                    bindings.insert(op[0], op[2]);
                }
                DECORATION_DESCRIPTOR_SET if op.len() >= 3 => {
                    sets.insert(op[0], op[2]);
                }
                DECORATION_SPEC_ID if op.len() >= 3 => spec_targets.push((op[2], op[0])),
                DECORATION_BUFFER_BLOCK => buffer_blocks.push(op[0]),
                DECORATION_ARRAY_STRIDE if op.len() >= 3 => {
                    strides.insert(op[0], op[2]);
                }
                _ => {}
            },
            OP_MEMBER_DECORATE if op.len() >= 4 && op[2] == DECORATION_OFFSET => {
                offsets.insert((op[0], op[1]), op[3]);
            }
            _ => {}
        }
        at += count;
    }

    fn size_of(id: u32, types: &HashMap<u32, Type>, constants: &HashMap<u32, u32>, strides: &HashMap<u32, u32>, offsets: &HashMap<(u32, u32), u32>) -> u32 {
        match types.get(&id) {
            Some(Type::Scalar(bytes)) => *bytes,
            Some(Type::Vector(component, n)) => n * size_of(*component, types, constants, strides, offsets),
            Some(Type::Matrix(column, n)) => n * size_of(*column, types, constants, strides, offsets),
            Some(Type::Array(element, length)) => {
                let stride = strides.get(&id).copied().unwrap_or_else(|| size_of(*element, types, constants, strides, offsets));
                stride * constants.get(length).copied().unwrap_or(0)
            }
            Some(Type::Struct(members)) => members
                .iter()
                .enumerate()
                .map(|(i, &m)| offsets.get(&(id, i as u32)).copied().unwrap_or(0) + size_of(m, types, constants, strides, offsets))
                .max()
                .unwrap_or(0),
            _ => 0,
        }
    }

    for (pointer_type, id, storage) in variables {
        let pointee = match types.get(&pointer_type) {
            Some(Type::Pointer(pointee)) => *pointee,
            _ => continue,
        };
        if storage == STORAGE_PUSH_CONSTANT {
            reflection.push_constant_bytes = size_of(pointee, &types, &constants, &strides, &offsets);
            if let Some(Type::Struct(members)) = types.get(&pointee) {
                reflection.push_constant_fields = members
                    .iter()
                    .enumerate()
                    .map(|(i, &m)| {
                        let key = (pointee, i as u32);
                        (member_names.get(&key).cloned().unwrap_or_default(), offsets.get(&key).copied().unwrap_or(0), size_of(m, &types, &constants, &strides, &offsets))
                    })
                    .collect();
            }
            continue;
        }
        let (Some(&binding), Some(&set)) = (bindings.get(&id), sets.get(&id)) else { continue };
        let pointee_type = match types.get(&pointee) {
            Some(Type::Array(element, _)) => types.get(element),
            other => other,
        };
        let kind = match (storage, pointee_type) {
            (STORAGE_STORAGE_BUFFER, _) => DescriptorKind::StorageBuffer,
            (STORAGE_UNIFORM, _) if buffer_blocks.contains(&pointee) => DescriptorKind::StorageBuffer,
            (STORAGE_UNIFORM, _) => DescriptorKind::UniformBuffer,
            // A sampled buffer image (`usamplerBuffer`) is a uniform texel buffer.
            (STORAGE_UNIFORM_CONSTANT, Some(Type::SampledImage(image))) if matches!(types.get(image), Some(Type::Image { dim: DIM_BUFFER, .. })) => {
                DescriptorKind::UniformTexelBuffer
            }
            (STORAGE_UNIFORM_CONSTANT, Some(Type::SampledImage(_))) => DescriptorKind::CombinedImageSampler,
            (STORAGE_UNIFORM_CONSTANT, Some(Type::Image { sampled: 1, dim: DIM_BUFFER })) => DescriptorKind::UniformTexelBuffer,
            (STORAGE_UNIFORM_CONSTANT, Some(Type::Image { sampled: 2, dim })) if *dim != DIM_BUFFER => DescriptorKind::StorageImage,
            (STORAGE_UNIFORM_CONSTANT, Some(Type::Image { dim, .. })) if *dim != DIM_BUFFER => DescriptorKind::SampledImage,
            (STORAGE_UNIFORM_CONSTANT, Some(Type::Sampler)) => DescriptorKind::Sampler,
            _ => return Err(bad(&format!("binding {binding} has a descriptor type this engine does not bind"))),
        };
        if matches!(kind, DescriptorKind::StorageBuffer | DescriptorKind::UniformBuffer) {
            reflection.block_bytes.push((binding, size_of(pointee, &types, &constants, &strides, &offsets)));
            if let Some(Type::Struct(members)) = types.get(&pointee) {
                if let Some(&last) = members.last() {
                    if let (Some(Type::RuntimeArray), Some(&stride)) = (types.get(&last), strides.get(&last)) {
                        reflection.array_strides.push((binding, stride));
                    }
                }
            }
        }
        reflection.bindings.push((set, binding, kind));
    }
    // A module cut at an instruction boundary parses cleanly up to the cut; a valid one has
    // an entry point and ends with the end of its last function.
    if entry_points == 0 {
        return Err(bad("no entry point"));
    }
    if last_opcode != OP_FUNCTION_END {
        return Err(bad("module does not end with OpFunctionEnd (truncated?)"));
    }
    reflection.bindings.sort_by_key(|b| (b.0, b.1));
    reflection.spec_constants = spec_targets.into_iter().map(|(id, target)| (id, names.get(&target).cloned().unwrap_or_default())).collect();
    reflection.spec_constants.sort_unstable();
    reflection.block_bytes.sort_unstable();
    reflection.array_strides.sort_unstable();
    if reflection.local_size == [0, 0, 0] {
        return Err(bad("no LocalSize execution mode (is it a compute shader?)"));
    }
    Ok(reflection)
}
