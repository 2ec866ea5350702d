//! The crate's global allocator: the system allocator, with large blocks advised onto
//! transparent huge pages (Linux).
//!
//! The big outputs of this crate (a Voronoi dual at 10⁶ points is ~370 MB, a
//! triangulation ~150 MB, the SME-Galerkin pattern 4 KB per particle) are written
//! once into fresh memory. glibc serves blocks above its mmap threshold (at most
//! 32 MiB) from new anonymous mappings and unmaps them on free, so every call pays the
//! kernel a page fault and a zeroed page per 4 KiB touched. On this project's 2-core
//! machine first-touching 240 MiB takes 145 ms with 4 KiB pages and 44 ms with 2 MiB
//! pages, against 18 ms for writing the same memory again.
//!
//! [`HugePageAlloc`] forwards every call to [`std::alloc::System`] and, for a block of at
//! least [`THRESHOLD`] bytes, calls `madvise(MADV_HUGEPAGE)` on the 2 MiB-aligned part of
//! it right after allocation (before anything has touched it) and after a `realloc`.
//! That is the kernel's documented opt-in when
//! `/sys/kernel/mm/transparent_hugepage/enabled` is `madvise` (the common default); with
//! `always` it changes nothing, with `never` it is ignored, and where huge pages are not
//! available the kernel falls back to 4 KiB pages. Advice never changes the contents or
//! the lifetime of memory, so results are the same bits with or without it; only the
//! page-fault cost changes. Blocks below the threshold are untouched: a huge page there
//! could hold memory the block does not use.
//!
//! Registered as `#[global_allocator]` in the crate root on Linux, so it governs the
//! allocations of the Rust code (the Python extension's and the benches'), not NumPy's.

#![allow(unsafe_code)] // the GlobalAlloc trait is unsafe by definition; see the SAFETY notes

use std::alloc::{GlobalAlloc, Layout, System};

/// Blocks of at least this many bytes are advised onto huge pages (two 2 MiB pages, so
/// at least one aligned huge page lies inside).
pub const THRESHOLD: usize = 4 << 20;

/// The huge-page size on x86-64 and aarch64 Linux with 4 KiB base pages.
const HUGE_PAGE: usize = 2 << 20;

/// The system allocator, with blocks of [`THRESHOLD`] bytes or more advised onto
/// transparent huge pages (see the module docs).
#[derive(Debug, Clone, Copy, Default)]
pub struct HugePageAlloc;

/// The 2 MiB-aligned interior `[start, end)` of the block `[p, p + len)`, if not empty.
fn aligned_interior(p: usize, len: usize) -> Option<(usize, usize)> {
    let start = p.checked_next_multiple_of(HUGE_PAGE)?;
    let end = (p.checked_add(len)? / HUGE_PAGE) * HUGE_PAGE;
    (end > start).then_some((start, end))
}

/// Advise the aligned interior of a fresh block of `len` bytes at `p` onto huge pages.
#[inline]
fn advise(p: *mut u8, len: usize) {
    if p.is_null() || len < THRESHOLD {
        return;
    }
    if let Some((start, end)) = aligned_interior(p as usize, len) {
        // SAFETY: `[start, end)` lies inside a block the system allocator has just
        // handed out (or grown) and that nobody else owns yet; MADV_HUGEPAGE only sets
        // an advisory flag on the mapping (it neither frees, moves nor reads memory),
        // and its result is ignored on purpose: a kernel without transparent huge pages
        // answers EINVAL and the block simply keeps 4 KiB pages.
        #[cfg(target_os = "linux")]
        unsafe {
            libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
        }
        #[cfg(not(target_os = "linux"))]
        let _ = (start, end);
    }
}

// SAFETY: every method forwards to `System` with the caller's arguments unchanged and
// returns its result unchanged, so `System`'s guarantees hold; `advise` only adds an
// advisory flag to memory that the returned block already owns.
unsafe impl GlobalAlloc for HugePageAlloc {
    #[inline]
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        advise(p, layout.size());
        p
    }

    #[inline]
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(layout) };
        advise(p, layout.size());
        p
    }

    #[inline]
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }

    #[inline]
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        advise(p, new_size);
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_aligned_interior_lies_inside_the_block() {
        let m = HUGE_PAGE;
        assert_eq!(aligned_interior(0, 2 * m), Some((0, 2 * m)));
        assert_eq!(aligned_interior(16, 2 * m), Some((m, 2 * m)));
        assert_eq!(aligned_interior(16, m), None); // [16, m + 16): no whole huge page
        assert_eq!(aligned_interior(m - 1, m + 1), Some((m, 2 * m)));
        assert_eq!(aligned_interior(m + 1, m), None);
        assert_eq!(aligned_interior(usize::MAX - 8, 64), None);
        for (p, len) in [(4096, 5 * m + 7), (3 * m - 5, 9 * m), (123_456, THRESHOLD)] {
            let (s, e) = aligned_interior(p, len).unwrap();
            assert!(s >= p && e <= p + len && s % m == 0 && e % m == 0 && e > s);
            assert!(s - p < m && p + len - e < m, "the largest such interior");
        }
    }

    /// A large `Vec` of this crate (the test binary uses the crate's global allocator)
    /// lies in a mapping flagged for huge pages (`hg` in `/proc/self/smaps`): the advice
    /// was given. Whether the kernel then finds free huge pages is its business.
    #[cfg(target_os = "linux")]
    #[test]
    fn large_blocks_are_advised_onto_huge_pages() {
        if !std::path::Path::new("/sys/kernel/mm/transparent_hugepage/enabled").exists() {
            return; // a kernel without transparent huge pages: nothing to advise
        }
        let flags_at = |addr: usize| -> Option<String> {
            let smaps = std::fs::read_to_string("/proc/self/smaps").ok()?;
            let mut inside = false;
            for line in smaps.lines() {
                if let Some((range, _)) = line.split_once(' ') {
                    if let Some((lo, hi)) = range.split_once('-') {
                        if let (Ok(lo), Ok(hi)) =
                            (usize::from_str_radix(lo, 16), usize::from_str_radix(hi, 16))
                        {
                            inside = (lo..hi).contains(&addr);
                            continue;
                        }
                    }
                }
                if inside {
                    if let Some(f) = line.strip_prefix("VmFlags:") {
                        return Some(f.to_string());
                    }
                }
            }
            None
        };
        let big = vec![1.0f64; 3 * THRESHOLD / 8];
        let (s, _) = aligned_interior(big.as_ptr() as usize, 3 * THRESHOLD).unwrap();
        let flags = flags_at(s).expect("the block's mapping in /proc/self/smaps");
        assert!(
            flags.split_whitespace().any(|f| f == "hg"),
            "VmFlags of a {} MiB block: {flags}",
            (3 * THRESHOLD) >> 20
        );
        // a grown block is advised too
        let mut grown: Vec<u8> = Vec::with_capacity(1024);
        grown.resize(5 * THRESHOLD, 7);
        let (s, _) = aligned_interior(grown.as_ptr() as usize, grown.capacity()).unwrap();
        let flags = flags_at(s).expect("the grown block's mapping");
        assert!(flags.split_whitespace().any(|f| f == "hg"), "{flags}");
        assert_eq!(big[12345], 1.0);
        assert_eq!(grown[5 * THRESHOLD - 1], 7);
    }
}
