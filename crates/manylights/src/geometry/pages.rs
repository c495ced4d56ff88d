//! Large read-only arrays on the OS's huge pages.
//!
//! Incoherent rays through a BLAS larger than the caches load its nodes and triangles at
//! random. With 4 KiB pages nearly every such load misses the TLB as well (Zen 3's
//! 2048-entry second-level TLB covers 8 MiB), and the page walk lengthens the miss that
//! traversal already waits on. Linux backs an anonymous mapping advised `MADV_HUGEPAGE`
//! with 2 MiB pages when transparent huge pages are set to `madvise` (the usual default)
//! or `always`; Embree advises its BVH memory the same way.
//!
//! [`PagedSlice`] is that mapping for an array of at least [`HUGE_PAGE`] bytes on Linux,
//! and a plain boxed slice otherwise, or where the mapping fails. Where the kernel has no
//! huge pages to give, the mapping is served with small ones: nothing is lost but the gain.

use std::ops::Deref;

/// The huge page size the mappings are aligned to (x86-64 and most aarch64 kernels).
pub const HUGE_PAGE: usize = 2 << 20;

/// An immutable array of `T`, on huge pages where it is large enough and the OS has them.
pub struct PagedSlice<T: Copy> {
    ptr: *const T,
    len: usize,
    backing: Backing,
}

enum Backing {
    /// A `Box<[T]>` of `len` elements, turned into `ptr`.
    Boxed,
    /// An anonymous mapping of `len` bytes at `base`, of which `ptr` is the aligned part.
    #[cfg(target_os = "linux")]
    Mapped { base: *mut libc::c_void, len: usize },
}

// SAFETY: a PagedSlice owns its elements as a Box<[T]> would, and never mutates them.
unsafe impl<T: Copy + Send> Send for PagedSlice<T> {}
unsafe impl<T: Copy + Sync> Sync for PagedSlice<T> {}

impl<T: Copy> PagedSlice<T> {
    /// The elements of `items`, in order.
    pub fn collect(items: impl ExactSizeIterator<Item = T>) -> PagedSlice<T> {
        let len = items.len();
        let bytes = len.saturating_mul(std::mem::size_of::<T>());
        #[cfg(target_os = "linux")]
        if bytes >= HUGE_PAGE && std::mem::align_of::<T>() <= HUGE_PAGE {
            return Self::mapped(len, bytes, items);
        }
        let _ = bytes;
        Self::boxed(items.collect())
    }

    fn boxed(b: Box<[T]>) -> PagedSlice<T> {
        let len = b.len();
        PagedSlice {
            ptr: Box::into_raw(b) as *const T,
            len,
            backing: Backing::Boxed,
        }
    }

    /// Maps `bytes` (for `len` elements) advised to huge pages and fills them from `items`;
    /// a failed mapping falls back to a boxed slice.
    #[cfg(target_os = "linux")]
    fn mapped(len: usize, bytes: usize, items: impl ExactSizeIterator<Item = T>) -> PagedSlice<T> {
        // room to start at a huge-page boundary: the kernel backs only aligned 2 MiB
        // extents with huge pages
        let Some(map_len) = bytes.checked_add(HUGE_PAGE) else {
            return Self::boxed(items.collect());
        };
        // SAFETY: an anonymous private mapping with no address hint has no preconditions.
        let base = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                map_len,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_PRIVATE | libc::MAP_ANONYMOUS,
                -1,
                0,
            )
        };
        if base == libc::MAP_FAILED {
            return Self::boxed(items.collect());
        }
        let skip = (HUGE_PAGE - base as usize % HUGE_PAGE) % HUGE_PAGE;
        // SAFETY: `skip < HUGE_PAGE`, so `base + skip .. + bytes` lies inside the mapping.
        let start = unsafe { (base as *mut u8).add(skip) };
        // The advice must come before the pages are first touched; it is only advice, and
        // on a kernel without transparent huge pages it fails harmlessly.
        // SAFETY: the range lies inside the mapping and `start` is page-aligned.
        unsafe { libc::madvise(start as *mut libc::c_void, bytes, libc::MADV_HUGEPAGE) };
        let mut s = PagedSlice {
            ptr: start as *const T,
            len: 0,
            backing: Backing::Mapped { base, len: map_len },
        };
        let dst = start as *mut T;
        for item in items.take(len) {
            // SAFETY: `s.len < len`, and the mapping holds `len` elements of `T` from an
            // address aligned to 2 MiB (so to `T`); `s.len` counts the written ones.
            unsafe { dst.add(s.len).write(item) };
            s.len += 1;
        }
        s
    }
}

impl<T: Copy> Deref for PagedSlice<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        // SAFETY: `ptr` holds `len` initialised elements for as long as `self` lives.
        unsafe { std::slice::from_raw_parts(self.ptr, self.len) }
    }
}

impl<T: Copy> Drop for PagedSlice<T> {
    fn drop(&mut self) {
        match self.backing {
            Backing::Boxed => {
                // SAFETY: `ptr` and `len` came from `Box::into_raw` of a `Box<[T]>`.
                drop(unsafe {
                    Box::from_raw(std::ptr::slice_from_raw_parts_mut(
                        self.ptr as *mut T,
                        self.len,
                    ))
                });
            }
            #[cfg(target_os = "linux")]
            Backing::Mapped { base, len } => {
                // SAFETY: `base`, `len` is the mapping made in `mapped`, unmapped once.
                unsafe { libc::munmap(base, len) };
            }
        }
    }
}

impl<T: Copy> Default for PagedSlice<T> {
    fn default() -> Self {
        Self::boxed(Box::new([]))
    }
}

impl<T: Copy> Clone for PagedSlice<T> {
    fn clone(&self) -> Self {
        Self::collect(self.iter().copied())
    }
}

impl<T: Copy> std::fmt::Debug for PagedSlice<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let paged = !matches!(self.backing, Backing::Boxed);
        write!(f, "PagedSlice {{ len: {}, mapped: {paged} }}", self.len)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_and_large_slices_hold_their_elements() {
        for n in [0usize, 1, 1000, HUGE_PAGE / 8 + 3] {
            let s = PagedSlice::collect((0..n).map(|i| i as u64 * 3));
            assert_eq!(s.len(), n);
            assert!(s.iter().enumerate().all(|(i, &v)| v == i as u64 * 3));
            let c = s.clone();
            assert_eq!(&c[..], &s[..]);
            if n * 8 >= HUGE_PAGE && cfg!(target_os = "linux") {
                assert_eq!(s.as_ptr() as usize % HUGE_PAGE, 0, "aligned to a huge page");
            }
        }
    }
}
