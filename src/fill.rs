//! Fresh memory written by all threads. The first write to a fresh page is a page fault in
//! which the kernel clears it (about 1.5-2 GB/s on one thread of the benchmarks' VM), so large
//! buffers filled by one thread cost more than their use: a top front of FCC 8^3 (38 MB) took
//! 20 ms, the Krylov basis of its benchmark (113 MB) about 60 ms.

use faer::traits::ComplexField;
use faer::Mat;
use rayon::prelude::*;

/// Entries from which a buffer is filled by all threads.
pub const PAR_FILL_MIN: usize = 1 << 18;

/// `len` copies of `value`, written by all threads when `len` >= [`PAR_FILL_MIN`].
pub fn filled<T: Copy + Send + Sync>(len: usize, value: T) -> Vec<T> {
    if len < PAR_FILL_MIN {
        return vec![value; len];
    }
    let mut v = Vec::with_capacity(len);
    v.spare_capacity_mut()[..len]
        .par_chunks_mut(1 << 14)
        .for_each(|c| {
            for x in c {
                x.write(value);
            }
        });
    // SAFETY: the first `len` entries were initialised just above, within the capacity
    unsafe { v.set_len(len) };
    v
}

/// A raw pointer that may cross threads (for [`zeros`]'s disjoint columns).
#[derive(Clone, Copy)]
struct SharedPtr<T>(*mut T);
// SAFETY: only used to write disjoint columns of one allocation from rayon tasks
unsafe impl<T: Send> Send for SharedPtr<T> {}
unsafe impl<T: Send> Sync for SharedPtr<T> {}

/// `Mat::zeros(nrows, ncols)`, written by all threads when it has at least [`PAR_FILL_MIN`]
/// entries.
pub fn zeros<T: ComplexField + Copy + Send + Sync>(nrows: usize, ncols: usize) -> Mat<T> {
    if nrows * ncols < PAR_FILL_MIN {
        return Mat::zeros(nrows, ncols);
    }
    let mut m = Mat::<T>::with_capacity(nrows, ncols);
    let stride = m.col_stride();
    assert!(
        stride >= nrows as isize,
        "column stride below the row count"
    );
    let ptr = SharedPtr(m.as_ptr_mut());
    let zero = T::zero_impl();
    (0..ncols).into_par_iter().with_min_len(16).for_each(|j| {
        let p = ptr;
        for i in 0..nrows {
            // SAFETY: within the capacity reserved above (column j of ncols, row i of
            // nrows, stride >= nrows); each column is written by one task only
            unsafe { p.0.offset(j as isize * stride + i as isize).write(zero) };
        }
    });
    // SAFETY: every entry of the nrows x ncols matrix was initialised above, within the
    // capacity reserved for exactly these dimensions (faer's own `Mat::from_fn` fills a
    // matrix up to its capacity the same way; `set_dims`'s "nrows < row_capacity" is meant
    // as <=)
    unsafe { m.set_dims(nrows, ncols) };
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::c64;

    #[test]
    fn zeros_are_zeros_of_the_asked_shape_on_both_sides_of_the_threshold() {
        for (r, c) in [(7, 5), (1000, 300), (513, 517)] {
            let m = zeros::<c64>(r, c);
            assert_eq!((m.nrows(), m.ncols()), (r, c));
            assert!((0..c).all(|j| (0..r).all(|i| m[(i, j)] == c64::new(0.0, 0.0))));
        }
        const { assert!(1000 * 300 >= PAR_FILL_MIN && 7 * 5 < PAR_FILL_MIN) };
        // the parallel path's matrix behaves as any other: a product with it
        let mut m = zeros::<f64>(700, 400);
        m[(699, 399)] = 2.0;
        let v = Mat::<f64>::from_fn(400, 1, |i, _| i as f64);
        let y = &m * &v;
        assert_eq!(y[(699, 0)], 798.0);
        assert_eq!(y[(0, 0)], 0.0);
    }

    #[test]
    fn filled_has_its_value_everywhere() {
        for len in [0, 10, PAR_FILL_MIN + 3] {
            let v = filled(len, 2.5f64);
            assert_eq!(v.len(), len);
            assert!(v.iter().all(|&x| x == 2.5));
        }
    }
}
