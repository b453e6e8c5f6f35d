//! Every setting of a scene, GPU-free: the choices (enums whose one spelling serves TOML, the
//! command line, reports and error messages), the value types, and the sections (`sections`),
//! each key declared once with its flag, default and check (`declare::section!`). A scene file
//! is a layer of each section, the flags given on the command line another laid over it key by
//! key, and the result over the declared defaults is the resolved settings the renderers take
//! (`Scene::settings`). The kernels' variants are derived from those settings by the stage
//! that owns each kernel.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

pub mod declare;
mod sections;

pub use declare::Key;
pub use sections::*;

/// A setting with a fixed set of values, each with one spelling. Where a kernel takes the
/// value as a specialization constant, each value names its code in `glsl/shared/interface.glsl`
/// (`Coherent = "coherent" => DISTRIBUTION_COHERENT`), which is its discriminant: `code()`.
macro_rules! choice {
    ($(#[$meta:meta])* $name:ident ($what:literal) { $($(#[$vmeta:meta])* $variant:ident = $spelling:literal $(=> $code:ident)?),+ $(,)? }) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum, serde::Serialize, serde::Deserialize)]
        #[repr(u32)]
        pub enum $name {
            $($(#[$vmeta])* #[value(name = $spelling)] #[serde(rename = $spelling)] $variant $(= $crate::shaders::interface::$code)?,)+
        }

        impl $name {
            /// Every value, in declaration order.
            pub const ALL: &'static [$name] = &[$($name::$variant),+];

            /// The value's code where a kernel takes it (its `interface.glsl` name).
            pub const fn code(self) -> u32 {
                self as u32
            }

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
        Random = "random" => DISTRIBUTION_RANDOM,
        /// Every tile equally likely, then a uniform pixel in it; each invocation on its own.
        Tiles = "tiles" => DISTRIBUTION_TILES,
        /// The thesis' "fixed per tile": each subgroup samples one tile.
        Coherent = "coherent" => DISTRIBUTION_COHERENT,
    }
}

choice! {
    /// Sub-pixel jitter positions.
    JitterPattern ("jitter pattern") {
        /// A random position per sample.
        Random = "random" => JITTER_RANDOM,
        /// A regular 4x4 pattern cycled by iteration.
        Regular = "regular" => JITTER_REGULAR,
    }
}

choice! {
    /// Where in its tile each sample of a coherent run goes.
    TileOrder ("tile order") {
        /// A permutation of the tile's pixels drawn for the tile and iteration: a run's lanes
        /// anywhere in its tile.
        Permuted = "permuted" => ORDER_PERMUTED,
        /// Jittered strata (beyond the thesis): the tile's pixels along bands of four rows,
        /// column by column, cut into as many strata as the tile has samples, each sample a
        /// pixel of its own; the samples spread evenly and a run's lanes march neighbouring
        /// rays (cheaper on a CPU device, whose caches they share).
        Strata = "strata" => ORDER_STRATA,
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
        Variance = "variance" => SCORE_VARIANCE,
        /// Variance times tile area (thesis 3.2.2).
        Weighted = "weighted" => SCORE_WEIGHTED,
        /// Weighted, except leaves in the miss state (thesis 3.3.3).
        WeightedHit = "weighted_hit" => SCORE_WEIGHTED_HIT,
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
        Exp = "exp" => WEIGHTING_EXP,
        /// 2^(-a).
        Pow2Age = "pow2_age" => WEIGHTING_POW2_AGE,
        /// 2^(-d), d the step into the deep buffer.
        Pow2Depth = "pow2_depth" => WEIGHTING_POW2_DEPTH,
        /// The newest sample of each pixel weighs 1, older ones e^(-3.47 a).
        NewestOne = "newest_one" => WEIGHTING_NEWEST_ONE,
        /// Every sample alike.
        Equal = "equal" => WEIGHTING_EQUAL,
    }
}

choice! {
    /// The main reconstruction filter (thesis chapter 4); its parameters are keys of their own.
    FilterKind ("filter") {
        /// Newest sample per pixel (4.1.2).
        Raw = "raw" => FILTER_RAW,
        /// Static Gaussian over the newest samples (4.1.3).
        Gauss = "gauss" => FILTER_GAUSS,
        /// Gaussian sized by the leaf's sampling rate (4.1.4).
        AdaptiveGauss = "adaptive_gauss" => FILTER_ADAPTIVE_GAUSS,
        /// Dayal et al.'s adaptive space-time filter (4.1.1).
        Dayal = "dayal" => FILTER_DAYAL,
        /// Spot filter by age signature (4.2).
        Age = "age" => FILTER_AGE,
        /// Pull-push interpolation of the samples of the current view (beyond the thesis).
        PullPush = "pull_push" => FILTER_PULL_PUSH,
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
    /// How a ray's samples are classified by the transfer function.
    Classification ("classification") {
        /// Each sample's value through the 1-D table, its opacity corrected for the step.
        Post = "post",
        /// Each step's segment, from the sample before to this one, through the pre-integrated
        /// table (`preintegrate`): the colour and opacity of the value moving linearly between
        /// the two, integrated exactly, so thin features between samples still show.
        Preintegrated = "preintegrated",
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
    /// The main filter.
    pub kind: FilterKind,
    /// Whether the hit filter follows it.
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


/// A layer of every section, for the flags' own account of the values a choice takes.
#[derive(clap::Args)]
struct SceneLayers {
    #[command(flatten)]
    volume: VolumeSection,
    #[command(flatten)]
    image: ImageSection,
    #[command(flatten)]
    camera: CameraSection,
    #[command(flatten)]
    raycast: RaycastSection,
    #[command(flatten)]
    sampler: SamplerSection,
    #[command(flatten)]
    filter: FilterSection,
    #[command(flatten)]
    run: RunSection,
    #[command(flatten)]
    strategy: StrategySection,
}

/// Every section resolved: each key's value, checked key by key.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SceneSettings {
    /// `[volume]`.
    pub volume: VolumeSettings,
    /// `[image]`.
    pub image: ImageSettings,
    /// `[camera]`.
    pub camera: CameraSettings,
    /// `[raycast]`.
    pub raycast: RaycastSettings,
    /// `[sampler]`.
    pub sampler: SamplerSettings,
    /// `[filter]`.
    pub filter: FilterSettings,
    /// `[run]`.
    pub run: RunSettings,
    /// `[strategy]`.
    pub strategy: StrategySettings,
}

impl SceneSettings {
    /// Every key with its value, section by section.
    pub fn keys(&self) -> Vec<Key> {
        [self.volume.keys(), self.image.keys(), self.camera.keys(), self.raycast.keys(), self.sampler.keys(), self.filter.keys(), self.run.keys(), self.strategy.keys()].concat()
    }

    /// Every key with its value as a scene file, each under its doc comment; a key without a
    /// value commented out. Of the defaults, what `examples/scenes/reference.toml` holds
    /// (`frameless keys` prints it; a test holds the file to it).
    pub fn reference_toml(&self) -> String {
        let mut text = String::from(
            "# Every key a scene file may set, with its default, as `frameless keys` prints them from\n\
             # their declarations (src/data/settings/sections.rs). A scene names only what it changes;\n\
             # the command-line flag of the same name (`--hit-states` for sampler.hit_states; `--volume`\n\
             # for volume.spec, `--filter` for filter.name) overrides a key. Effects not asked for are\n\
             # not compiled into the kernels and not dispatched.\n",
        );
        // The values a choice takes, as its flag lists them.
        let flags = <SceneLayers as clap::Args>::augment_args(clap::Command::new("scene"));
        let values = |field: &str| -> Vec<String> {
            flags.get_arguments().find(|a| a.get_id() == field).map(|a| a.get_possible_values().iter().map(|v| v.get_name().to_string()).collect()).unwrap_or_default()
        };
        let mut section = "";
        for key in self.keys() {
            let (this, name) = key.name.split_once('.').unwrap_or(("", key.name));
            if this != section {
                text += &format!("\n[{this}]\n");
                section = this;
            }
            for line in key.doc.lines() {
                text += &format!("#{}\n", if line.is_empty() { String::new() } else { format!(" {}", line.trim()) });
            }
            let choices = values(key.field());
            if !choices.is_empty() && choices != ["true", "false"] {
                text += &format!("# One of: {}.\n", choices.join(", "));
            }
            match &key.toml {
                Some(value) => text += &format!("{name} = {value}\n"),
                None => text += &format!("# {name} = (no default: unset)\n"),
            }
        }
        text
    }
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
}
