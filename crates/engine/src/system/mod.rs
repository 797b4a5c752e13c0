//! The system: sole owner of all state (particles, groups, pair table, forces, ledger, clock),
//! with `step` (state → state) and `run` (N steps, recording every k).
//!
//! Everything that determines the future is in plain fields, so that the state can be saved
//! and restored exactly.

use crate::chunks::{self, Partition, MIN_PARALLEL, PARTICLE_CHUNK};
use crate::contact::ContactModel;
use crate::contact::PairConstants;
use crate::domain::Domain;
use crate::error::{require_finite, require_positive, EngineError};
use crate::forces::{self, ForceInputs, Forces};
use crate::groups::{Motion, RigidGroup};
use crate::integrator::{self, GroupStep};
use crate::ledger::{self, Ledger};
use crate::material::{sphere_inertia, sphere_mass, Material, MaterialTable};
use crate::neighbours::NeighbourSearch;
use crate::observe::{Probe, Record};
use crate::pairs::{PairTable, NEW_PAIR};
use crate::particles::{Particles, FREE};
use crate::recording;
use crate::recording::Bin;
use crate::team;
use crate::timing::{BlockClock, Lap, Phase, PhaseTimes};
use crate::vec3::{self, Vec3};

mod finish;
mod loading;
mod reorder;
mod rows;

pub use reorder::REORDER_SPREAD;

/// Default Verlet skin, as a fraction of the smallest radius (`SystemConfig::skin`). A pair
/// is listed within `R_i + R_j + reach + skin`, and the list is rebuilt when a particle has
/// moved half the skin: a thinner skin lists fewer pairs that every step tests and passes
/// over, and rebuilds more often. On the reference shear cell (walls at 0.1 m/s), 0.03 takes
/// about 4 % of the instructions off a step against 0.1 for three times the rebuilds (one
/// every ~600 steps), and gives the same bits: a pair out of reach and out of contact keeps
/// no state that its laws read again (docs/decisions.md, docs/performance-log.md, "Thirtieth
/// stop"). Flows much faster than ~1 m/s rebuild so often that a larger skin pays.
pub const DEFAULT_SKIN: f64 = 0.03;

/// Everything but the particles.
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, PartialEq)]
pub struct SystemConfig {
    /// Materials, indexed by each particle's material index.
    pub materials: Vec<Material>,
    pub model: ContactModel,
    pub domain: Domain,
    /// Time step, s (the paper's: 2e-9).
    pub dt: f64,
    /// Gravitational acceleration on free particles, m/s² (default 0: none in the paper).
    pub gravity: Vec3,
    /// Verlet skin, m (default [`DEFAULT_SKIN`] × the smallest radius).
    pub skin: Option<f64>,
    /// Motion law of each rigid group.
    pub groups: Vec<Motion>,
}

impl Default for SystemConfig {
    /// The default material and model in open space, dt = 2 ns, no gravity, no groups.
    fn default() -> Self {
        SystemConfig {
            materials: vec![Material::default()],
            model: ContactModel::default(),
            domain: Domain::open(),
            dt: 2e-9,
            gravity: [0.0; 3],
            skin: None,
            groups: vec![],
        }
    }
}

/// What a placement of the threads' work was made for ([`System::balance`]): threads,
/// particles, pairs, the table's version (neighbour builds, re-sorts) and the shares' version.
type PlacedFor = (usize, usize, usize, (u64, u64), u64);

/// Initial particle data; `group[i]` is a group index or `None` for a free particle.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ParticleInput {
    pub position: Vec<Vec3>,
    pub velocity: Vec<Vec3>,
    pub omega: Vec<Vec3>,
    pub radius: Vec<f64>,
    pub material: Vec<usize>,
    pub group: Vec<Option<usize>>,
}

/// Largest overlap of a pair in the initial positions, as a fraction of the smaller radius
/// (a generated packing stays below 0.1 %, a settled one near 0.01 %).
pub const MAX_INITIAL_OVERLAP: f64 = 0.05;

#[derive(serde::Serialize, serde::Deserialize, Debug, Clone)]
pub struct System {
    pub config: SystemConfig,
    pub particles: Particles,
    pub groups: Vec<RigidGroup>,
    pub pairs: PairTable,
    pub constants: Vec<PairConstants>,
    pub search: NeighbourSearch,
    pub forces: Forces,
    pub ledger: Ledger,
    pub time: f64,
    pub steps: u64,
    /// Time per phase of the steps taken while this is `Some` (benchmarks switch it on).
    #[serde(skip)]
    pub timing: Option<PhaseTimes>,
    /// Threads of `run` (`None`: one per core). Results are bit-identical for any count.
    pub threads: Option<usize>,
    /// The largest contact overlap (fraction of the smaller radius) since the run guards last
    /// looked, its pair (storage indices) and step ([`System::take_worst_overlap`]).
    worst_overlap: (f64, [u32; 2], u64),
    materials: MaterialTable,
    reach: f64,
    prev_forces: Forces,
    v0: Vec<Vec3>,
    w0: Vec<Vec3>,
    step_velocity: Vec<Vec3>,
    /// Storage order: `order[k]` is the input index of the particle stored at `k`; `rank`
    /// is its inverse (module `order`).
    order: Vec<u32>,
    rank: Vec<u32>,
    #[serde(skip)]
    key_scratch: Vec<[u32; 2]>,
    #[serde(skip)]
    state_scratch: Vec<crate::contact::PairState>,
    /// Each pair's index in the table before the last rebuild's rekey, and the constants'
    /// scratch ([`System::carry_constants`]).
    #[serde(skip)]
    carried: (Vec<u32>, Vec<PairConstants>),
    /// Per pair: whether its constants take the contact lanes, made with the constants
    /// ([`System::note_lanes`]; after a restore, at the first step).
    #[serde(skip)]
    lanes_ok: Vec<bool>,
    #[serde(skip)]
    step_sums: Vec<crate::ledger::StepSums>,
    /// Reference position of each group member (storage order; unused for free particles), m.
    member_reference: Vec<Vec3>,
    #[serde(skip)]
    group_steps: Vec<GroupStep>,
    /// The next step's group motion, when its first half is made ahead ([`System::advance`]).
    #[serde(skip)]
    next_group_steps: Vec<GroupStep>,
    /// Whether the first half of the next step has been made (only inside a run: a run never
    /// ends with it made, so a checkpoint never holds it).
    #[serde(skip)]
    drifted: bool,
    #[serde(skip)]
    group_sums: Vec<[Vec3; 2]>,
    /// Each group's `[force, torque]` of the step (scratch of [`System::end_finish`]).
    #[serde(skip)]
    group_totals: Vec<[Vec3; 2]>,
    /// Each thread's particles and pairs (module `chunks`).
    #[serde(skip)]
    partition: Partition,
    /// Each thread's share of the parallel phases, from the times of the last steps
    /// (module `load_share`).
    #[serde(skip)]
    load_shares: crate::load_share::LoadShares,
    /// Squared displacement of each particle since the last neighbour build at the last
    /// drift, m².
    #[serde(skip)]
    moved2: Vec<f64>,
    /// Per chunk of particles: whether one moved far enough at the last drift for a rebuild.
    #[serde(skip)]
    rebuild_flags: Vec<bool>,
    /// Pairs the pair loop may pass over (rebuilt with the neighbour list; after a restore,
    /// none until the next build).
    #[serde(skip)]
    reach_skip: forces::ReachSkip,
    /// The earlier blocks' pairs that reach each block of particles (for the scatter), made
    /// for the table and placement of the step ([`System::balance`]; after a restore, made
    /// again at the first step).
    #[serde(skip)]
    reaching: crate::reaching::Reaching,
    /// Scratch of the pair loop.
    #[serde(skip)]
    pair_work: forces::PairScratch,
    /// The particles' state during a step, and the slot of this step's forces in it (module
    /// `loading`).
    #[serde(skip)]
    blocks: Vec<crate::blocks::Block>,
    /// The scatter's sums, by block of particles, and whether it sums in registers (`None`:
    /// where it pays, module `finish`).
    #[serde(skip)]
    scatter_terms: Vec<finish::BlockTerms>,
    #[serde(skip)]
    scatter_choice: Option<bool>,
    /// The scatter in registers and the scalar one in turns, step by step (tests).
    #[serde(skip)]
    scatter_turns: bool,
    #[serde(skip)]
    slot: usize,
    /// The slot of the blocks' forces known to be all zero ([`crate::blocks::end_of_step`]
    /// clears the step before's where it drifts ahead), which the next step's scatter then
    /// does not clear; none after a fill.
    #[serde(skip)]
    clear_slot: Option<usize>,
    pub(crate) bin: Bin,
    /// Re-sorts of the storage order since construction or restore (module `reorder`).
    #[serde(skip)]
    reorders: u64,
    /// What the placement was made for (threads, particles, pairs, the table's version, the
    /// shares' version), at which step, and whether with the costs of this table's pairs
    /// ([`System::balance`]); `None`: none made.
    #[serde(skip)]
    placed: Option<(PlacedFor, u64, bool)>,
    /// Each thread's work in the two parallel phases while timed ([`System::set_timing`]).
    #[serde(skip)]
    clocks: Option<Box<[BlockClock; 2]>>,
}

fn check_vec(name: &str, i: usize, v: Vec3) -> Result<(), EngineError> {
    for (k, x) in v.iter().enumerate() {
        require_finite(&format!("{name}[{i}][{k}]"), *x)?;
    }
    Ok(())
}

/// Refuse a radius whose mass or moment of inertia is not a finite positive number with its
/// material's density (1e300 m gives an infinite mass, 1e-120 m a zero one): the particle's
/// inverse mass would be 0 or inf and every number of the run NaN or frozen.
fn check_inertia(i: usize, radius: f64, density: f64) -> Result<(), EngineError> {
    let mass = sphere_mass(density, radius);
    let inertia = sphere_inertia(mass, radius);
    let fine = |x: f64| x.is_finite() && x > 0.0 && (1.0 / x).is_finite();
    if fine(mass) && fine(inertia) {
        return Ok(());
    }
    Err(EngineError::invalid(
        format!("radius[{i}]"),
        format!(
            "{radius:e} m gives a mass of {mass:e} kg and a moment of inertia of {inertia:e} kg m² with density {density} kg/m³: \
             both must be finite and > 0 (and their inverses finite)"
        ),
    ))
}

impl System {
    pub fn new(config: SystemConfig, input: ParticleInput) -> Result<Self, EngineError> {
        require_positive("dt", config.dt)?;
        if config.materials.is_empty() {
            return Err(EngineError::invalid("materials", "at least one material is needed"));
        }
        for (k, m) in config.materials.iter().enumerate() {
            m.validate(&format!("materials[{k}]"))?;
        }
        config.model.validate()?;
        config.domain.validate()?;
        for (k, g) in config.gravity.iter().enumerate() {
            require_finite(&format!("gravity[{k}]"), *g)?;
        }
        for (k, m) in config.groups.iter().enumerate() {
            m.validate(&format!("groups[{k}]"))?;
        }
        let n = input.position.len();
        for (name, len) in [
            ("velocity", input.velocity.len()),
            ("omega", input.omega.len()),
            ("radius", input.radius.len()),
            ("material", input.material.len()),
            ("group", input.group.len()),
        ] {
            if len != n {
                return Err(EngineError::invalid(name, format!("has {len} entries for {n} particles")));
            }
        }
        if n > u32::MAX as usize - 1 {
            return Err(EngineError::invalid("position", "too many particles"));
        }
        let mut p = Particles::default();
        for i in 0..n {
            check_vec("position", i, input.position[i])?;
            check_vec("velocity", i, input.velocity[i])?;
            check_vec("omega", i, input.omega[i])?;
            require_positive(&format!("radius[{i}]"), input.radius[i])?;
            let m = input.material[i];
            if m >= config.materials.len() {
                return Err(EngineError::invalid(
                    format!("material[{i}]"),
                    format!("no material {m} (have {})", config.materials.len()),
                ));
            }
            check_inertia(i, input.radius[i], config.materials[m].density)?;
            if let Some(g) = input.group[i] {
                if g >= config.groups.len() {
                    return Err(EngineError::invalid(
                        format!("group[{i}]"),
                        format!("no group {g} (have {})", config.groups.len()),
                    ));
                }
            }
        }
        // Storage order: by position (module `order`; kept local during a run by module
        // `reorder`); indices in and out stay input indices.
        let r_max_in = input.radius.iter().cloned().fold(0.0, f64::max);
        let wrapped: Vec<Vec3> = input.position.iter().map(|x| config.domain.wrap(*x)).collect();
        let order = crate::order::spatial_order(&wrapped, reorder::order_cell(r_max_in));
        let rank = crate::order::ranks(&order);
        for &i in &order {
            let i = i as usize;
            let m = input.material[i];
            let r = input.radius[i];
            let mass = sphere_mass(config.materials[m].density, r);
            let free = input.group[i].is_none();
            p.position.push(wrapped[i]);
            p.velocity.push(input.velocity[i]);
            p.omega.push(input.omega[i]);
            p.radius.push(r);
            p.mass.push(mass);
            p.inv_mass.push(if free { 1.0 / mass } else { 0.0 });
            p.inv_inertia.push(if free { 1.0 / sphere_inertia(mass, r) } else { 0.0 });
            p.material.push(m as u32);
            p.group.push(input.group[i].map(|g| g as u32).unwrap_or(FREE));
        }
        let mut groups: Vec<RigidGroup> = config.groups.iter().map(|m| RigidGroup::new(*m)).collect();
        let mut member_reference = vec![vec3::ZERO; n];
        for (k, &i) in order.iter().enumerate() {
            if let Some(g) = input.group[i as usize] {
                groups[g].members.push(k);
                groups[g].reference.push(input.position[i as usize]);
                member_reference[k] = input.position[i as usize];
            }
        }
        for g in groups.iter_mut() {
            if !g.members.is_empty() {
                let mut c = [0.0; 3];
                for r in &g.reference {
                    vec3::add_assign(&mut c, *r);
                }
                g.centroid = vec3::scale(c, 1.0 / g.members.len() as f64);
            }
        }
        let materials = MaterialTable::new(&config.materials);
        let r_min = p.radius.iter().cloned().fold(f64::INFINITY, f64::min);
        let r_max = p.radius.iter().cloned().fold(0.0, f64::max);
        let skin = config.skin.unwrap_or(DEFAULT_SKIN * if r_min.is_finite() { r_min } else { 1.0 });
        require_positive("skin", skin)?;
        // Reach: the largest interaction gap of any pair of materials at the largest R*.
        let reach = materials
            .iter()
            .map(|mp| config.model.reach(&PairConstants::new(mp, r_max, r_max, 1.0, 1.0)))
            .fold(0.0, f64::max);
        let search = NeighbourSearch::new(reach, skin);
        let cutoff = search.list_cutoff(r_max);
        for k in 0..3 {
            if config.domain.periodic[k] && config.domain.length(k) < 2.0 * cutoff {
                return Err(EngineError::invalid(
                    format!("domain.hi[{k}]"),
                    format!(
                        "periodic length {} m must be at least twice the neighbour cutoff {} m (2 R_max + reach + skin)",
                        config.domain.length(k),
                        cutoff
                    ),
                ));
            }
        }
        let mut forces = Forces::default();
        forces.resize(n);
        let mut sys = System {
            particles: p,
            groups,
            pairs: PairTable::default(),
            constants: Vec::new(),
            lanes_ok: Vec::new(),
            search,
            prev_forces: forces.clone(),
            forces,
            ledger: Ledger::default(),
            time: 0.0,
            steps: 0,
            timing: None,
            threads: None,
            worst_overlap: (0.0, [0, 0], 0),
            materials,
            reach,
            v0: vec![[0.0; 3]; n],
            w0: vec![[0.0; 3]; n],
            step_velocity: order.iter().map(|&i| input.velocity[i as usize]).collect(),
            order,
            rank,
            key_scratch: Vec::new(),
            state_scratch: Vec::new(),
            carried: (Vec::new(), Vec::new()),
            step_sums: Vec::new(),
            member_reference,
            group_steps: Vec::new(),
            next_group_steps: Vec::new(),
            drifted: false,
            group_sums: Vec::new(),
            group_totals: Vec::new(),
            partition: Partition::default(),
            load_shares: Default::default(),
            moved2: vec![f64::INFINITY; n],
            rebuild_flags: Vec::new(),
            reach_skip: forces::ReachSkip::default(),
            reaching: crate::reaching::Reaching::default(),
            pair_work: forces::PairScratch::default(),
            blocks: Vec::new(),
            scatter_terms: Vec::new(),
            scatter_choice: None,
            scatter_turns: false,
            slot: 0,
            clear_slot: None,
            bin: Bin::new(config.groups.len()),
            reorders: 0,
            placed: None,
            clocks: None,
            config,
        };
        let mut sv = std::mem::take(&mut sys.step_velocity);
        integrator::move_groups(&mut sys.particles, &sys.groups, &sys.config.domain, 0.0, 0.0, &mut sv);
        sys.step_velocity = sv;
        sys.rebuild();
        sys.evaluate_pairs(0.0);
        let (overlap, [a, b]) = (sys.forces.totals.max_overlap, sys.forces.totals.max_overlap_pair);
        if overlap > MAX_INITIAL_OVERLAP {
            let (i, j) = (sys.input_index(a as usize), sys.input_index(b as usize));
            return Err(EngineError::invalid(
                "positions",
                format!(
                    "particles {i} and {j} overlap by {:.3} % of the smaller radius at the start (at most {} %){}",
                    100.0 * overlap,
                    100.0 * MAX_INITIAL_OVERLAP,
                    if overlap >= 1.0 { ": coincident or nested spheres" } else { "" }
                ),
            ));
        }
        sys.worst_overlap = (0.0, [0, 0], 0);
        forces::scatter(&sys.pairs, &mut sys.forces);
        for (g, t) in sys.group_totals().into_iter().enumerate() {
            sys.groups[g].kick(t[0], 0.0);
        }
        sys.ledger.start(&sys.particles, &sys.forces);
        Ok(sys)
    }

    /// The largest contact overlap since the last call, as a fraction of the smaller radius,
    /// with its pair (input indices) and the step it happened at; then forget it.
    pub fn take_worst_overlap(&mut self) -> (f64, usize, usize, u64) {
        let (ratio, [i, j], step) = std::mem::replace(&mut self.worst_overlap, (0.0, [0, 0], 0));
        (ratio, self.input_index(i as usize), self.input_index(j as usize), step)
    }

    /// Largest gap at which a pair can interact, m.
    pub fn reach(&self) -> f64 {
        self.reach
    }

    /// Pair constants of the particles of input indices i and j.
    pub fn pair_constants(&self, i: usize, j: usize) -> PairConstants {
        self.constants_of(self.rank[i] as usize, self.rank[j] as usize)
    }

    /// Storage index of the particle of input index `i` (`particles`, `forces` and `groups`
    /// are in storage order; see module `order`).
    pub fn storage_index(&self, i: usize) -> usize {
        self.rank[i] as usize
    }

    /// Input index of the particle stored at `k`.
    pub fn input_index(&self, k: usize) -> usize {
        self.order[k] as usize
    }

    /// A per-particle array in storage order, returned in input order.
    pub fn in_input_order<T: Copy>(&self, v: &[T]) -> Vec<T> {
        self.rank.iter().map(|&k| v[k as usize]).collect()
    }

    /// Pair constants of the particles stored at i and j.
    fn constants_of(&self, i: usize, j: usize) -> PairConstants {
        let p = &self.particles;
        let m = self.materials.get(p.material[i] as usize, p.material[j] as usize);
        PairConstants::new(m, p.radius[i], p.radius[j], p.inv_mass[i], p.inv_mass[j])
    }

    fn rebuild(&mut self) {
        let mut keys = std::mem::take(&mut self.key_scratch);
        self.search.build(&self.particles, &self.config.domain, &mut keys);
        self.reorder_if_scattered(&mut keys);
        let before = self.pairs.len();
        self.pairs.rekey(&mut keys, &mut self.state_scratch, &mut self.carried.0);
        self.key_scratch = keys;
        self.pairs.index_particles(self.particles.len());
        self.reach_skip.after_build(&self.pairs.keys, &self.particles, &self.config.domain, self.reach);
        if self.constants.len() == before {
            self.carry_constants();
        } else {
            self.remake_constants();
        }
    }

    /// The constants of a pair of the table: those it had (`from`, an index into `old`), or
    /// made ([`NEW_PAIR`]).
    fn constants_for(&self, [i, j]: [u32; 2], from: u32, old: &[PairConstants]) -> PairConstants {
        match old.get(from as usize) {
            Some(c) => *c,
            None => self.config.model.effective(&self.constants_of(i as usize, j as usize)),
        }
    }

    /// The constants of every pair of the table, in its order.
    fn remake_constants(&mut self) {
        let mut c = std::mem::take(&mut self.constants);
        c.clear();
        c.extend(self.pairs.keys.iter().map(|&key| self.constants_for(key, NEW_PAIR, &[])));
        self.constants = c;
        self.note_lanes();
    }

    /// Each pair's [`crate::contact::lanes::constants_take_lanes`], for the constants as they
    /// are (made again wherever the constants are).
    fn note_lanes(&mut self) {
        self.lanes_ok.clear();
        self.lanes_ok.extend(self.constants.iter().map(crate::contact::lanes::constants_take_lanes));
    }

    /// The pairs' [`System::note_lanes`] made where they are not at the constants' length
    /// (after a restore), before the pair loop reads them.
    fn lanes_known(&mut self) {
        if self.lanes_ok.len() != self.constants.len() {
            self.note_lanes();
        }
    }

    /// [`System::remake_constants`] after a rekey, each surviving pair keeping its constants:
    /// those of the same two particles, made from the same numbers, so the same bits; only the
    /// new pairs' are made (a few per cent of the table at a build, where making them all took
    /// ~0.15 ms of each build of the reference case).
    fn carry_constants(&mut self) {
        let (from, mut c) = std::mem::take(&mut self.carried);
        c.clear();
        c.extend(self.pairs.keys.iter().zip(&from).map(|(&key, &k)| self.constants_for(key, k, &self.constants)));
        self.carried = (from, std::mem::replace(&mut self.constants, c));
        self.note_lanes();
    }

    /// Evaluate every pair at the current positions, with `slip_dt` the step that led here (0
    /// at the start), on this step's blocks of pairs.
    fn evaluate_pairs(&mut self, slip_dt: f64) {
        self.lanes_known();
        let inputs = ForceInputs {
            particles: &self.particles,
            step_velocity: &self.step_velocity,
            domain: &self.config.domain,
            model: &self.config.model,
            constants: &self.constants,
            lanes_ok: &self.lanes_ok,
            reach: self.reach,
            dt: slip_dt,
            moved2: &self.moved2,
            observed: true,
            clock: self.clocks.as_ref().map(|c| &c[0]),
        };
        let (pairs, work, skip) = (&mut self.pairs, &mut self.pair_work, &mut self.reach_skip);
        forces::evaluate(&inputs, pairs, &mut self.forces, work, skip, &self.partition.pairs);
    }

    /// Advance one time step.
    pub fn step(&mut self) {
        self.advance(false, true);
    }

    /// Whether a run may make the first half of a step at the end of the step before
    /// ([`System::advance`]): not with a dynamic group, whose motion over the next step depends
    /// on this step's force on it.
    fn can_drift_ahead(&self) -> bool {
        self.groups.iter().all(|g| !g.motion.is_dynamic())
    }

    /// Advance one time step; with `drift_ahead`, also make the first half of the next step
    /// (kick, drift, rebuild test) at the end of this one, chunk by chunk right after each
    /// chunk's second half kick, while its particles' data are in the cache. It is the same
    /// arithmetic on the same numbers as the next step's own first half, so the same bits; the
    /// state is then between two steps' halves, so a run does it only before a step it takes
    /// without recording (and never with a dynamic group). The energies now (kinetic and
    /// stored) are made where `observed` ([`ledger::Ledger::book_step`]).
    fn advance(&mut self, drift_ahead: bool, observed: bool) {
        let mut lap = Lap::start(self.timing.is_some());
        let dt = self.config.dt;
        let gravity = self.config.gravity;
        if self.moved2.len() != self.particles.len() {
            // A restored system: no displacement known until the drift.
            self.moved2 = vec![f64::INFINITY; self.particles.len()];
        }
        self.balance();
        // On the blocks, this step's forces take the slot of the step before's (module
        // `loading`); on the arrays, the two swap.
        self.slot ^= 1;
        self.forces.hand_over(&mut self.prev_forces);
        let t1 = (self.steps + 1) as f64 * dt;
        let time = self.time;
        if self.drifted {
            // This step's first half was made at the end of the last step.
            std::mem::swap(&mut self.group_steps, &mut self.next_group_steps);
            self.drifted = false;
        } else {
            for g in self.groups.iter_mut() {
                g.kick_drift(time, dt);
            }
            self.group_steps.clear();
            self.group_steps.extend(self.groups.iter().map(|g| GroupStep::new(g, time, t1)));
            let p = &mut self.particles;
            let constants = (&p.inv_mass[..], &p.inv_inertia[..], &p.group[..]);
            let setup = Self::drift_setup_of(
                constants,
                &self.config,
                &self.member_reference,
                &self.search,
                gravity,
                dt,
                &self.group_steps,
            );
            let xvw = (&mut p.position[..], &mut p.velocity[..], &mut p.omega[..]);
            let kept = (&mut self.v0[..], &mut self.w0[..], &mut self.step_velocity[..]);
            integrator::kick_drift(
                xvw,
                kept,
                &self.prev_forces,
                &setup,
                (&mut self.moved2, &mut self.rebuild_flags),
                &self.partition.particles,
            );
            self.load_blocks();
        }
        lap.book(&mut self.timing, Phase::Integration);
        if self.search.needs_rebuild(self.particles.len(), &self.rebuild_flags) {
            // The build reads the arrays, and may re-sort them (module `loading`).
            self.unload_blocks();
            self.rebuild();
            self.balance();
            self.load_blocks();
        }
        lap.book(&mut self.timing, Phase::Neighbours);
        self.pairs_and_finish(gravity, dt, (drift_ahead, observed), &mut lap);
        if !drift_ahead {
            self.unload_blocks();
        }
        lap.book(&mut self.timing, Phase::Accumulation);
        self.time = t1;
        self.steps += 1;
        lap.book(&mut self.timing, Phase::Recording);
    }

    /// Place each thread's particles and pairs for the coming step (during a run with more
    /// than one thread; the placement never changes a result).
    fn balance(&mut self) {
        let threads = team::Team::current(|t| t.map_or(1, |t| t.threads()));
        if threads > 1 {
            self.load_shares.ensure(threads);
            // Made again when what it is made for changes, at the step after a new table (whose
            // first placement had the costs of the table before), and at least every
            // `load_share::WINDOW` steps for the pairs' costs, which drift slowly as contacts
            // form and break (made at every step, it took 0.06 µs of each two-thread step of
            // the reference case).
            let (version, costs) = ((self.search.builds, self.reorders), self.forces.pair_costs());
            let made_for = (threads, self.particles.len(), self.pairs.len(), version, self.load_shares.version());
            if let Some((was, at, settled)) = self.placed {
                if settled && was == made_for && self.steps < at + crate::load_share::WINDOW {
                    return;
                }
            }
            let settled = self.placed.is_some_and(|(was, _, _)| was.3 == version);
            self.placed = Some((made_for, self.steps, settled));
            let shares = (self.load_shares.shares(0), self.load_shares.shares(1));
            self.partition.balance(threads, self.particles.len(), self.pairs.len(), costs, shares);
            self.reaching.update(&self.pairs, version, self.particles.len(), &self.partition.particles);
        }
    }

    /// Fix each thread's share of the pair loop and of the end of the step (one per thread,
    /// [`crate::load_share::LoadShares::fix`]) instead of setting them from the times: for
    /// tests that any placement gives the same bits.
    #[doc(hidden)]
    pub fn fix_load_shares(&mut self, pairs: &[f64], particles: &[f64]) {
        self.load_shares.fix(pairs, particles);
    }

    /// Keep the largest overlap of this step's pairs if it is the run's largest yet.
    fn note_worst_overlap(&mut self) {
        if self.forces.totals.max_overlap > self.worst_overlap.0 {
            self.worst_overlap = (self.forces.totals.max_overlap, self.forces.totals.max_overlap_pair, self.steps + 1);
        }
    }

    /// What the first half of a step (of the step from the group motion `groups`) reads, with
    /// `p` the particles' inverse masses, inverse moments of inertia and groups.
    #[allow(clippy::too_many_arguments)]
    fn drift_setup_of<'a>(
        p: (&'a [f64], &'a [f64], &'a [u32]),
        config: &'a SystemConfig,
        reference: &'a [Vec3],
        search: &'a NeighbourSearch,
        gravity: Vec3,
        dt: f64,
        groups: &'a [GroupStep],
    ) -> integrator::DriftSetup<'a> {
        integrator::DriftSetup {
            inv_mass: p.0,
            inv_inertia: p.1,
            group: p.2,
            gravity,
            dt,
            domain: &config.domain,
            groups,
            reference,
            search,
        }
    }

    /// Before the end of a step: the chunks' ledger sums (returned), group sums and, with
    /// `drift_ahead`, rebuild flags sized (each block of [`finish::finish_block`] sets its own),
    /// and with `drift_ahead` the next step's group motion.
    fn start_finish(&mut self, dt: f64, drift_ahead: bool) -> Vec<ledger::StepSums> {
        let n = self.particles.len();
        let mut sums = std::mem::take(&mut self.step_sums);
        chunks::size_partials(&mut sums, n, PARTICLE_CHUNK);
        if drift_ahead {
            let (t0, t1) = ((self.steps + 1) as f64 * dt, (self.steps + 2) as f64 * dt);
            self.next_group_steps.clear();
            self.next_group_steps.extend(self.groups.iter().map(|g| GroupStep::new(g, t0, t1)));
            chunks::size_partials(&mut self.rebuild_flags, n, PARTICLE_CHUNK);
        }
        self.group_sums.resize(n.div_ceil(PARTICLE_CHUNK) * self.groups.len(), [vec3::ZERO; 2]);
        sums
    }

    /// After the end of a step: the ledger booking, the groups' kick by their members' force
    /// and the recording bin.
    fn end_finish(&mut self, sums: Vec<ledger::StepSums>, (drift_ahead, observed): (bool, bool), dt: f64) {
        self.drifted = drift_ahead;
        self.ledger.book_step(&sums, &self.forces, observed);
        self.step_sums = sums;
        let mut totals = std::mem::take(&mut self.group_totals);
        recording::combine_into(&self.group_sums, self.groups.len(), &mut totals);
        for (g, t) in self.groups.iter_mut().zip(&totals) {
            g.kick(t[0], dt);
        }
        self.bin.add_step(&totals, &self.forces.totals.virial);
        self.group_totals = totals;
    }

    fn check_finite(&self) -> Result<(), EngineError> {
        let l = &self.ledger;
        if !l.is_finite() {
            return Err(EngineError::NonFinite { step: self.steps, time: self.time, what: "energy".into() });
        }
        if let Some(i) = self.particles.position.iter().position(|x| !vec3::is_finite(*x)) {
            return Err(EngineError::NonFinite {
                step: self.steps,
                time: self.time,
                what: format!("position of particle {i}"),
            });
        }
        Ok(())
    }

    /// Switch the timing of the phases and of each thread's work on (from zero) or off.
    pub fn set_timing(&mut self, on: bool) {
        self.timing = on.then(PhaseTimes::default);
        self.clocks = on.then(Default::default);
        self.ensure_clocks(self.run_threads());
    }

    /// A clock slot for each of `threads` threads, when timed.
    fn ensure_clocks(&mut self, threads: usize) {
        if let Some(clocks) = self.clocks.as_mut() {
            clocks.iter_mut().for_each(|c| c.ensure(threads));
        }
    }

    /// Seconds each thread worked in each parallel phase ([`crate::timing::PARALLEL_PHASES`])
    /// since timing was switched on: one entry per thread of the runs since (`None` when off).
    pub fn thread_seconds(&self) -> Option<[Vec<f64>; 2]> {
        self.clocks.as_ref().map(|c| [c[0].seconds(), c[1].seconds()])
    }

    /// Threads `run` uses: `threads` (default one per core), or one for a system of fewer than
    /// [`MIN_PARALLEL`] particles and pairs.
    pub fn run_threads(&self) -> usize {
        if self.particles.len() >= MIN_PARALLEL || self.pairs.len() >= MIN_PARALLEL {
            self.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        } else {
            1
        }
    }

    /// Probes (given in input indices) in storage indices.
    pub(crate) fn stored_probes(&self, probes: &[Probe]) -> Vec<Probe> {
        probes.iter().map(|p| Probe { i: self.rank[p.i] as usize, j: self.rank[p.j] as usize }).collect()
    }

    /// Validate probe pairs against the particle count.
    pub fn check_probes(&self, probes: &[Probe]) -> Result<(), EngineError> {
        for (k, pr) in probes.iter().enumerate() {
            if pr.i >= self.particles.len() || pr.j >= self.particles.len() || pr.i == pr.j {
                return Err(EngineError::invalid(
                    format!("probes[{k}]"),
                    format!("({}, {}) is not a pair of distinct particles", pr.i, pr.j),
                ));
            }
        }
        Ok(())
    }

    /// Run `n_steps`, appending a row to `rec` whenever the total step count is a multiple of
    /// `record_every` (so consecutive runs record the same rows as one long run).
    pub fn run(
        &mut self,
        n_steps: u64,
        record_every: u64,
        probes: &[Probe],
        rec: &mut Record,
    ) -> Result<(), EngineError> {
        if record_every == 0 {
            return Err(EngineError::invalid("record_every", "must be >= 1"));
        }
        self.check_probes(probes)?;
        // A team of spinning threads for the run's parallel phases (module `team`): the
        // caller's, when it holds one of this many threads (its helpers are then not started
        // again), else one for this run; a system too small to split runs on this thread alone.
        let threads = self.run_threads();
        self.ensure_clocks(threads);
        if threads > 1 && team::Team::current(|t| t.map(|t| t.threads())) == Some(threads) {
            return self.run_steps(n_steps, record_every, probes, rec);
        }
        team::with_team(threads, || self.run_steps(n_steps, record_every, probes, rec))
    }

    fn run_steps(
        &mut self,
        n_steps: u64,
        record_every: u64,
        probes: &[Probe],
        rec: &mut Record,
    ) -> Result<(), EngineError> {
        let drift_ahead = self.can_drift_ahead();
        for s in 0..n_steps {
            // The next step's first half at the end of this one, unless this step is the
            // run's last or is recorded (the state must then be whole).
            let recorded = (self.steps + 1) % record_every == 0;
            // The energies now (kinetic, stored) are made only where the state is observed: a
            // recorded step and the run's last two (whose totals a checkpoint holds: this
            // step's, and the step before's as the next one's previous forces). The rows and
            // the state after the run are then those of a run that made them at every step.
            let observed = recorded || s + 2 >= n_steps;
            self.advance(drift_ahead && s + 1 < n_steps && !recorded, observed);
            if !self.ledger.is_finite() {
                // The particles may be half a step further; the run is lost either way.
                if self.drifted {
                    self.unload_blocks();
                }
                self.drifted = false;
                return self.check_finite();
            }
            if self.steps % record_every == 0 {
                let mut lap = Lap::start(self.timing.is_some());
                self.check_finite()?;
                // Storage indices now: a re-sort (module `reorder`) may have moved them.
                let stored = self.stored_probes(probes);
                self.record_row(&stored, rec);
                lap.book(&mut self.timing, Phase::Recording);
            }
        }
        self.check_finite()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::lanes::constants_take_lanes;

    /// 6³ spheres 20 nm apart on a periodic lattice, moving and spinning, of two materials
    /// in turn, the second without friction (its pairs take the scalar laws, not the lanes),
    /// with a skin of 40 nm so that the list is rebuilt every few tens of steps.
    fn two_materials() -> System {
        let (n, r) = (6, 40e-6);
        let spacing = 2.0 * r + 20e-9;
        let mut input = ParticleInput::default();
        let mut u = crate::random::Lcg(5);
        let mut next = || u.next() - 0.5;
        for i in 0..n * n * n {
            let (a, b, c) = (i / (n * n), (i / n) % n, i % n);
            input.position.push([a as f64 * spacing, b as f64 * spacing, c as f64 * spacing]);
            input.velocity.push([0.6 * next(), 0.6 * next(), 0.6 * next()]);
            input.omega.push([2e3 * next(), 2e3 * next(), 2e3 * next()]);
            input.radius.push(r * (1.0 + 0.01 * next()));
            input.material.push(i % 2);
            input.group.push(None);
        }
        let l = n as f64 * spacing;
        let config = SystemConfig {
            materials: vec![Material::default(), Material { friction: 0.0, ..Material::default() }],
            domain: Domain { lo: [0.0; 3], hi: [l; 3], periodic: [true; 3] },
            skin: Some(40e-9),
            ..Default::default()
        };
        System::new(config, input).unwrap()
    }

    /// The pair loop's flags follow the constants: one a pair, each its constants'
    /// `constants_take_lanes`, some set and some not.
    fn check_flags(s: &System, when: &str) {
        assert_eq!(s.lanes_ok.len(), s.constants.len(), "{when}: a flag a pair");
        for (k, (&ok, c)) in s.lanes_ok.iter().zip(&s.constants).enumerate() {
            assert_eq!(ok, constants_take_lanes(c), "{when}: pair {k}");
        }
        assert!(s.lanes_ok.contains(&true) && s.lanes_ok.contains(&false), "{when}: both kinds of pair");
    }

    #[test]
    fn each_pair_knows_whether_its_constants_take_the_lanes() {
        let mut s = two_materials();
        check_flags(&s, "built");
        let mut rec = crate::observe::Record::default();
        let mut rebuilt = 0;
        for step in 0..300 {
            let (builds, pairs) = (s.search.builds, s.pairs.len());
            s.run(1, 1, &[], &mut rec).unwrap();
            if s.search.builds > builds {
                check_flags(&s, &format!("rebuilt at step {step}"));
                rebuilt += usize::from(s.pairs.len() == pairs);
            }
        }
        assert!(rebuilt > 1, "the list must be rebuilt with as many pairs as before: {rebuilt} times");
        let mut restored = System::from_bytes(&s.to_bytes()).unwrap();
        assert!(restored.lanes_ok.is_empty(), "a checkpoint holds no flags");
        restored.run(1, 1, &[], &mut rec).unwrap();
        check_flags(&restored, "restored");
    }
}
