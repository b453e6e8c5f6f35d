//! Presenting to a window: surface, swapchain and the copy of a packed 8-bit image into
//! the next swapchain image. One frame in flight: `present` waits for its copy, so the
//! ownership policy of the GPU layer holds (nothing is destroyed while the GPU uses it).

use ash::vk;
use raw_window_handle::{RawDisplayHandle, RawWindowHandle};

use super::context::Context;
use super::error::{vk_err, GpuError};
use super::memory::{color_range, Buffer};

/// What became of a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Presented {
    /// The frame was shown.
    Shown,
    /// The window changed: call `resize` with its new size before the next frame.
    OutOfDate,
}

/// A window's surface and swapchain.
pub struct Presenter {
    ctx: Context,
    surface_fn: ash::khr::surface::Instance,
    swapchain_fn: ash::khr::swapchain::Device,
    surface: vk::SurfaceKHR,
    swapchain: vk::SwapchainKHR,
    images: Vec<vk::Image>,
    /// One per swapchain image: signalled by the copy, waited for by the presentation.
    copied: Vec<vk::Semaphore>,
    format: vk::Format,
    extent: vk::Extent2D,
    pool: vk::CommandPool,
    commands: vk::CommandBuffer,
    acquired: vk::Semaphore,
    fence: vk::Fence,
}

impl Presenter {
    /// A surface for the window and a swapchain of `width` x `height` (the surface's size
    /// where the window system fixes it). The context must have been opened with the display.
    pub fn new(ctx: &Context, display: RawDisplayHandle, window: RawWindowHandle, width: u32, height: u32) -> Result<Presenter, GpuError> {
        let shared = &ctx.shared;
        let surface_fn = ash::khr::surface::Instance::new(&shared.entry, &shared.instance);
        let surface = unsafe { ash_window::create_surface(&shared.entry, &shared.instance, display, window, None) }.map_err(vk_err("vkCreateSurfaceKHR"))?;
        let mut presenter = Presenter {
            ctx: ctx.clone(),
            swapchain_fn: ash::khr::swapchain::Device::new(&shared.instance, &shared.device),
            surface_fn,
            surface,
            swapchain: vk::SwapchainKHR::null(),
            images: Vec::new(),
            copied: Vec::new(),
            format: vk::Format::UNDEFINED,
            extent: vk::Extent2D::default(),
            pool: vk::CommandPool::null(),
            commands: vk::CommandBuffer::null(),
            acquired: vk::Semaphore::null(),
            fence: vk::Fence::null(),
        };
        let supported = unsafe { presenter.surface_fn.get_physical_device_surface_support(shared.physical, shared.queue_family, surface) }
            .map_err(vk_err("vkGetPhysicalDeviceSurfaceSupportKHR"))?;
        if !supported {
            return Err(GpuError::Unsupported("presenting from the compute queue to this window".into()));
        }
        let device = &shared.device;
        let pool_info = vk::CommandPoolCreateInfo::default().queue_family_index(shared.queue_family).flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        presenter.pool = unsafe { device.create_command_pool(&pool_info, None) }.map_err(vk_err("vkCreateCommandPool"))?;
        let info = vk::CommandBufferAllocateInfo::default().command_pool(presenter.pool).level(vk::CommandBufferLevel::PRIMARY).command_buffer_count(1);
        presenter.commands = unsafe { device.allocate_command_buffers(&info) }.map_err(vk_err("vkAllocateCommandBuffers"))?[0];
        presenter.acquired = unsafe { device.create_semaphore(&vk::SemaphoreCreateInfo::default(), None) }.map_err(vk_err("vkCreateSemaphore"))?;
        presenter.fence = unsafe { device.create_fence(&vk::FenceCreateInfo::default(), None) }.map_err(vk_err("vkCreateFence"))?;
        shared.name(presenter.commands, "present");
        presenter.resize(width, height)?;
        Ok(presenter)
    }

    /// The swapchain's size in pixels (0 x 0 while the window is minimised).
    pub fn extent(&self) -> [u32; 2] {
        [self.extent.width, self.extent.height]
    }

    /// Whether the swapchain's bytes are in B, G, R, A order (else R, G, B, A).
    pub fn bgra(&self) -> bool {
        self.format == vk::Format::B8G8R8A8_UNORM
    }

    /// Recreates the swapchain for a window of `width` x `height`.
    pub fn resize(&mut self, width: u32, height: u32) -> Result<(), GpuError> {
        let shared = self.ctx.shared.clone();
        unsafe { shared.device.device_wait_idle() }.map_err(vk_err("vkDeviceWaitIdle"))?;
        let caps = unsafe { self.surface_fn.get_physical_device_surface_capabilities(shared.physical, self.surface) }
            .map_err(vk_err("vkGetPhysicalDeviceSurfaceCapabilitiesKHR"))?;
        if !caps.supported_usage_flags.contains(vk::ImageUsageFlags::TRANSFER_DST) {
            return Err(GpuError::Unsupported("copying into swapchain images (TRANSFER_DST)".into()));
        }
        let extent = if caps.current_extent.width != u32::MAX {
            caps.current_extent
        } else {
            vk::Extent2D {
                width: width.clamp(caps.min_image_extent.width, caps.max_image_extent.width),
                height: height.clamp(caps.min_image_extent.height, caps.max_image_extent.height),
            }
        };
        self.destroy_swapchain();
        self.extent = extent;
        if extent.width == 0 || extent.height == 0 {
            return Ok(()); // minimised: no swapchain until the window has a size again
        }
        let formats = unsafe { self.surface_fn.get_physical_device_surface_formats(shared.physical, self.surface) }
            .map_err(vk_err("vkGetPhysicalDeviceSurfaceFormatsKHR"))?;
        let format = [vk::Format::B8G8R8A8_UNORM, vk::Format::R8G8B8A8_UNORM]
            .into_iter()
            .find_map(|wanted| formats.iter().find(|f| f.format == wanted).copied())
            .ok_or_else(|| GpuError::Unsupported(format!("an 8-bit UNORM swapchain format (the surface offers {:?})", formats.iter().map(|f| f.format).collect::<Vec<_>>())))?;
        self.format = format.format;
        let image_count = if caps.max_image_count == 0 { caps.min_image_count + 1 } else { (caps.min_image_count + 1).min(caps.max_image_count) };
        let info = vk::SwapchainCreateInfoKHR::default()
            .surface(self.surface)
            .min_image_count(image_count)
            .image_format(format.format)
            .image_color_space(format.color_space)
            .image_extent(extent)
            .image_array_layers(1)
            .image_usage(vk::ImageUsageFlags::TRANSFER_DST)
            .image_sharing_mode(vk::SharingMode::EXCLUSIVE)
            .pre_transform(caps.current_transform)
            .composite_alpha(vk::CompositeAlphaFlagsKHR::OPAQUE)
            .present_mode(vk::PresentModeKHR::FIFO)
            .clipped(true);
        self.swapchain = unsafe { self.swapchain_fn.create_swapchain(&info, None) }.map_err(vk_err("vkCreateSwapchainKHR"))?;
        self.images = unsafe { self.swapchain_fn.get_swapchain_images(self.swapchain) }.map_err(vk_err("vkGetSwapchainImagesKHR"))?;
        for _ in &self.images {
            let semaphore = unsafe { shared.device.create_semaphore(&vk::SemaphoreCreateInfo::default(), None) }.map_err(vk_err("vkCreateSemaphore"))?;
            self.copied.push(semaphore);
        }
        shared.name(self.swapchain, "swapchain");
        Ok(())
    }

    /// Copies `pixels` (extent-sized, 4 bytes a pixel in the swapchain's byte order) into the
    /// next image and presents it. Waits until the copy is done.
    pub fn present(&mut self, pixels: &Buffer) -> Result<Presented, GpuError> {
        if self.swapchain == vk::SwapchainKHR::null() {
            return Ok(Presented::OutOfDate);
        }
        let shared = self.ctx.shared.clone();
        let device = &shared.device;
        let index = match unsafe { self.swapchain_fn.acquire_next_image(self.swapchain, u64::MAX, self.acquired, vk::Fence::null()) } {
            Ok((index, _)) => index,
            Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => return Ok(Presented::OutOfDate),
            Err(e) => return Err(GpuError::vk("vkAcquireNextImageKHR", e)),
        };
        let image = self.images[index as usize];
        let cb = self.commands;
        unsafe {
            device.reset_command_buffer(cb, vk::CommandBufferResetFlags::empty()).map_err(vk_err("vkResetCommandBuffer"))?;
            device.begin_command_buffer(cb, &vk::CommandBufferBeginInfo::default().flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT)).map_err(vk_err("vkBeginCommandBuffer"))?;
            transition(device, cb, image, (vk::ImageLayout::UNDEFINED, vk::AccessFlags2::NONE), (vk::ImageLayout::TRANSFER_DST_OPTIMAL, vk::AccessFlags2::TRANSFER_WRITE));
            let region = [vk::BufferImageCopy {
                buffer_offset: 0,
                buffer_row_length: 0,
                buffer_image_height: 0,
                image_subresource: vk::ImageSubresourceLayers { aspect_mask: vk::ImageAspectFlags::COLOR, mip_level: 0, base_array_layer: 0, layer_count: 1 },
                image_offset: vk::Offset3D::default(),
                image_extent: vk::Extent3D { width: self.extent.width, height: self.extent.height, depth: 1 },
            }];
            device.cmd_copy_buffer_to_image(cb, pixels.buffer, image, vk::ImageLayout::TRANSFER_DST_OPTIMAL, &region);
            transition(device, cb, image, (vk::ImageLayout::TRANSFER_DST_OPTIMAL, vk::AccessFlags2::TRANSFER_WRITE), (vk::ImageLayout::PRESENT_SRC_KHR, vk::AccessFlags2::NONE));
            device.end_command_buffer(cb).map_err(vk_err("vkEndCommandBuffer"))?;
        }
        let waits = [vk::SemaphoreSubmitInfo::default().semaphore(self.acquired).stage_mask(vk::PipelineStageFlags2::COPY)];
        let signals = [vk::SemaphoreSubmitInfo::default().semaphore(self.copied[index as usize]).stage_mask(vk::PipelineStageFlags2::COPY)];
        let buffers = [vk::CommandBufferSubmitInfo::default().command_buffer(cb)];
        let submit = [vk::SubmitInfo2::default().wait_semaphore_infos(&waits).command_buffer_infos(&buffers).signal_semaphore_infos(&signals)];
        let presented = {
            let _queue = shared.queue_lock.lock().map_err(|_| GpuError::DeviceLost("present".into()))?;
            unsafe { device.queue_submit2(shared.queue, &submit, self.fence) }.map_err(vk_err("vkQueueSubmit2"))?;
            let wait = [self.copied[index as usize]];
            let swapchains = [self.swapchain];
            let indices = [index];
            let info = vk::PresentInfoKHR::default().wait_semaphores(&wait).swapchains(&swapchains).image_indices(&indices);
            unsafe { self.swapchain_fn.queue_present(shared.queue, &info) }
        };
        unsafe {
            device.wait_for_fences(&[self.fence], true, u64::MAX).map_err(vk_err("vkWaitForFences"))?;
            device.reset_fences(&[self.fence]).map_err(vk_err("vkResetFences"))?;
        }
        match presented {
            Ok(false) => Ok(Presented::Shown),
            Ok(true) | Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => Ok(Presented::OutOfDate),
            Err(e) => Err(GpuError::vk("vkQueuePresentKHR", e)),
        }
    }

    fn destroy_swapchain(&mut self) {
        let device = &self.ctx.shared.device;
        unsafe {
            for semaphore in self.copied.drain(..) {
                device.destroy_semaphore(semaphore, None);
            }
            if self.swapchain != vk::SwapchainKHR::null() {
                self.swapchain_fn.destroy_swapchain(self.swapchain, None);
            }
        }
        self.swapchain = vk::SwapchainKHR::null();
        self.images.clear();
    }
}

/// A layout transition of a swapchain image around the copy (the presentation engine needs
/// no access mask; the acquire semaphore orders the first one).
unsafe fn transition(device: &ash::Device, cb: vk::CommandBuffer, image: vk::Image, from: (vk::ImageLayout, vk::AccessFlags2), to: (vk::ImageLayout, vk::AccessFlags2)) {
    let barrier = [vk::ImageMemoryBarrier2::default()
        .src_stage_mask(vk::PipelineStageFlags2::COPY)
        .src_access_mask(from.1)
        .dst_stage_mask(if to.0 == vk::ImageLayout::PRESENT_SRC_KHR { vk::PipelineStageFlags2::NONE } else { vk::PipelineStageFlags2::COPY })
        .dst_access_mask(to.1)
        .old_layout(from.0)
        .new_layout(to.0)
        .image(image)
        .subresource_range(color_range())];
    unsafe { device.cmd_pipeline_barrier2(cb, &vk::DependencyInfo::default().image_memory_barriers(&barrier)) };
}

impl Drop for Presenter {
    fn drop(&mut self) {
        let device = self.ctx.shared.device.clone();
        unsafe {
            let _ = device.device_wait_idle();
            self.destroy_swapchain();
            device.destroy_fence(self.fence, None);
            device.destroy_semaphore(self.acquired, None);
            device.destroy_command_pool(self.pool, None);
            self.surface_fn.destroy_surface(self.surface, None);
        }
    }
}
