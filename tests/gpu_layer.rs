//! The GPU layer: reflection of the kernels' interfaces, interface checks at pipeline
//! creation, timestamp scopes, buffer round trips, device limits; all under validation.

mod common;

use common::{assert_validation_clean, gpu};
use frameless::gpu::{reflect, BindingKind, Buffer, BufferUsage, DescriptorKind, GpuError, Image, Kernel, KernelDesc, PushConstants, PushField, SpecConstant, TexelFormat};
use frameless::frameless::sample::SamplePush;
use frameless::shaders;
use frameless::types::RaycastParams;

use frameless::framed::raycast::BINDINGS as RAYCAST_BINDINGS;

#[test]
fn raycast_reflection_matches_the_host_side() {
    let reflection = reflect("raycast", shaders::RAYCAST).unwrap();
    assert_eq!(reflection.local_size, [8, 8, 1]);
    assert_eq!(reflection.push_constant_bytes, 0);
    let spec: Vec<(u32, &str)> = reflection.spec_constants.iter().map(|(id, name)| (*id, name.as_str())).collect();
    let names = ["SHADING", "EMPTY_SPACE_SKIPPING", "HARDWARE_FILTER", "JITTER", "VOLUME_BUFFER", "VOXEL_BYTES", "VOLUME_NEIGHBOURS", "BRICKED", "STREAMED", "ATLAS_PAGES", "ATLAS_PAGE_SLOTS", "BRICK_STEPS", "LUT_HALF", "PREINTEGRATED", "ADAPTIVE", "CLIPPED"];
    assert_eq!(spec, names.iter().enumerate().map(|(id, name)| (id as u32, *name)).collect::<Vec<_>>(), "specialization constants by id, named");
    let kinds: Vec<DescriptorKind> = reflection.bindings.iter().map(|b| b.2).collect();
    use DescriptorKind::*;
    // The volume's group (params, volume, lut, cell_empty, words, brick slots, brick marks, atlas
    // pages 1-3), then the image, the rays' record, the brick steps, the pending rays.
    assert_eq!(kinds, [UniformBuffer, CombinedImageSampler, UniformTexelBuffer, UniformTexelBuffer, UniformTexelBuffer, UniformTexelBuffer, StorageBuffer, UniformTexelBuffer, UniformTexelBuffer, UniformTexelBuffer, StorageBuffer, StorageBuffer, StorageBuffer, StorageBuffer]);
    // The group is one description: the sampler declares it at the same slots, as the host binds it.
    let sample = reflect("sample", shaders::SAMPLE).unwrap();
    let group = frameless::framed::gpu_volume::VOLUME_BINDING_COUNT;
    assert_eq!(sample.bindings[..group], reflection.bindings[..group], "the volume's binding group of sample.comp and raycast.comp");
    assert_eq!(RAYCAST_BINDINGS[..group], frameless::framed::gpu_volume::VOLUME_BINDINGS);
    assert_eq!(frameless::frameless::sample::BINDINGS[..group], frameless::framed::gpu_volume::VOLUME_BINDINGS);
    // The Rust mirror has the size the compiler gave the GLSL struct, the only uniform block;
    // the transfer table (binding 2) is read as texels of four words, an entry each.
    assert_eq!(reflection.block_bytes[0], (0, std::mem::size_of::<RaycastParams>() as u32));
    assert!(reflection.block_bytes.iter().all(|&(binding, _)| binding != 2), "the transfer table is no block");
    assert_eq!(RAYCAST_BINDINGS[2], BindingKind::TexelBuffer4);
}

/// The Rust mirrors of the structs of `glsl/shared/` have the size the compiler gave each
/// array element, in every kernel that reads them.
#[test]
fn struct_mirrors_match_the_array_strides_of_every_kernel() {
    use frameless::types::{PixelGradient, TreeNode};
    let stride = |kernel: &str, spirv: &[u8], binding: u32| {
        let reflection = reflect(kernel, spirv).unwrap();
        reflection.array_strides.iter().find(|(b, _)| *b == binding).map(|(_, s)| *s).unwrap_or_else(|| panic!("{kernel}: binding {binding} is no runtime array"))
    };
    let gradient = std::mem::size_of::<PixelGradient>() as u32;
    for (kernel, spirv, binding) in [("gradients", shaders::GRADIENTS, 3), ("assess", shaders::ASSESS, 7), ("reconstruct", shaders::RECONSTRUCT, 3)] {
        assert_eq!(stride(kernel, spirv, binding), gradient, "{kernel}: PixelGradient");
    }
    let node = std::mem::size_of::<TreeNode>() as u32;
    for (kernel, spirv, binding) in [("assess", shaders::ASSESS, 0), ("split_merge", shaders::SPLIT_MERGE, 0), ("leaf_map", shaders::LEAF_MAP, 0)] {
        assert_eq!(stride(kernel, spirv, binding), node, "{kernel}: TreeNode");
    }
}

#[test]
fn malformed_spirv_is_an_error_not_a_panic() {
    assert!(matches!(reflect("x", &[1, 2, 3]), Err(GpuError::Spirv { .. })));
    assert!(matches!(reflect("x", &[0u8; 64]), Err(GpuError::Spirv { .. })));
    // Cut anywhere: mid-instruction, and at every instruction boundary (where what is left
    // parses as whole instructions but is not a module).
    let module = shaders::RAYCAST;
    assert!(reflect("x", &module[..module.len() / 2 + 1]).is_err());
    let word = |i: usize| u32::from_le_bytes(module[4 * i..4 * i + 4].try_into().unwrap());
    let (mut at, mut boundaries) = (5, 0);
    while at < module.len() / 4 {
        assert!(matches!(reflect("x", &module[..4 * at]), Err(GpuError::Spirv { .. })), "cut at word {at} was accepted");
        at += (word(at) >> 16) as usize;
        boundaries += 1;
    }
    assert!(boundaries > 100, "only {boundaries} instructions in the ray caster");
    assert!(reflect("x", module).is_ok());
}

#[test]
fn kernel_interface_mismatches_are_refused_at_pipeline_creation() {
    let (_guard, ctx) = gpu();
    let desc = |bindings: &'static [BindingKind], push: &'static [PushField], spec: &'static [SpecConstant]| KernelDesc {
        name: "raycast",
        spirv: shaders::RAYCAST,
        bindings,
        push,
        spec_constants: spec,
    };
    assert!(Kernel::new(ctx, &desc(&RAYCAST_BINDINGS, &[], &[])).is_ok());
    let too_few = &[BindingKind::StorageBuffer, BindingKind::SampledImage];
    let wrong_kind = &[BindingKind::SampledImage; 7];
    for bad in [desc(too_few, &[], &[]), desc(wrong_kind, &[], &[]), desc(&RAYCAST_BINDINGS, SamplePush::FIELDS, &[]), desc(&RAYCAST_BINDINGS, &[], &[SpecConstant { name: "NO_SUCH_CONSTANT", value: 1 }]), desc(&RAYCAST_BINDINGS, &[], &[SpecConstant { name: "SHADING", value: 1 }, SpecConstant { name: "SHADING", value: 0 }])] {
        match Kernel::new(ctx, &bad) {
            Err(GpuError::Interface { kernel, problem }) => assert!(kernel == "raycast" && !problem.is_empty()),
            Err(other) => panic!("wrong error {other}"),
            Ok(_) => panic!("a mismatched interface was accepted"),
        }
    }
    assert_validation_clean(ctx);
}

frameless::push_constants! {
    /// The sampling kernel's block with two fields swapped: the same size, other fields.
    pub struct SwappedPush {
        pub sample_count: u32,
        pub iteration: u32,
        pub leaf_count: u32,
        pub seed: u32,
    }
}

frameless::push_constants! {
    /// The sampling kernel's 16 bytes as one vector.
    pub struct OneVectorPush {
        pub words: [u32; 4],
    }
}

/// A push-constant block is checked field by field (name, offset, size), not only by size.
#[test]
fn push_constant_blocks_are_checked_field_by_field() {
    let (_guard, ctx) = gpu();
    let desc = |push: &'static [PushField]| KernelDesc { name: "sample", spirv: shaders::SAMPLE, bindings: &frameless::frameless::sample::BINDINGS, push, spec_constants: &[] };
    let reflected = reflect("sample", shaders::SAMPLE).unwrap().push_constant_fields;
    let host: Vec<(String, u32, u32)> = SamplePush::FIELDS.iter().map(|f| (f.name.to_string(), f.offset, f.bytes)).collect();
    assert_eq!(reflected, host, "the SPIR-V carries the block's member names");
    assert!(Kernel::new(ctx, &desc(SamplePush::FIELDS)).is_ok());
    for bad in [SwappedPush::FIELDS, OneVectorPush::FIELDS] {
        assert!(matches!(Kernel::new(ctx, &desc(bad)), Err(GpuError::Interface { .. })), "{bad:?} was accepted");
    }
    assert_validation_clean(ctx);
}

#[test]
fn buffers_round_trip_and_refuse_oversized_storage() {
    let (_guard, ctx) = gpu();
    let data: Vec<u8> = (0..100_000u32).map(|i| (i * 31 % 251) as u8).collect();
    let buffer = Buffer::with_data(ctx, "round_trip", &data).unwrap();
    assert_eq!(&buffer.download(ctx).unwrap()[..data.len()], &data[..]);
    let limit = ctx.info().max_storage_buffer_range as u64;
    assert!(matches!(Buffer::new(ctx, "too_big", limit + 4, BufferUsage::Storage), Err(GpuError::Unsupported(_))));
    // Several buffers in one submission each way, an empty part among them; an upload larger
    // than its buffer refused before anything is written.
    let (a, b) = (Buffer::new(ctx, "many_a", 64, BufferUsage::Storage).unwrap(), Buffer::new(ctx, "many_b", 4096, BufferUsage::Storage).unwrap());
    Buffer::upload_many(ctx, &[(&a, &data[..36]), (&buffer, &[]), (&b, &data[1000..5096])]).unwrap();
    let back = Buffer::download_many(ctx, &[(&b, 4096), (&a, 36), (&buffer, 0)]).unwrap();
    assert_eq!((&back[0][..], &back[1][..], back[2].len()), (&data[1000..5096], &data[..36], 0));
    assert!(matches!(Buffer::upload_many(ctx, &[(&a, &data[..68])]), Err(GpuError::Interface { .. })));
    assert_eq!(&a.download(ctx).unwrap()[..36], &data[..36]);
    assert_validation_clean(ctx);
}

#[test]
fn device_reports_subgroups_and_timestamps() {
    let (_guard, ctx) = gpu();
    let info = ctx.info();
    assert!(info.subgroup_size >= 1 && info.subgroup_in_compute);
    assert!(info.timestamp_valid_bits > 0, "timestamps are needed for the stage timings");
    assert!(info.timestamp_period_ns > 0.0);
    assert!(info.validation);
}

/// The probe accounts for every invocation of every workgroup size once, and never says the
/// device delivers more lanes than it advertises. `FRAMELESS_EXPECT_PARTIAL_SUBGROUPS=1`
/// (set by `scripts/test` for lavapipe at `LP_NATIVE_VECTOR_WIDTH=1024`) asserts that the
/// device really launches partial subgroups, so that run keeps testing what it is for.
#[test]
fn the_subgroup_probe_accounts_for_every_invocation() {
    let (_guard, ctx) = gpu();
    let expect_partial = std::env::var("FRAMELESS_EXPECT_PARTIAL_SUBGROUPS").is_ok_and(|v| v == "1");
    for workgroup in frameless::frameless::sample::WORKGROUPS {
        let layout = frameless::measure::subgroups::probe(ctx, workgroup, None).unwrap();
        eprintln!("workgroup {workgroup}: {}", layout.describe());
        assert_eq!(layout.advertised, ctx.info().subgroup_size);
        let mut seen: Vec<u32> = layout.subgroups.iter().flatten().copied().collect();
        seen.sort_unstable();
        assert_eq!(seen, (0..workgroup).collect::<Vec<_>>(), "workgroup {workgroup}: every invocation in exactly one subgroup");
        assert!(layout.delivered() >= 1 && layout.delivered() <= layout.advertised);
        if expect_partial {
            assert!(layout.delivered() < layout.advertised, "partial subgroups were expected: {}", layout.describe());
        }
    }
    assert_validation_clean(ctx);
}

#[test]
fn images_round_trip_in_2d_and_3d() {
    let (_guard, ctx) = gpu();
    let volume: Vec<u8> = (0..5 * 7 * 3 * 2u32).map(|i| (i * 97 % 256) as u8).collect();
    let image = Image::new_3d(ctx, "round_trip_3d", [5, 7, 3], TexelFormat::R16Unorm, &volume).unwrap();
    assert!(image.is_3d());
    assert_eq!(image.download(ctx).unwrap(), volume);
    let picture: Vec<u8> = (0..9 * 4 * 4u32).map(|i| (i * 13 % 256) as u8).collect();
    let image = Image::new_2d(ctx, "round_trip_2d", [9, 4], TexelFormat::Rgba8Unorm, &picture).unwrap();
    assert_eq!(image.download(ctx).unwrap(), picture);
    assert!(Image::new_2d(ctx, "wrong_size", [9, 4], TexelFormat::Rgba8Unorm, &picture[1..]).is_err());
    let limit = ctx.info().max_image_dimension_3d;
    assert!(matches!(Image::new_3d(ctx, "too_big", [limit + 1, 1, 1], TexelFormat::R8Unorm, &vec![0; limit as usize + 1]), Err(GpuError::Unsupported(_))));
    assert_validation_clean(ctx);
}
