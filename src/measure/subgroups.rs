//! How the device really lays a workgroup out in subgroups, measured by a probe kernel
//! (`glsl/subgroup_probe.comp`) rather than taken from the advertised subgroup size.
//!
//! Vulkan lets a device launch partial subgroups (lanes that correspond to no invocation)
//! unless full subgroups are required, and ties neither `gl_SubgroupID` nor
//! `gl_SubgroupInvocationID` to `gl_LocalInvocationIndex`. lavapipe at
//! `LP_NATIVE_VECTOR_WIDTH=1024` reports 32 lanes and launches 16; Intel's driver picks 8, 16
//! or 32 lanes per pipeline. So the kernels never take the advertised size as the number of
//! launched lanes, the CPU references take the probed layout, and measurements name the
//! width the device delivered.

use crate::gpu::{Binding, BindingKind, Buffer, BufferUsage, Context, GpuError, Kernel, KernelDesc, Recorder};
use crate::shaders;

/// Workgroups the probe dispatches, to see that every workgroup is laid out the same way.
const PROBE_WORKGROUPS: u32 = 4;

/// The subgroups of one workgroup of a given size, as the device launched them.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct SubgroupLayout {
    /// Invocations per workgroup.
    pub workgroup: u32,
    /// `gl_SubgroupSize` as the shader saw it (the required size where one was asked for).
    pub advertised: u32,
    /// The local invocation indices of each subgroup (by `gl_SubgroupID`), in lane order.
    pub subgroups: Vec<Vec<u32>>,
}

impl SubgroupLayout {
    /// The most lanes a subgroup of this layout launched: the width the device delivers.
    pub fn delivered(&self) -> u32 {
        self.subgroups.iter().map(|s| s.len() as u32).max().unwrap_or(0)
    }

    /// Whether the device launched its subgroups as wide as it says, and in the order of
    /// `gl_LocalInvocationIndex` (subgroup k holding invocations k x size ..): what CPU
    /// references and the coherent sampler assume of a faithful device.
    pub fn is_faithful(&self) -> bool {
        let size = self.advertised as usize;
        self.subgroups.iter().enumerate().all(|(k, lanes)| {
            let expected = (self.workgroup as usize - k * size).min(size);
            lanes.len() == expected && lanes.iter().enumerate().all(|(lane, &index)| index as usize == k * size + lane)
        })
    }

    /// One line for a user: advertised and delivered width, and what is unusual.
    pub fn describe(&self) -> String {
        let delivered = self.delivered();
        let mut text = format!("{} lanes advertised, {delivered} delivered ({} subgroups per workgroup of {})", self.advertised, self.subgroups.len(), self.workgroup);
        if delivered < self.advertised {
            text.push_str(": partial subgroups");
        } else if !self.is_faithful() {
            text.push_str(": not in invocation order");
        }
        text
    }

    /// Refuses a measurement at a width the device does not deliver.
    pub fn require_delivered(&self) -> Result<(), GpuError> {
        if self.delivered() < self.advertised {
            return Err(GpuError::Unsupported(format!(
                "measuring at {} lanes: the device launches only {} of them per subgroup ({}); no result at a width it does not deliver",
                self.advertised,
                self.delivered(),
                self.describe()
            )));
        }
        Ok(())
    }
}

/// Probes the layout of a workgroup of `workgroup` invocations (a size the sampling kernel is
/// built for), with subgroups of `required` lanes where given (subgroup size control).
pub fn probe(ctx: &Context, workgroup: u32, required: Option<u32>) -> Result<SubgroupLayout, GpuError> {
    let spirv = if workgroup == 64 {
        shaders::SUBGROUP_PROBE
    } else {
        shaders::SUBGROUP_PROBE_VARIANTS
            .iter()
            .find(|(size, _)| size.parse::<u32>().ok() == Some(workgroup))
            .map(|(_, spirv)| *spirv)
            .ok_or_else(|| GpuError::Unsupported(format!("probing a workgroup of {workgroup} invocations (built: 32, 48, 64, 128, 256)")))?
    };
    let desc = KernelDesc { name: "subgroup_probe", spirv, bindings: &[BindingKind::StorageBuffer; 2], push: &[], spec_constants: &[] };
    let kernel = match required {
        Some(size) => Kernel::with_subgroup_size(ctx, &desc, size)?,
        None => Kernel::new(ctx, &desc)?,
    };
    let invocations = workgroup * PROBE_WORKGROUPS;
    let lanes = Buffer::new(ctx, "subgroup_probe.lanes", 16 * invocations as u64, BufferUsage::Storage)?;
    let counts = Buffer::new(ctx, "subgroup_probe.subgroups", 4 * PROBE_WORKGROUPS as u64, BufferUsage::Storage)?;
    {
        let mut recorder = Recorder::new(ctx, "subgroup_probe")?;
        recorder.dispatch(&kernel, &[Binding::Buffer(&lanes), Binding::Buffer(&counts)], &(), [invocations, 1, 1]);
        recorder.barrier_compute_to_transfer();
        recorder.submit()?;
    }
    let words: Vec<u32> = bytemuck::cast_slice(&lanes.download(ctx)?).to_vec();
    let counts: Vec<u32> = bytemuck::cast_slice(&counts.download(ctx)?).to_vec();
    let layouts: Vec<SubgroupLayout> = (0..PROBE_WORKGROUPS as usize)
        .map(|w| layout_of(workgroup, &words[w * 4 * workgroup as usize..(w + 1) * 4 * workgroup as usize], counts[w]))
        .collect::<Result<_, _>>()?;
    if layouts.iter().any(|l| *l != layouts[0]) {
        return Err(GpuError::Unsupported(format!("workgroups of {workgroup} invocations laid out in subgroups differently from one workgroup to the next")));
    }
    layouts.into_iter().next().ok_or_else(|| GpuError::Unsupported("the subgroup probe ran no workgroup".into()))
}

/// The layout from the probe's (subgroup, lane, size, launched) per invocation.
fn layout_of(workgroup: u32, words: &[u32], subgroups: u32) -> Result<SubgroupLayout, GpuError> {
    let odd = |problem: String| GpuError::Unsupported(format!("a subgroup layout the probe cannot make sense of: {problem}"));
    let advertised = words[2];
    let mut lanes: Vec<Vec<(u32, u32)>> = vec![Vec::new(); subgroups as usize];
    for (index, w) in words.chunks_exact(4).enumerate() {
        let (subgroup, lane, size) = (w[0], w[1], w[2]);
        if size != advertised || subgroup >= subgroups || lane >= size {
            return Err(odd(format!("invocation {index}: subgroup {subgroup} of {subgroups}, lane {lane} of {size} (advertised {advertised})")));
        }
        lanes[subgroup as usize].push((lane, index as u32));
    }
    for (k, group) in lanes.iter_mut().enumerate() {
        group.sort_unstable();
        let launched = words[4 * group.first().map(|&(_, i)| i as usize).unwrap_or(0) + 3];
        if group.is_empty() || group.windows(2).any(|p| p[0].0 == p[1].0) || group.len() as u32 != launched {
            return Err(odd(format!("subgroup {k}: {} invocations, lanes {:?}, a ballot saw {launched}", group.len(), group.iter().map(|p| p.0).collect::<Vec<_>>())));
        }
    }
    let subgroups = lanes.into_iter().map(|g| g.into_iter().map(|(_, i)| i).collect()).collect();
    Ok(SubgroupLayout { workgroup, advertised, subgroups })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout(workgroup: u32, advertised: u32, subgroups: Vec<Vec<u32>>) -> SubgroupLayout {
        SubgroupLayout { workgroup, advertised, subgroups }
    }

    #[test]
    fn full_subgroups_in_order_are_faithful() {
        let l = layout(48, 32, vec![(0..32).collect(), (32..48).collect()]);
        assert_eq!(l.delivered(), 32);
        assert!(l.is_faithful());
        assert!(l.require_delivered().is_ok());
    }

    #[test]
    fn partial_subgroups_are_named_and_refused_for_measurement() {
        // lavapipe at LP_NATIVE_VECTOR_WIDTH=1024: 32 advertised, 16 launched.
        let l = layout(64, 32, (0..4).map(|k| (16 * k..16 * k + 16).collect()).collect());
        assert_eq!(l.delivered(), 16);
        assert!(!l.is_faithful());
        assert!(l.describe().contains("partial subgroups"), "{}", l.describe());
        assert!(l.require_delivered().is_err());
    }

    #[test]
    fn lanes_out_of_invocation_order_are_not_faithful() {
        let l = layout(8, 4, vec![vec![0, 2, 4, 6], vec![1, 3, 5, 7]]);
        assert_eq!(l.delivered(), 4);
        assert!(!l.is_faithful());
        assert!(l.require_delivered().is_ok());
    }

    #[test]
    fn the_probe_words_become_a_layout() {
        // Two subgroups of two launched lanes each, advertised 4, lanes written out of order.
        let words = [1, 1, 4, 2, 0, 0, 4, 2, 1, 0, 4, 2, 0, 1, 4, 2];
        let l = layout_of(4, &words, 2).unwrap();
        assert_eq!(l.subgroups, vec![vec![1, 3], vec![2, 0]]);
        assert!(layout_of(4, &[0, 0, 4, 3, 0, 1, 4, 3, 1, 0, 4, 2, 1, 1, 4, 2], 2).is_err(), "a ballot that disagrees with the count");
    }
}
