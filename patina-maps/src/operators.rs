//! Thickness operators over a stack of layer maps (DH96 §4; docs/reference.md §6).
//!
//! - [`coat`]: add material to one layer (a new top layer, or thicken the top layer of the
//!   same material);
//! - [`erode`]: remove thickness from the top of the stack down, exhausting layers in turn;
//! - [`fill`]: fill depressions: where the total is below a level, raise it to the level with
//!   one layer's material;
//! - [`polish`]: cut everything above a level, exposing lower layers on raised areas;
//! - [`offset`]: shift one layer's thickness by a (signed) amount, clamped at zero.
//!
//! All operators act only on covered texels, never produce a negative thickness (every
//! layer is clamped at 0), and work in place, one texel column at a time (no allocation per
//! texel). Amounts are in µm, either [`Amount::Uniform`] or per texel ([`Amount::PerTexel`]).
//!
//! Algebra (tested below): `erode(a); erode(b)` equals `erode(a + b)`; `coat(top, a)` then
//! `erode(a)` restores the stack; `polish(l)` is idempotent; `fill(l)` then `polish(l)` leaves
//! the total at exactly `l` everywhere covered.

use crate::growth::{check_geom, check_layer};
use crate::{GeomMaps, LayerMaps, Map, MapError};

/// An amount of thickness (µm): the same everywhere, or one value per texel.
#[derive(Clone, Copy, Debug)]
pub enum Amount<'a> {
    /// One value for every texel.
    Uniform(f32),
    /// One value per texel (same size as the layer maps).
    PerTexel(&'a Map<f32>),
}

impl Amount<'_> {
    #[inline]
    fn at(&self, idx: usize) -> f32 {
        match self {
            Amount::Uniform(v) => *v,
            Amount::PerTexel(m) => m.as_slice()[idx],
        }
    }

    /// Checks size and values: finite, and `>= 0` unless `signed`.
    fn validate(
        &self,
        what: &'static str,
        layers: &LayerMaps,
        signed: bool,
    ) -> Result<(), MapError> {
        let min = if signed { -f32::MAX } else { 0.0 };
        match self {
            Amount::Uniform(v) => {
                if v.is_finite() && *v >= min {
                    Ok(())
                } else {
                    Err(MapError::BadParameter {
                        name: what,
                        value: f64::from(*v),
                        requirement: if signed { "finite" } else { "finite and >= 0" },
                    })
                }
            }
            Amount::PerTexel(m) => {
                m.check_size(what, layers.width(), layers.height())?;
                m.check_range(what, min, f32::MAX)
            }
        }
    }
}

fn prepare(layers: &LayerMaps, geom: &GeomMaps) -> Result<(), MapError> {
    check_geom(layers, geom)
}

/// Removes `amount` from the top of `column` down; returns what could not be removed.
#[inline]
fn erode_column(column: &mut [f32], mut amount: f32) -> f32 {
    for d in column.iter_mut().rev() {
        if amount <= 0.0 {
            break;
        }
        if *d > amount {
            *d -= amount;
            amount = 0.0;
        } else {
            amount -= *d;
            *d = 0.0;
        }
    }
    amount.max(0.0)
}

/// Adds `amount` to `layer` on covered texels.
///
/// To coat with a new material, use a layer above every present one (e.g. from
/// [`LayerMaps::push_layer`]); to thicken the top layer, use its index. Coating a layer that
/// has material above it adds under that material, as the index order says.
pub fn coat(
    layers: &mut LayerMaps,
    layer: usize,
    amount: Amount<'_>,
    geom: &GeomMaps,
) -> Result<(), MapError> {
    check_layer(layers, layer)?;
    prepare(layers, geom)?;
    amount.validate("coat amount", layers, false)?;
    let w = layers.width();
    let cov = geom.coverage.as_slice();
    layers.add_with(layer, |x, y| {
        let i = y * w + x;
        if cov[i] {
            amount.at(i)
        } else {
            0.0
        }
    });
    Ok(())
}

/// Removes `amount` from the top of the stack down on covered texels, exhausting each layer
/// before eating into the one below; never below zero (the metal is not eroded).
pub fn erode(layers: &mut LayerMaps, amount: Amount<'_>, geom: &GeomMaps) -> Result<(), MapError> {
    prepare(layers, geom)?;
    amount.validate("erode amount", layers, false)?;
    let w = layers.width();
    let cov = geom.coverage.as_slice();
    layers.update_columns(|x, y, col| {
        let i = y * w + x;
        if cov[i] {
            erode_column(col, amount.at(i));
        }
    });
    Ok(())
}

/// Fills depressions: on covered texels whose total thickness is below `level` µm, adds the
/// difference to `layer`.
pub fn fill(
    layers: &mut LayerMaps,
    layer: usize,
    level: f32,
    geom: &GeomMaps,
) -> Result<(), MapError> {
    check_layer(layers, layer)?;
    prepare(layers, geom)?;
    Amount::Uniform(level).validate("fill level", layers, false)?;
    let w = layers.width();
    let cov = geom.coverage.as_slice();
    layers.update_columns(|x, y, col| {
        if cov[y * w + x] {
            let total: f32 = col.iter().sum();
            if total < level {
                // Written so that the new total is `level` to rounding: the layer gets
                // level minus the others.
                let others = total - col[layer];
                col[layer] = (level - others).max(col[layer]);
            }
        }
    });
    Ok(())
}

/// Polishes: on covered texels whose total thickness exceeds `level` µm, cuts the excess from
/// the top down (exposing lower layers on raised areas).
pub fn polish(layers: &mut LayerMaps, level: f32, geom: &GeomMaps) -> Result<(), MapError> {
    prepare(layers, geom)?;
    Amount::Uniform(level).validate("polish level", layers, false)?;
    let w = layers.width();
    let cov = geom.coverage.as_slice();
    layers.update_columns(|x, y, col| {
        if cov[y * w + x] {
            // Keep the bottom `level` µm of the stack, layer by layer.
            let mut room = level;
            for d in col.iter_mut() {
                if *d > room {
                    *d = room;
                }
                room -= *d;
            }
        }
    });
    Ok(())
}

/// Shifts `layer` by `delta` µm (positive or negative) on covered texels, clamping at 0.
pub fn offset(
    layers: &mut LayerMaps,
    layer: usize,
    delta: Amount<'_>,
    geom: &GeomMaps,
) -> Result<(), MapError> {
    check_layer(layers, layer)?;
    prepare(layers, geom)?;
    delta.validate("offset delta", layers, true)?;
    let w = layers.width();
    let cov = geom.coverage.as_slice();
    layers.update_columns(|x, y, col| {
        let i = y * w + x;
        if cov[i] {
            col[layer] = (col[layer] + delta.at(i)).max(0.0);
        }
    });
    Ok(())
}

/// Mean total thickness over covered texels (0 if none), a convenient `fill`/`polish` level.
#[must_use]
pub fn mean_total(layers: &LayerMaps, geom: &GeomMaps) -> f32 {
    let t = layers.totals();
    let (mut s, mut n) = (0.0f64, 0usize);
    for (&v, &c) in t.as_slice().iter().zip(geom.coverage.as_slice()) {
        if c {
            s += f64::from(v);
            n += 1;
        }
    }
    if n == 0 {
        0.0
    } else {
        (s / n as f64) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::growth::RandomDeposition;
    use patina_testkit::{check, Rng};

    /// A rough 3-layer stack on a 40x30 map with a hole in the coverage.
    fn stack(seed: u64) -> (LayerMaps, GeomMaps) {
        let cov = Map::from_fn(40, 30, |x, y| !(10..14).contains(&x) || y > 20);
        let g = GeomMaps::new(Map::new(40, 30, 1.0), Map::new(40, 30, 1.0), cov, None).unwrap();
        let mut lm = LayerMaps::new(40, 30, 3);
        for (l, amount) in [(0usize, 0.4f32), (1, 0.25), (2, 0.5)] {
            RandomDeposition::new(3.0, amount)
                .grow(&mut lm, l, &g, seed + l as u64)
                .unwrap();
        }
        (lm, g)
    }

    fn assert_close(a: &LayerMaps, b: &LayerMaps, tol: f32) {
        for l in 0..a.layer_count() {
            for y in 0..a.height() {
                for x in 0..a.width() {
                    let (p, q) = (a.get(l, x, y), b.get(l, x, y));
                    assert!((p - q).abs() <= tol, "layer {l} ({x},{y}): {p} vs {q}");
                }
            }
        }
    }

    fn assert_non_negative(a: &LayerMaps) {
        for l in 0..a.layer_count() {
            for y in 0..a.height() {
                for x in 0..a.width() {
                    assert!(a.get(l, x, y) >= 0.0);
                }
            }
        }
    }

    #[test]
    fn erode_column_exhausts_layers_top_down() {
        let mut c = [1.0f32, 2.0, 0.5];
        assert_eq!(erode_column(&mut c, 1.0), 0.0);
        assert_eq!(c, [1.0, 1.5, 0.0]);
        assert_eq!(erode_column(&mut c, 5.0), 2.5);
        assert_eq!(c, [0.0, 0.0, 0.0]);
    }

    /// Each property below runs on 24 random cases, each on a random stack (seed 0..1000).
    const CASES: usize = 24;

    #[test]
    fn erode_a_then_b_is_erode_a_plus_b() {
        let input = |rng: &mut Rng| {
            (
                rng.f32_in(0.0..3.0),
                rng.f32_in(0.0..3.0),
                rng.u64_in(0..1000),
            )
        };
        check(0x4f50_0001, CASES, input, |&(a, b, seed)| {
            let (mut one, g) = stack(seed);
            let mut two = one.clone();
            erode(&mut one, Amount::Uniform(a), &g).unwrap();
            erode(&mut one, Amount::Uniform(b), &g).unwrap();
            erode(&mut two, Amount::Uniform(a + b), &g).unwrap();
            assert_close(&one, &two, 2e-5);
            assert_non_negative(&one);
        });
    }

    #[test]
    fn coat_then_erode_restores() {
        let input = |rng: &mut Rng| (rng.f32_in(0.0..5.0), rng.u64_in(0..1000));
        check(0x4f50_0002, CASES, input, |&(a, seed)| {
            let (orig, g) = stack(seed);
            let mut lm = orig.clone();
            coat(&mut lm, 2, Amount::Uniform(a), &g).unwrap();
            erode(&mut lm, Amount::Uniform(a), &g).unwrap();
            assert_close(&lm, &orig, 2e-5);
        });
    }

    #[test]
    fn polish_is_idempotent() {
        let input = |rng: &mut Rng| (rng.f32_in(0.0..4.0), rng.u64_in(0..1000));
        check(0x4f50_0003, CASES, input, |&(level, seed)| {
            let (mut lm, g) = stack(seed);
            polish(&mut lm, level, &g).unwrap();
            let once = lm.clone();
            polish(&mut lm, level, &g).unwrap();
            assert_eq!(lm, once);
            assert_non_negative(&lm);
        });
    }

    #[test]
    fn fill_then_polish_is_level() {
        let input = |rng: &mut Rng| (rng.f32_in(0.0..5.0), rng.u64_in(0..1000));
        check(0x4f50_0004, CASES, input, |&(level, seed)| {
            let (mut lm, g) = stack(seed);
            fill(&mut lm, 2, level, &g).unwrap();
            polish(&mut lm, level, &g).unwrap();
            for y in 0..lm.height() {
                for x in 0..lm.width() {
                    if g.coverage.get(x, y) {
                        assert!((lm.total(x, y) - level).abs() < 1e-5);
                    }
                }
            }
        });
    }

    #[test]
    fn polish_exposes_lower_layers_on_raised_areas() {
        let g = GeomMaps::uniform(2, 1, 1.0, 1.0).unwrap();
        let mut lm = LayerMaps::new(2, 1, 2);
        lm.set(0, 0, 0, 1.0);
        lm.set(1, 0, 0, 3.0); // total 4: raised
        lm.set(0, 1, 0, 1.0);
        lm.set(1, 1, 0, 0.5); // total 1.5: low
        polish(&mut lm, 1.2, &g).unwrap();
        assert_eq!(lm.get(0, 0, 0), 1.0);
        assert!((lm.get(1, 0, 0) - 0.2).abs() < 1e-6);
        polish(&mut lm, 0.5, &g).unwrap();
        assert_eq!((lm.get(0, 0, 0), lm.get(1, 0, 0)), (0.5, 0.0));
        assert_eq!((lm.get(0, 1, 0), lm.get(1, 1, 0)), (0.5, 0.0));
    }

    #[test]
    fn fill_raises_only_depressions() {
        let g = GeomMaps::uniform(2, 1, 1.0, 1.0).unwrap();
        let mut lm = LayerMaps::new(2, 1, 2);
        lm.set(0, 0, 0, 3.0);
        lm.set(0, 1, 0, 1.0);
        fill(&mut lm, 1, 2.0, &g).unwrap();
        assert_eq!(lm.get(1, 0, 0), 0.0);
        assert_eq!(lm.get(1, 1, 0), 1.0);
    }

    #[test]
    fn offset_clamps_and_respects_coverage() {
        let (mut lm, g) = stack(1);
        let before = lm.clone();
        offset(&mut lm, 1, Amount::Uniform(-100.0), &g).unwrap();
        for y in 0..30 {
            for x in 0..40 {
                let expect = if g.coverage.get(x, y) {
                    0.0
                } else {
                    before.get(1, x, y)
                };
                assert_eq!(lm.get(1, x, y), expect);
            }
        }
        offset(&mut lm, 1, Amount::Uniform(0.75), &g).unwrap();
        assert_eq!(lm.get(1, 0, 0), 0.75);
        assert_eq!(lm.get(1, 11, 5), 0.0);
    }

    #[test]
    fn uncovered_texels_are_untouched_and_bad_amounts_rejected() {
        let (mut lm, g) = stack(2);
        coat(&mut lm, 0, Amount::Uniform(1.0), &g).unwrap();
        fill(&mut lm, 0, 100.0, &g).unwrap();
        assert_eq!(lm.total(11, 5), 0.0);
        assert!(coat(&mut lm, 0, Amount::Uniform(-1.0), &g).is_err());
        assert!(erode(&mut lm, Amount::Uniform(f32::NAN), &g).is_err());
        assert!(coat(&mut lm, 3, Amount::Uniform(1.0), &g).is_err());
        let wrong = Map::new(3, 3, 1.0f32);
        assert!(erode(&mut lm, Amount::PerTexel(&wrong), &g).is_err());
        let mut neg = Map::new(40, 30, 1.0f32);
        neg.set(7, 8, -0.1);
        let e = erode(&mut lm, Amount::PerTexel(&neg), &g).unwrap_err();
        assert!(matches!(e, MapError::OutOfRange { x: 7, y: 8, .. }));
        // Signed offsets accept negative per-texel deltas.
        assert!(offset(&mut lm, 0, Amount::PerTexel(&neg), &g).is_ok());
    }
}
