//! A minimal `f64` complex number: just what the thin-film optics need, in `no_std`.
//!
//! `sqrt` is the principal branch with the cut on the negative real axis, and a point on the
//! cut maps to the upper half-plane whatever the sign of its zero imaginary part
//! (`sqrt(-4 - 0i) = 2i`), so that an evanescent wave's normal wavenumber comes out decaying
//! (see `optics::thin_film`). C99's `csqrt` would give `-2i` there.

use core::ops::{Add, Div, Mul, Neg, Sub};

/// A complex number `re + i im`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Complex {
    /// Real part.
    pub re: f64,
    /// Imaginary part.
    pub im: f64,
}

impl Complex {
    /// Zero.
    pub const ZERO: Complex = Complex::new(0.0, 0.0);
    /// One.
    pub const ONE: Complex = Complex::new(1.0, 0.0);
    /// The imaginary unit.
    pub const I: Complex = Complex::new(0.0, 1.0);

    /// `re + i im`.
    #[inline]
    #[must_use]
    pub const fn new(re: f64, im: f64) -> Complex {
        Complex { re, im }
    }

    /// The real number `re + 0i`.
    #[inline]
    #[must_use]
    pub const fn real(re: f64) -> Complex {
        Complex { re, im: 0.0 }
    }

    /// Complex conjugate `re - i im`.
    #[inline]
    #[must_use]
    pub fn conj(self) -> Complex {
        Complex::new(self.re, -self.im)
    }

    /// Squared modulus `re² + im²` (no square root: what a reflectance `|r|²` needs).
    #[inline]
    #[must_use]
    pub fn norm_sqr(self) -> f64 {
        self.re * self.re + self.im * self.im
    }

    /// Modulus `|z|`, without overflow or underflow in the intermediate squares.
    #[inline]
    #[must_use]
    pub fn abs(self) -> f64 {
        libm::hypot(self.re, self.im)
    }

    /// `self * k` for a real `k`.
    #[inline]
    #[must_use]
    pub fn scale(self, k: f64) -> Complex {
        Complex::new(self.re * k, self.im * k)
    }

    /// `e^z = e^re (cos im + i sin im)`.
    #[inline]
    #[must_use]
    pub fn exp(self) -> Complex {
        let m = libm::exp(self.re);
        let (s, c) = libm::sincos(self.im);
        Complex::new(m * c, m * s)
    }

    /// Principal square root: `re >= 0`; on the negative real axis the root is `+i sqrt|re|`.
    #[inline]
    #[must_use]
    pub fn sqrt(self) -> Complex {
        if self.re == 0.0 && self.im == 0.0 {
            return Complex::ZERO;
        }
        // t = sqrt((|re| + |z|) / 2) is the larger of the root's two parts; the other follows
        // from im = 2 re_root im_root without the cancellation of sqrt((|z| - |re|) / 2).
        let t = libm::sqrt(0.5 * (libm::fabs(self.re) + self.abs()));
        if self.re >= 0.0 {
            Complex::new(t, self.im / (2.0 * t))
        } else {
            // `im < 0.0` is false for -0.0: the cut belongs to the upper half-plane.
            let im = if self.im < 0.0 { -t } else { t };
            Complex::new(libm::fabs(self.im) / (2.0 * t), im)
        }
    }

    /// `self^n` by repeated squaring (`n = 0` gives one).
    #[inline]
    #[must_use]
    pub fn powu(self, mut n: u32) -> Complex {
        let (mut base, mut acc) = (self, Complex::ONE);
        while n > 0 {
            if n & 1 == 1 {
                acc = acc * base;
            }
            base = base * base;
            n >>= 1;
        }
        acc
    }
}

impl From<f64> for Complex {
    #[inline]
    fn from(re: f64) -> Complex {
        Complex::real(re)
    }
}

impl Add for Complex {
    type Output = Complex;
    #[inline]
    fn add(self, o: Complex) -> Complex {
        Complex::new(self.re + o.re, self.im + o.im)
    }
}

impl Sub for Complex {
    type Output = Complex;
    #[inline]
    fn sub(self, o: Complex) -> Complex {
        Complex::new(self.re - o.re, self.im - o.im)
    }
}

impl Neg for Complex {
    type Output = Complex;
    #[inline]
    fn neg(self) -> Complex {
        Complex::new(-self.re, -self.im)
    }
}

impl Mul for Complex {
    type Output = Complex;
    #[inline]
    fn mul(self, o: Complex) -> Complex {
        Complex::new(
            self.re * o.re - self.im * o.im,
            self.re * o.im + self.im * o.re,
        )
    }
}

impl Mul<f64> for Complex {
    type Output = Complex;
    #[inline]
    fn mul(self, k: f64) -> Complex {
        self.scale(k)
    }
}

impl Div for Complex {
    type Output = Complex;
    /// Smith's algorithm (Smith 1962, CACM 5(8) 435): dividing through by the larger part of
    /// the divisor keeps `|o|²` from overflowing or underflowing.
    #[inline]
    fn div(self, o: Complex) -> Complex {
        if libm::fabs(o.re) >= libm::fabs(o.im) {
            let ratio = o.im / o.re;
            let den = o.re + o.im * ratio;
            Complex::new(
                (self.re + self.im * ratio) / den,
                (self.im - self.re * ratio) / den,
            )
        } else {
            let ratio = o.re / o.im;
            let den = o.re * ratio + o.im;
            Complex::new(
                (self.re * ratio + self.im) / den,
                (self.im * ratio - self.re) / den,
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Complex, b: Complex, tol: f64) -> bool {
        (a - b).abs() <= tol * (1.0 + b.abs())
    }

    #[test]
    fn arithmetic_matches_hand_values() {
        let (a, b) = (Complex::new(1.0, 2.0), Complex::new(3.0, -4.0));
        assert_eq!(a + b, Complex::new(4.0, -2.0));
        assert_eq!(a - b, Complex::new(-2.0, 6.0));
        assert_eq!(a * b, Complex::new(11.0, 2.0));
        // (1 + 2i)/(3 - 4i) = (1 + 2i)(3 + 4i)/25 = (-5 + 10i)/25
        assert!(close(a / b, Complex::new(-0.2, 0.4), 1e-15));
        assert!(close(
            b / Complex::new(0.5, 8.0) * Complex::new(0.5, 8.0),
            b,
            1e-15
        ));
        assert_eq!(a.conj(), Complex::new(1.0, -2.0));
        assert_eq!(b.norm_sqr(), 25.0);
        assert_eq!(b.abs(), 5.0);
        assert_eq!(-a, Complex::new(-1.0, -2.0));
    }

    #[test]
    fn division_survives_huge_and_tiny_divisors() {
        let q = Complex::new(1e300, 1e300) / Complex::new(1e300, 1e300);
        assert!(close(q, Complex::ONE, 1e-15), "{q:?}");
        let q = Complex::new(1e-300, 0.0) / Complex::new(0.0, 1e-300);
        assert!(close(q, Complex::new(0.0, -1.0), 1e-15), "{q:?}");
    }

    #[test]
    fn exp_is_euler() {
        let z = Complex::new(0.5, core::f64::consts::FRAC_PI_3).exp();
        let m = libm::exp(0.5);
        assert!(close(z, Complex::new(0.5 * m, 0.75f64.sqrt() * m), 1e-15));
        assert!(close(
            Complex::new(0.0, core::f64::consts::PI).exp(),
            -Complex::ONE,
            1e-15
        ));
    }

    #[test]
    fn sqrt_is_the_principal_branch() {
        for (re, im) in [
            (4.0, 0.0),
            (-4.0, 0.0),
            (0.0, 2.0),
            (3.0, -4.0),
            (-3.0, 4.0),
            (-3.0, -4.0),
        ] {
            let z = Complex::new(re, im);
            let r = z.sqrt();
            assert!(close(r * r, z, 1e-15), "{z:?} -> {r:?}");
            assert!(r.re >= 0.0, "{z:?} -> {r:?}");
        }
        assert_eq!(Complex::new(-4.0, 0.0).sqrt(), Complex::new(0.0, 2.0));
        assert_eq!(Complex::new(-4.0, -0.0).sqrt(), Complex::new(0.0, 2.0));
        assert_eq!(Complex::new(-3.0, -4.0).sqrt(), Complex::new(1.0, -2.0));
        assert_eq!(Complex::ZERO.sqrt(), Complex::ZERO);
        // A tiny imaginary part beside a large real one: no cancellation.
        let r = Complex::new(1.0, 1e-20).sqrt();
        assert!((r.im - 5e-21).abs() < 1e-36, "{r:?}");
        let r = Complex::new(-1.0, 1e-20).sqrt();
        assert!((r.re - 5e-21).abs() < 1e-36, "{r:?}");
    }

    #[test]
    fn powu_is_repeated_multiplication() {
        let z = Complex::new(0.3, -0.8);
        let mut acc = Complex::ONE;
        for n in 0..40 {
            assert!(close(z.powu(n), acc, 1e-13), "n = {n}");
            acc = acc * z;
        }
        assert_eq!(Complex::I.powu(6), Complex::new(-1.0, 0.0));
    }
}
