//! Construction: copy, median splits along the longest side of the cell, leaf order.

use rayon::prelude::*;

use super::{KdTree, Node};
use crate::error::check_finite;
use crate::geometry::frame::{Frame, DISTANCE_SPREAD};
use crate::{Error, Result};

/// Subtrees with more points than this are built in parallel (`rayon::join`).
const PAR_BUILD: usize = 1 << 14;

impl<const D: usize> KdTree<D> {
    /// Build the tree over a copy of `points`; leaves hold at most `leafsize` points.
    ///
    /// `O(n log n)`; the two halves of large subtrees are built in parallel.
    ///
    /// # Errors
    /// [`Error::TooFewPoints`] for an empty input, [`Error::InvalidInput`] for
    /// `leafsize == 0` or `D == 0`, or nonzero coordinate magnitudes spanning more than
    /// `2^900` (no single scale then computes every distance in double precision),
    /// [`Error::NonFinite`] for a NaN or infinite coordinate.
    pub fn build(points: &[[f64; D]], leafsize: usize) -> Result<Self> {
        if D == 0 {
            return Err(Error::InvalidInput(
                "KdTree: dimension must be at least 1".into(),
            ));
        }
        if points.is_empty() {
            return Err(Error::TooFewPoints {
                what: "KdTree",
                n: 0,
                need: 1,
            });
        }
        if leafsize == 0 {
            return Err(Error::InvalidInput(
                "KdTree: leafsize must be at least 1".into(),
            ));
        }
        check_finite(points)?;
        let frame = Frame::centred(points, DISTANCE_SPREAD, "points")?;
        let n = points.len();
        let mut levels = 0u32;
        while n.div_ceil(1usize << levels) > leafsize {
            levels += 1;
        }
        let [lo, hi] = points
            .par_iter()
            .with_min_len(4096)
            .map(|p| frame.point(*p))
            .fold(empty_box::<D>, |bx, p| grow(bx, &[p, p]))
            .reduce(empty_box::<D>, |a, b| grow(a, &b));
        let mut items: Vec<([f64; D], usize)> = points
            .par_iter()
            .map(|p| frame.point(*p))
            .zip(0..n)
            .collect();
        let mut nodes = vec![Node { split: 0.0, dim: 0 }; (1usize << levels) - 1];
        build_rec(&mut items, &mut nodes, levels, lo, hi);
        let pts: Vec<[f64; D]> = items.par_iter().map(|x| x.0).collect();
        let idx: Vec<usize> = items.par_iter().map(|x| x.1).collect();
        drop(items);
        let (boxes, leaf_start) = leaf_boxes(&pts, levels);
        Ok(Self {
            pts,
            idx,
            nodes,
            levels,
            lo,
            hi,
            boxes,
            leaf_start,
            frame,
        })
    }
}

/// Split `items` (one subtree with `depth` levels of internal nodes, cell `[lo, hi]`) and
/// write its internal nodes, in pre-order, to `nodes`.
fn build_rec<const D: usize>(
    items: &mut [([f64; D], usize)],
    nodes: &mut [Node],
    depth: u32,
    lo: [f64; D],
    hi: [f64; D],
) {
    if depth == 0 {
        return;
    }
    let mut dim = 0;
    for d in 1..D {
        if hi[d] - lo[d] > hi[dim] - lo[dim] {
            dim = d;
        }
    }
    let mid = items.len() / 2;
    let split = if items.is_empty() {
        // Cannot happen with the level count of `build`; kept total for safety.
        lo[dim]
    } else {
        items.select_nth_unstable_by(mid, |a, b| a.0[dim].total_cmp(&b.0[dim]));
        items[mid].0[dim]
    };
    nodes[0] = Node { split, dim };
    let half = (1usize << (depth - 1)) - 1;
    let (left_nodes, right_nodes) = nodes[1..].split_at_mut(half);
    let (left, right) = items.split_at_mut(mid);
    let mut left_hi = hi;
    left_hi[dim] = split;
    let mut right_lo = lo;
    right_lo[dim] = split;
    if left.len() + right.len() > PAR_BUILD {
        rayon::join(
            || build_rec(left, left_nodes, depth - 1, lo, left_hi),
            || build_rec(right, right_nodes, depth - 1, right_lo, hi),
        );
    } else {
        build_rec(left, left_nodes, depth - 1, lo, left_hi);
        build_rec(right, right_nodes, depth - 1, right_lo, hi);
    }
}

/// The empty box `[+inf, -inf]`.
fn empty_box<const D: usize>() -> [[f64; D]; 2] {
    [[f64::INFINITY; D], [f64::NEG_INFINITY; D]]
}

/// The smallest box holding `a` and `b`.
fn grow<const D: usize>(mut a: [[f64; D]; 2], b: &[[f64; D]; 2]) -> [[f64; D]; 2] {
    for d in 0..D {
        a[0][d] = a[0][d].min(b[0][d]);
        a[1][d] = a[1][d].max(b[1][d]);
    }
    a
}

/// The tight boxes of every node in level order (leaf `l` at `2^levels − 1 + l`) and the
/// leaf starts, for points in leaf order split at `lo + (hi − lo)/2` on every level.
/// Leaf boxes are computed in parallel, the internal ones bottom-up from their children.
fn leaf_boxes<const D: usize>(pts: &[[f64; D]], levels: u32) -> (Vec<[[f64; D]; 2]>, Vec<usize>) {
    let nleaf = 1usize << levels;
    let mut leaf_start = vec![0usize; nleaf + 1];
    // ranges of the nodes of one level, refined level by level (no point is read)
    let mut ranges = vec![(0usize, pts.len())];
    for _ in 0..levels {
        ranges = ranges
            .iter()
            .flat_map(|&(lo, hi)| {
                let mid = lo + (hi - lo) / 2;
                [(lo, mid), (mid, hi)]
            })
            .collect();
    }
    for (l, &(lo, _)) in ranges.iter().enumerate() {
        leaf_start[l] = lo;
    }
    leaf_start[nleaf] = pts.len();
    let mut boxes = vec![empty_box::<D>(); 2 * nleaf - 1];
    boxes[nleaf - 1..]
        .par_iter_mut()
        .zip(ranges.par_iter())
        .with_min_len(64)
        .for_each(|(bx, &(lo, hi))| {
            *bx = pts[lo..hi]
                .iter()
                .fold(empty_box::<D>(), |b, p| grow(b, &[*p, *p]));
        });
    for b in (0..nleaf - 1).rev() {
        boxes[b] = grow(boxes[2 * b + 1], &boxes[2 * b + 2]);
    }
    (boxes, leaf_start)
}
