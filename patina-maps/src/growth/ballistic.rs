//! Ballistic deposition (BD), one of DH96's growth models (§4, after Barabási & Stanley 1995,
//! ch. 2).
//!
//! A particle falls onto a uniformly chosen active texel `i` and sticks at the first contact:
//! either on top of column `i` or to the side of a taller nearest neighbour `j` (4-connected,
//! active texels only). In B&S's lattice form, `h(i) <- max(h(i) + a, h(j) for neighbours j)`
//! with particle height `a` (= `amount`). Sticking to a neighbour's side leaves a void under
//! the particle, so BD layers are porous: the thickness added exceeds the mass deposited, and
//! lateral correlations make the surface grow faster and saturate, unlike RD.
//!
//! The surface height is the total thickness of all layers; the grown layer receives the
//! height increase. Scaling and determinism as in [`super::RandomDeposition`]: the sticking
//! probability is the scaling weight, and particle `i` draws from a hash of `(seed, i)`. BD
//! is sequential and runs in particle order.

use super::{check_factor, check_geom, check_layer, check_non_negative, Scaling};
use crate::rng::{below, hash4, mix64};
use crate::{GeomMaps, LayerMaps, MapError};
use alloc::vec::Vec;

/// Stream id of BD's random numbers (ASCII "BD").
const STREAM: u64 = 0x4244;
const GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

/// Ballistic deposition of `factor` particles per covered texel, each `amount` µm high.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BallisticDeposition {
    /// Particles per covered texel on average (`>= 0`).
    pub factor: f32,
    /// Height of one particle, µm (`>= 0`).
    pub amount: f32,
    /// Scaling of the sticking probability.
    pub scaling: Scaling,
}

/// One BD step at dense index `i` of a `w`-wide height field: the new height of column `i`.
/// Inactive texels hold `-inf`, so they are never a surface to stick to.
#[inline]
#[must_use]
pub(crate) fn ballistic_height(heights: &[f32], w: usize, i: usize, amount: f32) -> f32 {
    let x = i % w;
    let mut top = heights[i] + amount;
    if x > 0 {
        top = top.max(heights[i - 1]);
    }
    if x + 1 < w {
        top = top.max(heights[i + 1]);
    }
    if i >= w {
        top = top.max(heights[i - w]);
    }
    if i + w < heights.len() {
        top = top.max(heights[i + w]);
    }
    top
}

impl BallisticDeposition {
    /// BD without scaling.
    #[must_use]
    pub fn new(factor: f32, amount: f32) -> Self {
        BallisticDeposition {
            factor,
            amount,
            scaling: Scaling::NONE,
        }
    }

    /// Grows `layer` over covered texels; returns the number of particles that stuck.
    pub fn grow(
        &self,
        layers: &mut LayerMaps,
        layer: usize,
        geom: &GeomMaps,
        seed: u64,
    ) -> Result<u64, MapError> {
        check_factor("ballistic_deposition.factor", self.factor)?;
        check_non_negative("ballistic_deposition.amount", self.amount)?;
        self.scaling.validate()?;
        check_layer(layers, layer)?;
        check_geom(layers, geom)?;
        let (w, h) = (layers.width(), layers.height());
        let cov = geom.coverage.as_slice();
        let n = cov.iter().filter(|&&c| c).count();
        if n == 0 {
            return Ok(0);
        }
        // When every texel is covered a site index is its texel index (no site list).
        let dense = n == w * h;
        let sites: Vec<u32> = if dense {
            Vec::new()
        } else {
            (0..w * h).filter(|&i| cov[i]).map(|i| i as u32).collect()
        };
        let weighted = self.scaling != Scaling::NONE;
        let thresholds: Vec<u32> = if weighted {
            let (inc, exp) = (geom.incline.as_slice(), geom.exposure.as_slice());
            (0..w * h)
                .map(|i| (f64::from(self.scaling.weight(inc[i], exp[i])) * 16_777_216.0) as u32)
                .collect()
        } else {
            Vec::new()
        };
        let before = layers.totals();
        let mut heights: Vec<f32> = before
            .as_slice()
            .iter()
            .zip(cov)
            .map(|(&t, &c)| if c { t } else { f32::NEG_INFINITY })
            .collect();
        let particles = libm::round(f64::from(self.factor) * n as f64) as u64;
        let base = hash4(seed, STREAM, 0, 0);
        let mut stuck = 0;
        for p in 0..particles {
            let bits = mix64(base ^ p.wrapping_add(1).wrapping_mul(GAMMA));
            let s = below(bits, n);
            let i = if dense { s } else { sites[s] as usize };
            if weighted && ((bits & 0xFF_FFFF) as u32) >= thresholds[i] {
                continue;
            }
            heights[i] = ballistic_height(&heights, w, i, self.amount);
            stuck += 1;
        }
        let b = before.as_slice();
        layers.add_rows(layer, |y, row| {
            for (x, v) in row.iter_mut().enumerate() {
                let i = y * w + x;
                // Uncovered texels hold -inf and get nothing.
                *v = if cov[i] {
                    (heights[i] - b[i]).max(0.0)
                } else {
                    0.0
                };
            }
        });
        Ok(stuck)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::growth::RandomDeposition;
    use crate::Map;

    #[test]
    fn sticks_to_the_taller_neighbour() {
        // 3x1 strip, heights 0, 0, 5: a particle on the middle column sticks to the side of
        // the right one at height 5, leaving a void; on the left column it lands on top (0+1).
        let hs = [0.0f32, 0.0, 5.0];
        assert_eq!(ballistic_height(&hs, 3, 1, 1.0), 5.0);
        assert_eq!(ballistic_height(&hs, 3, 0, 1.0), 1.0);
        // An inactive (uncovered, -inf) neighbour is not a surface to stick to.
        let hs = [0.0f32, 0.0, f32::NEG_INFINITY];
        assert_eq!(ballistic_height(&hs, 3, 1, 1.0), 1.0);
        // 2-D (2x2): the neighbour below (y + 1) counts, the diagonal does not.
        let hs = [0.0f32, 0.0, 0.0, 7.0];
        assert_eq!(ballistic_height(&hs, 2, 1, 1.0), 7.0);
        assert_eq!(ballistic_height(&hs, 2, 0, 1.0), 1.0);
    }

    #[test]
    fn porous_deposit_exceeds_mass() {
        let g = GeomMaps::uniform(96, 96, 1.0, 1.0).unwrap();
        let mut bd = LayerMaps::new(96, 96, 1);
        let stuck = BallisticDeposition::new(6.0, 0.5)
            .grow(&mut bd, 0, &g, 3)
            .unwrap();
        assert_eq!(stuck, 6 * 96 * 96);
        let mass = stuck as f64 * 0.5 / (96.0 * 96.0);
        let mean = bd.layer_map(0).mean();
        // Voids: BD's mean thickness exceeds the deposited mass (B&S: density < 1).
        assert!(mean > 1.5 * mass, "BD mean {mean} vs mass {mass}");
        // Never less than the mass.
        let mut rd = LayerMaps::new(96, 96, 1);
        RandomDeposition::new(6.0, 0.5)
            .grow(&mut rd, 0, &g, 3)
            .unwrap();
        assert!((rd.layer_map(0).mean() - mass).abs() < 1e-6);
        // Lateral sticking correlates columns; BD's surface is rougher than RD's at equal
        // mass is not guaranteed at this size, so only porosity is asserted.
    }

    #[test]
    fn respects_coverage_and_is_deterministic() {
        let cov = Map::from_fn(40, 40, |x, y| (x + y) % 5 != 0);
        let g = GeomMaps::new(Map::new(40, 40, 1.0), Map::new(40, 40, 1.0), cov, None).unwrap();
        let run = || {
            let mut lm = LayerMaps::new(40, 40, 1);
            BallisticDeposition::new(3.0, 1.0)
                .grow(&mut lm, 0, &g, 8)
                .unwrap();
            lm
        };
        let a = run();
        for y in 0..40 {
            for x in 0..40 {
                if (x + y) % 5 == 0 {
                    assert_eq!(a.get(0, x, y), 0.0);
                }
            }
        }
        assert_eq!(
            a.layer_map(0).map(f32::to_bits),
            run().layer_map(0).map(f32::to_bits)
        );
        let mut lm = LayerMaps::new(40, 40, 1);
        assert!(BallisticDeposition::new(f32::NAN, 1.0)
            .grow(&mut lm, 0, &g, 0)
            .is_err());
        assert!(BallisticDeposition::new(1.0, -1.0)
            .grow(&mut lm, 0, &g, 0)
            .is_err());
        assert!(BallisticDeposition::new(1e7, 1.0)
            .grow(&mut lm, 0, &g, 0)
            .is_err());
    }
}
