//! Structure-of-arrays values over [`LANES`] shading points, for hosts that batch their hits
//! (wavefront CPU renderers, array APIs): [`F32s`] per scalar, [`Vec3s`] per direction or RGB
//! value, and the Kubelka-Munk optics of a layer and of a stack at [`LANES`] thicknesses at
//! once ([`crate::km::Km::optics_lanes`], [`OpticsLanes`]). The layered BSDF over lanes is
//! [`crate::bsdf::lanes`].
//!
//! The Kubelka-Munk kernels run four lanes per SIMD register with the operations of the
//! scalar [`Km::optics`] and [`Optics::over`], so lane `l` has, bit for bit, the value those
//! give for lane `l`'s inputs (tested in `tests/lanes.rs`).

use core::ops::{Add, Sub};
use glam::Vec3;

use crate::km::{over_wide, Km, Optics, WideOptics};
#[cfg(target_arch = "x86_64")]
use crate::math::{has_avx2, Avx8};
use crate::math::{Wide, F4, F8};

/// Shading points per batch.
pub const LANES: usize = 8;

/// One `f32` per lane.
pub type F32s = [f32; LANES];

/// One 3-vector per lane, as three arrays: a direction (`x`, `y`, `z`, local shading frame) or
/// an RGB value (`x` red, `y` green, `z` blue).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Vec3s {
    /// First components.
    pub x: F32s,
    /// Second components.
    pub y: F32s,
    /// Third components.
    pub z: F32s,
}

impl Vec3s {
    /// All lanes zero.
    pub const ZERO: Vec3s = Vec3s {
        x: [0.0; LANES],
        y: [0.0; LANES],
        z: [0.0; LANES],
    };

    /// `v` in every lane.
    #[inline]
    #[must_use]
    pub fn splat(v: Vec3) -> Self {
        Vec3s {
            x: [v.x; LANES],
            y: [v.y; LANES],
            z: [v.z; LANES],
        }
    }

    /// Lane `l` is `f(l)`.
    #[inline]
    #[must_use]
    pub fn from_fn(mut f: impl FnMut(usize) -> Vec3) -> Self {
        let mut out = Vec3s::ZERO;
        for l in 0..LANES {
            out.set(l, f(l));
        }
        out
    }

    /// Lane `l` (panics if `l >= LANES`).
    #[inline(always)]
    #[must_use]
    pub fn get(&self, l: usize) -> Vec3 {
        Vec3::new(self.x[l], self.y[l], self.z[l])
    }

    /// Sets lane `l` (panics if `l >= LANES`).
    #[inline(always)]
    pub fn set(&mut self, l: usize, v: Vec3) {
        self.x[l] = v.x;
        self.y[l] = v.y;
        self.z[l] = v.z;
    }
}

impl Vec3s {
    /// Channel `c` (0, 1, 2: `x`, `y`, `z`).
    #[inline(always)]
    pub(crate) fn channel(&self, c: usize) -> &F32s {
        match c {
            0 => &self.x,
            1 => &self.y,
            _ => &self.z,
        }
    }

    #[inline(always)]
    pub(crate) fn channel_mut(&mut self, c: usize) -> &mut F32s {
        match c {
            0 => &mut self.x,
            1 => &mut self.y,
            _ => &mut self.z,
        }
    }
}

/// Eight 3-vectors as three `F8` (x, y, z), with glam's `Vec3` arithmetic lane by lane.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Dir8 {
    pub(crate) x: F8,
    pub(crate) y: F8,
    pub(crate) z: F8,
}

impl Add for Dir8 {
    type Output = Dir8;
    #[inline(always)]
    fn add(self, o: Dir8) -> Dir8 {
        Dir8 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
}

impl Sub for Dir8 {
    type Output = Dir8;
    #[inline(always)]
    fn sub(self, o: Dir8) -> Dir8 {
        Dir8 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
}

impl Dir8 {
    /// The lanes of `v`.
    #[inline(always)]
    pub(crate) fn load(v: &Vec3s) -> Dir8 {
        Dir8 {
            x: F8::load(&v.x),
            y: F8::load(&v.y),
            z: F8::load(&v.z),
        }
    }

    /// The lanes as a [`Vec3s`].
    #[inline(always)]
    pub(crate) fn to_vec3s(self) -> Vec3s {
        Vec3s {
            x: self.x.to_array(),
            y: self.y.to_array(),
            z: self.z.to_array(),
        }
    }

    /// Every component times `k` (glam's `f32 * Vec3`, per lane).
    #[inline(always)]
    pub(crate) fn scale(self, k: F8) -> Dir8 {
        Dir8 {
            x: self.x * k,
            y: self.y * k,
            z: self.z * k,
        }
    }

    /// glam's `Vec3::dot`, `(x x' + y y') + z z'`.
    #[inline(always)]
    pub(crate) fn dot(self, o: Dir8) -> F8 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    /// glam's `Vec3::normalize_or(Vec3::Z)`: `self * (1 / length)` where that factor is finite
    /// and positive, `+z` elsewhere.
    #[inline(always)]
    pub(crate) fn normalize_or_z(self) -> Dir8 {
        let rcp = F8::splat(1.0) / self.dot(self).sqrt();
        let normal = rcp.gt(F8::splat(0.0)).and(rcp.lt(F8::splat(f32::INFINITY)));
        Dir8 {
            x: normal.select(self.x * rcp, F8::splat(0.0)),
            y: normal.select(self.y * rcp, F8::splat(0.0)),
            z: normal.select(self.z * rcp, F8::splat(1.0)),
        }
    }
}

/// [`Optics`] of linear RGB at every lane: reflectance from above and below, transmittance.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct OpticsLanes {
    /// Diffuse reflectance for light arriving from above.
    pub r: Vec3s,
    /// Diffuse reflectance for light arriving from below.
    pub r_below: Vec3s,
    /// Diffuse transmittance (either direction).
    pub t: Vec3s,
}

impl OpticsLanes {
    /// [`Optics::opaque`] in every lane: an opaque substrate reflecting `r`.
    #[inline]
    #[must_use]
    pub fn opaque(r: Vec3s) -> Self {
        OpticsLanes {
            r,
            r_below: r,
            t: Vec3s::ZERO,
        }
    }

    /// Lane `l` (panics if `l >= LANES`).
    #[inline]
    #[must_use]
    pub fn get(&self, l: usize) -> Optics<Vec3> {
        Optics {
            r: self.r.get(l),
            r_below: self.r_below.get(l),
            t: self.t.get(l),
        }
    }

    /// [`Optics::over`] lane by lane: `self` laid on top of `below`.
    #[inline]
    #[must_use]
    pub fn over(self, below: OpticsLanes) -> OpticsLanes {
        Self::stack(below, [self])
    }

    /// [`Optics::stack`] lane by lane: `layers`, listed **bottom first**, folded onto
    /// `substrate`. The running composite stays in registers between layers.
    #[inline]
    #[must_use]
    pub fn stack<const N: usize>(substrate: OpticsLanes, bottom_first: [OpticsLanes; N]) -> Self {
        #[cfg(target_arch = "x86_64")]
        if has_avx2() {
            // SAFETY: this CPU runs AVX2 code.
            return unsafe { Self::stack_avx2(&substrate, &bottom_first) };
        }
        Self::stack_with::<F4, N>(&substrate, &bottom_first)
    }

    /// [`Self::stack`] compiled for AVX2: eight lanes per register.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn stack_avx2<const N: usize>(
        substrate: &OpticsLanes,
        bottom_first: &[OpticsLanes; N],
    ) -> Self {
        Self::stack_with::<Avx8, N>(substrate, bottom_first)
    }

    #[inline(always)]
    fn stack_with<W: Wide, const N: usize>(
        substrate: &OpticsLanes,
        bottom_first: &[OpticsLanes; N],
    ) -> Self {
        let mut out = *substrate;
        for c in 0..3 {
            for h in 0..LANES / W::WIDTH {
                let load = |o: &OpticsLanes| WideOptics {
                    r: W::load_lanes(o.r.channel(c), h),
                    r_below: W::load_lanes(o.r_below.channel(c), h),
                    t: W::load_lanes(o.t.channel(c), h),
                };
                let mut acc = load(substrate);
                for layer in bottom_first {
                    acc = over_wide(load(layer), acc);
                }
                acc.r.store_lanes(out.r.channel_mut(c), h);
                acc.r_below.store_lanes(out.r_below.channel_mut(c), h);
                acc.t.store_lanes(out.t.channel_mut(c), h);
            }
        }
        out
    }
}

impl Km<Vec3> {
    /// [`Km::optics`] at every lane's thickness `d[l]` (µm, finite, `>= 0`): lane `l` is
    /// `self.optics(d[l])`, bit for bit. Eight lanes per register on x86-64 CPUs with AVX2
    /// (chosen at run time), four elsewhere.
    #[inline]
    #[must_use]
    pub fn optics_lanes(&self, d: &F32s) -> OpticsLanes {
        #[cfg(target_arch = "x86_64")]
        if has_avx2() {
            // SAFETY: this CPU runs AVX2 code.
            return unsafe { self.optics_lanes_avx2(d) };
        }
        self.optics_lanes_with::<F4>(d)
    }

    /// [`Self::optics_lanes`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn optics_lanes_avx2(&self, d: &F32s) -> OpticsLanes {
        self.optics_lanes_with::<Avx8>(d)
    }

    #[inline(always)]
    pub(crate) fn optics_lanes_with<W: Wide>(&self, d: &F32s) -> OpticsLanes {
        let mut out = OpticsLanes::default();
        for h in 0..LANES / W::WIDTH {
            let dh = W::load_lanes(d, h);
            for c in 0..3 {
                let (r, t) = self.channel_rt_lanes(c, dh);
                r.store_lanes(out.r.channel_mut(c), h);
                t.store_lanes(out.t.channel_mut(c), h);
            }
        }
        out.r_below = out.r;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use patina_testkit::Rng;
    extern crate std;

    /// Both register widths (the portable four lanes and, where this CPU has AVX2, eight)
    /// give the scalar optics bit for bit: `tests/lanes.rs` sees only the width this CPU
    /// picks.
    #[test]
    fn every_width_is_the_scalar_fold_bit_for_bit() {
        let mut rng = Rng::new(24);
        for _ in 0..300 {
            let km = |rng: &mut Rng| {
                let k = Vec3::new(
                    rng.f32_in(0.0..1.0) * 20.0,
                    rng.f32_in(0.0..1.0) * 2.0,
                    rng.f32_in(0.0..1.0) * 0.01,
                );
                let s = Vec3::new(
                    rng.f32_in(0.0..1.0) * 3.0,
                    rng.f32_in(0.0..1.0) * 0.1,
                    rng.f32_in(0.0..1.0) * 30.0,
                );
                Km::new(k, s).unwrap()
            };
            let (a, b) = (km(&mut rng), km(&mut rng));
            let d = |rng: &mut Rng| -> F32s {
                core::array::from_fn(|l| match l {
                    0 => 0.0,
                    1 => 1e-9 * rng.f32_in(0.0..1.0),
                    _ => rng.f32_in(0.0..1.0) * 5.0,
                })
            };
            let (da, db) = (d(&mut rng), d(&mut rng));
            let sub = OpticsLanes::opaque(Vec3s::splat(Vec3::new(0.9, 0.6, 0.5)));
            let mut widths = std::vec![(
                a.optics_lanes_with::<F4>(&da),
                OpticsLanes::stack_with::<F4, 2>(
                    &sub,
                    &[
                        a.optics_lanes_with::<F4>(&da),
                        b.optics_lanes_with::<F4>(&db)
                    ],
                ),
            )];
            #[cfg(target_arch = "x86_64")]
            if has_avx2() {
                // SAFETY: this CPU runs AVX2 code.
                widths.push(unsafe {
                    (
                        a.optics_lanes_avx2(&da),
                        OpticsLanes::stack_avx2(
                            &sub,
                            &[a.optics_lanes_avx2(&da), b.optics_lanes_avx2(&db)],
                        ),
                    )
                });
            }
            for (one, two) in widths {
                for l in 0..LANES {
                    let bits = |o: Optics<Vec3>| {
                        [o.r, o.r_below, o.t].map(|v| v.to_array().map(f32::to_bits))
                    };
                    let (oa, ob) = (a.optics(da[l]), b.optics(db[l]));
                    assert_eq!(bits(one.get(l)), bits(oa), "lane {l}, d {}", da[l]);
                    let want = Optics::stack(Optics::opaque(sub.r.get(l)), [oa, ob]);
                    assert_eq!(bits(two.get(l)), bits(want), "lane {l}");
                }
            }
        }
    }
}
