//! A 3-vector padded to four lanes, for the force kernel.
//!
//! Every operation works lane by lane on plain `f64` (no fused multiply–add),
//! so LLVM maps one `V4` operation to one 256-bit instruction where the CPU
//! has AVX, or to two 128-bit ones where it has only SSE2, and both give the
//! same bits: IEEE 754 rounds `+ − × ÷ √` exactly the same at any vector
//! width. [`simd_fn!`] compiles a function for AVX2 as well and picks the
//! copy the CPU can run.
//!
//! The fourth lane is padding: it is zero for vectors made by [`V4::from3`]
//! and is never read by [`V4::dot`], [`V4::to3`] or the cross product's three
//! useful lanes.

use crate::mesh::Vec3;
use std::ops::{Add, AddAssign, Mul, Neg, Sub};

/// `[x, y, z, pad]`, aligned so one load fills one 256-bit register.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub struct V4(pub [f64; 4]);

impl V4 {
    pub const ZERO: V4 = V4([0.0; 4]);

    #[inline(always)]
    pub fn from3(v: &Vec3) -> V4 {
        V4([v.x, v.y, v.z, 0.0])
    }

    #[inline(always)]
    pub fn to3(self) -> Vec3 {
        Vec3::new(self.0[0], self.0[1], self.0[2])
    }

    #[inline(always)]
    pub fn dot(self, o: V4) -> f64 {
        let a = self.0;
        let b = o.0;
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    }

    /// `self × o` (the padding lane is `pa·pb − pb·pa`, zero for finite pads).
    #[inline(always)]
    pub fn cross(self, o: V4) -> V4 {
        let a = self.0;
        let b = o.0;
        V4([
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
            a[3] * b[3] - b[3] * a[3],
        ])
    }
}

impl Add for V4 {
    type Output = V4;
    #[inline(always)]
    fn add(self, o: V4) -> V4 {
        let (a, b) = (self.0, o.0);
        V4([a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]])
    }
}

impl Sub for V4 {
    type Output = V4;
    #[inline(always)]
    fn sub(self, o: V4) -> V4 {
        let (a, b) = (self.0, o.0);
        V4([a[0] - b[0], a[1] - b[1], a[2] - b[2], a[3] - b[3]])
    }
}

impl Mul<f64> for V4 {
    type Output = V4;
    #[inline(always)]
    fn mul(self, s: f64) -> V4 {
        let a = self.0;
        V4([a[0] * s, a[1] * s, a[2] * s, a[3] * s])
    }
}

impl Neg for V4 {
    type Output = V4;
    #[inline(always)]
    fn neg(self) -> V4 {
        let a = self.0;
        V4([-a[0], -a[1], -a[2], -a[3]])
    }
}

impl AddAssign for V4 {
    #[inline(always)]
    fn add_assign(&mut self, o: V4) {
        *self = *self + o;
    }
}

/// Four lanes of `f64`: one value for each of four faces (or corners) that
/// the kernel handles side by side.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub struct F4(pub [f64; 4]);

impl F4 {
    pub const ZERO: F4 = F4([0.0; 4]);

    #[inline(always)]
    pub fn splat(x: f64) -> F4 {
        F4([x; 4])
    }

    #[inline(always)]
    pub fn sqrt(self) -> F4 {
        let a = self.0;
        F4([a[0].sqrt(), a[1].sqrt(), a[2].sqrt(), a[3].sqrt()])
    }

    /// `h / x` where `x > 0`, else 0.
    #[inline(always)]
    pub fn scaled_inverse(self, h: f64) -> F4 {
        let a = self.0;
        let f = |x: f64| if x > 0.0 { h / x } else { 0.0 };
        F4([f(a[0]), f(a[1]), f(a[2]), f(a[3])])
    }
}

macro_rules! lanewise {
    ($tr:ident, $f:ident, $op:tt) => {
        impl std::ops::$tr for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                let (a, b) = (self.0, o.0);
                F4([a[0] $op b[0], a[1] $op b[1], a[2] $op b[2], a[3] $op b[3]])
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);

impl AddAssign for F4 {
    #[inline(always)]
    fn add_assign(&mut self, o: F4) {
        *self = *self + o;
    }
}

/// Four 3-vectors in structure-of-arrays form (lane `l` is `(x[l], y[l], z[l])`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub struct P4 {
    pub x: F4,
    pub y: F4,
    pub z: F4,
}

impl P4 {
    pub const ZERO: P4 = P4 {
        x: F4::ZERO,
        y: F4::ZERO,
        z: F4::ZERO,
    };

    /// The points `pos[idx[l]]`.
    #[inline(always)]
    pub fn gather(pos: &[V4], idx: &[u32; 4]) -> P4 {
        let p = [
            pos[idx[0] as usize].0,
            pos[idx[1] as usize].0,
            pos[idx[2] as usize].0,
            pos[idx[3] as usize].0,
        ];
        P4 {
            x: F4([p[0][0], p[1][0], p[2][0], p[3][0]]),
            y: F4([p[0][1], p[1][1], p[2][1], p[3][1]]),
            z: F4([p[0][2], p[1][2], p[2][2], p[3][2]]),
        }
    }

    /// Every lane set to `v`.
    #[inline(always)]
    pub fn splat(v: V4) -> P4 {
        P4 {
            x: F4::splat(v.0[0]),
            y: F4::splat(v.0[1]),
            z: F4::splat(v.0[2]),
        }
    }

    /// Lane `l` as a padded 3-vector.
    #[inline(always)]
    pub fn lane(&self, l: usize) -> V4 {
        V4([self.x.0[l], self.y.0[l], self.z.0[l], 0.0])
    }

    #[inline(always)]
    pub fn cross(self, o: P4) -> P4 {
        P4 {
            x: self.y * o.z - self.z * o.y,
            y: self.z * o.x - self.x * o.z,
            z: self.x * o.y - self.y * o.x,
        }
    }

    #[inline(always)]
    pub fn dot(self, o: P4) -> F4 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    /// Each lane scaled by its own factor.
    #[inline(always)]
    pub fn scale(self, s: F4) -> P4 {
        P4 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
}

impl Add for P4 {
    type Output = P4;
    #[inline(always)]
    fn add(self, o: P4) -> P4 {
        P4 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
}

impl Sub for P4 {
    type Output = P4;
    #[inline(always)]
    fn sub(self, o: P4) -> P4 {
        P4 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
}

impl AddAssign for P4 {
    #[inline(always)]
    fn add_assign(&mut self, o: P4) {
        *self = *self + o;
    }
}

static BASELINE_ONLY: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Make the force kernel run its baseline copy even where the CPU has AVX2
/// (for tests and benchmarks: both copies give the same bits).
pub fn force_baseline_kernel(on: bool) {
    BASELINE_ONLY.store(on, std::sync::atomic::Ordering::Relaxed);
}

/// The copy of the force kernel that runs on this CPU.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SimdLevel {
    /// Compiled for the baseline CPU of the build (SSE2 on x86-64).
    Baseline,
    /// Compiled for AVX2 (16 vector registers).
    Avx2,
    /// Compiled for AVX-512 (F, VL): the same 4-lane code with 32 registers.
    Avx512,
}

/// The copy of the force kernel that runs on this CPU (all give the same bits).
pub fn simd_level() -> SimdLevel {
    if BASELINE_ONLY.load(std::sync::atomic::Ordering::Relaxed) {
        return SimdLevel::Baseline;
    }
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl")
        {
            return SimdLevel::Avx512;
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            return SimdLevel::Avx2;
        }
    }
    SimdLevel::Baseline
}

/// Defines a function whose body is compiled twice, for the baseline CPU and
/// for AVX2, and runs the AVX2 copy when the CPU has it (same bits either
/// way, see the module notes). The body should use `#[inline(always)]` code
/// only, so that all of it is compiled for the chosen target.
macro_rules! simd_fn {
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block
    ) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            fn body($($arg: $ty),*) $(-> $ret)? $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                fn avx2($($arg: $ty),*) $(-> $ret)? {
                    body($($arg),*)
                }
                #[target_feature(enable = "avx512f,avx512vl")]
                fn avx512($($arg: $ty),*) $(-> $ret)? {
                    body($($arg),*)
                }
                match $crate::energy::v4::simd_level() {
                    // SAFETY: the CPU has these features (checked by `simd_level`).
                    #[allow(unsafe_code)]
                    $crate::energy::v4::SimdLevel::Avx512 => return unsafe { avx512($($arg),*) },
                    #[allow(unsafe_code)]
                    $crate::energy::v4::SimdLevel::Avx2 => return unsafe { avx2($($arg),*) },
                    $crate::energy::v4::SimdLevel::Baseline => {}
                }
            }
            body($($arg),*)
        }
    };
}
pub(crate) use simd_fn;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cross_and_dot_match_nalgebra() {
        let a = Vec3::new(0.3, -1.2, 2.5);
        let b = Vec3::new(-0.7, 0.4, 1.9);
        let c = V4::from3(&a).cross(V4::from3(&b));
        assert_eq!(c.to3(), a.cross(&b));
        assert_eq!(c.0[3], 0.0);
        assert_eq!(V4::from3(&a).dot(V4::from3(&b)), a.dot(&b));
        let s = (V4::from3(&a) - V4::from3(&b)) * 2.0 + -V4::from3(&a);
        assert_eq!(s.to3(), (a - b) * 2.0 - a);
    }
}
