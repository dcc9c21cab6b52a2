//! patina-wgsl's modules compose with naga_oil (Bevy's shader composer, on the same naga as
//! wgpu): a host shader that imports `patina::bsdf` composes, validates, and on the Vulkan
//! device gives what the same host code gives on the plain `LIBRARY` route.

use patina_wgpu_harness as gpu;

use glam::Vec3;
use naga::valid::{Capabilities, ValidationFlags, Validator};
use naga_oil::compose::{
    ComposableModuleDescriptor, Composer, NagaModuleDescriptor, ShaderLanguage, ShaderType,
};
use patina_core::bsdf::{LayeredMaterial, SpecularCoupling};
use patina_core::materials::{self, copper_under, Mineral};
use patina_wgsl::{MaterialBuffers, BINDINGS, LIBRARY, MODULES};

/// The host's imports under naga_oil; on the plain route the same items come from `LIBRARY`.
const IMPORTS: &str = "
#import patina::types::PatinaMaterial
#import patina::bsdf::{patina_at, patina_eval, patina_pdf, patina_sample}
";

/// A host kernel: per case, eval, pdf and sample of a material at a thickness.
const HOST: &str = "
struct Case {
    thickness: vec4<f32>,
    wo: vec3<f32>,
    material: u32,
    wi: vec3<f32>,
    u_lobe: f32,
}

@group(0) @binding(1) var<storage, read> materials: array<PatinaMaterial>;
@group(0) @binding(2) var<storage, read> cases: array<Case>;
@group(0) @binding(3) var<storage, read_write> outs: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= arrayLength(&cases) {
        return;
    }
    let c = cases[i];
    let b = patina_at(materials[c.material], c.thickness);
    let s = patina_sample(b, c.wo, c.u_lobe, vec2<f32>(0.3, 0.7));
    outs[2u * i] = vec4<f32>(patina_eval(b, c.wo, c.wi), patina_pdf(b, c.wo, c.wi));
    outs[2u * i + 1u] = vec4<f32>(s.f, s.pdf);
}
";

/// A composer holding patina's modules, with `bindings` in place of the default
/// `patina::bindings` when given.
fn composer(bindings: Option<&str>) -> Composer {
    let mut composer = Composer::default();
    for m in MODULES {
        let source = match (m.import_path, bindings) {
            ("patina::bindings", Some(b)) => b,
            _ => m.source,
        };
        let added = composer
            .add_composable_module(ComposableModuleDescriptor {
                source,
                file_path: m.file_path,
                language: ShaderLanguage::Wgsl,
                ..Default::default()
            })
            .map(|_| ());
        if let Err(e) = added {
            panic!(
                "{}: not composable\n{}",
                m.import_path,
                e.emit_to_string(&composer)
            );
        }
    }
    composer
}

fn compose(composer: &mut Composer, source: &str) -> naga::Module {
    let module = composer
        .make_naga_module(NagaModuleDescriptor {
            source,
            file_path: "host.wgsl",
            shader_type: ShaderType::Wgsl,
            ..Default::default()
        })
        .unwrap_or_else(|e| panic!("host shader: {}", e.emit_to_string(composer)));
    Validator::new(ValidationFlags::all(), Capabilities::default())
        .validate(&module)
        .unwrap_or_else(|e| panic!("composed module invalid: {e:?}"));
    module
}

/// The composed module as WGSL, for wgpu (its WGSL route is the one the harness enables).
fn to_wgsl(module: &naga::Module) -> String {
    let info = Validator::new(ValidationFlags::all(), Capabilities::default())
        .validate(module)
        .expect("validated above");
    naga::back::wgsl::write_string(module, &info, naga::back::wgsl::WriterFlags::empty())
        .expect("naga writes WGSL of a valid module")
}

#[test]
fn a_host_importing_patina_bsdf_composes_and_validates() {
    let module = compose(&mut composer(None), &format!("{IMPORTS}{HOST}"));
    assert!(module.entry_points.iter().any(|e| e.name == "main"));
    // The composed material keeps the packer's layout (560 bytes, the film fields where
    // types.wgsl puts them).
    let material = module
        .types
        .iter()
        .find_map(|(_, ty)| match &ty.inner {
            naga::TypeInner::Struct { members, span }
                if members
                    .iter()
                    .any(|m| m.name.as_deref() == Some("film_base")) =>
            {
                Some((*span, members.clone()))
            }
            _ => None,
        })
        .expect("PatinaMaterial in the composed module");
    assert_eq!(material.0 as usize, patina_wgsl::MATERIAL_SIZE);
    let offset = |name: &str| {
        material
            .1
            .iter()
            .find(|m| m.name.as_deref() == Some(name))
            .map(|m| m.offset)
    };
    assert_eq!(
        (offset("table_base"), offset("film_base"), offset("metal")),
        (Some(12), Some(28), Some(480))
    );
    // The default table binding came in with patina::bindings.
    let binding = module
        .global_variables
        .iter()
        .find_map(|(_, g)| g.binding)
        .map(|b| (b.group, b.binding));
    assert_eq!(binding, Some((0, 0)));
}

#[test]
fn a_host_can_bring_its_own_table_binding() {
    // Bevy puts materials in a bind group of its own: the host registers its own
    // `patina::bindings` with the one function the BSDF needs.
    let own = "
#define_import_path patina::bindings
@group(3) @binding(7) var<storage, read> my_tables: array<f32>;
fn patina_table(i: u32) -> f32 { return my_tables[i]; }
";
    let module = compose(&mut composer(Some(own)), &format!("{IMPORTS}{HOST}"));
    let bindings: Vec<_> = module
        .global_variables
        .iter()
        .filter_map(|(_, g)| g.binding)
        .map(|b| (b.group, b.binding))
        .collect();
    assert!(bindings.contains(&(3, 7)), "{bindings:?}");
    assert!(!bindings.contains(&(0, 0)), "{bindings:?}");
}

#[test]
fn the_composed_shader_computes_what_the_library_computes() {
    let Some(gpu) = gpu::gpu("the_composed_shader_computes_what_the_library_computes") else {
        return;
    };
    let composed = to_wgsl(&compose(&mut composer(None), &format!("{IMPORTS}{HOST}")));
    let plain = format!("{LIBRARY}\n{BINDINGS}\n{HOST}");
    let mut buffers = MaterialBuffers::new();
    let film = copper_under(&[Mineral::Cuprite], SpecularCoupling::Physical)
        .unwrap()
        .with_thin_film(materials::cuprite_film())
        .unwrap();
    let layered = copper_under(
        &[Mineral::Cuprite, Mineral::Brochantite],
        SpecularCoupling::Pharr,
    )
    .unwrap();
    let mats: [&LayeredMaterial<Vec3>; 2] = [&film, &layered];
    for m in mats {
        buffers.push(m).unwrap();
    }
    // A sweep of thicknesses (the film's coherent, fading and incoherent range, and thick
    // layers) and directions.
    let n = 4096usize;
    let mut cases = Vec::with_capacity(n * 48);
    for i in 0..n {
        let t = i as f32 / n as f32;
        let d0 = 0.4 * t; // µm: 0 to 400 nm
        let d1 = if i % 3 == 0 { 0.0 } else { 5.0 * t };
        let phi = 37.0 * t;
        let wo = Vec3::new(0.6 * phi.cos(), 0.6 * phi.sin(), 0.8);
        let wi = Vec3::new(-0.5 * (phi * 1.3).cos(), -0.5 * (phi * 1.3).sin(), 0.866);
        for v in [d0, d1, 0.0, 0.0, wo.x, wo.y, wo.z] {
            cases.extend_from_slice(&v.to_le_bytes());
        }
        cases.extend_from_slice(&((i % 2) as u32).to_le_bytes());
        for v in [wi.x, wi.y, wi.z, t] {
            cases.extend_from_slice(&v.to_le_bytes());
        }
    }
    let run = |source: &str| {
        let pipeline = gpu.pipeline(source, "main");
        let out = gpu.run(
            &pipeline,
            &[buffers.table_bytes(), buffers.material_bytes(), &cases],
            (n * 32) as u64,
            ((n as u32).div_ceil(64), 1),
        );
        gpu::f32s(&out)
    };
    let (a, b) = (run(&composed), run(&plain));
    let mut worst = 0.0f32;
    let mut nonzero = 0;
    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
        // The same operations in the same order: only the compiler's own choices (fused
        // multiply-adds) could tell the two apart.
        let d = (x - y).abs() / y.abs().max(1e-6);
        assert!(
            d <= 1e-6 || (x - y).abs() <= 1e-12,
            "case {}, value {}: composed {x} vs plain {y}",
            k / 8,
            k % 8
        );
        worst = worst.max(d);
        nonzero += usize::from(*y != 0.0);
    }
    assert!(nonzero > n, "the kernel computed mostly zeros: {nonzero}");
    eprintln!("{n} cases through naga_oil and LIBRARY: worst relative difference {worst:.2e}");
}
