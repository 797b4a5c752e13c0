//! powderdamp engine: particle dynamics of adhesive spheres.
//!
//! The model is that of Severson, Keer, Ottino & Snurr, Powder Technology 191 (2009) 143–148:
//! JKR adhesion with separate loading/unloading energy release rates (Γa, Γr), Hamaker
//! attraction before contact and Thornton–Yin adhesive friction, integrated by velocity Verlet
//! for 3D spheres with rotation, periodic boundaries and rigid particle walls.
//!
//! The crate knows no file formats and no Python. Layout:
//! - [`contact`]: the contact laws as pure functions, composed by [`contact::ContactModel`];
//! - [`material`]: material parameters and their mixing into pair constants;
//! - [`particles`], [`groups`], [`domain`]: the state being integrated;
//! - [`neighbours`], [`pairs`]: cell-list search and the per-pair state table;
//! - [`forces`], [`integrator`], [`ledger`], [`observe`]: one time step and what it records;
//! - [`system`]: the owner of all state, with `step` and `run`.
//! - [`capacity`]: how much arithmetic several threads get from the machine against one (for
//!   the benchmark; it measures the machine, not the engine).

pub mod blocks;
pub mod capacity;
pub mod checkpoint;
pub mod chunks;
pub mod contact;
pub mod domain;
pub mod error;
pub mod forces;
pub mod groups;
pub mod integrator;
pub mod isa;
pub mod ledger;
pub mod load_share;
pub mod material;
pub mod neighbours;
pub mod observe;
pub mod order;
pub mod pairs;
pub mod particles;
#[cfg(test)]
mod random;
pub mod reaching;
pub mod recording;
#[cfg(target_arch = "x86_64")]
pub mod simd;
pub mod system;
pub mod team;
pub mod timestep;
pub mod timing;
pub mod vec3;

pub use contact::PairConstants;
pub use contact::{ContactModel, HamakerForm, Hysteresis, Separation};
pub use domain::Domain;
pub use error::EngineError;
pub use groups::{Motion, RigidGroup};
pub use material::Material;
pub use observe::{Probe, Record};
pub use particles::Particles;
pub use system::{System, SystemConfig, DEFAULT_SKIN};
