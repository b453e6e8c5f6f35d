//! Command recording: dispatches with push descriptors, named barriers, copies, and
//! named timestamp scopes whose query slots are allocated by name.

use std::ffi::CString;
use std::marker::PhantomData;
use std::sync::Arc;

use ash::vk;

use super::context::{Context, DeviceShared};
use super::error::{vk_err, GpuError};
use super::kernel::{BindingKind, Kernel};
use super::push::PushConstants;
use super::memory::{color_range, Buffer, Image};

/// Most timestamp scopes one recording may open.
const MAX_SCOPES: u32 = 256;

/// Every way a kernel reads a buffer: storage buffers, texel views (sampled reads) and
/// uniform blocks. A barrier that makes writes visible to only the first leaves a texel or
/// uniform cache stale on a GPU that has one.
const SHADER_READS: vk::AccessFlags2 = vk::AccessFlags2::from_raw(
    vk::AccessFlags2::SHADER_STORAGE_READ.as_raw() | vk::AccessFlags2::SHADER_SAMPLED_READ.as_raw() | vk::AccessFlags2::UNIFORM_READ.as_raw(),
);

/// A resource bound to one slot of a dispatch.
#[derive(Clone, Copy)]
pub enum Binding<'a> {
    /// A buffer (its texel view where the slot is a texel buffer).
    Buffer(&'a Buffer),
    /// An image (with its sampler where the slot samples it).
    Image(&'a Image),
}

/// One dispatch as it was recorded: the kernel, the specialization constants its pipeline
/// was built with, and the workgroups (a dispatch of no workgroup is not recorded).
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Dispatched {
    /// The kernel's name.
    pub kernel: String,
    /// (name, value) of each specialization constant the host set.
    pub spec_constants: Vec<(&'static str, u32)>,
    /// The workgroups dispatched.
    pub groups: [u32; 3],
}

/// GPU time of each named scope of one submission, in recording order, and what it dispatched.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct StageTimes {
    /// (scope name, nanoseconds); a name that recurs appears once per scope.
    pub scopes: Vec<(String, f64)>,
    /// Every dispatch, in recording order.
    pub dispatches: Vec<Dispatched>,
}

impl StageTimes {
    /// Sum of all scopes named `name`, in milliseconds.
    pub fn ms(&self, name: &str) -> f64 {
        // Folded from +0 (an empty `sum` of f64 is -0, printed "-0.0000" for a stage that did not run).
        self.scopes.iter().filter(|(n, _)| n == name).map(|(_, ns)| ns / 1e6).fold(0.0, |a, b| a + b)
    }

    /// Sum of every scope, in milliseconds: the submission's GPU time (the scopes do not nest).
    pub fn total_ms(&self) -> f64 {
        self.scopes.iter().map(|(_, ns)| ns / 1e6).sum()
    }
}

/// One command buffer being recorded; `submit` runs it and waits. Resources bound or
/// copied must outlive the recorder, which the lifetime `'a` enforces.
pub struct Recorder<'a> {
    shared: Arc<DeviceShared>,
    pool: vk::CommandPool,
    command_buffer: vk::CommandBuffer,
    fence: vk::Fence,
    queries: vk::QueryPool,
    scopes: Vec<String>,
    open: Vec<u32>,
    name: String,
    dispatches: Vec<Dispatched>,
    _resources: PhantomData<&'a ()>,
}

impl<'a> Recorder<'a> {
    /// A command buffer named `name`, recording.
    pub fn new(ctx: &Context, name: &str) -> Result<Recorder<'a>, GpuError> {
        let shared = ctx.shared.clone();
        let device = &shared.device;
        let pool_info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(shared.queue_family)
            .flags(vk::CommandPoolCreateFlags::TRANSIENT);
        let pool = unsafe { device.create_command_pool(&pool_info, None) }.map_err(vk_err("vkCreateCommandPool"))?;
        let mut recorder = Recorder {
            shared: shared.clone(),
            pool,
            command_buffer: vk::CommandBuffer::null(),
            fence: vk::Fence::null(),
            queries: vk::QueryPool::null(),
            scopes: Vec::new(),
            open: Vec::new(),
            name: name.into(),
            dispatches: Vec::new(),
            _resources: PhantomData,
        };
        let info = vk::CommandBufferAllocateInfo::default()
            .command_pool(pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        recorder.command_buffer = unsafe { device.allocate_command_buffers(&info) }.map_err(vk_err("vkAllocateCommandBuffers"))?[0];
        recorder.fence = unsafe { device.create_fence(&vk::FenceCreateInfo::default(), None) }.map_err(vk_err("vkCreateFence"))?;
        if shared.timestamp_valid_bits > 0 {
            let query_info = vk::QueryPoolCreateInfo::default().query_type(vk::QueryType::TIMESTAMP).query_count(2 * MAX_SCOPES);
            recorder.queries = unsafe { device.create_query_pool(&query_info, None) }.map_err(vk_err("vkCreateQueryPool"))?;
        }
        shared.name(recorder.command_buffer, name);
        let begin = vk::CommandBufferBeginInfo::default().flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
        unsafe { device.begin_command_buffer(recorder.command_buffer, &begin) }.map_err(vk_err("vkBeginCommandBuffer"))?;
        if recorder.queries != vk::QueryPool::null() {
            unsafe { device.cmd_reset_query_pool(recorder.command_buffer, recorder.queries, 0, 2 * MAX_SCOPES) };
        }
        Ok(recorder)
    }

    /// Opens a debug label and a timestamp pair named `name`, records `body`, closes both.
    pub fn scope<R>(&mut self, name: &str, body: impl FnOnce(&mut Self) -> R) -> R {
        self.begin_scope(name);
        let result = body(self);
        self.end_scope();
        result
    }

    fn begin_scope(&mut self, name: &str) {
        let device = &self.shared.device;
        if let (Some(debug), Ok(label)) = (&self.shared.debug_device, CString::new(name)) {
            let info = vk::DebugUtilsLabelEXT::default().label_name(&label);
            unsafe { debug.cmd_begin_debug_utils_label(self.command_buffer, &info) };
        }
        let slot = self.scopes.len() as u32;
        debug_assert!(slot < MAX_SCOPES, "more than {MAX_SCOPES} timestamp scopes in one recording");
        self.scopes.push(name.into());
        self.open.push(slot);
        if self.queries != vk::QueryPool::null() && slot < MAX_SCOPES {
            unsafe {
                device.cmd_write_timestamp2(self.command_buffer, vk::PipelineStageFlags2::ALL_COMMANDS, self.queries, 2 * slot)
            };
        }
    }

    fn end_scope(&mut self) {
        let Some(slot) = self.open.pop() else { return };
        if self.queries != vk::QueryPool::null() && slot < MAX_SCOPES {
            unsafe {
                self.shared.device.cmd_write_timestamp2(
                    self.command_buffer,
                    vk::PipelineStageFlags2::ALL_COMMANDS,
                    self.queries,
                    2 * slot + 1,
                )
            };
        }
        if let Some(debug) = &self.shared.debug_device {
            unsafe { debug.cmd_end_debug_utils_label(self.command_buffer) };
        }
    }

    /// Dispatches `kernel` over `items` invocations (not groups: the groups follow from the
    /// kernel's reflected local size), binding `bindings` to slots 0.. in order and pushing
    /// `push`, the kernel's push-constant block (`()` for none).
    pub fn dispatch<P: PushConstants>(&mut self, kernel: &'a Kernel, bindings: &[Binding<'a>], push: &P, items: [u32; 3]) {
        debug_assert!(P::FIELDS == kernel.push, "kernel {} is pushed another block than it was built for", kernel.name());
        let push = bytemuck::bytes_of(push);
        debug_assert_eq!(bindings.len(), kernel.bindings.len(), "kernel {} binding count", kernel.name());
        debug_assert_eq!(push.len() as u32, kernel.push_constant_bytes(), "kernel {} push size", kernel.name());
        let device = &self.shared.device;
        let buffer_infos: Vec<[vk::DescriptorBufferInfo; 1]> = bindings
            .iter()
            .map(|b| match b {
                Binding::Buffer(buffer) => [vk::DescriptorBufferInfo { buffer: buffer.buffer, offset: 0, range: vk::WHOLE_SIZE }],
                Binding::Image(_) => [vk::DescriptorBufferInfo::default()],
            })
            .collect();
        let image_infos: Vec<[vk::DescriptorImageInfo; 1]> = bindings
            .iter()
            .map(|b| match b {
                Binding::Image(image) => [vk::DescriptorImageInfo {
                    sampler: image.sampler,
                    image_view: image.view,
                    image_layout: vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
                }],
                Binding::Buffer(_) => [vk::DescriptorImageInfo::default()],
            })
            .collect();
        let texel_views: Vec<[vk::BufferView; 1]> = bindings
            .iter()
            .enumerate()
            .map(|(slot, b)| match b {
                Binding::Buffer(buffer) => [buffer.texel_view(kernel.bindings[slot].texel_words())],
                Binding::Image(_) => [vk::BufferView::null()],
            })
            .collect();
        let writes: Vec<vk::WriteDescriptorSet> = bindings
            .iter()
            .enumerate()
            .map(|(slot, binding)| {
                let kind = kernel.bindings[slot];
                let write = vk::WriteDescriptorSet::default().dst_binding(slot as u32).descriptor_type(kind.vk());
                match (binding, kind) {
                    (Binding::Buffer(_), BindingKind::StorageBuffer | BindingKind::UniformBuffer) => write.buffer_info(&buffer_infos[slot]),
                    (Binding::Image(_), BindingKind::SampledImage) => write.image_info(&image_infos[slot]),
                    (Binding::Buffer(buffer), BindingKind::TexelBuffer | BindingKind::TexelBuffer2 | BindingKind::TexelBuffer4) => {
                        debug_assert!(texel_views[slot][0] != vk::BufferView::null(), "kernel {} slot {slot}: {} has no texel view of {} words", kernel.name(), buffer.name(), kind.texel_words());
                        write.texel_buffer_view(&texel_views[slot])
                    }
                    _ => {
                        debug_assert!(false, "kernel {} slot {slot}: resource kind does not match", kernel.name());
                        write
                    }
                }
            })
            .collect();
        let local = kernel.local_size();
        let groups = [
            items[0].div_ceil(local[0]),
            items[1].div_ceil(local[1]),
            items[2].div_ceil(local[2]),
        ];
        unsafe {
            device.cmd_bind_pipeline(self.command_buffer, vk::PipelineBindPoint::COMPUTE, kernel.pipeline);
            self.shared.push_descriptor.cmd_push_descriptor_set(
                self.command_buffer,
                vk::PipelineBindPoint::COMPUTE,
                kernel.layout,
                0,
                &writes,
            );
            if !push.is_empty() {
                device.cmd_push_constants(self.command_buffer, kernel.layout, vk::ShaderStageFlags::COMPUTE, 0, push);
            }
            if groups.iter().all(|&g| g > 0) {
                device.cmd_dispatch(self.command_buffer, groups[0], groups[1], groups[2]);
            }
        }
        if groups.iter().all(|&g| g > 0) {
            let spec_constants = kernel.spec_constants().iter().map(|c| (c.name, c.value)).collect();
            self.dispatches.push(Dispatched { kernel: kernel.name().to_string(), spec_constants, groups });
        }
    }

    /// Dispatches `groups` workgroups of `kernel` (its reflected local size each): for
    /// kernels that give each workgroup a piece of work of its own (a leaf, a sort block).
    pub fn dispatch_groups<P: PushConstants>(&mut self, kernel: &'a Kernel, bindings: &[Binding<'a>], push: &P, groups: [u32; 3]) {
        let local = kernel.local_size();
        self.dispatch(kernel, bindings, push, [groups[0] * local[0], groups[1] * local[1], groups[2] * local[2]]);
    }

    fn memory_barrier(&mut self, src: vk::PipelineStageFlags2, src_access: vk::AccessFlags2, dst: vk::PipelineStageFlags2, dst_access: vk::AccessFlags2) {
        let barrier = [vk::MemoryBarrier2::default()
            .src_stage_mask(src)
            .src_access_mask(src_access)
            .dst_stage_mask(dst)
            .dst_access_mask(dst_access)];
        let dependency = vk::DependencyInfo::default().memory_barriers(&barrier);
        unsafe { self.shared.device.cmd_pipeline_barrier2(self.command_buffer, &dependency) };
    }

    /// Orders compute-shader writes before later compute-shader reads (of storage buffers,
    /// uniform blocks and texel views alike) and writes.
    pub fn barrier_compute_to_compute(&mut self) {
        self.memory_barrier(
            vk::PipelineStageFlags2::COMPUTE_SHADER,
            vk::AccessFlags2::SHADER_STORAGE_WRITE,
            vk::PipelineStageFlags2::COMPUTE_SHADER,
            SHADER_READS | vk::AccessFlags2::SHADER_STORAGE_WRITE,
        );
    }

    /// Orders compute-shader writes before a copy reads them.
    pub fn barrier_compute_to_transfer(&mut self) {
        self.memory_barrier(
            vk::PipelineStageFlags2::COMPUTE_SHADER,
            vk::AccessFlags2::SHADER_STORAGE_WRITE,
            vk::PipelineStageFlags2::COPY,
            vk::AccessFlags2::TRANSFER_READ,
        );
    }

    /// Orders copies and fills before later compute-shader access and copies.
    fn barrier_transfer_to_all(&mut self) {
        self.memory_barrier(
            vk::PipelineStageFlags2::COPY,
            vk::AccessFlags2::TRANSFER_WRITE,
            vk::PipelineStageFlags2::COMPUTE_SHADER | vk::PipelineStageFlags2::COPY,
            SHADER_READS | vk::AccessFlags2::SHADER_STORAGE_WRITE | vk::AccessFlags2::TRANSFER_READ | vk::AccessFlags2::TRANSFER_WRITE,
        );
    }

    /// Fills a whole buffer with the 32-bit `value`, then makes it visible to later work.
    pub fn fill_buffer(&mut self, buffer: &'a Buffer, value: u32) {
        self.fill_buffer_range(buffer, 0, vk::WHOLE_SIZE, value);
    }

    /// Fills `bytes` (a multiple of 4, or the rest of the buffer with `u64::MAX`) from
    /// `offset` with the 32-bit `value`, then makes them visible to later work.
    pub fn fill_buffer_range(&mut self, buffer: &'a Buffer, offset: u64, bytes: u64, value: u32) {
        unsafe { self.shared.device.cmd_fill_buffer(self.command_buffer, buffer.buffer, offset, bytes, value) };
        self.barrier_transfer_to_all();
    }

    /// Copies `bytes` from the start of `src` to the start of `dst`, then makes them visible.
    pub fn copy_buffer(&mut self, src: &'a Buffer, dst: &'a Buffer, bytes: u64) {
        self.copy_buffer_regions(src, dst, &[(0, 0, bytes)]);
    }

    /// Copies each (source offset, destination offset, bytes) of `regions` from `src` to
    /// `dst` in one command, then makes them visible.
    pub fn copy_buffer_regions(&mut self, src: &'a Buffer, dst: &'a Buffer, regions: &[(u64, u64, u64)]) {
        if regions.is_empty() {
            return;
        }
        let regions: Vec<vk::BufferCopy> = regions.iter().map(|&(src_offset, dst_offset, size)| vk::BufferCopy { src_offset, dst_offset, size }).collect();
        unsafe { self.shared.device.cmd_copy_buffer(self.command_buffer, src.buffer, dst.buffer, &regions) };
        self.barrier_transfer_to_all();
    }

    /// Moves `image` between layouts, ordering `src` work before `dst` work.
    fn image_barrier(&mut self, image: &Image, from: (vk::ImageLayout, vk::PipelineStageFlags2, vk::AccessFlags2), to: (vk::ImageLayout, vk::PipelineStageFlags2, vk::AccessFlags2)) {
        let barrier = [vk::ImageMemoryBarrier2::default()
            .src_stage_mask(from.1)
            .src_access_mask(from.2)
            .dst_stage_mask(to.1)
            .dst_access_mask(to.2)
            .old_layout(from.0)
            .new_layout(to.0)
            .image(image.image)
            .subresource_range(color_range())];
        unsafe { self.shared.device.cmd_pipeline_barrier2(self.command_buffer, &vk::DependencyInfo::default().image_memory_barriers(&barrier)) };
    }

    fn whole_image(image: &Image) -> [vk::BufferImageCopy; 1] {
        let extent = image.extent();
        [vk::BufferImageCopy {
            buffer_offset: 0,
            buffer_row_length: 0,
            buffer_image_height: 0,
            image_subresource: vk::ImageSubresourceLayers {
                aspect_mask: vk::ImageAspectFlags::COLOR,
                mip_level: 0,
                base_array_layer: 0,
                layer_count: 1,
            },
            image_offset: vk::Offset3D::default(),
            image_extent: vk::Extent3D { width: extent[0], height: extent[1], depth: extent[2] },
        }]
    }

    /// Fills a whole image from `staging` and leaves it ready for shader reads.
    pub(crate) fn upload_image(&mut self, staging: &'a Buffer, image: &'a Image) {
        let transfer_dst = (vk::ImageLayout::TRANSFER_DST_OPTIMAL, vk::PipelineStageFlags2::COPY, vk::AccessFlags2::TRANSFER_WRITE);
        self.image_barrier(image, (vk::ImageLayout::UNDEFINED, vk::PipelineStageFlags2::NONE, vk::AccessFlags2::NONE), transfer_dst);
        unsafe {
            self.shared.device.cmd_copy_buffer_to_image(
                self.command_buffer,
                staging.buffer,
                image.image,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &Self::whole_image(image),
            )
        };
        let shader_read = (vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL, vk::PipelineStageFlags2::COMPUTE_SHADER, vk::AccessFlags2::SHADER_SAMPLED_READ);
        self.image_barrier(image, transfer_dst, shader_read);
    }

    /// Copies a whole image into `readback` and returns it to shader-read layout.
    pub(crate) fn download_image(&mut self, image: &'a Image, readback: &'a Buffer) {
        let shader_read = (vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL, vk::PipelineStageFlags2::COMPUTE_SHADER, vk::AccessFlags2::SHADER_SAMPLED_READ);
        let transfer_src = (vk::ImageLayout::TRANSFER_SRC_OPTIMAL, vk::PipelineStageFlags2::COPY, vk::AccessFlags2::TRANSFER_READ);
        self.image_barrier(image, shader_read, transfer_src);
        unsafe {
            self.shared.device.cmd_copy_image_to_buffer(
                self.command_buffer,
                image.image,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                readback.buffer,
                &Self::whole_image(image),
            )
        };
        self.image_barrier(image, transfer_src, shader_read);
    }

    /// Ends recording, submits, waits for completion and returns the scopes' GPU times.
    pub fn submit(mut self) -> Result<StageTimes, GpuError> {
        while !self.open.is_empty() {
            self.end_scope();
        }
        // A fence makes the device's writes available to the device only: this barrier makes
        // every write visible to the host that reads a mapped buffer after the wait.
        self.memory_barrier(vk::PipelineStageFlags2::ALL_COMMANDS, vk::AccessFlags2::MEMORY_WRITE, vk::PipelineStageFlags2::HOST, vk::AccessFlags2::HOST_READ);
        let device = &self.shared.device;
        unsafe { device.end_command_buffer(self.command_buffer) }.map_err(vk_err("vkEndCommandBuffer"))?;
        let buffers = [self.command_buffer];
        let submit = [vk::SubmitInfo::default().command_buffers(&buffers)];
        {
            let _queue = self.shared.queue_lock.lock().map_err(|_| GpuError::DeviceLost(self.name.clone()))?;
            unsafe { device.queue_submit(self.shared.queue, &submit, self.fence) }.map_err(vk_err("vkQueueSubmit"))?;
        }
        unsafe { device.wait_for_fences(&[self.fence], true, u64::MAX) }.map_err(vk_err("vkWaitForFences"))?;
        {
            // The fence says the work is done, not that a driver's submit thread (lavapipe's)
            // has let go of the command buffer, which drop destroys next: waiting for the queue
            // to be idle orders that destruction after it.
            //
            // And a second wait where debug labels were recorded, for a race inside the
            // Khronos validation layer (Debian's 1.3.239; docs/findings.md, "Deaths inside the
            // Vulkan stack"): the layer retires submissions on a thread of its own, which
            // wakes the first wait before it lets go of its reference to the command buffer's
            // state. When that reference is the last (drop below destroyed the pool first), the
            // state's destructor runs on the layer's thread and erases the command buffer's
            // debug labels from a map without its lock (upstream commit 2a430d9 added the
            // lock), while this thread records labels into the next command buffer, whose
            // handle is often the same address: a corrupted map, then a C++ exception thrown
            // through vkCmdBeginDebugUtilsLabelEXT or a heap corruption found in a later
            // allocation. The layer releases that reference under its queue lock, which its
            // next wait takes, so the second wait returns only after the release.
            let _queue = self.shared.queue_lock.lock().map_err(|_| GpuError::DeviceLost(self.name.clone()))?;
            unsafe { device.queue_wait_idle(self.shared.queue) }.map_err(vk_err("vkQueueWaitIdle"))?;
            if self.shared.debug_device.is_some() {
                unsafe { device.queue_wait_idle(self.shared.queue) }.map_err(vk_err("vkQueueWaitIdle"))?;
            }
        }
        let mut times = StageTimes { scopes: Vec::new(), dispatches: std::mem::take(&mut self.dispatches) };
        let count = self.scopes.len().min(MAX_SCOPES as usize);
        if self.queries != vk::QueryPool::null() && count > 0 {
            let mut ticks = vec![0u64; 2 * count];
            unsafe {
                device.get_query_pool_results(
                    self.queries,
                    0,
                    &mut ticks,
                    vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
                )
            }
            .map_err(vk_err("vkGetQueryPoolResults"))?;
            let bits = self.shared.timestamp_valid_bits;
            let mask = if bits >= 64 { u64::MAX } else { (1u64 << bits) - 1 };
            for (i, name) in self.scopes.iter().take(count).enumerate() {
                let elapsed = (ticks[2 * i + 1] & mask).wrapping_sub(ticks[2 * i] & mask) & mask;
                times.scopes.push((name.clone(), elapsed as f64 * self.shared.timestamp_period_ns));
            }
        }
        Ok(times)
    }
}

impl Drop for Recorder<'_> {
    fn drop(&mut self) {
        unsafe {
            // A recorder dropped without submit may still be recording: waiting on its
            // fence is unnecessary because it was never submitted; a submitted one was waited for.
            if self.queries != vk::QueryPool::null() {
                self.shared.device.destroy_query_pool(self.queries, None);
            }
            self.shared.device.destroy_fence(self.fence, None);
            self.shared.device.destroy_command_pool(self.pool, None);
        }
    }
}
