//! Padded 3-vectors ([`V4`]) and four-lane values ([`L4`], [`Q4`]) for the
//! force kernel.
//!
//! Every operation works lane by lane with `+ − × ÷ √` and comparisons (no
//! fused multiply–add). IEEE 754 rounds these exactly, at any vector width,
//! so the kernel gives the same bits on plain arrays ([`Portable`]) as in AVX
//! registers. [`simd_fn!`] compiles a kernel function once per backend and
//! picks the copy the CPU can run.
//!
//! The fourth lane of a [`V4`] is padding: it is zero for vectors made by
//! [`V4::from3`] and is never read by [`V4::to3`] or the cross product's three
//! useful lanes.

use crate::mesh::Vec3;
use std::ops::{Add, AddAssign, Mul, Neg, Sub};

/// Ask the CPU to bring the cache line holding the start of `r` into its
/// caches (a hint: no effect on any value; nothing on other targets).
#[inline(always)]
pub fn prefetch<T>(r: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch never faults and changes no memory; the pointer
    // comes from a reference.
    #[allow(unsafe_code)]
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>((r as *const T).cast());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = r;
}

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

    /// `self × o` (padding lane 0).
    #[inline(always)]
    pub fn cross(self, o: V4) -> V4 {
        let a = self.0;
        let b = o.0;
        V4([
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
            0.0,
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

/// Four lanes of `f64` as stored between passes (one value for each of four
/// faces, corners or edges handled side by side).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub struct F4(pub [f64; 4]);

/// Four 3-vectors in structure-of-arrays form, as stored between passes
/// (lane `l` is `(x[l], y[l], z[l])`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub struct P4 {
    pub x: F4,
    pub y: F4,
    pub z: F4,
}

impl P4 {
    pub const ZERO: P4 = P4 {
        x: F4([0.0; 4]),
        y: F4([0.0; 4]),
        z: F4([0.0; 4]),
    };

    /// Lane `l` as a padded 3-vector.
    #[inline(always)]
    pub fn lane(&self, l: usize) -> V4 {
        V4([self.x.0[l], self.y.0[l], self.z.0[l], 0.0])
    }
}

/// A backend for four `f64` lanes: plain arrays ([`Portable`]) or one AVX
/// register (`pulp::x86::V3`, a token that the CPU has AVX2). Only `+ − × ÷ √`
/// and comparisons, so every backend gives the same bits.
pub trait Lanes: Copy {
    type R: Copy;
    fn splat(self, x: f64) -> Self::R;
    fn load(self, a: [f64; 4]) -> Self::R;
    fn store(self, r: Self::R) -> [f64; 4];
    fn add(self, a: Self::R, b: Self::R) -> Self::R;
    fn sub(self, a: Self::R, b: Self::R) -> Self::R;
    fn mul(self, a: Self::R, b: Self::R) -> Self::R;
    fn sqrt(self, a: Self::R) -> Self::R;
    /// `h / a` in lanes where `a > 0`, else 0.
    fn scaled_inverse(self, a: Self::R, h: Self::R) -> Self::R;
    /// The first three columns of four rows: `[x, y, z]` of four points.
    fn transpose(self, rows: [[f64; 4]; 4]) -> [Self::R; 3];
    /// The inverse: four rows `[x_l, y_l, z_l, 0]`.
    fn untranspose(self, xyz: [Self::R; 3]) -> [[f64; 4]; 4];
}

/// Four lanes as a plain array (any CPU).
#[derive(Clone, Copy, Debug, Default)]
pub struct Portable;

impl Lanes for Portable {
    type R = [f64; 4];
    #[inline(always)]
    fn splat(self, x: f64) -> [f64; 4] {
        [x; 4]
    }
    #[inline(always)]
    fn load(self, a: [f64; 4]) -> [f64; 4] {
        a
    }
    #[inline(always)]
    fn store(self, r: [f64; 4]) -> [f64; 4] {
        r
    }
    #[inline(always)]
    fn add(self, a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
        std::array::from_fn(|l| a[l] + b[l])
    }
    #[inline(always)]
    fn sub(self, a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
        std::array::from_fn(|l| a[l] - b[l])
    }
    #[inline(always)]
    fn mul(self, a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
        std::array::from_fn(|l| a[l] * b[l])
    }
    #[inline(always)]
    fn sqrt(self, a: [f64; 4]) -> [f64; 4] {
        a.map(f64::sqrt)
    }
    #[inline(always)]
    fn scaled_inverse(self, a: [f64; 4], h: [f64; 4]) -> [f64; 4] {
        std::array::from_fn(|l| if a[l] > 0.0 { h[l] / a[l] } else { 0.0 })
    }
    #[inline(always)]
    fn transpose(self, p: [[f64; 4]; 4]) -> [[f64; 4]; 3] {
        std::array::from_fn(|d| [p[0][d], p[1][d], p[2][d], p[3][d]])
    }
    #[inline(always)]
    fn untranspose(self, [x, y, z]: [[f64; 4]; 3]) -> [[f64; 4]; 4] {
        std::array::from_fn(|l| [x[l], y[l], z[l], 0.0])
    }
}

#[cfg(target_arch = "x86_64")]
mod avx {
    use super::Lanes;
    use pulp::bytemuck::cast;
    use std::arch::x86_64::{__m256d, _CMP_GT_OQ};

    impl Lanes for pulp::x86::V3 {
        type R = __m256d;
        #[inline(always)]
        fn splat(self, x: f64) -> __m256d {
            self.avx._mm256_set1_pd(x)
        }
        #[inline(always)]
        fn load(self, a: [f64; 4]) -> __m256d {
            cast(a)
        }
        #[inline(always)]
        fn store(self, r: __m256d) -> [f64; 4] {
            cast(r)
        }
        #[inline(always)]
        fn add(self, a: __m256d, b: __m256d) -> __m256d {
            self.avx._mm256_add_pd(a, b)
        }
        #[inline(always)]
        fn sub(self, a: __m256d, b: __m256d) -> __m256d {
            self.avx._mm256_sub_pd(a, b)
        }
        #[inline(always)]
        fn mul(self, a: __m256d, b: __m256d) -> __m256d {
            self.avx._mm256_mul_pd(a, b)
        }
        #[inline(always)]
        fn sqrt(self, a: __m256d) -> __m256d {
            self.avx._mm256_sqrt_pd(a)
        }
        #[inline(always)]
        fn scaled_inverse(self, a: __m256d, h: __m256d) -> __m256d {
            let q = self.avx._mm256_div_pd(h, a);
            let positive = self
                .avx
                ._mm256_cmp_pd::<_CMP_GT_OQ>(a, self.avx._mm256_setzero_pd());
            self.avx._mm256_and_pd(positive, q)
        }
        #[inline(always)]
        fn transpose(self, rows: [[f64; 4]; 4]) -> [__m256d; 3] {
            let r: [__m256d; 4] = rows.map(cast);
            let a = &self.avx;
            let t0 = a._mm256_unpacklo_pd(r[0], r[1]); // x0 x1 z0 z1
            let t1 = a._mm256_unpackhi_pd(r[0], r[1]); // y0 y1 w0 w1
            let t2 = a._mm256_unpacklo_pd(r[2], r[3]); // x2 x3 z2 z3
            let t3 = a._mm256_unpackhi_pd(r[2], r[3]); // y2 y3 w2 w3
            [
                a._mm256_permute2f128_pd::<0x20>(t0, t2),
                a._mm256_permute2f128_pd::<0x20>(t1, t3),
                a._mm256_permute2f128_pd::<0x31>(t0, t2),
            ]
        }
        #[inline(always)]
        fn untranspose(self, [x, y, z]: [__m256d; 3]) -> [[f64; 4]; 4] {
            let a = &self.avx;
            let zero = a._mm256_setzero_pd();
            let t0 = a._mm256_unpacklo_pd(x, y); // x0 y0 x2 y2
            let t1 = a._mm256_unpackhi_pd(x, y); // x1 y1 x3 y3
            let t2 = a._mm256_unpacklo_pd(z, zero); // z0 0 z2 0
            let t3 = a._mm256_unpackhi_pd(z, zero); // z1 0 z3 0
            [
                cast(a._mm256_permute2f128_pd::<0x20>(t0, t2)),
                cast(a._mm256_permute2f128_pd::<0x20>(t1, t3)),
                cast(a._mm256_permute2f128_pd::<0x31>(t0, t2)),
                cast(a._mm256_permute2f128_pd::<0x31>(t1, t3)),
            ]
        }
    }
}

/// Four `f64` lanes in a backend's register.
#[derive(Clone, Copy)]
pub struct L4<S: Lanes> {
    r: S::R,
    s: S,
}

impl<S: Lanes> L4<S> {
    #[inline(always)]
    pub fn splat(s: S, x: f64) -> Self {
        L4 { r: s.splat(x), s }
    }
    #[inline(always)]
    pub fn new(s: S, a: [f64; 4]) -> Self {
        L4 { r: s.load(a), s }
    }
    #[inline(always)]
    pub fn load(s: S, a: &F4) -> Self {
        Self::new(s, a.0)
    }
    #[inline(always)]
    pub fn get(self) -> [f64; 4] {
        self.s.store(self.r)
    }
    #[inline(always)]
    pub fn sqrt(self) -> Self {
        L4 {
            r: self.s.sqrt(self.r),
            s: self.s,
        }
    }
    /// `h / x` in lanes where `x > 0`, else 0.
    #[inline(always)]
    pub fn scaled_inverse(self, h: L4<S>) -> Self {
        L4 {
            r: self.s.scaled_inverse(self.r, h.r),
            s: self.s,
        }
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident) => {
        impl<S: Lanes> std::ops::$tr for L4<S> {
            type Output = L4<S>;
            #[inline(always)]
            fn $f(self, o: L4<S>) -> L4<S> {
                L4 {
                    r: self.s.$f(self.r, o.r),
                    s: self.s,
                }
            }
        }
    };
}
lane_op!(Add, add);
lane_op!(Sub, sub);
lane_op!(Mul, mul);

impl<S: Lanes> AddAssign for L4<S> {
    #[inline(always)]
    fn add_assign(&mut self, o: L4<S>) {
        *self = *self + o;
    }
}

/// Four 3-vectors (structure of arrays) in a backend's registers.
#[derive(Clone, Copy)]
pub struct Q4<S: Lanes> {
    pub x: L4<S>,
    pub y: L4<S>,
    pub z: L4<S>,
}

impl<S: Lanes> Q4<S> {
    #[inline(always)]
    pub fn zero(s: S) -> Self {
        Self::splat(s, V4::ZERO)
    }

    /// Every lane set to `v`.
    #[inline(always)]
    pub fn splat(s: S, v: V4) -> Self {
        Q4 {
            x: L4::splat(s, v.0[0]),
            y: L4::splat(s, v.0[1]),
            z: L4::splat(s, v.0[2]),
        }
    }

    /// The points `pos[idx[l]]`.
    #[inline(always)]
    pub fn gather(s: S, pos: &[V4], idx: &[u32; 4]) -> Self {
        // Written out: `idx.map` can stay an out-of-line call.
        let at = |l: usize| pos[idx[l] as usize].0;
        let [x, y, z] = s.transpose([at(0), at(1), at(2), at(3)]);
        Q4 {
            x: L4 { r: x, s },
            y: L4 { r: y, s },
            z: L4 { r: z, s },
        }
    }

    /// Add lane `l` to `acc[idx[l]]`, lane by lane in order.
    #[inline(always)]
    pub fn scatter_add(self, acc: &mut [V4], idx: &[u32; 4]) {
        let rows = self.x.s.untranspose([self.x.r, self.y.r, self.z.r]);
        for l in 0..4 {
            let a = &mut acc[idx[l] as usize];
            *a += V4(rows[l]);
        }
    }

    /// Add lane `l` at `acc[head[l]]` and subtract it at `acc[tail[l]]`,
    /// lane by lane in order.
    #[inline(always)]
    pub fn scatter_ends(self, acc: &mut [V4], head: &[u32; 4], tail: &[u32; 4]) {
        let rows = self.x.s.untranspose([self.x.r, self.y.r, self.z.r]);
        for l in 0..4 {
            let p = V4(rows[l]);
            acc[head[l] as usize] += p;
            let t = &mut acc[tail[l] as usize];
            *t = *t - p;
        }
    }

    #[inline(always)]
    pub fn load(s: S, p: &P4) -> Self {
        Q4 {
            x: L4::load(s, &p.x),
            y: L4::load(s, &p.y),
            z: L4::load(s, &p.z),
        }
    }

    #[inline(always)]
    pub fn get(self) -> P4 {
        P4 {
            x: F4(self.x.get()),
            y: F4(self.y.get()),
            z: F4(self.z.get()),
        }
    }

    #[inline(always)]
    pub fn cross(self, o: Self) -> Self {
        Q4 {
            x: self.y * o.z - self.z * o.y,
            y: self.z * o.x - self.x * o.z,
            z: self.x * o.y - self.y * o.x,
        }
    }

    #[inline(always)]
    pub fn dot(self, o: Self) -> L4<S> {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    /// Each lane scaled by its own factor.
    #[inline(always)]
    pub fn scale(self, f: L4<S>) -> Self {
        Q4 {
            x: self.x * f,
            y: self.y * f,
            z: self.z * f,
        }
    }
}

impl<S: Lanes> Add for Q4<S> {
    type Output = Q4<S>;
    #[inline(always)]
    fn add(self, o: Q4<S>) -> Q4<S> {
        Q4 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
}

impl<S: Lanes> Sub for Q4<S> {
    type Output = Q4<S>;
    #[inline(always)]
    fn sub(self, o: Q4<S>) -> Q4<S> {
        Q4 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
}

impl<S: Lanes> AddAssign for Q4<S> {
    #[inline(always)]
    fn add_assign(&mut self, o: Q4<S>) {
        *self = *self + o;
    }
}

/// The highest copy the kernel may use (`u8::MAX`: no limit), see [`limit_kernel`].
static LIMIT: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(u8::MAX);

/// Make the force kernel run at most the given copy (`None`: the best the CPU
/// has). For tests and benchmarks: every copy gives the same bits.
pub fn limit_kernel(level: Option<SimdLevel>) {
    LIMIT.store(
        level.map_or(u8::MAX, |l| l as u8),
        std::sync::atomic::Ordering::Relaxed,
    );
}

/// The copy of the force kernel that runs on this CPU.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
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
    #[cfg(target_arch = "x86_64")]
    {
        simd_token().map_or(SimdLevel::Baseline, |t| t.0)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        SimdLevel::Baseline
    }
}

/// The SIMD copy to run and the token that proves the CPU has AVX2 (`None`:
/// the portable copy). The CPU's features are detected once.
#[cfg(target_arch = "x86_64")]
pub fn simd_token() -> Option<(SimdLevel, pulp::x86::V3)> {
    static DETECTED: std::sync::OnceLock<Option<(SimdLevel, pulp::x86::V3)>> =
        std::sync::OnceLock::new();
    let limit = LIMIT.load(std::sync::atomic::Ordering::Relaxed);
    if limit == SimdLevel::Baseline as u8 {
        return None;
    }
    let detected = *DETECTED.get_or_init(|| {
        let v3 = pulp::x86::V3::try_new()?;
        let avx512 = std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl");
        Some((
            if avx512 {
                SimdLevel::Avx512
            } else {
                SimdLevel::Avx2
            },
            v3,
        ))
    });
    detected.map(|(level, v3)| {
        if level as u8 > limit {
            (SimdLevel::Avx2, v3)
        } else {
            (level, v3)
        }
    })
}

/// Defines a function whose body, generic over a [`Lanes`] backend `$S` given
/// as `$s`, is compiled for the baseline CPU ([`Portable`]) and for AVX2 and
/// AVX-512 (`pulp::x86::V3`), and runs the best copy the CPU has (the same
/// bits either way). The body should use `#[inline(always)]` code only, so
/// that all of it is compiled for the chosen target.
macro_rules! simd_fn {
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident<$S:ident>($s:ident $(, $arg:ident: $ty:ty)* $(,)?) $(-> $ret:ty)? $body:block
    ) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            fn body<$S: $crate::energy::v4::Lanes>($s: $S, $($arg: $ty),*) $(-> $ret)? $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx,avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
                fn avx2(v3: pulp::x86::V3, $($arg: $ty),*) $(-> $ret)? {
                    body(v3, $($arg),*)
                }
                #[target_feature(enable = "avx,avx2,fma,bmi1,bmi2,lzcnt,popcnt,avx512f,avx512vl")]
                fn avx512(v3: pulp::x86::V3, $($arg: $ty),*) $(-> $ret)? {
                    body(v3, $($arg),*)
                }
                if let Some((level, v3)) = $crate::energy::v4::simd_token() {
                    // SAFETY: the token proves the CPU has AVX2 and the rest of
                    // x86-64-v3; `Avx512` is chosen only where it has AVX-512 F and VL.
                    #[allow(unsafe_code)]
                    return match level {
                        $crate::energy::v4::SimdLevel::Avx512 => unsafe { avx512(v3, $($arg),*) },
                        _ => unsafe { avx2(v3, $($arg),*) },
                    };
                }
            }
            body($crate::energy::v4::Portable, $($arg),*)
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
        let s = (V4::from3(&a) - V4::from3(&b)) * 2.0 + -V4::from3(&a);
        assert_eq!(s.to3(), (a - b) * 2.0 - a);
    }
}
