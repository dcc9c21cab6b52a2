// patina-wgsl part 3 of 4: Fresnel terms, the GGX and Phong lobes and the samplers
// (patina-core's bsdf/fresnel.rs, microfacet.rs, phong.rs, sampling.rs).

#define_import_path patina::lobes
#import patina::types::{PATINA_ALPHA_MIN, PATINA_F32_MIN_POSITIVE, PATINA_FRAC_1_PI, PATINA_SHAPE_PHONG, PATINA_TAU}

/// True unless x is infinite or NaN (read from the bits: WGSL lets compilers assume finite
/// arithmetic, so comparisons cannot be trusted to catch NaN).
fn patina_is_finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

/// v / |v|, or `fallback` where that is not finite (glam's normalize_or).
fn patina_normalize_or(v: vec3<f32>, fallback: vec3<f32>) -> vec3<f32> {
    let rcp = 1.0 / sqrt(dot(v, v));
    if patina_is_finite(rcp) && rcp > 0.0 {
        return v * rcp;
    }
    return fallback;
}

/// Exact unpolarised dielectric Fresnel, eta = n_below / n_above (Born & Wolf §1.5).
fn patina_fresnel_dielectric(cos_i: f32, eta: f32) -> f32 {
    let c = clamp(cos_i, 0.0, 1.0);
    let g2 = eta * eta - 1.0 + c * c;
    if !(g2 > 0.0) {
        return 1.0;
    }
    let g = sqrt(g2);
    let e2c = eta * eta * c;
    let a = c - g;
    let b = c + g;
    let p = e2c - g;
    let q = e2c + g;
    let aq = a * q;
    let pb = p * b;
    let bq = b * q;
    return min(0.5 * (aq * aq + pb * pb) / max(bq * bq, PATINA_F32_MIN_POSITIVE), 1.0);
}

/// Schlick's approximation F0 + (1 - F0)(1 - cos)^5.
fn patina_fresnel_schlick(cos_i: f32, f0: f32) -> f32 {
    let m = 1.0 - clamp(cos_i, 0.0, 1.0);
    let m2 = m * m;
    return f0 + (1.0 - f0) * (m2 * m2 * m);
}

/// Conductor Fresnel from the constants η² - κ² (a) and 4 η² κ² (b), per channel.
fn patina_fresnel_conductor(cos_i: f32, a_: vec3<f32>, b_: vec3<f32>) -> vec3<f32> {
    let c = clamp(cos_i, 0.0, 1.0);
    let c2 = c * c;
    let s2 = 1.0 - c2;
    let s4 = s2 * s2;
    let two_c = 2.0 * c;
    let t0 = a_ - s2;
    let a2b2 = sqrt(t0 * t0 + b_);
    let a = sqrt(max(0.5 * (a2b2 + t0), vec3<f32>(0.0)));
    let t1 = a2b2 + c2;
    let t2 = a * two_c;
    let t3 = a2b2 * c2 + s4;
    let t4 = t2 * s2;
    let f = (t1 - t2) * t3 / max((t1 + t2) * (t3 + t4), vec3<f32>(PATINA_F32_MIN_POSITIVE));
    return clamp(f, vec3<f32>(0.0), vec3<f32>(1.0));
}

/// A = sqrt(cos² + α² sin²), so that the Smith Λ = (A / cos - 1) / 2.
fn patina_ggx_a(cos_t: f32, alpha: f32) -> f32 {
    let c2 = cos_t * cos_t;
    return sqrt(c2 + alpha * alpha * max(1.0 - c2, 0.0));
}

/// GGX value D G2 / (4 cos θo cos θi) (height-correlated Smith) in x, and the density of
/// patina_ggx_sample in y; h is the unit half vector.
fn patina_ggx_eval_pdf(wo: vec3<f32>, wi: vec3<f32>, h: vec3<f32>, alpha: f32) -> vec2<f32> {
    let a2 = alpha * alpha;
    let c2 = h.z * h.z;
    let t = c2 * (a2 - 1.0) + 1.0;
    let k = 0.5 * a2 * PATINA_FRAC_1_PI;
    let t2 = t * t;
    let ao = patina_ggx_a(wo.z, alpha);
    let ai = patina_ggx_a(wi.z, alpha);
    let f = k / max(t2 * (ao * wi.z + ai * wo.z), PATINA_F32_MIN_POSITIVE);
    let pdf = k / max(t2 * (wo.z + ao), PATINA_F32_MIN_POSITIVE);
    return vec2<f32>(f, pdf);
}

/// Visible-normal sampling with spherical caps (Dupuy & Benyoub 2023), then reflection.
fn patina_ggx_sample(wo: vec3<f32>, alpha: f32, u: vec2<f32>) -> vec3<f32> {
    let v = patina_normalize_or(vec3<f32>(wo.x * alpha, wo.y * alpha, wo.z), vec3<f32>(0.0, 0.0, 1.0));
    let phi = PATINA_TAU * u.x;
    let s = sin(phi);
    let c = cos(phi);
    let z = (1.0 - u.y) * (1.0 + v.z) - v.z;
    let sin_t = sqrt(clamp(1.0 - z * z, 0.0, 1.0));
    let hs = vec3<f32>(sin_t * c, sin_t * s, z) + v;
    let h = patina_normalize_or(vec3<f32>(hs.x * alpha, hs.y * alpha, max(hs.z, 0.0)), vec3<f32>(0.0, 0.0, 1.0));
    return 2.0 * dot(wo, h) * h - wo;
}

/// 2/α² - 2, the Phong exponent with GGX roughness α's peak (Walter et al. 2007).
fn patina_alpha_to_phong(alpha: f32) -> f32 {
    let a = max(alpha, PATINA_ALPHA_MIN);
    return max(2.0 / (a * a) - 2.0, 0.0);
}

/// sqrt(2 / (e + 2)), the inverse of patina_alpha_to_phong.
fn patina_phong_to_alpha(e: f32) -> f32 {
    return clamp(sqrt(2.0 / (max(e, 0.0) + 2.0)), PATINA_ALPHA_MIN, 1.0);
}

fn patina_mirror(w: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(-w.x, -w.y, w.z);
}

/// Orthonormal basis completing n (Duff et al. 2017).
fn patina_basis_t(n: vec3<f32>) -> vec3<f32> {
    let sign = select(1.0, -1.0, (bitcast<u32>(n.z) & 0x80000000u) != 0u);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    return vec3<f32>(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
}

fn patina_basis_b(n: vec3<f32>) -> vec3<f32> {
    let sign = select(1.0, -1.0, (bitcast<u32>(n.z) & 0x80000000u) != 0u);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    return vec3<f32>(b, sign + n.y * n.y * a, -n.y);
}

/// Normalised modified Phong (Lafortune & Willems 1994): value in x, sampling density in y.
fn patina_phong_eval_pdf(wo: vec3<f32>, wi: vec3<f32>, e: f32) -> vec2<f32> {
    let c = dot(patina_mirror(wo), wi);
    if !(c > 0.0) {
        return vec2<f32>(0.0);
    }
    let p = pow(min(c, 1.0), e);
    let k = 0.5 * PATINA_FRAC_1_PI * p;
    return vec2<f32>((e + 2.0) * k, (e + 1.0) * k);
}

/// A direction around the mirror of wo with density (e + 1)/(2π) cos^e.
fn patina_phong_sample(wo: vec3<f32>, e: f32, u: vec2<f32>) -> vec3<f32> {
    let r = patina_mirror(wo);
    let ux = clamp(u.x, 0.0, 1.0);
    // pow(0, y) is undefined in WGSL; its limit is 0 for y > 0.
    var cos_a = 0.0;
    if ux > 0.0 {
        cos_a = pow(ux, 1.0 / (e + 1.0));
    }
    let sin_a = sqrt(max(1.0 - cos_a * cos_a, 0.0));
    let phi = PATINA_TAU * u.y;
    let s = sin(phi);
    let c = cos(phi);
    let t = patina_basis_t(r);
    let b = patina_basis_b(r);
    return patina_normalize_or(t * (sin_a * c) + b * (sin_a * s) + r * cos_a, r);
}

/// Cosine-weighted hemisphere (Malley's method).
fn patina_cosine_hemisphere(u: vec2<f32>) -> vec3<f32> {
    let r2 = clamp(u.x, 0.0, 1.0);
    let r = sqrt(r2);
    let phi = PATINA_TAU * u.y;
    return vec3<f32>(r * cos(phi), r * sin(phi), sqrt(1.0 - r2));
}

/// Lobe value (x) and density (y) for a shape kind and parameter.
fn patina_shape_eval_pdf(kind: u32, param: f32, wo: vec3<f32>, wi: vec3<f32>, h: vec3<f32>) -> vec2<f32> {
    if kind == PATINA_SHAPE_PHONG {
        return patina_phong_eval_pdf(wo, wi, param);
    }
    return patina_ggx_eval_pdf(wo, wi, h, param);
}

fn patina_shape_sample(kind: u32, param: f32, wo: vec3<f32>, u: vec2<f32>) -> vec3<f32> {
    if kind == PATINA_SHAPE_PHONG {
        return patina_phong_sample(wo, param, u);
    }
    return patina_ggx_sample(wo, param, u);
}
