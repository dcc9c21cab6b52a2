// patina-wgsl part 2 of 4: Kubelka-Munk layers and their composition (patina-core's km.rs).

#define_import_path patina::km
#import patina::types::{PATINA_F32_MIN_POSITIVE, PatinaOptics}

/// (e^(-x), e^(-x) - 1) for x >= 0, both to a few ulp and without cancellation: Cody & Waite's
/// range reduction -x = n ln2 + r and a degree-7 Taylor polynomial of expm1(r), the same
/// reduction and polynomial patina-core uses, so that the GPU and the CPU round alike. The
/// built-in exp() is not enough: e^(-x) - 1 from it cancels for small x, and its accuracy is
/// left to the implementation.
struct PatinaExpNeg {
    e: vec3<f32>,
    e_minus_one: vec3<f32>,
}

fn patina_exp_neg(x: vec3<f32>) -> PatinaExpNeg {
    let LOG2_E = 1.44269504088896;
    // ln 2 split so that n * LN2_HI is exact for |n| < 2^9.
    let LN2_HI = 0.69314575;
    let LN2_LO = 1.4286068e-6;
    let y = max(-x, vec3<f32>(-88.0));
    let n = round(y * LOG2_E); // integer-valued, in [-127, 0]; ties to even, as on the CPU
    let r = (y - n * LN2_HI) - n * LN2_LO;
    let r2 = r * r;
    let r4 = r2 * r2;
    let q01 = r * (1.0 / 6.0) + 0.5;
    let q23 = r * (1.0 / 120.0) + 1.0 / 24.0;
    let q45 = r * (1.0 / 5040.0) + 1.0 / 720.0;
    let poly = q01 + r2 * q23 + r4 * q45;
    let p = r + r2 * poly;
    // 2^n from its bit pattern; n = -127 gives +0.0, flushing the tail to zero.
    let scale = bitcast<vec3<f32>>(vec3<u32>(vec3<i32>(n) + vec3<i32>(127)) << vec3<u32>(23u));
    return PatinaExpNeg(scale + scale * p, scale * p + (scale - 1.0));
}

/// The optical presence 1 - e^(-x) of an interface, x = d / d_quarter >= 0.
fn patina_presence(x: f32) -> f32 {
    return -patina_exp_neg(vec3<f32>(x)).e_minus_one.x;
}

/// The layer that is not there (identity of patina_over).
fn patina_optics_clear() -> PatinaOptics {
    return PatinaOptics(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(1.0));
}

/// An opaque substrate with diffuse reflectance r.
fn patina_optics_opaque(r: vec3<f32>) -> PatinaOptics {
    return PatinaOptics(r, r, vec3<f32>(0.0));
}

/// One layer with absorption k and scattering s per µm, d µm thick, in the stable form of
/// patina-core (no division by S, no overflow, exact limits). d below 1e-30 µm counts as 0: the
/// reflectance there is below 1e-30 S, and 1/d would overflow.
fn patina_layer_optics(k: vec3<f32>, s: vec3<f32>, d: f32) -> PatinaOptics {
    if !(d >= 1e-30) {
        return patina_optics_clear();
    }
    let recip_d = 1.0 / d;
    let beta = sqrt(k) * sqrt(k + s * 2.0);
    let x = beta * d;
    let ex = patina_exp_neg(x);
    let m = -ex.e_minus_one * (ex.e_minus_one + 2.0); // 1 - e^(-2x), no cancellation for small x
    let c = vec3<f32>(1.0) - m * 0.5; // cosh(x) e^(-x)
    let series = vec3<f32>(1.0) - x + x * x * (2.0 / 3.0);
    let small = x < vec3<f32>(1e-4);
    let num = select(beta * 2.0, vec3<f32>(recip_d), small);
    let den = select(m, series, small);
    let inv = vec3<f32>(1.0) / ((k + s) * den + c * num);
    let r = s * den * inv;
    let t = ex.e * num * inv;
    return PatinaOptics(r, r, t);
}

/// `a` laid on top of `b` (not commutative, associative thanks to r_below).
fn patina_over(a: PatinaOptics, b: PatinaOptics) -> PatinaOptics {
    let inv = vec3<f32>(1.0) / max(vec3<f32>(1.0) - a.r_below * b.r, vec3<f32>(PATINA_F32_MIN_POSITIVE));
    return PatinaOptics(
        min(a.r + a.t * a.t * b.r * inv, vec3<f32>(1.0)),
        min(b.r_below + b.t * b.t * a.r_below * inv, vec3<f32>(1.0)),
        min(a.t * b.t * inv, vec3<f32>(1.0)),
    );
}
