// patina-bevy's fragment shader: Patina's layered BSDF (patina-wgsl) lit by Bevy's directional,
// point and spot lights. PatinaPlugin appends patina_wgsl::LIBRARY (the BSDF: PatinaMaterial,
// patina_at, patina_eval, ...) to this file and registers the result as one Shader asset; WGSL
// declarations are order-free, so the library's items may be used here before they appear.
//
// Radiance per light: patina_eval(wo, wi) · cos θi · E, with E the light's irradiance at the
// surface as Bevy's own PBR shader computes it (the light colour premultiplied on the CPU by the
// illuminance, or by the intensity / 4π and the inverse-square range falloff), times the view's
// exposure, times Bevy's own shadow-map lookup (bevy_pbr::shadows) for a light with shadows
// enabled on a mesh that receives them. Bevy's environment map light by a split sum per lobe
// (below; see the crate docs).

#import bevy_pbr::forward_io::VertexOutput
#import bevy_pbr::mesh_view_bindings::{view, lights, clustered_lights}
#import bevy_pbr::mesh_view_types::{POINT_LIGHT_FLAGS_SPOT_LIGHT_Y_NEGATIVE, POINT_LIGHT_FLAGS_SHADOWS_ENABLED_BIT, DIRECTIONAL_LIGHT_FLAGS_SHADOWS_ENABLED_BIT}
#import bevy_pbr::mesh_bindings::mesh
#import bevy_pbr::mesh_types::MESH_FLAGS_SHADOW_RECEIVER_BIT
#import bevy_pbr::shadows::{fetch_directional_shadow, fetch_point_shadow, fetch_spot_shadow}
#import bevy_pbr::clustered_forward::{view_fragment_cluster_index, unpack_clusterable_object_index_ranges, get_clusterable_object_id, ClusterableObjectIndexRanges}
#ifdef ENVIRONMENT_MAP
#import bevy_pbr::environment_map::compute_radiances
#import bevy_pbr::lighting::LayerLightingInput
#endif
#ifdef TONEMAP_IN_SHADER
#import bevy_core_pipeline::tonemapping::{tone_mapping, screen_space_dither}
#import bevy_render::maths::powsafe
#endif

// The bindings of PatinaMaterial's AsBindGroup derive (src/lib.rs).
@group(#{MATERIAL_BIND_GROUP}) @binding(0) var<uniform> patina_material_index: u32;
@group(#{MATERIAL_BIND_GROUP}) @binding(1) var patina_thickness_map: texture_2d<f32>;
@group(#{MATERIAL_BIND_GROUP}) @binding(2) var<storage, read> patina_materials: array<PatinaMaterial>;
@group(#{MATERIAL_BIND_GROUP}) @binding(3) var<storage, read> patina_tables: array<f32>;

// The one function patina_wgsl::LIBRARY asks its host for.
fn patina_table(i: u32) -> f32 {
    return patina_tables[i];
}

// Thickness (µm per layer, bottom first) at `uv`, bilinear between texel centres with the edges
// clamped. Done by hand with textureLoad because Rgba32Float is not filterable without an
// optional device feature (FLOAT32_FILTERABLE), and a thickness map wants f32: a 16-bit float
// has 3 significant digits, too few for a 0.05 µm film next to a 30 µm crust.
fn patina_bevy_thickness(uv: vec2<f32>) -> vec4<f32> {
    let size = vec2<i32>(textureDimensions(patina_thickness_map));
    let p = uv * vec2<f32>(size) - 0.5;
    let p0 = floor(p);
    let f = p - p0;
    let hi = size - 1;
    let a = clamp(vec2<i32>(p0), vec2<i32>(0), hi);
    let b = clamp(vec2<i32>(p0) + 1, vec2<i32>(0), hi);
    let t00 = textureLoad(patina_thickness_map, a, 0);
    let t10 = textureLoad(patina_thickness_map, vec2<i32>(b.x, a.y), 0);
    let t01 = textureLoad(patina_thickness_map, vec2<i32>(a.x, b.y), 0);
    let t11 = textureLoad(patina_thickness_map, b, 0);
    return mix(mix(t00, t10, f.x), mix(t01, t11, f.x), f.y);
}

// An orthonormal tangent frame around the unit normal n (Duff et al. 2017, "Building an
// orthonormal basis, revisited"): continuous everywhere but across n.z = 0's sign flip, where
// the frame turns about n. Patina's lobes are isotropic, so a frame's rotation about n cannot
// change the result; only n matters.
fn patina_bevy_frame(n: vec3<f32>) -> mat3x3<f32> {
    let s = select(-1.0, 1.0, n.z >= 0.0);
    let a = -1.0 / (s + n.z);
    let b = n.x * n.y * a;
    let t = vec3<f32>(1.0 + s * n.x * n.x * a, s * b, -s * n.x);
    let bt = vec3<f32>(b, s + n.y * n.y * a, -n.y);
    return mat3x3<f32>(t, bt, n);
}

// World to local (+z the normal): the frame's columns are the axes, so the transpose.
fn patina_bevy_local(frame: mat3x3<f32>, w: vec3<f32>) -> vec3<f32> {
    return w * frame;
}

// The BSDF term for light arriving along world direction `l` (unit, toward the light):
// f(wo, wi) · cos θi, zero below the horizon.
fn patina_bevy_reflect(bsdf: PatinaBsdf, frame: mat3x3<f32>, wo: vec3<f32>, l: vec3<f32>) -> vec3<f32> {
    let wi = patina_bevy_local(frame, l);
    if wi.z <= 0.0 {
        return vec3<f32>(0.0);
    }
    return patina_eval(bsdf, wo, wi) * wi.z;
}

// Bevy's punctual-light falloff: inverse square, windowed to reach 0 at the light's range
// (the same window as bevy_pbr's getDistanceAttenuation, so the two materials agree).
fn patina_bevy_falloff(distance_squared: f32, inverse_range_squared: f32) -> f32 {
    let x = distance_squared * inverse_range_squared;
    let window = saturate(1.0 - x * x);
    return window * window / max(distance_squared, 1e-4);
}

// ---- Image-based light: Bevy's prefiltered environment maps, split per lobe --------------
//
// Karis's split sum (SIGGRAPH 2013 course notes, "Real Shading in Unreal Engine 4"), applied
// to each part of Patina's BSDF on its own: the diffuse body takes Bevy's irradiance map times
// its exact directional albedo y(μo) diffuse_albedo; each specular lobe (and the thin film's
// metal lobe) takes Bevy's specular map, prefiltered at the lobe's GGX roughness, times the
// lobe's RGB directional albedo at wo. That albedo is integrated here, per fragment, by a fixed
// stratified quadrature of the lobe's own sampler (the estimator mean(f cos / pdf), as
// patina-core tabulates its albedo tables, but in RGB: a conductor's Fresnel and the
// coupling's x(μi) vary with wi). In a uniform environment the result is the BSDF's
// directional albedo times the radiance, up to that quadrature; elsewhere it carries the split
// sum's approximation (the lighting and the BSDF integrated separately, the lobe's shape
// stood in by Bevy's GGX prefilter).

// Directions per lobe of the albedo quadrature. A visible-normal sampler's weight is F G2/G1,
// nearly constant over the lobe, so a few stratified points suffice: on the test's sphere in a
// uniform environment, 16 points leave the mean over pixels of one μo within 0.2% of the exact
// albedo and single pixels within 8% (the point set turns with the Phong sampler's frame from
// pixel to pixel); 32 points, 0.1% and 5.5%.
const PATINA_BEVY_IBL_POINTS: u32 = 16u;

// Point j of PATINA_BEVY_IBL_POINTS (a power of two) on the unit square: Hammersley, stratified
// in x, the base-2 radical inverse in y, both centred in their cells. (Uncentred, the radical
// inverse is a left-endpoint rule in the sampler's azimuth, and with 8 points the albedo of
// this test's lobes read 8% high.)
fn patina_bevy_ibl_point(j: u32) -> vec2<f32> {
    let n = f32(PATINA_BEVY_IBL_POINTS);
    return vec2<f32>((f32(j) + 0.5) / n, f32(reverseBits(j)) * 2.3283064e-10 + 0.5 / n);
}

// The GGX α that stands for a lobe's shape in Bevy's prefiltered map.
fn patina_bevy_lobe_alpha(l: PatinaLobe) -> f32 {
    if l.shape_kind == PATINA_SHAPE_PHONG {
        return patina_phong_to_alpha(l.shape_param);
    }
    return l.shape_param;
}

// ∫ f_lobe(wo, wi) cos θi dωi for one specular lobe (the `keep` of a thin film applied by the
// caller), in RGB; `xo` is the exit factor x(μo) of a coupled lobe.
fn patina_bevy_lobe_albedo(b: PatinaBsdf, l: PatinaLobe, wo: vec3<f32>, xo: f32) -> vec3<f32> {
    var sum = vec3<f32>(0.0);
    for (var j = 0u; j < PATINA_BEVY_IBL_POINTS; j++) {
        let wi = patina_shape_sample(l.shape_kind, l.shape_param, wo, patina_bevy_ibl_point(j));
        if !(wi.z > 0.0) {
            continue;
        }
        let h = patina_normalize_or(wo + wi, vec3<f32>(0.0, 0.0, 1.0));
        let vp = patina_shape_eval_pdf(l.shape_kind, l.shape_param, wo, wi, h);
        if !(vp.y > 0.0) {
            continue;
        }
        let c = select(1.0, xo * patina_exit(b, wi.z), l.coupled != 0u);
        sum += l.weight * patina_lobe_fresnel(b, l, dot(wo, h)) * (vp.x * c * wi.z / vp.y);
    }
    return sum / f32(PATINA_BEVY_IBL_POINTS);
}

// The thin film's metal lobe (see patina_eval_inner), its albedo by the same quadrature.
fn patina_bevy_film_albedo(b: PatinaBsdf, wo: vec3<f32>) -> vec3<f32> {
    var sum = vec3<f32>(0.0);
    for (var j = 0u; j < PATINA_BEVY_IBL_POINTS; j++) {
        let wi = patina_ggx_sample(wo, b.film_alpha, patina_bevy_ibl_point(j));
        if !(wi.z > 0.0) {
            continue;
        }
        let h = patina_normalize_or(wo + wi, vec3<f32>(0.0, 0.0, 1.0));
        let vp = patina_ggx_eval_pdf(wo, wi, h, b.film_alpha);
        if !(vp.y > 0.0) {
            continue;
        }
        let cos_d = dot(wo, h);
        let f = patina_fresnel_conductor(cos_d, b.metal_exp_a, b.metal_exp_b)
            * patina_film_tint(b.film_table, b.film_nm, cos_d);
        sum += f * (vp.x * wi.z / vp.y);
    }
    return sum * (b.film_c / f32(PATINA_BEVY_IBL_POINTS));
}

#ifdef ENVIRONMENT_MAP
// Radiance toward the eye from Bevy's environment map light (and reflection probes), before
// the view's exposure. `n` and `v` are world-space unit normal and view direction, `wo` the
// view direction in the shading frame.
fn patina_bevy_environment(
    bsdf: PatinaBsdf,
    wo: vec3<f32>,
    n: vec3<f32>,
    v: vec3<f32>,
    p: vec3<f32>,
    ranges: ptr<function, ClusterableObjectIndexRanges>,
) -> vec3<f32> {
    // compute_radiances' `found_diffuse_indirect`: true skips its irradiance-map lookup, which
    // only the body's call needs.
    const SPECULAR_ONLY: bool = true;
    var input: LayerLightingInput;
    input.N = n;
    input.R = reflect(-v, n);
    input.NdotV = max(dot(n, v), 1e-4);
    // The body takes the irradiance map, which no roughness affects.
    input.perceptual_roughness = 1.0;
    input.roughness = 1.0;
    let keep = 1.0 - bsdf.film_c;
    let xyo = patina_exits(bsdf, wo.z);
    var total = vec3<f32>(0.0);
    if keep > 0.0 {
        let body = bsdf.diffuse_albedo * xyo.xyz * keep;
        total += body * compute_radiances(input, ranges, p, false).irradiance;
        for (var k = 0u; k < bsdf.count; k++) {
            let l = bsdf.lobes[k];
            let alpha = max(patina_bevy_lobe_alpha(l), PATINA_ALPHA_MIN);
            input.roughness = alpha;
            input.perceptual_roughness = sqrt(alpha);
            let radiance = compute_radiances(input, ranges, p, SPECULAR_ONLY).radiance;
            total += patina_bevy_lobe_albedo(bsdf, l, wo, xyo.w) * (radiance * keep);
        }
    }
    if bsdf.film_c > 0.0 {
        input.roughness = bsdf.film_alpha;
        input.perceptual_roughness = sqrt(bsdf.film_alpha);
        total += patina_bevy_film_albedo(bsdf, wo) * compute_radiances(input, ranges, p, SPECULAR_ONLY).radiance;
    }
    return total;
}
#endif

@fragment
fn fragment(in: VertexOutput) -> @location(0) vec4<f32> {
    var uv = vec2<f32>(0.0);
#ifdef VERTEX_UVS_A
    uv = in.uv;
#endif
    let bsdf = patina_at(patina_materials[patina_material_index], patina_bevy_thickness(uv));

    // Interpolated normals are not unit length. A vertex tangent, if the mesh has one, is not
    // used: the lobes are isotropic (see patina_bevy_frame).
    let n = normalize(in.world_normal);
    let frame = patina_bevy_frame(n);
    let p = in.world_position.xyz;
    // `clip_from_view[3][3] == 1` marks an orthographic projection: every view ray is parallel
    // to the camera's +z axis (it looks down -z).
    let orthographic = view.clip_from_view[3].w == 1.0;
    var v = normalize(view.world_position - p);
    if orthographic {
        v = normalize(view.world_from_view[2].xyz);
    }
    let wo = patina_bevy_local(frame, v);

    var radiance = vec3<f32>(0.0);
    // Shadow maps are looked up as bevy_pbr's apply_pbr_lighting does: only on a mesh that
    // receives shadows (NotShadowReceiver clears the flag), only for a light whose shadows are
    // enabled, with the light's own depth and normal biases (applied inside the fetch, along the
    // interpolated normal) and its PCF or PCSS filtering.
    let receiver = (mesh[in.instance_index].flags & MESH_FLAGS_SHADOW_RECEIVER_BIT) != 0u;
    let view_z = (view.view_from_world * vec4<f32>(p, 1.0)).z;

    // Directional lights: colour premultiplied by the illuminance (lux).
    for (var i = 0u; i < lights.n_directional_lights; i++) {
        let light = &lights.directional_lights[i];
        let f = patina_bevy_reflect(bsdf, frame, wo, (*light).direction_to_light);
        if all(f == vec3<f32>(0.0)) {
            continue;
        }
        var shadow = 1.0;
        if receiver && ((*light).flags & DIRECTIONAL_LIGHT_FLAGS_SHADOWS_ENABLED_BIT) != 0u {
            shadow = fetch_directional_shadow(i, in.world_position, n, view_z, in.position.xy);
        }
        radiance += f * (*light).color.rgb * shadow;
    }

    // Point and spot lights of this fragment's cluster: colour premultiplied by intensity / 4π.
    let cluster = view_fragment_cluster_index(in.position.xy, view_z, orthographic);
    var ranges = unpack_clusterable_object_index_ranges(cluster);
    for (var i = ranges.first_point_light_index_offset; i < ranges.first_reflection_probe_index_offset; i++) {
        let light_id = get_clusterable_object_id(i);
        let light = &clustered_lights.data[light_id];
        let to_light = (*light).position_radius.xyz - p;
        let d2 = dot(to_light, to_light);
        let l = to_light * inverseSqrt(d2);
        var e = (*light).color_inverse_square_range.rgb
            * patina_bevy_falloff(d2, (*light).color_inverse_square_range.w);
        let spot = i >= ranges.first_spot_light_index_offset;
        if spot {
            // The spot's axis is packed as its x and z, and the sign of y in a flag; the cone's
            // smooth edge as a scale and offset of cos(angle to the axis), squared, as in
            // bevy_pbr's spot_light.
            let c = (*light).light_custom_data;
            var axis = vec3<f32>(c.x, 0.0, c.y);
            axis.y = sqrt(max(0.0, 1.0 - c.x * c.x - c.y * c.y));
            if ((*light).flags & POINT_LIGHT_FLAGS_SPOT_LIGHT_Y_NEGATIVE) != 0u {
                axis.y = -axis.y;
            }
            let cone = saturate(dot(-axis, l) * c.z + c.w);
            e *= cone * cone;
        }
        let f = patina_bevy_reflect(bsdf, frame, wo, l);
        if all(f * e == vec3<f32>(0.0)) {
            continue;
        }
        var shadow = 1.0;
        if receiver && ((*light).flags & POINT_LIGHT_FLAGS_SHADOWS_ENABLED_BIT) != 0u {
            if spot {
                shadow = fetch_spot_shadow(light_id, in.world_position, n, (*light).shadow_map_near_z, in.position.xy);
            } else {
                shadow = fetch_point_shadow(light_id, in.world_position, n, in.position.xy);
            }
        }
        radiance += f * e * shadow;
    }

#ifdef ENVIRONMENT_MAP
    radiance += patina_bevy_environment(bsdf, wo, n, v, p, &ranges);
#endif

    var color = vec4<f32>(view.exposure * radiance, 1.0);
#ifdef TONEMAP_IN_SHADER
    // A camera without Hdr has no tonemapping pass: Bevy leaves tonemapping (and dithering) to
    // the materials, as its own PBR shader does here.
    color = tone_mapping(color, view.color_grading);
#ifdef DEBAND_DITHER
    // Dither in display space (about gamma 2.2), then back to linear for the sRGB target.
    let display = powsafe(color.rgb, 1.0 / 2.2) + screen_space_dither(in.position.xy);
    color = vec4<f32>(powsafe(display, 2.2), color.a);
#endif
#endif
    return color;
}
