//! Reused storage for the multifrontal factorisation's update matrices, within the memory
//! the factorisation would reach without reuse.
//!
//! The update matrices F22 are large and short-lived: an FCC 10^3 periodic block makes
//! 1.9 GB of them in one factorisation, 12^3 4.3 GB. Fresh from the allocator every page of
//! them is a page fault in which the kernel zeroes it (about 2 GB/s on the 2-core VM of the
//! benchmarks, on the one thread that assembles the front). Siblings in the elimination tree
//! have update matrices of similar sizes, so the buffers one subtree consumes can serve the
//! next. Kept without limit they would raise the peak (by 190 MB on 12^3 in a simulation of
//! the tree), so the pool frees its smallest buffers whenever keeping them would take the
//! memory it accounts for above `budget`: the peak of the same accounting without reuse.

use rayon::prelude::*;
use std::sync::Mutex;

/// An owned column-major matrix (leading dimension = `nrows`) on a pooled buffer.
pub struct Dense<T> {
    data: Vec<T>,
    nrows: usize,
    ncols: usize,
}

impl<T: Copy> Dense<T> {
    #[cfg(test)]
    pub fn as_ref(&self) -> faer::MatRef<'_, T> {
        faer::MatRef::from_column_major_slice(
            &self.data[..self.nrows * self.ncols],
            self.nrows,
            self.ncols,
        )
    }

    pub fn as_mut(&mut self) -> faer::MatMut<'_, T> {
        let len = self.nrows * self.ncols;
        faer::MatMut::from_column_major_slice_mut(&mut self.data[..len], self.nrows, self.ncols)
    }

    /// Column `j`.
    pub fn col(&self, j: usize) -> &[T] {
        &self.data[j * self.nrows..(j + 1) * self.nrows]
    }

    /// Column `j`, mutable.
    pub fn col_mut(&mut self, j: usize) -> &mut [T] {
        &mut self.data[j * self.nrows..(j + 1) * self.nrows]
    }

    /// All columns, mutable.
    pub fn cols_mut(&mut self) -> impl Iterator<Item = &mut [T]> {
        let len = self.nrows * self.ncols;
        self.data[..len]
            .chunks_mut(self.nrows.max(1))
            .take(self.ncols)
    }
}

/// Bytes of `len` values of T.
fn bytes<T>(len: usize) -> usize {
    len.saturating_mul(std::mem::size_of::<T>())
}

struct State<T> {
    /// Consumed buffers, by increasing capacity.
    free: Vec<Vec<T>>,
    free_bytes: usize,
    /// Bytes of live storage accounted for: pooled matrices in use and [`Pool::reserve`]d.
    held: usize,
}

/// Consumed buffers, handed out again best-fit within a memory budget.
pub struct Pool<T> {
    state: Mutex<State<T>>,
    budget: usize,
    zero: T,
}

/// A buffer serves a request of at least 1 / `FIT` of its capacity (the rest is resident
/// but idle while it is in use).
const FIT: usize = 2;

impl<T: Copy + Send + Sync> Pool<T> {
    /// An empty pool that keeps consumed buffers only while the accounted memory stays
    /// within `budget` bytes.
    pub fn new(budget: usize, zero: T) -> Self {
        Self {
            state: Mutex::new(State {
                free: Vec::new(),
                free_bytes: 0,
                held: 0,
            }),
            budget,
            zero,
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, State<T>> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Frees the smallest pooled buffers until `extra` more bytes fit the budget (or none
    /// is left).
    fn make_room(&self, st: &mut State<T>, extra: usize) {
        let mut k = 0;
        while k < st.free.len() && st.held + st.free_bytes + extra > self.budget {
            st.free_bytes -= bytes::<T>(st.free[k].capacity());
            k += 1;
        }
        st.free.drain(..k);
    }

    /// Accounts for `len` values allocated elsewhere and kept (the factor's own columns).
    pub fn reserve(&self, len: usize) {
        let mut st = self.lock();
        self.make_room(&mut st, bytes::<T>(len));
        st.held += bytes::<T>(len);
    }

    /// A square matrix whose lower triangle (diagonal included) is zero and whose strict
    /// upper triangle is unspecified: an update matrix, of which only the lower triangle is
    /// written and read (half the zeroing of a reused buffer).
    pub fn lower_zeros(&self, n: usize) -> Dense<T> {
        let (mut m, reused) = self.take(n, n);
        if reused {
            let zero = self.zero;
            if n * n >= crate::fill::PAR_FILL_MIN {
                m.data[..n * n]
                    .par_chunks_mut(n)
                    .enumerate()
                    .for_each(|(j, c)| c[j..].fill(zero));
            } else {
                for j in 0..n {
                    m.data[j * n + j..(j + 1) * n].fill(zero);
                }
            }
        }
        m
    }

    /// An nrows x ncols matrix of unspecified values (zeros or a consumed matrix's), for a
    /// scratch that is written before it is read.
    pub fn scratch(&self, nrows: usize, ncols: usize) -> Dense<T> {
        self.take(nrows, ncols).0
    }

    /// A matrix on the smallest pooled buffer that holds it and is at most `FIT` times its
    /// size (true), else on fresh zeros (false).
    fn take(&self, nrows: usize, ncols: usize) -> (Dense<T>, bool) {
        let len = nrows
            .checked_mul(ncols)
            .unwrap_or_else(|| panic!("matrix of {nrows} x {ncols} entries overflows usize"));
        let reused = {
            let mut st = self.lock();
            let at = st.free.partition_point(|v| v.capacity() < len);
            let fits = st
                .free
                .get(at)
                .is_some_and(|v| v.capacity() <= len.saturating_mul(FIT).max(1));
            if len > 0 && fits {
                let v = st.free.remove(at);
                let b = bytes::<T>(v.capacity());
                st.free_bytes -= b;
                st.held += b;
                Some(v)
            } else {
                self.make_room(&mut st, bytes::<T>(len));
                st.held += bytes::<T>(len);
                None
            }
        };
        match reused {
            Some(mut v) => {
                // keep the old values (every one an initialised T) up to len
                v.truncate(len);
                v.resize(len, self.zero);
                (
                    Dense {
                        data: v,
                        nrows,
                        ncols,
                    },
                    true,
                )
            }
            None => (
                Dense {
                    data: crate::fill::filled(len, self.zero),
                    nrows,
                    ncols,
                },
                false,
            ),
        }
    }

    /// Takes a matrix's storage back (kept for reuse while the budget allows).
    pub fn recycle(&self, m: Dense<T>) {
        let v = m.data;
        let b = bytes::<T>(v.capacity());
        let mut st = self.lock();
        st.held = st.held.saturating_sub(b);
        if v.capacity() == 0 || st.held + st.free_bytes + b > self.budget {
            return;
        }
        let at = st.free.partition_point(|w| w.capacity() < v.capacity());
        st.free.insert(at, v);
        st.free_bytes += b;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::c64;

    fn accounted<T>(p: &Pool<T>) -> (usize, usize, Vec<usize>) {
        let st = p.state.lock().unwrap();
        let caps = st.free.iter().map(|v| v.capacity()).collect();
        (st.held, st.free_bytes, caps)
    }

    #[test]
    fn pooled_matrices_are_column_major_and_reuse_storage_best_fit() {
        let z = c64::new(0.0, 0.0);
        let pool = Pool::new(usize::MAX, z);
        let mut a = pool.scratch(30, 40);
        let b = pool.scratch(7, 5);
        for j in 0..40 {
            a.col_mut(j)[29] = c64::new(j as f64, -2.0);
        }
        assert_eq!(a.as_ref()[(29, 39)], c64::new(39.0, -2.0));
        assert_eq!((a.as_ref().nrows(), a.as_ref().ncols()), (30, 40));
        assert_eq!(accounted(&pool).0, 16 * (1200 + 35));
        pool.recycle(a);
        pool.recycle(b);
        assert_eq!(accounted(&pool), (0, 16 * 1235, vec![35, 1200]));
        // 6 x 5 takes the 35-entry buffer (best fit); 30 x 30 the dirty 1200-entry one, whose
        // lower triangle (row 29 was written) comes back zero
        let c = pool.scratch(6, 5);
        let d = pool.lower_zeros(30);
        assert!((0..30).all(|j| d.col(j)[j..].iter().all(|v| *v == z)));
        assert_eq!((c.as_ref().nrows(), c.as_ref().ncols()), (6, 5));
        assert_eq!(accounted(&pool), (16 * 1235, 0, vec![]));
        // a buffer more than FIT times the request is not used for it
        pool.recycle(d);
        let e = pool.scratch(10, 10);
        assert_eq!(accounted(&pool).2, vec![1200]);
        assert_eq!(e.as_ref().nrows() * e.as_ref().ncols(), 100);
    }

    #[test]
    fn lower_zeros_clears_the_lower_triangle_of_a_dirty_buffer_and_scratch_keeps_the_shape() {
        let pool = Pool::new(usize::MAX, 0.0f64);
        let mut dirty = pool.scratch(5, 5);
        for j in 0..5 {
            dirty.col_mut(j).fill(7.0);
        }
        pool.recycle(dirty);
        let m = pool.lower_zeros(4);
        for j in 0..4 {
            assert!(m.col(j)[j..].iter().all(|&v| v == 0.0), "column {j}");
        }
        assert_eq!(accounted(&pool).2, Vec::<usize>::new());
        pool.recycle(m);
        let s = pool.scratch(3, 2);
        assert_eq!((s.as_ref().nrows(), s.as_ref().ncols()), (3, 2));
        // a fresh one is zero
        let f = pool.lower_zeros(6);
        assert!((0..6).all(|j| f.col(j).iter().all(|&v| v == 0.0)));
    }

    #[test]
    fn the_pool_stays_within_its_budget() {
        // budget: 1,000 f64 = 8,000 bytes
        let pool = Pool::new(8000, 0.0f64);
        pool.reserve(500);
        let a = pool.scratch(10, 20);
        let b = pool.scratch(10, 10);
        pool.recycle(a);
        pool.recycle(b);
        assert_eq!(accounted(&pool), (4000, 2400, vec![100, 200]));
        // 250 more entries: keeping both pooled buffers would exceed the budget, and
        // freeing the smaller one is enough
        let c = pool.scratch(25, 10);
        assert_eq!(accounted(&pool), (4000 + 2000, 1600, vec![200]));
        pool.reserve(100);
        assert_eq!(accounted(&pool), (6800, 0, vec![]));
        // a buffer coming back is kept while the budget allows
        pool.recycle(c);
        assert_eq!(accounted(&pool), (4800, 2000, vec![250]));
        let big = pool.scratch(40, 10);
        assert_eq!(accounted(&pool), (4800 + 3200, 0, vec![]));
        pool.recycle(big);
        let small = pool.scratch(1, 1);
        // the 400-entry buffer is over FIT times one entry: fresh, and over the budget the
        // pooled one is freed to make room
        assert_eq!(accounted(&pool), (4808, 0, vec![]));
        pool.recycle(small);
        let st = accounted(&pool);
        assert!(st.0 + st.1 <= 8000);
    }
}
