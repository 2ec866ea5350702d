//! The closed cells as polygons, for drawing: every cell's boundary as
//! [`crate::geometry::voronoi::free_surface`] integrates it for `V_a`, walked again from the
//! current triangulation, with the disk arcs as chords (the rule and its area bound:
//! module `free_surface::outline`, restated on [`VoronoiGeometry::cell_polygons`]).

use rayon::prelude::*;

use super::{canonical_start, fan_edge, local_walls, ring_of, VoronoiGeometry, CHUNK};
use crate::geometry::delaunay::kinetic::GHOST;
use crate::geometry::voronoi::free_surface::{closed_cell, CellScratch, FanEdge, Outline};
use crate::{Error, Result};

/// Default largest angle per chord of a disk arc in [`VoronoiGeometry::cell_polygons`]:
/// 10°.
pub const DEFAULT_CHORD_ANGLE: f64 = std::f64::consts::PI / 18.0;

/// The polygons of the closed cells, one per particle, in CSR layout: the cell of particle
/// `a` is `vertices[ptr[a]..ptr[a + 1]]`, counter-clockwise, in absolute coordinates.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CellPolygons {
    /// Row pointer, `n + 1` entries.
    pub ptr: Vec<usize>,
    /// The vertices of all cells.
    pub vertices: Vec<[f64; 2]>,
}

impl CellPolygons {
    /// Number of cells.
    #[must_use]
    pub fn len(&self) -> usize {
        self.ptr.len().saturating_sub(1)
    }

    /// Whether there are no cells.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The polygon of particle `a`.
    #[must_use]
    pub fn polygon(&self, a: usize) -> &[[f64; 2]] {
        &self.vertices[self.ptr[a]..self.ptr[a + 1]]
    }
}

/// Per work item.
#[derive(Debug)]
struct Work {
    cell: CellScratch,
    ring: Vec<u32>,
    fan: Vec<FanEdge>,
    w: Vec<[f64; 2]>,
    outline: Outline,
    counts: Vec<usize>,
    vertices: Vec<[f64; 2]>,
    failed: Option<usize>,
}

impl VoronoiGeometry {
    /// The closed cells of the last [`VoronoiGeometry::update`] as polygons: for every
    /// particle, the boundary of the cell whose area is [`VoronoiGeometry::areas`]`[a]`,
    /// from the same triangulation, fan and closure (disk, walls, periodic images), its
    /// face and wall pieces exact and each disk arc split into `n = ⌈ψ/θ⌉` equal chords,
    /// `θ = max_angle` (radians; [`DEFAULT_CHORD_ANGLE`] is 10°).
    ///
    /// The polygon is convex and counter-clockwise and holds its particle. It misses the
    /// circular segments under the chords, so its area is `V_a` less
    /// `½R²Σ_arcs(ψ − n sin(ψ/n)) ≤ πR²θ²/6` (`R = η h_a`; 0.016 R² at 10°), and `V_a` to
    /// round-off for a cell with no arc. In the periodic closure each cell is drawn around
    /// its particle's position in the period and may reach outside the period rectangle
    /// (its images are not repeated).
    ///
    /// # Errors
    /// [`Error::InvalidInput`] before the first update, or for `max_angle` not in
    /// `(0, π/2]` (at most a quarter turn per chord, so that a chord never cuts the
    /// particle off).
    pub fn cell_polygons(&self, max_angle: f64) -> Result<CellPolygons> {
        self.check_ready()?;
        if !(max_angle > 0.0 && max_angle <= std::f64::consts::FRAC_PI_2) {
            return Err(Error::InvalidInput(format!(
                "max_angle (the largest angle per chord of a disk arc, in radians) must be in \
                 (0, pi/2], got {max_angle}"
            )));
        }
        let Some(kin) = self.kin.as_ref() else {
            return Err(Error::InvalidInput("no triangulation".into()));
        };
        let (tris, pts) = (kin.slots(), kin.points());
        let periodic = matches!(self.boundary, super::Boundary::Periodic(_));
        let walls = match self.boundary {
            super::Boundary::Walls(r) => Some(r),
            _ => None,
        };
        let im = &self.images;
        let origin = |v: u32| -> usize {
            if periodic {
                im.origin[v as usize] as usize
            } else {
                v as usize
            }
        };
        let n = self.n;
        let work: Vec<Work> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut w = Work {
                    cell: CellScratch::default(),
                    ring: Vec::new(),
                    fan: Vec::new(),
                    w: Vec::new(),
                    outline: Outline::new(max_angle),
                    counts: Vec::new(),
                    vertices: Vec::new(),
                    failed: None,
                };
                for a in c * CHUNK..((c + 1) * CHUNK).min(n) {
                    let v = self.vertex[a];
                    let pa = pts[v as usize];
                    let ok = ring_of(tris, v, self.vslot[v as usize], &mut w.ring)
                        && !(periodic && w.ring.contains(&GHOST));
                    if !ok {
                        w.failed.get_or_insert(a);
                        w.counts.push(0);
                        continue;
                    }
                    canonical_start(&mut w.ring, origin);
                    w.fan.clear();
                    for (i, &b) in w.ring.iter().enumerate() {
                        if b != GHOST {
                            w.fan
                                .push(fan_edge(&w.ring, i, pts, pa, self.r2[origin(b)]));
                        }
                    }
                    let k = w.fan.len();
                    w.w.resize(2 * k, [0.0; 2]);
                    let (w_out, w_in) = w.w.split_at_mut(k);
                    match closed_cell(
                        &w.fan,
                        self.r2[a],
                        local_walls(walls, pa),
                        &mut w.cell,
                        w_out,
                        w_in,
                        Some(&mut w.outline),
                    ) {
                        Ok(g) => {
                            // the same inputs as the update's: the same area, bit for bit
                            debug_assert_eq!(g.area.to_bits(), self.areas[a].to_bits());
                            // to absolute coordinates, where the rounding may make two
                            // close vertices equal
                            let start = w.vertices.len();
                            for q in &w.outline.vertices {
                                let p = [pa[0] + q[0], pa[1] + q[1]];
                                if w.vertices.len() == start
                                    || w.vertices[w.vertices.len() - 1] != p
                                {
                                    w.vertices.push(p);
                                }
                            }
                            while w.vertices.len() > start + 1
                                && w.vertices[start] == w.vertices[w.vertices.len() - 1]
                            {
                                w.vertices.pop();
                            }
                            w.counts.push(w.vertices.len() - start);
                        }
                        Err(_) => {
                            w.failed.get_or_insert(a);
                            w.counts.push(0);
                        }
                    }
                }
                w
            })
            .collect();
        if let Some(a) = work.iter().find_map(|w| w.failed) {
            return Err(Error::InvalidInput(format!(
                "the cell of particle {a} could not be closed"
            )));
        }
        let mut out = CellPolygons {
            ptr: Vec::with_capacity(n + 1),
            vertices: Vec::with_capacity(work.iter().map(|w| w.vertices.len()).sum()),
        };
        out.ptr.push(0);
        for w in work {
            for c in w.counts {
                out.ptr.push(out.ptr[out.ptr.len() - 1] + c);
            }
            out.vertices.extend_from_slice(&w.vertices);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests;
