// What the kernels and the host share, defined here once. build.rs writes every
// `#define NAME VALUE` of this file (an integer, or a product of earlier names) as
// `frameless::shaders::interface::NAME`, with the comment above it, so the host never
// restates a value; the structs have `#[repr(C)]` mirrors in `frameless::types`, whose sizes
// and offsets are asserted at compile time and held against the SPIR-V in the tests.
#ifndef INTERFACE_GLSL
#define INTERFACE_GLSL

// No node: a root's parent, a leaf's children, an inner node's leaf position.
#define NONE 0xFFFFFFFFu

// Leaf states of the hit test (thesis 3.3.2), ordered so that atomicMax moves undefined ->
// miss -> hit and never back.
#define LEAF_UNDEFINED 0u
#define LEAF_MISS 1u
#define LEAF_HIT 2u

// Bit 31 of a deep-buffer sample's meta word: the sample is valid.
#define SAMPLE_VALID 0x80000000u

// A pixel's claim word (deep_buffer.claim): which samples of the sampling kernel may write
// the pixel in this iteration, so that two samples landing on one pixel never interleave
// their colour, meta and distance writes. The word is the iteration's stamp (its low 28 bits)
// above the claims so far less one (4 bits); a sample that finds DEPTH claims of its
// iteration is not stored. NO_CLAIM (count bits 15, above any depth) is no claim at all; the
// host fills the buffer with it at the start, whenever the stamp wraps to 0 and after the
// counter is set, so a stamp never matches one 2^28 iterations old.
#define CLAIM_COUNT_BITS 4u
#define CLAIM_COUNT_MASK 0xFu
#define CLAIM_STAMP_MASK 0x0FFFFFFFu
#define NO_CLAIM 0xFFFFFFFFu

// pull_push: a stale sample whose x = stale_scale age^2 is at least this weighs 0 (its weight
// 1 / (1 + x^2) would be below 2^-24).
#define PULL_PUSH_STALE_CUTOFF 4096u

// A macro cell's word (`cell_empty`): its empty reach in the low CELL_STRIDE_SHIFT bits (0: may
// be visible), and above them, with adaptive steps, the log2 of the most steps one step from
// the cell may span (`MacroCells::strides`: 0 to MAX_STRIDE_LOG2).
#define CELL_STRIDE_SHIFT 28u
#define CELL_REACH_MASK 0x0FFFFFFFu
#define MAX_STRIDE_LOG2 3u

// Largest radius of the static Gaussian (7x7).
#define MAX_RADIUS 3u

// reproject: the most views a warp takes samples from (the largest `sampler.reproject_every`).
#define MAX_WARP_SPAN 8u

// sample, holes first (after reprojection): the most places of its tile a coherent sample
// looks at for a pixel with no valid sample.
#define HOLE_TRIES 8u

// sample, the strata order (`sampler.tile_order`): the rows of a band its tile's pixels are
// laid along.
#define STRATA_BAND 4u
// Sort-first: quads of one listed sample (sample.comp's `shared_list`, gather.comp).
#define SHARED_SAMPLE_QUADS 2u

// Kernel codes: the value of each choice a kernel takes as a specialization constant, written
// here once. The Rust enums of `frameless::settings` take them as their discriminants, so a
// code used twice within one choice fails the build.
// sample.comp's DISTRIBUTION (sampler.distribution).
#define DISTRIBUTION_RANDOM 0u
#define DISTRIBUTION_TILES 1u
#define DISTRIBUTION_COHERENT 2u
// sample.comp's JITTER_PATTERN (sampler.jitter_pattern).
#define JITTER_RANDOM 0u
#define JITTER_REGULAR 1u
// sample.comp's ORDER (sampler.tile_order; `auto` is resolved on the host and has no code).
#define ORDER_PERMUTED 0u
#define ORDER_STRATA 1u
// assess.comp's SCORE_MODE (sampler.score).
#define SCORE_VARIANCE 0u
#define SCORE_WEIGHTED 1u
#define SCORE_WEIGHTED_HIT 2u
// reconstruct.comp's WEIGHTING (filter.dayal_weighting).
#define WEIGHTING_EXP 0u
#define WEIGHTING_POW2_AGE 1u
#define WEIGHTING_POW2_DEPTH 2u
#define WEIGHTING_NEWEST_ONE 3u
#define WEIGHTING_EQUAL 4u
// reconstruct.comp's FILTER: each main filter (filter.name; gauss's pass is its columns), then
// the passes of their own that a filter adds (gauss's rows; pull_push's pull of the image, its
// pulls and pushes), which no main filter's code may take (asserted in `reconstruct`).
#define FILTER_RAW 0u
#define FILTER_GAUSS 1u
#define FILTER_ADAPTIVE_GAUSS 2u
#define FILTER_DAYAL 3u
#define FILTER_AGE 4u
#define FILTER_PULL_PUSH 5u
#define FILTER_GAUSS_ROWS 6u
#define FILTER_PULL_IMAGE 7u
#define FILTER_PULL 8u
#define FILTER_PUSH 9u
// reproject.comp's PASS.
#define REPROJECT_CLAIM 0u
#define REPROJECT_GATHER 1u

// Bindings of the volume group (volume_bindings.glsl), slots 0 to 9 of the kernels that march
// rays; their own bindings start here.
#define VOLUME_BINDINGS 10u

// Invocations per workgroup of the sampling kernel unless a variant is chosen.
#define DEFAULT_SAMPLE_GROUP 64u

// Bricked volumes (raycast.volume_memory = "bricks"): bricks of BRICK_EDGE^3 voxels, x
// fastest, brick b in atlas slot `brick_slots[b]`; a slot holds the packed-neighbour words of
// its voxels with a one-voxel apron on the far side in y and z (BRICK_EDGE x BRICK_APRON_EDGE
// x BRICK_APRON_EDGE words, x fastest), so that a trilinear sample never leaves its brick.
#define BRICK_EDGE 32u
#define BRICK_SHIFT 5u
#define BRICK_APRON_EDGE 33u
#define BRICK_WORDS (BRICK_EDGE * BRICK_APRON_EDGE * BRICK_APRON_EDGE)
// Streamed bricks (STREAMED: a volume larger than the device holds, `raycast::BrickStream`): a
// brick_slots entry with this bit set is a brick not resident; its low 16 bits hold the
// brick's mean raw value, which a sample takes until the brick arrives. Samples mark the
// bricks they read in `brick_marks`, one bit a brick: words [0, W) the bricks they needed and
// did not find, words [W, 2W) the resident ones they read, W = (bricks + 31) / 32.
#define BRICK_NOT_RESIDENT 0x80000000u
// The least score (before area weighting) of a leaf pending a brick, in quarters: the
// variance of the most varied tile (1/4 a channel, three channels).
#define PENDING_SCORE_QUARTERS 3u

// Entries of the transfer-function table (a uniform block of vec4: 16 KiB, the least
// maxUniformBufferRange a Vulkan device may have).
#define LUT_ENTRIES 1024u

// 32-bit words of a TreeNode (tree.glsl; the Rust mirror `types::TreeNode` asserts its size).
#define TREE_NODE_WORDS 8u

// Bins of the per-subgroup SIMD utilisation histogram (bin k holds [k/N, (k+1)/N)).
#define UTILISATION_BINS 20u

// Invocations per workgroup of the radix sort.
#define SORT_GROUP 128u
// Chunks of SORT_GROUP keys one workgroup of the radix sort owns.
#define SORT_CHUNKS 8u
// Keys one workgroup of the radix sort owns.
#define SORT_BLOCK (SORT_GROUP * SORT_CHUNKS)
// Invocations of the one workgroup of `allocate`, and the percent of an iteration's runs it
// spreads over the leaves evenly (the rest by score).
#define ALLOCATE_GROUP 64u
#define ALLOCATION_FLOOR_PERCENT 25u

// Invocations per workgroup of the counting sort of small inputs (sort_rank.comp).
#define SORT_RANK_GROUP 64u

// Overlay bits of the display kernel: tile outlines by hit state.
#define TILES_BY_STATE 1u
// Tile outlines by the rank of their score.
#define TILES_BY_SCORE 2u
// A heat map of the samples' ages.
#define AGE_HEAT 4u
// The patient axes (R, A, S) of a volume whose file states its orientation, drawn in a corner.
#define ANATOMY_AXES 8u

// The anatomy axes' colours (0xRRGGBB): right, anterior, superior.
#define AXIS_R_RGB 0xE8483Cu
// The anterior axis.
#define AXIS_A_RGB 0x3CC850u
// The superior axis.
#define AXIS_S_RGB 0x4C7CF0u
// Their letters, 5 x 6 bitmaps, bit (row * 5 + column), row 0 at the top, column 0 at the left.
#define GLYPH_R 0x2292BE2Fu
// The letter A.
#define GLYPH_A 0x231FC62Eu
// The letter S.
#define GLYPH_S 0x1F08383Eu

// Tile outline colours (0xRRGGBB) by hit state, in the viewer and in `frameless run --tiles`.
#define TILE_HIT_RGB 0x29C73Du
// A miss tile's outline.
#define TILE_MISS_RGB 0xC73329u
// An undefined tile's outline.
#define TILE_UNDEFINED_RGB 0x787878u

// A pixel's gradient estimate and the samples it came from (the `gradients` stage), read by
// Dayal's filter and the temporal tile score. g = (g_x, g_y, g_t, luminance).
struct PixelGradient {
    vec4 g;
    uvec4 history;
};

// How `reproject` warps a sample from the previous view into the current one, computed on
// the host from both views (`frameless::reproject::WarpParams::between`). A sample at image
// position p (pixels) of the previous view looks along dir = o + p.x a + p.y b (world, not
// normalized); at distance d the point it shows lies at delta + d dir / |dir| from the current
// eye, and lands at q.xy / q.z for q = c + (d / |dir|) (e0 + p.x e1 + p.y e2), in front of the
// eye where q.z > 0 (for a sample that met no matter, a direction: q = e0 + p.x e1 + p.y e2).
struct WarpParams {
    vec4 o;
    vec4 a;
    vec4 b;
    vec4 delta;
    vec4 c;
    vec4 e0;
    vec4 e1;
    vec4 e2;
    uvec4 image;   // x: width, y: height
};

// Invariants the `check` kernel verifies, in the order it reports them (the lowest code of
// any failure is the one named; each index is a leaf position unless said otherwise).
// The root is not a whole-image node without a parent (index 0).
#define CHECK_ROOT 1u
// A leaf position holds a node slot past the pool.
#define CHECK_LEAF_SLOT 2u
// A leaf position's node does not name that position back, or has children.
#define CHECK_LEAF_LINK 3u
// A leaf's bounds are empty or leave the image.
#define CHECK_BOUNDS 4u
// An inner node's children do not halve it or do not name it as parent (index: its slot).
#define CHECK_CHILD 5u
// A pixel's walk from the root does not end (a cycle; index: the pixel).
#define CHECK_CYCLE 6u
// A pixel's walk ends at a leaf the leaf array does not hold (index: the node slot).
#define CHECK_UNLISTED 7u
// A leaf is reached by another number of pixels than its area: a gap or an overlap.
#define CHECK_COVER 8u
// A leaf's area lies outside the size limits.
#define CHECK_AREA 9u
// A leaf's score is NaN or infinite.
#define CHECK_SCORE 10u
// Bits of a check failure word below the code: the index (clamped).
#define CHECK_INDEX_BITS 24u

#endif
