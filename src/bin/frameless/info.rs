//! `frameless info`: the device, its limits, and the subgroups it really launches.



use frameless::frameless::FramelessSettings;

use crate::common::*;

pub(crate) fn info(json: bool) -> anyhow::Result<()> {
    let ctx = open_context()?;
    let info = ctx.info();
    // What the device really launches, for the sampling kernel's default workgroup.
    let layout = frameless::measure::subgroups::probe(&ctx, 64, None)?;
    // The largest frameless image the limits allow (default settings, f32 colours).
    let most = |depth: u32| FramelessSettings::default().with(|c| c.sampler.depth = depth).max_pixels(info);
    if json {
        let mut value = serde_json::to_value(info)?;
        value["subgroup_size_delivered"] = serde_json::json!(layout.delivered());
        value["subgroup_layout_faithful"] = serde_json::json!(layout.is_faithful());
        value["frameless_max_pixels"] = serde_json::json!({"depth_1": most(1), "depth_8": most(frameless::frameless::deep_buffer::MAX_DEPTH)});
        say!("{}", serde_json::to_string_pretty(&value)?);
        return Ok(());
    }
    say!("devices:");
    for (i, (name, kind)) in ctx.devices().iter().enumerate() {
        say!("  [{i}] {name} ({kind:?}){}", if i == info.index { "  <- chosen" } else { "" });
    }
    say!("device:            {} ({:?}, vendor {:#06x}, device {:#06x})", info.name, info.kind, info.vendor_id, info.device_id);
    say!("driver:            {} {}", info.driver_name, info.driver_info);
    say!("Vulkan API:        {}", info.api_version);
    say!("subgroup size:     {} advertised (min {}, max {}), in compute: {}", info.subgroup_size, info.min_subgroup_size, info.max_subgroup_size, info.subgroup_in_compute);
    say!("subgroups run:     {}", layout.describe());
    say!("subgroup ops:      {}", info.subgroup_operations.join(", "));
    say!("64-bit atomics:    {}", if info.int64_atomics { "yes (--reproject and --predict can run)" } else { "no (--reproject and --predict are refused)" });
    say!("timestamps:        period {} ns, {} valid bits", info.timestamp_period_ns, info.timestamp_valid_bits);
    say!("max 3-D image:     {}", info.max_image_dimension_3d);
    say!("max storage range: {} bytes", info.max_storage_buffer_range);
    say!("largest frameless image: {} pixels at depth 1, {} at depth {} (default settings, f32 colours)", most(1), most(frameless::frameless::deep_buffer::MAX_DEPTH), frameless::frameless::deep_buffer::MAX_DEPTH);
    say!("device-local heap: {:.0} MiB", info.device_local_heap_bytes as f64 / 1048576.0);
    say!("push constants:    {} bytes", info.max_push_constants_size);
    say!("workgroup:         {} invocations, size {:?}, {} bytes shared", info.max_compute_workgroup_invocations, info.max_compute_workgroup_size, info.max_compute_shared_memory);
    say!("validation:        {}", if info.validation { "on" } else { "off (FRAMELESS_VALIDATION=1 turns it on)" });
    Ok(())
}
