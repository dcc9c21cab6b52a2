//! Fitting the glTF metallic-roughness BRDF to the layered patina BSDF at given thicknesses.
//!
//! # Objective
//!
//! For a fixed set of direction pairs `(ωo, ωi)` ([`Directions::standard`]), the reflected
//! radiance towards `ωo` of a surface lit by a unit-irradiance directional light from `ωi` is
//! `L = f(ωo, ωi) cos θi`. The fit chooses one [`GltfMaterial`] (base colour per channel, one
//! metallic, one roughness, and one grey dielectric reflectance at normal incidence `f0`, which
//! the export writes through `KHR_materials_ior` and `KHR_materials_specular`) minimising
//!
//! ```text
//! E = Σ_pairs Σ_channels (f_layered(ωo, ωi) cos θi - f_gltf(ωo, ωi) cos θi)²
//! ```
//!
//! with all pairs weighted equally, plus, per view, the square of the directional-albedo
//! difference (`Σ_k (2π / K) Δ(f cos θi)` over the view's hemisphere quadrature) with weight 61
//! (the view's pair count): a constant sky lights a surface by its albedo, so a bias there
//! would show everywhere. The reported **relative residual** is `sqrt(E / E₀)`, `E₀` the same
//! sum with the glTF term set to 0 (0 = exact; 0.1 = a 10 % RMS radiance error).
//!
//! The pairs: views at 0°, 20°, 40°, 60° and 75° from the normal; for each, 48 light
//! directions on a hemisphere quadrature (6 rings uniform in `cos θi` × 8 azimuths, the
//! diffuse response and the albedo) and 13 around the mirror direction (half vectors at 0°,
//! 4°, 9°, 16° and 26° off the normal, 3 azimuths each: the highlight's height and width).
//! Both BSDFs are isotropic, so one view azimuth suffices.
//!
//! # Method
//!
//! The glTF BRDF is affine in the base colour for fixed metallic `m`, roughness `ρ` and
//! dielectric `f0` (`f = a + b c`, see [`crate::brdf::terms`]), so for each `(m, ρ, f0)` the
//! best colour is a closed-form least-squares solution per channel, clamped to `[0, 1]`
//! (variable projection). The sums that solution needs are bilinear in `m` and `f0`, so they are
//! taken once per roughness (one pass over the pairs) and each `(m, f0)` then costs a handful of
//! multiplications. The remaining three-dimensional search is a coarse grid followed by a
//! pattern search ([`fit_direct`], about a millisecond).
//!
//! `f0` is searched in `[0, F0_MAX]` ([`F0_MAX`] = 0.25, an interface index up to 3): the core
//! model's fixed 0.04 (index 1.5) cannot express a mineral film's own gloss over its coloured
//! body (a porous cuprite film reflects about 0.11 at normal incidence), and the fit would trade
//! that gloss for metallic, tinting the specular with the body colour.
//!
//! Thicknesses vary per texel, so a full search per texel would cost seconds per megatexel.
//! [`ThicknessGrid`] runs the full search once per node of a grid over the thickness space
//! (per layer `u = ln(1 + d / 0.05 µm)`, so the thin-film range, where the optics change
//! fastest, gets the most nodes), and each texel interpolates `(m, ρ)` multilinearly from its
//! cell and re-solves its colour in closed form against its own layered BSDF: a few dozen
//! microseconds per texel, and every texel's residual is that of the material it is given.

use glam::Vec3;
use patina_core::bsdf::{LayeredMaterial, Vec3s, LANES, MAX_LAYERS};

use crate::brdf::{microfacet, GltfMaterial, ROUGHNESS_MIN};

/// The largest dielectric `f0` the fit considers: an interface index of 3, above every patina
/// mineral's.
pub const F0_MAX: f32 = 0.25;

/// The direction pairs of the objective, in the local shading frame.
#[derive(Clone, Debug)]
pub struct Directions {
    pairs: Vec<(Vec3, Vec3)>,
    /// The same pairs in batches of [`LANES`] for the lane-wise BSDF; lanes past the last
    /// pair hold `(+z, +z)` (evaluated, not read).
    batches: Vec<(Vec3s, Vec3s)>,
    /// Per view: the range of its hemisphere-quadrature pairs (weight `2π / count` each turns
    /// `Σ f cos θi` into the directional albedo).
    albedo_groups: Vec<core::ops::Range<usize>>,
}

/// Rings (uniform in `cos θi`) and azimuths of each view's hemisphere quadrature.
const RINGS: usize = 6;
const AZIMUTHS: usize = 8;
/// Weight of a view's albedo row against one pair's row: the albedo difference counts as much
/// as a radiance difference of the same size at every pair of the view (the sky's share of a
/// render is the albedo, so a bias there shows everywhere).
const ALBEDO_WEIGHT2: f64 = 61.0;

fn spherical(theta: f32, phi: f32) -> Vec3 {
    Vec3::new(
        theta.sin() * phi.cos(),
        theta.sin() * phi.sin(),
        theta.cos(),
    )
}

impl Directions {
    /// The pairs described in the [module documentation](self) (305 pairs).
    #[must_use]
    pub fn standard() -> Self {
        let mut pairs = Vec::new();
        let mut albedo_groups = Vec::new();
        for view in [0.0f32, 20.0, 40.0, 60.0, 75.0] {
            let wo = spherical(view.to_radians(), 0.0);
            let start = pairs.len();
            for ring in 0..RINGS {
                let mu = (ring as f32 + 0.5) / RINGS as f32;
                for j in 0..AZIMUTHS {
                    let phi = ((j as f32 + 0.5 * (ring % 2) as f32) / AZIMUTHS as f32)
                        * core::f32::consts::TAU;
                    pairs.push((wo, spherical(mu.acos(), phi)));
                }
            }
            albedo_groups.push(start..pairs.len());
            for (k, th) in [0.0f32, 4.0, 9.0, 16.0, 26.0].into_iter().enumerate() {
                let azimuths: &[f32] = if k == 0 { &[0.0] } else { &[0.0, 90.0, 180.0] };
                for &ph in azimuths {
                    let h = spherical(th.to_radians(), ph.to_radians());
                    let wi = 2.0 * wo.dot(h) * h - wo;
                    // Keep the highlight samples above the horizon (grazing views lose some).
                    let wi = if wi.z > 0.02 {
                        wi
                    } else {
                        Vec3::new(wi.x, wi.y, 0.02).normalize()
                    };
                    pairs.push((wo, wi.normalize()));
                }
            }
        }
        let batches = pairs
            .chunks(LANES)
            .map(|c| {
                let pair = |l: usize| c.get(l).copied().unwrap_or((Vec3::Z, Vec3::Z));
                (Vec3s::from_fn(|l| pair(l).0), Vec3s::from_fn(|l| pair(l).1))
            })
            .collect();
        Directions {
            pairs,
            batches,
            albedo_groups,
        }
    }

    /// The `(ωo, ωi)` pairs.
    #[must_use]
    pub fn pairs(&self) -> &[(Vec3, Vec3)] {
        &self.pairs
    }

    /// The glTF lobe's `(V D, S)` at every pair for `roughness` (`None` below the horizon).
    fn lobes(&self, roughness: f32) -> Vec<Option<(f32, f32)>> {
        self.pairs
            .iter()
            .map(|&(wo, wi)| microfacet(wo, wi, roughness))
            .collect()
    }

    /// The layered BSDF's reflected radiance `f cos θi` at every pair, for `thickness` (µm,
    /// bottom first).
    ///
    /// Eight pairs per call of the lane-wise BSDF, every lane at `thickness`: bit for bit
    /// `model.at(thickness)` and one `eval` per pair.
    #[must_use]
    pub fn targets(&self, model: &LayeredMaterial<Vec3>, thickness: &[f32]) -> Vec<Vec3> {
        let bsdf = model.at_lanes(&core::array::from_fn(|i| {
            [thickness.get(i).copied().unwrap_or(0.0); LANES]
        }));
        let mut out = Vec::with_capacity(self.pairs.len());
        for (wo, wi) in &self.batches {
            let f = bsdf.eval(wo, wi);
            let len = (self.pairs.len() - out.len()).min(LANES);
            out.extend((0..len).map(|l| f.get(l) * wi.z[l]));
        }
        out
    }
}

/// What the fit reproduces: the reflected radiance `f cos θi` at every pair of a
/// [`Directions`] for given layer thicknesses (µm, bottom first). A [`LayeredMaterial`] is its
/// own BSDF; [`FilmStripped`] is one with its thin film's tint taken out.
pub trait FitTarget: Sync {
    /// Number of layers (the thickness space's dimension).
    fn layer_count(&self) -> usize;
    /// `f cos θi` at every pair of `dirs`.
    fn targets(&self, dirs: &Directions, thickness: &[f32]) -> Vec<Vec3>;
}

impl FitTarget for LayeredMaterial<Vec3> {
    fn layer_count(&self) -> usize {
        LayeredMaterial::layer_count(self)
    }

    fn targets(&self, dirs: &Directions, thickness: &[f32]) -> Vec<Vec3> {
        dirs.targets(self, thickness)
    }
}

/// A material with a thin film ([`LayeredMaterial::with_thin_film`]) as the base of glTF's
/// `KHR_materials_iridescence`: its BSDF `(1 - c) f_layers + c F_metal tint D G / (4 μo μi)`
/// with the film's tint set to 1, i.e. `(1 - c) f_layers + c f_metal`, `f_metal` the bare
/// metal's own lobe (which is exactly the film term without its tint).
///
/// That is what the glTF material under the film has to be: glTF's iridescence replaces a
/// metal's Fresnel term by the film's in the share `c` it is given (`iridescence_strength`)
/// and computes the film's reflectance from the base colour as the metal's `F0`, so where
/// the film is fully coherent the base must be the bare metal (not the layers' incoherent
/// estimate of the same thin oxide), and where it fades the layers take over as in the CPU
/// BSDF. Fitting to the BSDF with the film would count the film twice.
#[derive(Clone, Copy, Debug)]
pub struct FilmStripped<'a> {
    /// The material with its film (for the film's weight `c`).
    pub model: &'a LayeredMaterial<Vec3>,
    /// The same material without it ([`LayeredMaterial::without_thin_film`]).
    pub free: &'a LayeredMaterial<Vec3>,
}

impl FitTarget for FilmStripped<'_> {
    fn layer_count(&self) -> usize {
        self.model.layer_count()
    }

    fn targets(&self, dirs: &Directions, thickness: &[f32]) -> Vec<Vec3> {
        let layers = dirs.targets(self.free, thickness);
        match self.model.at(thickness).thin_film() {
            Some((_, c)) => {
                let metal = dirs.targets(self.free, &[]);
                layers
                    .iter()
                    .zip(metal)
                    .map(|(&l, m)| (1.0 - c) * l + c * m)
                    .collect()
            }
            None => layers,
        }
    }
}

/// A fitted material and how well it matches.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fit {
    /// The glTF material.
    pub material: GltfMaterial,
    /// Relative RMS radiance residual (see the [module documentation](self)).
    pub residual: f32,
}

/// The least-squares sums of one set of targets against the glTF lobe at one roughness, from
/// which the best colour and its residual follow in closed form for any metallic `m` and
/// dielectric `f0`.
///
/// With `f90 = 1` the two parts of the BRDF ([`crate::brdf::terms_of_lobe`]) are bilinear in
/// `(m, f0)`: `a = V D S + (1 - m) f0 V D (1 - S)` and
/// `b = (1 - m)(1 - f0)(1 - S) / π + m V D (1 - S)`. So every row of the problem is
/// `a = α · A`, `b = β · B` with per-pair bases `A`, `B` that depend on the roughness only and
/// coefficients `α = (1, (1 - m) f0)`, `β = ((1 - m)(1 - f0), m)`, and each sum the solve
/// needs is a small quadratic form in `α` and `β` over sums of the bases taken once per
/// roughness. The search then costs one pass over the pairs per roughness instead of one per
/// `(m, ρ, f0)` it tries.
#[derive(Clone, Copy, Debug)]
struct Moments {
    /// `Σ w A_i A_j` as `[00, 01, 11]`.
    aa: [f64; 3],
    /// `Σ w A_i B_j` as `[00, 01, 10, 11]`.
    ab: [f64; 4],
    /// `Σ w B_i B_j` as `[00, 01, 11]`.
    bb: [f64; 3],
    /// Per channel `Σ w y A_i`.
    ya: [[f64; 2]; 3],
    /// Per channel `Σ w y B_j`.
    yb: [[f64; 2]; 3],
    /// Per channel `Σ w y²`.
    yy: [f64; 3],
}

impl Moments {
    /// The sums for targets `y` (from [`Directions::targets`]) against `lobes` (from
    /// `dirs.lobes(roughness)`): one row per pair, plus one albedo row per view.
    fn new(dirs: &Directions, y: &[Vec3], lobes: &[Option<(f32, f32)>]) -> Self {
        let mut m = Moments {
            aa: [0.0; 3],
            ab: [0.0; 4],
            bb: [0.0; 3],
            ya: [[0.0; 2]; 3],
            yb: [[0.0; 2]; 3],
            yy: [0.0; 3],
        };
        let mut group = 0;
        let mut acc = ([0.0f64; 2], [0.0f64; 2], [0.0f64; 3]);
        for (k, ((&(_, wi), y), lobe)) in dirs.pairs.iter().zip(y).zip(lobes).enumerate() {
            let (a, b) = lobe.map_or(([0.0; 2], [0.0; 2]), |(vd, s)| {
                let (vd, s, cos) = (f64::from(vd), f64::from(s), f64::from(wi.z));
                (
                    [vd * s * cos, vd * (1.0 - s) * cos],
                    [
                        (1.0 - s) * core::f64::consts::FRAC_1_PI * cos,
                        vd * (1.0 - s) * cos,
                    ],
                )
            });
            let yv = [f64::from(y.x), f64::from(y.y), f64::from(y.z)];
            m.add_row(a, b, yv, 1.0);
            if let Some(g) = dirs.albedo_groups.get(group) {
                if g.contains(&k) {
                    for i in 0..2 {
                        acc.0[i] += a[i];
                        acc.1[i] += b[i];
                    }
                    for (s, v) in acc.2.iter_mut().zip(yv) {
                        *s += v;
                    }
                    if k + 1 == g.end {
                        let q = core::f64::consts::TAU / g.len() as f64;
                        let scale = |v: [f64; 2]| v.map(|x| x * q);
                        m.add_row(
                            scale(acc.0),
                            scale(acc.1),
                            acc.2.map(|v| v * q),
                            ALBEDO_WEIGHT2,
                        );
                        acc = ([0.0; 2], [0.0; 2], [0.0; 3]);
                        group += 1;
                    }
                }
            }
        }
        m
    }

    /// Adds one row `(a = α · A, b = β · B, y)` with weight `w`.
    fn add_row(&mut self, a: [f64; 2], b: [f64; 2], y: [f64; 3], w: f64) {
        self.aa[0] += w * a[0] * a[0];
        self.aa[1] += w * a[0] * a[1];
        self.aa[2] += w * a[1] * a[1];
        self.ab[0] += w * a[0] * b[0];
        self.ab[1] += w * a[0] * b[1];
        self.ab[2] += w * a[1] * b[0];
        self.ab[3] += w * a[1] * b[1];
        self.bb[0] += w * b[0] * b[0];
        self.bb[1] += w * b[0] * b[1];
        self.bb[2] += w * b[1] * b[1];
        for (((ya, yb), yy), yc) in self
            .ya
            .iter_mut()
            .zip(&mut self.yb)
            .zip(&mut self.yy)
            .zip(y)
        {
            for ((sa, sb), (ai, bi)) in ya.iter_mut().zip(yb.iter_mut()).zip(a.iter().zip(&b)) {
                *sa += w * yc * ai;
                *sb += w * yc * bi;
            }
            *yy += w * yc * yc;
        }
    }

    /// The best colour for `metallic`, `roughness` (the one these sums were taken at) and
    /// `f0`, clamped to `[0, 1]` per channel, and its residual divided by the targets' own sum
    /// of squares.
    fn solve(&self, metallic: f32, roughness: f32, f0: f32) -> (GltfMaterial, f32) {
        let (m, f) = (f64::from(metallic), f64::from(f0));
        let alpha = [1.0, (1.0 - m) * f];
        let beta = [(1.0 - m) * (1.0 - f), m];
        let quad = |s: &[f64; 3], v: [f64; 2]| {
            v[0] * v[0] * s[0] + 2.0 * v[0] * v[1] * s[1] + v[1] * v[1] * s[2]
        };
        let saa = quad(&self.aa, alpha);
        let sbb = quad(&self.bb, beta);
        let sab = alpha[0] * (beta[0] * self.ab[0] + beta[1] * self.ab[1])
            + alpha[1] * (beta[0] * self.ab[2] + beta[1] * self.ab[3]);
        let mut colour = [0.0f32; 3];
        let mut err = 0.0f64;
        for (c, out) in colour.iter_mut().enumerate() {
            let sya = alpha[0] * self.ya[c][0] + alpha[1] * self.ya[c][1];
            let syb = beta[0] * self.yb[c][0] + beta[1] * self.yb[c][1];
            let x = if sbb > 0.0 {
                ((syb - sab) / sbb).clamp(0.0, 1.0)
            } else {
                0.0
            };
            *out = x as f32;
            err += self.yy[c] - 2.0 * (sya + x * syb) + saa + 2.0 * x * sab + x * x * sbb;
        }
        (
            GltfMaterial::with_dielectric_f0(colour, metallic, roughness, f0),
            (err.max(0.0) / self.yy.iter().sum::<f64>().max(f64::MIN_POSITIVE)) as f32,
        )
    }
}

fn relative(err: f32, y: &[Vec3]) -> f32 {
    // `solve` returns the residual already divided by the targets' own sum of squares.
    if y.iter().any(|v| v.length_squared() > 0.0) {
        err.sqrt()
    } else {
        0.0
    }
}

/// The full search for one set of radiance targets `y` (from [`Directions::targets`]).
#[must_use]
pub fn fit_targets(dirs: &Directions, y: &[Vec3]) -> Fit {
    let mut best = (f32::INFINITY, [0.0f32, 0.5, 0.04], None);
    for j in 0..12 {
        let r = ROUGHNESS_MIN + (1.0 - ROUGHNESS_MIN) * j as f32 / 11.0;
        let moments = Moments::new(dirs, y, &dirs.lobes(r));
        for i in 0..=8 {
            let m = i as f32 / 8.0;
            for f0 in [0.0, 0.04, 0.08, 0.13, 0.19, F0_MAX] {
                let (mat, e) = moments.solve(m, r, f0);
                if e < best.0 {
                    best = (e, [m, r, f0], Some(mat));
                }
            }
        }
    }
    // Pattern search: the 26 neighbours at the current step; halve the step when none
    // improves. Deterministic (fixed order, strict improvement).
    let lo = [0.0, ROUGHNESS_MIN, 0.0];
    let hi = [1.0, 1.0, F0_MAX];
    let mut step = [0.0625f32, 0.045, 0.025];
    for _ in 0..160 {
        if step[0] < 0.0005 && step[1] < 0.0003 && step[2] < 0.0002 {
            break;
        }
        let mut moved = false;
        // The neighbours' three roughness values, the sums of each taken once.
        let centre = best.1;
        let moments: [_; 3] = core::array::from_fn(|d| {
            let r = (centre[1] + (d as f32 - 1.0) * step[1]).clamp(lo[1], hi[1]);
            Moments::new(dirs, y, &dirs.lobes(r))
        });
        for k in 0..27 {
            if k == 13 {
                continue;
            }
            let dk = [k % 3, k / 3 % 3, k / 9];
            let mut p = centre;
            for a in 0..3 {
                p[a] = (p[a] + (dk[a] as f32 - 1.0) * step[a]).clamp(lo[a], hi[a]);
            }
            let (mat, e) = moments[dk[1]].solve(p[0], p[1], p[2]);
            if e < best.0 {
                best = (e, p, Some(mat));
                moved = true;
            }
        }
        if !moved {
            for s in &mut step {
                *s *= 0.5;
            }
        }
    }
    let material = best.2.unwrap_or(GltfMaterial::core([0.0; 3], 0.0, 0.5));
    Fit {
        material,
        residual: relative(best.0, y),
    }
}

/// The full search at one thickness combination (µm, bottom first).
#[must_use]
pub fn fit_direct<T: FitTarget + ?Sized>(dirs: &Directions, model: &T, thickness: &[f32]) -> Fit {
    fit_targets(dirs, &model.targets(dirs, thickness))
}

/// The colour solved in closed form for given `metallic`, `roughness` and dielectric `f0`, and
/// its residual.
#[must_use]
pub fn fit_colour<T: FitTarget + ?Sized>(
    dirs: &Directions,
    model: &T,
    thickness: &[f32],
    metallic: f32,
    roughness: f32,
    f0: f32,
) -> Fit {
    let y = model.targets(dirs, thickness);
    let (material, e) =
        Moments::new(dirs, &y, &dirs.lobes(roughness)).solve(metallic, roughness, f0);
    Fit {
        material,
        residual: relative(e, &y),
    }
}

/// Thickness scale of the grid's axes: `u = ln(1 + d / D0)`.
const D0_UM: f32 = 0.05;

/// Full fits on a grid over the thickness space, interpolated per texel (see the
/// [module documentation](self)).
#[derive(Clone, Debug)]
pub struct ThicknessGrid {
    layers: usize,
    nodes_per_axis: usize,
    /// `u` of the last node, per layer.
    u_max: [f32; MAX_LAYERS],
    /// `(metallic, roughness, f0)` per node, layer 0 varying fastest.
    nodes: Vec<[f32; 3]>,
}

impl ThicknessGrid {
    /// Nodes per axis for a stack of `layers` layers: more for fewer layers, so the grid stays
    /// a few hundred full fits.
    #[must_use]
    pub fn nodes_per_axis(layers: usize) -> usize {
        match layers {
            0 => 1,
            1 => 33,
            2 => 17,
            3 => 7,
            _ => 5,
        }
    }

    /// Fits every node for thicknesses up to `max_thickness[i]` µm per layer (bottom first; one
    /// entry per layer of `model`). Runs the node fits in parallel; the result does not depend
    /// on the thread count.
    #[must_use]
    pub fn build<T: FitTarget + ?Sized>(
        dirs: &Directions,
        model: &T,
        max_thickness: &[f32],
    ) -> Self {
        use rayon::prelude::*;
        let layers = model.layer_count().min(MAX_LAYERS);
        let n = Self::nodes_per_axis(layers);
        let mut u_max = [0.0f32; MAX_LAYERS];
        for (i, u) in u_max.iter_mut().enumerate().take(layers) {
            let d = max_thickness.get(i).copied().unwrap_or(0.0);
            let d = if d.is_finite() && d > 0.0 { d } else { 0.0 };
            *u = (d / D0_UM).ln_1p();
        }
        let count = n.pow(layers as u32);
        let nodes = (0..count)
            .into_par_iter()
            .map(|index| {
                let mut d = [0.0f32; MAX_LAYERS];
                let mut rest = index;
                for (l, dl) in d.iter_mut().enumerate().take(layers) {
                    let k = rest % n;
                    rest /= n;
                    let u = if n > 1 {
                        u_max[l] * k as f32 / (n - 1) as f32
                    } else {
                        0.0
                    };
                    *dl = D0_UM * u.exp_m1();
                }
                let f = fit_direct(dirs, model, &d[..layers]);
                [
                    f.material.metallic,
                    f.material.roughness,
                    f.material.dielectric_f0()[0],
                ]
            })
            .collect();
        ThicknessGrid {
            layers,
            nodes_per_axis: n,
            u_max,
            nodes,
        }
    }

    /// Number of full fits the grid holds.
    #[must_use]
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// `(metallic, roughness, f0)` interpolated multilinearly at `thickness` (clamped to the
    /// grid).
    #[must_use]
    pub fn interpolate(&self, thickness: &[f32]) -> (f32, f32, f32) {
        let n = self.nodes_per_axis;
        let mut base = 0usize;
        let mut stride = 1usize;
        let mut frac = [0.0f32; MAX_LAYERS];
        let mut strides = [0usize; MAX_LAYERS];
        for l in 0..self.layers {
            let d = thickness.get(l).copied().unwrap_or(0.0);
            let d = if d.is_finite() && d > 0.0 { d } else { 0.0 };
            let pos = if self.u_max[l] > 0.0 && n > 1 {
                ((d / D0_UM).ln_1p() / self.u_max[l] * (n - 1) as f32).clamp(0.0, (n - 1) as f32)
            } else {
                0.0
            };
            let k = (pos.floor() as usize).min(n.saturating_sub(2));
            frac[l] = if n > 1 { pos - k as f32 } else { 0.0 };
            base += k * stride;
            strides[l] = stride;
            stride *= n;
        }
        let (mut m, mut r, mut f0) = (0.0f32, 0.0f32, 0.0f32);
        for corner in 0..(1usize << self.layers) {
            let mut w = 1.0f32;
            let mut index = base;
            for l in 0..self.layers {
                if corner >> l & 1 == 1 {
                    w *= frac[l];
                    if n > 1 {
                        index += strides[l];
                    }
                } else {
                    w *= 1.0 - frac[l];
                }
            }
            if w > 0.0 {
                let [nm, nr, nf] = self.nodes[index];
                m += w * nm;
                r += w * nr;
                f0 += w * nf;
            }
        }
        (
            m.clamp(0.0, 1.0),
            r.clamp(ROUGHNESS_MIN, 1.0),
            f0.clamp(0.0, F0_MAX),
        )
    }

    /// The texel fit at `thickness`: interpolated metallic, roughness and `f0`, colour in
    /// closed form.
    #[must_use]
    pub fn fit<T: FitTarget + ?Sized>(
        &self,
        dirs: &Directions,
        model: &T,
        thickness: &[f32],
    ) -> Fit {
        let (m, r, f0) = self.interpolate(thickness);
        fit_colour(dirs, model, thickness, m, r, f0)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use patina_core::bsdf::{SpecularCoupling, Substrate};
    use patina_core::materials;

    /// Copper under cuprite and brochantite, Physical coupling: the statue's stack.
    pub(crate) fn statue_model() -> LayeredMaterial<Vec3> {
        LayeredMaterial::new(
            materials::copper().substrate(),
            &[
                materials::cuprite().layer(),
                materials::brochantite().layer(),
            ],
            SpecularCoupling::Physical,
        )
        .unwrap()
    }

    /// The closed form from per-roughness sums against the least-squares problem written out
    /// row by row with the BRDF's own `terms` (the pairs, then each view's albedo row), solved
    /// per channel in f64.
    #[test]
    fn lane_wise_targets_are_the_scalar_evaluations_bit_for_bit() {
        let dirs = Directions::standard();
        let plain = statue_model();
        let film = plain
            .clone()
            .with_thin_film(materials::cuprite_film())
            .unwrap();
        for model in [&plain, &film] {
            for d in [
                [0.0, 0.0],
                [0.03, 0.0],
                [0.2, 0.5],
                [0.4, 2.0],
                [5.0, 60.0],
                [f32::NAN, -1.0],
            ] {
                let bsdf = model.at(&d);
                let scalar: Vec<Vec3> = dirs
                    .pairs()
                    .iter()
                    .map(|&(wo, wi)| bsdf.eval(wo, wi) * wi.z)
                    .collect();
                let bits = |v: &[Vec3]| -> Vec<[u32; 3]> {
                    v.iter().map(|x| x.to_array().map(f32::to_bits)).collect()
                };
                assert_eq!(bits(&dirs.targets(model, &d)), bits(&scalar), "{d:?}");
            }
        }
    }

    #[test]
    fn per_roughness_sums_solve_the_row_by_row_problem() {
        let dirs = Directions::standard();
        let model = statue_model();
        let y = dirs.targets(&model, &[0.6, 7.0]);
        for (m, r, f0) in [
            (0.0f32, 0.3f32, 0.04f32),
            (0.35, 0.55, 0.11),
            (1.0, 0.12, 0.0),
            (0.8, 0.9, F0_MAX),
        ] {
            let mut rows: Vec<(f64, f64, [f64; 3], f64)> = Vec::new();
            for g in &dirs.albedo_groups {
                let mut sum = (0.0, 0.0, [0.0; 3]);
                for k in g.clone() {
                    let (wo, wi) = dirs.pairs[k];
                    let (a, b) = crate::brdf::terms(wo, wi, m, r, f0, 1.0);
                    let cos = f64::from(wi.z);
                    let row = (f64::from(a) * cos, f64::from(b) * cos);
                    let yk = y[k].as_dvec3().to_array();
                    rows.push((row.0, row.1, yk, 1.0));
                    sum.0 += row.0;
                    sum.1 += row.1;
                    for (s, v) in sum.2.iter_mut().zip(yk) {
                        *s += v;
                    }
                }
                let q = core::f64::consts::TAU / g.len() as f64;
                rows.push((sum.0 * q, sum.1 * q, sum.2.map(|v| v * q), ALBEDO_WEIGHT2));
                // The view's highlight pairs follow its hemisphere pairs.
                let end = dirs
                    .albedo_groups
                    .iter()
                    .find(|h| h.start > g.start)
                    .map_or(dirs.pairs.len(), |h| h.start);
                for (&(wo, wi), yk) in dirs.pairs[g.end..end].iter().zip(&y[g.end..end]) {
                    let (a, b) = crate::brdf::terms(wo, wi, m, r, f0, 1.0);
                    let cos = f64::from(wi.z);
                    rows.push((
                        f64::from(a) * cos,
                        f64::from(b) * cos,
                        yk.as_dvec3().to_array(),
                        1.0,
                    ));
                }
            }
            assert_eq!(rows.len(), dirs.pairs.len() + dirs.albedo_groups.len());
            let (mut err, mut total) = (0.0f64, 0.0f64);
            let mut colour = [0.0f64; 3];
            for (c, out) in colour.iter_mut().enumerate() {
                // Minimise Σ w (y - a - b x)² over x in [0, 1]: a convex parabola, so the
                // unconstrained minimum clamped.
                let num: f64 = rows.iter().map(|r| r.3 * r.1 * (r.2[c] - r.0)).sum();
                let den: f64 = rows.iter().map(|r| r.3 * r.1 * r.1).sum();
                let x = (num / den).clamp(0.0, 1.0);
                *out = x;
                err += rows
                    .iter()
                    .map(|r| r.3 * (r.2[c] - r.0 - r.1 * x).powi(2))
                    .sum::<f64>();
                total += rows.iter().map(|r| r.3 * r.2[c] * r.2[c]).sum::<f64>();
            }
            let (mat, e) = Moments::new(&dirs, &y, &dirs.lobes(r)).solve(m, r, f0);
            for (got, want) in mat.base_color.iter().zip(colour) {
                assert!(
                    (f64::from(*got) - want).abs() < 1e-5,
                    "({m}, {r}, {f0}): colour {got} vs {want}"
                );
            }
            let want = err / total;
            assert!(
                (f64::from(e) - want).abs() <= 1e-4 * want + 1e-9,
                "({m}, {r}, {f0}): residual {e} vs {want}"
            );
        }
    }

    #[test]
    fn recovers_a_glossy_gltf_material_exactly() {
        // Targets made by the glTF BRDF itself must be fitted back with a tiny residual and
        // the generating parameters (the objective's minimum is 0 there).
        let dirs = Directions::standard();
        // Half metal, half a dielectric with F0 0.09: both lobes carry enough of the signal for
        // metallic and F0 to be told apart.
        let truth = GltfMaterial::with_dielectric_f0([0.8, 0.45, 0.3], 0.5, 0.42, 0.09);
        let y: Vec<Vec3> = dirs
            .pairs()
            .iter()
            .map(|&(wo, wi)| truth.eval(wo, wi) * wi.z)
            .collect();
        let f = fit_targets(&dirs, &y);
        assert!(f.residual < 1e-3, "{f:?}");
        assert!((f.material.metallic - 0.5).abs() < 0.01, "{f:?}");
        assert!((f.material.roughness - 0.42).abs() < 0.005, "{f:?}");
        assert!(
            (f.material.dielectric_f0()[0] - 0.09).abs() < 0.005,
            "{f:?}"
        );
        for c in 0..3 {
            assert!(
                (f.material.base_color[c] - truth.base_color[c]).abs() < 0.01,
                "{f:?}"
            );
        }
    }

    #[test]
    fn lambertian_substrate_fits_a_rough_dielectric_of_its_albedo() {
        // A bare diffuse substrate is Lambertian, f = albedo / π. The glTF dielectric adds a
        // 4 % Fresnel lobe and takes (1 - F) off the diffuse, so the best fit is a
        // non-metal whose colour is close to the albedo and whose residual is a few percent.
        let albedo = Vec3::new(0.6, 0.3, 0.1);
        let model = LayeredMaterial::new(
            Substrate::Diffuse { albedo },
            &[],
            SpecularCoupling::Physical,
        )
        .unwrap();
        let dirs = Directions::standard();
        let f = fit_direct(&dirs, &model, &[]);
        assert!(f.material.metallic < 0.05, "{f:?}");
        assert!(f.residual < 0.08, "{f:?}");
        for c in 0..3 {
            assert!((f.material.base_color[c] - albedo[c]).abs() < 0.06, "{f:?}");
        }
    }

    #[test]
    fn bare_copper_is_a_metal_with_its_normal_incidence_reflectance() {
        // Bare copper (a conductor, GGX α = 0.15): a metal with roughness √α and base colour
        // its Fresnel reflectance at normal incidence, computed here from the complex IOR.
        let cu = materials::copper();
        let model = LayeredMaterial::new(cu.substrate(), &[], SpecularCoupling::Physical).unwrap();
        let dirs = Directions::standard();
        let f = fit_direct(&dirs, &model, &[]);
        assert!(f.material.metallic > 0.9, "{f:?}");
        assert!(
            (f.material.roughness - cu.alpha.sqrt()).abs() < 0.06,
            "{f:?}"
        );
        for c in 0..3 {
            let (n, k) = (cu.eta[c], cu.k[c]);
            let f0 = ((n - 1.0).powi(2) + k * k) / ((n + 1.0).powi(2) + k * k);
            assert!(
                (f.material.base_color[c] - f0).abs() < 0.05,
                "{c}: {f:?} vs {f0}"
            );
        }
        assert!(f.residual < 0.1, "{f:?}");
    }

    #[test]
    fn opaque_cuprite_film_is_a_grey_mirror_over_a_black_body() {
        // 20 µm of cuprite hides the copper (K >= 1.4 per µm), so the stack is the film's
        // interface (GGX α = 0.2, index 1.965) over its near-black body (R∞ ≈ 0.04 inside the
        // surface, of which Saunderson's escape lets out about a quarter). In glTF that is a
        // dielectric of the interface's F0 over a black base, or equally a metal whose base
        // colour is that F0 (the two BRDFs coincide when the diffuse base is black): either way
        // the specular reflectance at normal incidence is the interface's Fresnel reflectance,
        // computed here from the index, the diffuse albedo small, and the roughness √α.
        let cu2o = materials::cuprite();
        let patina_core::bsdf::Fresnel::Dielectric { ior } = cu2o.interface.fresnel else {
            panic!("cuprite's interface is a dielectric");
        };
        let patina_core::bsdf::Lobe::Ggx { alpha } = cu2o.interface.lobe else {
            panic!("cuprite's lobe is GGX");
        };
        let want_f0 = ((ior - 1.0) / (ior + 1.0)).powi(2);
        let model = statue_model();
        let dirs = Directions::standard();
        let f = fit_direct(&dirs, &model, &[20.0, 0.0]);
        let m = f.material.metallic;
        let dielectric = f.material.dielectric_f0();
        for (c, base) in f.material.base_color.into_iter().enumerate() {
            let specular_f0 = m * base + (1.0 - m) * dielectric[c];
            assert!(
                (specular_f0 - want_f0).abs() < 0.025,
                "{c}: {specular_f0} vs {want_f0}: {f:?}"
            );
            assert!((1.0 - m) * base < 0.02, "{c}: diffuse base {f:?}");
        }
        assert!((f.material.roughness - alpha.sqrt()).abs() < 0.08, "{f:?}");
        assert!(f.residual < 0.1, "{f:?}");
    }

    #[test]
    fn grid_interpolation_costs_little_against_the_full_fit() {
        let model = statue_model();
        let dirs = Directions::standard();
        let grid = ThicknessGrid::build(&dirs, &model, &[3.0, 40.0]);
        assert_eq!(grid.node_count(), 17 * 17);
        // Thicknesses off the nodes, spread over the range by a fixed low-discrepancy walk.
        let (mut direct, mut interp) = (0.0f32, 0.0f32);
        let count = 40;
        for i in 0..count {
            let a = (i as f32 * 0.618_034).fract();
            let b = (i as f32 * 0.414_214 + 0.3).fract();
            let d = [3.0 * a * a, 40.0 * b * b];
            direct += fit_direct(&dirs, &model, &d).residual;
            interp += grid.fit(&dirs, &model, &d).residual;
        }
        let (direct, interp) = (direct / count as f32, interp / count as f32);
        assert!(interp <= direct * 1.25 + 0.005, "{interp} vs {direct}");
    }

    #[test]
    fn grid_nodes_reproduce_the_full_fit() {
        let model = statue_model();
        let dirs = Directions::standard();
        let grid = ThicknessGrid::build(&dirs, &model, &[3.0, 40.0]);
        // At a node, the interpolation returns the node's own full fit.
        let u = (40.0f32 / D0_UM).ln_1p() * 5.0 / 16.0;
        let d = [0.0, D0_UM * u.exp_m1()];
        let a = grid.fit(&dirs, &model, &d);
        let b = fit_direct(&dirs, &model, &d);
        assert!((a.material.metallic - b.material.metallic).abs() < 1e-4);
        assert!((a.material.roughness - b.material.roughness).abs() < 1e-4);
        assert!((a.residual - b.residual).abs() < 1e-4);
    }
}
