//! Embedding `patina-core`'s layered BSDF in a host renderer.
//!
//! The host owns the geometry, its shading frame and its random numbers; the BSDF works in a
//! local frame with the normal on +z. This example shows the four things a host does:
//!
//! 1. build a `LayeredMaterial` once per scene material (validates inputs, tabulates albedos);
//! 2. at each hit, instantiate the BSDF from the layer thicknesses there (`at`, cheap);
//! 3. move directions into the local frame and back (`to_local` / `to_world` below);
//! 4. next-event estimation with `eval` + `pdf`, and path continuation with `sample`,
//!    combined by multiple importance sampling (Veach's power heuristic).
//!
//! It estimates the light reflected towards a viewer by a copper surface as it ages, under a
//! sun (a small disk light) and a uniform sky, and prints it.
//!
//! `cargo run --example embed`

use glam::{Vec2, Vec3};
use patina::patina_core::bsdf::{LayeredBsdf, LayeredMaterial, SpecularCoupling};
use patina::patina_core::materials;

/// The host's shading frame: an orthonormal basis around the shading normal.
struct Frame {
    t: Vec3,
    b: Vec3,
    n: Vec3,
}

impl Frame {
    fn from_normal(n: Vec3) -> Frame {
        let n = n.normalize();
        // Any tangent works for an isotropic BSDF; hosts would use their mesh tangents.
        let helper = if n.x.abs() > 0.9 { Vec3::Y } else { Vec3::X };
        let t = helper.cross(n).normalize();
        Frame {
            t,
            b: n.cross(t),
            n,
        }
    }
    fn to_local(&self, w: Vec3) -> Vec3 {
        Vec3::new(w.dot(self.t), w.dot(self.b), w.dot(self.n))
    }
    fn to_world(&self, w: Vec3) -> Vec3 {
        self.t * w.x + self.b * w.y + self.n * w.z
    }
}

/// The host's random numbers: a counter-based hash of (seed, pixel, sample, dimension), so the
/// result does not depend on thread scheduling.
fn rand(seed: u64, pixel: u64, sample: u64, dim: u64) -> f32 {
    let mut z = seed
        ^ pixel.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ sample.wrapping_mul(0xD1B5_4A32_D192_ED03)
        ^ dim.wrapping_mul(0xA24B_AED4_963E_E407);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
}

/// A sun of angular radius 0.27° and a uniform white sky.
struct Sky {
    sun_dir: Vec3,
    sun_cos_max: f32,
    sun_radiance: Vec3,
    sky_radiance: Vec3,
}

impl Sky {
    fn radiance(&self, w: Vec3) -> Vec3 {
        if w.dot(self.sun_dir) >= self.sun_cos_max {
            self.sun_radiance + self.sky_radiance
        } else if w.y > 0.0 {
            self.sky_radiance
        } else {
            Vec3::ZERO // ground: black
        }
    }
    /// Uniform sampling of the sun's cone; returns direction and solid-angle pdf.
    fn sample_sun(&self, u: Vec2) -> (Vec3, f32) {
        let cos = 1.0 - u.x * (1.0 - self.sun_cos_max);
        let sin = (1.0 - cos * cos).max(0.0).sqrt();
        let phi = std::f32::consts::TAU * u.y;
        let f = Frame::from_normal(self.sun_dir);
        let w = f.to_world(Vec3::new(sin * phi.cos(), sin * phi.sin(), cos));
        (w, 1.0 / (std::f32::consts::TAU * (1.0 - self.sun_cos_max)))
    }
    fn sun_pdf(&self, w: Vec3) -> f32 {
        if w.dot(self.sun_dir) >= self.sun_cos_max {
            1.0 / (std::f32::consts::TAU * (1.0 - self.sun_cos_max))
        } else {
            0.0
        }
    }
}

fn power_heuristic(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    if a2 + b2 > 0.0 {
        a2 / (a2 + b2)
    } else {
        0.0
    }
}

/// Reflected radiance towards `to_eye` (world space) at a surface point with normal `normal`.
fn shade(
    bsdf: &LayeredBsdf<'_, Vec3>,
    normal: Vec3,
    to_eye: Vec3,
    sky: &Sky,
    pixel: u64,
    spp: u64,
) -> Vec3 {
    let frame = Frame::from_normal(normal);
    let wo = frame.to_local(to_eye);
    let mut sum = Vec3::ZERO;
    for s in 0..spp {
        // Next-event estimation: sample the sun, weight against BSDF sampling.
        let (wl, light_pdf) = sky.sample_sun(Vec2::new(rand(1, pixel, s, 0), rand(1, pixel, s, 1)));
        let wi = frame.to_local(wl);
        let f = bsdf.eval(wo, wi); // 0 below the horizon: no special case needed
        if f != Vec3::ZERO {
            let w = power_heuristic(light_pdf, bsdf.pdf(wo, wi));
            sum += f * wi.z * sky.radiance(wl) * (w / light_pdf);
        }
        // BSDF sampling: one uniform for the lobe, two for the direction.
        let u = Vec2::new(rand(1, pixel, s, 3), rand(1, pixel, s, 4));
        if let Some(bs) = bsdf.sample(wo, rand(1, pixel, s, 2), u) {
            let wl = frame.to_world(bs.wi);
            let w = power_heuristic(bs.pdf, sky.sun_pdf(wl));
            // `weight` is f cos / pdf already.
            sum += bs.weight * sky.radiance(wl) * w;
        }
    }
    sum / spp as f32
}

fn main() {
    // 1. Once per material.
    let material = LayeredMaterial::new(
        materials::copper().substrate(),
        &[
            materials::cuprite().layer(),
            materials::brochantite().layer(),
        ],
        SpecularCoupling::Physical,
    )
    .expect("presets are valid");

    let sky = Sky {
        sun_dir: Vec3::new(0.3, 0.8, 0.5).normalize(),
        sun_cos_max: 0.27f32.to_radians().cos(),
        sun_radiance: Vec3::splat(20_000.0),
        sky_radiance: Vec3::splat(1.0),
    };
    let normal = Vec3::new(0.0, 1.0, 0.2); // an upward, slightly tilted face of a statue
    let to_eye = Vec3::new(-0.2, 0.5, 1.0).normalize();

    println!("years  cuprite µm  brochantite µm   reflected radiance (linear RGB)");
    for (years, cuprite, green) in [
        (0, 0.0, 0.0),
        (1, 0.1, 0.0),
        (5, 0.8, 0.5),
        (20, 1.0, 6.0),
        (100, 1.5, 40.0),
    ] {
        // 2. At each hit: thickness from the host's maps, bottom layer first.
        let bsdf = material.at(&[cuprite, green]);
        let l = shade(&bsdf, normal, to_eye, &sky, years, 4096);
        assert!(l.is_finite());
        println!(
            "{years:>5}  {cuprite:>10}  {green:>14}   ({:.3}, {:.3}, {:.3})",
            l.x, l.y, l.z
        );
    }
}
