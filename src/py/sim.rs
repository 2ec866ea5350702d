//! Bindings of the particle simulation (`partdiff.sim`): a `Simulation2D` object that
//! advances blocks of steps with the GIL released, and hands monitors, state and
//! checkpoints to the Python driver.

use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use super::convert::{as_points, as_slice};
use crate::geometry::moving::DEFAULT_CHORD_ANGLE;
use crate::kernels::Kernel;
use crate::particles::Domain;
use crate::sim::voronoi::cell_polygons as voronoi_cell_polygons;
use crate::sim::{
    lattice_volume, Checkpoint, DensityForm, FrontProbe, Params, SchemeName, SimError, Simulation,
    ViscousOperator, VoronoiViscous,
};

pyo3::create_exception!(
    partdiff,
    SimulationError,
    PyRuntimeError,
    "A simulation blew up; args are (message, step, particle, t)."
);

fn sim_err(e: SimError) -> PyErr {
    match e {
        SimError::Input(e) => e.into(),
        SimError::BlowUp {
            step, t, particle, ..
        } => SimulationError::new_err((e.to_string(), step, particle, t)),
    }
}

fn points2(v: Vec<[f64; 2]>, py: Python<'_>) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let n = v.len();
    v.into_flattened().into_pyarray(py).reshape([n, 2])
}

fn read2(d: &Bound<'_, PyDict>, key: &str) -> PyResult<Vec<[f64; 2]>> {
    let a: PyReadonlyArray2<'_, f64> = get(d, key)?.extract()?;
    Ok(as_points::<2>(&a)?.to_vec())
}

fn read1(d: &Bound<'_, PyDict>, key: &str) -> PyResult<Vec<f64>> {
    let a: PyReadonlyArray1<'_, f64> = get(d, key)?.extract()?;
    Ok(as_slice(&a)?.to_vec())
}

fn get<'py>(d: &Bound<'py, PyDict>, key: &str) -> PyResult<Bound<'py, PyAny>> {
    d.get_item(key)?
        .ok_or_else(|| PyValueError::new_err(format!("checkpoint has no {key:?}")))
}

/// A 2D particle simulation (fluid and fixed wall particles in one set).
#[pyclass(name = "Simulation2D", module = "partdiff._core")]
pub struct PySimulation {
    inner: Simulation<2>,
    /// A private thread pool when `workers` was given (rayon's global pool otherwise).
    pool: Option<rayon::ThreadPool>,
}

impl PySimulation {
    fn on_pool<T: Send>(pool: Option<&rayon::ThreadPool>, f: impl FnOnce() -> T + Send) -> T {
        match pool {
            Some(p) => p.install(f),
            None => f(),
        }
    }
}

#[pymethods]
impl PySimulation {
    /// Build the simulation and evaluate the initial accelerations.
    #[new]
    #[pyo3(signature = (
        x, v, m, fluid, lo, hi, periodic, *, spacing, h, kernel, skin, rho0, c0, gamma,
        background, clamp, nu, alpha, viscous_operator, body, cfl, visc_cfl, force_cfl,
        dt, min_distance, front, scheme, workers = None, density = "summation", delta = 0.1,
        rho = None, transport = None, eta = 1.0
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        x: PyReadonlyArray2<'_, f64>,
        v: PyReadonlyArray2<'_, f64>,
        m: PyReadonlyArray1<'_, f64>,
        fluid: PyReadonlyArray1<'_, bool>,
        lo: [f64; 2],
        hi: [f64; 2],
        periodic: [bool; 2],
        spacing: f64,
        h: f64,
        kernel: &str,
        skin: f64,
        rho0: f64,
        c0: f64,
        gamma: i32,
        background: f64,
        clamp: bool,
        nu: f64,
        alpha: f64,
        viscous_operator: &str,
        body: [f64; 2],
        cfl: f64,
        visc_cfl: f64,
        force_cfl: f64,
        dt: Option<f64>,
        min_distance: f64,
        front: Option<(f64, f64, f64)>,
        scheme: &str,
        workers: Option<usize>,
        density: &str,
        delta: f64,
        rho: Option<PyReadonlyArray1<'_, f64>>,
        transport: Option<f64>,
        eta: f64,
    ) -> PyResult<Self> {
        let rho = rho.map(|r| as_slice(&r).map(<[f64]>::to_vec)).transpose()?;
        let x = as_points::<2>(&x)?.to_vec();
        let v = as_points::<2>(&v)?.to_vec();
        let m = as_slice(&m)?.to_vec();
        let fluid = fluid
            .as_slice()
            .map_err(|_| PyValueError::new_err("fluid must be a contiguous bool array"))?
            .to_vec();
        let mut p = Params::new(spacing);
        p.h = h;
        p.kernel = Kernel::from_name(kernel)?;
        p.skin = skin;
        p.rho0 = rho0;
        p.c0 = c0;
        p.gamma = gamma;
        p.background = background;
        p.clamp = clamp;
        p.nu = nu;
        p.alpha = alpha;
        p.scheme = SchemeName::from_name(scheme)?;
        if p.scheme == SchemeName::Voronoi {
            p.voronoi_viscous = VoronoiViscous::from_name(viscous_operator)?;
        } else {
            p.viscous = ViscousOperator::from_name(viscous_operator)?;
        }
        p.eta = eta;
        p.body = body;
        p.time_step.acoustic = cfl;
        p.time_step.viscous = visc_cfl;
        p.time_step.force = force_cfl;
        p.time_step.fixed = dt;
        p.min_distance = min_distance;
        p.front = front.map(|(wall_x, floor_y, band)| FrontProbe {
            wall_x,
            floor_y,
            band,
        });
        p.density = DensityForm::from_name(density, delta)?;
        p.transport = transport;
        let dom = Domain::new(lo, hi, periodic)?;
        let pool = match workers {
            Some(0) => return Err(PyValueError::new_err("workers must be >= 1")),
            Some(n) => Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()
                    .map_err(|e| PyRuntimeError::new_err(format!("thread pool: {e}")))?,
            ),
            None => None,
        };
        let inner = py
            .detach(|| {
                Self::on_pool(pool.as_ref(), || {
                    Simulation::with_density(x, v, m, fluid, Some(dom), p, rho)
                })
            })
            .map_err(sim_err)?;
        Ok(Self { inner, pool })
    }

    /// Take up to `max_steps` steps, stopping once `t >= t_end`; returns the number taken.
    fn advance(&mut self, py: Python<'_>, max_steps: u64, t_end: f64) -> PyResult<u64> {
        let Self { inner, pool } = self;
        py.detach(|| Self::on_pool(pool.as_ref(), || inner.advance(max_steps, t_end)))
            .map_err(sim_err)
    }

    /// The monitors of the current state (docs/definitions.md §10 names).
    fn monitors<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = py.detach(|| Self::on_pool(self.pool.as_ref(), || self.inner.monitors()));
        let d = PyDict::new(py);
        d.set_item("t", m.t)?;
        d.set_item("step", m.step)?;
        d.set_item("dt", m.dt)?;
        d.set_item("kinetic", m.kinetic)?;
        d.set_item("potential", m.potential)?;
        d.set_item("internal", m.internal)?;
        d.set_item("momentum_x", m.momentum[0])?;
        d.set_item("momentum_y", m.momentum[1])?;
        d.set_item("max_speed", m.max_speed)?;
        if let (Some(f), Some(c)) = (m.front_x, m.column_h) {
            d.set_item("front_x", f)?;
            d.set_item("column_h", c)?;
        }
        Ok(d)
    }

    /// Copies of the particle arrays: x, v, acc, p, rho, vol, m, fluid.
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let st = self.inner.state();
        let d = PyDict::new(py);
        d.set_item("x", points2(self.inner.positions().to_vec(), py)?)?;
        d.set_item("v", points2(st.v.clone(), py)?)?;
        d.set_item("acc", points2(st.acc.clone(), py)?)?;
        d.set_item("p", st.p.clone().into_pyarray(py))?;
        d.set_item("rho", st.rho.clone().into_pyarray(py))?;
        d.set_item("vol", st.vol.clone().into_pyarray(py))?;
        d.set_item("m", st.m.clone().into_pyarray(py))?;
        d.set_item("fluid", PyArray1::from_slice(py, &st.fluid))?;
        Ok(d)
    }

    /// Everything needed to continue bit for bit (arrays and scalars).
    fn checkpoint<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let ck = self.inner.checkpoint();
        let d = PyDict::new(py);
        d.set_item("t", ck.t)?;
        d.set_item("step", ck.step)?;
        d.set_item("dt", ck.dt)?;
        d.set_item("dt0", ck.dt0)?;
        d.set_item("verlet_builds", ck.verlet_builds)?;
        d.set_item("x", points2(ck.x, py)?)?;
        d.set_item("v", points2(ck.v, py)?)?;
        d.set_item("acc", points2(ck.acc, py)?)?;
        d.set_item("v_visc", points2(ck.v_visc, py)?)?;
        d.set_item("verlet_reference", points2(ck.verlet_reference, py)?)?;
        d.set_item("rho", ck.rho.into_pyarray(py))?;
        d.set_item("p", ck.p.into_pyarray(py))?;
        d.set_item("vol", ck.vol.into_pyarray(py))?;
        d.set_item("drho", ck.drho.into_pyarray(py))?;
        Ok(d)
    }

    /// Continue from a dict made by `checkpoint` (same particles and parameters).
    fn restore(&mut self, ck: &Bound<'_, PyDict>) -> PyResult<()> {
        let c = Checkpoint {
            t: get(ck, "t")?.extract()?,
            step: get(ck, "step")?.extract()?,
            dt: get(ck, "dt")?.extract()?,
            dt0: get(ck, "dt0")?.extract()?,
            verlet_builds: get(ck, "verlet_builds")?.extract()?,
            x: read2(ck, "x")?,
            v: read2(ck, "v")?,
            acc: read2(ck, "acc")?,
            v_visc: read2(ck, "v_visc")?,
            verlet_reference: read2(ck, "verlet_reference")?,
            rho: read1(ck, "rho")?,
            p: read1(ck, "p")?,
            vol: read1(ck, "vol")?,
            drho: read1(ck, "drho")?,
        };
        self.inner.restore(&c).map_err(sim_err)
    }

    /// Time.
    #[getter]
    fn t(&self) -> f64 {
        self.inner.t()
    }

    /// Steps taken.
    #[getter]
    fn steps(&self) -> u64 {
        self.inner.steps()
    }

    /// The last step size.
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.dt()
    }

    /// The first step size.
    #[getter]
    fn dt0(&self) -> f64 {
        self.inner.dt0()
    }

    /// The step the next step will take.
    fn next_dt(&self) -> f64 {
        self.inner.next_dt()
    }

    /// Number of particles.
    #[getter]
    fn n(&self) -> usize {
        self.inner.state().len()
    }

    /// Number of wall particles.
    #[getter]
    fn n_walls(&self) -> usize {
        self.inner.n_walls()
    }

    /// How many times the neighbour lists were built.
    #[getter]
    fn neighbour_builds(&self) -> usize {
        self.inner.neighbour_builds()
    }

    /// Fluid particles whose viscous operator fell back to the scheme's default at the
    /// last force evaluation (the Voronoi scheme's SME rows without a usable solution).
    #[getter]
    fn viscous_fallbacks(&self) -> usize {
        self.inner.viscous_fallbacks()
    }

    /// The scheme's name.
    #[getter]
    fn scheme(&self) -> &'static str {
        self.inner.scheme_name()
    }
}

/// Volume of a particle in an infinite square lattice of spacing `dx` (2D).
#[pyfunction]
fn sim_lattice_volume(kernel: &str, h: f64, dx: f64) -> PyResult<f64> {
    Ok(lattice_volume::<2>(Kernel::from_name(kernel)?, h, dx)?)
}

/// The closed cells the Voronoi scheme uses for the particles at `points` in the domain
/// `lo`, `hi`, `periodic`, as polygons `(indptr (N + 1,), vertices (K, 2))`, disk arcs as
/// chords of at most `max_angle` radians (`crate::sim::voronoi::cell_polygons`).
#[pyfunction]
#[pyo3(signature = (points, lo, hi, periodic, *, spacing, eta = 1.0, max_angle = DEFAULT_CHORD_ANGLE))]
fn sim_voronoi_cells<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'_, f64>,
    lo: [f64; 2],
    hi: [f64; 2],
    periodic: [bool; 2],
    spacing: f64,
    eta: f64,
    max_angle: f64,
) -> PyResult<super::voronoi::CellsCsr<'py>> {
    let pts = as_points::<2>(&points)?;
    let dom = Domain::new(lo, hi, periodic)?;
    let cells = py.detach(|| voronoi_cell_polygons(pts, spacing, eta, Some(&dom), max_angle))?;
    let k = cells.vertices.len();
    Ok((
        super::convert::usize_to_numpy(py, cells.ptr),
        PyArray1::from_vec(py, cells.vertices.into_flattened()).reshape([k, 2])?,
    ))
}

/// Register the simulation class, functions and exception.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SimulationError", m.py().get_type::<SimulationError>())?;
    m.add_class::<PySimulation>()?;
    m.add_function(wrap_pyfunction!(sim_lattice_volume, m)?)?;
    m.add_function(wrap_pyfunction!(sim_voronoi_cells, m)?)?;
    Ok(())
}
