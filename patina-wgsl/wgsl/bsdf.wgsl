// patina-wgsl part 4 of 4: the layered BSDF at one shading point (patina-core's bsdf/mod.rs):
// patina_at (LayeredMaterial::at), patina_eval, patina_pdf, patina_sample.
//
// The host provides `fn patina_table(i: u32) -> f32`, reading entry i of the albedo table
// buffer (bindings.wgsl has a default, a storage buffer at @group(0) @binding(0)).
// Under naga_oil it is imported from the module `patina::bindings` (the host registers
// bindings.wgsl or its own module of that path).

#define_import_path patina::bsdf
#import patina::types::{
    PATINA_ALPHA_MIN, PATINA_COUPLING_PHARR, PATINA_COUPLING_PHYSICAL,
    PATINA_COUPLING_RATIO_SQUARED, PATINA_FILM_COS_NODES, PATINA_FILM_FADE_START_NM,
    PATINA_FILM_MAX_NM, PATINA_FILM_STEP_NM, PATINA_FILM_THICKNESS_NODES, PATINA_FRAC_1_PI,
    PATINA_FRESNEL_CONDUCTOR, PATINA_FRESNEL_SCHLICK, PATINA_MAX_LAYERS, PATINA_MAX_LOBES,
    PATINA_PI, PATINA_SHAPE_GGX, PATINA_SUBSTRATE_CONDUCTOR, PATINA_TABLE_N,
    PATINA_T_LAYER_EXIT, PATINA_T_LAYER_MEANS, PATINA_T_METAL_EXIT, PATINA_T_METAL_MEANS,
    PATINA_T_METAL_RGB, PatinaLayer, PatinaMaterial, PatinaOptics,
}
#import patina::km::{patina_layer_optics, patina_optics_clear, patina_optics_opaque, patina_over, patina_presence}
#import patina::lobes::{
    patina_alpha_to_phong, patina_cosine_hemisphere, patina_fresnel_conductor,
    patina_fresnel_dielectric, patina_fresnel_schlick, patina_ggx_eval_pdf, patina_is_finite,
    patina_normalize_or, patina_phong_to_alpha, patina_shape_eval_pdf, patina_shape_sample,
}
#import patina::bindings::patina_table

/// One active specular lobe.
struct PatinaLobe {
    weight: vec3<f32>,
    weight_mean: f32,
    shape_kind: u32,
    shape_param: f32,
    fresnel_kind: u32,
    mix: f32,
    fresnel_exposed: f32,
    fresnel_buried: f32,
    coupled: u32,
    table_exp: u32,
    table_bur: u32,
}

/// A buried lobe's share weight g(μ) of S(μ), the buried reflection leaving through the top
/// interface (Physical): g = Σ coef_k table_k(μ), tables [E_exp, E_bur, X_exp, X_bur], scalar
/// for dielectric interfaces, RGB for the metal.
struct PatinaEscape {
    weight: vec3<f32>,
    coef: vec4<f32>,
    spectral: u32,
    tables: vec4<u32>,
}

/// The BSDF at one shading point: up to five specular lobes (top interface first) and a
/// diffuse term, f_d = y(μo) y(μi) diffuse.
struct PatinaBsdf {
    lobes: array<PatinaLobe, 5>,
    count: u32,
    escapes: array<PatinaEscape, 5>,
    escape_count: u32,
    diffuse: vec3<f32>,
    /// The diffuse term's albedo at wo is y(μo) diffuse_albedo.
    diffuse_albedo: vec3<f32>,
    /// Presence of the top interface in x(μ) = 1 - exit_w E_t(μ); 0 outside Physical.
    exit_w: f32,
    exit_table: u32,
    metal_exp_a: vec3<f32>,
    metal_exp_b: vec3<f32>,
    metal_bur_a: vec3<f32>,
    metal_bur_b: vec3<f32>,
    /// The bottom layer as a thin film on the metal (LayeredMaterial::with_thin_film): the
    /// BSDF is (1 - film_c) f_layers + film_c F_metal tint D G / (4 μo μi). film_c is the
    /// film's coherence here, 0 where there is no film; film_nm its thickness, film_alpha the
    /// metal's roughness, film_table the start of its tint table.
    film_c: f32,
    film_nm: f32,
    film_alpha: f32,
    film_table: u32,
}

/// A direction drawn by patina_sample; `ok` is false where the CPU's sample returns None.
struct PatinaSample {
    wi: vec3<f32>,
    pdf: f32,
    f: vec3<f32>,
    ok: bool,
    weight: vec3<f32>,
    /// The chosen lobe: 0..count-1 specular (top first), PATINA_MAX_LOBES for diffuse.
    lobe: u32,
}

fn patina_mean3(v: vec3<f32>) -> f32 {
    return (v.x + v.y + v.z) / 3.0;
}

/// Linear interpolation in the table starting at `base`, μ clamped to [0, 1].
fn patina_lookup(base: u32, mu: f32) -> f32 {
    let x = clamp(mu, 0.0, 1.0) * f32(PATINA_TABLE_N - 1u);
    let i = min(u32(x), PATINA_TABLE_N - 2u);
    let f = x - f32(i);
    let a = patina_table(base + i);
    let b = patina_table(base + i + 1u);
    return a + (b - a) * f;
}

/// Linear interpolation in the RGB table starting at `base` (node i, channel c at 3 i + c).
fn patina_lookup3(base: u32, mu: f32) -> vec3<f32> {
    let x = clamp(mu, 0.0, 1.0) * f32(PATINA_TABLE_N - 1u);
    let i = min(u32(x), PATINA_TABLE_N - 2u);
    let f = x - f32(i);
    let o = base + 3u * i;
    let a = vec3<f32>(patina_table(o), patina_table(o + 1u), patina_table(o + 2u));
    let b = vec3<f32>(patina_table(o + 3u), patina_table(o + 4u), patina_table(o + 5u));
    return a + (b - a) * f;
}

/// A cell of a table's node grid: the cell k (k + 1 < n) holding a continuous node index,
/// and the position f in it.
struct PatinaCell {
    k: u32,
    f: f32,
}

/// patina-core's film_table::locate: x clamped to [0, n - 1] (NaN counts as 0), the cell
/// below it (the last cell at x = n - 1).
fn patina_film_locate(x: f32, n: u32) -> PatinaCell {
    // NaN from the bits: WGSL lets compilers assume finite arithmetic.
    var v = 0.0;
    if (bitcast<u32>(x) & 0x7fffffffu) <= 0x7f800000u {
        v = clamp(x, 0.0, f32(n - 1u));
    }
    let k = min(u32(v), n - 2u);
    return PatinaCell(k, v - f32(k));
}

/// glam's Vec3::lerp, in its operation order (exact at both ends).
fn patina_lerp3(a: vec3<f32>, b: vec3<f32>, s: f32) -> vec3<f32> {
    return a * (1.0 - s) + b * s;
}

fn patina_film_node(base: u32, i: u32, j: u32) -> vec3<f32> {
    let o = base + 3u * (PATINA_FILM_COS_NODES * i + j);
    return vec3<f32>(patina_table(o), patina_table(o + 1u), patina_table(o + 2u));
}

/// The film's tint at thickness nm and cos θ (FilmTable::tint): 1 without a film, else the
/// tint table interpolated bilinearly, thickness and cosine clamped to the table.
fn patina_film_tint(base: u32, nm: f32, cos_t: f32) -> vec3<f32> {
    if !(nm > 0.0) {
        return vec3<f32>(1.0);
    }
    let ci = patina_film_locate(nm / PATINA_FILM_STEP_NM, PATINA_FILM_THICKNESS_NODES);
    let cj = patina_film_locate(cos_t * f32(PATINA_FILM_COS_NODES - 1u), PATINA_FILM_COS_NODES);
    let r0 = patina_lerp3(patina_film_node(base, ci.k, cj.k), patina_film_node(base, ci.k, cj.k + 1u), cj.f);
    let r1 = patina_lerp3(patina_film_node(base, ci.k + 1u, cj.k), patina_film_node(base, ci.k + 1u, cj.k + 1u), cj.f);
    return patina_lerp3(r0, r1, ci.f);
}

/// How much of a film nm thick is still coherent (FilmTable::coherence): 1 up to 150 nm, 0
/// from 300 nm, a smoothstep between. (patina_at never passes NaN, for which the CPU gives 1.)
fn patina_film_coherence(nm: f32) -> f32 {
    let t = clamp((nm - PATINA_FILM_FADE_START_NM) / (PATINA_FILM_MAX_NM - PATINA_FILM_FADE_START_NM), 0.0, 1.0);
    return 1.0 - t * t * (3.0 - 2.0 * t);
}

fn patina_lobe_albedo(l: PatinaLobe, mu: f32) -> f32 {
    if l.mix <= 0.0 {
        return patina_lookup(l.table_exp, mu);
    } else if l.mix >= 1.0 {
        return patina_lookup(l.table_bur, mu);
    }
    let a = patina_lookup(l.table_exp, mu);
    return a + l.mix * (patina_lookup(l.table_bur, mu) - a);
}

fn patina_lobe_fresnel(b: PatinaBsdf, l: PatinaLobe, cos_d: f32) -> vec3<f32> {
    let m = l.mix;
    if l.fresnel_kind == PATINA_FRESNEL_CONDUCTOR {
        if m <= 0.0 {
            return patina_fresnel_conductor(cos_d, b.metal_exp_a, b.metal_exp_b);
        } else if m >= 1.0 {
            return patina_fresnel_conductor(cos_d, b.metal_bur_a, b.metal_bur_b);
        }
        return patina_fresnel_conductor(cos_d, b.metal_exp_a, b.metal_exp_b) * (1.0 - m)
            + patina_fresnel_conductor(cos_d, b.metal_bur_a, b.metal_bur_b) * m;
    }
    var fa = 0.0;
    var fb = 0.0;
    if m < 1.0 {
        if l.fresnel_kind == PATINA_FRESNEL_SCHLICK {
            fa = patina_fresnel_schlick(cos_d, l.fresnel_exposed);
        } else {
            fa = patina_fresnel_dielectric(cos_d, l.fresnel_exposed);
        }
    }
    if m > 0.0 {
        if l.fresnel_kind == PATINA_FRESNEL_SCHLICK {
            fb = patina_fresnel_schlick(cos_d, l.fresnel_buried);
        } else {
            fb = patina_fresnel_dielectric(cos_d, l.fresnel_buried);
        }
    }
    if m <= 0.0 {
        return vec3<f32>(fa);
    } else if m >= 1.0 {
        return vec3<f32>(fb);
    }
    return vec3<f32>((1.0 - m) * fa + m * fb);
}

fn patina_push(b: ptr<function, PatinaBsdf>, l: PatinaLobe) {
    if l.weight_mean > 0.0 && (*b).count < PATINA_MAX_LOBES {
        (*b).lobes[(*b).count] = l;
        (*b).count += 1u;
    }
}

fn patina_layer_lobe(m: PatinaMaterial, j: u32, kind: u32, param: f32, weight: vec3<f32>, weight_mean: f32, mix: f32, coupled: u32) -> PatinaLobe {
    let l = m.layers[j];
    let base = m.table_base + 64u * j;
    return PatinaLobe(weight, weight_mean, kind, param, l.fresnel_kind, mix, l.fresnel_exposed, l.fresnel_buried, coupled, base, base + 32u);
}

fn patina_metal_lobe(m: PatinaMaterial, weight: vec3<f32>, mix: f32, alpha: f32, coupled: u32) -> PatinaLobe {
    return PatinaLobe(weight, patina_mean3(weight), PATINA_SHAPE_GGX, alpha, PATINA_FRESNEL_CONDUCTOR, mix, 0.0, 0.0, coupled, m.table_base + 256u, m.table_base + 288u);
}

fn patina_exit_max(l: PatinaLayer, t: u32) -> vec2<f32> {
    let v = l.exit_max[t / 2u];
    if (t & 1u) == 0u {
        return v.xy;
    }
    return v.zw;
}

fn patina_bilinear(a: f32, b: f32, c: f32, d: f32, wa: f32, wt: f32) -> f32 {
    return a * ((1.0 - wa) * (1.0 - wt)) + b * (wa * (1.0 - wt)) + c * ((1.0 - wa) * wt) + d * (wa * wt);
}

fn patina_bilinear3(a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, d: vec3<f32>, wa: f32, wt: f32) -> vec3<f32> {
    return a * ((1.0 - wa) * (1.0 - wt)) + b * (wa * (1.0 - wt)) + c * ((1.0 - wa) * wt) + d * (wa * wt);
}

/// Pharr / RatioSquared widening of a buried lobe by the transmittance ratio Ks'/Ks.
fn patina_adjust(coupling: u32, kind: u32, param: f32, ratio: f32) -> f32 {
    if coupling == PATINA_COUPLING_PHARR {
        if kind == PATINA_SHAPE_GGX {
            return clamp(param / ratio, PATINA_ALPHA_MIN, 1.0);
        }
        return param * ratio;
    }
    if coupling == PATINA_COUPLING_RATIO_SQUARED {
        if kind == PATINA_SHAPE_GGX {
            return patina_phong_to_alpha(patina_alpha_to_phong(param) * ratio * ratio);
        }
        return param * ratio * ratio;
    }
    return param;
}

fn patina_push_escape(b: ptr<function, PatinaBsdf>, e: PatinaEscape) {
    if patina_mean3(e.weight) > 0.0 && (*b).escape_count < PATINA_MAX_LOBES {
        (*b).escapes[(*b).escape_count] = e;
        (*b).escape_count += 1u;
    }
}

/// The weights of [E_exp, E_bur, X_exp, X_bur] in a buried lobe's g(μ) (patina-core's
/// escape_coef): its Fresnel blends exposed and buried by wa, and x = 1 - wt E_t makes
/// ∫ x f cos = (1 - wt) E + wt X.
fn patina_escape_coef(wa: f32, wt: f32) -> vec4<f32> {
    return vec4<f32>((1.0 - wa) * (1.0 - wt), wa * (1.0 - wt), (1.0 - wa) * wt, wa * wt);
}

/// Σ v_k coef_k in the CPU's order (no dot(): its summation order is unspecified).
fn patina_dot4(v: vec4<f32>, c: vec4<f32>) -> f32 {
    return ((v.x * c.x + v.y * c.y) + v.z * c.z) + v.w * c.w;
}

/// A buried interface as the Kubelka-Munk fold sees it for diffuse light (patina-core's
/// diffuse_interface): from below, light in the denser layer is mostly totally internally
/// reflected (étendue: T_dense = q T_rare, q = (n_rare / n_dense)²). Returns (r, r_below, t)
/// with t = sqrt(t_down t_up).
fn patina_diffuse_interface(r: f32, w: f32, n_below: f32, n_above: f32, wa: f32) -> vec3<f32> {
    var e = vec2<f32>(r, 1.0 - r);
    if n_below > 1.0 {
        let ratio = 1.0 / n_below;
        let q = 1.0 - w * (1.0 - ratio * ratio);
        e = vec2<f32>(1.0 - (1.0 - r) * q, (1.0 - r) * q);
    }
    var bb = vec2<f32>(r, 1.0 - r);
    if n_below > n_above {
        let ratio = n_above / n_below;
        let q = 1.0 - w * (1.0 - ratio * ratio);
        bb = vec2<f32>(1.0 - (1.0 - r) * q, (1.0 - r) * q);
    }
    let r_below = e.x + wa * (bb.x - e.x);
    let t_up = e.y + wa * (bb.y - e.y);
    return vec3<f32>(r, r_below, sqrt((1.0 - r) * t_up));
}

fn patina_physical(b: ptr<function, PatinaBsdf>, m: PatinaMaterial, t: u32, w: array<f32, 4>, optics: array<PatinaOptics, 4>) {
    let wt = w[t];
    let top = m.layers[t];
    let tb = m.table_base;
    patina_push(b, patina_layer_lobe(m, t, top.shape_kind, top.shape_param, vec3<f32>(wt), wt, 0.0, 0u));
    (*b).exit_w = wt;
    (*b).exit_table = tb + 64u * t;
    let e_bar = wt * top.mean_exp;
    let k2 = wt * top.internal_k;

    // Round-trip survivor, one way, of specular (p) and diffuse (p_f) light.
    var p = optics[t].t;
    var p_f = p;
    var r_spec = vec3<f32>(0.0);
    var r_spec_f = vec3<f32>(0.0);
    var elem = array<vec3<f32>, 4>(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
    var has_elem = array<bool, 4>(false, false, false, false);
    // Cosine means of S(μ) = Σ W g(μ), plain and times x(μ).
    var s_mean = vec3<f32>(0.0);
    var s_mean_x = vec3<f32>(0.0);
    var j = t;
    loop {
        if j == 0u {
            break;
        }
        j -= 1u;
        let wa = w[j + 1u];
        let wj = w[j];
        if wj > 0.0 {
            let l = m.layers[j];
            let cm = patina_exit_max(l, t);
            let c = wj * max(patina_bilinear(l.max_exp, l.max_bur, cm.x, cm.y, wa, wt), 0.0);
            let e_hemi = min(wj * ((1.0 - wa) * l.mean_exp + wa * l.mean_bur), 1.0);
            let r = min(max(e_hemi, c), 1.0);
            let p2 = p * p;
            let weight = p2 * wj;
            patina_push(b, patina_layer_lobe(m, j, l.shape_kind, l.shape_param, weight, patina_mean3(p2) * wj, wa, 1u));
            let coef = patina_escape_coef(wa, wt);
            let mo = tb + PATINA_T_LAYER_MEANS + 32u * j + 8u * t;
            let mp = vec4<f32>(patina_table(mo), patina_table(mo + 1u), patina_table(mo + 2u), patina_table(mo + 3u));
            let mx = vec4<f32>(patina_table(mo + 4u), patina_table(mo + 5u), patina_table(mo + 6u), patina_table(mo + 7u));
            let g = patina_dot4(mp, coef);
            let gx = g - wt * patina_dot4(mx, coef);
            s_mean += weight * g;
            s_mean_x += weight * gx;
            let xt = tb + PATINA_T_LAYER_EXIT + 64u * (t * (t - 1u) / 2u + j);
            patina_push_escape(b, PatinaEscape(weight, coef, 0u, vec4<u32>(tb + 64u * j, tb + 64u * j + 32u, xt, xt + 32u)));
            r_spec += p2 * e_hemi;
            p *= 1.0 - r;
            let e = patina_diffuse_interface(e_hemi, wj, l.ior, m.layers[j + 1u].ior, wa);
            r_spec_f += p_f * p_f * e_hemi;
            // Never above p, so that R_s^f <= R_s.
            p_f *= min(e.z, 1.0 - r);
            elem[j] = e;
            has_elem[j] = true;
        }
        p *= optics[j].t;
        p_f *= optics[j].t;
    }
    var sub_r = m.diffuse_albedo;
    if m.substrate_kind == PATINA_SUBSTRATE_CONDUCTOR {
        let me = m.metal;
        let wa = w[0];
        let p2 = p * p;
        patina_push(b, patina_metal_lobe(m, p2, wa, me.alpha, 1u));
        let coef = patina_escape_coef(wa, wt);
        let mo = tb + PATINA_T_METAL_MEANS + 24u * t;
        var g = vec3<f32>(0.0);
        var dx = vec3<f32>(0.0);
        var mm = array<vec3<f32>, 4>(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
        for (var k = 0u; k < 4u; k += 1u) {
            let a = mo + 3u * k;
            let vp = vec3<f32>(patina_table(a), patina_table(a + 1u), patina_table(a + 2u));
            let vx = vec3<f32>(patina_table(a + 12u), patina_table(a + 13u), patina_table(a + 14u));
            mm[k] = vp;
            g += vp * coef[k];
            dx += vx * coef[k];
        }
        let gx = g - dx * wt;
        // The metal's hemispherical albedo, for diffuse light inside: >= g.
        let e_m = mm[0] * (1.0 - wa) + mm[1] * wa;
        s_mean += p2 * g;
        s_mean_x += p2 * gx;
        let rgb = tb + PATINA_T_METAL_RGB;
        let xt = tb + PATINA_T_METAL_EXIT + 192u * t;
        patina_push_escape(b, PatinaEscape(p2, coef, 1u, vec4<u32>(rgb, rgb + 96u, xt, xt + 96u)));
        r_spec += p2 * e_m;
        r_spec_f += p_f * p_f * e_m;
        sub_r = e_m;
    }
    var acc = patina_optics_opaque(sub_r);
    for (var i = 0u; i <= t; i += 1u) {
        acc = patina_over(optics[i], acc);
        if i < t && has_elem[i] {
            let e = elem[i];
            acc = patina_over(PatinaOptics(vec3<f32>(e.x), vec3<f32>(e.y), vec3<f32>(e.z)), acc);
        }
    }
    let big_r = acc.r;
    // Light inside the top interface, per unit that entered (patina-core's module docs, "The
    // energy bound"): S̄ leaves as the buried lobes, r_spec - S̄ was sent back down by the top,
    // r_n is the non-specular reflection (1 - k2 escapes, k2 goes back down), and what goes back
    // down, bk, returns as any diffuse light: rho escapes and bk again.
    let one = vec3<f32>(1.0);
    let r_n = max(min(big_r - r_spec_f, one - r_spec), vec3<f32>(0.0));
    let bk = r_n * k2 + max(r_spec - s_mean, vec3<f32>(0.0));
    let rho = r_n * (1.0 - k2) + s_mean;
    let e_d = r_n * (1.0 - k2) + bk * rho / max(one - bk, vec3<f32>(1e-6));
    let d = clamp(e_d / max(one - s_mean, vec3<f32>(1e-6)), vec3<f32>(0.0), one);
    // ∫ y(μ) cos θ dω / π with y = x (1 - S): exact for the interpolated tables.
    let norm = vec3<f32>(1.0 - e_bar) - s_mean_x;
    (*b).diffuse_albedo = d;
    (*b).diffuse = select(vec3<f32>(0.0), d / (PATINA_PI * norm), norm > vec3<f32>(1e-6));
}

fn patina_classical(b: ptr<function, PatinaBsdf>, m: PatinaMaterial, t: u32, w: array<f32, 4>, optics: array<PatinaOptics, 4>) {
    let coupling = m.coupling;
    let top = m.layers[t];
    patina_push(b, patina_layer_lobe(m, t, top.shape_kind, top.shape_param, vec3<f32>(w[t]), w[t], 0.0, 0u));
    var above = optics[t];
    var j = t;
    loop {
        if j == 0u {
            break;
        }
        j -= 1u;
        if w[j] > 0.0 {
            let l = m.layers[j];
            let t2 = above.t * above.t;
            let ratio = patina_mean3(t2);
            if ratio > 1e-12 {
                let param = patina_adjust(coupling, l.shape_kind, l.shape_param, ratio);
                patina_push(b, patina_layer_lobe(m, j, l.shape_kind, param, t2 * w[j], ratio * w[j], 0.0, 0u));
            }
        }
        above = patina_over(above, optics[j]);
    }
    var sub_r = m.diffuse_albedo;
    var first_order = vec3<f32>(0.0);
    if m.substrate_kind == PATINA_SUBSTRATE_CONDUCTOR {
        let me = m.metal;
        let t2 = above.t * above.t;
        let ratio = patina_mean3(t2);
        if ratio > 1e-12 {
            let a = patina_adjust(coupling, PATINA_SHAPE_GGX, me.alpha, ratio);
            patina_push(b, patina_metal_lobe(m, t2, 0.0, a, 0u));
        }
        sub_r = me.mean_exp;
        first_order = t2 * me.mean_exp;
    }
    var acc = patina_optics_opaque(sub_r);
    for (var i = 0u; i <= t; i += 1u) {
        acc = patina_over(optics[i], acc);
    }
    (*b).diffuse_albedo = max(acc.r - first_order, vec3<f32>(0.0));
    (*b).diffuse = (*b).diffuse_albedo * PATINA_FRAC_1_PI;
}

/// The BSDF at one shading point from the layer thicknesses in µm, bottom first (component i
/// is layer i; components past layer_count are ignored; NaN, negative or infinite values count
/// as 0), exactly as LayeredMaterial::at.
fn patina_at(m: PatinaMaterial, thickness: vec4<f32>) -> PatinaBsdf {
    var b: PatinaBsdf;
    b.count = 0u;
    b.diffuse = vec3<f32>(0.0);
    b.diffuse_albedo = vec3<f32>(0.0);
    b.escape_count = 0u;
    b.exit_w = 0.0;
    b.exit_table = 0u;
    b.metal_exp_a = m.metal.exp_eps_re;
    b.metal_exp_b = m.metal.exp_eps_im_sq;
    b.metal_bur_a = m.metal.bur_eps_re;
    b.metal_bur_b = m.metal.bur_eps_im_sq;
    b.film_c = 0.0;
    b.film_nm = 0.0;
    b.film_alpha = 1.0;
    b.film_table = 0u;
    var d = array<f32, 4>(0.0, 0.0, 0.0, 0.0);
    var top = -1;
    let count = min(m.layer_count, PATINA_MAX_LAYERS);
    for (var i = 0u; i < count; i += 1u) {
        let v = thickness[i];
        if patina_is_finite(v) && v > 0.0 {
            d[i] = v;
            top = i32(i);
        }
    }
    if top < 0 {
        if m.substrate_kind == PATINA_SUBSTRATE_CONDUCTOR {
            patina_push(&b, patina_metal_lobe(m, vec3<f32>(1.0), 0.0, m.metal.alpha, 0u));
        } else {
            b.diffuse = m.diffuse_albedo * PATINA_FRAC_1_PI;
            b.diffuse_albedo = m.diffuse_albedo;
        }
        return b;
    }
    let t = u32(top);
    var w = array<f32, 4>(0.0, 0.0, 0.0, 0.0);
    var optics = array<PatinaOptics, 4>(patina_optics_clear(), patina_optics_clear(), patina_optics_clear(), patina_optics_clear());
    for (var i = 0u; i <= t; i += 1u) {
        let l = m.layers[i];
        w[i] = patina_presence(d[i] / l.d_quarter);
        optics[i] = patina_layer_optics(l.km_k, l.km_s, d[i]);
    }
    if m.coupling == PATINA_COUPLING_PHYSICAL {
        patina_physical(&b, m, t, w, optics);
    } else {
        patina_classical(&b, m, t, w, optics);
    }
    if m.substrate_kind == PATINA_SUBSTRATE_CONDUCTOR && m.metal.film != 0u {
        let nm = d[0] * 1000.0;
        // Layers above the film hide it as they become optically present: a sub-nanometre
        // crust changes nothing, a quarter-wave one takes over. Multiplied bottom up, as the
        // CPU's product.
        var above = 1.0;
        for (var i = 1u; i <= t; i += 1u) {
            above *= 1.0 - w[i];
        }
        let c = patina_film_coherence(nm) * above;
        if nm > 0.0 && nm < PATINA_FILM_MAX_NM && c > 0.0 {
            b.film_c = c;
            b.film_nm = nm;
            b.film_alpha = m.metal.alpha;
            b.film_table = m.film_base;
        }
    }
    return b;
}

/// Strictly above the horizon and finite.
fn patina_valid(w: vec3<f32>) -> bool {
    return w.z > 0.0 && patina_is_finite(w.x) && patina_is_finite(w.y) && patina_is_finite(w.z);
}

/// A direction normalised as patina-core's `unit`: `ok` (w) false unless strictly above the
/// horizon and finite; unit vectors pass unchanged, others are first divided by their largest
/// component so that tiny or huge vectors neither underflow nor overflow.
fn patina_unit(w: vec3<f32>) -> vec4<f32> {
    if !patina_valid(w) {
        return vec4<f32>(0.0, 0.0, 1.0, 0.0);
    }
    let l2 = w.x * w.x + w.y * w.y + w.z * w.z;
    if abs(l2 - 1.0) <= 4.0 * 1.1920929e-7 {
        return vec4<f32>(w, 1.0);
    }
    let a = abs(w);
    let v = w / max(max(a.x, a.y), a.z);
    let u = v * (1.0 / sqrt(v.x * v.x + v.y * v.y + v.z * v.z));
    return vec4<f32>(u, select(0.0, 1.0, u.z > 0.0));
}

/// x(μ) = 1 - exit_w E_t(μ): the top interface's transmission factor (1 outside Physical).
fn patina_exit(b: PatinaBsdf, mu: f32) -> f32 {
    if b.exit_w > 0.0 {
        return 1.0 - b.exit_w * patina_lookup(b.exit_table, mu);
    }
    return 1.0;
}

/// x(μ) in w and y(μ) = x(μ) (1 - S(μ)) in xyz: the share of light entering at μ that neither
/// the top lobe nor a buried lobe reflects, which feeds the diffuse term.
fn patina_exits(b: PatinaBsdf, mu: f32) -> vec4<f32> {
    let x = patina_exit(b, mu);
    if b.escape_count == 0u {
        return vec4<f32>(vec3<f32>(x), x);
    }
    var s = vec3<f32>(0.0);
    for (var k = 0u; k < b.escape_count; k += 1u) {
        let e = b.escapes[k];
        var g = vec3<f32>(0.0);
        for (var q = 0u; q < 4u; q += 1u) {
            let c = e.coef[q];
            if c != 0.0 {
                if e.spectral != 0u {
                    g += patina_lookup3(e.tables[q], mu) * c;
                } else {
                    g += vec3<f32>(c * patina_lookup(e.tables[q], mu));
                }
            }
        }
        s += e.weight * g;
    }
    return vec4<f32>(x * max(vec3<f32>(1.0) - s, vec3<f32>(0.0)), x);
}

/// Unnormalised lobe-selection probabilities at wo ([0..count) specular, [5] diffuse); [6] holds
/// their sum. `xy` is patina_exits at wo.
fn patina_selection(b: PatinaBsdf, wo: vec3<f32>, xy: vec4<f32>) -> array<f32, 7> {
    let xo = xy.w;
    var p = array<f32, 7>(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    var total = 0.0;
    for (var k = 0u; k < b.count; k += 1u) {
        let l = b.lobes[k];
        let e = patina_lobe_albedo(l, wo.z);
        let v = l.weight_mean * (max(e, 0.0) + 1e-4) * select(1.0, xo, l.coupled != 0u);
        p[k] = v;
        total += v;
    }
    let vd = patina_mean3(xy.xyz * b.diffuse_albedo);
    p[5] = vd;
    p[6] = total + vd;
    return p;
}

fn patina_eval_inner(b: PatinaBsdf, wo: vec3<f32>, wi: vec3<f32>, xyo: vec4<f32>) -> vec3<f32> {
    let h = patina_normalize_or(wo + wi, vec3<f32>(0.0, 0.0, 1.0));
    let cos_d = dot(wo, h);
    // A thin film hands the layers only the share in which it is not coherent (1 without a
    // film, so that the products below are exact). A fully coherent film leaves them nothing:
    // the CPU's sample still evaluates them, times 0, but every lobe value is finite (bounded
    // by the max() in its denominator), so skipping them gives the same 0.
    let keep = 1.0 - b.film_c;
    var f = vec3<f32>(0.0);
    if keep > 0.0 {
        let xyi = patina_exits(b, wi.z);
        let xo = xyo.w;
        let xi = xyi.w;
        for (var k = 0u; k < b.count; k += 1u) {
            let l = b.lobes[k];
            let vp = patina_shape_eval_pdf(l.shape_kind, l.shape_param, wo, wi, h);
            let c = select(1.0, xo * xi, l.coupled != 0u);
            f += l.weight * patina_lobe_fresnel(b, l, cos_d) * (vp.x * c * keep);
        }
        f += b.diffuse * xyo.xyz * xyi.xyz * keep;
    }
    if b.film_c > 0.0 {
        // The metal's own lobe, its Fresnel factor against air tinted by the film at wo · h.
        let v = patina_ggx_eval_pdf(wo, wi, h, b.film_alpha).x;
        let tint = patina_film_tint(b.film_table, b.film_nm, cos_d);
        f += patina_fresnel_conductor(cos_d, b.metal_exp_a, b.metal_exp_b) * tint * (v * b.film_c);
    }
    return f;
}

fn patina_pdf_inner(b: PatinaBsdf, wo: vec3<f32>, wi: vec3<f32>, probs: array<f32, 7>) -> f32 {
    let h = patina_normalize_or(wo + wi, vec3<f32>(0.0, 0.0, 1.0));
    var pdf = 0.0;
    for (var k = 0u; k < b.count; k += 1u) {
        let l = b.lobes[k];
        let vp = patina_shape_eval_pdf(l.shape_kind, l.shape_param, wo, wi, h);
        pdf += probs[k] * vp.y;
    }
    pdf += probs[5] * wi.z * PATINA_FRAC_1_PI;
    return pdf / probs[6];
}

/// f(wo, wi), no cosine factor; 0 unless both directions are strictly above the horizon and
/// finite. Directions need not be unit length (they are normalised first, as on the CPU).
fn patina_eval(b: PatinaBsdf, wo_in: vec3<f32>, wi_in: vec3<f32>) -> vec3<f32> {
    let uo = patina_unit(wo_in);
    let ui = patina_unit(wi_in);
    if uo.w == 0.0 || ui.w == 0.0 {
        return vec3<f32>(0.0);
    }
    // A fully coherent film needs none of the layers' factors.
    var xyo = vec4<f32>(1.0);
    if !(b.film_c >= 1.0) {
        xyo = patina_exits(b, uo.z);
    }
    return patina_eval_inner(b, uo.xyz, ui.xyz, xyo);
}

/// The solid-angle density with which patina_sample draws wi given wo (directions need not be
/// unit length).
fn patina_pdf(b: PatinaBsdf, wo_in: vec3<f32>, wi_in: vec3<f32>) -> f32 {
    let uo = patina_unit(wo_in);
    let ui = patina_unit(wi_in);
    if uo.w == 0.0 || ui.w == 0.0 {
        return 0.0;
    }
    let probs = patina_selection(b, uo.xyz, patina_exits(b, uo.z));
    if !(probs[6] > 0.0) {
        return 0.0;
    }
    return patina_pdf_inner(b, uo.xyz, ui.xyz, probs);
}

/// Draws wi for wo: u_lobe in [0, 1) picks the lobe, u in [0, 1)² the direction, as
/// LayeredBsdf::sample. `ok` is false where that returns None. `wo` need not be unit length;
/// the returned `wi` always is.
fn patina_sample(b: PatinaBsdf, wo_in: vec3<f32>, u_lobe: f32, u: vec2<f32>) -> PatinaSample {
    var s = PatinaSample(vec3<f32>(0.0, 0.0, 1.0), 0.0, vec3<f32>(0.0), false, vec3<f32>(0.0), PATINA_MAX_LOBES);
    let uo = patina_unit(wo_in);
    if uo.w == 0.0 {
        return s;
    }
    let wo = uo.xyz;
    let xo = patina_exits(b, wo.z);
    let probs = patina_selection(b, wo, xo);
    if !(probs[6] > 0.0) {
        return s;
    }
    let target_ = clamp(u_lobe, 0.0, 1.0) * probs[6];
    var acc = 0.0;
    var chosen = PATINA_MAX_LOBES;
    for (var k = 0u; k < b.count; k += 1u) {
        acc += probs[k];
        if target_ < acc {
            chosen = k;
            break;
        }
    }
    var wi_raw: vec3<f32>;
    if chosen < PATINA_MAX_LOBES {
        let l = b.lobes[chosen];
        wi_raw = patina_shape_sample(l.shape_kind, l.shape_param, wo, u);
    } else {
        wi_raw = patina_cosine_hemisphere(u);
    }
    s.wi = wi_raw;
    s.lobe = chosen;
    // Samplers are unit only up to rounding; normalised, f and pdf are what eval and pdf give.
    let ui = patina_unit(wi_raw);
    if ui.w == 0.0 {
        return s;
    }
    let wi = ui.xyz;
    s.wi = wi;
    let f = patina_eval_inner(b, wo, wi, xo);
    let pdf = patina_pdf_inner(b, wo, wi, probs);
    if !(pdf > 0.0 && patina_is_finite(pdf)) {
        return s;
    }
    s.f = f;
    s.pdf = pdf;
    s.weight = f * (wi.z / pdf);
    s.ok = true;
    return s;
}
