//! The shading-point streams' shared parts: a hash for per-point numbers, directions, the
//! thickness of a layer at a point, and the eight layered materials. Included by `varying.rs`
//! and `lanes.rs` with `#[path]`, so both time the same materials on the same kind of stream.

use glam::Vec3;
use patina_core::bsdf::{LayeredMaterial, SpecularCoupling, Substrate};
use patina_core::km::{Km, Optics};
use patina_core::materials;

/// A uniform number in `[0, 1)` from `(i, k)`: SplitMix64's finaliser over both.
pub fn hash01(i: usize, k: usize) -> f32 {
    let mut z = (i as u64) << 8 | k as u64;
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 40) as f32 / (1u64 << 24) as f32
}

/// A direction in the upper hemisphere from two uniform numbers (up to 85° from the normal).
pub fn direction(a: f32, b: f32) -> Vec3 {
    let theta = a * 85f32.to_radians();
    let phi = b * core::f32::consts::TAU;
    Vec3::new(
        theta.sin() * phi.cos(),
        theta.sin() * phi.sin(),
        theta.cos(),
    )
}

/// Thickness (µm) of layer `l` at point `i` of a material of `layers` layers: cuprite up to
/// 2 µm at the bottom, the layers above it up to 40 µm, a quarter of them absent.
pub fn thickness(i: usize, l: usize, layers: usize) -> f32 {
    let absent = hash01(i, 10 + l) < 0.25;
    let scale = if l == 0 { 2.0 } else { 40.0 };
    if l >= layers || absent {
        0.0
    } else {
        scale * hash01(i, 20 + l)
    }
}

/// The eight layered materials, and how many layers each has.
pub fn layered() -> (Vec<LayeredMaterial<Vec3>>, Vec<usize>) {
    let copper = materials::copper().substrate();
    let (cuprite, brochantite) = (
        materials::cuprite().layer(),
        materials::brochantite().layer(),
    );
    let mut out = Vec::new();
    for c in [
        SpecularCoupling::DorseyHanrahan,
        SpecularCoupling::Pharr,
        SpecularCoupling::RatioSquared,
        SpecularCoupling::Physical,
    ] {
        out.push(LayeredMaterial::new(copper, &[cuprite, brochantite], c));
    }
    let physical = SpecularCoupling::Physical;
    out.push(LayeredMaterial::new(
        copper,
        &[
            cuprite,
            materials::antlerite().layer(),
            brochantite,
            materials::black_crust().layer(),
        ],
        physical,
    ));
    out.push(LayeredMaterial::new(copper, &[cuprite], physical));
    out.push(LayeredMaterial::new(
        copper,
        &[cuprite, materials::atacamite().layer()],
        physical,
    ));
    out.push(LayeredMaterial::new(
        Substrate::diffuse([1.0, 1.0, 1.0]),
        &[brochantite],
        physical,
    ));
    let materials: Vec<_> = out.into_iter().map(Result::unwrap).collect();
    let layers = materials.iter().map(LayeredMaterial::layer_count).collect();
    (materials, layers)
}

/// Eight KM stacks of three layers with K and S from a hash, and their substrates.
pub fn km_stacks() -> (Vec<[Km<Vec3>; 3]>, Vec<Optics<Vec3>>) {
    let stacks = (0..8)
        .map(|m| {
            core::array::from_fn(|l| {
                let k = Vec3::new(
                    0.01 + 30.0 * hash01(m, 30 + l),
                    0.01 + 30.0 * hash01(m, 40 + l),
                    0.01 + 30.0 * hash01(m, 50 + l),
                );
                Km::new(k, Vec3::splat(0.1 + hash01(m, 60 + l))).unwrap()
            })
        })
        .collect();
    let substrates = (0..8)
        .map(|m| Optics::opaque(Vec3::splat(0.3 + 0.6 * hash01(m, 70))))
        .collect();
    (stacks, substrates)
}
