//! Oracle tests of the metric searches (`search.rs`, `pairs.rs`): every result against
//! an O(n²) brute-force scan computing the same reduced distances.

use super::metric::SLACK;
use super::*;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

fn cloud<const D: usize>(rng: &mut SmallRng, n: usize, scale: f64) -> Vec<[f64; D]> {
    (0..n)
        .map(|_| std::array::from_fn(|_| scale * rng.random::<f64>()))
        .collect()
}

fn metrics<const D: usize>() -> Vec<Metric<D>> {
    let mut out = Vec::new();
    for p in [1.0, 2.0, 3.0, f64::INFINITY] {
        out.push(Metric::new(p, [0.0; D]).unwrap());
        let mut per = [1.0; D];
        per[0] = 0.0; // one open axis, the others periodic
        out.push(Metric::new(p, per).unwrap());
        out.push(Metric::new(p, [1.0; D]).unwrap());
    }
    out
}

fn brute_knn<const D: usize>(
    pts: &[[f64; D]],
    q: &[f64; D],
    k: usize,
    m: &Metric<D>,
) -> Vec<(f64, usize)> {
    let q = m.wrap(q);
    let mut all: Vec<(f64, usize)> = pts
        .iter()
        .enumerate()
        .map(|(i, p)| (m.red(&q, p), i))
        .collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    all.truncate(k);
    all.into_iter()
        .map(|(r, i)| (m.kind.to_dist(r), i))
        .collect()
}

fn check_all<const D: usize>(n: usize, leafsize: usize, seed: u64) {
    let mut rng = SmallRng::seed_from_u64(seed);
    let pts: Vec<[f64; D]> = cloud(&mut rng, n, 1.0);
    // queries inside and outside the unit cell (periodic axes wrap them)
    let queries: Vec<[f64; D]> = cloud::<D>(&mut rng, 60, 3.0)
        .into_iter()
        .map(|q| q.map(|x| x - 1.0))
        .collect();
    let tree = KdTree::build(&pts, leafsize).unwrap();
    for m in metrics::<D>() {
        // kNN, exact
        let k = 7;
        let (d, i) = tree.knn_with(&queries, k, f64::INFINITY, &m, 0.0);
        for (a, q) in queries.iter().enumerate() {
            let want = brute_knn(&pts, q, k, &m);
            for s in 0..k.min(n) {
                assert_eq!((d[a * k + s], i[a * k + s]), want[s], "{m:?} q {a} s {s}");
            }
        }
        // kNN with a bound (strict) and approximate kNN within (1 + eps)
        let ub = 0.2;
        let (d, i) = tree.knn_with(&queries, k, ub, &m, 0.0);
        for (a, q) in queries.iter().enumerate() {
            let want: Vec<_> = brute_knn(&pts, q, k, &m)
                .into_iter()
                .filter(|x| x.0 < ub)
                .collect();
            for s in 0..k {
                let got = (d[a * k + s], i[a * k + s]);
                let w = want.get(s).copied().unwrap_or((f64::INFINITY, n));
                assert_eq!(got, w, "bounded {m:?} q {a} s {s}");
            }
        }
        let eps = 0.5;
        let (d, _) = tree.knn_with(&queries, k, f64::INFINITY, &m, eps);
        for (a, q) in queries.iter().enumerate() {
            let want = brute_knn(&pts, q, k, &m);
            for s in 0..k.min(n) {
                assert!(d[a * k + s] <= want[s].0 * (1.0 + eps) * (1.0 + SLACK));
            }
        }
        // radius lists, counts, exact and approximate
        let radii: Vec<f64> = (0..queries.len()).map(|a| 0.05 * (a % 7) as f64).collect();
        for eps in [0.0, 0.25] {
            let (indptr, idx) = tree
                .within_with::<usize>(&queries, &radii, &m, eps)
                .unwrap();
            let counts = tree.count_within_with(&queries, &radii, &m, eps);
            for (a, q) in queries.iter().enumerate() {
                let row = &idx[indptr[a]..indptr[a + 1]];
                assert!(row.windows(2).all(|w| w[0] < w[1]), "sorted");
                assert_eq!(counts[a], row.len());
                let q = m.wrap(q);
                let r = radii[a];
                for (j, p) in pts.iter().enumerate() {
                    let dj = m.dist(&q, p);
                    let inside = row.binary_search(&j).is_ok();
                    if eps == 0.0 {
                        assert_eq!(inside, dj <= r, "{m:?} q {a} p {j}");
                    } else {
                        assert!(!inside || dj <= r * (1.0 + eps));
                        assert!(inside || dj > r / (1.0 + eps));
                    }
                }
            }
        }
        // pairs
        for (r, eps) in [(0.1, 0.0), (0.3, 0.0), (0.2, 0.3)] {
            let got = tree.pairs_within(r, &m, eps);
            assert!(got.windows(2).all(|w| w[0] < w[1]), "sorted, unique");
            for i in 0..n {
                for j in i + 1..n {
                    let dij = m.dist(&pts[i], &pts[j]);
                    let inside = got.binary_search(&[i, j]).is_ok();
                    if eps == 0.0 {
                        assert_eq!(inside, dij <= r, "pairs {m:?} ({i}, {j})");
                    } else {
                        assert!(!inside || dij <= r * (1.0 + eps));
                        assert!(inside || dij > r / (1.0 + eps));
                    }
                }
            }
        }
    }
}

#[test]
fn metric_searches_match_brute_force_1d_to_4d() {
    check_all::<1>(150, 3, 1);
    check_all::<2>(300, 4, 2);
    check_all::<3>(300, 1, 3);
    check_all::<4>(200, 8, 4);
    // fewer points than a leaf: no internal node
    check_all::<2>(5, 16, 5);
}

#[test]
fn euclidean_metric_search_equals_the_fast_path() {
    let mut rng = SmallRng::seed_from_u64(11);
    let pts: Vec<[f64; 2]> = cloud(&mut rng, 5000, 1.0);
    let queries: Vec<[f64; 2]> = cloud(&mut rng, 3000, 1.2);
    let tree = KdTree::build(&pts, 16).unwrap();
    let m = Metric::euclidean();
    assert_eq!(
        tree.knn_with(&queries, 9, 0.05, &m, 0.0),
        tree.knn_batch_bounded(&queries, 9, 0.05)
    );
    let radii = vec![0.03; queries.len()];
    assert_eq!(
        tree.within_with::<u32>(&queries, &radii, &m, 0.0).unwrap(),
        tree.within_batch::<u32>(&queries, &radii)
    );
}

#[test]
fn sparse_distances_and_weighted_counts_match_brute_force() {
    let mut rng = SmallRng::seed_from_u64(21);
    let a: Vec<[f64; 3]> = cloud(&mut rng, 400, 1.0);
    let b: Vec<[f64; 3]> = cloud(&mut rng, 250, 1.0);
    let wa: Vec<f64> = (0..a.len()).map(|_| rng.random::<f64>()).collect();
    let wb: Vec<f64> = (0..b.len()).map(|_| rng.random::<f64>()).collect();
    let ta = KdTree::build(&a, 5).unwrap();
    let tb = KdTree::build(&b, 3).unwrap();
    let radii = [0.0, 0.05, 0.1, 0.2, 0.5, 2.0];
    for m in metrics::<3>() {
        let r = 0.15;
        let got = ta.sparse_distances(&tb, r, &m).unwrap();
        let mut want = Vec::new();
        for (i, p) in a.iter().enumerate() {
            for (j, q) in b.iter().enumerate() {
                let d = m.dist(p, q);
                if d <= r {
                    want.push((i, j, d));
                }
            }
        }
        assert_eq!(got, want, "{m:?}");
        let (w1, w2) = (ta.node_weights(Some(&wa)), tb.node_weights(Some(&wb)));
        let hist = ta.count_pairs(&tb, &radii, &m, &w1, &w2).unwrap();
        let mut want = [0.0; 6];
        let mut count = [0usize; 6];
        for (i, p) in a.iter().enumerate() {
            for (j, q) in b.iter().enumerate() {
                let d = m.dist(p, q);
                let u = radii.partition_point(|&x| x < d);
                if u < radii.len() {
                    want[u] += wa[i] * wb[j];
                    count[u] += 1;
                }
            }
        }
        for u in 0..radii.len() {
            assert!(
                (hist[u] - want[u]).abs() <= 1e-12 * want[u].max(1.0),
                "{m:?} bin {u}: {} vs {}",
                hist[u],
                want[u]
            );
        }
        // unweighted counts are exact integers
        let (u1, u2) = (ta.node_weights(None), tb.node_weights(None));
        let hist = ta.count_pairs(&tb, &radii, &m, &u1, &u2).unwrap();
        for u in 0..radii.len() {
            assert_eq!(hist[u], count[u] as f64, "{m:?} bin {u}");
        }
    }
}

#[test]
fn counts_do_not_depend_on_the_thread_count() {
    let mut rng = SmallRng::seed_from_u64(31);
    let a: Vec<[f64; 2]> = cloud(&mut rng, 20_000, 1.0);
    let w: Vec<f64> = (0..a.len()).map(|_| rng.random::<f64>()).collect();
    let t = KdTree::build(&a, 8).unwrap();
    let m = Metric::euclidean();
    let nw = t.node_weights(Some(&w));
    let radii = [0.001, 0.01, 0.02];
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| t.count_pairs(&t, &radii, &m, &nw, &nw).unwrap());
    let many = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap()
        .install(|| t.count_pairs(&t, &radii, &m, &nw, &nw).unwrap());
    assert_eq!(one, many);
}

#[test]
fn node_weights_preorder_as_scipy() {
    // four points on a line, leaves of one point: root 4, children 2 and 2
    let pts = [[0.0], [1.0 / 3.0], [2.0 / 3.0], [1.0]];
    let t = KdTree::build(&pts, 1).unwrap();
    let w = t.node_weights(None);
    assert_eq!(
        t.node_weights_preorder(&w),
        vec![4.0, 2.0, 1.0, 1.0, 2.0, 1.0, 1.0]
    );
}
