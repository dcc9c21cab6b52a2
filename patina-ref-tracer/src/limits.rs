//! The limits every render and bake is held to, and the checks that name what broke them.
//!
//! They keep a mistyped number in a scene file from starting a job of days or an allocation of
//! terabytes: each check returns a message with the numbers, which the caller wraps in an
//! [`Error`](crate::Error) naming the field.

/// The most pixels a camera image (and so a screen-space map) may have: `2^28`, the bound on
/// texture-space map sizes too (16384 x 16384; a render of that size already needs several GB).
pub const MAX_PIXELS: u64 = 1 << 28;

/// The most samples per pixel, and exposure rays per texel: `2^24`. Beyond it `f32` cannot
/// count the samples exactly (stratum indices and averages lose their last units).
pub const MAX_SAMPLES: u32 = 1 << 24;

/// The most rays one render or bake may be estimated to trace: `2^36 ≈ 6.9e10`. The estimate is
/// pixels x spp x (max_depth + 1) path segments for a render (the longest paths; each segment
/// also traces up to one shadow ray per light), texels x exposure rays for a bake. A 2-core
/// machine traces a few million to a few tens of millions of rays per second, so the limit is
/// an hour or more of work; a mistyped `spp` must not silently start a job of days. Real scenes
/// stay far below it (the bundled statue: 480 x 640 x 64 spp x 9 = 1.8e8; a 3840 x 2160 image
/// at 256 spp and depth 8: 1.9e10).
pub const MAX_RAYS: u64 = 1 << 36;

/// The longest path a render may ask for, in scattering events: `1024`. Even at an albedo of
/// 0.99 a path keeps `0.99^1024 ≈ 3e-5` of its energy after that many bounces.
pub const MAX_DEPTH: u32 = 1024;

/// Ages against `patina_maps`' accepted range `[0, MAX_YEARS]`; the message names the age.
pub fn check_years(years: &[f32]) -> std::result::Result<(), String> {
    let max = patina_maps::aging::MAX_YEARS;
    match years.iter().find(|y| !(0.0..=max).contains(*y)) {
        None => Ok(()),
        Some(y) => Err(format!(
            "age {} is outside [0, {max}] years",
            crate::error::number(*y)
        )),
    }
}

/// `width x height` against [`MAX_PIXELS`]; the message names the size (`unit` is "pixels"
/// or "texels").
pub fn check_image_size(width: u64, height: u64, unit: &str) -> std::result::Result<(), String> {
    if width == 0 || height == 0 {
        return Err(format!("must be positive, got {width} x {height}"));
    }
    match width.checked_mul(height) {
        Some(n) if n <= MAX_PIXELS => Ok(()),
        _ => Err(format!(
            "{width} x {height} = {:.3e} {unit} is more than the limit of {MAX_PIXELS} (2^28, \
             e.g. 16384 x 16384)",
            width as f64 * height as f64
        )),
    }
}

/// A sample count against [`MAX_SAMPLES`].
pub fn check_sample_count(n: u32) -> std::result::Result<(), String> {
    if n == 0 {
        Err("must be at least 1, got 0".into())
    } else if n > MAX_SAMPLES {
        Err(format!(
            "{n} is more than the limit of {MAX_SAMPLES} (2^24) per pixel or texel"
        ))
    } else {
        Ok(())
    }
}
