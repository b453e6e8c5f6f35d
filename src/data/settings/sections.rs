//! Every key of a scene, declared once (`section!`): its doc line, flag, type, default and
//! check. The command-line flags, the TOML keys, the resolved settings the renderers take
//! and `examples/scenes/reference.toml` (checked by a test) all come from here.

use super::declare::section;
use super::*;
use crate::data::camera::Motion;
use crate::strategy::Strategy;

/// The deepest deep buffer (samples kept per pixel).
pub const MAX_DEPTH: u32 = 8;

/// The sampling kernel's workgroup sizes (`sampler.workgroup`).
pub const WORKGROUPS: [u32; 5] = [32, 48, 64, 128, 256];

/// The most views a sample may be warped across (`sampler.reproject_every`).
pub const MAX_WARP_SPAN: u32 = crate::shaders::interface::MAX_WARP_SPAN;

/// The largest `sampler.image_sample_distance`.
pub const MAX_IMAGE_SAMPLE_DISTANCE: f64 = 8.0;

section! {
    /// `[volume]`: what is rendered.
    VolumeSection => VolumeSettings, "volume" {
        /// The volume: bucky, jet or chameleon (NAME@N: longest side N voxels), or a file (.nii,
        /// .nii.gz, .nrrd, .nhdr, .mha, .mhd, .vti, DICOM, or .raw with dims and dtype or an
        /// Open SciVis name) or a folder of a DICOM series; in a scene file, relative to it.
        #[arg(long = "volume", value_name = "SPEC")]
        spec: String = "bucky".into();
        /// Byte order of a headerless raw file.
        #[arg(value_enum)]
        endian: Endian = Endian::Little;
        /// Transfer function: a preset (grayscale, bone, mri, fire, cool-warm, shell, opaque,
        /// transparent) or a ParaView colour-map .json.
        tf: String = "bone".into();
        /// Whether a medical file's stated orientation turns the volume.
        #[arg(value_enum)]
        orientation: Orientation = Orientation::Anatomical;
        /// Read a file whose data is longer than its header (or dims and dtype) describe from
        /// its start, instead of refusing it.
        #[arg(num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
        allow_trailing: bool = false;
    }
    optional {
        /// Size of a headerless raw file, WxHxD.
        dims: Dims;
        /// Voxel type of a headerless raw file.
        #[arg(value_enum)]
        dtype: RawType;
        /// Voxel spacing of a headerless raw file, X,Y,Z.
        #[arg(value_name = "X,Y,Z")]
        spacing: Vec3, check |s| if s.0.iter().all(|s| s.is_finite() && *s > 0.0) { Ok(()) } else { Err(format!("{:?}: spacings must be positive", s.0)) };
        /// The point-data array of a VTK image data file (.vti) by name (unset: its active
        /// scalars, else its first scalar array).
        #[arg(value_name = "NAME")]
        array: String;
        /// The series of a DICOM folder by its Series Instance UID (unset: the folder's only
        /// series, or the series of the DICOM file given).
        #[arg(value_name = "UID")]
        series: String;
    }
}

section! {
    /// `[image]`: the picture.
    ImageSection => ImageSettings, "image" {
        /// Image width in pixels.
        width: u32 = 512;
        /// Image height in pixels.
        height: u32 = 512;
        /// Background colour R,G,B in 0 ..= 1.
        #[arg(value_name = "R,G,B")]
        background: Vec3 = Vec3([0.08, 0.08, 0.1]), check |c| if c.0.iter().all(|c| (0.0..=1.0).contains(c)) { Ok(()) } else { Err(format!("{:?}: components lie in 0 ..= 1", c.0)) };
    }
}

section! {
    /// `[camera]`: where the view is and how it moves.
    CameraSection => CameraSettings, "camera" {
        /// Orbit camera: degrees about the vertical axis.
        #[arg(allow_negative_numbers = true)]
        azimuth: f64 = 30.0;
        /// Orbit camera: degrees above the horizontal plane.
        #[arg(allow_negative_numbers = true)]
        elevation: f64 = 20.0;
        /// Orbit camera: distance from the volume's centre, in units of its longest side.
        distance: f64 = 2.2;
        /// Vertical field of view in degrees.
        fov: f64 = 40.0;
        /// Up direction of the explicit camera, X,Y,Z.
        #[arg(allow_hyphen_values = true, value_name = "X,Y,Z")]
        up: Vec3 = Vec3([0.0, 1.0, 0.0]);
        /// Camera path (run and view): per iteration `static`, `rotate:DEG[@X,Y,Z]`, `shift:DX,DY`,
        /// `sudden_shift:DX,DY@ITER`, `gradual_shift:DX,DY@START+DURATION`, `zoom:FACTOR`,
        /// `sway:DX,DY@PERIOD`; in world time `rotate:DEG/s[@X,Y,Z]`, `shift:DX,DY/s`,
        /// `jump:DX,DY@SECONDS` (time runs with the GPU time spent; shifts in world units).
        #[arg(allow_hyphen_values = true, value_name = "PATH")]
        motion: Motion = Motion::Static;
    }
    optional {
        /// Explicit camera position X,Y,Z (instead of the orbit; needs target).
        #[arg(allow_hyphen_values = true, value_name = "X,Y,Z")]
        eye: Vec3;
        /// Point the explicit camera looks at, X,Y,Z.
        #[arg(allow_hyphen_values = true, value_name = "X,Y,Z")]
        target: Vec3;
    }
}

section! {
    /// `[raycast]`: how a ray is marched.
    RaycastSection => RaycastSettings, "raycast" {
        /// Distance between samples along a ray, in voxels.
        #[arg(value_name = "VOXELS")]
        step: f64 = 1.0, check |s| if s.is_finite() && *s > 0.0 { Ok(()) } else { Err(format!("{s}: the step must be a positive number of voxels")) };
        /// Early ray termination once the accumulated opacity reaches this.
        ert: f64 = 0.99, check |t| if *t > 0.0 && *t <= 1.0 { Ok(()) } else { Err(format!("{t}: the threshold lies in (0, 1]")) };
        /// Sub-pixel jitter amplitude in pixels, 0 ..= 0.5.
        #[arg(value_name = "PX")]
        jitter: f64 = 0.0, check |j| if (0.0..=0.5).contains(j) { Ok(()) } else { Err(format!("{j}: the amplitude lies in 0 ..= 0.5 pixel")) };
        /// Gradient shading (an effect: compiled in only when on).
        #[arg(num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
        shading: bool = false;
        /// Skip macro cells the transfer function makes transparent (false: measure what it saves).
        #[arg(num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
        empty_space_skipping: bool = true;
        /// Interpolate with the texture unit's trilinear filter instead of eight exact fetches.
        #[arg(num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
        hardware_filter: bool = false;
        /// Where the kernels read the volume from.
        #[arg(value_enum)]
        volume_memory: VolumeMemory = VolumeMemory::Auto;
        /// How the kernels keep the transfer-function table: auto (half pairs on a CPU device,
        /// f32 elsewhere), f32 (two fetches a sample), half (one fetch, values rounded to f16).
        #[arg(value_enum)]
        lut: LutPrecision = LutPrecision::Auto;
        /// How samples are classified: post (each sample through the 1-D table) or
        /// preintegrated (each step's segment through a 256 x 256 table built on the GPU; the
        /// 1-D table precision does not apply).
        #[arg(value_enum)]
        classification: Classification = Classification::Post;
        /// Adaptive steps: the most a step lengthened (to 2, 4 or 8 steps, within a macro cell
        /// the transfer function makes nearly transparent or nearly uniform) may change the
        /// cell's colour or opacity, 0 ..= 1 (0: off, every step `step` long; compiled in only
        /// when on). Needs empty-space skipping (its macro cells).
        #[arg(value_name = "ERROR")]
        adaptive: f64 = 0.0, check |e| if (0.0..=1.0).contains(e) { Ok(()) } else { Err(format!("{e}: the adaptive steps' error lies in 0 (off) ..= 1")) };
        /// Largest brick atlas in MiB (0: what one storage buffer holds); a volume with more
        /// bricks than fit is streamed in as samples need them.
        #[arg(value_name = "MIB")]
        atlas_mb: u32 = 0;
        /// MiB of bricks a streamed volume uploads at most per iteration (or framed pass).
        #[arg(value_name = "MIB")]
        upload_mb: u32 = 16;
    }
}

section! {
    /// `[sampler]`: the adaptive frameless sampler (run and view).
    SamplerSection => SamplerSettings, "sampler" {
        /// Samples per iteration as a fraction of the pixels (thesis 3.1.1).
        ratio: f64 = 0.75, check |r| if *r > 0.0 && *r <= 16.0 { Ok(()) } else { Err(format!("sample ratio {r} must lie in (0, 16]")) };
        /// What the ratio is a fraction of: the whole image, or the pixels of the leaves the
        /// volume covers (`assess` counts them each iteration; compiled in only then).
        #[arg(value_enum)]
        ratio_of: RatioOf = RatioOf::Image;
        /// How the samples are shared among the leaves: equally, or by score (coherent only;
        /// the `allocate` stage, compiled in and dispatched only then).
        #[arg(value_enum)]
        allocation: Allocation = Allocation::Equal;
        /// Sampling distribution.
        #[arg(value_enum)]
        distribution: Distribution = Distribution::Coherent;
        /// Leaves of the 2-d tree, 1 ..= 65536.
        leaves: u32 = 1024, check |n| if (1..=65536).contains(n) { Ok(()) } else { Err(format!("{n} leaves: use 1 ..= 65536")) };
        /// Deep-buffer depth (samples kept per pixel), 1 ..= 8 (ring work only above 1).
        depth: u32 = 1, check |d| if (1..=MAX_DEPTH).contains(d) { Ok(()) } else { Err(format!("deep-buffer depth {d} must lie in 1 ..= {MAX_DEPTH}")) };
        /// Tile score.
        #[arg(value_enum)]
        score: ScoreMode = ScoreMode::WeightedHit;
        /// How long leaf hit states hold.
        #[arg(value_enum)]
        hit_states: HitStates = HitStates::PerView;
        /// What makes a ray a hit for the leaf hit states.
        #[arg(value_enum)]
        hit_test: HitTest = HitTest::Box;
        /// Weight of the temporal term of the tile score: the leaf's mean squared temporal
        /// gradient added to its variance, so that tiles whose content changes keep samples
        /// (beyond the thesis); 0 is off and compiles nothing in.
        temporal: f32 = 0.0, check |t| if t.is_finite() && (0.0..=1e6).contains(t) { Ok(()) } else { Err(format!("temporal weight {t}: use 0 (off) ..= 1e6")) };
        /// Sub-pixel jitter positions.
        #[arg(value_enum)]
        jitter_pattern: JitterPattern = JitterPattern::Random;
        /// Where in its tile each sample of a coherent run goes (coherent sampling only: the other
        /// distributions place no runs).
        #[arg(value_enum)]
        tile_order: TileOrder = TileOrder::Auto;
        /// Seed of the sampling hash.
        seed: u32 = 0;
        /// Most pixels assessed per leaf and iteration (0: all).
        assess_budget: u32 = 1024;
        /// Invocations per workgroup of the sampling kernel: 32, 48, 64, 128 or 256.
        workgroup: u32 = 64, check |w| if WORKGROUPS.contains(w) { Ok(()) } else { Err(format!("sampling workgroup of {w} invocations: use one of {WORKGROUPS:?}")) };
        /// Deep-buffer colours as f16 instead of f32 (half the memory and bandwidth, at most
        /// 2^-11 relative error per channel).
        #[arg(num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
        half_colour: bool = false;
        /// GPU time an iteration should take, ms: the sample count of each iteration follows from
        /// the measured time of the last (`budget::SampleBudget`); 0 keeps the ratio's count.
        /// `frameless run` warns, and its summary's `budget` says, where the last iterations did
        /// not hold it (the stages that do not shrink with the samples may cost more on their own).
        budget_ms: f64 = 0.0, check |b| if b.is_finite() && (0.0..=1e6).contains(b) { Ok(()) } else { Err(format!("time budget {b} ms: use 0 (off) ..= 1e6")) };
        /// Count the sampler's ray-marching steps (and its SIMD utilisation) each iteration:
        /// `frameless run` reports rays, steps and nanoseconds per step (compiled in only then).
        #[arg(num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
        count_steps: bool = false;
        /// Model the sampler's warps at this many lanes, a power of two up to the workgroup
        /// (0: off): coherent runs are laid out for that width, and the `model_warps` stage
        /// counts SIMD utilisation, warp iterations and spread as a device of that width would
        /// (`frameless run` reports them; compiled in and dispatched only then). Exact: at the
        /// width the device delivers it equals `--count-steps`' native counter.
        model_lanes: u32 = 0, check |n| if *n == 0 || (n.is_power_of_two() && *n <= 256) { Ok(()) } else { Err(format!("warps of {n} lanes: a power of two up to the workgroup (or 0: off)")) };
        /// Model the memory coherence of those warps too (needs `model_lanes`, at most 64): the
        /// `model_lines` stage marches each iteration's rays again in lock step and counts, per
        /// modelled warp and read, the distinct 64-byte lines of volume memory its lanes touch
        /// (as `--volume-memory` lays it out) and the distinct macro cells it looks up
        /// (`frameless run` reports lines per request and per warp step; compiled in and
        /// dispatched only then; not for a streamed volume).
        #[arg(num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
        model_lines: bool = false;
        /// Replay for lines only every this many iterations (the replay costs some 20 times
        /// the sampling; a layout's lines change slowly as the tree adapts): figures over the
        /// iterations replayed.
        model_lines_every: u32 = 1, check |n| if *n >= 1 { Ok(()) } else { Err("replay every 0 iterations: at least 1 (every iteration)".to_string()) };
        /// Lanes per subgroup of the sampling kernel where the device lets kernels choose
        /// (`frameless info` shows the range); 0: the device's choice.
        subgroup_size: u32 = 0, check |n| if *n == 0 || n.is_power_of_two() { Ok(()) } else { Err(format!("subgroups of {n} lanes: a power of two (or 0 for the device's choice)")) };
        /// Verify the 2-d tree's invariants on the device every this many iterations (the
        /// `check` kernel, compiled in only then; a broken tree stops the run and names the
        /// iteration and the invariant); 0: off.
        check_every: u32 = 0;
        /// When the camera changes, move the deep buffer's samples to where they land in the new
        /// view (the `reproject` stage, beyond the thesis: each sample keeps its distance from the
        /// eye for it) instead of leaving them at their pixels until sampling replaces them.
        #[arg(num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
        reproject: bool = false;
        /// Predictive tiling: when the camera changes, update the 2-d tree toward the new view
        /// before sampling it, its tiles scored on the samples warped into the new view (beyond
        /// the thesis, which names it as the remedy for motion; with or without --reproject).
        #[arg(num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
        predict: bool = false;
        /// While the camera keeps moving, reproject (and predict) only every this many iterations,
        /// each sample warped from the view it was taken in (1 ..= 8; 1: on every change). Less
        /// time per iteration, samples up to this many views old between: what accuracy costs in
        /// time.
        reproject_every: u32 = 1, check |n| if (1..=MAX_WARP_SPAN).contains(n) { Ok(()) } else { Err(format!("{n}: use 1 (every change) ..= {MAX_WARP_SPAN}")) };
        /// After reprojection, coherent samples go to the holes of their tile first (pixels the
        /// warp left with no sample; default false: uniformly over the tile, as without
        /// reprojection, which the motion experiment found as good or better after a jump).
        #[arg(num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
        holes_first: bool = false;
        /// Make the loop's image (deep buffer, tree, reconstruction) 1/D as wide and high as the
        /// image shown, which the `upscale` stage interpolates bilinearly to the shown size:
        /// VTK's image sample distance, its answer to interaction (1 ..= 8; 1: off, nothing
        /// compiled in). The ratio and the sample count are of the smaller image.
        #[arg(value_name = "D")]
        image_sample_distance: f64 = 1.0, check |d| if d.is_finite() && (1.0..=MAX_IMAGE_SAMPLE_DISTANCE).contains(d) { Ok(()) } else { Err(format!("{d}: use 1 (the image made as shown) ..= {MAX_IMAGE_SAMPLE_DISTANCE}")) };
    }
    optional {
        /// Smallest tile a split may create, in pixels (default: from samples / leaves).
        min_area: u32;
        /// Largest tile a merge may create, in pixels (default: no limit).
        max_area: u32;
    }
}

section! {
    /// `[filter]`: how the deep buffer becomes the displayed image (run and view).
    FilterSection => FilterSettings, "filter" {
        /// Reconstruction filter: raw, gauss, adaptive_gauss, dayal, age or pull_push, optionally
        /// followed by the hit filter as NAME+hit.
        #[arg(long = "filter", value_name = "NAME[+hit]")]
        name: FilterName = FilterName { kind: FilterKind::Raw, hit: false };
        /// Radius of the static Gaussian, 0 ..= 3 (7x7).
        gauss_radius: u32 = 3;
        /// Sigma of the static Gaussian, pixels.
        gauss_sigma: f32 = 1.5;
        /// Age filter: newer neighbours (of 8) that make a pixel a spot; 8 strict, ~5 lenient.
        age_k: u32 = 5;
        /// Dayal's age weighting.
        #[arg(value_enum)]
        dayal_weighting: AgeWeighting = AgeWeighting::Exp;
        /// Dayal's "tube" shape: 2-d Gaussian on the newest layer, older samples only at the pixel.
        #[arg(num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
        dayal_tube: bool = false;
    }
}

section! {
    /// `[run]`: how long `frameless run` runs and what it writes.
    RunSection => RunSettings, "run" {
        /// Iterations to run.
        iterations: u32 = 100, check |n| if *n > 0 { Ok(()) } else { Err("at least 1".into()) };
        /// Write a PNG every this many iterations (0: only the last).
        every: u32 = 0;
        /// Draw the 2-d tree's tile boundaries over the frames written (not where the image is
        /// made smaller than it is shown: the tiles are of the smaller image).
        #[arg(num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
        tiles: bool = false;
    }
}

section! {
    /// `[strategy]`: which method makes each image (run and view).
    StrategySection => StrategySettings, "strategy" {
        /// frameless (the adaptive loop, every image), framed (the whole framed image at
        /// sampler.image_sample_distance, every image), or auto: per image the method a
        /// calibration table names for the camera's move on screen and a framed frame's cost,
        /// the whole framed frame once the camera stands still (see `frameless bench --only
        /// equal_time`, which writes the table for its device).
        #[arg(long = "strategy", value_enum)]
        method: Strategy = Strategy::Frameless;
    }
    optional {
        /// The calibration table (JSON, as `bench --only equal_time` writes calibration.json)
        /// auto chooses by (unset: the built-in table, measured on lavapipe); in a scene file,
        /// relative to it.
        #[arg(value_name = "FILE")]
        calibration: String;
    }
}
