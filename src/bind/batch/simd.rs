//! Lanes of f32 for the batched sampler: [`Simd`], implemented by a portable
//! [`Array`] (each operation a loop the compiler may vectorise) and, on x86-64,
//! by AVX2 and AVX-512 registers (each operation one instruction).
//!
//! Every implementation performs the same IEEE operations, so they give the
//! same bits for finite inputs (`min` and `max` differ only on NaN).

use std::ops::{Add, Div, Mul, Sub};

/// `N` lanes of f32 and the operations the sampler needs. Every method with
/// a body, here and in the impls, is `#[inline(always)]`, so that it is
/// compiled inside the kernel's `#[target_feature]` entry point and its
/// intrinsics become single instructions (a test checks).
pub(super) trait Simd:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    const N: usize;
    type Mask: Copy;
    /// `x` in every lane.
    ///
    /// # Safety
    /// The CPU has the lanes' instruction set (none for [`Array`]). The
    /// constructors (this, [`load`](Self::load), [`transpose_in`](Self::transpose_in))
    /// are the only ways to make lanes, so a value of the type proves it,
    /// and every other operation is safe.
    unsafe fn splat(x: f32) -> Self;
    /// `x` in every lane, on the proof of `self`.
    #[inline(always)]
    fn splat_as(self, x: f32) -> Self {
        // SAFETY: `self` exists, so the CPU has the lanes' features.
        unsafe { Self::splat(x) }
    }
    /// Lanes from `a[..N]`.
    ///
    /// # Safety
    /// As [`splat`](Self::splat).
    unsafe fn load(a: &[f32]) -> Self;
    /// Lanes from `a[..N]`, on the proof of `self`.
    #[inline(always)]
    fn load_as(self, a: &[f32]) -> Self {
        // SAFETY: `self` exists, so the CPU has the lanes' features.
        unsafe { Self::load(a) }
    }
    /// Lanes into `a[..N]`.
    fn store(self, a: &mut [f32]);
    fn sqrt(self) -> Self;
    fn floor(self) -> Self;
    /// To the nearest integer, ties to even.
    fn round(self) -> Self;
    fn min(self, b: Self) -> Self;
    fn max(self, b: Self) -> Self;
    /// `self < b`, lane by lane.
    fn lt(self, b: Self) -> Self::Mask;
    fn eq(self, b: Self) -> Self::Mask;
    /// `m ? a : b`, lane by lane.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Whether any lane of `m` is set.
    fn any(m: Self::Mask) -> bool;
    /// The x, y, z and w lanes of the vec4s `a[..N]`, one per lane.
    ///
    /// # Safety
    /// As [`splat`](Self::splat).
    unsafe fn transpose_in(a: &[[f32; 4]]) -> [Self; 4];
    /// [`transpose_in`](Self::transpose_in), on the proof of `self`.
    #[inline(always)]
    fn transpose_in_as(self, a: &[[f32; 4]]) -> [Self; 4] {
        // SAFETY: `self` exists, so the CPU has the lanes' features.
        unsafe { Self::transpose_in(a) }
    }
    /// The inverse: lane `l`'s vec4 into `out[l]`.
    fn transpose_out(v: [Self; 4], out: &mut [[f32; 4]]);
}

/// Portable lanes: an array, each operation a loop.
#[derive(Debug, Clone, Copy)]
pub(super) struct Array<const N: usize>([f32; N]);

macro_rules! array_op {
    ($trait:ident, $f:ident, $op:tt) => {
        impl<const N: usize> $trait for Array<N> {
            type Output = Self;
            #[inline(always)]
            fn $f(mut self, b: Self) -> Self {
                for (a, b) in self.0.iter_mut().zip(b.0) {
                    *a $op b;
                }
                self
            }
        }
    };
}
array_op!(Add, add, +=);
array_op!(Sub, sub, -=);
array_op!(Mul, mul, *=);
array_op!(Div, div, /=);

impl<const N: usize> Array<N> {
    #[inline(always)]
    fn map(mut self, f: impl Fn(f32) -> f32) -> Self {
        for a in &mut self.0 {
            *a = f(*a);
        }
        self
    }

    #[inline(always)]
    fn zip(mut self, b: Self, f: impl Fn(f32, f32) -> f32) -> Self {
        for (a, b) in self.0.iter_mut().zip(b.0) {
            *a = f(*a, b);
        }
        self
    }

    #[inline(always)]
    fn test(self, b: Self, f: impl Fn(f32, f32) -> bool) -> [bool; N] {
        let mut m = [false; N];
        for ((m, a), b) in m.iter_mut().zip(self.0).zip(b.0) {
            *m = f(a, b);
        }
        m
    }
}

impl<const N: usize> Simd for Array<N> {
    const N: usize = N;
    type Mask = [bool; N];

    #[inline(always)]
    unsafe fn splat(x: f32) -> Self {
        Array([x; N])
    }
    #[inline(always)]
    unsafe fn load(a: &[f32]) -> Self {
        let mut l = [0.0; N];
        l.copy_from_slice(&a[..N]);
        Array(l)
    }
    #[inline(always)]
    fn store(self, a: &mut [f32]) {
        a[..N].copy_from_slice(&self.0);
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(f32::sqrt)
    }
    #[inline(always)]
    fn floor(self) -> Self {
        self.map(f32::floor)
    }
    #[inline(always)]
    fn round(self) -> Self {
        self.map(f32::round_ties_even)
    }
    #[inline(always)]
    fn min(self, b: Self) -> Self {
        self.zip(b, |a, b| if b < a { b } else { a })
    }
    #[inline(always)]
    fn max(self, b: Self) -> Self {
        self.zip(b, |a, b| if b > a { b } else { a })
    }
    #[inline(always)]
    fn lt(self, b: Self) -> [bool; N] {
        self.test(b, |a, b| a < b)
    }
    #[inline(always)]
    fn eq(self, b: Self) -> [bool; N] {
        self.test(b, |a, b| a == b)
    }
    #[inline(always)]
    fn select(m: [bool; N], a: Self, mut b: Self) -> Self {
        for ((b, a), m) in b.0.iter_mut().zip(a.0).zip(m) {
            if m {
                *b = a;
            }
        }
        b
    }
    #[inline(always)]
    fn any(m: [bool; N]) -> bool {
        m.contains(&true)
    }
    #[inline(always)]
    unsafe fn transpose_in(a: &[[f32; 4]]) -> [Self; 4] {
        let mut v = [Array([0.0; N]); 4];
        for (l, a) in a[..N].iter().enumerate() {
            for (v, &a) in v.iter_mut().zip(a) {
                v.0[l] = a;
            }
        }
        v
    }
    #[inline(always)]
    fn transpose_out(v: [Self; 4], out: &mut [[f32; 4]]) {
        for (l, o) in out[..N].iter_mut().enumerate() {
            *o = [v[0].0[l], v[1].0[l], v[2].0[l], v[3].0[l]];
        }
    }
}

/// AVX2 and AVX-512 registers. Only the `#[target_feature]` entry points
/// of [`super`] (called where the CPU has the feature) instantiate the
/// kernel with these, so every intrinsic below runs on a CPU that has it
/// and is inlined into code compiled for it.
#[cfg(target_arch = "x86_64")]
pub(super) mod x86 {
    use std::arch::x86_64::*;

    use super::*;

    /// 8 lanes in one AVX register.
    #[derive(Clone, Copy)]
    pub(in crate::bind::batch) struct Avx2(__m256);

    /// 16 lanes in one AVX-512 register.
    #[derive(Clone, Copy)]
    pub(in crate::bind::batch) struct Avx512(__m512);

    macro_rules! ops {
        ($t:ident, $add:ident, $sub:ident, $mul:ident, $div:ident) => {
            impl Add for $t {
                type Output = Self;
                #[inline(always)]
                fn add(self, b: Self) -> Self {
                    // SAFETY (here and below): see the module's note.
                    $t(unsafe { $add(self.0, b.0) })
                }
            }
            impl Sub for $t {
                type Output = Self;
                #[inline(always)]
                fn sub(self, b: Self) -> Self {
                    $t(unsafe { $sub(self.0, b.0) })
                }
            }
            impl Mul for $t {
                type Output = Self;
                #[inline(always)]
                fn mul(self, b: Self) -> Self {
                    $t(unsafe { $mul(self.0, b.0) })
                }
            }
            impl Div for $t {
                type Output = Self;
                #[inline(always)]
                fn div(self, b: Self) -> Self {
                    $t(unsafe { $div(self.0, b.0) })
                }
            }
        };
    }
    ops!(
        Avx2,
        _mm256_add_ps,
        _mm256_sub_ps,
        _mm256_mul_ps,
        _mm256_div_ps
    );
    ops!(
        Avx512,
        _mm512_add_ps,
        _mm512_sub_ps,
        _mm512_mul_ps,
        _mm512_div_ps
    );

    const NEAREST: i32 = _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC;
    const DOWN: i32 = _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC;

    impl Simd for Avx2 {
        const N: usize = 8;
        type Mask = __m256;

        #[inline(always)]
        unsafe fn splat(x: f32) -> Self {
            Avx2(unsafe { _mm256_set1_ps(x) })
        }
        #[inline(always)]
        unsafe fn load(a: &[f32]) -> Self {
            let a = &a[..8];
            Avx2(unsafe { _mm256_loadu_ps(a.as_ptr()) })
        }
        #[inline(always)]
        fn store(self, a: &mut [f32]) {
            let a = &mut a[..8];
            unsafe { _mm256_storeu_ps(a.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            Avx2(unsafe { _mm256_sqrt_ps(self.0) })
        }
        #[inline(always)]
        fn floor(self) -> Self {
            Avx2(unsafe { _mm256_round_ps::<DOWN>(self.0) })
        }
        #[inline(always)]
        fn round(self) -> Self {
            Avx2(unsafe { _mm256_round_ps::<NEAREST>(self.0) })
        }
        #[inline(always)]
        fn min(self, b: Self) -> Self {
            // `b < a ? b : a`, as the portable lanes.
            Avx2(unsafe { _mm256_min_ps(b.0, self.0) })
        }
        #[inline(always)]
        fn max(self, b: Self) -> Self {
            Avx2(unsafe { _mm256_max_ps(b.0, self.0) })
        }
        #[inline(always)]
        fn lt(self, b: Self) -> __m256 {
            unsafe { _mm256_cmp_ps::<_CMP_LT_OQ>(self.0, b.0) }
        }
        #[inline(always)]
        fn eq(self, b: Self) -> __m256 {
            unsafe { _mm256_cmp_ps::<_CMP_EQ_OQ>(self.0, b.0) }
        }
        #[inline(always)]
        fn select(m: __m256, a: Self, b: Self) -> Self {
            Avx2(unsafe { _mm256_blendv_ps(b.0, a.0, m) })
        }
        #[inline(always)]
        fn any(m: __m256) -> bool {
            unsafe { _mm256_movemask_ps(m) != 0 }
        }
        #[inline(always)]
        unsafe fn transpose_in(a: &[[f32; 4]]) -> [Self; 4] {
            let a = &a[..8];
            unsafe {
                // Lanes l and l + 4 in the halves of r[l]. (No closures
                // here: one compiled apart would lack AVX.)
                #[inline(always)]
                unsafe fn halves(a: &[[f32; 4]], l: usize) -> __m256 {
                    unsafe {
                        let lo = _mm_loadu_ps(a[l].as_ptr());
                        let hi = _mm_loadu_ps(a[l + 4].as_ptr());
                        _mm256_insertf128_ps::<1>(_mm256_castps128_ps256(lo), hi)
                    }
                }
                let r = [halves(a, 0), halves(a, 1), halves(a, 2), halves(a, 3)];
                let t0 = _mm256_unpacklo_ps(r[0], r[1]);
                let t1 = _mm256_unpackhi_ps(r[0], r[1]);
                let t2 = _mm256_unpacklo_ps(r[2], r[3]);
                let t3 = _mm256_unpackhi_ps(r[2], r[3]);
                [
                    Avx2(_mm256_shuffle_ps::<0x44>(t0, t2)),
                    Avx2(_mm256_shuffle_ps::<0xEE>(t0, t2)),
                    Avx2(_mm256_shuffle_ps::<0x44>(t1, t3)),
                    Avx2(_mm256_shuffle_ps::<0xEE>(t1, t3)),
                ]
            }
        }
        #[inline(always)]
        fn transpose_out(v: [Self; 4], out: &mut [[f32; 4]]) {
            let out = &mut out[..8];
            unsafe {
                let t0 = _mm256_unpacklo_ps(v[0].0, v[1].0);
                let t1 = _mm256_unpackhi_ps(v[0].0, v[1].0);
                let t2 = _mm256_unpacklo_ps(v[2].0, v[3].0);
                let t3 = _mm256_unpackhi_ps(v[2].0, v[3].0);
                let r = [
                    _mm256_shuffle_ps::<0x44>(t0, t2),
                    _mm256_shuffle_ps::<0xEE>(t0, t2),
                    _mm256_shuffle_ps::<0x44>(t1, t3),
                    _mm256_shuffle_ps::<0xEE>(t1, t3),
                ];
                for (l, r) in r.into_iter().enumerate() {
                    _mm_storeu_ps(out[l].as_mut_ptr(), _mm256_castps256_ps128(r));
                    _mm_storeu_ps(out[l + 4].as_mut_ptr(), _mm256_extractf128_ps::<1>(r));
                }
            }
        }
    }

    impl Simd for Avx512 {
        const N: usize = 16;
        type Mask = __mmask16;

        #[inline(always)]
        unsafe fn splat(x: f32) -> Self {
            Avx512(unsafe { _mm512_set1_ps(x) })
        }
        #[inline(always)]
        unsafe fn load(a: &[f32]) -> Self {
            let a = &a[..16];
            Avx512(unsafe { _mm512_loadu_ps(a.as_ptr()) })
        }
        #[inline(always)]
        fn store(self, a: &mut [f32]) {
            let a = &mut a[..16];
            unsafe { _mm512_storeu_ps(a.as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            Avx512(unsafe { _mm512_sqrt_ps(self.0) })
        }
        #[inline(always)]
        fn floor(self) -> Self {
            Avx512(unsafe { _mm512_roundscale_ps::<DOWN>(self.0) })
        }
        #[inline(always)]
        fn round(self) -> Self {
            Avx512(unsafe { _mm512_roundscale_ps::<NEAREST>(self.0) })
        }
        #[inline(always)]
        fn min(self, b: Self) -> Self {
            Avx512(unsafe { _mm512_min_ps(b.0, self.0) })
        }
        #[inline(always)]
        fn max(self, b: Self) -> Self {
            Avx512(unsafe { _mm512_max_ps(b.0, self.0) })
        }
        #[inline(always)]
        fn lt(self, b: Self) -> __mmask16 {
            unsafe { _mm512_cmp_ps_mask::<_CMP_LT_OQ>(self.0, b.0) }
        }
        #[inline(always)]
        fn eq(self, b: Self) -> __mmask16 {
            unsafe { _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(self.0, b.0) }
        }
        #[inline(always)]
        fn select(m: __mmask16, a: Self, b: Self) -> Self {
            Avx512(unsafe { _mm512_mask_blend_ps(m, b.0, a.0) })
        }
        #[inline(always)]
        fn any(m: __mmask16) -> bool {
            m != 0
        }
        #[inline(always)]
        unsafe fn transpose_in(a: &[[f32; 4]]) -> [Self; 4] {
            let a = &a[..16];
            unsafe {
                // Lanes l, l + 4, l + 8, l + 12 in the quarters of r[l].
                #[inline(always)]
                unsafe fn quarters(a: &[[f32; 4]], l: usize) -> __m512 {
                    unsafe {
                        let v = _mm512_castps128_ps512(_mm_loadu_ps(a[l].as_ptr()));
                        let v = _mm512_insertf32x4::<1>(v, _mm_loadu_ps(a[l + 4].as_ptr()));
                        let v = _mm512_insertf32x4::<2>(v, _mm_loadu_ps(a[l + 8].as_ptr()));
                        _mm512_insertf32x4::<3>(v, _mm_loadu_ps(a[l + 12].as_ptr()))
                    }
                }
                let r = [
                    quarters(a, 0),
                    quarters(a, 1),
                    quarters(a, 2),
                    quarters(a, 3),
                ];
                let t0 = _mm512_unpacklo_ps(r[0], r[1]);
                let t1 = _mm512_unpackhi_ps(r[0], r[1]);
                let t2 = _mm512_unpacklo_ps(r[2], r[3]);
                let t3 = _mm512_unpackhi_ps(r[2], r[3]);
                [
                    Avx512(_mm512_shuffle_ps::<0x44>(t0, t2)),
                    Avx512(_mm512_shuffle_ps::<0xEE>(t0, t2)),
                    Avx512(_mm512_shuffle_ps::<0x44>(t1, t3)),
                    Avx512(_mm512_shuffle_ps::<0xEE>(t1, t3)),
                ]
            }
        }
        #[inline(always)]
        fn transpose_out(v: [Self; 4], out: &mut [[f32; 4]]) {
            let out = &mut out[..16];
            unsafe {
                let t0 = _mm512_unpacklo_ps(v[0].0, v[1].0);
                let t1 = _mm512_unpackhi_ps(v[0].0, v[1].0);
                let t2 = _mm512_unpacklo_ps(v[2].0, v[3].0);
                let t3 = _mm512_unpackhi_ps(v[2].0, v[3].0);
                let r = [
                    _mm512_shuffle_ps::<0x44>(t0, t2),
                    _mm512_shuffle_ps::<0xEE>(t0, t2),
                    _mm512_shuffle_ps::<0x44>(t1, t3),
                    _mm512_shuffle_ps::<0xEE>(t1, t3),
                ];
                for (l, r) in r.into_iter().enumerate() {
                    _mm_storeu_ps(out[l].as_mut_ptr(), _mm512_extractf32x4_ps::<0>(r));
                    _mm_storeu_ps(out[l + 4].as_mut_ptr(), _mm512_extractf32x4_ps::<1>(r));
                    _mm_storeu_ps(out[l + 8].as_mut_ptr(), _mm512_extractf32x4_ps::<2>(r));
                    _mm_storeu_ps(out[l + 12].as_mut_ptr(), _mm512_extractf32x4_ps::<3>(r));
                }
            }
        }
    }
}

/// Two registers' lanes, each operation issued on both: two independent
/// dependency chains, so a latency-bound kernel keeps twice the work in
/// flight.
#[derive(Clone, Copy)]
#[cfg_attr(
    not(target_arch = "x86_64"),
    allow(dead_code, reason = "only the x86-64 registers are paired")
)]
pub(super) struct Pair<S>(S, S);

macro_rules! pair_op {
    ($trait:ident, $f:ident) => {
        impl<S: Simd> $trait for Pair<S> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, b: Self) -> Self {
                Pair(self.0.$f(b.0), self.1.$f(b.1))
            }
        }
    };
}
pair_op!(Add, add);
pair_op!(Sub, sub);
pair_op!(Mul, mul);
pair_op!(Div, div);

impl<S: Simd> Simd for Pair<S> {
    const N: usize = 2 * S::N;
    type Mask = (S::Mask, S::Mask);

    #[inline(always)]
    unsafe fn splat(x: f32) -> Self {
        // SAFETY: the caller's contract, for both halves.
        unsafe { Pair(S::splat(x), S::splat(x)) }
    }
    #[inline(always)]
    unsafe fn load(a: &[f32]) -> Self {
        // SAFETY: the caller's contract, for both halves.
        unsafe { Pair(S::load(a), S::load(&a[S::N..])) }
    }
    #[inline(always)]
    fn store(self, a: &mut [f32]) {
        self.0.store(a);
        self.1.store(&mut a[S::N..]);
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Pair(self.0.sqrt(), self.1.sqrt())
    }
    #[inline(always)]
    fn floor(self) -> Self {
        Pair(self.0.floor(), self.1.floor())
    }
    #[inline(always)]
    fn round(self) -> Self {
        Pair(self.0.round(), self.1.round())
    }
    #[inline(always)]
    fn min(self, b: Self) -> Self {
        Pair(self.0.min(b.0), self.1.min(b.1))
    }
    #[inline(always)]
    fn max(self, b: Self) -> Self {
        Pair(self.0.max(b.0), self.1.max(b.1))
    }
    #[inline(always)]
    fn lt(self, b: Self) -> Self::Mask {
        (self.0.lt(b.0), self.1.lt(b.1))
    }
    #[inline(always)]
    fn eq(self, b: Self) -> Self::Mask {
        (self.0.eq(b.0), self.1.eq(b.1))
    }
    #[inline(always)]
    fn select(m: Self::Mask, a: Self, b: Self) -> Self {
        Pair(S::select(m.0, a.0, b.0), S::select(m.1, a.1, b.1))
    }
    #[inline(always)]
    fn any(m: Self::Mask) -> bool {
        S::any(m.0) || S::any(m.1)
    }
    #[inline(always)]
    unsafe fn transpose_in(a: &[[f32; 4]]) -> [Self; 4] {
        // SAFETY: the caller's contract, for both halves.
        let [x0, y0, z0, w0] = unsafe { S::transpose_in(a) };
        let [x1, y1, z1, w1] = unsafe { S::transpose_in(&a[S::N..]) };
        [Pair(x0, x1), Pair(y0, y1), Pair(z0, z1), Pair(w0, w1)]
    }
    #[inline(always)]
    fn transpose_out(v: [Self; 4], out: &mut [[f32; 4]]) {
        S::transpose_out([v[0].0, v[1].0, v[2].0, v[3].0], out);
        S::transpose_out([v[0].1, v[1].1, v[2].1, v[3].1], &mut out[S::N..]);
    }
}
