//! Per-texel fit: the two thicknesses whose colour is nearest the target's.
//!
//! For each texel: the start-point lookup of the [`ColourTable`] proposes the grid nodes
//! nearest the colours of the texel's bin and its 26 neighbours; the two best distinct ones
//! start a Levenberg-Marquardt (damped Gauss-Newton) search on the bicubic table, inside the
//! thickness box. The cost is the squared distance in sRGB-encoded colour plus a very weak prior
//! (it decides only where the colour does not: see [`prior_thickness`]).
//!
//! The uncertainty of each thickness is the linearised one, `σ_d = σ_c sqrt((JᵀJ)⁻¹)` with `J`
//! the Jacobian of the encoded colour with respect to the thicknesses and `σ_c` the colour
//! noise ([`FitOptions::noise`]). A thickness is *not identifiable* where `σ_d` exceeds
//! `rel_tol d + abs_tol`: the colour does not constrain it (cuprite under an opaque green, any
//! layer past its saturation thickness). Every texel is independent, so the fit runs in
//! parallel and gives the same bits for any thread count.

use rayon::prelude::*;

use crate::table::{dist2, encode, ColourTable, BINS};
use crate::FitError;
use patina_maps::Mineral;

/// Flag: the cuprite thickness is not identifiable from the colour.
pub const FLAG_CUPRITE_UNIDENTIFIABLE: u8 = 1;
/// Flag: the top layer's thickness is not identifiable from the colour.
pub const FLAG_TOP_UNIDENTIFIABLE: u8 = 2;
/// Flag: no thicknesses reproduce the colour (residual above [`FitOptions::gamut_threshold`]).
pub const FLAG_OUT_OF_GAMUT: u8 = 4;
/// Flag: masked out (mask or alpha below 1/2); nothing was fitted.
pub const FLAG_MASKED: u8 = 8;
/// Flag: the input colour was not finite; nothing was fitted.
pub const FLAG_INVALID: u8 = 16;

/// Weight of the prior, in squared encoded-colour units per unit of normalised grid coordinate
/// squared: a tenth of a per-cent of colour over the whole axis, far below any noise.
const PRIOR_WEIGHT: f32 = 1e-5;

/// The thickness (µm) a layer is given where its colour says nothing about it. Cuprite: 1 µm,
/// just past the 0.8 +- 0.2 µm at which its brown-black is complete (Leygraf et al. 2019), the
/// least oxide that any patinated surface carries. Top layers: 0.
#[must_use]
pub fn prior_thickness(m: Mineral) -> f32 {
    if m == Mineral::Cuprite {
        1.0
    } else {
        0.0
    }
}

pub(crate) fn prior_coordinates(t: &ColourTable) -> [f32; 2] {
    let ax = t.axes();
    [
        ax[0].coordinate(prior_thickness(Mineral::Cuprite)),
        ax[1].coordinate(prior_thickness(t.stack().top)),
    ]
}

#[inline]
pub(crate) fn prior_cost(t: &ColourTable, u: [f32; 2], prior: [f32; 2]) -> f32 {
    let ax = t.axes();
    let a = (u[0] - prior[0]) / (ax[0].nodes - 1) as f32;
    let b = (u[1] - prior[1]) / (ax[1].nodes - 1) as f32;
    PRIOR_WEIGHT * (a * a + b * b)
}

/// Tolerances of the fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitOptions {
    /// Colour noise `σ_c` per channel, in sRGB-encoded units (0.01 is 2.55 of 255).
    pub noise: f32,
    /// Residual (Euclidean, encoded units) above which a texel is out of gamut.
    pub gamut_threshold: f32,
    /// Relative part of the identifiability tolerance.
    pub rel_tol: f32,
    /// Absolute part of the identifiability tolerance (cuprite, top), µm.
    pub abs_tol: [f32; 2],
    /// Levenberg-Marquardt iterations per start.
    pub iterations: u32,
}

impl FitOptions {
    /// Defaults for `top`: noise 0.01, gamut threshold 0.05 (about 13 of 255), tolerance
    /// 25% + 0.05 µm (cuprite) and 25% + 0.5 µm (green) or + 0.1 µm (black crust).
    #[must_use]
    pub fn for_top(top: Mineral) -> FitOptions {
        FitOptions {
            noise: 0.01,
            gamut_threshold: 0.05,
            rel_tol: 0.25,
            abs_tol: [0.05, if top == Mineral::BlackCrust { 0.1 } else { 0.5 }],
            iterations: 12,
        }
    }

    fn validate(&self) -> Result<(), FitError> {
        let pos = |name: &'static str, v: f32| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(FitError::input(
                    name,
                    format!("must be finite and > 0, got {v}"),
                ))
            }
        };
        pos("noise", self.noise)?;
        pos("gamut_threshold", self.gamut_threshold)?;
        for (n, v) in [
            ("rel_tol", self.rel_tol),
            ("abs_tol[0]", self.abs_tol[0]),
            ("abs_tol[1]", self.abs_tol[1]),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(FitError::input(
                    n,
                    format!("must be finite and >= 0, got {v}"),
                ));
            }
        }
        Ok(())
    }
}

/// The fit of one texel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TexelFit {
    /// Thickness (cuprite, top), µm.
    pub thickness: [f32; 2],
    /// One-sigma uncertainty of each thickness, µm (capped at 1e6).
    pub sigma: [f32; 2],
    /// Euclidean distance of the fitted colour from the target, sRGB-encoded units.
    pub residual: f32,
    /// `FLAG_*` bits.
    pub flags: u8,
    /// The fitted colour, sRGB-encoded.
    pub fitted: [f32; 3],
}

impl TexelFit {
    const NOTHING: TexelFit = TexelFit {
        thickness: [0.0; 2],
        sigma: [0.0; 2],
        residual: 0.0,
        flags: 0,
        fitted: [0.0; 3],
    };
}

/// Fitted maps of a texture, row-major, top row first.
#[derive(Clone, Debug)]
pub struct FitMaps {
    /// Width in texels.
    pub width: usize,
    /// Height in texels.
    pub height: usize,
    /// Layer names, bottom first (`cuprite`, then the top layer).
    pub names: [&'static str; 2],
    /// One result per texel.
    pub texels: Vec<TexelFit>,
}

impl FitMaps {
    /// Thickness map of layer `l` (0 cuprite, 1 top), µm.
    #[must_use]
    pub fn thickness(&self, l: usize) -> Vec<f32> {
        self.texels.iter().map(|t| t.thickness[l]).collect()
    }

    /// Texels that were fitted (not masked or invalid).
    pub fn fitted(&self) -> impl Iterator<Item = &TexelFit> {
        self.texels
            .iter()
            .filter(|t| t.flags & (FLAG_MASKED | FLAG_INVALID) == 0)
    }

    /// Median residual over fitted texels (0 if none).
    #[must_use]
    pub fn median_residual(&self) -> f32 {
        let mut v: Vec<f32> = self.fitted().map(|t| t.residual).collect();
        crate::stats::median(&mut v).unwrap_or(0.0)
    }

    /// Fraction of fitted texels with all `flags` bits clear.
    #[must_use]
    pub fn fraction_without(&self, flags: u8) -> f64 {
        let (mut n, mut ok) = (0usize, 0usize);
        for t in self.fitted() {
            n += 1;
            if t.flags & flags == 0 {
                ok += 1;
            }
        }
        if n == 0 {
            0.0
        } else {
            ok as f64 / n as f64
        }
    }
}

/// Fits every texel of a linear-RGB texture (`width * height` colours, row-major). Texels with
/// `mask[i] == false` are skipped ([`FLAG_MASKED`]); non-finite colours are flagged
/// [`FLAG_INVALID`]; negative channels count as 0.
pub fn fit_texture(
    table: &ColourTable,
    colours: &[[f32; 3]],
    mask: Option<&[bool]>,
    width: usize,
    height: usize,
    options: &FitOptions,
) -> Result<FitMaps, FitError> {
    options.validate()?;
    if colours.len() != width * height || width == 0 || height == 0 {
        return Err(FitError::input(
            "texture",
            format!("{} colours for a {width}x{height} texture", colours.len()),
        ));
    }
    if let Some(m) = mask {
        if m.len() != colours.len() {
            return Err(FitError::input(
                "mask",
                format!("{} values for {} texels", m.len(), colours.len()),
            ));
        }
    }
    let prior = prior_coordinates(table);
    let texels: Vec<TexelFit> = colours
        .par_iter()
        .enumerate()
        .map(|(i, c)| {
            if mask.is_some_and(|m| !m[i]) {
                return TexelFit {
                    flags: FLAG_MASKED,
                    ..TexelFit::NOTHING
                };
            }
            if !c.iter().all(|v| v.is_finite()) {
                return TexelFit {
                    flags: FLAG_INVALID,
                    ..TexelFit::NOTHING
                };
            }
            fit_encoded(
                table,
                [encode(c[0]), encode(c[1]), encode(c[2])],
                prior,
                options,
            )
        })
        .collect();
    Ok(FitMaps {
        width,
        height,
        names: table.stack().names(),
        texels,
    })
}

/// Fits one linear-RGB colour.
pub fn fit_colour(
    table: &ColourTable,
    colour: [f32; 3],
    options: &FitOptions,
) -> Result<TexelFit, FitError> {
    Ok(fit_texture(table, &[colour], None, 1, 1, options)?.texels[0])
}

fn cost(table: &ColourTable, target: [f32; 3], u: [f32; 2], prior: [f32; 2]) -> f32 {
    dist2(table.value(u), target) + prior_cost(table, u, prior)
}

fn fit_encoded(
    table: &ColourTable,
    target: [f32; 3],
    prior: [f32; 2],
    options: &FitOptions,
) -> TexelFit {
    let ax = table.axes();
    let n1 = ax[1].nodes;
    // Start candidates: the nodes stored for this bin and its neighbours.
    let bin = target.map(|v| ((v * BINS as f32) as isize).clamp(0, BINS as isize - 1));
    let mut best: [(f32, u32); 2] = [(f32::INFINITY, u32::MAX); 2];
    for dr in -1..=1isize {
        for dg in -1..=1isize {
            for db in -1..=1isize {
                let (r, g, b) = (bin[0] + dr, bin[1] + dg, bin[2] + db);
                let n = BINS as isize;
                if !(0..n).contains(&r) || !(0..n).contains(&g) || !(0..n).contains(&b) {
                    continue;
                }
                let k = table.start[((r * n + g) * n + b) as usize];
                if best.iter().any(|b| b.1 == k) {
                    continue;
                }
                let u = [(k as usize / n1) as f32, (k as usize % n1) as f32];
                let c = dist2(table.node(k as usize / n1, k as usize % n1), target)
                    + prior_cost(table, u, prior);
                if c < best[0].0 {
                    best[1] = best[0];
                    best[0] = (c, k);
                } else if c < best[1].0 {
                    best[1] = (c, k);
                }
            }
        }
    }
    let mut sol = ([0.0f32; 2], f32::INFINITY);
    for &(_, k) in best.iter().filter(|b| b.1 != u32::MAX) {
        let u0 = [(k as usize / n1) as f32, (k as usize % n1) as f32];
        let (u, c) = levenberg_marquardt(table, target, u0, prior, options.iterations);
        if c < sol.1 {
            sol = (u, c);
        }
        // Converged to within half the noise: a second start cannot do meaningfully better.
        if sol.1 < 0.25 * options.noise * options.noise {
            break;
        }
    }
    // The colour map folds: two thickness pairs far apart can have nearby colours, and the
    // start lookup keeps one node per colour bin, so both starts may sit in the basin of a
    // local minimum (antlerite's (0.5, 0.5) µm used to come back as (0.55, 0.09) at residual
    // 0.011). When the search has not converged to within the noise, start again from the
    // best local minima of the whole node grid.
    if sol.1 >= 0.25 * options.noise * options.noise {
        for u0 in grid_minima(table, target, prior).into_iter().flatten() {
            let (u, c) = levenberg_marquardt(table, target, u0, prior, options.iterations);
            if c < sol.1 {
                sol = (u, c);
            }
        }
    }
    // No top layer at all: the d_top = 0 line, which the grid's 0+ column does not hold.
    // The line's colours are within the jump (0.016) of the grid's first column, so it can only
    // win near that column or when nothing fits well (half the gamut threshold).
    let (edge_u, edge_cost) = if sol.0[1] < 3.0 || sol.1 > 0.25 * options.gamut_threshold.powi(2) {
        edge_search(table, target, prior, options.iterations)
    } else {
        (0.0, f32::INFINITY)
    };
    let on_edge = edge_cost <= sol.1;
    let u = if on_edge { [edge_u, 0.0] } else { sol.0 };
    let (mut fitted, mut j) = table.eval(u);
    let mut d = [ax[0].thickness(u[0]), ax[1].thickness(u[1])];
    if on_edge {
        let (v, dv) = table.eval_edge(u[0]);
        fitted = v;
        j[0] = dv;
        d[1] = 0.0;
    }
    // Jacobian with respect to thickness (µm), from the one in grid coordinates.
    let jd = [0, 1].map(|a| j[a].map(|v| v / ax[a].slope(u[a])));
    let h00: f32 = jd[0].iter().map(|v| v * v).sum();
    let h11: f32 = jd[1].iter().map(|v| v * v).sum();
    let h01: f32 = jd[0].iter().zip(&jd[1]).map(|(a, b)| a * b).sum();
    let (h00, h11, h01) = (f64::from(h00), f64::from(h11), f64::from(h01));
    // A ridge of 1e-14 keeps the inverse finite where the colour does not move at all.
    let (a, b) = (h00 + 1e-14, h11 + 1e-14);
    let det = (a * b - h01 * h01).max(1e-28);
    let noise = f64::from(options.noise);
    let sigma = [
        (noise * (b / det).sqrt()).min(1e6) as f32,
        (noise * (a / det).sqrt()).min(1e6) as f32,
    ];
    let residual = dist2(fitted, target).sqrt();
    let mut flags = 0;
    if sigma[0] > options.rel_tol * d[0] + options.abs_tol[0] {
        flags |= FLAG_CUPRITE_UNIDENTIFIABLE;
    }
    if sigma[1] > options.rel_tol * d[1] + options.abs_tol[1] {
        flags |= FLAG_TOP_UNIDENTIFIABLE;
    }
    if residual > options.gamut_threshold {
        flags |= FLAG_OUT_OF_GAMUT;
    }
    TexelFit {
        thickness: d,
        sigma,
        residual,
        flags,
        fitted,
    }
}

/// Number of extra starts [`grid_minima`] proposes.
const GRID_STARTS: usize = 3;
/// Nodes per axis of the coarse grid [`grid_minima`] scans (the table's nodes, thinned).
const COARSE: usize = 16;

/// The [`GRID_STARTS`] lowest-cost nodes of a coarse grid over the table (at most [`COARSE`]
/// nodes per axis, the first and last included) that are no worse than any of their eight
/// neighbours: one start per basin of the cost, best first. On the stack: it runs once per
/// texel that did not converge, which in an out-of-gamut texture is most of them.
fn grid_minima(
    table: &ColourTable,
    target: [f32; 3],
    prior: [f32; 2],
) -> [Option<[f32; 2]>; GRID_STARTS] {
    let ax = table.axes();
    let n = ax.map(|a| a.nodes.min(COARSE));
    // Coarse index -> table node, spread evenly from the first node to the last.
    let node = |a: usize, i: usize| {
        if n[a] < 2 {
            0
        } else {
            i * (ax[a].nodes - 1) / (n[a] - 1)
        }
    };
    let mut costs = [[f32::INFINITY; COARSE]; COARSE];
    for (i, row) in costs.iter_mut().enumerate().take(n[0]) {
        for (j, c) in row.iter_mut().enumerate().take(n[1]) {
            let (ti, tj) = (node(0, i), node(1, j));
            *c = dist2(table.node(ti, tj), target)
                + prior_cost(table, [ti as f32, tj as f32], prior);
        }
    }
    let mut best = [(f32::INFINITY, [0.0f32; 2]); GRID_STARTS];
    for i in 0..n[0] {
        for j in 0..n[1] {
            let c = costs[i][j];
            let is_minimum = (i.saturating_sub(1)..=(i + 1).min(n[0] - 1))
                .all(|a| (j.saturating_sub(1)..=(j + 1).min(n[1] - 1)).all(|b| costs[a][b] >= c));
            if is_minimum && c < best[GRID_STARTS - 1].0 {
                let at = best.partition_point(|&(cb, _)| cb <= c);
                best.copy_within(at..GRID_STARTS - 1, at + 1);
                best[at] = (c, [node(0, i) as f32, node(1, j) as f32]);
            }
        }
    }
    best.map(|(c, u)| c.is_finite().then_some(u))
}

/// The best cuprite coordinate on the `d_top = 0` line: the nearest node, then damped
/// Gauss-Newton in one dimension. Returns the coordinate and the cost.
fn edge_search(
    table: &ColourTable,
    target: [f32; 3],
    prior: [f32; 2],
    iterations: u32,
) -> (f32, f32) {
    let n0 = table.axes()[0].nodes;
    let edge_cost =
        |u0: f32| dist2(table.eval_edge(u0).0, target) + prior_cost(table, [u0, 0.0], prior);
    let mut u = 0.0f32;
    let mut c = f32::INFINITY;
    for i in 0..n0 {
        let ci = dist2(table.edge_node(i), target) + prior_cost(table, [i as f32, 0.0], prior);
        if ci < c {
            c = ci;
            u = i as f32;
        }
    }
    let hi = (n0 - 1) as f32;
    let pw = PRIOR_WEIGHT / (hi * hi);
    let mut lambda = 1e-3f32;
    for _ in 0..iterations {
        let (v, j) = table.eval_edge(u);
        let g: f32 = (0..3).map(|k| j[k] * (v[k] - target[k])).sum::<f32>() + pw * (u - prior[0]);
        let h: f32 = (0..3).map(|k| j[k] * j[k]).sum::<f32>() + pw;
        let mut improved = false;
        for _ in 0..6 {
            let step = (-g / (h * (1.0 + lambda) + 1e-9)).clamp(-1.5, 1.5);
            let next = (u + step).clamp(0.0, hi);
            let cn = edge_cost(next);
            if cn < c {
                improved = (next - u).abs() > 1e-3 && c - cn >= 1e-10;
                u = next;
                c = cn;
                lambda = (lambda * 0.3).max(1e-7);
                break;
            }
            lambda *= 8.0;
        }
        if !improved {
            break;
        }
    }
    (u, c)
}

/// Damped Gauss-Newton on the table inside the grid box; returns the coordinates and cost.
fn levenberg_marquardt(
    table: &ColourTable,
    target: [f32; 3],
    mut u: [f32; 2],
    prior: [f32; 2],
    iterations: u32,
) -> ([f32; 2], f32) {
    let ax = table.axes();
    let hi = [(ax[0].nodes - 1) as f32, (ax[1].nodes - 1) as f32];
    let pw = [
        PRIOR_WEIGHT / (hi[0] * hi[0]),
        PRIOR_WEIGHT / (hi[1] * hi[1]),
    ];
    let mut c = cost(table, target, u, prior);
    let mut lambda = 1e-3f32;
    for _ in 0..iterations {
        let (v, j) = table.eval(u);
        let r = [v[0] - target[0], v[1] - target[1], v[2] - target[2]];
        let mut h = [[0.0f32; 2]; 2];
        let mut g = [0.0f32; 2];
        for a in 0..2 {
            g[a] = (0..3).map(|k| j[a][k] * r[k]).sum::<f32>() + pw[a] * (u[a] - prior[a]);
            for b in 0..2 {
                h[a][b] = (0..3).map(|k| j[a][k] * j[b][k]).sum();
            }
            h[a][a] += pw[a];
        }
        let mut improved = false;
        for _ in 0..6 {
            let a00 = h[0][0] * (1.0 + lambda) + 1e-9;
            let a11 = h[1][1] * (1.0 + lambda) + 1e-9;
            let det = a00 * a11 - h[0][1] * h[0][1];
            if !(det > 0.0) {
                lambda *= 10.0;
                continue;
            }
            // One grid cell at most per step: the bicubic is only locally like its Taylor model.
            let mut step = [
                (-(a11 * g[0] - h[0][1] * g[1]) / det).clamp(-1.5, 1.5),
                (-(a00 * g[1] - h[0][1] * g[0]) / det).clamp(-1.5, 1.5),
            ];
            let next = [
                (u[0] + step[0]).clamp(0.0, hi[0]),
                (u[1] + step[1]).clamp(0.0, hi[1]),
            ];
            step = [next[0] - u[0], next[1] - u[1]];
            let cn = cost(table, target, next, prior);
            if cn < c {
                // A thousandth of a grid cell, or a gain far below the noise: converged.
                let small = step[0].abs() + step[1].abs() < 1e-3 || c - cn < 1e-10;
                u = next;
                c = cn;
                lambda = (lambda * 0.3).max(1e-7);
                improved = !small;
                break;
            }
            lambda *= 8.0;
        }
        if !improved {
            break;
        }
    }
    (u, c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::table;
    use patina_core::SpecularCoupling;

    #[test]
    fn folded_colour_maps_do_not_stop_the_search_in_a_local_minimum() {
        // Thickness pairs whose colours the two table starts used to fit into another basin
        // (residual 0.006-0.014, above half the noise), found by fitting a 10x10 grid of
        // (0.05-3 µm cuprite, 0.05-100 µm top) for every top and coupling. The colours come
        // from the exact forward model, so each has a perfect fit at its own thicknesses.
        let cases = [
            // The case the issue reported (it came back as (1.77, 0.15), residual 0.015).
            (Mineral::Brochantite, SpecularCoupling::Physical, [0.5, 0.5]),
            (Mineral::Antlerite, SpecularCoupling::Physical, [0.5, 0.5]),
            (
                Mineral::BlackCrust,
                SpecularCoupling::DorseyHanrahan,
                [1.5, 0.1],
            ),
            (
                Mineral::BlackCrust,
                SpecularCoupling::DorseyHanrahan,
                [0.3, 0.5],
            ),
        ];
        for (top, coupling, d) in cases {
            let t = table(top, coupling);
            let target = t.0.albedo(d).to_array();
            let fit = fit_colour(&t.1, target, &FitOptions::for_top(top)).unwrap();
            assert!(
                fit.residual < 0.002,
                "{top:?} {coupling:?} {d:?}: fitted {:?}, residual {}",
                fit.thickness,
                fit.residual
            );
        }
    }

    #[test]
    fn out_of_gamut_colours_get_a_clear_residual_and_flag_and_no_nan() {
        let e = table(Mineral::Brochantite, SpecularCoupling::Physical);
        let t = &e.1;
        let o = FitOptions::for_top(Mineral::Brochantite);
        for c in [
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
            [1.0, 1.0, 1.0],
            [0.0, 0.0, 0.0],
            [5.0, -1.0, 0.2],
        ] {
            let f = fit_colour(t, c, &o).unwrap();
            assert!(f.thickness.iter().chain(&f.sigma).all(|v| v.is_finite()));
            assert!(f.residual.is_finite());
            if c == [0.0, 0.0, 1.0] {
                // Pure blue: far from any copper colour (the nearest is the blue-most green).
                assert!(f.residual > 0.3, "{f:?}");
                assert!(f.flags & FLAG_OUT_OF_GAMUT != 0);
            }
        }
        let f = fit_texture(
            t,
            &[[f32::NAN, 0.1, 0.1], [0.2; 3]],
            Some(&[true, false]),
            2,
            1,
            &o,
        )
        .unwrap();
        assert_eq!(f.texels[0].flags, FLAG_INVALID);
        assert_eq!(f.texels[1].flags, FLAG_MASKED);
        assert!(fit_texture(t, &[[0.1; 3]], None, 2, 1, &o).is_err());
        let bad = FitOptions {
            noise: f32::NAN,
            ..o
        };
        assert!(fit_colour(t, [0.1; 3], &bad).is_err());
    }

    #[test]
    fn cuprite_under_opaque_green_is_flagged_and_thin_layers_are_not() {
        let e = table(Mineral::Brochantite, SpecularCoupling::Physical);
        let (m, t) = (&e.0, &e.1);
        let o = FitOptions::for_top(Mineral::Brochantite);
        let lin = |d: [f32; 2]| m.albedo(d).to_array();
        let f = fit_colour(t, lin([0.6, 60.0]), &o).unwrap();
        assert!(f.flags & FLAG_CUPRITE_UNIDENTIFIABLE != 0, "{f:?}");
        assert!(f.residual < 0.003, "{f:?}");
        let f = fit_colour(t, lin([0.3, 2.0]), &o).unwrap();
        assert_eq!(f.flags, 0, "{f:?}");
        assert!(
            (f.thickness[0] - 0.3).abs() < 0.03 && (f.thickness[1] - 2.0).abs() < 0.2,
            "{f:?}"
        );
    }
}
