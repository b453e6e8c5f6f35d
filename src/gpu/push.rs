//! Push-constant blocks: each a `#[repr(C)]` Pod struct declared with `push_constants!`,
//! which also lists its fields (name, offset, size), so that a kernel's pipeline is refused
//! when the host's block differs from the one its SPIR-V declares, field by field.

/// One field of a push-constant block.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PushField {
    /// The field's name, as in the GLSL block.
    pub name: &'static str,
    /// Its byte offset.
    pub offset: u32,
    /// Its size in bytes.
    pub bytes: u32,
}

/// A push-constant block the host pushes.
pub trait PushConstants: bytemuck::Pod {
    /// Its fields in declaration order.
    const FIELDS: &'static [PushField];
}

/// No push constants.
impl PushConstants for () {
    const FIELDS: &'static [PushField] = &[];
}

/// Declares a push-constant block: the `#[repr(C)]` Pod struct and its `PushConstants`.
#[macro_export]
macro_rules! push_constants {
    ($(#[$meta:meta])* pub struct $name:ident { $($(#[$fmeta:meta])* pub $field:ident : $ty:ty),* $(,)? }) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
        #[allow(missing_docs)] // the fields are the GLSL block's, documented there
        pub struct $name {
            $($(#[$fmeta])* pub $field: $ty,)*
        }

        impl $crate::gpu::PushConstants for $name {
            const FIELDS: &'static [$crate::gpu::PushField] = &[
                $($crate::gpu::PushField { name: stringify!($field), offset: std::mem::offset_of!($name, $field) as u32, bytes: std::mem::size_of::<$ty>() as u32 },)*
            ];
        }
    };
}
