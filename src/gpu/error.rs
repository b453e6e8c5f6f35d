//! Errors the GPU layer reports; each message says what to do.

/// What can go wrong between us and the Vulkan driver.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error("cannot load the Vulkan loader ({0}); install it: apt-get install libvulkan1 mesa-vulkan-drivers")]
    Loader(String),
    #[error("no Vulkan 1.3 device with a compute queue was found; install Mesa's lavapipe (apt-get install mesa-vulkan-drivers) or a GPU driver")]
    NoDevice,
    #[error("FRAMELESS_DEVICE={0} matches no device; `frameless info` lists them")]
    DeviceNotFound(String),
    #[error("the device does not support {0}")]
    Unsupported(String),
    #[error("out of device memory allocating {what} ({bytes} bytes); use a smaller volume (NAME@N) or image")]
    OutOfMemory { what: String, bytes: u64 },
    #[error("the GPU device was lost (driver reset or crash) during {0}")]
    DeviceLost(String),
    #[error("Vulkan call {call} failed: {result}")]
    Vk { call: &'static str, result: ash::vk::Result },
    #[error("kernel {kernel}: {problem}")]
    Interface { kernel: String, problem: String },
    #[error("SPIR-V of kernel {kernel} is malformed: {problem}")]
    Spirv { kernel: String, problem: String },
    #[error("memory allocation for {what} failed: {message}")]
    Allocation { what: String, message: String },
}

impl GpuError {
    /// Wraps a failed Vulkan call, turning device loss and memory exhaustion into their own variants.
    pub(crate) fn vk(call: &'static str, result: ash::vk::Result) -> Self {
        match result {
            ash::vk::Result::ERROR_DEVICE_LOST => GpuError::DeviceLost(call.to_string()),
            ash::vk::Result::ERROR_OUT_OF_DEVICE_MEMORY | ash::vk::Result::ERROR_OUT_OF_HOST_MEMORY => {
                GpuError::OutOfMemory { what: call.to_string(), bytes: 0 }
            }
            _ => GpuError::Vk { call, result },
        }
    }
}

/// `result.map_err(vk_err("vkFoo"))`
pub(crate) fn vk_err(call: &'static str) -> impl Fn(ash::vk::Result) -> GpuError {
    move |result| GpuError::vk(call, result)
}
