// patina-wgsl: the layered patina BSDF of patina-core, in WGSL.
// Part 1 of 4: constants and the material layout the host uploads.
//
// The `#define_import_path` / `#import` lines make each file a naga_oil module; patina-wgsl
// blanks them out of the plain-WGSL constants (LIBRARY and the per-part ones), which naga and
// wgpu read directly. Struct members never end in a digit: naga's WGSL writer, which naga_oil
// runs on every module it imports, appends `_` to such names, and importers would no longer
// find them.
#define_import_path patina::types
//
// Layout rules (WGSL host-shareable structs, identical in the storage and uniform address
// spaces): f32/u32 take 4 bytes, align 4; vec3<f32> takes 12 bytes but aligns to 16; vec4<f32>
// takes 16, aligns 16; a struct aligns to its largest member (16 here) and its size rounds up to
// that; array<T, N> has a stride of T's size rounded up to T's alignment. Every vec3 below is
// followed by one 4-byte scalar, so no implicit padding appears anywhere: the byte offsets in the
// comments are exact, and `MaterialBuffers::push` in the Rust crate writes them (a test checks
// them against naga's layout).
//
// Per-texel input: the layer thicknesses at a shading point, a vec4<f32> in µm, component i for
// layer i, bottom first (an Rgba32Float texture or a storage buffer of vec4<f32>).

const PATINA_MAX_LAYERS: u32 = 4u;
const PATINA_MAX_LOBES: u32 = 5u;
/// Entries of one albedo table (μ = i / 31).
const PATINA_TABLE_N: u32 = 32u;
/// f32 entries of one material's tables in the table buffer, from base = table_base:
///   base + 64 j, + 64 j + 32        layer j: E_exposed, E_buried
///   base + 256, + 288               the metal's channel-mean E_exposed, E_buried
///   base + 320 + 64 p, + 64 p + 32  exit tables X = E - G_t of layer j under top layer t > j,
///                                   exposed and buried, pair p = t (t - 1) / 2 + j
///   base + 704 + 32 j + 8 t + k     layer j's escape means for top t: k = 0..4 the cosine
///                                   means of [E_exp, E_bur, X_exp, X_bur], k = 4..8 the same
///                                   weighted by the top's E_exposed
///   base + 832, + 928               the metal's RGB E_exposed, E_buried (node i, channel c at
///                                   + 3 i + c, as all RGB tables)
///   base + 1024 + 192 t, + 96       the metal's RGB exit tables under top layer t, exp., bur.
///   base + 1792 + 24 t + 3 k + c    the metal's escape means (k as for layers), channel c
/// A material with a thin film (metal.film != 0) has PATINA_FILM_TABLE_SIZE more entries right
/// after these, from film_base = table_base + 1888; one without has none.
const PATINA_TABLES_PER_MATERIAL: u32 = 1888u;
const PATINA_T_LAYER_EXIT: u32 = 320u;
const PATINA_T_LAYER_MEANS: u32 = 704u;
const PATINA_T_METAL_RGB: u32 = 832u;
const PATINA_T_METAL_EXIT: u32 = 1024u;
const PATINA_T_METAL_MEANS: u32 = 1792u;

const PATINA_COUPLING_DORSEY_HANRAHAN: u32 = 0u;
const PATINA_COUPLING_PHARR: u32 = 1u;
const PATINA_COUPLING_RATIO_SQUARED: u32 = 2u;
const PATINA_COUPLING_PHYSICAL: u32 = 3u;

const PATINA_SHAPE_GGX: u32 = 0u;
const PATINA_SHAPE_PHONG: u32 = 1u;

const PATINA_FRESNEL_DIELECTRIC: u32 = 0u;
const PATINA_FRESNEL_SCHLICK: u32 = 1u;
const PATINA_FRESNEL_CONDUCTOR: u32 = 2u;

const PATINA_SUBSTRATE_DIFFUSE: u32 = 0u;
const PATINA_SUBSTRATE_CONDUCTOR: u32 = 1u;

/// The thin film's tint table (patina-core's optics::film_table), from film_base: thickness
/// node i (i * 5 nm, 0..=300 nm), cosine node j (j / 8), channel c at film_base + 27 i + 3 j + c.
const PATINA_FILM_THICKNESS_NODES: u32 = 61u;
const PATINA_FILM_COS_NODES: u32 = 9u;
const PATINA_FILM_STEP_NM: f32 = 5.0;
/// Coherence is 1 up to this thickness and falls to 0 at PATINA_FILM_MAX_NM.
const PATINA_FILM_FADE_START_NM: f32 = 150.0;
const PATINA_FILM_MAX_NM: f32 = 300.0;
const PATINA_FILM_TABLE_SIZE: u32 = 1647u;

const PATINA_PI: f32 = 3.14159265358979;
const PATINA_FRAC_1_PI: f32 = 0.318309886183791;
const PATINA_TAU: f32 = 6.28318530717959;
const PATINA_ALPHA_MIN: f32 = 1e-3;
const PATINA_F32_MIN_POSITIVE: f32 = 1.17549435e-38;
const PATINA_F32_MAX: f32 = 3.40282347e38;

/// One layer (112 bytes; array stride 112).
struct PatinaLayer {
    km_k: vec3<f32>,          // offset 0: Kubelka-Munk absorption per µm
    d_quarter: f32,           // 12: quarter-wave thickness λ / (4 n), µm
    km_s: vec3<f32>,          // 16: scattering per µm
    shape_param: f32,         // 28: GGX alpha or Phong exponent
    shape_kind: u32,          // 32: PATINA_SHAPE_*
    fresnel_kind: u32,        // 36: PATINA_FRESNEL_DIELECTRIC or _SCHLICK
    fresnel_exposed: f32,     // 40: relative index (dielectric) or f0 (Schlick) against air
    fresnel_buried: f32,      // 44: the same against the layer above
    mean_exp: f32,            // 48: cosine-weighted mean of E_exposed
    mean_bur: f32,            // 52
    max_exp: f32,             // 56: maximum of E_exposed
    max_bur: f32,             // 60
    internal_k: f32,          // 64: internal diffuse reflectance as the top interface (k2)
    ior: f32,                 // 68: index of refraction
    pad_a: f32,               // 72
    pad_b: f32,               // 76
    // 80: exit maxima: [t] -> (exposed, buried) at components (2 t, 2 t + 1) of the pair
    // exit_max[t / 2] (xy for even t, zw for odd t).
    exit_max: array<vec4<f32>, 2>,
}

/// A metal substrate (80 bytes). RGB in xyz; the scalar after each vec3 is alpha, the film
/// flag or padding. The Fresnel constants are those of the relative permittivity
/// ε = (η + iκ)²: Re ε = η² - κ² and (Im ε)² = 4 η² κ².
struct PatinaMetal {
    exp_eps_re: vec3<f32>,      // offset 0: η² - κ² against air
    alpha: f32,                 // 12: GGX roughness
    exp_eps_im_sq: vec3<f32>,   // 16: 4 η² κ² against air
    film: u32,                  // 28: 1 when the bottom layer is a thin film on the metal
                                //     (tint table at PatinaMaterial.film_base), else 0
    bur_eps_re: vec3<f32>,      // 32: against layer 0
    pad_a: f32,                 // 44
    bur_eps_im_sq: vec3<f32>,   // 48
    pad_b: f32,                 // 60
    mean_exp: vec3<f32>,        // 64: cosine-weighted mean albedo per channel
    pad_c: f32,                 // 76
}

/// A layered material (560 bytes; array stride 560).
struct PatinaMaterial {
    coupling: u32,              // offset 0: PATINA_COUPLING_*
    layer_count: u32,           // 4: 0..=4
    substrate_kind: u32,        // 8: PATINA_SUBSTRATE_*
    table_base: u32,            // 12: index (in f32s) of this material's tables in the table buffer
    diffuse_albedo: vec3<f32>,  // 16: diffuse substrate albedo
    film_base: u32,             // 28: index (in f32s) of the film tint table when metal.film != 0
    layers: array<PatinaLayer, 4>, // 32: bottom first
    metal: PatinaMetal,         // 480
}

/// Kubelka-Munk optics of a layer or stack: reflectance from above and below, transmittance.
struct PatinaOptics {
    r: vec3<f32>,
    r_below: vec3<f32>,
    t: vec3<f32>,
}
