//! PyO3 binding of the powderdamp engine: the private module `powderdamp._core`.
//!
//! Numpy arrays in and out; configuration as plain dicts (validated again by the engine, whose
//! errors name the parameter); engine errors map to `ParameterError` (a `ValueError`) and
//! `SimulationError` (a `RuntimeError`). `System.run` releases the GIL.

mod convert;

use convert::{config_from_py, particles_from_py, record_to_dict};
use numpy::{PyArray1, PyArray2};
use powderdamp_engine::contact::jkr;
use powderdamp_engine::{EngineError, Probe, Record};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

create_exception!(_core, ParameterError, PyValueError, "A parameter is out of its allowed range.");
create_exception!(_core, SimulationError, PyRuntimeError, "The simulation could not go on.");

pub(crate) fn to_py_err(e: EngineError) -> PyErr {
    match e {
        EngineError::InvalidParameter { .. } => ParameterError::new_err(e.to_string()),
        EngineError::NonFinite { .. } => SimulationError::new_err(e.to_string()),
    }
}

/// A particle system: particles, rigid groups, contact model and clock.
#[pyclass(module = "powderdamp._core")]
struct System {
    inner: powderdamp_engine::System,
}

#[pymethods]
impl System {
    #[new]
    #[pyo3(signature = (positions, radii, velocities, omegas, material_index, group_index, materials, groups, domain, model, dt, gravity, skin=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        positions: &Bound<'_, PyAny>,
        radii: &Bound<'_, PyAny>,
        velocities: &Bound<'_, PyAny>,
        omegas: &Bound<'_, PyAny>,
        material_index: &Bound<'_, PyAny>,
        group_index: &Bound<'_, PyAny>,
        materials: &Bound<'_, PyAny>,
        groups: &Bound<'_, PyAny>,
        domain: &Bound<'_, PyAny>,
        model: &Bound<'_, PyAny>,
        dt: f64,
        gravity: [f64; 3],
        skin: Option<f64>,
    ) -> PyResult<Self> {
        let config = config_from_py(materials, groups, domain, model, dt, gravity, skin)?;
        let input = particles_from_py(positions, radii, velocities, omegas, material_index, group_index)?;
        let inner = powderdamp_engine::System::new(config, input).map_err(to_py_err)?;
        Ok(System { inner })
    }

    /// The whole state as bytes (a checkpoint, engine module `checkpoint`).
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.inner.to_bytes())
    }

    /// A system from `to_bytes`; damaged or foreign bytes raise `ParameterError`.
    #[staticmethod]
    fn from_bytes(bytes: &[u8]) -> PyResult<Self> {
        Ok(System { inner: powderdamp_engine::System::from_bytes(bytes).map_err(to_py_err)? })
    }

    /// Run on `threads` threads from now on (`None`: one per core). Results are bit-identical
    /// for any thread count.
    #[pyo3(signature = (threads=None))]
    fn set_threads(&mut self, threads: Option<usize>) -> PyResult<()> {
        if threads == Some(0) {
            return Err(ParameterError::new_err("`threads` must be >= 1, got 0"));
        }
        self.inner.threads = threads;
        Ok(())
    }

    /// Threads a run uses (a system of fewer than 256 particles and pairs runs on one).
    #[getter]
    fn threads(&self) -> usize {
        self.inner.run_threads()
    }

    /// Switch the per-phase and per-thread timing on (zeroed) or off.
    fn set_timing(&mut self, on: bool) {
        self.inner.set_timing(on);
    }

    /// Seconds per phase since timing was switched on (`None` when off).
    fn phase_times<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(t) = self.inner.timing else { return Ok(None) };
        let d = PyDict::new(py);
        for (name, s) in powderdamp_engine::timing::PHASE_NAMES.iter().zip(t.seconds) {
            d.set_item(*name, s)?;
        }
        Ok(Some(d))
    }

    /// Seconds each thread worked in each parallel phase since timing was switched on
    /// (`pair_forces`, `accumulation`: one entry per thread of the runs since; `None` when off).
    fn thread_times<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(times) = self.inner.thread_seconds() else { return Ok(None) };
        let d = PyDict::new(py);
        for (phase, s) in powderdamp_engine::timing::PARALLEL_PHASES.iter().zip(times) {
            d.set_item(powderdamp_engine::timing::PHASE_NAMES[*phase as usize], s)?;
        }
        Ok(Some(d))
    }

    /// Run `n_steps` steps, recording a row after every `record_every`; returns a dict of
    /// numpy arrays. `probes` lists pairs (i, j) whose contact history is recorded.
    #[pyo3(signature = (n_steps, record_every, probes=Vec::new()))]
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        n_steps: u64,
        record_every: u64,
        probes: Vec<(usize, usize)>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let probes: Vec<Probe> = probes.into_iter().map(|(i, j)| Probe { i, j }).collect();
        let mut rec = Record::default();
        let inner = &mut self.inner;
        let result = py.allow_threads(|| inner.run(n_steps, record_every, &probes, &mut rec));
        result.map_err(to_py_err)?;
        record_to_dict(py, &rec, self.inner.groups.len(), probes.len())
    }

    /// One row of instantaneous observables for the current state (no step taken; the state,
    /// including the open recording bin, is not touched).
    #[pyo3(signature = (probes=Vec::new()))]
    fn sample<'py>(&self, py: Python<'py>, probes: Vec<(usize, usize)>) -> PyResult<Bound<'py, PyDict>> {
        let probes: Vec<Probe> = probes.into_iter().map(|(i, j)| Probe { i, j }).collect();
        self.inner.check_probes(&probes).map_err(to_py_err)?;
        let mut rec = Record::default();
        self.inner.sample_row(&probes, &mut rec);
        record_to_dict(py, &rec, self.inner.groups.len(), probes.len())
    }

    #[getter]
    fn time(&self) -> f64 {
        self.inner.time
    }
    #[getter]
    fn steps(&self) -> u64 {
        self.inner.steps
    }
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.config.dt
    }
    #[getter]
    fn n_particles(&self) -> usize {
        self.inner.particles.len()
    }
    /// Candidate pairs in the neighbour list.
    #[getter]
    fn n_pairs(&self) -> usize {
        self.inner.pairs.len()
    }
    #[getter]
    fn neighbour_builds(&self) -> u64 {
        self.inner.search.builds
    }
    /// Re-sorts of the particles' storage order since this system was made or restored.
    #[getter]
    fn reorders(&self) -> u64 {
        self.inner.reorders()
    }
    /// The largest contact overlap since the last call, as a fraction of the smaller radius,
    /// with its pair (input indices) and step: `(ratio, i, j, step)`; then forget it.
    fn take_worst_overlap(&mut self) -> (f64, usize, usize, u64) {
        self.inner.take_worst_overlap()
    }
    /// Largest gap at which any pair interacts, m.
    #[getter]
    fn reach(&self) -> f64 {
        self.inner.reach()
    }
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        convert::vec3s(py, &self.inner.in_input_order(&self.inner.particles.position))
    }
    fn velocities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        convert::vec3s(py, &self.inner.in_input_order(&self.inner.particles.velocity))
    }
    fn omegas<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        convert::vec3s(py, &self.inner.in_input_order(&self.inner.particles.omega))
    }
    fn radii<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.in_input_order(&self.inner.particles.radius))
    }
    fn masses<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.in_input_order(&self.inner.particles.mass))
    }
    /// Total force on each particle at the current step, N.
    fn forces<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let f: Vec<[f64; 3]> = (0..self.inner.particles.len()).map(|i| self.inner.forces.total(i)).collect();
        let f = self.inner.in_input_order(&f);
        convert::vec3s(py, &f)
    }
    /// The contacts now: particle indices `i`, `j` (input order, i < j, int64), normal force
    /// (positive repulsive, N) and magnitude of the tangential force (N) of each.
    fn contacts<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)
    {
        let s = &self.inner;
        let (mut i, mut j, mut p, mut t) = (vec![], vec![], vec![], vec![]);
        for (k, key) in s.pairs.keys.iter().enumerate() {
            let r = &s.forces.results[k];
            if r.in_contact && !r.idle {
                let (a, b) = (s.input_index(key[0] as usize) as i64, s.input_index(key[1] as usize) as i64);
                i.push(a.min(b));
                j.push(a.max(b));
                p.push(r.p[0] + r.p[1]);
                t.push((r.tangential[0].powi(2) + r.tangential[1].powi(2) + r.tangential[2].powi(2)).sqrt());
            }
        }
        (PyArray1::from_vec(py, i), PyArray1::from_vec(py, j), PyArray1::from_vec(py, p), PyArray1::from_vec(py, t))
    }
    /// Tangential torque on each particle at the current step, N m.
    fn torques<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        convert::vec3s(py, &self.inner.in_input_order(&self.inner.forces.torque))
    }
    /// The energy ledger now (J): cumulative accounts and the residual.
    fn ledger<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        convert::ledger_to_dict(py, &self.inner.ledger)
    }
    /// Constants of the pair (i, j): R*, m*, E*, G*, Γa, Γr, μ, Pc and α_f of both branches.
    fn pair_constants<'py>(&self, py: Python<'py>, i: usize, j: usize) -> PyResult<Bound<'py, PyDict>> {
        let n = self.inner.particles.len();
        if i >= n || j >= n {
            return Err(ParameterError::new_err(format!("pair ({i}, {j}) out of range for {n} particles")));
        }
        convert::constants_to_dict(py, &self.inner.pair_constants(i, j))
    }
}

/// Pull-off force `3πΓR*`, N.
#[pyfunction]
fn pull_off_force(gamma: f64, r_star: f64) -> f64 {
    jkr::pull_off_force(gamma, r_star)
}

/// Largest tensile approach `α_f = (3Pc²/(16R*E*²))^(1/3)`, m.
#[pyfunction]
fn alpha_f(pc: f64, r_star: f64, e_star: f64) -> f64 {
    jkr::alpha_f(pc, r_star, e_star)
}

/// Contact radius on the stable JKR branch at approach α (None below −α_f), m.
#[pyfunction]
fn jkr_contact_radius(alpha: f64, r_star: f64, e_star: f64, gamma: f64) -> Option<f64> {
    jkr::stable_radius(alpha, r_star, e_star, 2.0 * gamma, f64::NAN)
}

/// Force on the stable JKR branch at approach α (None below −α_f), N, positive repulsive.
#[pyfunction]
fn jkr_force(alpha: f64, r_star: f64, e_star: f64, gamma: f64) -> Option<f64> {
    let w = 2.0 * gamma;
    jkr::stable_radius(alpha, r_star, e_star, w, f64::NAN).map(|a| jkr::force_of_radius(a, r_star, e_star, w))
}

/// Duration of a head-on Hertz impact at normal speed v, s.
#[pyfunction]
fn hertz_contact_time(v: f64, m_star: f64, r_star: f64, e_star: f64) -> f64 {
    powderdamp_engine::contact::hertz_mindlin::contact_time(v, m_star, r_star, e_star)
}

/// Largest approach of a head-on Hertz impact at normal speed v, m.
#[pyfunction]
fn hertz_max_approach(v: f64, m_star: f64, r_star: f64, e_star: f64) -> f64 {
    powderdamp_engine::contact::hertz_mindlin::max_approach(v, m_star, r_star, e_star)
}

/// Rayleigh time of a sphere, s.
#[pyfunction]
fn rayleigh_time(radius: f64, density: f64, shear: f64, poisson: f64) -> f64 {
    powderdamp_engine::timestep::rayleigh_time(radius, density, shear, poisson)
}

/// The engine's default material (the paper's Table 1), as a dict of SI values.
#[pyfunction]
fn default_material<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    convert::material_to_dict(py, &powderdamp_engine::Material::default())
}

/// The engine's default contact model, as a dict.
#[pyfunction]
fn default_model<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    convert::model_to_dict(py, &powderdamp_engine::ContactModel::default())
}

/// The names of each choice slot of the contact model (`{slot: [names]}`), as the engine
/// spells them.
#[pyfunction]
fn model_choices<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    convert::model_choices(py)
}

/// Names of the dissipation mechanisms of the ledger (`dissipated_<name>` in ledgers and records).
#[pyfunction]
fn loss_mechanisms() -> Vec<&'static str> {
    powderdamp_engine::ledger::LOSS_MECHANISMS.to_vec()
}

/// Which copy of the step's hot loops this machine runs: `"x86-64-v3"` (AVX2, FMA, BMI) or
/// `"baseline"` (`POWDERDAMP_BASELINE=1` forces it); both give the same bits.
#[pyfunction]
fn step_code() -> &'static str {
    powderdamp_engine::isa::name()
}

/// The work `threads` threads at once do against one alone, each running a loop of
/// multiply-adds for about `seconds` s: near `threads` where the processors are cores of their
/// own, near 1 where they share one core's arithmetic units (`powderdamp_engine::capacity`).
/// Measures the machine, not the engine; the GIL is released meanwhile.
#[pyfunction]
#[pyo3(signature = (threads, seconds = 0.1))]
fn processor_capacity(py: Python<'_>, threads: i64, seconds: f64) -> PyResult<f64> {
    let most = powderdamp_engine::capacity::MAX_THREADS;
    let threads = match usize::try_from(threads) {
        Ok(t) if (1..=most).contains(&t) => t,
        _ => return Err(ParameterError::new_err(format!("`threads` must be in 1..={most}, got {threads}"))),
    };
    if !(seconds.is_finite() && (1e-3..=60.0).contains(&seconds)) {
        return Err(ParameterError::new_err(format!("`seconds` must be in [0.001, 60] s, got {seconds}")));
    }
    Ok(py.allow_threads(|| powderdamp_engine::capacity::work_over_one(threads, seconds)))
}

/// The time a cache line takes from one thread to another and back, s: the median over the
/// batches (seven, of up to `trips` round trips each, cut at about 20 ms) that completed one
/// (`powderdamp_engine::capacity::round_trip`); None when none did. About 0.1 µs between
/// neighbouring cores; several times that between processors far apart, which slows every
/// step on two threads. Measures the machine, not the engine; the GIL is released meanwhile.
#[pyfunction]
#[pyo3(signature = (trips = 20_000))]
fn processor_round_trip(py: Python<'_>, trips: i64) -> PyResult<Option<f64>> {
    const MOST: u64 = 10_000_000;
    let trips = match u64::try_from(trips) {
        Ok(t) if (1..=MOST).contains(&t) => t,
        _ => return Err(ParameterError::new_err(format!("`trips` must be in 1..={MOST}, got {trips}"))),
    };
    Ok(py.allow_threads(|| powderdamp_engine::capacity::round_trip(trips)))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<System>()?;
    m.add_function(wrap_pyfunction!(pull_off_force, m)?)?;
    m.add_function(wrap_pyfunction!(alpha_f, m)?)?;
    m.add_function(wrap_pyfunction!(jkr_contact_radius, m)?)?;
    m.add_function(wrap_pyfunction!(jkr_force, m)?)?;
    m.add_function(wrap_pyfunction!(rayleigh_time, m)?)?;
    m.add_function(wrap_pyfunction!(hertz_contact_time, m)?)?;
    m.add_function(wrap_pyfunction!(hertz_max_approach, m)?)?;
    m.add_function(wrap_pyfunction!(default_material, m)?)?;
    m.add_function(wrap_pyfunction!(default_model, m)?)?;
    m.add_function(wrap_pyfunction!(model_choices, m)?)?;
    m.add_function(wrap_pyfunction!(loss_mechanisms, m)?)?;
    m.add_function(wrap_pyfunction!(step_code, m)?)?;
    m.add_function(wrap_pyfunction!(processor_capacity, m)?)?;
    m.add_function(wrap_pyfunction!(processor_round_trip, m)?)?;
    m.add("DEFAULT_SKIN", powderdamp_engine::DEFAULT_SKIN)?;
    m.add("ParameterError", m.py().get_type::<ParameterError>())?;
    m.add("SimulationError", m.py().get_type::<SimulationError>())?;
    Ok(())
}
