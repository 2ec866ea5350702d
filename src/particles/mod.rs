//! Particle sets: the points every operator and the simulation share, with what is
//! derived from them, built once and kept.
//!
//! * [`ParticleSet`]: validated positions in an optional [`Domain`] (closed or periodic
//!   box), the kd-tree, the local spacing, neighbour lists, and a [`VerletList`] that
//!   stays valid while the positions move (the simulation updates positions in place
//!   every step).
//! * [`domain`]: the box, periodic wrapping and minimum-image separations.
//! * [`neighbours`]: radius search with periodic images, Verlet lists with a skin.
//! * [`relabel`]: node labels along a space-filling curve and the translation back.
//!
//! Derived data is computed on first use and cached; moving the particles
//! ([`ParticleSet::set_positions`], [`ParticleSet::positions_mut`]) drops every cache
//! except the Verlet list, which decides itself whether it must be rebuilt.

mod cells;
pub mod domain;
pub mod neighbours;
pub mod relabel;

use std::sync::{Arc, OnceLock};

use rayon::prelude::*;

pub use domain::Domain;
pub use neighbours::{NeighbourLists, VerletList};

use crate::error::check_finite;
use crate::geometry::delaunay::Triangulation;
use crate::geometry::kdtree::{KdTree, DEFAULT_LEAFSIZE};
use crate::geometry::voronoi::Dual;

use crate::{Error, Result};

/// The neighbour whose distance is the local spacing `h_a` by default: the 6th nearest
/// other particle in 2D (the document's choice, §7.2.3), the 2nd in 1D, the 12th in 3D.
#[must_use]
pub const fn default_spacing_k(dim: usize) -> usize {
    match dim {
        1 => 2,
        2 => 6,
        _ => 12,
    }
}

/// The default spacing and, per particle, its nearest other particle (index, distance).
type SpacingCache = (Vec<f64>, Vec<(usize, f64)>);

/// A set of particles in `D` dimensions and the geometry derived from them.
///
/// ```
/// use _core::particles::{Domain, ParticleSet};
/// let pts: Vec<[f64; 2]> = (0..100).map(|i| [f64::from(i % 10) * 0.1, f64::from(i / 10) * 0.1]).collect();
/// let dom = Domain::periodic([0.0, 0.0], [1.0, 1.0]).unwrap();
/// let set = ParticleSet::new(pts, Some(dom)).unwrap();
/// let nb = set.within(&vec![0.1; 100]).unwrap();
/// assert_eq!(nb.row(0), &[0, 1, 9, 10, 90]); // itself, right, left image, up, down image
/// ```
#[derive(Debug)]
pub struct ParticleSet<const D: usize> {
    points: Vec<[f64; D]>,
    domain: Option<Domain<D>>,
    tree: OnceLock<KdTree<D>>,
    /// `local_h` for [`default_spacing_k`], and the nearest other particle (index, distance).
    spacing: OnceLock<SpacingCache>,
    /// [`ParticleSet::hull`].
    hull: OnceLock<Arc<[usize]>>,
    /// [`ParticleSet::boundary_layer`].
    boundary_layer: OnceLock<Arc<[usize]>>,
    /// Neighbour lists within `c · h_a`, for the largest `c` asked so far.
    scaled: std::sync::Mutex<Option<(f64, Arc<NeighbourLists>)>>,
    /// 2D only: labels along the Hilbert curve and the geometry stored on them.
    cells: cells::Cells,
    verlet: Option<VerletList<D>>,
}

impl<const D: usize> Clone for ParticleSet<D> {
    fn clone(&self) -> Self {
        Self {
            points: self.points.clone(),
            domain: self.domain,
            tree: OnceLock::new(),
            spacing: self.spacing.clone(),
            hull: self.hull.clone(),
            boundary_layer: self.boundary_layer.clone(),
            scaled: std::sync::Mutex::new(None),
            cells: cells::Cells::default(),
            verlet: self.verlet.clone(),
        }
    }
}

impl<const D: usize> ParticleSet<D> {
    /// A particle set from finite `points` lying in `domain` (if given).
    ///
    /// # Errors
    /// [`Error::NonFinite`] naming the first bad point; [`Error::InvalidInput`] for a
    /// point outside the domain or more than `2^32 − 1` points.
    pub fn new(points: Vec<[f64; D]>, domain: Option<Domain<D>>) -> Result<Self> {
        check_finite(&points)?;
        if points.len() > u32::MAX as usize {
            return Err(Error::InvalidInput(format!(
                "too many particles: {}",
                points.len()
            )));
        }
        if let Some(d) = &domain {
            d.check_inside(&points)?;
        }
        Ok(Self {
            points,
            domain,
            tree: OnceLock::new(),
            spacing: OnceLock::new(),
            hull: OnceLock::new(),
            boundary_layer: OnceLock::new(),
            scaled: std::sync::Mutex::new(None),
            cells: cells::Cells::default(),
            verlet: None,
        })
    }

    /// Number of particles.
    #[must_use]
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the set is empty.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The positions.
    #[must_use]
    pub fn points(&self) -> &[[f64; D]] {
        &self.points
    }

    /// The domain, if any.
    #[must_use]
    pub fn domain(&self) -> Option<&Domain<D>> {
        self.domain.as_ref()
    }

    /// The kd-tree over the current positions (built on first use).
    ///
    /// # Errors
    /// As [`KdTree::build`] (cannot fail on a validated set).
    pub fn tree(&self) -> Result<&KdTree<D>> {
        if let Some(t) = self.tree.get() {
            return Ok(t);
        }
        let t = KdTree::build(&self.points, DEFAULT_LEAFSIZE)?;
        Ok(self.tree.get_or_init(|| t))
    }

    /// Every particle within `radii[a]` of particle `a` (minimum image on periodic axes),
    /// `a` included, rows sorted.
    ///
    /// # Errors
    /// As [`neighbours::within`].
    pub fn within(&self, radii: &[f64]) -> Result<NeighbourLists> {
        neighbours::within(self.tree()?, &self.points, self.domain.as_ref(), radii)
    }

    /// The local spacing `h_a`: the distance from `a` to its `k`-th nearest other particle
    /// (see [`crate::geometry::kdtree::local_h`]); cached for `k =`
    /// [`default_spacing_k`]`(D)`. Periodic images are not considered.
    ///
    /// # Errors
    /// As [`KdTree::local_h`]; [`Error::Duplicate`] naming the two smallest indices of a
    /// point with `k` or more coincident copies (its spacing would be zero).
    pub fn spacing(&self, k: usize) -> Result<Arc<[f64]>> {
        let duplicate = |a: usize| {
            let mut same = (0..self.len()).filter(|&b| self.points[b] == self.points[a]);
            let first = same.next().unwrap_or(a);
            let second = same.next().unwrap_or(first);
            Error::Duplicate { first, second }
        };
        if k != default_spacing_k(D) {
            let h = self.tree()?.local_h(k)?;
            if let Some(a) = h.iter().position(|&v| v <= 0.0) {
                return Err(duplicate(a));
            }
            return Ok(Arc::from(h));
        }
        if let Some((h, _)) = self.spacing.get() {
            return Ok(Arc::from(h.as_slice()));
        }
        // one k+1-nearest pass gives the spacing and the nearest other particle
        crate::geometry::kdtree::check_local_h_args(self.len(), k)?;
        let tree = self.tree()?;
        let (dist, idx) = tree.knn_batch(&self.points, k + 1);
        let n = self.len();
        let h: Vec<f64> = (0..n).map(|a| dist[a * (k + 1) + k]).collect();
        if let Some(a) = h.iter().position(|&v| v <= 0.0) {
            return Err(duplicate(a));
        }
        let nearest: Vec<(usize, f64)> = (0..n)
            .map(|a| {
                let row = a * (k + 1)..(a + 1) * (k + 1);
                row.clone()
                    .find(|&j| idx[j] != a)
                    .map_or((a, f64::INFINITY), |j| (idx[j], dist[j]))
            })
            .collect();
        let (h, _) = self.spacing.get_or_init(|| (h, nearest));
        Ok(Arc::from(h.as_slice()))
    }

    /// The first particle closer to another than `fraction` times its local spacing, but
    /// not at the same position (near-duplicates: operator entries scale like the inverse
    /// distance, or its square; exact duplicates are the builders' error), as
    /// `(a, b, r_ab, h_a)` with `b` the nearest other particle of `a`.
    ///
    /// # Errors
    /// As [`ParticleSet::spacing`].
    pub fn near_duplicate(&self, fraction: f64) -> Result<Option<(usize, usize, f64, f64)>> {
        if self.spacing.get().is_none()
            && !self.any_pair_closer_than(2.0 * fraction * self.diagonal())
        {
            // `h_a` is at most the diagonal of the bounding box, so no pair is closer than
            // `fraction · h_a` (twice the fraction covers the rounding): the common case
            // is settled by a sort instead of a k-nearest search (the spacing)
            return Ok(None);
        }
        self.spacing(default_spacing_k(D))?;
        let Some((h, nearest)) = self.spacing.get() else {
            return Ok(None);
        };
        Ok((0..self.len())
            .find(|&a| nearest[a].1 > 0.0 && nearest[a].1 < fraction * h[a])
            .map(|a| (a, nearest[a].0, nearest[a].1, h[a])))
    }

    /// Diagonal of the bounding box of the points.
    fn diagonal(&self) -> f64 {
        let (lo, hi) = self.points.iter().fold(
            ([f64::INFINITY; D], [f64::NEG_INFINITY; D]),
            |(mut lo, mut hi), p| {
                for i in 0..D {
                    lo[i] = lo[i].min(p[i]);
                    hi[i] = hi[i].max(p[i]);
                }
                (lo, hi)
            },
        );
        (0..D).map(|i| (hi[i] - lo[i]).powi(2)).sum::<f64>().sqrt()
    }

    /// Whether two distinct positions lie closer than `c` (Euclidean): sorted by the first
    /// coordinate, a pair closer than `c` is closer than `c` on that axis, so each point is
    /// compared only with the following ones less than `c` ahead.
    fn any_pair_closer_than(&self, c: f64) -> bool {
        if c.is_nan() || c <= 0.0 {
            return false;
        }
        let mut xs: Vec<(f64, u32)> = (0..self.len())
            .map(|a| (self.points[a][0], a as u32))
            .collect();
        xs.par_sort_unstable_by(|p, q| p.0.total_cmp(&q.0));
        let c2 = c * c;
        (0..xs.len()).into_par_iter().any(|i| {
            let pa = &self.points[xs[i].1 as usize];
            xs[i + 1..]
                .iter()
                .take_while(|q| q.0 - xs[i].0 < c)
                .any(|q| {
                    let pb = &self.points[q.1 as usize];
                    let d2: f64 = (0..D).map(|k| (pa[k] - pb[k]).powi(2)).sum();
                    d2 > 0.0 && d2 < c2
                })
        })
    }

    /// Neighbour lists within `c · h_a` of each particle, `h` the default
    /// [`ParticleSet::spacing`] (the max-ent and adaptive-SPH neighbourhoods). The lists
    /// for the largest `c` asked so far are kept; a smaller `c` is answered from them by
    /// filtering (no search), a larger one searches again and replaces them.
    ///
    /// # Errors
    /// As [`ParticleSet::spacing`] and [`neighbours::within`]; [`Error::InvalidInput`]
    /// unless `c` is finite and positive.
    pub fn within_scaled(&self, c: f64) -> Result<Arc<NeighbourLists>> {
        if !(c.is_finite() && c > 0.0) {
            return Err(Error::InvalidInput(format!(
                "neighbour cutoff must be finite and positive (in units of h), got {c}"
            )));
        }
        let h = self.spacing(default_spacing_k(D))?;
        let cached = self.scaled.lock().map_or(None, |g| g.clone());
        if let Some((c0, lists)) = cached {
            if c == c0 {
                return Ok(lists);
            }
            if c < c0 {
                return Ok(Arc::new(self.filter(&lists, |a| c * h[a])));
            }
        }
        let radii: Vec<f64> = h.iter().map(|&v| c * v).collect();
        let lists = Arc::new(self.within(&radii)?);
        if let Ok(mut g) = self.scaled.lock() {
            *g = Some((c, Arc::clone(&lists)));
        }
        Ok(lists)
    }

    /// The pairs of `lists` within `radius(a)` of `a` (minimum image).
    fn filter(
        &self,
        lists: &NeighbourLists,
        radius: impl Fn(usize) -> f64 + Sync,
    ) -> NeighbourLists {
        use rayon::prelude::*;
        let rows: Vec<Vec<u32>> = (0..self.len())
            .into_par_iter()
            .with_min_len(1024)
            .map(|a| {
                let r = radius(a);
                let pa = &self.points[a];
                lists
                    .row(a)
                    .iter()
                    .copied()
                    .filter(|&b| {
                        let pb = &self.points[b as usize];
                        let mut dx = [0.0; D];
                        for i in 0..D {
                            dx[i] = pa[i] - pb[i];
                        }
                        if let Some(d) = &self.domain {
                            d.min_image(&mut dx);
                        }
                        // the kd-tree's own comparison, so a filtered row equals a fresh search
                        dx.iter().map(|v| v * v).sum::<f64>().sqrt() <= r
                    })
                    .collect()
            })
            .collect();
        let mut indptr = Vec::with_capacity(rows.len() + 1);
        indptr.push(0);
        for r in &rows {
            indptr.push(indptr.last().copied().unwrap_or(0) + r.len());
        }
        NeighbourLists {
            indptr,
            indices: rows.concat(),
        }
    }

    /// The particles on the boundary of the cloud's convex hull (collinear ones
    /// included), whose operator rows are one-sided: in 2D counter-clockwise
    /// ([`crate::geometry::hull::convex_hull`]), in 1D the smallest and the largest
    /// coordinate. Empty for a periodic domain (no boundary). Cached.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] in 3D (not implemented).
    pub fn hull(&self) -> Result<Arc<[usize]>> {
        if let Some(h) = self.hull.get() {
            return Ok(Arc::clone(h));
        }
        let h: Vec<usize> = if self.domain.is_some_and(|d| d.any_periodic()) {
            Vec::new()
        } else {
            match D {
                1 => {
                    let key = |a: &usize| self.points[*a][0];
                    let lo = (0..self.len()).min_by(|a, b| key(a).total_cmp(&key(b)));
                    let hi =
                        (0..self.len()).max_by(|a, b| key(a).total_cmp(&key(b)).then(b.cmp(a)));
                    let mut h: Vec<usize> = lo.into_iter().chain(hi).collect();
                    h.dedup();
                    h
                }
                2 => {
                    let p2: Vec<[f64; 2]> = self.points.iter().map(|p| [p[0], p[1]]).collect();
                    crate::geometry::hull::convex_hull(&p2)?
                }
                _ => {
                    return Err(Error::InvalidInput(format!(
                        "the convex hull is implemented in 1D and 2D, not {D}D"
                    )))
                }
            }
        };
        Ok(Arc::clone(self.hull.get_or_init(|| Arc::from(h))))
    }

    /// The boundary layer of the cloud: the [`ParticleSet::hull`] particles and, in 2D,
    /// every particle closer to the hull's boundary than its local spacing `h_a`
    /// ([`ParticleSet::spacing`] with the default `k`). These are the particles whose
    /// operator rows are one-sided or stand on the slivers along the hull of a Delaunay
    /// mesh; the operators leave them empty by default. Sorted indices; empty for a
    /// periodic domain.
    ///
    /// The spacing is needed only near the boundary: with `H ≥ h_a` for every particle
    /// ([`KdTree::kth_distance_bound`], from the tree's leaf boxes, no search), every hull
    /// edge is sampled at spacing `H / 2` and the particles within `1.04 H` of a sample (a
    /// superset of those within `H` of the edge: `√(1 + 1/16) < 1.04`) are measured
    /// against that edge, so the edge nearest to a particle within `H` of the boundary is
    /// among those that find it and its distance is exact; `h_a` is then computed (the
    /// same k-nearest search as [`ParticleSet::spacing`], the same values) for those
    /// particles only, unless the spacing of all is known already.
    ///
    /// # Errors
    /// As [`ParticleSet::hull`] and [`ParticleSet::spacing`] (a particle near the boundary
    /// with `k` coincident copies).
    pub fn boundary_layer(&self) -> Result<Arc<[usize]>> {
        if let Some(b) = self.boundary_layer.get() {
            return Ok(Arc::clone(b));
        }
        let hull = self.hull()?;
        let mut layer: Vec<usize> = hull.to_vec();
        let k = default_spacing_k(D);
        if D == 2 && hull.len() >= 3 && self.len() > k {
            let tree = self.tree()?;
            let mut bound = tree.kth_distance_bound(k).unwrap_or(f64::INFINITY);
            if bound <= 0.0 {
                // leaves of coincident points: the spacing's duplicate error
                bound = self.spacing(k)?.iter().copied().fold(0.0, f64::max);
            }
            let p = |i: usize| [self.points[i][0], self.points[i][1]];
            let mut dist = vec![f64::INFINITY; self.len()];
            let mut found = Vec::new();
            for e in 0..hull.len() {
                let (a, b) = (p(hull[e]), p(hull[(e + 1) % hull.len()]));
                let v = [b[0] - a[0], b[1] - a[1]];
                let len = v[0].hypot(v[1]);
                #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
                let samples = (2.0 * len / bound).ceil().max(1.0) as usize;
                for s in 0..=samples {
                    #[allow(clippy::cast_precision_loss)]
                    let t = s as f64 / samples as f64;
                    let mut q = [0.0; D];
                    q[0] = a[0] + t * v[0];
                    q[1] = a[1] + t * v[1];
                    tree.within(&q, 1.04 * bound, &mut found);
                    for &i in &found {
                        let x = p(i);
                        let u = ((x[0] - a[0]) * v[0] + (x[1] - a[1]) * v[1]) / (len * len);
                        let u = u.clamp(0.0, 1.0);
                        let d = (x[0] - a[0] - u * v[0]).hypot(x[1] - a[1] - u * v[1]);
                        dist[i] = dist[i].min(d);
                    }
                }
            }
            let near: Vec<usize> = (0..self.len()).filter(|&i| dist[i] <= bound).collect();
            let h: Vec<f64> = if let Some((h, _)) = self.spacing.get() {
                near.iter().map(|&i| h[i]).collect()
            } else {
                let q: Vec<[f64; D]> = near.iter().map(|&i| self.points[i]).collect();
                let (d, _) = tree.knn_batch(&q, k + 1);
                let h: Vec<f64> = (0..near.len()).map(|j| d[j * (k + 1) + k]).collect();
                if h.iter().any(|&v| v <= 0.0) {
                    // name the duplicate as the spacing does
                    self.spacing(k)?;
                }
                h
            };
            layer.extend(
                near.iter()
                    .zip(&h)
                    .filter(|(&i, &h)| dist[i] < h)
                    .map(|(&i, _)| i),
            );
        }
        layer.sort_unstable();
        layer.dedup();
        Ok(Arc::clone(
            self.boundary_layer.get_or_init(|| Arc::from(layer)),
        ))
    }

    /// Replace the positions (same number of particles); periodic axes are wrapped into
    /// the box.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for a different number of points or a point outside a
    /// closed axis of the domain; [`Error::NonFinite`] for a bad coordinate. On error the
    /// set is unchanged.
    pub fn set_positions(&mut self, points: &[[f64; D]]) -> Result<()> {
        if points.len() != self.points.len() {
            return Err(Error::InvalidInput(format!(
                "set_positions: {} points for a set of {}",
                points.len(),
                self.points.len()
            )));
        }
        check_finite(points)?;
        let mut new = points.to_vec();
        if let Some(d) = &self.domain {
            new.iter_mut().for_each(|p| d.wrap(p));
            d.check_inside(&new)?;
        }
        self.points = new;
        self.invalidate();
        Ok(())
    }

    /// Move the particles in place with `f`; periodic axes are wrapped afterwards. The
    /// caller is responsible for finite positions inside the closed axes (the simulation
    /// checks them every step); [`ParticleSet::check`] verifies both.
    pub fn positions_mut(&mut self, f: impl FnOnce(&mut [[f64; D]])) {
        f(&mut self.points);
        if let Some(d) = &self.domain {
            if d.any_periodic() {
                self.points
                    .par_iter_mut()
                    .with_min_len(1024)
                    .for_each(|p| d.wrap(p));
            }
        }
        self.invalidate();
    }

    /// Move the particles in place with `f`, which is given the domain and must itself
    /// wrap the periodic axes ([`Domain::wrap`]) in the same pass (one pass over the
    /// particles instead of two), and the reference positions of the Verlet list (if one
    /// was built for these particles), so that the same pass can measure the largest
    /// displacement for [`ParticleSet::verlet_after`]; returns what `f` returns.
    pub fn positions_mut_wrapping<R>(
        &mut self,
        f: impl FnOnce(&mut [[f64; D]], Option<&Domain<D>>, Option<&[[f64; D]]>) -> R,
    ) -> R {
        let reference = self
            .verlet
            .as_ref()
            .filter(|v| v.builds() > 0 && v.reference().len() == self.points.len())
            .map(VerletList::reference);
        let r = f(&mut self.points, self.domain.as_ref(), reference);
        debug_assert!(self
            .domain
            .as_ref()
            .is_none_or(|d| self.points.iter().all(|p| {
                let mut q = *p;
                d.wrap(&mut q);
                q.iter().zip(p).all(|(x, y)| x == y || x.is_nan())
            })));
        self.invalidate();
        r
    }

    /// Check that every position is finite and inside the domain.
    ///
    /// # Errors
    /// As [`ParticleSet::new`].
    pub fn check(&self) -> Result<()> {
        check_finite(&self.points)?;
        if let Some(d) = &self.domain {
            d.check_inside(&self.points)?;
        }
        Ok(())
    }

    /// A Verlet list for pairs within `cutoff` with the given `skin`, made valid for the
    /// current positions (rebuilt only when a particle has moved more than `skin / 2`
    /// since its last build, or when `cutoff` or `skin` change).
    ///
    /// # Errors
    /// As [`VerletList::new`] and [`VerletList::update`].
    pub fn verlet(&mut self, cutoff: f64, skin: f64) -> Result<&VerletList<D>> {
        let keep = self
            .verlet
            .as_ref()
            .is_some_and(|v| v.cutoff() == cutoff && v.skin() == skin);
        if !keep {
            self.verlet = Some(VerletList::new(cutoff, skin)?);
        }
        let Some(v) = self.verlet.as_mut() else {
            unreachable!("set above")
        };
        v.update(&self.points, self.domain.as_ref())?;
        Ok(v)
    }

    /// [`ParticleSet::verlet`] when the largest displacement since the list's build is
    /// already known (`max_displacement`, measured by the pass that moved the particles
    /// against the reference [`ParticleSet::positions_mut_wrapping`] gave it; `None`:
    /// measure it here).
    ///
    /// # Errors
    /// As [`ParticleSet::verlet`].
    pub fn verlet_after(
        &mut self,
        cutoff: f64,
        skin: f64,
        max_displacement: Option<f64>,
    ) -> Result<&VerletList<D>> {
        let keep = self
            .verlet
            .as_ref()
            .is_some_and(|v| v.cutoff() == cutoff && v.skin() == skin);
        if !keep {
            return self.verlet(cutoff, skin);
        }
        let Some(v) = self.verlet.as_mut() else {
            unreachable!("kept above")
        };
        match max_displacement {
            Some(d) => v.update_moved(d, &self.points, self.domain.as_ref())?,
            None => v.update(&self.points, self.domain.as_ref())?,
        };
        Ok(v)
    }

    /// Replace the Verlet list by one rebuilt from saved reference positions (see
    /// [`VerletList::restore`]): a restarted simulation rebuilds its neighbours at the
    /// same steps as the run it continues.
    ///
    /// # Errors
    /// As [`VerletList::restore`]; [`Error::InvalidInput`] if `reference` does not have
    /// one position per particle.
    pub fn restore_verlet(
        &mut self,
        cutoff: f64,
        skin: f64,
        reference: &[[f64; D]],
        builds: usize,
    ) -> Result<()> {
        if reference.len() != self.points.len() {
            return Err(Error::InvalidInput(format!(
                "restore_verlet: {} reference positions for {} particles",
                reference.len(),
                self.points.len()
            )));
        }
        self.verlet = Some(VerletList::restore(
            cutoff,
            skin,
            reference,
            builds,
            self.domain.as_ref(),
        )?);
        Ok(())
    }

    /// The current Verlet list, if one was made (not necessarily valid for the current
    /// positions: call [`ParticleSet::verlet`]).
    #[must_use]
    pub fn verlet_list(&self) -> Option<&VerletList<D>> {
        self.verlet.as_ref()
    }

    fn invalidate(&mut self) {
        self.tree = OnceLock::new();
        self.spacing = OnceLock::new();
        self.hull = OnceLock::new();
        self.boundary_layer = OnceLock::new();
        self.scaled = std::sync::Mutex::new(None);
        self.cells = cells::Cells::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validation_and_updates() {
        let dom = Domain::new([0.0, 0.0], [1.0, 1.0], [true, false]).unwrap();
        assert!(ParticleSet::new(vec![[0.5, f64::NAN]], Some(dom)).is_err());
        let e = ParticleSet::new(vec![[0.5, 0.5], [0.5, 1.5]], Some(dom)).unwrap_err();
        assert!(e.to_string().contains("point 1"), "{e}");
        let mut set = ParticleSet::new(vec![[0.5, 0.5], [0.9, 0.5]], Some(dom)).unwrap();
        set.set_positions(&[[1.25, 0.5], [-0.25, 0.5]]).unwrap();
        assert_eq!(set.points(), &[[0.25, 0.5], [0.75, 0.5]]);
        assert!(set.set_positions(&[[0.5, 2.0], [0.5, 0.5]]).is_err());
        assert_eq!(
            set.points(),
            &[[0.25, 0.5], [0.75, 0.5]],
            "unchanged on error"
        );
        assert!(set.set_positions(&[[0.5, 0.5]]).is_err());
        let nb = set.within(&[0.5 - 1e-9, 0.4]).unwrap();
        assert_eq!(nb.row(0), &[0]); // 0.5 apart both ways: just out of reach
        set.set_positions(&[[0.05, 0.5], [0.95, 0.5]]).unwrap();
        let nb = set.within(&[0.2, 0.05]).unwrap();
        assert_eq!(nb.row(0), &[0, 1]); // 0.1 apart through the periodic image
        assert_eq!(nb.row(1), &[1]);
        set.positions_mut(|p| p[0][0] = 1.1);
        assert!((set.points()[0][0] - 0.1).abs() < 1e-15);
        let v = set.verlet(0.3, 0.1).unwrap();
        assert_eq!(v.builds(), 1);
        let b = set.verlet(0.3, 0.1).unwrap().builds();
        assert_eq!(b, 1, "still valid: no rebuild");
        let b = set.verlet(0.3, 0.15).unwrap().builds();
        assert_eq!(b, 1, "a new skin starts a new list");
    }

    /// The sort-and-sweep closest-pair test against brute force, on random sets with
    /// planted pairs at distances around the threshold (and exact duplicates, which do not
    /// count), in 2 and 3 dimensions; `near_duplicate` finds the planted pair with or
    /// without the shortcut.
    #[test]
    fn closest_pair_sweep_equals_brute_force() {
        use rand::{rngs::SmallRng, Rng, SeedableRng};
        fn check<const D: usize>(seed: u64) {
            let mut rng = SmallRng::seed_from_u64(seed);
            for trial in 0..40 {
                let n = 50 + trial * 7;
                let mut pts: Vec<[f64; D]> = (0..n)
                    .map(|_| std::array::from_fn(|_| rng.random::<f64>()))
                    .collect();
                let c = 10f64.powi(-(trial as i32 % 9) - 1);
                // a pair at 0.5 c or 1.5 c along a random direction, and a duplicate
                let a = rng.random_range(0..n);
                let f = if trial % 2 == 0 { 0.5 } else { 1.5 };
                let mut q = pts[a];
                q[trial % D] += f * c;
                pts.push(q);
                pts.push(pts[0]);
                let set = ParticleSet::new(pts.clone(), None).unwrap();
                let brute = (0..pts.len()).any(|i| {
                    (i + 1..pts.len()).any(|j| {
                        let d2: f64 = (0..D).map(|k| (pts[i][k] - pts[j][k]).powi(2)).sum();
                        d2 > 0.0 && d2 < c * c
                    })
                });
                assert_eq!(set.any_pair_closer_than(c), brute, "D {D}, trial {trial}");
            }
        }
        check::<2>(1);
        check::<3>(2);
        // a planted near-duplicate is reported either way (the shortcut sees the pair)
        let mut rng = SmallRng::seed_from_u64(3);
        let mut pts: Vec<[f64; 2]> = (0..400).map(|_| [rng.random(), rng.random()]).collect();
        pts.push([pts[7][0] + 1e-12, pts[7][1]]);
        let set = ParticleSet::new(pts.clone(), None).unwrap();
        let (a, b, r, _) = set.near_duplicate(1e-8).unwrap().unwrap();
        assert_eq!((a.min(b), a.max(b)), (7, 400));
        assert!((r - 1e-12).abs() < 1e-15);
        pts.pop();
        assert_eq!(
            ParticleSet::new(pts, None)
                .unwrap()
                .near_duplicate(1e-8)
                .unwrap(),
            None
        );
    }
}

#[cfg(test)]
mod scaled_tests {
    use super::*;
    use rand::{rngs::SmallRng, Rng, SeedableRng};

    /// Neighbour lists within `c · h_a` filtered from a wider search equal a fresh search.
    #[test]
    fn scaled_lists_filtered_equal_a_fresh_search() {
        let mut rng = SmallRng::seed_from_u64(21);
        let pts: Vec<[f64; 2]> = (0..500).map(|_| [rng.random(), rng.random()]).collect();
        let set = ParticleSet::new(pts.clone(), None).unwrap();
        let wide = set.within_scaled(3.0).unwrap();
        let narrow = set.within_scaled(2.0).unwrap();
        let fresh = ParticleSet::new(pts, None).unwrap();
        let h = fresh.spacing(6).unwrap();
        let radii: Vec<f64> = h.iter().map(|v| 2.0 * v).collect();
        assert_eq!(*narrow, fresh.within(&radii).unwrap());
        assert!(wide.indices.len() > narrow.indices.len());
        // the spacing is the 6th nearest other particle
        let mut d: Vec<f64> = (1..500)
            .map(|b| {
                let (p, q) = (set.points()[0], set.points()[b]);
                ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt()
            })
            .collect();
        d.sort_by(f64::total_cmp);
        assert_eq!(h[0], d[5]);
        assert!(set.within_scaled(f64::NAN).is_err());
    }

    #[test]
    fn spacing_names_coincident_points() {
        let mut pts: Vec<[f64; 1]> = (0..10).map(|i| [f64::from(i)]).collect();
        pts[3] = [4.0];
        pts[8] = [4.0];
        let set = ParticleSet::new(pts, None).unwrap();
        // k = 2: point 4 has two copies at distance 0
        assert_eq!(
            set.spacing(2).unwrap_err(),
            Error::Duplicate {
                first: 3,
                second: 4
            }
        );
        assert!(set.spacing(3).is_ok());
    }
}

#[cfg(test)]
mod boundary_tests {
    use super::*;
    use crate::geometry::delaunay::predicates::orient2d;
    use rand::{rngs::SmallRng, Rng, SeedableRng};

    fn brute_layer(pts: &[[f64; 2]], hull: &[usize], h: &[f64]) -> Vec<usize> {
        let seg = |x: [f64; 2], a: [f64; 2], b: [f64; 2]| {
            let e = [b[0] - a[0], b[1] - a[1]];
            let u = (((x[0] - a[0]) * e[0] + (x[1] - a[1]) * e[1]) / (e[0] * e[0] + e[1] * e[1]))
                .clamp(0.0, 1.0);
            (x[0] - a[0] - u * e[0]).hypot(x[1] - a[1] - u * e[1])
        };
        (0..pts.len())
            .filter(|&i| {
                hull.contains(&i)
                    || (0..hull.len())
                        .any(|k| seg(pts[i], pts[hull[k]], pts[hull[(k + 1) % hull.len()]]) < h[i])
            })
            .collect()
    }

    #[test]
    fn boundary_layer_equals_brute_force() {
        let mut rng = SmallRng::seed_from_u64(99);
        for n in [50, 400, 2000] {
            let pts: Vec<[f64; 2]> = (0..n).map(|_| [rng.random(), rng.random()]).collect();
            let set = ParticleSet::new(pts.clone(), None).unwrap();
            let hull = set.hull().unwrap();
            // the hull is convex and counter-clockwise, every point inside or on it
            for k in 0..hull.len() {
                let (a, b) = (pts[hull[k]], pts[hull[(k + 1) % hull.len()]]);
                assert!(pts.iter().all(|&p| orient2d(a, b, p) >= 0.0));
            }
            // the layer computed first (the spacing of the particles near the boundary
            // only) and after the spacing of all
            let layer = set.boundary_layer().unwrap();
            let h = set.spacing(6).unwrap();
            assert_eq!(&*layer, brute_layer(&pts, &hull, &h).as_slice());
            let again = ParticleSet::new(pts.clone(), None).unwrap();
            again.spacing(6).unwrap();
            assert_eq!(again.boundary_layer().unwrap(), layer);
        }
        // uneven clouds: a dense cluster inside and one against an edge of a sparse cloud
        // (the leaf boxes, so the spacing bound, vary by 30x), and the spacing bound holds
        for centre in [[0.5, 0.5], [0.5, 0.02]] {
            let mut pts: Vec<[f64; 2]> = (0..300).map(|_| [rng.random(), rng.random()]).collect();
            pts.extend((0..3000).map(|_| {
                [
                    centre[0] + 0.03 * rng.random::<f64>(),
                    centre[1] + 0.03 * rng.random::<f64>(),
                ]
            }));
            let set = ParticleSet::new(pts.clone(), None).unwrap();
            let layer = set.boundary_layer().unwrap();
            let h = set.spacing(6).unwrap();
            let hull = set.hull().unwrap();
            assert_eq!(&*layer, brute_layer(&pts, &hull, &h).as_slice());
            assert!(layer.len() > hull.len());
        }
        // a grid: the hull is the outer ring with its collinear points; the next ring, one
        // spacing in, has h = 2 spacings (6th neighbour) and so belongs to the layer too
        let g: Vec<[f64; 2]> = (0..100)
            .map(|k| [f64::from(k % 10), f64::from(k / 10)])
            .collect();
        let set = ParticleSet::new(g.clone(), None).unwrap();
        assert_eq!(set.hull().unwrap().len(), 36);
        let h = set.spacing(6).unwrap();
        let layer = set.boundary_layer().unwrap();
        assert_eq!(
            &*layer,
            brute_layer(&g, &set.hull().unwrap(), &h).as_slice()
        );
        // 1D: the two ends; periodic: none
        let x: Vec<[f64; 1]> = [0.3, 0.1, 0.9, 0.5].iter().map(|&v| [v]).collect();
        assert_eq!(
            &*ParticleSet::new(x, None).unwrap().boundary_layer().unwrap(),
            &[1, 2]
        );
        let per = ParticleSet::new(
            g.iter().map(|p| [p[0] / 10.0, p[1] / 10.0]).collect(),
            Some(Domain::periodic([0.0; 2], [1.0; 2]).unwrap()),
        )
        .unwrap();
        assert!(per.boundary_layer().unwrap().is_empty());
    }
}
