//! The subset of Wavefront OBJ that `assets/maria.obj` uses (`v`, `vt`, `vn`, triangles
//! `f a/b/c`), as a Bevy mesh. Shared by the statue example and the statue test
//! (`#[path]`-included); a Bevy app would load glTF instead.

use std::collections::HashMap;
use std::path::Path;

use bevy::asset::RenderAssetUsages;
use bevy::mesh::{Indices, Mesh, PrimitiveTopology};

/// Reads `path` into a mesh with positions, normals and UVs; corners with the same position,
/// UV and normal become one vertex. UV `v` is flipped: OBJ's runs up the image, Bevy's (and
/// the rows of Patina's texture-space maps) down. Errors name the file and line.
pub fn load_obj(path: &Path) -> Result<Mesh, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let (mut v, mut vt, mut vn) = (Vec::new(), Vec::new(), Vec::new());
    let (mut positions, mut normals, mut uvs, mut indices) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut corners: HashMap<[usize; 3], u32> = HashMap::new();
    for (number, line) in text.lines().enumerate() {
        let at = |what: &str| format!("{}:{}: {what}: `{line}`", path.display(), number + 1);
        let mut tokens = line.split_whitespace();
        let keyword = tokens.next();
        let floats =
            |tokens: std::str::SplitWhitespace<'_>, n: usize| -> Result<Vec<f32>, String> {
                let values: Vec<f32> = tokens
                    .map(|t| t.parse::<f32>().ok().filter(|x| x.is_finite()))
                    .collect::<Option<_>>()
                    .ok_or_else(|| at("not a finite number"))?;
                (values.len() >= n)
                    .then_some(values)
                    .ok_or_else(|| at("too few numbers"))
            };
        match keyword {
            Some("v") => v.push(floats(tokens, 3)?),
            Some("vt") => vt.push(floats(tokens, 2)?),
            Some("vn") => vn.push(floats(tokens, 3)?),
            Some("f") => {
                let face: Vec<&str> = tokens.collect();
                if face.len() != 3 {
                    return Err(at("only triangles are read"));
                }
                for corner in face {
                    let idx: Vec<usize> = corner
                        .split('/')
                        .map(|i| i.parse::<usize>().ok().filter(|&i| i > 0).map(|i| i - 1))
                        .collect::<Option<_>>()
                        .filter(|idx: &Vec<usize>| idx.len() == 3)
                        .ok_or_else(|| at("a corner must be v/vt/vn with 1-based indices"))?;
                    let key = [idx[0], idx[1], idx[2]];
                    let (Some(p), Some(t), Some(n)) =
                        (v.get(key[0]), vt.get(key[1]), vn.get(key[2]))
                    else {
                        return Err(at("an index refers to no earlier v, vt or vn"));
                    };
                    let next = positions.len() as u32;
                    let id = *corners.entry(key).or_insert_with(|| {
                        positions.push([p[0], p[1], p[2]]);
                        uvs.push([t[0], 1.0 - t[1]]);
                        normals.push([n[0], n[1], n[2]]);
                        next
                    });
                    indices.push(id);
                }
            }
            _ => {}
        }
    }
    if indices.is_empty() {
        return Err(format!("{}: no triangles", path.display()));
    }
    let mut mesh = Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::RENDER_WORLD,
    );
    mesh.insert_attribute(Mesh::ATTRIBUTE_POSITION, positions);
    mesh.insert_attribute(Mesh::ATTRIBUTE_NORMAL, normals);
    mesh.insert_attribute(Mesh::ATTRIBUTE_UV_0, uvs);
    mesh.insert_indices(Indices::U32(indices));
    Ok(mesh)
}
