//! Compute kernels: a pipeline built from embedded SPIR-V with specialization constants,
//! push constants and a push-descriptor set layout, checked against the SPIR-V's reflection.

use std::sync::Arc;

use ash::vk;

use super::context::{Context, DeviceShared};
use super::error::{vk_err, GpuError};
use super::push::PushField;
use super::reflect::{reflect, DescriptorKind};

/// What the host binds at one binding slot of set 0 (in slot order).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BindingKind {
    /// A storage buffer.
    StorageBuffer,
    /// A small read-only block (parameters, the transfer-function table): a uniform buffer,
    /// which a CPU device reads as one scalar load where every lane reads the same address,
    /// and as plain gathers otherwise, where a storage buffer costs a bounds-checked load per
    /// lane.
    UniformBuffer,
    /// A buffer read as 32-bit texels (`usamplerBuffer`) through its texel view
    /// (`Buffer::has_texel_view`): large read-only tables read at a per-lane address.
    TexelBuffer,
    /// The same as texels of two 32-bit words (`uvec2` a fetch): on a CPU device one gather
    /// of 64-bit texels instead of two of words.
    TexelBuffer2,
    /// The same as texels of four 32-bit words (`uvec4` a fetch).
    TexelBuffer4,
    /// A 3-D image read with texelFetch through a combined image sampler.
    SampledImage,
}

impl BindingKind {
    /// The 32-bit words of a texel buffer's texel (0 for the other kinds).
    pub(crate) fn texel_words(self) -> u32 {
        match self {
            BindingKind::TexelBuffer => 1,
            BindingKind::TexelBuffer2 => 2,
            BindingKind::TexelBuffer4 => 4,
            _ => 0,
        }
    }

    fn descriptor(self) -> DescriptorKind {
        match self {
            BindingKind::StorageBuffer => DescriptorKind::StorageBuffer,
            BindingKind::UniformBuffer => DescriptorKind::UniformBuffer,
            BindingKind::TexelBuffer | BindingKind::TexelBuffer2 | BindingKind::TexelBuffer4 => DescriptorKind::UniformTexelBuffer,
            BindingKind::SampledImage => DescriptorKind::CombinedImageSampler,
        }
    }
    pub(crate) fn vk(self) -> vk::DescriptorType {
        match self {
            BindingKind::StorageBuffer => vk::DescriptorType::STORAGE_BUFFER,
            BindingKind::UniformBuffer => vk::DescriptorType::UNIFORM_BUFFER,
            BindingKind::TexelBuffer | BindingKind::TexelBuffer2 | BindingKind::TexelBuffer4 => vk::DescriptorType::UNIFORM_TEXEL_BUFFER,
            BindingKind::SampledImage => vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
        }
    }
}

/// One specialization constant: its name in the kernel's GLSL and its 32-bit value (bools are
/// 0 or 1). The kernel finds its `constant_id` by that name in the SPIR-V, so the host never
/// writes an id.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SpecConstant {
    /// The constant's name in the kernel's GLSL.
    pub name: &'static str,
    /// Its value (bools 0 or 1).
    pub value: u32,
}

impl SpecConstant {
    /// The constant `name` set to `value`.
    pub fn new(name: &'static str, value: u32) -> Self {
        SpecConstant { name, value }
    }

    /// The boolean constant `name` set to `value`.
    pub fn bool(name: &'static str, value: bool) -> Self {
        SpecConstant { name, value: value as u32 }
    }
}

/// Everything the host says about a kernel; checked against its SPIR-V.
pub struct KernelDesc<'a> {
    /// The kernel's name, as its debug label and errors say it.
    pub name: &'a str,
    /// Its SPIR-V.
    pub spirv: &'a [u8],
    /// What the host binds at each slot of set 0, in slot order.
    pub bindings: &'a [BindingKind],
    /// The push-constant block's fields (`PushConstants::FIELDS`; `&[]` for none).
    pub push: &'static [PushField],
    /// The specialization constants set, by name.
    pub spec_constants: &'a [SpecConstant],
}

/// A compute pipeline and its layouts; destroyed on drop.
pub struct Kernel {
    shared: Arc<DeviceShared>,
    pub(crate) pipeline: vk::Pipeline,
    pub(crate) layout: vk::PipelineLayout,
    set_layout: vk::DescriptorSetLayout,
    pub(crate) bindings: Vec<BindingKind>,
    pub(crate) push: &'static [PushField],
    push_constant_bytes: u32,
    local_size: [u32; 3],
    /// The specialization constants it was built with, for the record of what ran.
    spec_constants: Vec<SpecConstant>,
    name: String,
}

impl Kernel {
    /// Builds the pipeline after checking bindings, push-constant size and specialization constants (by name) against the SPIR-V.
    pub fn new(ctx: &Context, desc: &KernelDesc<'_>) -> Result<Kernel, GpuError> {
        Self::build(ctx, desc, None)
    }

    /// `new`, with every subgroup of the kernel `subgroup_size` lanes wide (Vulkan 1.3
    /// subgroup size control; refused where the device cannot).
    pub fn with_subgroup_size(ctx: &Context, desc: &KernelDesc<'_>, subgroup_size: u32) -> Result<Kernel, GpuError> {
        let info = ctx.info();
        if !info.subgroup_size_control {
            return Err(GpuError::Unsupported("choosing the subgroup size of a compute kernel (subgroupSizeControl)".into()));
        }
        if !subgroup_size.is_power_of_two() || !(info.min_subgroup_size..=info.max_subgroup_size).contains(&subgroup_size) {
            return Err(GpuError::Unsupported(format!("subgroups of {subgroup_size} lanes (the device allows powers of two from {} to {})", info.min_subgroup_size, info.max_subgroup_size)));
        }
        Self::build(ctx, desc, Some(subgroup_size))
    }

    fn build(ctx: &Context, desc: &KernelDesc<'_>, subgroup_size: Option<u32>) -> Result<Kernel, GpuError> {
        let mismatch = |problem: String| GpuError::Interface { kernel: desc.name.into(), problem };
        let declared = reflect(desc.name, desc.spirv)?;
        let host: Vec<(u32, u32, DescriptorKind)> =
            desc.bindings.iter().enumerate().map(|(i, b)| (0, i as u32, b.descriptor())).collect();
        if declared.bindings != host {
            return Err(mismatch(format!("shader declares bindings {:?}, host binds {:?}", declared.bindings, host)));
        }
        let push_constant_bytes = desc.push.iter().map(|f| f.offset + f.bytes).max().unwrap_or(0);
        let host_fields: Vec<(&str, u32, u32)> = desc.push.iter().map(|f| (f.name, f.offset, f.bytes)).collect();
        let shader_fields: Vec<(&str, u32, u32)> = declared.push_constant_fields.iter().map(|(n, o, b)| (n.as_str(), *o, *b)).collect();
        let same_field = |(h, s): (&(&str, u32, u32), &(&str, u32, u32))| h.1 == s.1 && h.2 == s.2 && (s.0.is_empty() || h.0 == s.0);
        if declared.push_constant_bytes != push_constant_bytes || host_fields.len() != shader_fields.len() || !host_fields.iter().zip(&shader_fields).all(same_field) {
            return Err(mismatch(format!("shader declares the push constants (name, offset, bytes) {shader_fields:?}, host pushes {host_fields:?}")));
        }
        let mut spec_ids = Vec::with_capacity(desc.spec_constants.len());
        for constant in desc.spec_constants {
            match declared.spec_constants.iter().find(|(_, name)| name == constant.name) {
                Some(&(id, _)) if !spec_ids.contains(&id) => spec_ids.push(id),
                Some(_) => return Err(mismatch(format!("host sets specialization constant {} twice", constant.name))),
                None => {
                    let names: Vec<&str> = declared.spec_constants.iter().map(|(_, n)| n.as_str()).collect();
                    return Err(mismatch(format!("host sets specialization constant {} the shader lacks (it declares {names:?})", constant.name)));
                }
            }
        }
        let invocations: u32 = declared.local_size.iter().product();
        if invocations > ctx.info().max_compute_workgroup_invocations {
            return Err(GpuError::Unsupported(format!("{} invocations per workgroup in {}", invocations, desc.name)));
        }

        let shared = ctx.shared.clone();
        let device = &shared.device;
        let words: Vec<u32> = desc.spirv.chunks_exact(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        let module = unsafe { device.create_shader_module(&vk::ShaderModuleCreateInfo::default().code(&words), None) }
            .map_err(vk_err("vkCreateShaderModule"))?;

        let layout_bindings: Vec<vk::DescriptorSetLayoutBinding> = desc
            .bindings
            .iter()
            .enumerate()
            .map(|(i, b)| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(i as u32)
                    .descriptor_type(b.vk())
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::COMPUTE)
            })
            .collect();
        let set_info = vk::DescriptorSetLayoutCreateInfo::default()
            .flags(vk::DescriptorSetLayoutCreateFlags::PUSH_DESCRIPTOR_KHR)
            .bindings(&layout_bindings);
        let set_layout = unsafe { device.create_descriptor_set_layout(&set_info, None) };
        let set_layout = match set_layout {
            Ok(l) => l,
            Err(e) => {
                unsafe { device.destroy_shader_module(module, None) };
                return Err(GpuError::vk("vkCreateDescriptorSetLayout", e));
            }
        };
        let push_ranges = [vk::PushConstantRange::default()
            .stage_flags(vk::ShaderStageFlags::COMPUTE)
            .offset(0)
            .size(push_constant_bytes)];
        let set_layouts = [set_layout];
        let mut layout_info = vk::PipelineLayoutCreateInfo::default().set_layouts(&set_layouts);
        if push_constant_bytes > 0 {
            layout_info = layout_info.push_constant_ranges(&push_ranges);
        }
        let mut kernel = Kernel {
            shared: shared.clone(),
            pipeline: vk::Pipeline::null(),
            layout: vk::PipelineLayout::null(),
            set_layout,
            bindings: desc.bindings.to_vec(),
            push: desc.push,
            push_constant_bytes,
            local_size: declared.local_size,
            spec_constants: desc.spec_constants.to_vec(),
            name: desc.name.into(),
        };
        let built = (|| {
            kernel.layout = unsafe { device.create_pipeline_layout(&layout_info, None) }.map_err(vk_err("vkCreatePipelineLayout"))?;
            let entries: Vec<vk::SpecializationMapEntry> = desc
                .spec_constants
                .iter()
                .zip(&spec_ids)
                .enumerate()
                .map(|(i, (_, &id))| vk::SpecializationMapEntry { constant_id: id, offset: 4 * i as u32, size: 4 })
                .collect();
            let data: Vec<u8> = desc.spec_constants.iter().flat_map(|c| c.value.to_le_bytes()).collect();
            let specialization = vk::SpecializationInfo::default().map_entries(&entries).data(&data);
            let mut required = vk::PipelineShaderStageRequiredSubgroupSizeCreateInfo::default().required_subgroup_size(subgroup_size.unwrap_or(0));
            let mut stage = vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::COMPUTE)
                .module(module)
                .name(c"main")
                .specialization_info(&specialization);
            if subgroup_size.is_some() {
                stage = stage.push_next(&mut required);
            }
            let info = vk::ComputePipelineCreateInfo::default().stage(stage).layout(kernel.layout);
            let pipelines = unsafe { device.create_compute_pipelines(vk::PipelineCache::null(), &[info], None) }
                .map_err(|(_, e)| GpuError::vk("vkCreateComputePipelines", e))?;
            kernel.pipeline = pipelines[0];
            Ok::<(), GpuError>(())
        })();
        unsafe { device.destroy_shader_module(module, None) };
        built?;
        shared.name(kernel.pipeline, desc.name);
        shared.name(kernel.layout, &format!("{}.layout", desc.name));
        shared.name(set_layout, &format!("{}.set_layout", desc.name));
        Ok(kernel)
    }

    /// The workgroup size the SPIR-V declares; dispatches are sized by item count from it.
    pub fn local_size(&self) -> [u32; 3] {
        self.local_size
    }

    /// The kernel's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The specialization constants it was built with.
    pub fn spec_constants(&self) -> &[SpecConstant] {
        &self.spec_constants
    }

    pub(crate) fn push_constant_bytes(&self) -> u32 {
        self.push_constant_bytes
    }
}

impl Drop for Kernel {
    fn drop(&mut self) {
        unsafe {
            self.shared.device.destroy_pipeline(self.pipeline, None);
            self.shared.device.destroy_pipeline_layout(self.layout, None);
            self.shared.device.destroy_descriptor_set_layout(self.set_layout, None);
        }
    }
}
