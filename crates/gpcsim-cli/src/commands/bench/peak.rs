//! Peak heap memory, measured: the binary's global allocator counts the bytes live at any
//! moment and their running maximum, so that a case's peak is read as the maximum above what was
//! live when it started ([`Peak::start`], [`Peak::bytes`]).
//!
//! Two relaxed atomic operations per allocation and one per deallocation: nothing the commands
//! would notice (the online Galerkin phase and the simulators allocate nothing per step).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The system allocator, counting.
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

#[global_allocator]
static ALLOCATOR: Counting = Counting;

// SAFETY: every call is forwarded to the system allocator unchanged; only counters are added.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded with the caller's layout.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            grow(layout.size());
        }
        p
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: forwarded with the caller's layout.
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            grow(layout.size());
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged.
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: forwarded unchanged.
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            if new_size >= layout.size() {
                grow(new_size - layout.size());
            } else {
                LIVE.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
            }
        }
        p
    }
}

fn grow(bytes: usize) {
    let live = LIVE.fetch_add(bytes, Ordering::Relaxed) + bytes;
    PEAK.fetch_max(live, Ordering::Relaxed);
}

/// The peak of one measured case.
pub struct Peak {
    base: usize,
}

impl Peak {
    /// Starts a case: the running maximum is reset to what is live now.
    pub fn start() -> Self {
        let base = LIVE.load(Ordering::Relaxed);
        PEAK.store(base, Ordering::Relaxed);
        Self { base }
    }
    /// Most bytes live at once since [`Peak::start`], above what was live then.
    pub fn bytes(&self) -> usize {
        PEAK.load(Ordering::Relaxed).saturating_sub(self.base)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A buffer of known size, allocated and freed inside a case, is its peak.
    #[test]
    fn peak_counts_a_known_buffer() {
        let peak = Peak::start();
        let v = std::hint::black_box(vec![0u8; 10 << 20]);
        drop(v);
        let b = peak.bytes();
        // Other test threads may allocate meanwhile, but never 10 MiB.
        assert!((10 << 20..11 << 20).contains(&b), "{b}");
    }
}
