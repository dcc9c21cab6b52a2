// patina-bevy's fragment shader: Patina's layered BSDF (patina-wgsl) lit by Bevy's directional,
// point and spot lights. PatinaPlugin appends patina_wgsl::LIBRARY (the BSDF: PatinaMaterial,
// patina_at, patina_eval, ...) to this file and registers the result as one Shader asset; WGSL
// declarations are order-free, so the library's items may be used here before they appear.
//
// Radiance per light: patina_eval(wo, wi) · cos θi · E, with E the light's irradiance at the
// surface as Bevy's own PBR shader computes it (the light colour premultiplied on the CPU by the
// illuminance, or by the intensity / 4π and the inverse-square range falloff), times the view's
// exposure, times Bevy's own shadow-map lookup (bevy_pbr::shadows) for a light with shadows
// enabled on a mesh that receives them. No ambient or image-based light (see the crate docs).

#import bevy_pbr::forward_io::VertexOutput
#import bevy_pbr::mesh_view_bindings::{view, lights, clustered_lights}
#import bevy_pbr::mesh_view_types::{POINT_LIGHT_FLAGS_SPOT_LIGHT_Y_NEGATIVE, POINT_LIGHT_FLAGS_SHADOWS_ENABLED_BIT, DIRECTIONAL_LIGHT_FLAGS_SHADOWS_ENABLED_BIT}
#import bevy_pbr::mesh_bindings::mesh
#import bevy_pbr::mesh_types::MESH_FLAGS_SHADOW_RECEIVER_BIT
#import bevy_pbr::shadows::{fetch_directional_shadow, fetch_point_shadow, fetch_spot_shadow}
#import bevy_pbr::clustered_forward::{view_fragment_cluster_index, unpack_clusterable_object_index_ranges, get_clusterable_object_id}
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
    let ranges = unpack_clusterable_object_index_ranges(cluster);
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
