//! A fixed team of threads for the CPU engine's step: each thread owns a contiguous range
//! of particles (and of their list rows) for a whole run, so its data stays in its core's
//! cache, and phases are separated by a spin barrier instead of a fork-join per pass
//! (measured: rayon's per-pass fork-join gave only 1.1x on 2 cores at 5000 particles).
//! Results do not depend on the partition: every element is computed by one thread
//! with the same code.

use std::ops::Range;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A sense-reversing spin barrier for a small team of threads.
pub struct SpinBarrier {
    n: usize,
    count: AtomicUsize,
    generation: AtomicUsize,
}

impl SpinBarrier {
    pub fn new(n: usize) -> SpinBarrier {
        SpinBarrier { n, count: AtomicUsize::new(0), generation: AtomicUsize::new(0) }
    }

    pub fn wait(&self) {
        if self.n == 1 {
            return;
        }
        let gen = self.generation.load(Ordering::Acquire);
        if self.count.fetch_add(1, Ordering::AcqRel) + 1 == self.n {
            self.count.store(0, Ordering::Relaxed);
            self.generation.fetch_add(1, Ordering::Release);
        } else {
            let mut spins = 0u32;
            while self.generation.load(Ordering::Acquire) == gen {
                spins += 1;
                if spins < 20_000 {
                    std::hint::spin_loop();
                } else {
                    // Oversubscribed (more threads than free cores): let the others run.
                    std::thread::yield_now();
                }
            }
        }
    }
}

/// A raw view of a slice that team threads read whole or write in disjoint parts.
pub struct Raw<T> {
    ptr: *mut T,
    len: usize,
}

impl<T> Clone for Raw<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Raw<T> {}
// Safety: access is coordinated by the barrier protocol documented on each use.
unsafe impl<T: Send> Send for Raw<T> {}
unsafe impl<T: Send> Sync for Raw<T> {}

impl<T> Raw<T> {
    pub fn of(v: &mut [T]) -> Raw<T> {
        Raw { ptr: v.as_mut_ptr(), len: v.len() }
    }

    pub fn is_empty(self) -> bool {
        self.len == 0
    }

    /// # Safety
    /// No thread may write any element while the returned slice is alive.
    #[inline(always)]
    pub unsafe fn all<'a>(self) -> &'a [T] {
        std::slice::from_raw_parts(self.ptr, self.len)
    }

    /// # Safety
    /// Ranges given out at the same time must be disjoint, and nobody may read them
    /// through `all` meanwhile.
    #[inline(always)]
    pub unsafe fn part<'a>(self, r: Range<usize>) -> &'a mut [T] {
        assert!(r.start <= r.end && r.end <= self.len, "Raw::part out of bounds");
        std::slice::from_raw_parts_mut(self.ptr.add(r.start), r.end - r.start)
    }
}

/// Split `0..n` into `parts` contiguous ranges of about equal total weight.
pub fn balanced_bounds(weights: impl Iterator<Item = u64> + Clone, n: usize, parts: usize) -> Vec<usize> {
    let total: u64 = weights.clone().sum();
    let mut bounds = vec![0usize];
    let mut acc = 0u64;
    let mut next = 1;
    for (i, w) in weights.enumerate() {
        acc += w;
        while next < parts && acc * parts as u64 >= total * next as u64 {
            bounds.push(i + 1);
            next += 1;
        }
    }
    while bounds.len() < parts {
        bounds.push(n);
    }
    bounds.push(n);
    bounds
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_cover_everything_in_order() {
        let b = balanced_bounds([1u64, 1, 1, 1, 10, 1, 1, 1].into_iter(), 8, 2);
        assert_eq!(b.len(), 3);
        assert_eq!((b[0], b[2]), (0, 8));
        assert!(b[1] == 5, "{b:?}");
        let b = balanced_bounds([1u64; 3].into_iter(), 3, 4);
        assert_eq!(b, vec![0, 1, 2, 3, 3]);
    }

    #[test]
    fn barrier_synchronises_threads() {
        let b = SpinBarrier::new(3);
        let hits = AtomicUsize::new(0);
        std::thread::scope(|s| {
            for _ in 0..3 {
                s.spawn(|| {
                    for round in 0..100 {
                        hits.fetch_add(1, Ordering::SeqCst);
                        b.wait();
                        assert!(hits.load(Ordering::SeqCst) >= 3 * (round + 1));
                        b.wait();
                    }
                });
            }
        });
    }
}
