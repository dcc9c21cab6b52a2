//! The forward model: layer thicknesses to the colour a surface shows under diffuse light.
//!
//! A photograph or a scanned albedo texture records, per texel, how much of the light arriving
//! from everywhere comes back: the bihemispherical ("white-sky") albedo of the BSDF,
//!
//! ```text
//! A = (1/π) ∫∫ f(wo, wi) cos θo cos θi dωi dωo = ∫ ρ(wo) (cos θo / π) dωo,
//! ```
//!
//! with `ρ(wo) = ∫ f cos θi dωi` the directional albedo. patina-core's [`LayeredBsdf`](patina_core::LayeredBsdf) has no
//! closed form for it (the GGX lobes and their Fresnel terms are integrated numerically inside
//! the material), so it is computed here from the BSDF's own public `eval`, by a fixed
//! deterministic quadrature:
//!
//! - `wo`: [`MU_NODES`] Gauss-Legendre nodes in `μo = cos θo` on `[0, 1]`, the cosine weight
//!   `2 μo` folded into their weights (the BSDF is isotropic, so one azimuth suffices). The
//!   directional albedo rises steeply towards grazing (Fresnel), and as a function of the
//!   measure `μo²` it has a square-root edge there: the midpoint rule in `μo²` this replaced
//!   read 0.06-1.3% low with 6 strata, Gauss-Legendre in `μo` is within 0.07% with 4 nodes;
//! - `wi`: Hammersley points mapped by fixed densities, one per lobe shape the stack has (GGX
//!   visible-normal sampling at the roughness of the metal, of the cuprite and of the top
//!   interface, roughnesses within a factor [`ALPHA_MERGE`] of a smaller one sharing its
//!   density) plus the cosine density, combined with the balance heuristic (Veach & Guibas
//!   1995, multi-sample MIS). No density depends on the thicknesses, so the weight of every
//!   direction is a fixed number. (The couplings that widen buried lobes only widen them, and
//!   the cosine density covers the diffuse term.) With `wo` in the `xz` plane the integrand is
//!   symmetric under `y -> -y` and so is every density, so the points' azimuths span half a
//!   turn: each evaluation stands for a mirrored pair, twice the points for the same cost.
//!
//! Against a dense product Gauss-Legendre quadrature of the same `eval`
//! (`tests/forward_oracle.rs`, on 0-2 µm of cuprite under 0-40 µm of brochantite or black
//! crust, every coupling) the albedo is within 0.35% everywhere; its error averages under 0.1%
//! over the grid, -0.2% in green and blue for brochantite under the three historical couplings.
//!
//! The estimate is therefore a fixed linear functional of `f`: smooth in the thicknesses (no
//! sample flips lobe as they change), bit-identical on every run, and the same for the ground
//! truth the tests make and for the fit.

use glam::{Vec2, Vec3};
use patina_core::bsdf::{
    microfacet, sampling, F32s, LayeredMaterial, Lobe, SpecularCoupling, Vec3s, LANES,
};
use patina_core::materials::{self, Preset};
use patina_maps::Mineral;

use crate::FitError;

/// Number of Gauss-Legendre nodes in `μo` of the quadrature.
pub const MU_NODES: usize = 4;
/// Directions `wi` drawn from each component density, per `wo` (a power of two: the
/// Hammersley set is then a (0, m, 2)-net in base 2).
pub const SAMPLES_PER_COMPONENT: usize = 128;
/// Lobe roughnesses within this factor of a smaller one are sampled with the smaller one's
/// density: visible-normal sampling at α covers a lobe at up to 1.5 α about as well as its
/// own would, and each density dropped buys the others samples.
pub const ALPHA_MERGE: f32 = 1.5;

/// What the texture's colours hold of the surface's gloss.
///
/// A photograph under diffuse light (an overcast sky, a light tent) records the whole albedo,
/// the mirror-like reflection of the surface included: a glossy cuprite film reflects about a
/// tenth of the light at its surface, which puts a floor of about L* 40 under it however dark
/// its body is. A cross-polarised photograph (how photogrammetry captures albedo) removes that
/// reflection, as an instrument's gloss trap does (CIE 15's de:8°), and records the body
/// alone: the light that entered the layers and scattered back out. There bare copper is
/// black and cuprite brown-black (Leygraf et al. 2019), the browns of de-lit and painted
/// albedo textures.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Gloss {
    /// The bihemispherical albedo of the whole BSDF (a photograph under diffuse light).
    #[default]
    Included,
    /// The diffuse (body) term's albedo alone (cross-polarised photograph, de-lit texture).
    Excluded,
}

impl Gloss {
    /// Parses `included` or `excluded`.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Gloss> {
        match name {
            "included" => Some(Gloss::Included),
            "excluded" => Some(Gloss::Excluded),
            _ => None,
        }
    }
}

/// Which two-layer stack to fit: cuprite next to the metal, then `top`, over copper.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Stack {
    /// The outer layer: a green mineral (brochantite, antlerite, atacamite) or black crust.
    pub top: Mineral,
    /// The specular coupling the colours are modelled with.
    pub coupling: SpecularCoupling,
    /// Whether the colours include the surface's gloss ([`Gloss::Included`] by default).
    pub gloss: Gloss,
}

impl Stack {
    /// Cuprite under `top`; `top` must not be cuprite.
    pub fn new(top: Mineral, coupling: SpecularCoupling) -> Result<Self, FitError> {
        if top == Mineral::Cuprite {
            return Err(FitError::input(
                "stack",
                "the top layer must be a green mineral or black_crust, not cuprite",
            ));
        }
        Ok(Stack {
            top,
            coupling,
            gloss: Gloss::Included,
        })
    }

    /// The same stack with the colours' gloss as given.
    #[must_use]
    pub fn with_gloss(self, gloss: Gloss) -> Self {
        Stack { gloss, ..self }
    }

    /// Layer names, bottom first, as Patina's thickness-map files and scenes spell them.
    #[must_use]
    pub fn names(&self) -> [&'static str; 2] {
        ["cuprite", self.top.name()]
    }
}

/// One quadrature node: directions and weight.
#[derive(Clone, Copy, Debug)]
struct Node {
    wo: Vec3,
    wi: Vec3,
    weight: f32,
}

/// [`LANES`] quadrature nodes in the lane-wise BSDF's layout; lanes past `len` hold `+z`
/// (evaluated, not summed).
#[derive(Clone, Copy, Debug)]
struct NodeLanes {
    wo: Vec3s,
    wi: Vec3s,
    weight: F32s,
    len: usize,
}

impl NodeLanes {
    /// `nodes` (at most [`LANES`]) as one batch.
    fn new(nodes: &[Node]) -> NodeLanes {
        let node = |l: usize| nodes.get(l);
        NodeLanes {
            wo: Vec3s::from_fn(|l| node(l).map_or(Vec3::Z, |n| n.wo)),
            wi: Vec3s::from_fn(|l| node(l).map_or(Vec3::Z, |n| n.wi)),
            weight: core::array::from_fn(|l| node(l).map_or(0.0, |n| n.weight)),
            len: nodes.len(),
        }
    }
}

/// The exact forward model of a [`Stack`]: thicknesses to hemispherical-diffuse albedo.
#[derive(Debug)]
pub struct ForwardModel {
    stack: Stack,
    material: LayeredMaterial<Vec3>,
    /// The quadrature in batches of [`LANES`] nodes, in order.
    nodes: Vec<NodeLanes>,
    node_count: usize,
    /// The `μo` nodes as directions `wo`, with their weights (the outer quadrature alone, for
    /// [`Gloss::Excluded`]).
    views: [(Vec3, f32); MU_NODES],
}

/// The outgoing direction at `μo = mu` in the quadrature's plane.
fn view_at(mu: f32) -> Vec3 {
    Vec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu)
}

fn layer_preset(m: Mineral) -> Result<materials::LayerPreset, FitError> {
    match materials::by_name(m.name()) {
        Some(Preset::Layer(p)) => Ok(p),
        _ => Err(FitError::input(
            "stack",
            format!("no layer preset named `{}`", m.name()),
        )),
    }
}

/// GGX roughness of a lobe (a Phong lobe through its equivalent roughness).
fn lobe_alpha(l: Lobe) -> f32 {
    match l {
        Lobe::Ggx { alpha } => alpha,
        Lobe::Phong { exponent } => microfacet::phong_to_alpha(exponent),
    }
}

/// The roughnesses to sample, clamped to `[ALPHA_MIN, 1]`, sorted: each one more than
/// [`ALPHA_MERGE`] times the previous one kept.
fn lobe_alphas(a: &[f32]) -> Vec<f32> {
    let mut v: Vec<f32> = a
        .iter()
        .map(|x| x.clamp(microfacet::ALPHA_MIN, 1.0))
        .collect();
    v.sort_by(f32::total_cmp);
    // `dedup_by` hands the later element first and the last one kept second.
    v.dedup_by(|later, kept| *later <= *kept * ALPHA_MERGE);
    v
}

/// The `μo` nodes and their weights for `∫₀¹ g(μ) 2μ dμ`: Gauss-Legendre on `[0, 1]` with
/// the cosine weight `2μ` folded into the weights, exact for polynomial `g` up to degree
/// `2 MU_NODES - 2`.
fn mu_nodes() -> [(f32, f32); MU_NODES] {
    let n = MU_NODES;
    core::array::from_fn(|i| {
        // Newton on `P_n` from Tricomi's initial guess, in f64.
        let mut x = (core::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..64 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let k = k as f64;
                (p0, p1) = (p1, ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k);
            }
            dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
            let dx = p1 / dp;
            x -= dx;
            if dx.abs() < 1e-15 {
                break;
            }
        }
        let w = 2.0 / ((1.0 - x * x) * dp * dp);
        // [-1, 1] -> [0, 1]: μ = (x + 1) / 2, dμ = dx / 2.
        let mu = 0.5 * (x + 1.0);
        (mu as f32, (w * mu) as f32)
    })
}

/// Radical inverse in base 2 (van der Corput).
fn radical_inverse2(i: u32) -> f32 {
    (i.reverse_bits() as f64 / 4_294_967_296.0) as f32
}

impl ForwardModel {
    /// Builds the material (copper, cuprite, `stack.top`, presets from patina-core) and the
    /// quadrature.
    pub fn new(stack: Stack) -> Result<Self, FitError> {
        let cuprite = layer_preset(Mineral::Cuprite)?;
        let top = layer_preset(stack.top)?;
        let material = materials::copper_under(&[Mineral::Cuprite, stack.top], stack.coupling)
            .map_err(FitError::Model)?;
        let alphas = lobe_alphas(&[
            materials::copper().alpha,
            lobe_alpha(cuprite.interface.lobe),
            lobe_alpha(top.interface.lobe),
        ]);
        let components = alphas.len() + 1; // + the cosine density
        let m = SAMPLES_PER_COMPONENT;
        let mut nodes = Vec::with_capacity(MU_NODES * components * m);
        let mu = mu_nodes();
        for &(mu, w_mu) in &mu {
            let wo = view_at(mu);
            let density = |wi: Vec3| -> f32 {
                let h = (wo + wi).normalize_or(Vec3::Z);
                let ggx: f32 = alphas
                    .iter()
                    .map(|&a| microfacet::ggx_eval_pdf(wo, wi, h, a).1)
                    .sum();
                m as f32 * (ggx + sampling::cosine_hemisphere_pdf(wi))
            };
            for c in 0..components {
                for j in 0..m {
                    // Hammersley points: the azimuth stratified over half a turn (the mirror
                    // symmetry above), the other coordinate van der Corput, shifted by half a
                    // step so that its `m` values are the midpoints of `m` equal strata (unshifted,
                    // they are their left ends: a left-endpoint rule, which read up to 1.5% high).
                    let azimuth = 0.5 * (j as f32 + 0.5) / m as f32;
                    let v = radical_inverse2(j as u32) + 0.5 / m as f32;
                    let wi = if c < alphas.len() {
                        microfacet::ggx_sample(wo, alphas[c], Vec2::new(azimuth, v))
                    } else {
                        sampling::cosine_hemisphere(Vec2::new(v, azimuth))
                    };
                    if !(wi.z > 1e-6 && wi.is_finite()) {
                        continue;
                    }
                    let p = density(wi);
                    if !(p > 0.0 && p.is_finite()) {
                        continue;
                    }
                    nodes.push(Node {
                        wo,
                        wi,
                        weight: wi.z / p * w_mu,
                    });
                }
            }
        }
        Ok(ForwardModel {
            stack,
            material,
            node_count: nodes.len(),
            nodes: nodes.chunks(LANES).map(NodeLanes::new).collect(),
            views: mu.map(|(mu, w)| (view_at(mu), w)),
        })
    }

    /// The stack this model describes.
    #[must_use]
    pub fn stack(&self) -> Stack {
        self.stack
    }

    /// The layered material (copper, cuprite, top), for rendering with the fitted maps.
    #[must_use]
    pub fn material(&self) -> &LayeredMaterial<Vec3> {
        &self.material
    }

    /// Number of BSDF evaluations per albedo.
    #[must_use]
    pub fn quadrature_size(&self) -> usize {
        self.node_count
    }

    /// Linear RGB hemispherical-diffuse albedo of cuprite `d[0]` µm under `d[1]` µm of the top
    /// layer, over copper, with or without the gloss as the stack's [`Gloss`] says. Negative
    /// or non-finite thicknesses count as 0 (as in [`LayeredMaterial::at`]).
    #[must_use]
    pub fn albedo(&self, d: [f32; 2]) -> Vec3 {
        match self.stack.gloss {
            // Eight nodes per call of the lane-wise BSDF (every lane at `d`), summed in node
            // order: bit for bit the scalar `at(&d)` and one `eval` per node.
            Gloss::Included => {
                let bsdf = self.material.at_lanes(&core::array::from_fn(|i| {
                    [d.get(i).copied().unwrap_or(0.0); LANES]
                }));
                let mut acc = Vec3::ZERO;
                for batch in &self.nodes {
                    let f = bsdf.eval(&batch.wo, &batch.wi);
                    for l in 0..batch.len {
                        acc += f.get(l) * batch.weight[l];
                    }
                }
                acc
            }
            // The body's directional albedo is exact (patina-core's diffuse term), so only the
            // outgoing directions need the quadrature: the same Gauss-Legendre nodes in μo.
            Gloss::Excluded => {
                let bsdf = self.material.at(&d);
                let mut acc = Vec3::ZERO;
                for &(wo, w) in &self.views {
                    acc += bsdf.diffuse_albedo(wo) * w;
                }
                acc
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use patina_core::km::Optics;

    fn model(coupling: SpecularCoupling) -> ForwardModel {
        ForwardModel::new(Stack::new(Mineral::Brochantite, coupling).unwrap()).unwrap()
    }

    /// The albedo as the scalar API gives it: `at`, then one `eval` per node in order.
    fn albedo_scalar(m: &ForwardModel, d: [f32; 2]) -> Vec3 {
        let bsdf = m.material().at(&d);
        let mut acc = Vec3::ZERO;
        for batch in &m.nodes {
            for l in 0..batch.len {
                acc += bsdf.eval(batch.wo.get(l), batch.wi.get(l)) * batch.weight[l];
            }
        }
        acc
    }

    #[test]
    fn lane_wise_albedo_is_the_scalar_sum_bit_for_bit() {
        for coupling in [SpecularCoupling::Physical, SpecularCoupling::DorseyHanrahan] {
            let m = model(coupling);
            assert_eq!(
                m.nodes.iter().map(|b| b.len).sum::<usize>(),
                m.quadrature_size()
            );
            for d in [
                [0.0, 0.0],
                [0.05, 0.0],
                [0.8, 3.0],
                [2.0, 0.3],
                [-1.0, f32::NAN],
            ] {
                let (lanes, scalar) = (m.albedo(d), albedo_scalar(&m, d));
                assert_eq!(
                    lanes.to_array().map(f32::to_bits),
                    scalar.to_array().map(f32::to_bits),
                    "{d:?}"
                );
            }
        }
    }

    /// An independent estimate of the same integral: plain Monte Carlo with the BSDF's own
    /// sampler at random (not lattice) points, `wo` cosine-distributed.
    fn monte_carlo(m: &ForwardModel, d: [f32; 2], n: u32) -> Vec3 {
        let bsdf = m.material().at(&d);
        let mut rng = patina_maps::rng::CounterRng::new(7, 1, 0);
        let mut acc = glam::DVec3::ZERO;
        for _ in 0..n {
            let wo = patina_core::bsdf::sampling::cosine_hemisphere(Vec2::new(
                rng.next_f32(),
                rng.next_f32(),
            ));
            if wo.z <= 0.0 {
                continue;
            }
            let u = Vec2::new(rng.next_f32(), rng.next_f32());
            if let Some(s) = bsdf.sample(wo, rng.next_f32(), u) {
                acc += s.weight.as_dvec3();
            }
        }
        (acc / f64::from(n)).as_vec3()
    }

    #[test]
    fn quadrature_matches_independent_monte_carlo() {
        let m = model(SpecularCoupling::Physical);
        for d in [
            [0.0, 0.0],
            [0.3, 0.0],
            [1.0, 4.0],
            [2.0, 40.0],
            [0.05, 150.0],
        ] {
            let q = m.albedo(d);
            let mc = monte_carlo(&m, d, 400_000);
            for c in 0..3 {
                // MC standard error is ~1e-3 here; the quadrature must agree within 1.5% + 2e-3.
                assert!(
                    (q[c] - mc[c]).abs() <= 0.015 * mc[c] + 2e-3,
                    "d {d:?} channel {c}: quadrature {q} vs Monte Carlo {mc}"
                );
            }
        }
    }

    #[test]
    fn physical_albedo_is_at_most_one_and_thick_green_tends_to_km_r_inf() {
        let m = model(SpecularCoupling::Physical);
        let a = m.albedo([1.0, 400.0]);
        assert!(a.max_element() <= 1.0);
        // A thick green layer: the diffuse part tends to the Saunderson-corrected R_inf of the
        // green's KM coefficients; the top interface adds its gloss. Bound: R_inf's brightest
        // channel is green (it is a green mineral) and so is the albedo's.
        let g = materials::brochantite().km;
        let r_inf = g.r_inf();
        assert!(r_inf.y > r_inf.x && r_inf.y > r_inf.z);
        assert!(a.y > a.x && a.y > a.z, "{a}");
        // Bare copper: the metal's albedo, red brightest, and the same for every coupling.
        let bare = m.albedo([0.0, 0.0]);
        assert!(bare.x > bare.y && bare.y > bare.z, "{bare}");
        let dh = model(SpecularCoupling::DorseyHanrahan).albedo([0.0, 0.0]);
        assert!((bare - dh).abs().max_element() < 1e-6);
        // Cuprite alone darkens copper (brown-black at 0.8 µm, Leygraf et al. 2019).
        let oxide = m.albedo([0.8, 0.0]);
        assert!(oxide.max_element() < 0.5 * bare.max_element(), "{oxide}");
        let _ = Optics::<f32>::opaque(0.0);
    }

    #[test]
    fn without_gloss_cuprite_is_brown_black_and_bare_copper_black() {
        let m = ForwardModel::new(
            Stack::new(Mineral::Brochantite, SpecularCoupling::Physical)
                .unwrap()
                .with_gloss(Gloss::Excluded),
        )
        .unwrap();
        let full = model(SpecularCoupling::Physical);
        // Bare metal has no body.
        assert_eq!(m.albedo([0.0, 0.0]), Vec3::ZERO);
        for d in [[0.8f32, 0.0], [1.0, 3.0], [0.5, 40.0]] {
            let (body, all) = (m.albedo(d), full.albedo(d));
            assert!(
                (body - all).max_element() <= 1e-4,
                "{d:?}: body {body} > all {all}"
            );
        }
        // 0.8 µm of cuprite, gloss excluded: brown-black (Leygraf et al. 2019), L* <= 35,
        // i.e. luminance <= 0.085, red above blue; the gloss included lifts it well above.
        let body = m.albedo([0.8, 0.0]);
        let lum = |c: Vec3| c.dot(Vec3::new(0.2126, 0.7152, 0.0722));
        assert!(lum(body) <= 0.085 && body.x > body.z, "{body}");
        assert!(lum(full.albedo([0.8, 0.0])) > 2.0 * lum(body));
    }

    #[test]
    fn rejects_cuprite_as_top() {
        assert!(Stack::new(Mineral::Cuprite, SpecularCoupling::Physical).is_err());
    }
}
