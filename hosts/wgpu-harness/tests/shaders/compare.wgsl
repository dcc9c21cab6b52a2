// Test kernel: eval, pdf and sample of the WGSL BSDF for a list of cases; appended to
// patina_wgsl::LIBRARY and BINDINGS (tables at binding 0).

struct Case {
    thickness: vec4<f32>, // 0
    wo: vec3<f32>,        // 16
    material: u32,        // 28
    wi: vec3<f32>,        // 32
    u_lobe: f32,          // 44
    u: vec2<f32>,         // 48
    pad: vec2<f32>,       // 56
}

struct Out {
    f: vec3<f32>,         // 0
    pdf: f32,             // 12
    s_wi: vec3<f32>,      // 16
    s_pdf: f32,           // 28
    s_f: vec3<f32>,       // 32
    s_ok: u32,            // 44
    s_weight: vec3<f32>,  // 48
    s_lobe: u32,          // 60
    margin: f32,          // 64: distance of the lobe-choice target to the nearest bin edge / total
    lobe_count: u32,      // 68
    pad_a: f32,
    pad_b: f32,
}

@group(0) @binding(1) var<storage, read> materials: array<PatinaMaterial>;
@group(0) @binding(2) var<storage, read> cases: array<Case>;
@group(0) @binding(3) var<storage, read_write> outs: array<Out>;

@compute @workgroup_size(64)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= arrayLength(&cases) {
        return;
    }
    let c = cases[i];
    let b = patina_at(materials[c.material], c.thickness);
    var o: Out;
    o.f = patina_eval(b, c.wo, c.wi);
    o.pdf = patina_pdf(b, c.wo, c.wi);
    let s = patina_sample(b, c.wo, c.u_lobe, c.u);
    o.s_wi = s.wi;
    o.s_pdf = s.pdf;
    o.s_f = s.f;
    o.s_ok = select(0u, 1u, s.ok);
    o.s_weight = s.weight;
    o.s_lobe = s.lobe;
    o.lobe_count = b.count;
    o.margin = 1.0;
    let uo = patina_unit(c.wo);
    if uo.w != 0.0 {
        let probs = patina_selection(b, uo.xyz, patina_exits(b, uo.z));
        if probs[6] > 0.0 {
            let target_ = clamp(c.u_lobe, 0.0, 1.0) * probs[6];
            var acc = 0.0;
            for (var k = 0u; k < b.count; k += 1u) {
                acc += probs[k];
                o.margin = min(o.margin, abs(target_ - acc) / probs[6]);
            }
        }
    }
    outs[i] = o;
}
