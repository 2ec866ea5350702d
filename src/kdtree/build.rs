//! Construction: copy, median splits along the longest side of the cell, leaf order.

use super::{KdTree, Node};
use crate::error::check_finite;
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
    /// `leafsize == 0` or `D == 0`, [`Error::NonFinite`] for a NaN or infinite coordinate.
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
        let n = points.len();
        let mut levels = 0u32;
        while n.div_ceil(1usize << levels) > leafsize {
            levels += 1;
        }
        let mut lo = points[0];
        let mut hi = points[0];
        for p in points {
            for d in 0..D {
                lo[d] = lo[d].min(p[d]);
                hi[d] = hi[d].max(p[d]);
            }
        }
        let mut items: Vec<([f64; D], usize)> = points.iter().copied().zip(0..).collect();
        let mut nodes = vec![Node { split: 0.0, dim: 0 }; (1usize << levels) - 1];
        build_rec(&mut items, &mut nodes, levels, lo, hi);
        let (pts, idx): (Vec<[f64; D]>, Vec<usize>) = items.into_iter().unzip();
        let nleaf = 1usize << levels;
        let mut boxes = vec![[[f64::INFINITY; D], [f64::NEG_INFINITY; D]]; 2 * nleaf - 1];
        let mut leaf_start = vec![0usize; nleaf + 1];
        leaf_start[nleaf] = n;
        fill_boxes(&pts, &mut boxes, &mut leaf_start, levels, 0, 0, 0, n);
        Ok(Self {
            pts,
            idx,
            nodes,
            levels,
            lo,
            hi,
            boxes,
            leaf_start,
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

/// Tight box of level-order node `b` (at `level`, leaf-order range `[lo, hi)`) and of its
/// descendants, and the start of every leaf below it. Returns the node's box.
#[allow(clippy::too_many_arguments)]
fn fill_boxes<const D: usize>(
    pts: &[[f64; D]],
    boxes: &mut [[[f64; D]; 2]],
    leaf_start: &mut [usize],
    levels: u32,
    level: u32,
    b: usize,
    lo: usize,
    hi: usize,
) -> [[f64; D]; 2] {
    let mut bx = [[f64::INFINITY; D], [f64::NEG_INFINITY; D]];
    if level == levels {
        leaf_start[b + 1 - (1usize << levels)] = lo;
        for p in &pts[lo..hi] {
            for d in 0..D {
                bx[0][d] = bx[0][d].min(p[d]);
                bx[1][d] = bx[1][d].max(p[d]);
            }
        }
    } else {
        let mid = lo + (hi - lo) / 2;
        let l = fill_boxes(
            pts,
            boxes,
            leaf_start,
            levels,
            level + 1,
            2 * b + 1,
            lo,
            mid,
        );
        let r = fill_boxes(
            pts,
            boxes,
            leaf_start,
            levels,
            level + 1,
            2 * b + 2,
            mid,
            hi,
        );
        for d in 0..D {
            bx[0][d] = l[0][d].min(r[0][d]);
            bx[1][d] = l[1][d].max(r[1][d]);
        }
    }
    boxes[b] = bx;
    bx
}
