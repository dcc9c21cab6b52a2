//! The exported glTF material rendered by the tracer, beside the layered BSDF it was fitted to.
//!
//! [`GltfTexture`] decodes an exported material's PNGs the way a viewer does (base colour
//! sRGB to linear, roughness from green, metallic from blue, `KHR_materials_specular`'s
//! specular colour sRGB to linear times its factor, `KHR_materials_ior`'s index, bilinear
//! filtering) and evaluates the glTF BRDF with both extensions (`patina_gltf::brdf`) at a hit's
//! texture coordinates. [`render_direct`] renders
//! one bounce of the scene's lights with either material: each delta light by next-event
//! estimation with a shadow ray, the constant sky by cosine-weighted rays with occlusion. Both
//! materials see the same rays and random numbers, so the difference of two renders is the
//! difference of the materials, not noise, and not interreflection (which a viewer's
//! rasteriser would not compute either).

use glam::{Vec2, Vec3};
use patina_gltf::GltfMaterial;
use rayon::prelude::*;

use patina_ref_tracer::camera::Camera;
use patina_ref_tracer::error::{Error, Result};
use patina_ref_tracer::geometry::{Hit, World};
use patina_ref_tracer::render::integrator::Frame;
use patina_ref_tracer::render::{Light, SurfaceMaterial};
use patina_ref_tracer::rng::SampleRng;

/// One glTF metallic-roughness material per texel, decoded from its textures.
#[derive(Clone, Debug)]
pub struct GltfTexture {
    width: usize,
    height: usize,
    texels: Vec<GltfMaterial>,
}

fn decode(png: &[u8], what: &str) -> Result<image::RgbImage> {
    image::load_from_memory_with_format(png, image::ImageFormat::Png)
        .map(|i| i.to_rgb8())
        .map_err(|e| Error::invalid("texture", format!("{what}: {e}")))
}

impl GltfTexture {
    /// From a `baseColorTexture` PNG (sRGB) and a `metallicRoughnessTexture` PNG (linear,
    /// roughness green, metallic blue) of the same size.
    pub fn from_pngs(base_color: &[u8], metallic_roughness: &[u8]) -> Result<Self> {
        let base = decode(base_color, "baseColorTexture")?;
        let mr = decode(metallic_roughness, "metallicRoughnessTexture")?;
        if base.dimensions() != mr.dimensions() {
            return Err(Error::invalid(
                "texture",
                format!(
                    "baseColorTexture is {:?}, metallicRoughnessTexture {:?}",
                    base.dimensions(),
                    mr.dimensions()
                ),
            ));
        }
        let texels = base
            .pixels()
            .zip(mr.pixels())
            .map(|(b, m)| {
                GltfMaterial::core(
                    b.0.map(patina_gltf::srgb8_to_linear),
                    f32::from(m.0[2]) / 255.0,
                    f32::from(m.0[1]) / 255.0,
                )
            })
            .collect();
        Ok(GltfTexture {
            width: base.width() as usize,
            height: base.height() as usize,
            texels,
        })
    }

    /// Adds the `KHR_materials_ior` and `KHR_materials_specular` parameters: `ior`,
    /// `specularFactor` (`specular`), `specularColorFactor` (`specular_color_factor`) and a
    /// `specularColorTexture` PNG (sRGB, the size of the other textures) or `None`.
    ///
    /// # Errors
    /// An undecodable PNG, a size that differs from the base colour's, or an `ior` that is
    /// neither 0 nor at least 1.
    pub fn with_specular(
        mut self,
        ior: f32,
        specular: f32,
        specular_color_factor: [f32; 3],
        specular_color: Option<&[u8]>,
    ) -> Result<Self> {
        if !(ior == 0.0 || (ior.is_finite() && ior >= 1.0)) {
            return Err(Error::invalid(
                "KHR_materials_ior.ior",
                format!("{ior} (must be 0 or at least 1)"),
            ));
        }
        let colours: Option<Vec<[f32; 3]>> = match specular_color {
            Some(png) => {
                let img = decode(png, "specularColorTexture")?;
                if (img.width() as usize, img.height() as usize) != (self.width, self.height) {
                    return Err(Error::invalid(
                        "texture",
                        format!(
                            "specularColorTexture is {:?}, baseColorTexture {:?}",
                            img.dimensions(),
                            (self.width, self.height)
                        ),
                    ));
                }
                Some(
                    img.pixels()
                        .map(|p| p.0.map(patina_gltf::srgb8_to_linear))
                        .collect(),
                )
            }
            None => None,
        };
        for (i, t) in self.texels.iter_mut().enumerate() {
            t.ior = ior;
            t.specular = specular;
            let tex = colours.as_ref().map_or([1.0; 3], |c| c[i]);
            t.specular_color = [0, 1, 2].map(|c| specular_color_factor[c] * tex[c]);
        }
        Ok(self)
    }

    /// The material at OBJ-convention texture coordinates (v up), bilinearly filtered with
    /// clamped edges.
    #[must_use]
    pub fn at_uv(&self, uv: Vec2) -> GltfMaterial {
        let x = uv.x * self.width as f32 - 0.5;
        let y = (1.0 - uv.y) * self.height as f32 - 0.5;
        let axis = |p: f32, n: usize| {
            let p = p.clamp(0.0, (n - 1) as f32);
            let i = (p.floor() as usize).min(n.saturating_sub(2));
            (i, (i + 1).min(n - 1), p - i as f32)
        };
        let (x0, x1, tx) = axis(x, self.width);
        let (y0, y1, ty) = axis(y, self.height);
        let t = |x: usize, y: usize| &self.texels[y * self.width + x];
        let mut out = GltfMaterial {
            base_color: [0.0; 3],
            metallic: 0.0,
            roughness: 0.0,
            ior: 0.0,
            specular: 0.0,
            specular_color: [0.0; 3],
        };
        for (m, w) in [
            (t(x0, y0), (1.0 - tx) * (1.0 - ty)),
            (t(x1, y0), tx * (1.0 - ty)),
            (t(x0, y1), (1.0 - tx) * ty),
            (t(x1, y1), tx * ty),
        ] {
            for c in 0..3 {
                out.base_color[c] += w * m.base_color[c];
                out.specular_color[c] += w * m.specular_color[c];
            }
            out.metallic += w * m.metallic;
            out.roughness += w * m.roughness;
            out.specular += w * m.specular;
        }
        // One index per material: the weights' rounding must not move it (ior = 0 is a
        // special value, not a limit).
        out.ior = self.texels[y0 * self.width + x0].ior;
        out
    }
}

/// Which material each object is rendered with.
#[derive(Clone, Copy)]
pub enum Shading<'a> {
    /// The layered BSDF of every object.
    Layered(&'a [SurfaceMaterial]),
    /// The glTF textures for the listed objects `(object index, texture)`, the layered BSDF for
    /// the rest.
    Gltf(&'a [SurfaceMaterial], &'a [(usize, GltfTexture)]),
}

/// A one-bounce render: per pixel (row-major) the radiance and the object seen (`None` for
/// the sky). Point and directional lights are sampled with shadow rays; constant skies (and
/// `.ray` ambient terms) by `sky_rays` cosine-weighted rays per pixel; random numbers are keyed
/// by (`seed`, pixel, ray), so the result is bit-identical for any thread count.
///
/// # Errors
/// An environment-map light: a viewer's image-based lighting is not what this comparison
/// renderer models, and leaving it out would be silently wrong.
pub fn render_direct(
    world: &World,
    camera: &Camera,
    lights: &[Light],
    shading: Shading<'_>,
    sky_rays: u32,
    seed: u64,
) -> Result<Vec<(Vec3, Option<u32>)>> {
    if lights.iter().any(|l| matches!(l, Light::Environment(_))) {
        return Err(Error::invalid(
            "lights",
            "the glTF comparison render takes point, directional and constant-sky lights, \
             not environment maps",
        ));
    }
    let sky: Vec3 = lights.iter().map(Light::constant_radiance).sum();
    let (w, h) = (camera.width(), camera.height());
    Ok((0..w * h)
        .into_par_iter()
        .with_min_len(64)
        .map(|p| {
            let ray = camera.pixel_ray(p % w, p / w);
            let Some(hit) = world.intersect(&ray, f32::INFINITY) else {
                return (sky, None);
            };
            let l = shade(
                world,
                lights,
                sky,
                shading,
                &hit,
                -ray.direction,
                sky_rays,
                seed,
                p,
            );
            (l, Some(hit.object))
        })
        .collect())
}

#[allow(clippy::too_many_arguments)]
fn shade(
    world: &World,
    lights: &[Light],
    sky: Vec3,
    shading: Shading<'_>,
    hit: &Hit,
    to_eye: Vec3,
    sky_rays: u32,
    seed: u64,
    pixel: u32,
) -> Vec3 {
    let n = hit.facing_shading_normal();
    let ng = hit.facing_geometric_normal();
    let frame = Frame::from_normal(n);
    let wo = frame.to_local(to_eye);
    let object = hit.object as usize;
    let (surfaces, gltf) = match shading {
        Shading::Layered(s) => (s, None),
        Shading::Gltf(s, t) => (s, t.iter().find(|(o, _)| *o == object).map(|(_, t)| t)),
    };
    let gltf_material = gltf.map(|t| t.at_uv(hit.uv));
    let layered = surfaces[object].bsdf_at(hit);
    let eval = |wi: Vec3| match &gltf_material {
        Some(m) => m.eval(wo, wi),
        None => layered.eval(wo, wi),
    };
    let mut l = Vec3::ZERO;
    for light in lights {
        let Some(ls) = light.sample(hit.position) else {
            continue;
        };
        let wi = frame.to_local(ls.wi);
        if ng.dot(ls.wi) <= 0.0 || wi.z <= 0.0 {
            continue;
        }
        let t_max = match light {
            Light::Point { .. } => ls.distance * (1.0 - 1e-4),
            // Only point and directional lights return a sample.
            _ => f32::INFINITY,
        };
        if !world.is_occluded(&hit.spawn_ray(ls.wi), t_max) {
            l += eval(wi) * wi.z * ls.irradiance;
        }
    }
    if sky.max_element() > 0.0 && sky_rays > 0 {
        let mut sum = Vec3::ZERO;
        for k in 0..sky_rays {
            let mut rng = SampleRng::new(seed, u64::from(pixel), u64::from(k));
            let wi = patina_core::bsdf::sampling::cosine_hemisphere(rng.next_2d().into());
            let dir = frame.to_world(wi);
            if wi.z <= 0.0 || ng.dot(dir) <= 0.0 {
                continue;
            }
            if !world.is_occluded(&hit.spawn_ray(dir), f32::INFINITY) {
                // f cos / (cos / π): the cosine-weighted estimator.
                sum += eval(wi) * core::f32::consts::PI;
            }
        }
        l += sum * sky / sky_rays as f32;
    }
    l
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png(w: u32, h: u32, rgb: &[[u8; 3]]) -> Vec<u8> {
        let img = image::RgbImage::from_fn(w, h, |x, y| image::Rgb(rgb[(y * w + x) as usize]));
        let mut out = std::io::Cursor::new(Vec::new());
        img.write_to(&mut out, image::ImageFormat::Png).unwrap();
        out.into_inner()
    }

    /// IEC 61966-2-1's decoding, in f64.
    fn srgb(v: u8) -> f64 {
        let s = f64::from(v) / 255.0;
        if s <= 0.040_45 {
            s / 12.92
        } else {
            ((s + 0.055) / 1.055).powf(2.4)
        }
    }

    /// The glTF BRDF with `KHR_materials_ior` and `KHR_materials_specular` written out in f64
    /// from the Khronos texts (Appendix B's microfacet terms, the extensions' `dielectric_f0 =
    /// min(((ior - 1) / (ior + 1))² specularColor, 1) specular`, `dielectric_f90 = specular`,
    /// diffuse weighted by `1 - max_value(F)`).
    #[allow(clippy::too_many_arguments)]
    fn spec_brdf(
        c: [f64; 3],
        metallic: f64,
        roughness: f64,
        ior: f64,
        specular: f64,
        specular_color: [f64; 3],
        wo: glam::DVec3,
        wi: glam::DVec3,
    ) -> [f64; 3] {
        let h = (wo + wi).normalize();
        let a2 = roughness.powi(4);
        let d = a2 / (std::f64::consts::PI * (h.z * h.z * (a2 - 1.0) + 1.0).powi(2));
        let v = 0.5
            / (wi.z * (wo.z * wo.z * (1.0 - a2) + a2).sqrt()
                + wo.z * (wi.z * wi.z * (1.0 - a2) + a2).sqrt());
        let s = (1.0 - wo.dot(h).abs()).powi(5);
        let f0_ior = ((ior - 1.0) / (ior + 1.0)).powi(2);
        let fr = specular_color.map(|sc| {
            let f0 = (f0_ior * sc).min(1.0) * specular;
            f0 + (specular - f0) * s
        });
        let fmax = fr[0].max(fr[1]).max(fr[2]);
        [0, 1, 2].map(|k| {
            let dielectric = fr[k] * v * d + (1.0 - fmax) * c[k] / std::f64::consts::PI;
            let metal = (c[k] + (1.0 - c[k]) * s) * v * d;
            (1.0 - metallic) * dielectric + metallic * metal
        })
    }

    #[test]
    fn decodes_the_extensions_and_evaluates_the_khronos_brdf() {
        let base = [
            [200, 120, 60],
            [90, 60, 40],
            [10, 200, 150],
            [255, 255, 255],
        ];
        let mr = [[0, 115, 0], [0, 80, 40], [0, 200, 255], [0, 150, 128]];
        let spec = [[255, 255, 255], [180, 180, 180], [40, 90, 200], [0, 0, 0]];
        let (ior, specular, factor) = (2.047, 0.9, [1.0, 0.8, 1.3]);
        let tex = GltfTexture::from_pngs(&png(2, 2, &base), &png(2, 2, &mr))
            .unwrap()
            .with_specular(ior, specular, factor, Some(&png(2, 2, &spec)))
            .unwrap();
        let wo = Vec3::new(0.3, 0.1, 0.9).normalize();
        let wi = Vec3::new(-0.5, 0.2, 0.6).normalize();
        for i in 0..4 {
            let (x, y) = (i % 2, i / 2);
            // Texel centres, OBJ convention (v up).
            let uv = Vec2::new((x as f32 + 0.5) / 2.0, 1.0 - (y as f32 + 0.5) / 2.0);
            let got = tex.at_uv(uv).eval(wo, wi);
            let want = spec_brdf(
                base[i].map(srgb),
                f64::from(mr[i][2]) / 255.0,
                (f64::from(mr[i][1]) / 255.0).max(f64::from(patina_gltf::brdf::ROUGHNESS_MIN)),
                f64::from(ior),
                f64::from(specular),
                [0, 1, 2].map(|c| f64::from(factor[c]) * srgb(spec[i][c])),
                wo.as_dvec3(),
                wi.as_dvec3(),
            );
            for c in 0..3 {
                let rel = (f64::from(got[c]) - want[c]).abs() / want[c];
                assert!(
                    rel < 1e-4,
                    "texel {i} channel {c}: {} vs {}",
                    got[c],
                    want[c]
                );
            }
        }
    }

    #[test]
    fn bad_extension_values_are_errors() {
        let one = png(1, 1, &[[100, 100, 100]]);
        let tex = GltfTexture::from_pngs(&one, &one).unwrap();
        for ior in [0.5, -1.0, f32::NAN, f32::INFINITY] {
            let e = tex
                .clone()
                .with_specular(ior, 1.0, [1.0; 3], None)
                .unwrap_err()
                .to_string();
            assert!(e.contains("ior"), "{e}");
        }
        let two = png(2, 1, &[[1, 2, 3], [4, 5, 6]]);
        let e = tex
            .with_specular(1.5, 1.0, [1.0; 3], Some(&two))
            .unwrap_err()
            .to_string();
        assert!(e.contains("specularColorTexture"), "{e}");
    }
}
