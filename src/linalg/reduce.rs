//! Parallel sums whose result does not depend on the number of threads.
//!
//! Rayon's `sum()` splits the work where the scheduler decides, so the order of the
//! floating-point additions, and the last bits of the result, change with the thread
//! count. Here the order is fixed: chunks of 4096 terms summed in parallel, the chunk
//! sums added in order. A study run on one thread, on two, or on a cluster of one-thread
//! workers then gives the same bits.

/// A sum over `0..n` in a fixed order whatever the number of threads: chunks of 4096
/// summed in parallel, the chunk sums added in order.
pub fn det_sum<const K: usize>(n: usize, f: impl Fn(usize) -> [f64; K] + Sync) -> [f64; K] {
    use rayon::prelude::*;
    const CHUNK: usize = 4096;
    let parts: Vec<[f64; K]> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut s = [0.0; K];
            for a in c * CHUNK..((c + 1) * CHUNK).min(n) {
                let v = f(a);
                for k in 0..K {
                    s[k] += v[k];
                }
            }
            s
        })
        .collect();
    let mut s = [0.0; K];
    for p in parts {
        for k in 0..K {
            s[k] += p[k];
        }
    }
    s
}
