//! Errors the GPU layer reports; each message says what to do.

/// What can go wrong between us and the Vulkan driver.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// The Vulkan loader could not be loaded.
    #[error("cannot load the Vulkan loader ({0}); install it: apt-get install libvulkan1 mesa-vulkan-drivers")]
    Loader(String),
    /// No Vulkan 1.3 device with a compute queue.
    #[error("no Vulkan 1.3 device with a compute queue was found; install Mesa's lavapipe (apt-get install mesa-vulkan-drivers) or a GPU driver")]
    NoDevice,
    /// `FRAMELESS_DEVICE` names no device.
    #[error("FRAMELESS_DEVICE={0} matches no device; `frameless info` lists them")]
    DeviceNotFound(String),
    /// The device lacks a feature or a limit this needs (named).
    #[error("the device does not support {0}")]
    Unsupported(String),
    /// Device memory ran out allocating `what` (`bytes` bytes).
    #[error("out of device memory allocating {what} ({bytes} bytes); use a smaller volume (NAME@N) or image")]
    OutOfMemory {
        /// What was being allocated.
        what: String,
        /// How many bytes.
        bytes: u64,
    },
    /// The device was lost during the named work.
    #[error("the GPU device was lost (driver reset or crash) during {0}")]
    DeviceLost(String),
    /// A Vulkan call failed with `result`.
    #[error("Vulkan call {call} failed: {result}")]
    Vk {
        /// The call.
        call: &'static str,
        /// What it returned.
        result: ash::vk::Result,
    },
    /// What the host binds or pushes does not match what the kernel's SPIR-V declares.
    #[error("kernel {kernel}: {problem}")]
    Interface {
        /// The kernel.
        kernel: String,
        /// What does not match.
        problem: String,
    },
    /// A kernel's SPIR-V cannot be parsed.
    #[error("SPIR-V of kernel {kernel} is malformed: {problem}")]
    Spirv {
        /// The kernel.
        kernel: String,
        /// What is wrong with it.
        problem: String,
    },
    /// gpu-allocator refused an allocation of `what`.
    #[error("memory allocation for {what} failed: {message}")]
    Allocation {
        /// What was being allocated.
        what: String,
        /// gpu-allocator's message.
        message: String,
    },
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
