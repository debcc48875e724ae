//! Scenes larger than one storage-buffer binding.
//!
//! A shader sees at most `maxStorageBufferRange` bytes of a buffer through
//! one binding (128 MiB on lavapipe: 2,796,202 world transforms), but a
//! buffer may be much larger. So the per-slot buffers (parents, locals,
//! worlds, the sampler's records, the cull's placements) are bound through
//! *windows*: dynamic storage-buffer descriptors of a fixed range whose
//! offset is chosen per dispatch, with the window's first item pushed to the
//! kernel so it can index relative to it. Each dispatch's footprint (the
//! items it reads and writes through one binding) is split until it fits
//! one window; when the whole buffer fits, there is one window at 0 and
//! nothing is split.

/// Window starts are multiples of this many items: 64 × 4 bytes (a `u32`)
/// and 64 × 48 bytes (an affine transform) are multiples of 256, the largest
/// `minStorageBufferOffsetAlignment` Vulkan allows.
pub const ALIGN: u32 = 64;

/// A window of `items` items sliding over a buffer of `padded` items.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    /// Items one binding sees (a multiple of [`ALIGN`], at most `padded`).
    pub items: u32,
    /// Items the buffer holds: `count` rounded up to [`ALIGN`].
    pub padded: u32,
    /// Items in use.
    pub count: u32,
    /// Bytes per item.
    pub item_bytes: u64,
}

impl Window {
    /// The window for `count` items of `item_bytes` bytes under a binding
    /// range of `range` bytes.
    pub fn new(count: u32, item_bytes: u64, range: u64) -> Window {
        let padded = count.clamp(1, u32::MAX - ALIGN).next_multiple_of(ALIGN);
        let fit = (range / item_bytes).min(u32::MAX as u64) as u32 / ALIGN * ALIGN;
        Window {
            items: fit.max(ALIGN).min(padded),
            padded,
            count,
            item_bytes,
        }
    }

    /// Whether the buffer fits one window (nothing is ever split).
    pub fn whole(&self) -> bool {
        self.items == self.padded
    }

    /// [`whole`](Self::whole), else the error naming `buffer` (a pass that
    /// needs it in one binding of at most `limit` bytes).
    pub fn require_whole(
        &self,
        buffer: &'static str,
        unit: &'static str,
        limit: u64,
    ) -> Result<(), super::GpuError> {
        if self.whole() {
            Ok(())
        } else {
            Err(super::GpuError::too_large(
                buffer,
                unit,
                self.count as u64,
                self.item_bytes,
                limit,
            ))
        }
    }

    /// The most items a footprint may span so that it fits a window
    /// wherever it starts.
    pub fn span(&self) -> u32 {
        if self.whole() {
            self.padded
        } else {
            self.items - (ALIGN - 1)
        }
    }

    /// The span of any window of `item_bytes` items under `range` bytes
    /// that does not hold its whole buffer.
    pub fn split_span(item_bytes: u64, range: u64) -> u32 {
        Window::new(u32::MAX - ALIGN, item_bytes, range).span()
    }

    /// The first item of a window holding items `lo .. hi` (`hi − lo` at
    /// most [`span`](Self::span)).
    pub fn base(&self, lo: u32, hi: u32) -> u32 {
        let base = (lo / ALIGN * ALIGN).min(self.padded - self.items);
        debug_assert!(
            base <= lo && hi <= base + self.items,
            "{lo}..{hi} in {self:?}"
        );
        base
    }

    /// The window's dynamic offset in bytes for a window starting at `base`.
    pub fn offset(&self, base: u32) -> u32 {
        u32::try_from(base as u64 * self.item_bytes).expect("buffers are refused past 4 GiB")
    }

    /// The binding's range in bytes.
    pub fn range(&self) -> u64 {
        self.items as u64 * self.item_bytes
    }

    /// Bytes the buffer is allocated with.
    pub fn buffer_bytes(&self) -> u64 {
        self.padded as u64 * self.item_bytes
    }
}

/// Items `start .. end` of a [`chunks`] split, and the range `lo .. hi` of
/// their keys (`None` when no item has one).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Chunk {
    pub start: u32,
    pub end: u32,
    pub keys: Option<(u32, u32)>,
}

/// Splits items `0 .. count` into consecutive chunks `[a, b)` such that,
/// for every chunk, the range `[lo(a), hi(b − 1))` spans at most
/// `out_span` items and the range of the non-`None` values of `key(k)`
/// spans at most `key_span` items (`hi − lo` counted inclusive + 1). Chunk
/// starts are multiples of `start_align` (a whole chunk's first item must
/// be a window start when the items themselves are bound through a window).
pub fn chunks(
    count: u32,
    start_align: u32,
    out_span: u32,
    lo: impl Fn(u32) -> u32,
    hi: impl Fn(u32) -> u32,
    key_span: u32,
    key: impl Fn(u32) -> Option<u32>,
) -> Vec<Chunk> {
    let range = |a: u32, b: u32| {
        (a..b)
            .filter_map(&key)
            .fold(None, |r: Option<(u32, u32)>, k| {
                Some(r.map_or((k, k + 1), |(l, h)| (l.min(k), h.max(k + 1))))
            })
    };
    let mut out = Vec::new();
    let mut a = 0;
    while a < count {
        let mut keys: Option<(u32, u32)> = None;
        let mut b = a;
        while b < count {
            let fits_out = hi(b) - lo(a) <= out_span;
            let next = match key(b) {
                Some(k) => Some(keys.map_or((k, k + 1), |(l, h)| (l.min(k), h.max(k + 1)))),
                None => keys,
            };
            let fits_key = next.is_none_or(|(l, h)| h - l <= key_span);
            if b > a && !(fits_out && fits_key) {
                break;
            }
            keys = next;
            b += 1;
        }
        // Round the next start down to the alignment, keeping progress.
        if b < count && start_align > 1 {
            let aligned = b / start_align * start_align;
            if aligned > a && aligned < b {
                b = aligned;
                keys = range(a, b);
            }
        }
        out.push(Chunk {
            start: a,
            end: b,
            keys,
        });
        a = b;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_buffer_under_the_range_is_one_window() {
        let w = Window::new(1000, 48, 128 << 20);
        assert_eq!((w.items, w.padded), (1024, 1024));
        assert!(w.whole());
        assert_eq!(w.base(900, 1000), 0);
    }

    #[test]
    fn windows_are_aligned_and_cover_any_footprint_up_to_their_span() {
        // 10,080,001 worlds under lavapipe's 128 MiB.
        let w = Window::new(10_080_001, 48, 128 << 20);
        assert_eq!(w.items, 2_796_160);
        assert!(w.range() <= 128 << 20);
        assert_eq!(w.offset(ALIGN) % 256, 0);
        for lo in [0, 1, 63, 64, 5_000_000, w.padded - w.span()] {
            let hi = lo + w.span();
            let b = w.base(lo, hi);
            assert!(
                b.is_multiple_of(ALIGN) && b <= lo && hi <= b + w.items,
                "{lo}: base {b}"
            );
        }
    }

    #[test]
    fn chunks_respect_both_spans_and_the_start_alignment() {
        // Items whose output is one slot each and whose key is k / 2 + 100.
        let c = chunks(1000, 32, 200, |k| k, |k| k + 1, 50, |k| Some(k / 2 + 100));
        assert_eq!(c.first().unwrap().start, 0);
        assert_eq!(c.last().unwrap().end, 1000);
        for w in c.windows(2) {
            assert_eq!(w[0].end, w[1].start);
            assert_eq!(w[1].start % 32, 0, "{c:?}");
        }
        for &Chunk {
            start: a, end: b, ..
        } in &c
        {
            assert!(
                b - a <= 100,
                "{a}..{b}: key span {}",
                (b - 1) / 2 - a / 2 + 1
            );
        }
    }
}
