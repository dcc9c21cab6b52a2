//! Structure-of-arrays values over [`LANES`] shading points, for hosts that batch their hits
//! (wavefront CPU renderers, array APIs): [`F32s`] per scalar, [`Vec3s`] per direction or RGB
//! value, and the Kubelka-Munk optics of a layer and of a stack at [`LANES`] thicknesses at
//! once ([`crate::km::Km::optics_lanes`], [`OpticsLanes`]). The layered BSDF over lanes is
//! [`crate::bsdf::lanes`].
//!
//! The Kubelka-Munk kernels run four lanes per SIMD register with the operations of the
//! scalar [`Km::optics`] and [`Optics::over`], so lane `l` has, bit for bit, the value those
//! give for lane `l`'s inputs (tested in `tests/lanes.rs`).

use glam::Vec3;

use crate::km::{over4, Km, Optics, Optics4};
use crate::math::F4;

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

/// Four lanes `4h..4h + 4` of `a` in one register.
#[inline(always)]
fn load4(a: &F32s, h: usize) -> F4 {
    F4::new([a[4 * h], a[4 * h + 1], a[4 * h + 2], a[4 * h + 3]])
}

/// Writes a register to lanes `4h..4h + 4` of `a`.
#[inline(always)]
fn store4(v: F4, a: &mut F32s, h: usize) {
    a[4 * h..4 * h + 4].copy_from_slice(&v.to_array());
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
        let mut out = substrate;
        for c in 0..3 {
            for h in 0..LANES / 4 {
                let load = |o: &OpticsLanes| Optics4 {
                    r: load4(o.r.channel(c), h),
                    r_below: load4(o.r_below.channel(c), h),
                    t: load4(o.t.channel(c), h),
                };
                let mut acc = load(&substrate);
                for layer in &bottom_first {
                    acc = over4(load(layer), acc);
                }
                store4(acc.r, out.r.channel_mut(c), h);
                store4(acc.r_below, out.r_below.channel_mut(c), h);
                store4(acc.t, out.t.channel_mut(c), h);
            }
        }
        out
    }
}

impl Km<Vec3> {
    /// [`Km::optics`] at every lane's thickness `d[l]` (µm, finite, `>= 0`), four lanes per
    /// register: lane `l` is `self.optics(d[l])`, bit for bit.
    #[inline]
    #[must_use]
    pub fn optics_lanes(&self, d: &F32s) -> OpticsLanes {
        let mut out = OpticsLanes::default();
        for h in 0..LANES / 4 {
            let dh = load4(d, h);
            for c in 0..3 {
                let (r, t) = self.channel_rt_lanes(c, dh);
                store4(r, out.r.channel_mut(c), h);
                store4(t, out.t.channel_mut(c), h);
            }
        }
        out.r_below = out.r;
        out
    }
}
