//! Patina's EXR files as Bevy images: thickness maps and latitude-longitude environment maps.
//!
//! * [`read_thickness_map`] reads a texture-space thickness map as `patina age` or `patina maps`
//!   writes it (one float channel per layer, named after the layer's mineral, µm, row 0 at
//!   `v = 1`) into the `Rgba32Float` texture a [`crate::PatinaMaterial`] samples.
//! * [`read_environment_map`] reads a latitude-longitude HDRI in the convention of the
//!   reference tracer and Mitsuba 3 (`u = atan2(x, -z) / 2π`, `v = acos(y) / π`, row 0 at the
//!   zenith, +Y up) and resamples it into a cubemap for Bevy's `Skybox` and
//!   `GeneratedEnvironmentMapLight`, so that Bevy's sky and the tracer's agree in direction.
//!
//! Errors name the file and what is wrong with it (a missing channel lists the ones present).

use std::collections::HashMap;
use std::f32::consts::PI;
use std::fmt;
use std::path::{Path, PathBuf};

use bevy::asset::RenderAssetUsages;
use bevy::image::Image;
use bevy::math::Vec3;
use bevy::render::render_resource::{
    Extent3d, TextureDimension, TextureFormat, TextureViewDescriptor, TextureViewDimension,
};

use crate::thickness_image;

/// Why a map could not be read.
#[derive(Debug)]
pub enum MapError {
    /// The file could not be read as an EXR image.
    Read {
        /// The file.
        path: PathBuf,
        /// The EXR reader's message.
        message: String,
    },
    /// A channel the caller asked for is not in the file.
    MissingChannel {
        /// The file.
        path: PathBuf,
        /// The channel asked for.
        channel: String,
        /// The channels the file has.
        found: Vec<String>,
    },
    /// A thickness is negative, NaN or infinite, or a radiance NaN or infinite.
    BadValue {
        /// The file.
        path: PathBuf,
        /// The channel.
        channel: String,
        /// Column and row of the texel, row 0 at the top.
        texel: (usize, usize),
        /// The value.
        value: f32,
    },
    /// More layers were asked for than a thickness texel holds (4).
    TooManyLayers {
        /// How many were asked for.
        count: usize,
    },
}

impl fmt::Display for MapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MapError::Read { path, message } => {
                write!(f, "{}: cannot read as EXR: {message}", path.display())
            }
            MapError::MissingChannel {
                path,
                channel,
                found,
            } => write!(
                f,
                "{}: no channel `{channel}` (the file has: {})",
                path.display(),
                found.join(", ")
            ),
            MapError::BadValue {
                path,
                channel,
                texel: (x, y),
                value,
            } => write!(
                f,
                "{}: channel `{channel}` at texel ({x}, {y}) is {value} (a thickness must be \
                 finite and >= 0, a radiance finite)",
                path.display()
            ),
            MapError::TooManyLayers { count } => {
                write!(
                    f,
                    "{count} layers asked for; a thickness texel holds at most 4"
                )
            }
        }
    }
}

impl std::error::Error for MapError {}

/// An EXR's first layer: width, height and its channels by name, rows top first.
struct ExrChannels {
    path: PathBuf,
    width: usize,
    height: usize,
    channels: HashMap<String, Vec<f32>>,
}

impl ExrChannels {
    fn read(path: &Path) -> Result<Self, MapError> {
        let image =
            exr::prelude::read_first_flat_layer_from_file(path).map_err(|e| MapError::Read {
                path: path.to_owned(),
                message: e.to_string(),
            })?;
        let layer = image.layer_data;
        let channels = layer
            .channel_data
            .list
            .iter()
            .map(|c| (c.name.to_string(), c.sample_data.values_as_f32().collect()))
            .collect();
        Ok(ExrChannels {
            path: path.to_owned(),
            width: layer.size.width(),
            height: layer.size.height(),
            channels,
        })
    }

    /// The channel `name`, every value finite and, unless `negatives_allowed`, not negative.
    fn channel(&self, name: &str, negatives_allowed: bool) -> Result<&[f32], MapError> {
        let values = self.channels.get(name).ok_or_else(|| {
            let mut found: Vec<String> = self.channels.keys().cloned().collect();
            found.sort();
            MapError::MissingChannel {
                path: self.path.clone(),
                channel: name.to_owned(),
                found,
            }
        })?;
        let bad = |v: &f32| !(v.is_finite() && (negatives_allowed || *v >= 0.0));
        if let Some(i) = values.iter().position(bad) {
            return Err(MapError::BadValue {
                path: self.path.clone(),
                channel: name.to_owned(),
                texel: (i % self.width, i / self.width),
                value: values[i],
            });
        }
        Ok(values)
    }
}

/// Reads a thickness map (µm per layer, one EXR channel per layer named as `layers` lists
/// them, bottom first, e.g. `["cuprite", "brochantite"]`) into an `Rgba32Float` image for
/// [`crate::PatinaMaterial::thickness`].
///
/// ```no_run
/// let map = patina_bevy::read_thickness_map(
///     std::path::Path::new("out/statue/thickness_statue_20y.exr"),
///     &["cuprite", "brochantite"],
/// )?;
/// # Ok::<(), patina_bevy::MapError>(())
/// ```
pub fn read_thickness_map(path: &Path, layers: &[&str]) -> Result<Image, MapError> {
    if layers.len() > 4 {
        return Err(MapError::TooManyLayers {
            count: layers.len(),
        });
    }
    let exr = ExrChannels::read(path)?;
    let channels = layers
        .iter()
        .map(|name| exr.channel(name, false))
        .collect::<Result<Vec<_>, _>>()?;
    let texels: Vec<[f32; 4]> = (0..exr.width * exr.height)
        .map(|i| {
            let mut t = [0.0; 4];
            for (layer, values) in channels.iter().enumerate() {
                t[layer] = values[i];
            }
            patina_wgsl::thickness_texel(&t[..layers.len()])
        })
        .collect();
    Ok(thickness_image(
        exr.width as u32,
        exr.height as u32,
        &texels,
    ))
}

/// The world direction (+Y up, right-handed, Bevy's axes) of texel centre `(column, row)` of
/// cube face `face` (`+X, -X, +Y, -Y, +Z, -Z`, wgpu's order) of a `size × size` cubemap as
/// Bevy samples it. Bevy's shaders look a world direction `d` up at `(d.x, d.y, -d.z)` (its
/// cubemaps are left-handed), so the face's own direction has its `z` negated here.
#[must_use]
pub fn cube_texel_direction(face: usize, column: usize, row: usize, size: usize) -> Vec3 {
    let s = 2.0 * (column as f32 + 0.5) / size as f32 - 1.0;
    let t = 2.0 * (row as f32 + 0.5) / size as f32 - 1.0;
    // The cube-map convention of Vulkan, D3D and wgpu (major axis, then s and t on the face).
    let c = match face {
        0 => Vec3::new(1.0, -t, -s),
        1 => Vec3::new(-1.0, -t, s),
        2 => Vec3::new(s, 1.0, t),
        3 => Vec3::new(s, -1.0, -t),
        4 => Vec3::new(s, -t, 1.0),
        _ => Vec3::new(-s, -t, -1.0),
    };
    Vec3::new(c.x, c.y, -c.z).normalize()
}

/// `(u, v)` in `[0, 1)²` of world direction `d` in the latitude-longitude convention of the
/// reference tracer and Mitsuba 3: `u = atan2(x, -z) / 2π`, `v = acos(y) / π`.
#[must_use]
pub fn lat_long_uv(d: Vec3) -> (f32, f32) {
    let mut u = d.x.atan2(-d.z) * (0.5 / PI);
    if u < 0.0 {
        u += 1.0;
    }
    (u.min(1.0 - f32::EPSILON), d.y.clamp(-1.0, 1.0).acos() / PI)
}

/// Resamples a `width × height` latitude-longitude image (linear RGB, rows top first) into a
/// cubemap of `face_size²` texels per face (a power of two for Bevy's
/// `GeneratedEnvironmentMapLight`), bilinearly, wrapping in longitude.
///
/// # Panics
/// If `texels.len() != width * height` or a size is 0.
#[must_use]
pub fn cubemap_from_lat_long(
    width: usize,
    height: usize,
    texels: &[[f32; 3]],
    face_size: usize,
) -> Image {
    assert!(width > 0 && height > 0 && face_size > 0, "empty image");
    assert_eq!(texels.len(), width * height, "lat-long texel count");
    let at = |x: usize, y: usize| Vec3::from(texels[y * width + x]);
    let mut bytes = Vec::with_capacity(6 * face_size * face_size * 16);
    for face in 0..6 {
        for row in 0..face_size {
            for column in 0..face_size {
                let (u, v) = lat_long_uv(cube_texel_direction(face, column, row, face_size));
                // Texel centres at (i + 0.5) / n.
                let x = u * width as f32 - 0.5;
                let y = (v * height as f32 - 0.5).clamp(0.0, (height - 1) as f32);
                let (x0, y0) = (x.floor(), y.floor());
                let (fx, fy) = (x - x0, y - y0);
                let xa = (x0 as i64).rem_euclid(width as i64) as usize;
                let xb = (xa + 1) % width;
                let ya = y0 as usize;
                let yb = (ya + 1).min(height - 1);
                let c = at(xa, ya)
                    .lerp(at(xb, ya), fx)
                    .lerp(at(xa, yb).lerp(at(xb, yb), fx), fy);
                for value in [c.x, c.y, c.z, 1.0] {
                    bytes.extend_from_slice(&value.to_le_bytes());
                }
            }
        }
    }
    let mut image = Image::new(
        Extent3d {
            width: face_size as u32,
            height: face_size as u32,
            depth_or_array_layers: 6,
        },
        TextureDimension::D2,
        bytes,
        TextureFormat::Rgba32Float,
        RenderAssetUsages::RENDER_WORLD,
    );
    image.texture_view_descriptor = Some(TextureViewDescriptor {
        dimension: Some(TextureViewDimension::Cube),
        ..Default::default()
    });
    image
}

/// Reads a latitude-longitude HDRI (an EXR with `R`, `G`, `B`, as the reference tracer's
/// `type = "environment"` light takes it) into a cubemap of `face_size²` per face
/// ([`cubemap_from_lat_long`]). Values must be finite; slightly negative ones (the ringing
/// of an HDRI's resampling) count as 0, as in the tracer.
pub fn read_environment_map(path: &Path, face_size: usize) -> Result<Image, MapError> {
    let exr = ExrChannels::read(path)?;
    let (r, g, b) = (
        exr.channel("R", true)?,
        exr.channel("G", true)?,
        exr.channel("B", true)?,
    );
    let texels: Vec<[f32; 3]> = (0..exr.width * exr.height)
        .map(|i| [r[i].max(0.0), g[i].max(0.0), b[i].max(0.0)])
        .collect();
    Ok(cubemap_from_lat_long(
        exr.width, exr.height, &texels, face_size,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cube_faces_look_along_their_axes_as_bevy_samples_them() {
        // Face centres, as world directions: +X, -X, +Y, -Y, then Bevy's z flip turns the +Z
        // face toward world -Z and the -Z face toward world +Z.
        let want = [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, -Vec3::Z, Vec3::Z];
        for (face, w) in want.iter().enumerate() {
            // The four texels around the centre of an even-sized face average to its axis.
            let n = 8;
            let mean = (cube_texel_direction(face, 3, 3, n)
                + cube_texel_direction(face, 4, 3, n)
                + cube_texel_direction(face, 3, 4, n)
                + cube_texel_direction(face, 4, 4, n))
            .normalize();
            assert!(mean.dot(*w) > 0.9999, "face {face}: {mean}");
        }
        // Row 0 of a side face is its top: up in the world (the +Y face is above it).
        assert!(cube_texel_direction(0, 4, 0, 8).y > 0.5);
        assert!(cube_texel_direction(0, 4, 7, 8).y < -0.5);
    }

    #[test]
    fn lat_long_convention_is_the_tracers() {
        // -Z is u = 0, +X is u = 1/4, +Z is u = 1/2, -X is u = 3/4; +Y is v = 0.
        let close = |(u, v): (f32, f32), (a, b): (f32, f32)| {
            assert!(
                (u - a).abs() < 1e-6 && (v - b).abs() < 1e-6,
                "({u}, {v}) vs ({a}, {b})"
            )
        };
        close(lat_long_uv(-Vec3::Z), (0.0, 0.5));
        close(lat_long_uv(Vec3::X), (0.25, 0.5));
        close(lat_long_uv(Vec3::Z), (0.5, 0.5));
        close(lat_long_uv(-Vec3::X), (0.75, 0.5));
        assert!(lat_long_uv(Vec3::Y).1 < 1e-6);
    }

    #[test]
    fn a_bright_texel_lands_on_the_cube_face_of_its_direction() {
        // A 16 × 8 map, dark but for the texel toward world +X at the horizon (u = 1/4).
        let (w, h) = (16, 8);
        let mut texels = vec![[0.0f32; 3]; w * h];
        texels[3 * w + 4] = [1.0, 2.0, 3.0];
        texels[4 * w + 4] = [1.0, 2.0, 3.0];
        let image = cubemap_from_lat_long(w, h, &texels, 4);
        let data = image.data.as_ref().unwrap();
        let face_mean = |face: usize| -> f32 {
            let n = 4 * 4;
            (0..n)
                .map(|i| {
                    let o = (face * n + i) * 16;
                    f32::from_le_bytes(data[o..o + 4].try_into().unwrap())
                })
                .sum::<f32>()
                / n as f32
        };
        let means: Vec<f32> = (0..6).map(face_mean).collect();
        let brightest = (0..6)
            .max_by(|&a, &b| means[a].total_cmp(&means[b]))
            .unwrap();
        assert_eq!(brightest, 0, "face means {means:?}");
    }

    #[test]
    fn thickness_maps_name_the_file_and_the_missing_channel() {
        let dir = std::env::temp_dir().join(format!("patina-bevy-maps-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("thickness.exr");
        // A 2 × 1 map with a cuprite channel only.
        let cuprite = exr::prelude::AnyChannel::new(
            "cuprite",
            exr::prelude::FlatSamples::F32(vec![0.5, 1.5]),
        );
        let image = exr::prelude::Image::from_channels(
            (2, 1),
            exr::prelude::AnyChannels::sort(exr::prelude::SmallVec::from_vec(vec![cuprite])),
        );
        exr::prelude::WritableImage::write(&image)
            .to_file(&path)
            .unwrap();

        let map = read_thickness_map(&path, &["cuprite"]).unwrap();
        assert_eq!(map.texture_descriptor.size.width, 2);
        let data = map.data.as_ref().unwrap();
        assert_eq!(f32::from_le_bytes(data[16..20].try_into().unwrap()), 1.5);

        let e = read_thickness_map(&path, &["cuprite", "brochantite"]).unwrap_err();
        let message = e.to_string();
        assert!(
            message.contains("thickness.exr") && message.contains("`brochantite`"),
            "{message}"
        );
        assert!(message.contains("cuprite"), "{message}");
        assert!(read_thickness_map(&dir.join("none.exr"), &["cuprite"]).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }
}
