//! CPU propagation: the f64 reference (the truth every other path is checked
//! against) and the f32 path that uses the GPU's formula
//! ([`Affine32::compose`]), on one thread or on all. All rely on the level
//! order of [`crate::flat`]: a parent's slot precedes its children's, so one
//! forward sweep suffices.
//!
//! The fast path ([`CpuPlan`]) does not sweep whole levels: a level of a
//! million-node crowd is megabytes, so by the time a level's children are
//! composed their parents' worlds have left the cache and are read from memory
//! a second time (~1.5× the bytes of a copy). Level order also keeps the
//! children of consecutive parents consecutive, so the plan cuts the first
//! wide level into *tiles* of a few thousand nodes' subtrees and sweeps each
//! tile's contiguous range on every level below, while the parents it reads
//! are still in cache. Tiles are independent, so threads take whole tiles.

use glam::DAffine3;
use rayon::prelude::*;

use crate::{flat::ROOT, math::Affine32};

/// `world[i] = world[parent[i]] × local[i]` in f64.
pub fn propagate_f64(parent: &[u32], local: &[DAffine3]) -> Vec<DAffine3> {
    let mut world: Vec<DAffine3> = Vec::with_capacity(local.len());
    for (i, (&p, l)) in parent.iter().zip(local).enumerate() {
        let w = if p == ROOT {
            *l
        } else {
            debug_assert!((p as usize) < i, "parent {p} of slot {i} must precede it");
            world[p as usize] * *l
        };
        world.push(w);
    }
    world
}

/// The f64 locals rounded to the f32 layout the GPU reads.
pub fn locals_f32(local: &[DAffine3]) -> Vec<Affine32> {
    local.iter().map(Affine32::from_daffine).collect()
}

/// The GPU's formula on one thread, in slot order (any order in which
/// parents precede children).
pub fn propagate_f32(parent: &[u32], local: &[Affine32]) -> Vec<Affine32> {
    let mut world = Vec::new();
    propagate_f32_into(parent, local, &mut world);
    world
}

/// [`propagate_f32`] into a reused buffer. Reuse matters more than it looks:
/// a fresh 48 MB output for a million nodes costs ~12k first-touch page
/// faults per frame, which took longer than the propagation itself.
pub fn propagate_f32_into(parent: &[u32], local: &[Affine32], world: &mut Vec<Affine32>) {
    assert_eq!(parent.len(), local.len());
    world.resize(local.len(), Affine32::IDENTITY);
    sweep_in_order(parent, local, world);
}

/// Slots `0 .. world.len()` in slot order, each parent before its child.
fn sweep_in_order(parent: &[u32], local: &[Affine32], world: &mut [Affine32]) {
    for i in 0..world.len() {
        let p = parent[i];
        world[i] = if p == ROOT {
            local[i]
        } else {
            assert!((p as usize) < i, "parent {p} of slot {i} must precede it");
            world[p as usize].compose(&local[i])
        };
    }
}

/// The GPU's formula over a [`CpuPlan`] of a level-ordered layout, on all
/// threads (a plan made here; reuse a [`CpuPlan`] to propagate every frame).
pub fn propagate_f32_parallel(
    parent: &[u32],
    level_offsets: &[u32],
    local: &[Affine32],
) -> Vec<Affine32> {
    let mut world = Vec::new();
    CpuPlan::new(parent, level_offsets).run_parallel(parent, local, &mut world);
    world
}

/// Nodes per tile: a tile's worlds (48 bytes each) stay well inside a 1–2 MB
/// L2 cache while its next level is composed.
pub const TILE_NODES: usize = 8192;

/// A cache-tiled order for propagating one level-ordered layout (see the
/// module documentation). Made once per layout; [`CpuPlan::run`] and
/// [`CpuPlan::run_parallel`] give exactly [`propagate_f32`]'s result.
#[derive(Debug, Clone)]
pub struct CpuPlan {
    len: usize,
    kernel: Kernel,
    /// Slots `..top` (the narrow levels above the first wide one) are swept
    /// in order before any tile.
    top: usize,
    /// Slot ranges, tile after tile, one range per level from the split level
    /// down; tile `t` is `ranges[tile_starts[t]..tile_starts[t + 1]]`.
    ranges: Vec<(u32, u32)>,
    tile_starts: Vec<u32>,
}

impl CpuPlan {
    /// Plans `parent` in the level order `level_offsets` describes. A layout
    /// whose parents are not in level order, or whose parents within a level
    /// are not ascending, is planned as one sequential sweep (still correct
    /// where every parent precedes its child).
    pub fn new(parent: &[u32], level_offsets: &[u32]) -> CpuPlan {
        CpuPlan::with_tile(parent, level_offsets, TILE_NODES)
    }

    /// [`CpuPlan::new`] with tiles of about `tile_nodes` nodes.
    pub fn with_tile(parent: &[u32], level_offsets: &[u32], tile_nodes: usize) -> CpuPlan {
        let len = parent.len();
        let kernel = Kernel::best();
        let sequential = CpuPlan {
            len,
            kernel,
            top: len,
            ranges: Vec::new(),
            tile_starts: vec![0],
        };
        let levels = level_offsets.len().saturating_sub(1);
        if level_offsets.last().map(|&e| e as usize) != Some(len) || levels < 2 {
            return sequential;
        }
        let range = |l: usize| level_offsets[l] as usize..level_offsets[l + 1] as usize;
        // Level order: roots only on level 0, every parent on the level
        // above, ascending within a level.
        for l in 0..levels {
            let r = range(l);
            let ok = if l == 0 {
                parent[r].iter().all(|&p| p == ROOT)
            } else {
                let above = range(l - 1);
                parent[r.clone()]
                    .iter()
                    .all(|&p| above.contains(&(p as usize)))
                    && parent[r].windows(2).all(|w| w[0] <= w[1])
            };
            if !ok {
                return sequential;
            }
        }
        // Split at the first level wide enough to give every thread tiles.
        let Some(split) = (0..levels).find(|&l| range(l).len() >= 64) else {
            return sequential;
        };
        let top = level_offsets[split] as usize;
        // Subtree sizes (below the split level), children before parents.
        let mut size = vec![1u32; len - top];
        for i in (top..len).rev() {
            let p = parent[i] as usize;
            if p != ROOT as usize && p >= top {
                size[p - top] += size[i - top];
            }
        }
        let mut ranges = Vec::new();
        let mut tile_starts = vec![0u32];
        let split_range = range(split);
        let mut a = split_range.start;
        while a < split_range.end {
            let mut b = a;
            let mut nodes = 0usize;
            while b < split_range.end && (b == a || nodes + (size[b - top] as usize) <= tile_nodes)
            {
                nodes += size[b - top] as usize;
                b += 1;
            }
            // The tile's range on each level: the children of the range above.
            let (mut lo, mut hi) = (a, b);
            for l in split..levels {
                if lo == hi {
                    break;
                }
                ranges.push((lo as u32, hi as u32));
                if l + 1 == levels {
                    break;
                }
                let next = range(l + 1);
                let kids = &parent[next.clone()];
                let first = kids.partition_point(|&p| (p as usize) < lo);
                let last = kids.partition_point(|&p| (p as usize) < hi);
                (lo, hi) = (next.start + first, next.start + last);
            }
            tile_starts.push(ranges.len() as u32);
            a = b;
        }
        CpuPlan {
            len,
            kernel,
            top,
            ranges,
            tile_starts,
        }
    }

    /// The same plan composing with `kernel` (every kernel gives the same
    /// bits; this is for tests and benchmarks).
    pub fn with_kernel(mut self, kernel: Kernel) -> CpuPlan {
        self.kernel = if kernel.available() {
            kernel
        } else {
            Kernel::Portable
        };
        self
    }

    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// Number of tiles (0 for a sequential plan).
    pub fn tiles(&self) -> usize {
        self.tile_starts.len() - 1
    }

    fn tile(&self, t: usize) -> &[(u32, u32)] {
        &self.ranges[self.tile_starts[t] as usize..self.tile_starts[t + 1] as usize]
    }

    fn check(&self, parent: &[u32], local: &[Affine32], world: &mut Vec<Affine32>) {
        assert_eq!(
            parent.len(),
            self.len,
            "the plan was made for another layout"
        );
        assert_eq!(local.len(), self.len);
        world.resize(self.len, Affine32::IDENTITY);
    }

    /// Propagates on the calling thread.
    pub fn run(&self, parent: &[u32], local: &[Affine32], world: &mut Vec<Affine32>) {
        self.check(parent, local, world);
        self.run_top(parent, local, world);
        for t in 0..self.tiles() {
            let mut above = (0, self.top);
            for &(lo, hi) in self.tile(t) {
                let (lo, hi) = (lo as usize, hi as usize);
                let (done, rest) = world.split_at_mut(lo);
                let parents = &done[above.0..above.1];
                self.kernel
                    .sweep(lo, parent, local, above.0, parents, &mut rest[..hi - lo]);
                above = (lo, hi);
            }
        }
    }

    /// Propagates with tiles spread over rayon's threads.
    pub fn run_parallel(&self, parent: &[u32], local: &[Affine32], world: &mut Vec<Affine32>) {
        self.check(parent, local, world);
        self.run_top(parent, local, world);
        let shared = SharedWorld(world.as_mut_ptr(), world.len());
        (0..self.tiles()).into_par_iter().for_each(|t| {
            let mut above = (0, self.top);
            for &(lo, hi) in self.tile(t) {
                let (lo, hi) = (lo as usize, hi as usize);
                // SAFETY: the plan's ranges are disjoint and each belongs to
                // one tile, so only this task touches `lo..hi`; `above` is
                // either the top, finished before the tiles started and
                // written by no task, or this tile's range on the level above,
                // which only this task wrote and which lies below `lo`.
                let (parents, out) =
                    unsafe { (shared.get(above.0, above.1), shared.get_mut(lo, hi)) };
                self.kernel.sweep(lo, parent, local, above.0, parents, out);
                above = (lo, hi);
            }
        });
    }

    fn run_top(&self, parent: &[u32], local: &[Affine32], world: &mut [Affine32]) {
        sweep_in_order(parent, local, &mut world[..self.top]);
    }
}

/// The world buffer shared by the tile tasks of [`CpuPlan::run_parallel`].
struct SharedWorld(*mut Affine32, usize);

// SAFETY: tasks access the buffer only through `split`, whose contract keeps
// their writes disjoint.
unsafe impl Sync for SharedWorld {}

impl SharedWorld {
    /// Slots `lo..hi`, read only.
    ///
    /// # Safety
    /// No task may write `lo..hi` while the slice lives.
    unsafe fn get(&self, lo: usize, hi: usize) -> &[Affine32] {
        assert!(lo <= hi && hi <= self.1);
        // SAFETY: in bounds (checked above); no writer is the caller's contract.
        unsafe { std::slice::from_raw_parts(self.0.add(lo), hi - lo) }
    }

    /// Slots `lo..hi`, written.
    ///
    /// # Safety
    /// No other task may read or write `lo..hi` while the slice lives.
    #[allow(clippy::mut_from_ref)]
    unsafe fn get_mut(&self, lo: usize, hi: usize) -> &mut [Affine32] {
        assert!(lo <= hi && hi <= self.1);
        // SAFETY: in bounds (checked above); exclusivity is the caller's contract.
        unsafe { std::slice::from_raw_parts_mut(self.0.add(lo), hi - lo) }
    }
}

/// How [`CpuPlan`] composes a range: the same formula and the same rounding
/// (mul and add in [`Affine32::compose`]'s order, no fused multiply-add), so
/// every kernel gives bit-identical worlds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// [`Affine32::compose`]: four-wide SIMD through glam.
    Portable,
    /// x86-64 AVX: rows 0 and 1 of the child in one 8-wide register, about
    /// half the instructions; chosen at run time where the CPU has AVX.
    Avx,
    /// x86-64 AVX-512: all three rows in one 16-wide register (masked load
    /// and store of the 12 floats); chosen where the CPU has AVX-512F.
    Avx512,
}

impl Kernel {
    pub fn best() -> Kernel {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx512f") {
                return Kernel::Avx512;
            }
            if std::is_x86_feature_detected!("avx") {
                return Kernel::Avx;
            }
        }
        Kernel::Portable
    }

    /// Whether this CPU can run the kernel.
    pub fn available(self) -> bool {
        match self {
            Kernel::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx => std::is_x86_feature_detected!("avx"),
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 => std::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// Slots `start .. start + out.len()`, whose parents all lie in
    /// `parents`, the worlds of slots `base .. base + parents.len()`.
    #[inline]
    fn sweep(
        self,
        start: usize,
        parent: &[u32],
        local: &[Affine32],
        base: usize,
        parents: &[Affine32],
        out: &mut [Affine32],
    ) {
        let parent = &parent[start..start + out.len()];
        let local = &local[start..start + out.len()];
        match self {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `Kernel::Avx` is only chosen where the CPU has AVX
            // (`best` and `with_kernel` check).
            Kernel::Avx => unsafe { avx::sweep(parent, local, base, parents, out) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above, for AVX-512F.
            Kernel::Avx512 => unsafe { avx::sweep512(parent, local, base, parents, out) },
            _ => {
                for ((w, &p), l) in out.iter_mut().zip(parent).zip(local) {
                    *w = if p == ROOT {
                        *l
                    } else {
                        // Out of `parents` (a plan for another layout) fails
                        // the bounds check.
                        parents[(p as usize).wrapping_sub(base)].compose(l)
                    };
                }
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx {
    use std::arch::x86_64::*;

    use crate::{flat::ROOT, math::Affine32};

    /// [`super::Kernel::sweep`] with AVX.
    ///
    /// # Safety
    /// The CPU must have AVX.
    #[target_feature(enable = "avx")]
    pub unsafe fn sweep(
        parent: &[u32],
        local: &[Affine32],
        base: usize,
        parents: &[Affine32],
        out: &mut [Affine32],
    ) {
        for ((w, &p), l) in out.iter_mut().zip(parent).zip(local) {
            *w = if p == ROOT {
                *l
            } else {
                compose(&parents[(p as usize).wrapping_sub(base)], l)
            };
        }
    }

    /// [`super::Kernel::sweep`] with AVX-512F.
    ///
    /// # Safety
    /// The CPU must have AVX-512F.
    #[target_feature(enable = "avx512f")]
    pub unsafe fn sweep512(
        parent: &[u32],
        local: &[Affine32],
        base: usize,
        parents: &[Affine32],
        out: &mut [Affine32],
    ) {
        for ((w, &p), l) in out.iter_mut().zip(parent).zip(local) {
            if p == ROOT {
                *w = *l;
            } else {
                compose512(&parents[(p as usize).wrapping_sub(base)], l, w);
            }
        }
    }

    /// [`Affine32::compose`] into `c`, with the three rows side by side in
    /// one register, the same operations in the same order. It stores
    /// straight into the output: a masked store to a temporary that is then
    /// copied defeats store-to-load forwarding (measured 2-3× slower).
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn compose512(a: &Affine32, b: &Affine32, c: &mut Affine32) {
        const ROWS: __mmask16 = 0x0FFF;
        let keep_w = _mm512_setr_epi32(0, 0, 0, -1, 0, 0, 0, -1, 0, 0, 0, -1, 0, 0, 0, 0);
        let ap: *const f32 = a.rows.as_ptr().cast();
        let bp: *const f32 = b.rows.as_ptr().cast();
        let cp: *mut f32 = c.rows.as_mut_ptr().cast();
        // SAFETY: an `Affine32` is 12 contiguous f32; the masked load and
        // store touch lanes 0..12 only, the row loads 4 floats each.
        unsafe {
            let av = _mm512_maskz_loadu_ps(ROWS, ap);
            let b0 = _mm512_broadcast_f32x4(_mm_loadu_ps(bp));
            let b1 = _mm512_broadcast_f32x4(_mm_loadu_ps(bp.add(4)));
            let b2 = _mm512_broadcast_f32x4(_mm_loadu_ps(bp.add(8)));
            let r = _mm512_add_ps(
                _mm512_add_ps(
                    _mm512_add_ps(
                        _mm512_mul_ps(b0, _mm512_permute_ps::<0x00>(av)),
                        _mm512_mul_ps(b1, _mm512_permute_ps::<0x55>(av)),
                    ),
                    _mm512_mul_ps(b2, _mm512_permute_ps::<0xAA>(av)),
                ),
                _mm512_castsi512_ps(_mm512_and_si512(_mm512_castps_si512(av), keep_w)),
            );
            _mm512_mask_storeu_ps(cp, ROWS, r);
        }
    }

    /// [`Affine32::compose`] with the same operations in the same order:
    /// `row_i = ((b0·a_i0 + b1·a_i1) + b2·a_i2) + (0, 0, 0, a_i3)`, rows 0
    /// and 1 in one 256-bit register, row 2 in the low half of another.
    #[target_feature(enable = "avx")]
    #[inline]
    fn compose(a: &Affine32, b: &Affine32) -> Affine32 {
        let ap: *const f32 = a.rows.as_ptr().cast();
        let bp: *const __m128 = b.rows.as_ptr().cast();
        let mut c = Affine32::IDENTITY;
        let cp: *mut f32 = c.rows.as_mut_ptr().cast();
        // SAFETY: an `Affine32` is 12 contiguous f32 (`repr(C)`), so offsets
        // 0..8 and 8..12 of `a` and `c` and rows 0..3 of `b` are in bounds;
        // the loads and stores are unaligned.
        unsafe {
            let b = [
                _mm256_broadcast_ps(&*bp),
                _mm256_broadcast_ps(&*bp.add(1)),
                _mm256_broadcast_ps(&*bp.add(2)),
            ];
            let r01 = two_rows(&b, _mm256_loadu_ps(ap));
            let r2 = two_rows(&b, _mm256_zextps128_ps256(_mm_loadu_ps(ap.add(8))));
            _mm256_storeu_ps(cp, r01);
            _mm_storeu_ps(cp.add(8), _mm256_castps256_ps128(r2));
        }
        c
    }

    /// Two rows of [`compose`]: `a` holds rows `i` and `j` of the parent,
    /// `b` the local's three rows, each in both halves.
    #[target_feature(enable = "avx")]
    #[inline]
    fn two_rows(b: &[__m256; 3], a: __m256) -> __m256 {
        let keep_w = _mm256_castsi256_ps(_mm256_setr_epi32(0, 0, 0, -1, 0, 0, 0, -1));
        _mm256_add_ps(
            _mm256_add_ps(
                _mm256_add_ps(
                    _mm256_mul_ps(b[0], _mm256_permute_ps::<0x00>(a)),
                    _mm256_mul_ps(b[1], _mm256_permute_ps::<0x55>(a)),
                ),
                _mm256_mul_ps(b[2], _mm256_permute_ps::<0xAA>(a)),
            ),
            _mm256_and_ps(a, keep_w),
        )
    }
}
