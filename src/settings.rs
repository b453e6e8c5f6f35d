//! Every setting of a scene in one shape, GPU-free: the choices (enums whose one spelling
//! serves TOML, the command line, reports and error messages), the value types, and one
//! struct per scene section that is both the TOML table (serde) and the command-line flags
//! (clap, flattened into each command). Every key is optional in a section; `Scene::defaults`
//! (in `scene`) holds every default once, a scene file lies over it and the flags given on
//! the command line over that (`overlay`), and `Scene::resolve` checks the result and
//! builds the renderer's settings. The kernels' variants are derived from those settings
//! by the stage that owns each kernel.

use std::fmt;
use std::str::FromStr;

use clap::Args;
use serde::{Deserialize, Serialize};

/// A setting with a fixed set of values, each with one spelling. Declaration order is the
/// value's code where a kernel takes it as a specialization constant.
macro_rules! choice {
    ($(#[$meta:meta])* $name:ident ($what:literal) { $($(#[$vmeta:meta])* $variant:ident = $spelling:literal),+ $(,)? }) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
        pub enum $name {
            $($(#[$vmeta])* #[value(name = $spelling)] #[serde(rename = $spelling)] $variant,)+
        }

        impl $name {
            /// Every value, in declaration order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            /// The one spelling of this value.
            pub fn name(self) -> &'static str {
                match self {
                    $($name::$variant => $spelling,)+
                }
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl std::str::FromStr for $name {
            type Err = String;
            fn from_str(text: &str) -> Result<Self, String> {
                Self::ALL.iter().copied().find(|v| v.name() == text).ok_or_else(|| {
                    let names: Vec<&str> = Self::ALL.iter().map(|v| v.name()).collect();
                    format!("unknown {} '{text}': use {}", $what, names.join(", "))
                })
            }
        }
    };
}

pub(crate) use choice;

choice! {
    /// How samples are spread over the image (thesis 3.2.5).
    Distribution ("distribution") {
        /// Uniform over all pixels (Bishop et al.); the tree is not used.
        Random = "random",
        /// Every tile equally likely, then a uniform pixel in it; each invocation on its own.
        Tiles = "tiles",
        /// The thesis' "fixed per tile": each subgroup samples one tile.
        Coherent = "coherent",
    }
}

choice! {
    /// Sub-pixel jitter positions.
    JitterPattern ("jitter pattern") {
        /// A random position per sample.
        Random = "random",
        /// A regular 4x4 pattern cycled by iteration.
        Regular = "regular",
    }
}

choice! {
    /// Where in its tile each sample of a coherent run goes.
    TileOrder ("tile order") {
        /// A permutation of the tile's pixels drawn for the tile and iteration: a run's lanes
        /// anywhere in its tile.
        Permuted = "permuted",
        /// Jittered strata (beyond the thesis): the tile's pixels along bands of four rows,
        /// column by column, cut into as many strata as the tile has samples, each sample a
        /// pixel of its own; the samples spread evenly and a run's lanes march neighbouring
        /// rays (cheaper on a CPU device, whose caches they share).
        Strata = "strata",
        /// Strata for the filters that gain by evenly spread samples (pull_push, which
        /// interpolates between them, and age), unless holes first looks for holes (it finds
        /// more of them anywhere in the tile than in a stratum); permuted otherwise.
        Auto = "auto",
    }
}

choice! {
    /// How a leaf's score is computed from its luminance variance.
    ScoreMode ("score") {
        /// Variance (thesis 2.4.2).
        Variance = "variance",
        /// Variance times tile area (thesis 3.2.2).
        Weighted = "weighted",
        /// Weighted, except leaves in the miss state (thesis 3.3.3).
        WeightedHit = "weighted_hit",
    }
}

choice! {
    /// How long a leaf's hit state holds.
    HitStates ("hit-state lifetime") {
        /// Until the view changes: a camera change resets every leaf to undefined (which the
        /// hit filter leaves alone), and the samples of the new view classify it again.
        PerView = "per_view",
        /// Until the leaf is split or merged, as in the thesis (3.3.2): once hit, always hit.
        Sticky = "sticky",
    }
}

choice! {
    /// What makes a ray a hit for its leaf's state.
    HitTest ("hit test") {
        /// The ray meets the volume's bounding box (the thesis' test, 3.3.2).
        Box = "box",
        /// The ray meets visible matter: its accumulated opacity is above zero (beyond the
        /// thesis), so empty space inside the box counts as a miss.
        Matter = "matter",
    }
}

choice! {
    /// How Dayal's filter weighs older samples (thesis 4.1.1); `a` is a sample's age in
    /// iterations from the filtered pixel's newest sample.
    AgeWeighting ("age weighting") {
        /// e^(-3.47 a), as Dayal et al.
        Exp = "exp",
        /// 2^(-a).
        Pow2Age = "pow2_age",
        /// 2^(-d), d the step into the deep buffer.
        Pow2Depth = "pow2_depth",
        /// The newest sample of each pixel weighs 1, older ones e^(-3.47 a).
        NewestOne = "newest_one",
        /// Every sample alike.
        Equal = "equal",
    }
}

choice! {
    /// The main reconstruction filter (thesis chapter 4); its parameters are keys of their own.
    FilterKind ("filter") {
        /// Newest sample per pixel (4.1.2).
        Raw = "raw",
        /// Static Gaussian over the newest samples (4.1.3).
        Gauss = "gauss",
        /// Gaussian sized by the leaf's sampling rate (4.1.4).
        AdaptiveGauss = "adaptive_gauss",
        /// Dayal et al.'s adaptive space-time filter (4.1.1).
        Dayal = "dayal",
        /// Spot filter by age signature (4.2).
        Age = "age",
        /// Pull-push interpolation of the samples of the current view (beyond the thesis).
        PullPush = "pull_push",
    }
}

choice! {
    /// The voxel type of a headerless raw file.
    RawType ("voxel type") {
        /// Unsigned 8-bit.
        U8 = "u8",
        /// Unsigned 16-bit.
        U16 = "u16",
        /// Signed 16-bit.
        I16 = "i16",
        /// 32-bit float.
        F32 = "f32",
    }
}

choice! {
    /// Byte order of multi-byte voxels.
    Endian ("byte order") {
        /// Least significant byte first.
        Little = "little",
        /// Most significant byte first.
        Big = "big",
    }
}

choice! {
    /// Whether a file's stated patient orientation is honoured.
    Orientation ("orientation") {
        /// Turn the volume so that the default camera shows a head upright from the front
        /// (superior up), as ParaView and 3D Slicer do (NIfTI sform/qform, NRRD space).
        Anatomical = "anatomical",
        /// The voxel axes as stored: x right, y up, z toward the default camera.
        AsStored = "as-stored",
    }
}

choice! {
    /// How an iteration's samples are shared among the leaves (coherent sampling).
    Allocation ("allocation") {
        /// Every leaf the same number of runs (the thesis).
        Equal = "equal",
        /// A quarter of the runs evenly, the rest in proportion to the leaves' scores from the
        /// last iteration (the `allocate` stage; beyond the thesis).
        Score = "score",
    }
}

choice! {
    /// What the sample ratio is a fraction of.
    RatioOf ("ratio base") {
        /// Every pixel of the image.
        Image = "image",
        /// The pixels of the leaves not known to miss the volume (the hit states of the last
        /// iteration; thesis 5.2.3): a volume small on screen gets fewer samples, at least one
        /// a leaf.
        Covered = "covered",
    }
}

choice! {
    /// Where the ray-marching kernels read the volume from.
    VolumeMemory ("volume memory") {
        /// On a CPU device a storage buffer (eight buffer loads cost far less than eight texel
        /// fetches there), of packed neighbours where the volume is 8- or 16-bit and that
        /// fits, plain where it fits; a 3-D image otherwise and with the hardware filter.
        Auto = "auto",
        /// A 3-D image, read with texelFetch (or the texture unit's filter).
        Image = "image",
        /// A storage buffer (refused with the hardware filter or where the volume does not
        /// fit maxStorageBufferRange).
        Buffer = "buffer",
        /// A storage buffer of each voxel packed with its neighbours (8-bit: the 2x2 block in
        /// x and y; 16-bit: the pair in x), so a trilinear sample takes 2 or 4 loads instead
        /// of 8, for 4x (8-bit) or 2x (16-bit) the memory; not for float volumes.
        Neighbours = "neighbours",
        /// The packed neighbours in bricks of 32^3 voxels (with a one-voxel apron) found
        /// through a table of brick slots: the same image as `neighbours`, bit for bit, at the
        /// cost of one more lookup a sample; the layout of volumes larger than one buffer.
        Bricks = "bricks",
    }
}

choice! {
    /// How the ray-marching kernels keep the transfer-function table.
    LutPrecision ("transfer-function table") {
        /// Half pairs on a CPU device (there a table fetch is a per-lane load, and a sample
        /// takes one instead of two), f32 entries elsewhere.
        Auto = "auto",
        /// Entries of four f32, two fetches a sample (the table as the transfer function gives it).
        F32 = "f32",
        /// Each entry beside the next as eight f16 in one texel: one fetch a sample, the
        /// table's values rounded to f16 (2^-11 relative).
        Half = "half",
    }
}

choice! {
    /// How big the experiments of `frameless bench` are.
    Suite ("suite") {
        /// Small images and few iterations: minutes on lavapipe (run by a test).
        Quick = "quick",
        /// The thesis' sizes: 1024x768, 589,824 samples, 1000 iterations.
        Thesis = "thesis",
    }
}

/// Serde through `Display` and `FromStr`, for values written as one string (`"age+hit"`).
macro_rules! serde_as_string {
    ($name:ty) => {
        impl serde::Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
                serializer.collect_str(self)
            }
        }
        impl<'de> serde::Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
                let text = <String as serde::Deserialize>::deserialize(deserializer)?;
                text.parse().map_err(serde::de::Error::custom)
            }
        }
    };
}
pub(crate) use serde_as_string;

/// The main filter and whether the hit filter follows it: `NAME` or `NAME+hit`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FilterName {
    pub kind: FilterKind,
    pub hit: bool,
}

impl FromStr for FilterName {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        let mut parts = text.split('+').map(str::trim);
        let kind = parts.next().unwrap_or("").parse()?;
        let mut hit = false;
        for subsequent in parts {
            match subsequent {
                "hit" if !hit => hit = true,
                "hit" => return Err(format!("filter '{text}': hit appears twice")),
                other => return Err(format!("filter '{text}': unknown subsequent filter '{other}' (there is hit)")),
            }
        }
        Ok(FilterName { kind, hit })
    }
}

impl fmt::Display for FilterName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}{}", self.kind, if self.hit { "+hit" } else { "" })
    }
}
serde_as_string!(FilterName);

/// Three numbers, `X,Y,Z` on the command line and `[x, y, z]` in TOML.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Vec3(pub [f64; 3]);

impl FromStr for Vec3 {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        let parts: Vec<f64> = text.split(',').map(|p| p.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|_| format!("'{text}': expected X,Y,Z"))?;
        match parts.as_slice() {
            [x, y, z] => Ok(Vec3([*x, *y, *z])),
            _ => Err(format!("'{text}': expected three numbers X,Y,Z")),
        }
    }
}

impl fmt::Display for Vec3 {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{},{},{}", self.0[0], self.0[1], self.0[2])
    }
}

/// A grid size `WxHxD` (each at least 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dims(pub [u32; 3]);

impl FromStr for Dims {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        let parts: Vec<Option<u32>> = text.split('x').map(|p| p.trim().parse::<u32>().ok().filter(|&v| v > 0)).collect();
        match parts.as_slice() {
            [Some(w), Some(h), Some(d)] => Ok(Dims([*w, *h, *d])),
            _ => Err(format!("bad dimensions '{text}': expected WxHxD with positive integers")),
        }
    }
}

impl fmt::Display for Dims {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}x{}", self.0[0], self.0[1], self.0[2])
    }
}
serde_as_string!(Dims);


/// `[volume]`: what is rendered.
#[derive(Clone, Debug, Default, PartialEq, Args, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VolumeSection {
    /// The volume: bucky, jet or chameleon (NAME@N: longest side N voxels), or a file (.nii,
    /// .nii.gz, .nrrd, .nhdr, or .raw with dims and dtype or an Open SciVis name); in a scene
    /// file, relative to it.
    #[arg(long = "volume", value_name = "SPEC")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spec: Option<String>,
    /// Size of a headerless raw file, WxHxD.
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dims: Option<Dims>,
    /// Voxel type of a headerless raw file.
    #[arg(long, value_enum)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dtype: Option<RawType>,
    /// Byte order of a headerless raw file.
    #[arg(long, value_enum)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub endian: Option<Endian>,
    /// Voxel spacing of a headerless raw file, X,Y,Z.
    #[arg(long, value_name = "X,Y,Z")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spacing: Option<Vec3>,
    /// Transfer function: a preset (grayscale, bone, mri, fire, cool-warm, opaque,
    /// transparent) or a ParaView colour-map .json.
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tf: Option<String>,
    /// Whether a medical file's stated orientation turns the volume.
    #[arg(long, value_enum)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub orientation: Option<Orientation>,
}

/// `[image]`: the picture.
#[derive(Clone, Debug, Default, PartialEq, Args, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ImageSection {
    /// Image width in pixels.
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub width: Option<u32>,
    /// Image height in pixels.
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub height: Option<u32>,
    /// Background colour R,G,B in 0 ..= 1.
    #[arg(long, value_name = "R,G,B")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub background: Option<Vec3>,
}

/// `[camera]`: where the view is and how it moves.
#[derive(Clone, Debug, Default, PartialEq, Args, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraSection {
    /// Orbit camera: degrees about the vertical axis.
    #[arg(long, allow_negative_numbers = true)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub azimuth: Option<f64>,
    /// Orbit camera: degrees above the horizontal plane.
    #[arg(long, allow_negative_numbers = true)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub elevation: Option<f64>,
    /// Orbit camera: distance from the volume's centre, in units of its longest side.
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distance: Option<f64>,
    /// Vertical field of view in degrees.
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fov: Option<f64>,
    /// Explicit camera position X,Y,Z (instead of the orbit; needs target).
    #[arg(long, allow_hyphen_values = true, value_name = "X,Y,Z")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eye: Option<Vec3>,
    /// Point the explicit camera looks at, X,Y,Z.
    #[arg(long, allow_hyphen_values = true, value_name = "X,Y,Z")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target: Option<Vec3>,
    /// Up direction of the explicit camera, X,Y,Z.
    #[arg(long, allow_hyphen_values = true, value_name = "X,Y,Z")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub up: Option<Vec3>,
    /// Camera path (run and view): per iteration static, rotate:DEG[@X,Y,Z], shift:DX,DY,
    /// sudden_shift:DX,DY@ITER, gradual_shift:DX,DY@START+DURATION, zoom:FACTOR,
    /// sway:DX,DY@PERIOD; in world time rotate:DEG/s[@X,Y,Z], shift:DX,DY/s, jump:DX,DY@SECONDS
    /// (time runs with the GPU time spent; shifts in world units).
    #[arg(long, allow_hyphen_values = true, value_name = "PATH")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub motion: Option<crate::camera::Motion>,
}

/// `[raycast]`: how a ray is marched.
#[derive(Clone, Debug, Default, PartialEq, Args, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RaycastSection {
    /// Distance between samples along a ray, in voxels.
    #[arg(long, value_name = "VOXELS")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub step: Option<f64>,
    /// Early ray termination once the accumulated opacity reaches this.
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ert: Option<f64>,
    /// Sub-pixel jitter amplitude in pixels, 0 ..= 0.5.
    #[arg(long, value_name = "PX")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub jitter: Option<f64>,
    /// Gradient shading (an effect: compiled in only when on).
    #[arg(long, num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shading: Option<bool>,
    /// Skip macro cells the transfer function makes transparent (false: measure what it saves).
    #[arg(long, num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub empty_space_skipping: Option<bool>,
    /// Interpolate with the texture unit's trilinear filter instead of eight exact fetches.
    #[arg(long, num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hardware_filter: Option<bool>,
    /// Where the kernels read the volume from.
    #[arg(long, value_enum)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub volume_memory: Option<VolumeMemory>,
    /// How the kernels keep the transfer-function table: auto (half pairs on a CPU device,
    /// f32 elsewhere), f32 (two fetches a sample), half (one fetch, values rounded to f16).
    #[arg(long, value_enum)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lut: Option<LutPrecision>,
    /// Largest brick atlas in MiB (0: what one storage buffer holds); a volume with more
    /// bricks than fit is streamed in as samples need them.
    #[arg(long, value_name = "MIB")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub atlas_mb: Option<u32>,
    /// MiB of bricks a streamed volume uploads at most per iteration (or framed pass).
    #[arg(long, value_name = "MIB")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub upload_mb: Option<u32>,
}

/// `[sampler]`: the adaptive frameless sampler (run and view).
#[derive(Clone, Debug, Default, PartialEq, Args, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SamplerSection {
    /// Samples per iteration as a fraction of the pixels (thesis 3.1.1).
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ratio: Option<f64>,
    /// What the ratio is a fraction of: the whole image, or the pixels of the leaves the
    /// volume covers (`assess` counts them each iteration; compiled in only then).
    #[arg(long, value_enum)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ratio_of: Option<RatioOf>,
    /// How the samples are shared among the leaves: equally, or by score (coherent only;
    /// the `allocate` stage, compiled in and dispatched only then).
    #[arg(long, value_enum)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub allocation: Option<Allocation>,
    /// Sampling distribution.
    #[arg(long, value_enum)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub distribution: Option<Distribution>,
    /// Leaves of the 2-d tree, 1 ..= 65536.
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub leaves: Option<u32>,
    /// Deep-buffer depth (samples kept per pixel), 1 ..= 8 (ring work only above 1).
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub depth: Option<u32>,
    /// Tile score.
    #[arg(long, value_enum)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub score: Option<ScoreMode>,
    /// How long leaf hit states hold.
    #[arg(long, value_enum)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hit_states: Option<HitStates>,
    /// What makes a ray a hit for the leaf hit states.
    #[arg(long, value_enum)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hit_test: Option<HitTest>,
    /// Weight of the temporal term of the tile score: the leaf's mean squared temporal
    /// gradient added to its variance, so that tiles whose content changes keep samples
    /// (beyond the thesis); 0 is off and compiles nothing in.
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub temporal: Option<f32>,
    /// Sub-pixel jitter positions.
    #[arg(long, value_enum)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub jitter_pattern: Option<JitterPattern>,
    /// Where in its tile each sample of a coherent run goes (coherent sampling only: the other
    /// distributions place no runs).
    #[arg(long, value_enum)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tile_order: Option<TileOrder>,
    /// Seed of the sampling hash.
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<u32>,
    /// Most pixels assessed per leaf and iteration (0: all).
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub assess_budget: Option<u32>,
    /// Invocations per workgroup of the sampling kernel: 32, 48, 64, 128 or 256.
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub workgroup: Option<u32>,
    /// Deep-buffer colours as f16 instead of f32 (half the memory and bandwidth, at most
    /// 2^-11 relative error per channel).
    #[arg(long, num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub half_colour: Option<bool>,
    /// GPU time an iteration should take, ms: the sample count of each iteration follows from
    /// the measured time of the last (`budget::SampleBudget`); 0 keeps the ratio's count.
    /// `frameless run` warns, and its summary's `budget` says, where the last iterations did
    /// not hold it (the stages that do not shrink with the samples may cost more on their own).
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub budget_ms: Option<f64>,
    /// Count the sampler's ray-marching steps (and its SIMD utilisation) each iteration:
    /// `frameless run` reports rays, steps and nanoseconds per step (compiled in only then).
    #[arg(long, num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub count_steps: Option<bool>,
    /// Lanes per subgroup of the sampling kernel where the device lets kernels choose
    /// (`frameless info` shows the range); 0: the device's choice.
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub subgroup_size: Option<u32>,
    /// Verify the 2-d tree's invariants on the device every this many iterations (the
    /// `check` kernel, compiled in only then; a broken tree stops the run and names the
    /// iteration and the invariant); 0: off.
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub check_every: Option<u32>,
    /// When the camera changes, move the deep buffer's samples to where they land in the new
    /// view (the `reproject` stage, beyond the thesis: each sample keeps its distance from the
    /// eye for it) instead of leaving them at their pixels until sampling replaces them.
    #[arg(long, num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reproject: Option<bool>,
    /// Predictive tiling: when the camera changes, update the 2-d tree toward the new view
    /// before sampling it, its tiles scored on the samples warped into the new view (beyond
    /// the thesis, which names it as the remedy for motion; with or without --reproject).
    #[arg(long, num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub predict: Option<bool>,
    /// While the camera keeps moving, reproject (and predict) only every this many iterations,
    /// each sample warped from the view it was taken in (1 ..= 8; 1: on every change). Less
    /// time per iteration, samples up to this many views old between: what accuracy costs in
    /// time.
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reproject_every: Option<u32>,
    /// After reprojection, coherent samples go to the holes of their tile first (pixels the
    /// warp left with no sample; default false: uniformly over the tile, as without
    /// reprojection, which the motion experiment found as good or better after a jump).
    #[arg(long, num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub holes_first: Option<bool>,
    /// Make the loop's image (deep buffer, tree, reconstruction) 1/D as wide and high as the
    /// image shown, which the `upscale` stage interpolates bilinearly to the shown size:
    /// VTK's image sample distance, its answer to interaction (1 ..= 8; 1: off, nothing
    /// compiled in). The ratio and the sample count are of the smaller image.
    #[arg(long, value_name = "D")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub image_sample_distance: Option<f64>,
    /// Smallest tile a split may create, in pixels (default: from samples / leaves).
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_area: Option<u32>,
    /// Largest tile a merge may create, in pixels (default: no limit).
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_area: Option<u32>,
}

/// `[filter]`: how the deep buffer becomes the displayed image (run and view).
#[derive(Clone, Debug, Default, PartialEq, Args, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FilterSection {
    /// Reconstruction filter: raw, gauss, adaptive_gauss, dayal, age or pull_push, optionally
    /// followed by the hit filter as NAME+hit.
    #[arg(long = "filter", value_name = "NAME[+hit]")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub name: Option<FilterName>,
    /// Radius of the static Gaussian, 0 ..= 3 (7x7).
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gauss_radius: Option<u32>,
    /// Sigma of the static Gaussian, pixels.
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gauss_sigma: Option<f32>,
    /// Age filter: newer neighbours (of 8) that make a pixel a spot; 8 strict, ~5 lenient.
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub age_k: Option<u32>,
    /// Dayal's age weighting.
    #[arg(long, value_enum)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dayal_weighting: Option<AgeWeighting>,
    /// Dayal's "tube" shape: 2-d Gaussian on the newest layer, older samples only at the pixel.
    #[arg(long, num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dayal_tube: Option<bool>,
}

/// `[run]`: how long `frameless run` runs and what it writes.
#[derive(Clone, Debug, Default, PartialEq, Args, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunSection {
    /// Iterations to run.
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub iterations: Option<u32>,
    /// Write a PNG every this many iterations (0: only the last).
    #[arg(long)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub every: Option<u32>,
}

/// `over` laid over `base`: every key `over` sets replaces `base`'s, section by section.
/// (Through TOML values, which keep NaN and infinities for the checks to refuse.) An error
/// names what could not be written as or read back from TOML.
pub fn overlay<T: Serialize + serde::de::DeserializeOwned>(base: &T, over: &T) -> Result<T, String> {
    fn merge(base: &mut toml::Value, over: toml::Value) {
        match (base, over) {
            (toml::Value::Table(b), toml::Value::Table(o)) => {
                for (key, value) in o {
                    match b.get_mut(&key) {
                        Some(slot) => merge(slot, value),
                        None => {
                            b.insert(key, value);
                        }
                    }
                }
            }
            (slot, value) => *slot = value,
        }
    }
    let as_toml = |settings: &T| toml::Value::try_from(settings).map_err(|e| format!("the settings cannot be written as TOML: {e}"));
    let mut value = as_toml(base)?;
    merge(&mut value, as_toml(over)?);
    value.try_into().map_err(|e| format!("the settings laid over each other are not valid: {e}"))
}

/// Every key a value of `T` sets, as (`section.key` or `key`, the value as a flag writes it).
pub fn keys_of<T: Serialize>(value: &T) -> Vec<(String, String)> {
    fn text(value: &toml::Value) -> String {
        match value {
            toml::Value::String(s) => s.clone(),
            toml::Value::Array(items) => items.iter().map(text).collect::<Vec<_>>().join(","),
            other => other.to_string(),
        }
    }
    fn walk(prefix: &str, value: &toml::Value, out: &mut Vec<(String, String)>) {
        match value {
            toml::Value::Table(map) => {
                for (key, v) in map {
                    let name = if prefix.is_empty() { key.clone() } else { format!("{prefix}.{key}") };
                    walk(&name, v, out);
                }
            }
            other => out.push((prefix.into(), text(other))),
        }
    }
    let mut out = Vec::new();
    walk("", &toml::Value::try_from(value).expect("settings serialize to TOML"), &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_choice_round_trips_through_its_one_spelling() {
        fn check<T: Copy + PartialEq + fmt::Debug + fmt::Display + FromStr<Err = String> + Serialize + serde::de::DeserializeOwned + clap::ValueEnum>(all: &[T]) {
            for &v in all {
                let name = v.to_string();
                assert_eq!(name.parse::<T>().unwrap(), v);
                assert_eq!(serde_json::to_value(v).unwrap(), serde_json::Value::String(name.clone()));
                assert_eq!(serde_json::from_value::<T>(serde_json::Value::String(name.clone())).unwrap(), v);
                assert_eq!(<T as clap::ValueEnum>::from_str(&name, false).unwrap(), v, "clap spells {name} the same");
            }
            assert!("no such value".parse::<T>().unwrap_err().contains("use"));
        }
        check(Distribution::ALL);
        check(JitterPattern::ALL);
        check(TileOrder::ALL);
        check(ScoreMode::ALL);
        check(HitStates::ALL);
        check(HitTest::ALL);
        check(AgeWeighting::ALL);
        check(FilterKind::ALL);
        check(Endian::ALL);
        check(RawType::ALL);
        check(VolumeMemory::ALL);
        check(Orientation::ALL);
    }

    #[test]
    fn filter_names_parse_with_and_without_the_hit_filter() {
        assert_eq!("age+hit".parse::<FilterName>().unwrap(), FilterName { kind: FilterKind::Age, hit: true });
        assert_eq!("raw".parse::<FilterName>().unwrap().to_string(), "raw");
        assert!("raw+hit+hit".parse::<FilterName>().is_err());
        assert!("raw+blur".parse::<FilterName>().is_err());
        assert!("blur".parse::<FilterName>().is_err());
    }

    #[test]
    fn values_parse_and_print_alike() {
        assert_eq!("1,-2.5,3".parse::<Vec3>().unwrap(), Vec3([1.0, -2.5, 3.0]));
        assert!("1,2".parse::<Vec3>().is_err());
        assert_eq!("4x5x6".parse::<Dims>().unwrap().to_string(), "4x5x6");
        assert!("4x0x6".parse::<Dims>().is_err());
    }

    #[test]
    fn an_overlay_replaces_only_the_keys_it_sets() {
        let base = SamplerSection { ratio: Some(0.75), leaves: Some(1024), ..Default::default() };
        let over = SamplerSection { leaves: Some(16), depth: Some(4), ..Default::default() };
        let merged = overlay(&base, &over).unwrap();
        assert_eq!((merged.ratio, merged.leaves, merged.depth, merged.seed), (Some(0.75), Some(16), Some(4), None));
        // NaN survives, for the checks to refuse it.
        let nan = overlay(&base, &SamplerSection { temporal: Some(f32::NAN), ..Default::default() }).unwrap();
        assert!(nan.temporal.is_some_and(f32::is_nan));
    }
}
