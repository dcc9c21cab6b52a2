//! EXR files of layer maps and geometry maps: one f32 channel per map, named.
//!
//! Layer maps: one channel per layer, named by its mineral (e.g. `cuprite`, `black_crust`,
//! `brochantite`). EXR stores channels sorted by name, so the bottom-first layer order is kept
//! in a text-vector attribute, [`LAYER_ORDER_ATTRIBUTE`]; files without it (written by other
//! tools) are read in the file's channel order. Geometry maps: channels `incline`,
//! `exposure`, `coverage` (1.0 covered, 0.0 not) and optionally `accessibility`.
//!
//! Pixel rows are stored top row first, as the maps are (the EXR data window's origin is the
//! top-left corner). Values are linear f32 (thickness in µm), losslessly compressed (ZIP).

use super::{write_atomically, IoError, IoErrorKind};
use crate::{GeomMaps, LayerMaps, Map, MapError};
use exr::prelude::read;
use exr::prelude::{
    AnyChannel, AnyChannels, AttributeValue, Encoding, FlatSamples, Image, Layer, LayerAttributes,
    ReadChannels, ReadLayers, SmallVec, Text, WritableImage,
};
use std::path::Path;
use std::string::{String, ToString};
use std::vec::Vec;

/// Name of the EXR layer attribute (a text vector) that holds the layer order, bottom first.
pub const LAYER_ORDER_ATTRIBUTE: &str = "patinaLayerOrder";

fn decode_error(path: &Path, e: exr::error::Error) -> IoError {
    match e {
        exr::error::Error::Io(io) if io.kind() != std::io::ErrorKind::UnexpectedEof => {
            IoError::new(path, IoErrorKind::Os(io))
        }
        other => IoError::new(path, IoErrorKind::Decode(other.to_string())),
    }
}

fn write_channels(
    path: &Path,
    width: usize,
    height: usize,
    channels: Vec<(String, Vec<f32>)>,
    order: Option<Vec<String>>,
) -> Result<(), IoError> {
    if width == 0 || height == 0 {
        return Err(IoError::format(
            path,
            "cannot write an empty (0-sized) map to EXR",
        ));
    }
    let list: Vec<AnyChannel<FlatSamples>> = channels
        .into_iter()
        .map(|(name, data)| AnyChannel::new(name.as_str(), FlatSamples::F32(data)))
        .collect();
    let mut attributes = LayerAttributes::named("patina");
    if let Some(order) = order {
        attributes.other.insert(
            Text::from(LAYER_ORDER_ATTRIBUTE),
            AttributeValue::TextVector(order.iter().map(|s| Text::from(s.as_str())).collect()),
        );
    }
    let layer = Layer::new(
        (width, height),
        attributes,
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(SmallVec::from_vec(list)),
    );
    let image = Image::from_layer(layer);
    write_atomically(path, |tmp| {
        image
            .write()
            .to_file(tmp)
            .map_err(|e| decode_error(path, e))
    })
}

type ReadLayer = exr::image::Layer<AnyChannels<FlatSamples>>;

fn read_first_layer(path: &Path) -> Result<ReadLayer, IoError> {
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .map_err(|e| decode_error(path, e))?;
    Ok(image.layer_data)
}

fn channel_values(path: &Path, layer: &ReadLayer, name: &str) -> Result<Option<Vec<f32>>, IoError> {
    let Some(ch) = layer
        .channel_data
        .list
        .iter()
        .find(|c| c.name.to_string() == name)
    else {
        return Ok(None);
    };
    let v: Vec<f32> = ch.sample_data.values_as_f32().collect();
    if v.len() != layer.size.width() * layer.size.height() {
        return Err(IoError::format(
            path,
            std::format!(
                "channel `{name}` is subsampled ({} values for {}x{}); not supported",
                v.len(),
                layer.size.width(),
                layer.size.height()
            ),
        ));
    }
    Ok(Some(v))
}

fn required(path: &Path, layer: &ReadLayer, name: &str) -> Result<Vec<f32>, IoError> {
    channel_values(path, layer, name)?
        .ok_or_else(|| IoError::new(path, IoErrorKind::MissingChannel(name.to_string())))
}

/// Writes `layers` to `path` as an EXR with one f32 channel per layer named `names[i]`
/// (bottom first), recording the order in [`LAYER_ORDER_ATTRIBUTE`].
///
/// `names` must have one distinct, non-empty name per layer.
pub fn write_layer_maps_exr(
    path: impl AsRef<Path>,
    layers: &LayerMaps,
    names: &[&str],
) -> Result<(), IoError> {
    let path = path.as_ref();
    if names.len() != layers.layer_count() {
        return Err(IoError::format(
            path,
            std::format!(
                "{} layer names given for {} layers",
                names.len(),
                layers.layer_count()
            ),
        ));
    }
    for (i, n) in names.iter().enumerate() {
        if n.is_empty() || names[..i].contains(n) {
            return Err(IoError::format(
                path,
                std::format!("layer name `{n}` (layer {i}) is empty or repeated"),
            ));
        }
    }
    let channels = names
        .iter()
        .enumerate()
        .map(|(l, n)| (n.to_string(), layers.layer_map(l).into_vec()))
        .collect();
    let order = names.iter().map(|s| s.to_string()).collect();
    write_channels(path, layers.width(), layers.height(), channels, Some(order))
}

/// Reads layer maps written by [`write_layer_maps_exr`] (or any single-part EXR of f32/f16
/// channels): the maps and their names, bottom first. Rejects NaN, infinite and negative
/// thickness, naming the channel and texel.
pub fn read_layer_maps_exr(path: impl AsRef<Path>) -> Result<(LayerMaps, Vec<String>), IoError> {
    let path = path.as_ref();
    let layer = read_first_layer(path)?;
    let (w, h) = (layer.size.width(), layer.size.height());
    let names: Vec<String> = match layer
        .attributes
        .other
        .get(&Text::from(LAYER_ORDER_ATTRIBUTE))
    {
        Some(AttributeValue::TextVector(v)) => v.iter().map(|t| t.to_string()).collect(),
        Some(_) => {
            return Err(IoError::format(
                path,
                std::format!("attribute `{LAYER_ORDER_ATTRIBUTE}` is not a text vector"),
            ))
        }
        None => layer
            .channel_data
            .list
            .iter()
            .map(|c| c.name.to_string())
            .collect(),
    };
    let mut out = LayerMaps::new(w, h, names.len());
    for (l, name) in names.iter().enumerate() {
        let v = required(path, &layer, name)?;
        let map = Map::from_vec(w, h, v).map_err(|e| IoError::invalid(path, e))?;
        out.set_layer(l, &map)
            .map_err(|e| IoError::invalid(path, rename_what(e, "layer thickness channel")))
            .map_err(|e| name_channel(e, name))?;
    }
    Ok((out, names))
}

/// Re-labels a map error's `what` (the validators name the map generically).
fn rename_what(e: MapError, what: &'static str) -> MapError {
    match e {
        MapError::NonFinite { x, y, value, .. } => MapError::NonFinite { what, x, y, value },
        MapError::OutOfRange {
            x,
            y,
            value,
            min,
            max,
            ..
        } => MapError::OutOfRange {
            what,
            x,
            y,
            value,
            min,
            max,
        },
        other => other,
    }
}

/// Wraps an invalid-content error with the channel name.
fn name_channel(e: IoError, channel: &str) -> IoError {
    match e.kind {
        IoErrorKind::Invalid(m) => IoError {
            path: e.path,
            kind: IoErrorKind::Format(std::format!("channel `{channel}`: {m}")),
        },
        _ => e,
    }
}

/// Writes geometry maps to `path` as an EXR with f32 channels `incline`, `exposure`,
/// `coverage` (1 / 0) and, if present, `accessibility`.
pub fn write_geom_maps_exr(path: impl AsRef<Path>, geom: &GeomMaps) -> Result<(), IoError> {
    let path = path.as_ref();
    let mut channels = std::vec![
        ("incline".to_string(), geom.incline.as_slice().to_vec()),
        ("exposure".to_string(), geom.exposure.as_slice().to_vec()),
        (
            "coverage".to_string(),
            geom.coverage
                .as_slice()
                .iter()
                .map(|&c| if c { 1.0 } else { 0.0 })
                .collect(),
        ),
    ];
    if let Some(a) = &geom.accessibility {
        channels.push(("accessibility".to_string(), a.as_slice().to_vec()));
    }
    write_channels(path, geom.width(), geom.height(), channels, None)
}

/// Reads geometry maps written by [`write_geom_maps_exr`], validating them as
/// [`GeomMaps::new`] does (errors name the file, channel and texel). `coverage` must hold
/// only 0 and 1.
pub fn read_geom_maps_exr(path: impl AsRef<Path>) -> Result<GeomMaps, IoError> {
    let path = path.as_ref();
    let layer = read_first_layer(path)?;
    let (w, h) = (layer.size.width(), layer.size.height());
    let map = |name: &str| -> Result<Map<f32>, IoError> {
        Map::from_vec(w, h, required(path, &layer, name)?).map_err(|e| IoError::invalid(path, e))
    };
    let incline = map("incline")?;
    let exposure = map("exposure")?;
    let cov = map("coverage")?;
    for (i, &c) in cov.as_slice().iter().enumerate() {
        if c != 0.0 && c != 1.0 {
            return Err(IoError::format(
                path,
                std::format!(
                    "channel `coverage`: texel ({}, {}) = {c}, must be 0 or 1",
                    i % w,
                    i / w
                ),
            ));
        }
    }
    let coverage = cov.map(|c| c == 1.0);
    let accessibility = match channel_values(path, &layer, "accessibility")? {
        Some(v) => Some(Map::from_vec(w, h, v).map_err(|e| IoError::invalid(path, e))?),
        None => None,
    };
    GeomMaps::new(incline, exposure, coverage, accessibility).map_err(|e| IoError::invalid(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::aging::Environment;
    use crate::io::test_dir;

    fn geom() -> GeomMaps {
        let inc = Map::from_fn(37, 21, |x, _| x as f32 / 36.0 * 2.0 - 1.0);
        let exp = Map::from_fn(37, 21, |_, y| y as f32 / 20.0);
        let cov = Map::from_fn(37, 21, |x, y| (x + y) % 7 != 0);
        let acc = Map::from_fn(37, 21, |x, y| (x * y) as f32 * 0.01);
        GeomMaps::new(inc, exp, cov, Some(acc)).unwrap()
    }

    #[test]
    fn layer_maps_round_trip_exactly_with_order() {
        let d = test_dir::fresh("exr-layers");
        let g = geom();
        let aged = Environment::Marine.age(25.0, &g, 3).unwrap();
        let p = d.join("layers.exr");
        write_layer_maps_exr(&p, &aged.layers, aged.names()).unwrap();
        let (back, names) = read_layer_maps_exr(&p).unwrap();
        // Order is bottom first, not EXR's alphabetical channel order.
        assert_eq!(names, ["cuprite", "black_crust", "atacamite"]);
        for l in 0..3 {
            assert_eq!(
                back.layer_map(l).map(f32::to_bits),
                aged.layers.layer_map(l).map(f32::to_bits)
            );
        }
        // Absent layers stay sparse after reading.
        assert!(back.allocated_tiles(2) <= aged.layers.allocated_tiles(2));
    }

    #[test]
    fn geom_maps_round_trip_exactly() {
        let d = test_dir::fresh("exr-geom");
        let g = geom();
        let p = d.join("geom.exr");
        write_geom_maps_exr(&p, &g).unwrap();
        assert_eq!(read_geom_maps_exr(&p).unwrap(), g);
        let mut g2 = g.clone();
        g2.accessibility = None;
        write_geom_maps_exr(&p, &g2).unwrap();
        assert_eq!(read_geom_maps_exr(&p).unwrap(), g2);
    }

    #[test]
    fn bad_files_give_clear_errors() {
        let d = test_dir::fresh("exr-bad");
        // Negative and NaN thickness in a foreign EXR written with the exr crate directly.
        let p = d.join("neg.exr");
        let mut v = std::vec![1.0f32; 16];
        v[6] = -2.0;
        write_channels(&p, 4, 4, std::vec![("cuprite".into(), v)], None).unwrap();
        let e = read_layer_maps_exr(&p).unwrap_err().to_string();
        assert!(
            e.contains("neg.exr")
                && e.contains("cuprite")
                && e.contains("(2, 1)")
                && e.contains("-2"),
            "{e}"
        );
        let p = d.join("nan.exr");
        let mut v = std::vec![1.0f32; 16];
        v[3] = f32::NAN;
        write_channels(&p, 4, 4, std::vec![("cuprite".into(), v)], None).unwrap();
        let e = read_layer_maps_exr(&p).unwrap_err().to_string();
        assert!(e.contains("nan.exr") && e.contains("not finite"), "{e}");
        // Geometry with incline out of range.
        let p = d.join("inc.exr");
        let chans = std::vec![
            ("incline".into(), std::vec![1.5f32; 4]),
            ("exposure".into(), std::vec![1.0f32; 4]),
            ("coverage".into(), std::vec![1.0f32; 4]),
        ];
        write_channels(&p, 2, 2, chans, None).unwrap();
        let e = read_geom_maps_exr(&p).unwrap_err().to_string();
        assert!(
            e.contains("inc.exr") && e.contains("incline") && e.contains("1.5"),
            "{e}"
        );
        // Missing channel.
        let p = d.join("missing.exr");
        write_channels(
            &p,
            2,
            2,
            std::vec![("incline".into(), std::vec![0.0f32; 4])],
            None,
        )
        .unwrap();
        let e = read_geom_maps_exr(&p).unwrap_err().to_string();
        assert!(e.contains("missing.exr") && e.contains("`exposure`"), "{e}");
        // Truncated file.
        let g = geom();
        let good = d.join("good.exr");
        write_geom_maps_exr(&good, &g).unwrap();
        let bytes = std::fs::read(&good).unwrap();
        let p = d.join("truncated.exr");
        std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
        let e = read_geom_maps_exr(&p).unwrap_err();
        assert!(matches!(e.kind, IoErrorKind::Decode(_)), "{e}");
        assert!(e.to_string().contains("truncated.exr"));
        // Foreign file (a PNG signature, then junk).
        let p = d.join("foreign.exr");
        std::fs::write(&p, b"\x89PNG\r\n\x1a\nnot an exr at all").unwrap();
        let e = read_layer_maps_exr(&p).unwrap_err();
        assert!(matches!(e.kind, IoErrorKind::Decode(_)), "{e}");
        // Missing file.
        let e = read_layer_maps_exr(d.join("nope.exr")).unwrap_err();
        assert!(matches!(e.kind, IoErrorKind::Os(_)) && e.to_string().contains("nope.exr"));
        // Wrong number of names on write.
        let lm = LayerMaps::new(4, 4, 2);
        assert!(write_layer_maps_exr(d.join("x.exr"), &lm, &["a"]).is_err());
        assert!(write_layer_maps_exr(d.join("x.exr"), &lm, &["a", "a"]).is_err());
    }
}
