//! The WGSL parses and validates with naga (wgpu's shader compiler) in every combination a host
//! may include, and the struct layout naga computes is the one the Rust packer writes.

use naga::valid::{Capabilities, ValidationFlags, Validator};
use patina_wgsl::{BINDINGS, BSDF, KM, LIBRARY, LOBES, MATERIAL_SIZE, TYPES};

fn validate(name: &str, src: &str) -> naga::Module {
    let module = naga::front::wgsl::parse_str(src)
        .unwrap_or_else(|e| panic!("{name}: parse error\n{}", e.emit_to_string(src)));
    Validator::new(ValidationFlags::all(), Capabilities::default())
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: validation error\n{}", e.emit_to_string(src)));
    module
}

const HOST_TABLE: &str = "
@group(2) @binding(5) var<storage, read> my_tables: array<f32>;
fn patina_table(i: u32) -> f32 { return my_tables[i]; }
";

const UNIFORM_HOST: &str = "
@group(1) @binding(0) var<uniform> mats: array<PatinaMaterial, 4>;
@group(1) @binding(1) var<uniform> tex: vec4<f32>;
@compute @workgroup_size(1)
fn uniform_entry() {
    let b = patina_at(mats[1], tex);
    let wo = vec3<f32>(0.0, 0.6, 0.8);
    let f = patina_eval(b, wo, vec3<f32>(0.0, -0.6, 0.8));
    let p = patina_pdf(b, wo, vec3<f32>(0.0, -0.6, 0.8));
    let s = patina_sample(b, wo, 0.5, vec2<f32>(0.25, 0.75));
    if f.x + p + s.pdf < 0.0 { return; }
}
";

#[test]
fn every_module_combination_validates() {
    validate("types", TYPES);
    validate("types+km", &[TYPES, KM].join("\n"));
    validate("types+lobes", &[TYPES, LOBES].join("\n"));
    validate("types+km+lobes", &[TYPES, KM, LOBES].join("\n"));
    validate("library+bindings", &[LIBRARY, BINDINGS].join("\n"));
    validate(
        "separate parts+bindings",
        &[TYPES, KM, LOBES, BSDF, BINDINGS].join("\n"),
    );
    validate("library+host table", &[LIBRARY, HOST_TABLE].join("\n"));
    // The material array in the uniform address space (stricter layout rules than storage).
    validate(
        "library+bindings+uniform entry point",
        &[LIBRARY, BINDINGS, UNIFORM_HOST].join("\n"),
    );
    validate(
        "test kernel",
        &[LIBRARY, BINDINGS, include_str!("shaders/compare.wgsl")].join("\n"),
    );
    validate(
        "example kernel",
        &[
            LIBRARY,
            BINDINGS,
            include_str!("../examples/shaders/spheres.wgsl"),
        ]
        .join("\n"),
    );
}

#[test]
fn bsdf_without_a_table_function_is_rejected() {
    // The library's one requirement on the host: naga must refuse it when it is missing.
    assert!(naga::front::wgsl::parse_str(LIBRARY).is_err());
}

fn member_offsets(module: &naga::Module, name: &str) -> (u32, Vec<(String, u32)>) {
    for (_, ty) in module.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                return (
                    *span,
                    members
                        .iter()
                        .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                        .collect(),
                );
            }
        }
    }
    panic!("struct {name} not found");
}

#[test]
fn layout_matches_the_packer() {
    let module = validate("types", TYPES);
    let (span, m) = member_offsets(&module, "PatinaMaterial");
    assert_eq!(span as usize, MATERIAL_SIZE);
    let want = [
        ("coupling", 0),
        ("layer_count", 4),
        ("substrate_kind", 8),
        ("table_base", 12),
        ("diffuse_albedo", 16),
        ("film_base", 28),
        ("layers", 32),
        ("metal", 480),
    ];
    assert_eq!(m, want.map(|(n, o)| (n.to_string(), o)).to_vec());
    let (span, l) = member_offsets(&module, "PatinaLayer");
    assert_eq!(span, 112);
    let want = [
        ("km_k", 0),
        ("d_quarter", 12),
        ("km_s", 16),
        ("shape_param", 28),
        ("shape_kind", 32),
        ("fresnel_kind", 36),
        ("fresnel_exposed", 40),
        ("fresnel_buried", 44),
        ("mean_exp", 48),
        ("mean_bur", 52),
        ("max_exp", 56),
        ("max_bur", 60),
        ("internal_k", 64),
        ("ior", 68),
        ("pad_a", 72),
        ("pad_b", 76),
        ("exit_max", 80),
    ];
    assert_eq!(l, want.map(|(n, o)| (n.to_string(), o)).to_vec());
    let (span, me) = member_offsets(&module, "PatinaMetal");
    assert_eq!(span, 80);
    let want = [
        ("exp_eps_re", 0),
        ("alpha", 12),
        ("exp_eps_im_sq", 16),
        ("film", 28),
        ("bur_eps_re", 32),
        ("pad_a", 44),
        ("bur_eps_im_sq", 48),
        ("pad_b", 60),
        ("mean_exp", 64),
        ("pad_c", 76),
    ];
    assert_eq!(me, want.map(|(n, o)| (n.to_string(), o)).to_vec());
}

#[test]
fn no_struct_member_ends_in_a_digit() {
    // naga's WGSL writer, which naga_oil runs on every module it imports, appends `_` to such
    // names, so an importing shader would no longer find them.
    let module = validate("library+bindings", &[LIBRARY, BINDINGS].join("\n"));
    for (_, ty) in module.types.iter() {
        if let naga::TypeInner::Struct { members, .. } = &ty.inner {
            for m in members {
                let name = m.name.as_deref().unwrap_or_default();
                assert!(
                    !name.ends_with(|c: char| c.is_ascii_digit()),
                    "{:?}.{name}",
                    ty.name
                );
            }
        }
    }
}

#[test]
fn the_readme_shader_snippet_validates() {
    // The README shows a host shader inside a Rust raw string; the doc test only builds the
    // string, so validate the WGSL in it here.
    let readme = include_str!("../../../README.md");
    let section = readme
        .split("### On the GPU")
        .nth(1)
        .expect("README has a GPU section");
    let start = section.find("r#\"").expect("raw string in the GPU section") + 3;
    let len = section[start..].find("\"#").expect("end of the raw string");
    let host = &section[start..start + len];
    assert!(host.contains("patina_at("));
    validate("README snippet", &[LIBRARY, BINDINGS, host].join("\n"));
}
