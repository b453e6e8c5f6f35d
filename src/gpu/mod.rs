//! The only code that speaks `ash`: instance and device, buffers and images on
//! gpu-allocator, compute kernels, command recording, barriers and timestamp scopes.
//!
//! # Ownership policy
//! Every Vulkan object is owned by a RAII wrapper that holds an `Arc` of the device and
//! destroys the object in `Drop`. Every submission is waited for before
//! [`Recorder::submit`] returns, so when a wrapper is dropped the GPU is done with it and
//! destruction need not be deferred. The device itself is destroyed when the last wrapper
//! that refers to it is gone. Nothing above this module sees a handle it must destroy.

mod context;
mod error;
mod kernel;
mod memory;
mod present;
mod push;
mod recorder;
mod reflect;
mod transfer;

pub use context::{Context, ContextOptions, DeviceInfo, DeviceKind};
pub use error::GpuError;
pub use kernel::{BindingKind, Kernel, KernelDesc, SpecConstant};
pub use memory::{Buffer, BufferUsage, Image, TexelFormat};
pub use present::{Presented, Presenter};
pub use push::{PushConstants, PushField};
pub use recorder::{Binding, Dispatched, Recorder, StageTimes};
pub use reflect::{reflect, DescriptorKind, Reflection};
