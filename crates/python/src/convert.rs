//! Conversions between Python objects (numpy arrays, dicts) and engine types.

use crate::ParameterError;
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use powderdamp_engine::contact::thornton_yin::SpringRescale;
use powderdamp_engine::contact::{ContactModel, HamakerForm, Hysteresis, NormalLaw, Separation, TangentialLaw};
use powderdamp_engine::ledger::Ledger;
use powderdamp_engine::system::{ParticleInput, SystemConfig};
use powderdamp_engine::{Domain, Material, Motion, PairConstants, Record};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::str::FromStr;
use strum::VariantNames;

fn err(msg: String) -> PyErr {
    ParameterError::new_err(msg)
}

/// A dict whose keys are checked against the allowed ones.
struct Fields<'py> {
    name: String,
    dict: Bound<'py, PyDict>,
}

impl<'py> Fields<'py> {
    fn new(name: &str, obj: &Bound<'py, PyAny>, allowed: &[&str]) -> PyResult<Self> {
        let dict = obj.downcast::<PyDict>().map_err(|_| err(format!("`{name}` must be a dict")))?.clone();
        for key in dict.keys() {
            let k: String = key.extract()?;
            if !allowed.contains(&k.as_str()) {
                return Err(err(format!("unknown key `{name}.{k}` (allowed: {})", allowed.join(", "))));
            }
        }
        Ok(Fields { name: name.to_string(), dict })
    }
    fn get<T: for<'a> FromPyObject<'a>>(&self, key: &str) -> PyResult<Option<T>> {
        match self.dict.get_item(key)? {
            None => Ok(None),
            Some(v) if v.is_none() => Ok(None),
            Some(v) => v.extract::<T>().map(Some).map_err(|e| err(format!("`{}.{key}`: {e}", self.name))),
        }
    }
    fn f64_or(&self, key: &str, default: f64) -> PyResult<f64> {
        Ok(self.get::<f64>(key)?.unwrap_or(default))
    }
    /// A choice slot: the engine's enum, named as the enum spells its variants (strum).
    fn choice<T: Copy + FromStr + VariantNames>(&self, key: &str, default: T) -> PyResult<T> {
        match self.get::<String>(key)? {
            None => Ok(default),
            Some(s) => T::from_str(&s).map_err(|_| {
                err(format!("`{}.{key}` must be one of {}, got '{s}'", self.name, T::VARIANTS.join(", ")))
            }),
        }
    }
}

fn material_from_py(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Material> {
    let f = Fields::new(name, obj, &["young", "shear", "poisson", "density", "gamma_a", "gamma_r", "friction"])?;
    let d = Material::default();
    Ok(Material {
        young: f.f64_or("young", d.young)?,
        shear: f.f64_or("shear", d.shear)?,
        poisson: f.f64_or("poisson", d.poisson)?,
        density: f.f64_or("density", d.density)?,
        gamma_a: f.f64_or("gamma_a", d.gamma_a)?,
        gamma_r: f.f64_or("gamma_r", d.gamma_r)?,
        friction: f.f64_or("friction", d.friction)?,
    })
}

fn model_from_py(obj: &Bound<'_, PyAny>) -> PyResult<ContactModel> {
    let f = Fields::new(
        "model",
        obj,
        &[
            "normal",
            "hysteresis",
            "separation",
            "hamaker",
            "hamaker_z0",
            "hamaker_range",
            "tangential",
            "spring_rescale",
            "reversal_band",
            "damping_ratio",
        ],
    )?;
    let d = ContactModel::default();
    Ok(ContactModel {
        normal: f.choice("normal", d.normal)?,
        hysteresis: f.choice("hysteresis", d.hysteresis)?,
        separation: f.choice("separation", d.separation)?,
        hamaker: f.choice("hamaker", d.hamaker)?,
        hamaker_z0: f.f64_or("hamaker_z0", d.hamaker_z0)?,
        hamaker_range: f.f64_or("hamaker_range", d.hamaker_range)?,
        tangential: f.choice("tangential", d.tangential)?,
        spring_rescale: f.choice("spring_rescale", d.spring_rescale)?,
        reversal_band: f.f64_or("reversal_band", d.reversal_band)?,
        damping_ratio: f.f64_or("damping_ratio", d.damping_ratio)?,
    })
}

/// The allowed names of each choice slot of the contact model, in the engine's order.
pub fn model_choices<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("normal", NormalLaw::VARIANTS.to_vec())?;
    d.set_item("hysteresis", Hysteresis::VARIANTS.to_vec())?;
    d.set_item("separation", Separation::VARIANTS.to_vec())?;
    d.set_item("hamaker", HamakerForm::VARIANTS.to_vec())?;
    d.set_item("tangential", TangentialLaw::VARIANTS.to_vec())?;
    d.set_item("spring_rescale", SpringRescale::VARIANTS.to_vec())?;
    Ok(d)
}

fn motion_from_py(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Motion> {
    let f = Fields::new(
        name,
        obj,
        &["motion", "velocity", "axis", "amplitude", "frequency", "start", "mass", "stiffness", "rest"],
    )?;
    let kind: String = f.get("motion")?.unwrap_or_else(|| "fixed".to_string());
    let required =
        |key: &str| -> PyResult<f64> { f.get::<f64>(key)?.ok_or_else(|| err(format!("`{name}.{key}` is required"))) };
    match kind.as_str() {
        "fixed" => Ok(Motion::Fixed),
        "constant_velocity" => Ok(Motion::ConstantVelocity {
            velocity: f.get::<[f64; 3]>("velocity")?.ok_or_else(|| err(format!("`{name}.velocity` is required")))?,
        }),
        "sinusoid" => Ok(Motion::Sinusoid {
            axis: f.get::<usize>("axis")?.unwrap_or(1),
            amplitude: required("amplitude")?,
            frequency: required("frequency")?,
            start: f.f64_or("start", 0.0)?,
        }),
        "spring" => Ok(Motion::Spring {
            axis: f.get::<usize>("axis")?.unwrap_or(1),
            mass: required("mass")?,
            stiffness: required("stiffness")?,
            rest: f.f64_or("rest", 0.0)?,
            velocity: f.f64_or("velocity", 0.0)?,
            start: f.f64_or("start", 0.0)?,
        }),
        other => Err(err(format!(
            "`{name}.motion` must be one of fixed, constant_velocity, sinusoid, spring, got '{other}'"
        ))),
    }
}

pub fn config_from_py(
    materials: &Bound<'_, PyAny>,
    groups: &Bound<'_, PyAny>,
    domain: &Bound<'_, PyAny>,
    model: &Bound<'_, PyAny>,
    dt: f64,
    gravity: [f64; 3],
    skin: Option<f64>,
) -> PyResult<SystemConfig> {
    let mats = materials.downcast::<PyList>().map_err(|_| err("`materials` must be a list of dicts".into()))?;
    let materials: Vec<Material> = mats
        .iter()
        .enumerate()
        .map(|(k, m)| material_from_py(&format!("materials[{k}]"), &m))
        .collect::<PyResult<_>>()?;
    let grps = groups.downcast::<PyList>().map_err(|_| err("`groups` must be a list of dicts".into()))?;
    let groups: Vec<Motion> =
        grps.iter().enumerate().map(|(k, g)| motion_from_py(&format!("groups[{k}]"), &g)).collect::<PyResult<_>>()?;
    let f = Fields::new("domain", domain, &["lo", "hi", "periodic"])?;
    let domain = Domain {
        lo: f.get("lo")?.unwrap_or([0.0; 3]),
        hi: f.get("hi")?.unwrap_or([0.0; 3]),
        periodic: f.get("periodic")?.unwrap_or([false; 3]),
    };
    Ok(SystemConfig { materials, model: model_from_py(model)?, domain, dt, gravity, skin, groups })
}

fn vec3_array(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<[f64; 3]>> {
    let a: PyReadonlyArray2<f64> =
        obj.extract().map_err(|_| err(format!("`{name}` must be a float64 array of shape (N, 3)")))?;
    let v = a.as_array();
    if v.ncols() != 3 {
        return Err(err(format!("`{name}` must have shape (N, 3), got {:?}", v.shape())));
    }
    Ok(v.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect())
}

pub fn particles_from_py(
    positions: &Bound<'_, PyAny>,
    radii: &Bound<'_, PyAny>,
    velocities: &Bound<'_, PyAny>,
    omegas: &Bound<'_, PyAny>,
    material_index: &Bound<'_, PyAny>,
    group_index: &Bound<'_, PyAny>,
) -> PyResult<ParticleInput> {
    let radius: PyReadonlyArray1<f64> =
        radii.extract().map_err(|_| err("`radii` must be a float64 array of shape (N,)".into()))?;
    let material: PyReadonlyArray1<i64> =
        material_index.extract().map_err(|_| err("`material_index` must be an int64 array of shape (N,)".into()))?;
    let group: PyReadonlyArray1<i64> =
        group_index.extract().map_err(|_| err("`group_index` must be an int64 array of shape (N,)".into()))?;
    let material: Vec<usize> = material
        .as_array()
        .iter()
        .enumerate()
        .map(
            |(i, &m)| {
                if m < 0 {
                    Err(err(format!("`material_index[{i}]` must be >= 0, got {m}")))
                } else {
                    Ok(m as usize)
                }
            },
        )
        .collect::<PyResult<_>>()?;
    Ok(ParticleInput {
        position: vec3_array("positions", positions)?,
        velocity: vec3_array("velocities", velocities)?,
        omega: vec3_array("omegas", omegas)?,
        radius: radius.as_array().to_vec(),
        material,
        group: group.as_array().iter().map(|&g| if g < 0 { None } else { Some(g as usize) }).collect(),
    })
}

pub fn vec3s<'py>(py: Python<'py>, v: &[[f64; 3]]) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = v.iter().flat_map(|x| x.iter().copied()).collect();
    PyArray1::from_vec(py, flat).reshape([v.len(), 3]).expect("reshape of a (N*3,) array to (N, 3)")
}

fn rows3<'py>(py: Python<'py>, v: &[[f64; 3]], rows: usize, cols: usize) -> Bound<'py, PyArray3<f64>> {
    let flat: Vec<f64> = v.iter().flat_map(|x| x.iter().copied()).collect();
    PyArray1::from_vec(py, flat).reshape([rows, cols, 3]).expect("reshape to (rows, cols, 3)")
}

fn tensors<'py>(py: Python<'py>, v: &[[f64; 9]]) -> Bound<'py, PyArray3<f64>> {
    let flat: Vec<f64> = v.iter().flat_map(|x| x.iter().copied()).collect();
    PyArray1::from_vec(py, flat).reshape([v.len(), 3, 3]).expect("reshape to (rows, 3, 3)")
}

pub fn record_to_dict<'py>(
    py: Python<'py>,
    r: &Record,
    n_groups: usize,
    n_probes: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let rows = r.rows();
    d.set_item("step", PyArray1::from_slice(py, &r.step))?;
    for (k, v) in r.scalar_columns() {
        d.set_item(k, PyArray1::from_slice(py, v))?;
    }
    d.set_item("group_force", rows3(py, &r.group_force, rows, n_groups))?;
    d.set_item("group_torque", rows3(py, &r.group_torque, rows, n_groups))?;
    d.set_item("group_displacement", rows3(py, &r.group_displacement, rows, n_groups))?;
    d.set_item("group_velocity", rows3(py, &r.group_velocity, rows, n_groups))?;
    d.set_item("structure_energy", PyArray1::from_slice(py, &r.structure_energy).reshape([rows, n_groups])?)?;
    d.set_item("virial", tensors(py, &r.virial))?;
    d.set_item("kinetic_tensor", tensors(py, &r.kinetic_tensor))?;
    let probe = |f: &dyn Fn(&powderdamp_engine::observe::ProbeSample) -> f64| -> PyResult<Bound<'py, PyArray2<f64>>> {
        let v: Vec<f64> = r.probes.iter().map(f).collect();
        Ok(PyArray1::from_vec(py, v).reshape([rows, n_probes])?)
    };
    d.set_item("probe_alpha", probe(&|s| s.alpha)?)?;
    d.set_item("probe_normal_force", probe(&|s| s.normal_force)?)?;
    d.set_item("probe_tangential_force", probe(&|s| s.tangential_force)?)?;
    d.set_item("probe_contact_radius", probe(&|s| s.contact_radius)?)?;
    d.set_item("probe_in_contact", probe(&|s| if s.in_contact { 1.0 } else { 0.0 })?)?;
    Ok(d)
}

pub fn ledger_to_dict<'py>(py: Python<'py>, l: &Ledger) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in l.accounts() {
        d.set_item(k, v)?;
    }
    d.set_item("branch_reversals", l.branch_reversals)?;
    Ok(d)
}

pub fn constants_to_dict<'py>(py: Python<'py>, c: &PairConstants) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in [
        ("r_star", c.r_star),
        ("m_star", c.m_star),
        ("e_star", c.e_star),
        ("g_star", c.g_star),
        ("gamma_a", c.gamma_a),
        ("gamma_r", c.gamma_r),
        ("friction", c.friction),
        ("pc_a", c.pc_a),
        ("pc_r", c.pc_r),
        ("alpha_f_a", c.alpha_f_a),
        ("alpha_f_r", c.alpha_f_r),
    ] {
        d.set_item(k, v)?;
    }
    Ok(d)
}

pub fn material_to_dict<'py>(py: Python<'py>, m: &Material) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in [
        ("young", m.young),
        ("shear", m.shear),
        ("poisson", m.poisson),
        ("density", m.density),
        ("gamma_a", m.gamma_a),
        ("gamma_r", m.gamma_r),
        ("friction", m.friction),
    ] {
        d.set_item(k, v)?;
    }
    Ok(d)
}

pub fn model_to_dict<'py>(py: Python<'py>, m: &ContactModel) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("normal", <&str>::from(m.normal))?;
    d.set_item("hysteresis", <&str>::from(m.hysteresis))?;
    d.set_item("separation", <&str>::from(m.separation))?;
    d.set_item("hamaker", <&str>::from(m.hamaker))?;
    d.set_item("hamaker_z0", m.hamaker_z0)?;
    d.set_item("hamaker_range", m.hamaker_range)?;
    d.set_item("tangential", <&str>::from(m.tangential))?;
    d.set_item("spring_rescale", <&str>::from(m.spring_rescale))?;
    d.set_item("reversal_band", m.reversal_band)?;
    d.set_item("damping_ratio", m.damping_ratio)?;
    Ok(d)
}
