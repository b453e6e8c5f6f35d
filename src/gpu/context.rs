//! Instance, physical-device choice, logical device with one compute queue, the
//! gpu-allocator instance and the validation-message log.

use std::ffi::{c_void, CStr, CString};
use std::sync::{Arc, Mutex};

use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};

use super::error::{vk_err, GpuError};

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

/// How to open the device.
#[derive(Clone, Debug, Default)]
pub struct ContextOptions {
    /// Khronos validation layer plus a debug-utils messenger that logs every warning and error.
    pub validation: bool,
    /// Device index or case-insensitive name substring; `None` picks discrete > integrated > CPU.
    pub device: Option<String>,
    /// The window system to present to (the viewer): enables its surface extensions and
    /// `VK_KHR_swapchain`, and a queue family that can present.
    pub display: Option<raw_window_handle::RawDisplayHandle>,
    /// At most this many bytes of buffers and images at once (`FRAMELESS_MEMORY_LIMIT_MB`):
    /// an allocation past it fails as the device's memory running out would, naming the
    /// buffer and its size (to test that path, or to keep a shared device's use bounded).
    pub memory_limit: Option<u64>,
}

impl ContextOptions {
    /// `FRAMELESS_VALIDATION=1` turns validation on, `FRAMELESS_DEVICE` selects the device.
    pub fn from_env() -> Self {
        ContextOptions {
            validation: std::env::var("FRAMELESS_VALIDATION").is_ok_and(|v| v == "1"),
            device: std::env::var("FRAMELESS_DEVICE").ok().filter(|v| !v.is_empty()),
            display: None,
            memory_limit: memory_limit_from_env(),
        }
    }
}

/// `FRAMELESS_MEMORY_LIMIT_MB` in bytes: a whole number of MiB (anything else: no limit, with
/// a warning).
fn memory_limit_from_env() -> Option<u64> {
    let text = std::env::var("FRAMELESS_MEMORY_LIMIT_MB").ok().filter(|v| !v.is_empty())?;
    match text.trim().parse::<u64>() {
        Ok(mb) => Some(mb.saturating_mul(1 << 20)),
        Err(_) => {
            eprintln!("warning: FRAMELESS_MEMORY_LIMIT_MB={text} is not a whole number of MiB; no limit set");
            None
        }
    }
}

/// Kind of physical device, in the order of preference.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum DeviceKind {
    /// A discrete GPU.
    Discrete,
    /// A GPU integrated with the CPU.
    Integrated,
    /// A virtual GPU.
    Virtual,
    /// A CPU implementation (lavapipe).
    Cpu,
    /// Anything else.
    Other,
}

impl DeviceKind {
    fn from_vk(kind: vk::PhysicalDeviceType) -> Self {
        match kind {
            vk::PhysicalDeviceType::DISCRETE_GPU => DeviceKind::Discrete,
            vk::PhysicalDeviceType::INTEGRATED_GPU => DeviceKind::Integrated,
            vk::PhysicalDeviceType::VIRTUAL_GPU => DeviceKind::Virtual,
            vk::PhysicalDeviceType::CPU => DeviceKind::Cpu,
            _ => DeviceKind::Other,
        }
    }
    fn rank(self) -> u32 {
        match self {
            DeviceKind::Discrete => 0,
            DeviceKind::Integrated => 1,
            DeviceKind::Virtual => 2,
            DeviceKind::Cpu => 3,
            DeviceKind::Other => 4,
        }
    }
}

/// What the chosen device is and can do (printed by `frameless info`).
#[derive(Clone, Debug, serde::Serialize)]
pub struct DeviceInfo {
    /// The device's index among those the instance lists (`FRAMELESS_DEVICE` takes it).
    pub index: usize,
    /// The device's name.
    pub name: String,
    /// What kind of device it is.
    pub kind: DeviceKind,
    /// The driver's name (`llvmpipe` for lavapipe).
    pub driver_name: String,
    /// The driver's version string.
    pub driver_info: String,
    /// The Vulkan version the device supports.
    pub api_version: String,
    /// PCI vendor id.
    pub vendor_id: u32,
    /// PCI device id.
    pub device_id: u32,
    /// The subgroup size the device advertises.
    pub subgroup_size: u32,
    /// The smallest subgroup size a kernel may require.
    pub min_subgroup_size: u32,
    /// The largest subgroup size a kernel may require.
    pub max_subgroup_size: u32,
    /// The subgroup operations supported (basic, vote, arithmetic, ballot, shuffle, ...).
    pub subgroup_operations: Vec<&'static str>,
    /// Whether compute kernels have subgroup operations.
    pub subgroup_in_compute: bool,
    /// Whether a compute kernel may require a subgroup size in [min, max]
    /// (subgroupSizeControl with compute in requiredSubgroupSizeStages).
    pub subgroup_size_control: bool,
    /// Whether kernels may use 64-bit integers and 64-bit atomics on storage buffers
    /// (shaderInt64 and shaderBufferInt64Atomics, enabled when supported; `reproject` needs them).
    pub int64_atomics: bool,
    /// Nanoseconds per timestamp tick.
    pub timestamp_period_ns: f32,
    /// Valid bits of a timestamp of the compute queue.
    pub timestamp_valid_bits: u32,
    /// maxImageDimension2D.
    pub max_image_dimension_2d: u32,
    /// maxImageDimension3D.
    pub max_image_dimension_3d: u32,
    /// maxStorageBufferRange, bytes.
    pub max_storage_buffer_range: u32,
    /// maxTexelBufferElements.
    pub max_texel_buffer_elements: u32,
    /// maxPushConstantsSize, bytes.
    pub max_push_constants_size: u32,
    /// maxComputeWorkGroupInvocations.
    pub max_compute_workgroup_invocations: u32,
    /// maxComputeWorkGroupSize.
    pub max_compute_workgroup_size: [u32; 3],
    /// maxComputeSharedMemorySize, bytes.
    pub max_compute_shared_memory: u32,
    /// The largest device-local memory heap, bytes.
    pub device_local_heap_bytes: u64,
    /// Whether the Khronos validation layer is on.
    pub validation: bool,
}

impl DeviceInfo {
    /// The most iterations a loop nest of one invocation may run before the driver ends it,
    /// where the driver has such a limit: llvmpipe (lavapipe) stops any loop after 65535
    /// iterations, silently. Kernels whose loops could run longer are refused or bounded.
    pub fn loop_limit(&self) -> Option<u32> {
        (self.driver_name == "llvmpipe").then_some(65535)
    }
}

/// Validation-layer warnings and errors, collected by the debug messenger.
#[derive(Default)]
pub(crate) struct ValidationLog {
    messages: Mutex<Vec<String>>,
}

pub(crate) struct DeviceShared {
    pub(crate) instance: ash::Instance,
    pub(crate) device: ash::Device,
    pub(crate) physical: vk::PhysicalDevice,
    pub(crate) queue: vk::Queue,
    pub(crate) queue_family: u32,
    pub(crate) queue_lock: Mutex<()>,
    pub(crate) allocator: Mutex<Option<Allocator>>,
    /// The bytes allocated now and the most allowed (`ContextOptions::memory_limit`), kept
    /// under the allocator's lock.
    pub(crate) allocated: std::sync::atomic::AtomicU64,
    pub(crate) memory_limit: Option<u64>,
    pub(crate) debug_device: Option<ash::ext::debug_utils::Device>,
    pub(crate) push_descriptor: ash::khr::push_descriptor::Device,
    pub(crate) timestamp_period_ns: f64,
    pub(crate) timestamp_valid_bits: u32,
    debug_instance: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    _log: Arc<ValidationLog>,
    pub(crate) entry: ash::Entry,
}

impl DeviceShared {
    /// Names an object through debug utils so validation messages and captures say what it is.
    pub(crate) fn name<H: vk::Handle>(&self, handle: H, name: &str) {
        if let (Some(debug), Ok(name)) = (&self.debug_device, CString::new(name)) {
            let info = vk::DebugUtilsObjectNameInfoEXT::default().object_handle(handle).object_name(&name);
            // Naming is a debugging aid; a failure to name changes nothing else.
            let _ = unsafe { debug.set_debug_utils_object_name(&info) };
        }
    }
}

impl Drop for DeviceShared {
    fn drop(&mut self) {
        unsafe {
            let _ = self.device.device_wait_idle();
            if let Ok(mut allocator) = self.allocator.lock() {
                allocator.take();
            }
            self.device.destroy_device(None);
            if let Some((debug, messenger)) = self.debug_instance.take() {
                debug.destroy_debug_utils_messenger(messenger, None);
            }
            self.instance.destroy_instance(None);
        }
    }
}

/// The opened device: cheap to clone, every GPU object keeps it alive.
#[derive(Clone)]
pub struct Context {
    pub(crate) shared: Arc<DeviceShared>,
    log: Arc<ValidationLog>,
    info: DeviceInfo,
    devices: Vec<(String, DeviceKind)>,
}

unsafe extern "system" fn on_validation_message(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    kind: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user: *mut c_void,
) -> vk::Bool32 {
    let important = severity.intersects(
        vk::DebugUtilsMessageSeverityFlagsEXT::WARNING | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR,
    );
    if important && !user.is_null() && !data.is_null() {
        let message = unsafe { (*data).message_as_c_str() }
            .map(|m| m.to_string_lossy().into_owned())
            .unwrap_or_default();
        let line = format!("[{severity:?} {kind:?}] {message}");
        eprintln!("validation: {line}");
        let log = unsafe { &*(user as *const ValidationLog) };
        if let Ok(mut messages) = log.messages.lock() {
            messages.push(line);
        }
    }
    vk::FALSE
}

impl Context {
    /// Opens the preferred (or requested) Vulkan 1.3 device with one compute queue.
    pub fn new(options: &ContextOptions) -> Result<Context, GpuError> {
        let entry = unsafe { ash::Entry::load() }.map_err(|e| GpuError::Loader(e.to_string()))?;
        let layers = unsafe { entry.enumerate_instance_layer_properties() }.map_err(vk_err("vkEnumerateInstanceLayerProperties"))?;
        let has_layer = layers.iter().any(|l| l.layer_name_as_c_str() == Ok(VALIDATION_LAYER));
        if options.validation && !has_layer {
            return Err(GpuError::Unsupported(
                "the Khronos validation layer (apt-get install vulkan-validationlayers)".into(),
            ));
        }
        let extensions = unsafe { entry.enumerate_instance_extension_properties(None) }
            .map_err(vk_err("vkEnumerateInstanceExtensionProperties"))?;
        let has_debug_utils = extensions.iter().any(|e| e.extension_name_as_c_str() == Ok(ash::ext::debug_utils::NAME))
            || options.validation;

        let app = vk::ApplicationInfo::default()
            .application_name(c"frameless")
            .engine_name(c"frameless")
            .api_version(vk::API_VERSION_1_3);
        let layer_names: Vec<*const i8> = if options.validation { vec![VALIDATION_LAYER.as_ptr()] } else { vec![] };
        let mut extension_names: Vec<*const i8> = if has_debug_utils { vec![ash::ext::debug_utils::NAME.as_ptr()] } else { vec![] };
        if let Some(display) = options.display {
            let surface = ash_window::enumerate_required_extensions(display)
                .map_err(|e| GpuError::Unsupported(format!("presenting to this window system ({e})")))?;
            extension_names.extend_from_slice(surface);
        }
        let create = vk::InstanceCreateInfo::default()
            .application_info(&app)
            .enabled_layer_names(&layer_names)
            .enabled_extension_names(&extension_names);
        let instance = unsafe { entry.create_instance(&create, None) }.map_err(vk_err("vkCreateInstance"))?;

        let log = Arc::new(ValidationLog::default());
        let debug_instance = if options.validation {
            let debug = ash::ext::debug_utils::Instance::new(&entry, &instance);
            let messenger_info = vk::DebugUtilsMessengerCreateInfoEXT::default()
                .message_severity(
                    vk::DebugUtilsMessageSeverityFlagsEXT::WARNING | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR,
                )
                .message_type(
                    vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                        | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                        | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
                )
                .pfn_user_callback(Some(on_validation_message))
                .user_data(Arc::as_ptr(&log) as *mut c_void);
            match unsafe { debug.create_debug_utils_messenger(&messenger_info, None) } {
                Ok(messenger) => Some((debug, messenger)),
                Err(result) => {
                    unsafe { instance.destroy_instance(None) };
                    return Err(GpuError::vk("vkCreateDebugUtilsMessengerEXT", result));
                }
            }
        } else {
            None
        };

        match Self::open_device(entry.clone(), instance.clone(), options, has_debug_utils) {
            Ok((device_parts, info, devices)) => {
                let DeviceParts { device, physical, queue, queue_family, allocator, push_descriptor, debug_device } = device_parts;
                let shared = Arc::new(DeviceShared {
                    instance,
                    device,
                    physical,
                    queue,
                    queue_family,
                    queue_lock: Mutex::new(()),
                    allocator: Mutex::new(Some(allocator)),
                    allocated: std::sync::atomic::AtomicU64::new(0),
                    memory_limit: options.memory_limit,
                    debug_device,
                    push_descriptor,
                    timestamp_period_ns: info.timestamp_period_ns as f64,
                    timestamp_valid_bits: info.timestamp_valid_bits,
                    debug_instance,
                    _log: log.clone(),
                    entry,
                });
                Ok(Context { shared, log, info: DeviceInfo { validation: options.validation, ..info }, devices })
            }
            Err(error) => {
                unsafe {
                    if let Some((debug, messenger)) = debug_instance {
                        debug.destroy_debug_utils_messenger(messenger, None);
                    }
                    instance.destroy_instance(None);
                }
                Err(error)
            }
        }
    }

    fn open_device(
        _entry: ash::Entry,
        instance: ash::Instance,
        options: &ContextOptions,
        has_debug_utils: bool,
    ) -> Result<(DeviceParts, DeviceInfo, Vec<(String, DeviceKind)>), GpuError> {
        let physicals = unsafe { instance.enumerate_physical_devices() }.map_err(vk_err("vkEnumeratePhysicalDevices"))?;
        let mut candidates = Vec::new();
        let mut devices = Vec::new();
        for (index, &physical) in physicals.iter().enumerate() {
            let props = unsafe { instance.get_physical_device_properties(physical) };
            let name = props.device_name_as_c_str().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let kind = DeviceKind::from_vk(props.device_type);
            devices.push((name.clone(), kind));
            let families = unsafe { instance.get_physical_device_queue_family_properties(physical) };
            let family = families
                .iter()
                .enumerate()
                .filter(|(_, f)| f.queue_flags.contains(vk::QueueFlags::COMPUTE))
                // Presenting needs a family that can present; graphics families can on the
                // desktop drivers (checked against the surface when it is made).
                .filter(|(_, f)| options.display.is_none() || f.queue_flags.contains(vk::QueueFlags::GRAPHICS))
                .max_by_key(|(_, f)| (f.timestamp_valid_bits > 0, !f.queue_flags.contains(vk::QueueFlags::GRAPHICS)))
                .map(|(i, f)| (i as u32, f.timestamp_valid_bits));
            if props.api_version < vk::API_VERSION_1_3 {
                continue;
            }
            if let Some(family) = family {
                candidates.push((index, physical, name, kind, family));
            }
        }
        let chosen = match &options.device {
            Some(wanted) => {
                let by_index = wanted.parse::<usize>().ok();
                candidates
                    .iter()
                    .find(|c| Some(c.0) == by_index || c.2.to_lowercase().contains(&wanted.to_lowercase()))
                    .ok_or_else(|| GpuError::DeviceNotFound(wanted.clone()))?
            }
            None => candidates.iter().min_by_key(|c| (c.3.rank(), c.0)).ok_or(GpuError::NoDevice)?,
        };
        let (index, physical, ref name, kind, (queue_family, timestamp_valid_bits)) = *chosen;

        let device_extensions = unsafe { instance.enumerate_device_extension_properties(physical) }
            .map_err(vk_err("vkEnumerateDeviceExtensionProperties"))?;
        if !device_extensions.iter().any(|e| e.extension_name_as_c_str() == Ok(ash::khr::push_descriptor::NAME)) {
            return Err(GpuError::Unsupported("VK_KHR_push_descriptor".into()));
        }
        let mut supported13 = vk::PhysicalDeviceVulkan13Features::default();
        let mut supported12 = vk::PhysicalDeviceVulkan12Features::default();
        let mut supported = vk::PhysicalDeviceFeatures2::default().push_next(&mut supported12).push_next(&mut supported13);
        unsafe { instance.get_physical_device_features2(physical, &mut supported) };
        let int64 = supported.features.shader_int64 == vk::TRUE;
        let size_control = supported13.subgroup_size_control == vk::TRUE;
        let int64_atomics = int64 && supported12.shader_buffer_int64_atomics == vk::TRUE;
        let mut features13 = vk::PhysicalDeviceVulkan13Features::default().synchronization2(true).subgroup_size_control(size_control);
        let mut features12 = vk::PhysicalDeviceVulkan12Features::default().shader_buffer_int64_atomics(int64_atomics);
        let mut features = vk::PhysicalDeviceFeatures2::default().features(vk::PhysicalDeviceFeatures::default().shader_int64(int64_atomics));
        let priorities = [1.0f32];
        let queue_info = [vk::DeviceQueueCreateInfo::default().queue_family_index(queue_family).queue_priorities(&priorities)];
        let mut extension_names = vec![ash::khr::push_descriptor::NAME.as_ptr()];
        if options.display.is_some() {
            if !device_extensions.iter().any(|e| e.extension_name_as_c_str() == Ok(ash::khr::swapchain::NAME)) {
                return Err(GpuError::Unsupported("VK_KHR_swapchain".into()));
            }
            extension_names.push(ash::khr::swapchain::NAME.as_ptr());
        }
        let create = vk::DeviceCreateInfo::default()
            .queue_create_infos(&queue_info)
            .enabled_extension_names(&extension_names)
            .push_next(&mut features)
            .push_next(&mut features12)
            .push_next(&mut features13);
        let device = unsafe { instance.create_device(physical, &create, None) }.map_err(vk_err("vkCreateDevice"))?;
        let queue = unsafe { device.get_device_queue(queue_family, 0) };
        let allocator = Allocator::new(&AllocatorCreateDesc {
            instance: instance.clone(),
            device: device.clone(),
            physical_device: physical,
            debug_settings: Default::default(),
            buffer_device_address: false,
            allocation_sizes: Default::default(),
        })
        .map_err(|e| {
            unsafe { device.destroy_device(None) };
            GpuError::Allocation { what: "allocator".into(), message: e.to_string() }
        })?;
        let push_descriptor = ash::khr::push_descriptor::Device::new(&instance, &device);
        let debug_device = has_debug_utils.then(|| ash::ext::debug_utils::Device::new(&instance, &device));

        let mut info = describe(&instance, physical, index, name.clone(), kind, timestamp_valid_bits);
        info.subgroup_size_control &= size_control;
        info.int64_atomics = int64_atomics;
        Ok((DeviceParts { device, physical, queue, queue_family, allocator, push_descriptor, debug_device }, info, devices))
    }

    /// What the device is and can do.
    pub fn info(&self) -> &DeviceInfo {
        &self.info
    }

    /// Every physical device the loader reports, in enumeration order.
    pub fn devices(&self) -> &[(String, DeviceKind)] {
        &self.devices
    }

    /// Validation warnings and errors seen so far (empty without validation).
    pub fn validation_messages(&self) -> Vec<String> {
        self.log.messages.lock().map(|m| m.clone()).unwrap_or_default()
    }

    /// Device memory this program holds now through its allocator, bytes: (in live
    /// allocations, in the memory blocks they are carved from).
    pub fn device_memory(&self) -> (u64, u64) {
        let guard = self.shared.allocator.lock();
        match guard.as_ref().ok().and_then(|g| g.as_ref()) {
            Some(allocator) => {
                let report = allocator.generate_report();
                (report.total_allocated_bytes, report.total_capacity_bytes)
            }
            None => (0, 0),
        }
    }

    /// Whether a 3-D image of this format can be sampled with texelFetch.
    pub(crate) fn supports_sampled(&self, format: vk::Format) -> bool {
        let props = unsafe { self.shared.instance.get_physical_device_format_properties(self.shared.physical, format) };
        props.optimal_tiling_features.contains(vk::FormatFeatureFlags::SAMPLED_IMAGE)
    }
}

struct DeviceParts {
    device: ash::Device,
    physical: vk::PhysicalDevice,
    queue: vk::Queue,
    queue_family: u32,
    allocator: Allocator,
    push_descriptor: ash::khr::push_descriptor::Device,
    debug_device: Option<ash::ext::debug_utils::Device>,
}

fn describe(
    instance: &ash::Instance,
    physical: vk::PhysicalDevice,
    index: usize,
    name: String,
    kind: DeviceKind,
    timestamp_valid_bits: u32,
) -> DeviceInfo {
    let mut subgroup = vk::PhysicalDeviceSubgroupProperties::default();
    let mut driver = vk::PhysicalDeviceDriverProperties::default();
    let mut props13 = vk::PhysicalDeviceVulkan13Properties::default();
    let mut props2 = vk::PhysicalDeviceProperties2::default()
        .push_next(&mut subgroup)
        .push_next(&mut driver)
        .push_next(&mut props13);
    unsafe { instance.get_physical_device_properties2(physical, &mut props2) };
    let props = props2.properties;
    let limits = props.limits;
    let memory = unsafe { instance.get_physical_device_memory_properties(physical) };
    let device_local_heap_bytes = memory.memory_heaps[..memory.memory_heap_count as usize]
        .iter()
        .filter(|h| h.flags.contains(vk::MemoryHeapFlags::DEVICE_LOCAL))
        .map(|h| h.size)
        .max()
        .unwrap_or(0);
    let ops = subgroup.supported_operations;
    let named = [
        (vk::SubgroupFeatureFlags::BASIC, "basic"),
        (vk::SubgroupFeatureFlags::VOTE, "vote"),
        (vk::SubgroupFeatureFlags::ARITHMETIC, "arithmetic"),
        (vk::SubgroupFeatureFlags::BALLOT, "ballot"),
        (vk::SubgroupFeatureFlags::SHUFFLE, "shuffle"),
        (vk::SubgroupFeatureFlags::SHUFFLE_RELATIVE, "shuffle_relative"),
        (vk::SubgroupFeatureFlags::CLUSTERED, "clustered"),
        (vk::SubgroupFeatureFlags::QUAD, "quad"),
    ];
    let text = |bytes: &[std::ffi::c_char]| {
        let bytes: Vec<u8> = bytes.iter().take_while(|&&c| c != 0).map(|&c| c as u8).collect();
        String::from_utf8_lossy(&bytes).into_owned()
    };
    DeviceInfo {
        index,
        name,
        kind,
        driver_name: text(&driver.driver_name),
        driver_info: text(&driver.driver_info),
        api_version: format!(
            "{}.{}.{}",
            vk::api_version_major(props.api_version),
            vk::api_version_minor(props.api_version),
            vk::api_version_patch(props.api_version)
        ),
        vendor_id: props.vendor_id,
        device_id: props.device_id,
        subgroup_size: subgroup.subgroup_size,
        min_subgroup_size: props13.min_subgroup_size,
        max_subgroup_size: props13.max_subgroup_size,
        subgroup_operations: named.iter().filter(|(f, _)| ops.contains(*f)).map(|(_, n)| *n).collect(),
        subgroup_in_compute: subgroup.supported_stages.contains(vk::ShaderStageFlags::COMPUTE),
        subgroup_size_control: props13.required_subgroup_size_stages.contains(vk::ShaderStageFlags::COMPUTE),
        int64_atomics: false,
        timestamp_period_ns: limits.timestamp_period,
        timestamp_valid_bits,
        max_image_dimension_2d: limits.max_image_dimension2_d,
        max_image_dimension_3d: limits.max_image_dimension3_d,
        max_storage_buffer_range: limits.max_storage_buffer_range,
        max_texel_buffer_elements: limits.max_texel_buffer_elements,
        max_push_constants_size: limits.max_push_constants_size,
        max_compute_workgroup_invocations: limits.max_compute_work_group_invocations,
        max_compute_workgroup_size: limits.max_compute_work_group_size,
        max_compute_shared_memory: limits.max_compute_shared_memory_size,
        device_local_heap_bytes,
        validation: false,
    }
}
