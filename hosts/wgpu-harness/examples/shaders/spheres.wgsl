// Example kernels: `shade` lights one sphere per material (a row of spheres seen from +z, two
// directional lights) with a per-pixel thickness buffer; `bench` runs eval, pdf and sample in a
// loop for throughput. Appended to patina_wgsl::LIBRARY and BINDINGS (tables at binding 0).

struct Scene {
    width: u32,
    height: u32,
    spheres: u32,
    iterations: u32,       // bench: loop count per invocation
    light0: vec4<f32>,     // direction towards the light (xyz, unit), irradiance (w)
    light1: vec4<f32>,
}

@group(0) @binding(1) var<storage, read> materials: array<PatinaMaterial>;
@group(0) @binding(2) var<storage, read> thickness: array<vec4<f32>>; // per pixel, µm, bottom first
@group(0) @binding(3) var<storage, read> scene: Scene;
@group(0) @binding(4) var<storage, read_write> image: array<vec4<f32>>;

fn to_local(v: vec3<f32>, t: vec3<f32>, b: vec3<f32>, n: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(dot(v, t), dot(v, b), dot(v, n));
}

@compute @workgroup_size(8, 8)
fn shade(@builtin(global_invocation_id) gid: vec3<u32>) {
    if gid.x >= scene.width || gid.y >= scene.height {
        return;
    }
    let pixel = gid.y * scene.width + gid.x;
    let size = f32(scene.height);
    let sphere = min(gid.x / scene.height, scene.spheres - 1u);
    let r = 0.45 * size;
    let dx = (f32(gid.x) + 0.5 - (f32(sphere) + 0.5) * size) / r;
    let dy = -(f32(gid.y) + 0.5 - 0.5 * size) / r;
    let q = dx * dx + dy * dy;
    if q >= 1.0 {
        image[pixel] = vec4<f32>(0.0, 0.0, 0.0, 1.0);
        return;
    }
    let n = vec3<f32>(dx, dy, sqrt(1.0 - q));
    let t = patina_basis_t(n);
    let b = patina_basis_b(n);
    let wo = to_local(vec3<f32>(0.0, 0.0, 1.0), t, b, n);
    let bsdf = patina_at(materials[sphere], thickness[pixel]);
    var c = vec3<f32>(0.0);
    let l0 = to_local(scene.light0.xyz, t, b, n);
    c += patina_eval(bsdf, wo, l0) * (max(l0.z, 0.0) * scene.light0.w);
    let l1 = to_local(scene.light1.xyz, t, b, n);
    c += patina_eval(bsdf, wo, l1) * (max(l1.z, 0.0) * scene.light1.w);
    image[pixel] = vec4<f32>(c, 1.0);
}

fn hash(x: u32) -> u32 {
    // A 32-bit integer finaliser (lowbias32), to draw bench inputs without a buffer.
    var h = x;
    h ^= h >> 16u;
    h *= 0x7feb352du;
    h ^= h >> 15u;
    h *= 0x846ca68bu;
    h ^= h >> 16u;
    return h;
}

fn unit(h: u32) -> f32 {
    return f32(h >> 8u) * (1.0 / 16777216.0);
}

@compute @workgroup_size(64)
fn bench(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    var acc = vec3<f32>(0.0);
    var h = hash(i * 747796405u + 1u);
    for (var k = 0u; k < scene.iterations; k += 1u) {
        h = hash(h);
        let m = h % arrayLength(&materials);
        // A random texel of the thickness buffer, as a renderer would fetch one per hit.
        let th = thickness[hash(h + 1u) % arrayLength(&thickness)];
        let bsdf = patina_at(materials[m], th);
        let zo = unit(hash(h + 4u)) * 0.98 + 0.02;
        let po = unit(hash(h + 5u)) * PATINA_TAU;
        let so = sqrt(1.0 - zo * zo);
        let wo = vec3<f32>(so * cos(po), so * sin(po), zo);
        let s = patina_sample(bsdf, wo, unit(hash(h + 6u)), vec2<f32>(unit(hash(h + 7u)), unit(hash(h + 8u))));
        let wi = vec3<f32>(-wo.x, -wo.y, wo.z);
        acc += patina_eval(bsdf, wo, wi) + vec3<f32>(patina_pdf(bsdf, wo, wi)) + s.weight;
    }
    image[i] = vec4<f32>(acc, 1.0);
}
