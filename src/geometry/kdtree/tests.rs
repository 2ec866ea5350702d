//! Oracle tests: every query against an O(n²) brute-force scan using the same `d²` sum.

use super::query::dist2;
use super::*;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

const SEED: u64 = 0x5eed_6d7e;

fn cloud<const D: usize>(rng: &mut SmallRng, n: usize) -> Vec<[f64; D]> {
    (0..n)
        .map(|_| std::array::from_fn(|_| rng.random::<f64>()))
        .collect()
}

/// Brute-force k nearest, ordered by (d², index).
fn brute_knn<const D: usize>(pts: &[[f64; D]], q: &[f64; D], k: usize) -> Vec<(usize, f64)> {
    let mut all: Vec<(f64, usize)> = pts
        .iter()
        .enumerate()
        .map(|(i, p)| (dist2(q, p), i))
        .collect();
    let cmp = |a: &(f64, usize), b: &(f64, usize)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
    if k < all.len() {
        all.select_nth_unstable_by(k, cmp);
        all.truncate(k);
    }
    all.sort_by(cmp);
    all.into_iter().map(|(d2, i)| (i, d2.sqrt())).collect()
}

fn brute_within<const D: usize>(pts: &[[f64; D]], q: &[f64; D], r: f64) -> Vec<usize> {
    (0..pts.len())
        .filter(|&i| dist2(q, &pts[i]).sqrt() <= r)
        .collect()
}

fn check_knn<const D: usize>(
    tree: &KdTree<D>,
    pts: &[[f64; D]],
    queries: &[[f64; D]],
    ks: &[usize],
) {
    let mut out = Vec::new();
    let kmax = ks.iter().copied().max().unwrap_or(0);
    for q in queries {
        let all = brute_knn(pts, q, kmax);
        for &k in ks {
            tree.nearest_n(q, k, &mut out);
            let got: Vec<(usize, f64)> = out.iter().map(|nb| (nb.index, nb.distance)).collect();
            assert_eq!(got, all[..k.min(all.len())], "query {q:?} k {k}");
        }
    }
}

fn check_within<const D: usize>(
    tree: &KdTree<D>,
    pts: &[[f64; D]],
    queries: &[[f64; D]],
    rs: &[f64],
) {
    let mut out = Vec::new();
    for q in queries {
        for &r in rs {
            tree.within(q, r, &mut out);
            assert_eq!(out, brute_within(pts, q, r), "query {q:?} r {r}");
        }
    }
}

fn random_suite<const D: usize>(seed: u64) {
    let mut rng = SmallRng::seed_from_u64(seed);
    for &n in &[1usize, 2, 5, 17, 300, 2500] {
        let pts = cloud::<D>(&mut rng, n);
        // queries: the points themselves and random points in a box 1.5x larger
        let mut queries: Vec<[f64; D]> = pts.iter().take(60).copied().collect();
        queries.extend((0..60).map(|_| std::array::from_fn(|_| 1.5 * rng.random::<f64>() - 0.25)));
        for &leafsize in &[1usize, 3, 16] {
            let tree = KdTree::build(&pts, leafsize).unwrap();
            assert_eq!(tree.len(), n);
            assert_eq!(tree.points(), pts);
            check_knn(&tree, &pts, &queries, &[1, 2, 7, n, n + 3]);
            check_within(&tree, &pts, &queries, &[0.0, 0.05, 0.2, 0.7, 3.0]);
        }
    }
}

#[test]
fn random_1d_matches_brute_force() {
    random_suite::<1>(SEED);
}

#[test]
fn random_2d_matches_brute_force() {
    random_suite::<2>(SEED + 1);
}

#[test]
fn random_3d_matches_brute_force() {
    random_suite::<3>(SEED + 2);
}

/// Integer grid: distances are exact, so there are many exact ties and radius boundaries.
#[test]
fn grid_ties_break_by_index_and_radius_is_inclusive() {
    let pts: Vec<[f64; 2]> = (0..20)
        .flat_map(|i| (0..20).map(move |j| [f64::from(i), f64::from(j)]))
        .collect();
    let mut queries = pts.clone();
    queries.extend((0..19).map(|i| [f64::from(i) + 0.5, f64::from(i) + 0.5]));
    queries.push([5.0, 7.5]);
    queries.push([-3.0, 25.0]);
    for &leafsize in &[1usize, 4, 16] {
        let tree = KdTree::build(&pts, leafsize).unwrap();
        check_knn(&tree, &pts, &queries, &[1, 4, 5, 9, 13, 21]);
        check_within(
            &tree,
            &pts,
            &queries,
            &[0.0, 0.5, 1.0, 2.0_f64.sqrt(), 2.0, 5.0],
        );
    }
    // 1D regular grid with spacing 1: the two neighbours at distance 1 tie.
    let line: Vec<[f64; 1]> = (0..50).map(|i| [f64::from(i)]).collect();
    let tree = KdTree::build(&line, 2).unwrap();
    let mut out = Vec::new();
    tree.nearest_n(&[10.0], 3, &mut out);
    assert_eq!(
        out.iter().map(|nb| nb.index).collect::<Vec<_>>(),
        vec![10, 9, 11]
    );
    check_knn(&tree, &line, &line, &[1, 2, 3, 4]);
    check_within(&tree, &line, &line, &[0.0, 1.0, 2.0]);
}

#[test]
fn duplicates_and_zero_radius() {
    let mut rng = SmallRng::seed_from_u64(SEED + 3);
    let base = cloud::<2>(&mut rng, 40);
    let mut pts = base.clone();
    pts.extend(base.iter().step_by(3));
    pts.extend(base.iter().step_by(5));
    pts.extend(std::iter::repeat_n([0.5, 0.5], 25));
    let tree = KdTree::build(&pts, 4).unwrap();
    check_knn(&tree, &pts, &pts, &[1, 2, 3, 10, 30]);
    check_within(&tree, &pts, &pts, &[0.0, 0.1]);
    let mut out = Vec::new();
    tree.within(&[0.5, 0.5], 0.0, &mut out);
    assert_eq!(out.len(), 25);
    tree.within(&[0.5, 0.5], -1.0, &mut out);
    assert!(out.is_empty());
    tree.within(&[0.5, 0.5], f64::NAN, &mut out);
    assert!(out.is_empty());
}

#[test]
fn single_point_and_k_zero() {
    let tree = KdTree::build(&[[1.0, 2.0]], 16).unwrap();
    let mut out = Vec::new();
    tree.nearest_n(&[0.0, 0.0], 3, &mut out);
    assert_eq!(
        out,
        vec![Neighbour {
            index: 0,
            distance: 5.0_f64.sqrt()
        }]
    );
    tree.nearest_n(&[0.0, 0.0], 0, &mut out);
    assert!(out.is_empty());
    let (d, i) = tree.knn_batch(&[[1.0, 2.0], [1.0, 3.0]], 2);
    assert_eq!(d, vec![0.0, f64::INFINITY, 1.0, f64::INFINITY]);
    assert_eq!(i, vec![0, 1, 0, 1]);
}

#[test]
fn build_rejects_bad_input() {
    assert!(matches!(
        KdTree::<2>::build(&[], 16),
        Err(Error::TooFewPoints { .. })
    ));
    assert!(matches!(
        KdTree::build(&[[0.0, 1.0]], 0),
        Err(Error::InvalidInput(_))
    ));
    assert_eq!(
        KdTree::build(&[[0.0, 1.0], [f64::NAN, 0.0]], 16).unwrap_err(),
        Error::NonFinite { index: 1 }
    );
    assert_eq!(
        KdTree::build(&[[0.0], [f64::INFINITY]], 16).unwrap_err(),
        Error::NonFinite { index: 1 }
    );
}

fn batch_suite<const D: usize>(seed: u64) {
    let mut rng = SmallRng::seed_from_u64(seed);
    let n = 3000;
    let pts = cloud::<D>(&mut rng, n);
    let tree = KdTree::build(&pts, 8).unwrap();
    // m >= SORT_MIN so that the queries are reordered by leaf
    let mut queries = cloud::<D>(&mut rng, 2500);
    queries.extend(pts.iter().take(1000));
    for &k in &[1usize, 7] {
        let (d, i) = tree.knn_batch(&queries, k);
        assert_eq!(d.len(), queries.len() * k);
        for (a, q) in queries.iter().enumerate() {
            let b = brute_knn(&pts, q, k);
            let got: Vec<(usize, f64)> = (0..k).map(|t| (i[a * k + t], d[a * k + t])).collect();
            assert_eq!(got, b, "query {a}");
        }
    }
    // bounded: strictly below the bound, like scipy's distance_upper_bound
    let k = 9;
    let ub = 0.08;
    let (d, i) = tree.knn_batch_bounded(&queries, k, ub);
    for (a, q) in queries.iter().enumerate() {
        let b: Vec<(usize, f64)> = brute_knn(&pts, q, k)
            .into_iter()
            .filter(|x| x.1 < ub)
            .collect();
        for t in 0..k {
            let want = b.get(t).copied().unwrap_or((n, f64::INFINITY));
            assert_eq!((i[a * k + t], d[a * k + t]), want, "query {a} slot {t}");
        }
    }
    // radius, one radius per query
    let radii: Vec<f64> = (0..queries.len())
        .map(|a| 0.01 + 0.1 * ((a % 7) as f64) / 7.0)
        .collect();
    let (indptr, indices) = tree.within_batch::<usize>(&queries, &radii);
    assert_eq!(indptr.len(), queries.len() + 1);
    assert_eq!(indices.len(), indptr[queries.len()]);
    for (a, q) in queries.iter().enumerate() {
        assert_eq!(
            &indices[indptr[a]..indptr[a + 1]],
            brute_within(&pts, q, radii[a]).as_slice()
        );
    }
}

#[test]
fn batch_1d_matches_brute_force() {
    batch_suite::<1>(SEED + 4);
}

#[test]
fn batch_2d_matches_brute_force() {
    batch_suite::<2>(SEED + 5);
}

#[test]
fn batch_3d_matches_brute_force() {
    batch_suite::<3>(SEED + 6);
}

#[test]
fn bounded_batch_on_exact_grid_is_strict() {
    let pts: Vec<[f64; 2]> = (0..60)
        .flat_map(|i| (0..60).map(move |j| [f64::from(i), f64::from(j)]))
        .collect();
    let tree = KdTree::build(&pts, 16).unwrap();
    let (d, i) = tree.knn_batch_bounded(&pts, 5, 1.0);
    for a in 0..pts.len() {
        assert_eq!((d[a * 5], i[a * 5]), (0.0, a));
        assert_eq!((d[a * 5 + 1], i[a * 5 + 1]), (f64::INFINITY, pts.len()));
    }
    let (indptr, _) = tree.within_batch::<usize>(&pts, &vec![1.0; pts.len()]);
    assert_eq!(indptr[1] - indptr[0], 3); // corner: itself and two neighbours at exactly 1
}

fn brute_local_h<const D: usize>(pts: &[[f64; D]], k: usize) -> Vec<f64> {
    (0..pts.len())
        .map(|a| {
            let mut d: Vec<f64> = (0..pts.len())
                .filter(|&b| b != a)
                .map(|b| dist2(&pts[a], &pts[b]).sqrt())
                .collect();
            d.sort_by(f64::total_cmp);
            d[k - 1]
        })
        .collect()
}

#[test]
fn local_h_matches_brute_force() {
    let mut rng = SmallRng::seed_from_u64(SEED + 7);
    let p1 = cloud::<1>(&mut rng, 500);
    assert_eq!(local_h(&p1, 2).unwrap(), brute_local_h(&p1, 2));
    let p2 = cloud::<2>(&mut rng, 3000);
    assert_eq!(local_h(&p2, 6).unwrap(), brute_local_h(&p2, 6));
    let p3 = cloud::<3>(&mut rng, 800);
    assert_eq!(local_h(&p3, 12).unwrap(), brute_local_h(&p3, 12));
    // duplicates count as other points at distance 0
    let mut dup = p2[..50].to_vec();
    dup.extend_from_slice(&p2[..10]);
    dup.push(p2[0]);
    let h = local_h(&dup, 2).unwrap();
    assert_eq!(h, brute_local_h(&dup, 2));
    assert_eq!(h[0], 0.0);
    // regular grid: h = spacing for k <= 4 (ties), sqrt(2) for the 4 diagonals
    let grid: Vec<[f64; 2]> = (0..10)
        .flat_map(|i| (0..10).map(move |j| [f64::from(i), f64::from(j)]))
        .collect();
    let h = local_h(&grid, 6).unwrap();
    assert_eq!(h, brute_local_h(&grid, 6));
    assert_eq!(h[55], 2.0_f64.sqrt());
}

#[test]
fn local_h_rejects_bad_input() {
    assert!(matches!(
        local_h(&[[0.0], [1.0]], 2),
        Err(Error::TooFewPoints { n: 2, need: 3, .. })
    ));
    assert!(matches!(
        local_h(&[[0.0], [1.0]], 0),
        Err(Error::InvalidInput(_))
    ));
    assert_eq!(
        local_h(&[[0.0], [1.0], [f64::NAN]], 1).unwrap_err(),
        Error::NonFinite { index: 2 }
    );
}

/// Runs of many queries per leaf, candidate lists over the limit (large radii, far-away
/// queries), `k` above the leaf size, and non-finite queries, against brute force.
#[test]
fn batch_runs_and_fallbacks_match_brute_force() {
    let mut rng = SmallRng::seed_from_u64(SEED + 8);
    let n = 2000;
    let pts = cloud::<2>(&mut rng, n);
    let tree = KdTree::build(&pts, 2).unwrap();
    // crowded: 2500 queries in a small square (many per leaf), a few far away
    let mut queries: Vec<[f64; 2]> = (0..2500)
        .map(|_| {
            [
                0.4 + 0.05 * rng.random::<f64>(),
                0.4 + 0.05 * rng.random::<f64>(),
            ]
        })
        .collect();
    queries.extend([[5.0, 5.0], [-3.0, 0.5], [0.5, 40.0]]);
    for &k in &[1usize, 5, 40] {
        let (d, i) = tree.knn_batch(&queries, k);
        for (a, q) in queries.iter().enumerate() {
            let got: Vec<(usize, f64)> = (0..k).map(|t| (i[a * k + t], d[a * k + t])).collect();
            assert_eq!(got, brute_knn(&pts, q, k), "k {k} query {a}");
        }
    }
    // radii from tiny to beyond the MAX_CAND leaves of a run
    let radii: Vec<f64> = (0..queries.len())
        .map(|a| [0.003, 0.02, 0.3, 0.7, -1.0][a % 5])
        .collect();
    let (indptr, indices) = tree.within_batch::<usize>(&queries, &radii);
    for (a, q) in queries.iter().enumerate() {
        assert_eq!(
            &indices[indptr[a]..indptr[a + 1]],
            brute_within(&pts, q, radii[a]).as_slice(),
            "query {a}"
        );
    }
    // a non-finite query finds nothing and does not disturb its run
    let mut qn = pts[..3000.min(n)].to_vec();
    qn.extend(pts.iter().take(1000));
    qn[7] = [f64::NAN, pts[7][1]];
    let (d, i) = tree.knn_batch(&qn, 3);
    assert_eq!(&i[21..24], &[n, n, n]);
    assert!(d[21..24].iter().all(|x| x.is_infinite()));
    for a in [0usize, 6, 8, 2500] {
        let got: Vec<(usize, f64)> = (0..3).map(|t| (i[a * 3 + t], d[a * 3 + t])).collect();
        assert_eq!(got, brute_knn(&pts, &qn[a], 3), "query {a}");
    }
    let (indptr, indices) = tree.within_batch::<usize>(&qn, &vec![0.05; qn.len()]);
    assert_eq!(indptr[8] - indptr[7], 0);
    for a in [0usize, 6, 8, 2500] {
        assert_eq!(
            &indices[indptr[a]..indptr[a + 1]],
            brute_within(&pts, &qn[a], 0.05).as_slice()
        );
    }
}

/// Batch radius queries on an integer grid with radii equal to grid distances: many `d²`
/// fall inside the rounding band `r²(1 ± ε)`, where the count pass decides exactly and
/// the fill pass must reproduce its choice from the bitmask.
#[test]
fn batch_radius_on_grid_ties_matches_brute_force() {
    let m = 60;
    let pts: Vec<[f64; 2]> = (0..m * m)
        .map(|k| [(k % m) as f64, (k / m) as f64])
        .collect();
    let tree = KdTree::build(&pts, 16).unwrap();
    let radii: Vec<f64> = (0..pts.len())
        .map(|a| [1.0, 2f64.sqrt(), 5f64.sqrt(), 2.0, 0.0][a % 5])
        .collect();
    let (indptr, indices) = tree.within_batch::<usize>(&pts, &radii);
    for (a, q) in pts.iter().enumerate() {
        assert_eq!(
            &indices[indptr[a]..indptr[a + 1]],
            brute_within(&pts, q, radii[a]).as_slice(),
            "query {a} r {}",
            radii[a]
        );
    }
    // the compact index type gives the same lists
    let (indptr32, indices32) = tree.within_batch::<u32>(&pts, &radii);
    assert_eq!(indptr32, indptr);
    assert!(indices32
        .iter()
        .zip(&indices)
        .all(|(&a, &b)| a as usize == b));
}

#[test]
fn kth_distance_bound_bounds_every_local_h() {
    let mut rng = SmallRng::seed_from_u64(0xb0d);
    let uniform: Vec<[f64; 2]> = (0..20_000).map(|_| [rng.random(), rng.random()]).collect();
    let mut uneven = uniform[..2000].to_vec();
    uneven.extend((0..5000).map(|_| [0.3 + 1e-3 * rng.random::<f64>(), 0.7]));
    let tiny: Vec<[f64; 2]> = (0..9).map(|k| [f64::from(k) * 1e-30, 1e-30]).collect();
    let scaled: Vec<[f64; 2]> = uniform[..3000]
        .iter()
        .map(|p| [p[0] * 1e200, p[1]])
        .collect();
    for (pts, leaf) in [
        (&uniform, 16),
        (&uneven, 16),
        (&tiny, 16),
        (&scaled, 4),
        (&uniform, 1),
    ] {
        let tree = KdTree::build(pts, leaf).unwrap();
        for k in [1, 6, 8] {
            let h = tree.local_h(k).unwrap();
            let hmax = h.iter().copied().fold(0.0, f64::max);
            let bound = tree.kth_distance_bound(k).unwrap();
            assert!(bound >= hmax, "k = {k}: bound {bound} < max h {hmax}");
            if pts.len() == uniform.len() && leaf == 16 && k == 6 {
                // leaves of at least 8 points: the bound is a few spacings, not the box
                assert!(bound < 4.0 * hmax, "k = {k}: bound {bound}, max h {hmax}");
            }
        }
        assert_eq!(tree.kth_distance_bound(pts.len()), None);
    }
}
