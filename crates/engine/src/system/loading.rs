//! The particles' state in blocks during a step ([`crate::blocks`]), and in the arrays of
//! [`crate::particles`], [`crate::forces`] and the system between steps.
//!
//! Every step's scatter and end run on the blocks; the pair loop reads the arrays. A step that
//! does not start drifted fills the blocks from the arrays after its first half
//! ([`System::load_blocks`]); a step that does not drift ahead writes them back at its end
//! ([`System::unload_blocks`]), so that between the steps a run records, and after every run,
//! the arrays hold the whole state (for the records, checkpoints and every reader of the
//! system's fields). Inside a stretch of drifted steps the arrays hold only what the pair loop
//! reads (positions, spins, step velocities, displacements: [`crate::blocks::Drifted`]), and
//! the rest is stale, except across a neighbour build, which writes the blocks back first and
//! fills them again after (it reads the positions, and may re-sort the particles). The copies
//! move every number unchanged, so the bits are those of a run on the arrays.
//!
//! The two slots of the forces ([`crate::blocks::Block::f`]): slot `slot` holds this step's,
//! the other the step before's; each step takes the other slot for its own. Filled, the
//! arrays' `forces` go to slot `slot` and `prev_forces` to the other, as their roles are after
//! [`crate::forces::Forces::hand_over`]. A step that drifts ahead clears the step before's
//! slot block by block at its end, once the ledger has read it (`System::clear_slot`), so the
//! next step's scatter writes into a zero slot without clearing it first; a fill forgets that.
//! Where its scatter is the one in registers, which writes a slot whole, it leaves the slot as
//! it is, and a scalar scatter of the next step clears it ([`crate::blocks::EndOfStep::clear_next`]).

use super::System;
use crate::blocks::{self, Given, Unloaded};

impl System {
    /// Fill the blocks from the arrays (module docs).
    pub(super) fn load_blocks(&mut self) {
        let p = &self.particles;
        let given = Given {
            f_now: &self.forces.force,
            f_prev: &self.prev_forces.force,
            t_now: &self.forces.torque,
            t_prev: &self.prev_forces.torque,
            mass: &p.mass,
            inv_mass: &p.inv_mass,
            inv_inertia: &p.inv_inertia,
            group: &p.group,
            built: &self.search.reference,
            reference: &self.member_reference,
        };
        let motion = [&p.position[..], &p.velocity, &p.omega, &self.v0, &self.w0, &self.step_velocity];
        blocks::load(&mut self.blocks, motion, &given, self.slot);
        self.clear_slot = None;
    }

    /// Write the blocks back into the arrays (module docs).
    pub(super) fn unload_blocks(&mut self) {
        let p = &mut self.particles;
        let to = Unloaded {
            vectors: [
                &mut p.position,
                &mut p.velocity,
                &mut p.omega,
                &mut self.v0,
                &mut self.w0,
                &mut self.step_velocity,
            ],
            f_now: &mut self.forces.force,
            f_prev: &mut self.prev_forces.force,
            t_now: &mut self.forces.torque,
            t_prev: &mut self.prev_forces.torque,
        };
        blocks::unload(&self.blocks, to, self.slot);
    }
}
