//! Neighbour lists of a particle set: every pair closer than a radius, with periodic
//! images, and Verlet lists kept valid by a skin while the particles move.
//!
//! # Radius search with periodic axes
//!
//! Row `a` lists every `b` (`a` included) with `|x_a − x_b| ≤ r_a`, the separation taken
//! as the minimum image on periodic axes, sorted by index. On a periodic axis the query
//! ball of `a` is also searched at the images `x_a ± L_i` that reach into the box; with
//! `r_a < L_i / 2` a particle is within `r_a` of at most one image of `x_a`, so the rows
//! need no deduplication (the radius is checked).
//!
//! # Verlet lists
//!
//! A [`VerletList`] holds the pairs within `cutoff + skin` of the positions at its last
//! build. While no particle has moved more than `skin / 2` since then, every pair now
//! closer than `cutoff` is in the list (two particles approach by at most `skin`), so the
//! list stays valid; [`VerletList::update`] rebuilds it only when the largest displacement
//! exceeds `skin / 2` (Verlet 1967; Allen & Tildesley, *Computer Simulation of Liquids*,
//! §5.3). Rows are sorted by index, so sums over a row run in a fixed order whatever the
//! number of threads.

use rayon::prelude::*;

use super::domain::Domain;
use crate::geometry::kdtree::KdTree;
use crate::{Error, Result};

/// Neighbour lists in CSR form: the neighbours of `a` are
/// `indices[indptr[a]..indptr[a + 1]]`, sorted, `a` itself included.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct NeighbourLists {
    /// Row pointers, `(n + 1,)`.
    pub indptr: Vec<usize>,
    /// Column indices.
    pub indices: Vec<u32>,
}

impl NeighbourLists {
    /// Number of rows.
    #[must_use]
    pub fn len(&self) -> usize {
        self.indptr.len().saturating_sub(1)
    }

    /// Whether there are no rows.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Neighbours of `a`.
    #[inline]
    #[must_use]
    pub fn row(&self, a: usize) -> &[u32] {
        &self.indices[self.indptr[a]..self.indptr[a + 1]]
    }
}

/// Every `b` within `radii[a]` of `points[a]` (minimum image on the periodic axes of
/// `domain`), rows sorted, `a` included; `tree` is a kd-tree over `points`.
///
/// # Errors
/// [`Error::InvalidInput`] if `radii` does not have one finite non-negative entry per
/// point, if a radius reaches half a period, or if there are `2^32` points or more.
pub fn within<const D: usize>(
    tree: &KdTree<D>,
    points: &[[f64; D]],
    domain: Option<&Domain<D>>,
    radii: &[f64],
) -> Result<NeighbourLists> {
    let n = points.len();
    if radii.len() != n {
        return Err(Error::InvalidInput(format!(
            "neighbour search: {} radii for {n} points",
            radii.len()
        )));
    }
    if n > u32::MAX as usize {
        return Err(Error::InvalidInput(format!(
            "too many points for u32 neighbour indices: {n}"
        )));
    }
    if let Some(a) = radii.iter().position(|r| !(r.is_finite() && *r >= 0.0)) {
        return Err(Error::InvalidInput(format!(
            "neighbour radius of particle {a} must be finite and >= 0, got {}",
            radii[a]
        )));
    }
    let periodic = domain.filter(|d| d.any_periodic());
    let Some(dom) = periodic else {
        let (indptr, indices) = tree.within_batch::<u32>(points, radii);
        return Ok(NeighbourLists { indptr, indices });
    };
    let rmax = radii.iter().copied().fold(0.0, f64::max);
    for i in 0..D {
        if dom.periodic[i] && 2.0 * rmax >= dom.size(i) {
            return Err(Error::InvalidInput(format!(
                "neighbour radius {rmax} reaches half the period {} of axis {i}",
                dom.size(i)
            )));
        }
    }
    // the images of each query that reach into the box, owner first
    let mut owner = Vec::with_capacity(n);
    let mut queries = Vec::with_capacity(n);
    let mut qradii = Vec::with_capacity(n);
    for (a, p) in points.iter().enumerate() {
        let r = radii[a];
        // shift choices per axis: 0, and ±L where the shifted ball meets the box
        let mut choices: [[f64; 3]; D] = [[0.0, f64::NAN, f64::NAN]; D];
        for i in 0..D {
            if dom.periodic[i] {
                let l = dom.size(i);
                if p[i] - r < dom.lo[i] {
                    choices[i][1] = l;
                }
                if p[i] + r > dom.hi[i] {
                    choices[i][2] = -l;
                }
            }
        }
        // every combination of the available shifts
        let mut count = [0usize; D];
        loop {
            let mut q = *p;
            let mut ok = true;
            for i in 0..D {
                let s = choices[i][count[i]];
                if s.is_nan() {
                    ok = false;
                    break;
                }
                q[i] += s;
            }
            if ok {
                owner.push(a);
                queries.push(q);
                qradii.push(r);
            }
            // next combination (odometer over 3 choices per axis)
            let mut i = 0;
            while i < D {
                count[i] += 1;
                if count[i] < 3 {
                    break;
                }
                count[i] = 0;
                i += 1;
            }
            if i == D {
                break;
            }
        }
    }
    let (ip, ix) = tree.within_batch::<u32>(&queries, &qradii);
    // merge the image rows of each owner (consecutive in `queries`) and sort
    let mut first = vec![0usize; n + 1];
    for &a in &owner {
        first[a + 1] += 1;
    }
    for a in 0..n {
        first[a + 1] += first[a];
    }
    let mut indptr = vec![0usize; n + 1];
    for a in 0..n {
        indptr[a + 1] = indptr[a] + (ip[first[a + 1]] - ip[first[a]]);
    }
    let mut indices = vec![0u32; indptr[n]];
    let mut rows: Vec<&mut [u32]> = Vec::with_capacity(n);
    let mut rest = indices.as_mut_slice();
    for a in 0..n {
        let (row, tail) = rest.split_at_mut(indptr[a + 1] - indptr[a]);
        rows.push(row);
        rest = tail;
    }
    rows.into_par_iter().enumerate().for_each(|(a, row)| {
        row.copy_from_slice(&ix[ip[first[a]]..ip[first[a + 1]]]);
        row.sort_unstable();
    });
    Ok(NeighbourLists { indptr, indices })
}

/// Neighbour lists within `cutoff + skin`, valid for pairs within `cutoff` until some
/// particle has moved more than `skin / 2` since the last build (see the module docs).
#[derive(Debug, Clone)]
pub struct VerletList<const D: usize> {
    cutoff: f64,
    skin: f64,
    lists: NeighbourLists,
    reference: Vec<[f64; D]>,
    builds: usize,
}

impl<const D: usize> VerletList<D> {
    /// An empty list for pairs within `cutoff`, with the given `skin`; the first
    /// [`VerletList::update`] builds it.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] unless `cutoff > 0` and `skin >= 0` are finite.
    pub fn new(cutoff: f64, skin: f64) -> Result<Self> {
        if !(cutoff.is_finite() && cutoff > 0.0 && skin.is_finite() && skin >= 0.0) {
            return Err(Error::InvalidInput(format!(
                "Verlet list needs a finite cutoff > 0 and skin >= 0, got cutoff = {cutoff}, \
                 skin = {skin}"
            )));
        }
        Ok(Self {
            cutoff,
            skin,
            lists: NeighbourLists::default(),
            reference: Vec::new(),
            builds: 0,
        })
    }

    /// The interaction cutoff.
    #[must_use]
    pub fn cutoff(&self) -> f64 {
        self.cutoff
    }

    /// The skin.
    #[must_use]
    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// How many times the lists were built.
    #[must_use]
    pub fn builds(&self) -> usize {
        self.builds
    }

    /// The lists (a superset of the pairs within `cutoff` of the current positions).
    #[must_use]
    pub fn lists(&self) -> &NeighbourLists {
        &self.lists
    }

    /// Positions at the last build.
    #[must_use]
    pub fn reference(&self) -> &[[f64; D]] {
        &self.reference
    }

    /// Largest displacement of `points` since the last build (minimum image), or
    /// infinity if never built or the number of points changed.
    #[must_use]
    pub fn max_displacement(&self, points: &[[f64; D]], domain: Option<&Domain<D>>) -> f64 {
        if self.reference.len() != points.len() || self.builds == 0 {
            return f64::INFINITY;
        }
        let d2 = points
            .par_iter()
            .zip(self.reference.par_iter())
            .with_min_len(1024)
            .map(|(p, q)| {
                let mut dx = [0.0; D];
                for i in 0..D {
                    dx[i] = p[i] - q[i];
                }
                if let Some(dom) = domain {
                    dom.min_image(&mut dx);
                }
                dx.iter().map(|c| c * c).sum::<f64>()
            })
            .reduce(|| 0.0, f64::max);
        d2.sqrt()
    }

    /// Make the lists valid for `points`: rebuild them (with a fresh kd-tree) if some
    /// particle moved more than `skin / 2` since the last build. Returns whether it
    /// rebuilt.
    ///
    /// # Errors
    /// As [`within`], and [`Error::NonFinite`] for a bad coordinate.
    pub fn update(&mut self, points: &[[f64; D]], domain: Option<&Domain<D>>) -> Result<bool> {
        self.update_moved(self.max_displacement(points, domain), points, domain)
    }

    /// [`VerletList::update`] with the largest displacement since the last build already
    /// measured (as [`VerletList::max_displacement`] computes it).
    ///
    /// # Errors
    /// As [`VerletList::update`].
    pub fn update_moved(
        &mut self,
        max_displacement: f64,
        points: &[[f64; D]],
        domain: Option<&Domain<D>>,
    ) -> Result<bool> {
        // NaN displacements compare false: a NaN position forces a rebuild, which reports it
        if max_displacement <= 0.5 * self.skin {
            return Ok(false);
        }
        self.rebuild(points, domain)?;
        Ok(true)
    }

    /// A list rebuilt from the reference positions of an earlier build (a checkpoint):
    /// the build is deterministic, so the lists equal the original ones and every later
    /// rebuild decision is the same as in the run that saved `reference`. `builds` is the
    /// saved build count.
    ///
    /// # Errors
    /// As [`VerletList::new`] and [`VerletList::rebuild`].
    pub fn restore(
        cutoff: f64,
        skin: f64,
        reference: &[[f64; D]],
        builds: usize,
        domain: Option<&Domain<D>>,
    ) -> Result<Self> {
        let mut v = Self::new(cutoff, skin)?;
        v.rebuild(reference, domain)?;
        v.builds = builds.max(1);
        Ok(v)
    }

    /// Rebuild the lists for `points` unconditionally.
    ///
    /// # Errors
    /// As [`VerletList::update`].
    pub fn rebuild(&mut self, points: &[[f64; D]], domain: Option<&Domain<D>>) -> Result<()> {
        let tree = KdTree::build(points, crate::geometry::kdtree::DEFAULT_LEAFSIZE)?;
        let radii = vec![self.cutoff + self.skin; points.len()];
        self.lists = within(&tree, points, domain, &radii)?;
        self.reference.clear();
        self.reference.extend_from_slice(points);
        self.builds += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{rngs::SmallRng, Rng, SeedableRng};

    fn brute<const D: usize>(pts: &[[f64; D]], dom: Option<&Domain<D>>, r: f64) -> Vec<Vec<u32>> {
        (0..pts.len())
            .map(|a| {
                (0..pts.len())
                    .filter(|&b| {
                        let mut dx = [0.0; D];
                        for i in 0..D {
                            dx[i] = pts[a][i] - pts[b][i];
                        }
                        if let Some(d) = dom {
                            d.min_image(&mut dx);
                        }
                        dx.iter().map(|c| c * c).sum::<f64>().sqrt() <= r
                    })
                    .map(|b| b as u32)
                    .collect()
            })
            .collect()
    }

    fn rows(l: &NeighbourLists) -> Vec<Vec<u32>> {
        (0..l.len()).map(|a| l.row(a).to_vec()).collect()
    }

    #[test]
    fn periodic_search_equals_brute_force() {
        let mut rng = SmallRng::seed_from_u64(0x5eed);
        for periodic in [[true, true], [true, false], [false, true], [false, false]] {
            let dom = Domain::new([0.0, -1.0], [2.0, 0.5], periodic).unwrap();
            let pts: Vec<[f64; 2]> = (0..400)
                .map(|_| [rng.random::<f64>() * 2.0, -1.0 + rng.random::<f64>() * 1.5])
                .collect();
            let tree = KdTree::build(&pts, 8).unwrap();
            for r in [0.0, 0.1, 0.3, 0.7] {
                let got = within(&tree, &pts, Some(&dom), &vec![r; pts.len()]).unwrap();
                assert_eq!(
                    rows(&got),
                    brute(&pts, Some(&dom), r),
                    "{periodic:?} r = {r}"
                );
            }
        }
    }

    #[test]
    fn radius_must_stay_below_half_a_period() {
        let dom = Domain::periodic([0.0], [1.0]).unwrap();
        let pts = [[0.1], [0.6]];
        let tree = KdTree::build(&pts, 8).unwrap();
        let e = within(&tree, &pts, Some(&dom), &[0.5, 0.5]).unwrap_err();
        assert!(e.to_string().contains("half the period"), "{e}");
        assert!(within(&tree, &pts, Some(&dom), &[0.2]).is_err());
        assert!(within(&tree, &pts, Some(&dom), &[0.2, f64::NAN]).is_err());
    }

    #[test]
    fn restored_list_equals_the_original_and_rebuilds_at_the_same_steps() {
        let mut rng = SmallRng::seed_from_u64(11);
        let dom = Domain::periodic([0.0, 0.0], [1.0, 1.0]).unwrap();
        let mut pts: Vec<[f64; 2]> = (0..200).map(|_| [rng.random(), rng.random()]).collect();
        let mut a = VerletList::new(0.1, 0.02).unwrap();
        a.update(&pts, Some(&dom)).unwrap();
        for p in &mut pts {
            p[0] += 0.004;
            dom.wrap(p);
        }
        a.update(&pts, Some(&dom)).unwrap();
        let mut b = VerletList::restore(0.1, 0.02, a.reference(), a.builds(), Some(&dom)).unwrap();
        assert_eq!(a.lists(), b.lists());
        assert_eq!(a.builds(), b.builds());
        for _ in 0..10 {
            for p in &mut pts {
                p[1] += 0.003;
                dom.wrap(p);
            }
            let ra = a.update(&pts, Some(&dom)).unwrap();
            let rb = b.update(&pts, Some(&dom)).unwrap();
            assert_eq!(ra, rb);
            assert_eq!(a.lists(), b.lists());
        }
    }

    #[test]
    fn verlet_list_rebuilds_only_past_half_the_skin_and_stays_complete() {
        let mut rng = SmallRng::seed_from_u64(7);
        let dom = Domain::periodic([0.0, 0.0], [1.0, 1.0]).unwrap();
        let mut pts: Vec<[f64; 2]> = (0..300).map(|_| [rng.random(), rng.random()]).collect();
        let (cutoff, skin) = (0.08, 0.02);
        let mut vl = VerletList::new(cutoff, skin).unwrap();
        assert!(vl.update(&pts, Some(&dom)).unwrap());
        let mut rebuilt = 0;
        for _ in 0..200 {
            for p in &mut pts {
                p[0] += 0.002 * (rng.random::<f64>() - 0.5);
                p[1] += 0.002 * (rng.random::<f64>() - 0.5);
                dom.wrap(p);
            }
            let before = vl.max_displacement(&pts, Some(&dom));
            let did = vl.update(&pts, Some(&dom)).unwrap();
            assert_eq!(did, before > 0.5 * skin);
            rebuilt += usize::from(did);
            // every pair within the cutoff is in the list
            let exact = brute(&pts, Some(&dom), cutoff);
            for (a, want) in exact.iter().enumerate() {
                let row = vl.lists().row(a);
                assert!(
                    want.iter().all(|b| row.binary_search(b).is_ok()),
                    "pair missing at {a}"
                );
            }
        }
        assert!(rebuilt > 0 && rebuilt < 200, "rebuilt {rebuilt} times");
        assert_eq!(vl.builds(), rebuilt + 1);
    }
}
