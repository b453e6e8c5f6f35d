//! Buffers and 3-D images on gpu-allocator. Filling and reading them through staging
//! copies is `transfer`, which records commands; this module records none.

use std::sync::Arc;

use ash::vk;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};
use gpu_allocator::MemoryLocation;
use std::sync::atomic::Ordering;

use super::context::{Context, DeviceShared};
use super::error::{vk_err, GpuError};

/// Where a buffer lives and what it is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BufferUsage {
    /// Device-local storage buffer, filled and read back through staging copies.
    Storage,
    /// Host-visible storage buffer the host writes directly (small parameter blocks).
    HostStorage,
    /// Host-visible source of an upload.
    Upload,
    /// Host-visible destination of a download.
    Readback,
}

impl BufferUsage {
    fn flags(self) -> vk::BufferUsageFlags {
        let transfer = vk::BufferUsageFlags::TRANSFER_SRC | vk::BufferUsageFlags::TRANSFER_DST;
        match self {
            BufferUsage::Storage | BufferUsage::HostStorage => {
                vk::BufferUsageFlags::STORAGE_BUFFER | vk::BufferUsageFlags::UNIFORM_BUFFER | vk::BufferUsageFlags::UNIFORM_TEXEL_BUFFER | transfer
            }
            BufferUsage::Upload => vk::BufferUsageFlags::TRANSFER_SRC,
            BufferUsage::Readback => vk::BufferUsageFlags::TRANSFER_DST,
        }
    }
    fn location(self) -> MemoryLocation {
        match self {
            BufferUsage::Storage => MemoryLocation::GpuOnly,
            BufferUsage::HostStorage | BufferUsage::Upload => MemoryLocation::CpuToGpu,
            BufferUsage::Readback => MemoryLocation::GpuToCpu,
        }
    }
}

fn allocate(
    shared: &DeviceShared,
    name: &str,
    requirements: vk::MemoryRequirements,
    location: MemoryLocation,
    linear: bool,
) -> Result<Allocation, GpuError> {
    let mut guard = shared.allocator.lock().map_err(|_| GpuError::Allocation {
        what: name.into(),
        message: "allocator lock poisoned".into(),
    })?;
    let allocator = guard.as_mut().ok_or_else(|| GpuError::Allocation { what: name.into(), message: "device closed".into() })?;
    let allocated = shared.allocated.load(Ordering::Relaxed);
    if shared.memory_limit.is_some_and(|limit| allocated.saturating_add(requirements.size) > limit) {
        return Err(GpuError::OutOfMemory { what: name.into(), bytes: requirements.size });
    }
    let allocation = allocator
        .allocate(&AllocationCreateDesc {
            name,
            requirements,
            location,
            linear,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        })
        .map_err(|e| match e {
            gpu_allocator::AllocationError::OutOfMemory => {
                GpuError::OutOfMemory { what: name.into(), bytes: requirements.size }
            }
            other => GpuError::Allocation { what: name.into(), message: other.to_string() },
        })?;
    shared.allocated.fetch_add(allocation.size(), Ordering::Relaxed);
    Ok(allocation)
}

fn free(shared: &DeviceShared, allocation: Option<Allocation>) {
    if let (Some(allocation), Ok(mut guard)) = (allocation, shared.allocator.lock()) {
        if let Some(allocator) = guard.as_mut() {
            shared.allocated.fetch_sub(allocation.size().min(shared.allocated.load(Ordering::Relaxed)), Ordering::Relaxed);
            // Freeing can only fail for an allocation of another allocator; ours never is.
            let _ = allocator.free(allocation);
        }
    }
}

/// A buffer and its memory; destroyed on drop.
pub struct Buffer {
    shared: Arc<DeviceShared>,
    pub(crate) buffer: vk::Buffer,
    allocation: Option<Allocation>,
    pub(super) size: u64,
    pub(super) usage: BufferUsage,
    pub(super) name: String,
    /// The buffer as texels of one, two and four 32-bit words (R32_UINT, R32G32_UINT,
    /// R32G32B32A32_UINT) for kernels that read it as a uniform texel buffer
    /// (`has_texel_view`); null where it has none.
    pub(crate) texel_views: [vk::BufferView; 3],
}

impl Buffer {
    /// A buffer of `size` bytes (at least 4), named `name` in validation messages and captures.
    pub fn new(ctx: &Context, name: &str, size: u64, usage: BufferUsage) -> Result<Buffer, GpuError> {
        let size = size.max(4).next_multiple_of(4);
        let limit = ctx.info().max_storage_buffer_range as u64;
        if matches!(usage, BufferUsage::Storage | BufferUsage::HostStorage) && size > limit {
            return Err(GpuError::Unsupported(format!(
                "a storage buffer of {size} bytes for {name} (maxStorageBufferRange is {limit}); use a smaller image"
            )));
        }
        let shared = ctx.shared.clone();
        let info = vk::BufferCreateInfo::default().size(size).usage(usage.flags()).sharing_mode(vk::SharingMode::EXCLUSIVE);
        let buffer = unsafe { shared.device.create_buffer(&info, None) }.map_err(vk_err("vkCreateBuffer"))?;
        let requirements = unsafe { shared.device.get_buffer_memory_requirements(buffer) };
        let allocation = match allocate(&shared, name, requirements, usage.location(), true) {
            Ok(a) => a,
            Err(e) => {
                unsafe { shared.device.destroy_buffer(buffer, None) };
                return Err(e);
            }
        };
        let bound = unsafe { shared.device.bind_buffer_memory(buffer, allocation.memory(), allocation.offset()) };
        let result = Buffer { shared: shared.clone(), buffer, allocation: Some(allocation), size, usage, name: name.into(), texel_views: [vk::BufferView::null(); 3] };
        bound.map_err(vk_err("vkBindBufferMemory"))?;
        shared.name(buffer, name);
        let mut result = result;
        if usage == BufferUsage::Storage {
            // Uniform texel buffers of these formats are required of every device.
            let formats = [vk::Format::R32_UINT, vk::Format::R32G32_UINT, vk::Format::R32G32B32A32_UINT];
            for (view, (format, words)) in result.texel_views.iter_mut().zip(formats.into_iter().zip([1u64, 2, 4])) {
                // The whole texels the buffer holds (a view's range is a multiple of its texel).
                let texel = 4 * words;
                let texels = size / texel;
                if texels > 0 && texels <= ctx.info().max_texel_buffer_elements as u64 {
                    let info = vk::BufferViewCreateInfo::default().buffer(buffer).format(format).offset(0).range(texels * texel);
                    *view = unsafe { shared.device.create_buffer_view(&info, None) }.map_err(vk_err("vkCreateBufferView"))?;
                }
            }
        }
        Ok(result)
    }

    /// Its size in bytes.
    pub fn size(&self) -> u64 {
        self.size
    }

    /// Whether kernels can read the buffer's 32-bit words as the texels of a uniform texel
    /// buffer (`usamplerBuffer`, `texelFetch`): every device-local storage buffer within
    /// maxTexelBufferElements words has that view. On a CPU device a texel fetch is a plain
    /// gather, where a storage-buffer read at a per-lane address is a bounds-checked load per
    /// lane.
    pub fn has_texel_view(&self) -> bool {
        self.has_texel_view_of(1)
    }

    /// Whether kernels can read the buffer as texels of `words` 32-bit words (1, 2 or 4:
    /// `BindingKind::TexelBuffer`, `TexelBuffer2`, `TexelBuffer4`): the whole texels it holds,
    /// where it holds at least one and at most maxTexelBufferElements.
    pub fn has_texel_view_of(&self, words: u32) -> bool {
        self.texel_view(words) != vk::BufferView::null()
    }

    /// The view of `words`-word texels (1, 2 or 4: `BindingKind::texel_words`); null where
    /// the buffer has none.
    pub(crate) fn texel_view(&self, words: u32) -> vk::BufferView {
        match words {
            1 => self.texel_views[0],
            2 => self.texel_views[1],
            4 => self.texel_views[2],
            _ => vk::BufferView::null(),
        }
    }

    /// Its debug name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Writes into a host-visible buffer.
    pub fn write(&mut self, offset: u64, bytes: &[u8]) -> Result<(), GpuError> {
        let name = self.name.clone();
        let slice = self
            .allocation
            .as_mut()
            .and_then(|a| a.mapped_slice_mut())
            .ok_or_else(|| GpuError::Interface { kernel: name.clone(), problem: "buffer is not host-visible".into() })?;
        let start = offset as usize;
        let end = start + bytes.len();
        if end > slice.len() {
            return Err(GpuError::Interface { kernel: name, problem: format!("write of {end} bytes past the end") });
        }
        slice[start..end].copy_from_slice(bytes);
        Ok(())
    }

    /// The contents of a host-visible buffer.
    pub fn read(&self) -> Result<&[u8], GpuError> {
        self.allocation
            .as_ref()
            .and_then(|a| a.mapped_slice())
            .map(|s| &s[..self.size as usize])
            .ok_or_else(|| GpuError::Interface { kernel: self.name.clone(), problem: "buffer is not host-visible".into() })
    }

}

impl Drop for Buffer {
    fn drop(&mut self) {
        unsafe {
            for view in self.texel_views {
                self.shared.device.destroy_buffer_view(view, None);
            }
            self.shared.device.destroy_buffer(self.buffer, None);
        }
        free(&self.shared, self.allocation.take());
    }
}

/// Texel formats of sampled images.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TexelFormat {
    /// One 8-bit channel, normalized.
    R8Unorm,
    /// One 16-bit channel, normalized.
    R16Unorm,
    /// One 32-bit float channel.
    R32Float,
    /// Four 8-bit channels, normalized.
    Rgba8Unorm,
    /// Four 32-bit float channels.
    Rgba32Float,
}

impl TexelFormat {
    pub(crate) fn vk(self) -> vk::Format {
        match self {
            TexelFormat::R8Unorm => vk::Format::R8_UNORM,
            TexelFormat::R16Unorm => vk::Format::R16_UNORM,
            TexelFormat::R32Float => vk::Format::R32_SFLOAT,
            TexelFormat::Rgba8Unorm => vk::Format::R8G8B8A8_UNORM,
            TexelFormat::Rgba32Float => vk::Format::R32G32B32A32_SFLOAT,
        }
    }
    /// Bytes of one texel.
    pub fn bytes(self) -> u64 {
        match self {
            TexelFormat::R8Unorm => 1,
            TexelFormat::R16Unorm => 2,
            TexelFormat::R32Float | TexelFormat::Rgba8Unorm => 4,
            TexelFormat::Rgba32Float => 16,
        }
    }
}

/// A sampled 2-D or 3-D image with its view and a trilinear, clamp-to-edge sampler
/// (texelFetch ignores the filter). Between uploads and downloads it is in
/// SHADER_READ_ONLY_OPTIMAL layout.
pub struct Image {
    shared: Arc<DeviceShared>,
    pub(crate) image: vk::Image,
    pub(crate) view: vk::ImageView,
    pub(crate) sampler: vk::Sampler,
    allocation: Option<Allocation>,
    pub(super) extent: [u32; 3],
    three_d: bool,
    pub(super) format: TexelFormat,
    pub(super) name: String,
}

impl Image {
    /// An image of `extent` whose contents are to be uploaded (`transfer`), checked against
    /// the `texels` that will fill it.
    pub(super) fn create(ctx: &Context, name: &str, extent: [u32; 3], three_d: bool, format: TexelFormat, texels: &[u8]) -> Result<Image, GpuError> {
        if !ctx.supports_sampled(format.vk()) {
            return Err(GpuError::Unsupported(format!("sampled images of format {:?}", format.vk())));
        }
        let expected = extent.iter().map(|&e| e as u64).product::<u64>() * format.bytes();
        if expected != texels.len() as u64 {
            return Err(GpuError::Interface { kernel: name.into(), problem: format!("{} texel bytes given, {expected} needed", texels.len()) });
        }
        let shared = ctx.shared.clone();
        let device = &shared.device;
        let info = vk::ImageCreateInfo::default()
            .image_type(if three_d { vk::ImageType::TYPE_3D } else { vk::ImageType::TYPE_2D })
            .format(format.vk())
            .extent(vk::Extent3D { width: extent[0], height: extent[1], depth: extent[2] })
            .mip_levels(1)
            .array_layers(1)
            .samples(vk::SampleCountFlags::TYPE_1)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_DST | vk::ImageUsageFlags::TRANSFER_SRC)
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        let image = unsafe { device.create_image(&info, None) }.map_err(vk_err("vkCreateImage"))?;
        let requirements = unsafe { device.get_image_memory_requirements(image) };
        let allocation = match allocate(&shared, name, requirements, MemoryLocation::GpuOnly, false) {
            Ok(a) => a,
            Err(e) => {
                unsafe { device.destroy_image(image, None) };
                return Err(e);
            }
        };
        let mut result = Image {
            shared: shared.clone(),
            image,
            view: vk::ImageView::null(),
            sampler: vk::Sampler::null(),
            allocation: Some(allocation),
            extent,
            three_d,
            format,
            name: name.into(),
        };
        let allocation = result.allocation.as_ref().map(|a| (unsafe { a.memory() }, a.offset()));
        if let Some((memory, offset)) = allocation {
            unsafe { device.bind_image_memory(image, memory, offset) }.map_err(vk_err("vkBindImageMemory"))?;
        }
        shared.name(image, name);
        let view_info = vk::ImageViewCreateInfo::default()
            .image(image)
            .view_type(if three_d { vk::ImageViewType::TYPE_3D } else { vk::ImageViewType::TYPE_2D })
            .format(format.vk())
            .subresource_range(color_range());
        result.view = unsafe { device.create_image_view(&view_info, None) }.map_err(vk_err("vkCreateImageView"))?;
        shared.name(result.view, &format!("{name}.view"));
        let sampler_info = vk::SamplerCreateInfo::default()
            .mag_filter(vk::Filter::LINEAR)
            .min_filter(vk::Filter::LINEAR)
            .address_mode_u(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .address_mode_v(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .address_mode_w(vk::SamplerAddressMode::CLAMP_TO_EDGE);
        result.sampler = unsafe { device.create_sampler(&sampler_info, None) }.map_err(vk_err("vkCreateSampler"))?;
        shared.name(result.sampler, &format!("{name}.sampler"));

        Ok(result)
    }

    /// Its width, height and depth in texels.
    pub fn extent(&self) -> [u32; 3] {
        self.extent
    }

    /// Whether it is a 3-D image.
    pub fn is_3d(&self) -> bool {
        self.three_d
    }
}

pub(crate) fn color_range() -> vk::ImageSubresourceRange {
    vk::ImageSubresourceRange {
        aspect_mask: vk::ImageAspectFlags::COLOR,
        base_mip_level: 0,
        level_count: 1,
        base_array_layer: 0,
        layer_count: 1,
    }
}

impl Drop for Image {
    fn drop(&mut self) {
        unsafe {
            self.shared.device.destroy_sampler(self.sampler, None);
            self.shared.device.destroy_image_view(self.view, None);
            self.shared.device.destroy_image(self.image, None);
        }
        free(&self.shared, self.allocation.take());
    }
}
