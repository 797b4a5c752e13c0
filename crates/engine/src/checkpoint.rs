//! Checkpoints: the whole state of a [`System`] as bytes (serde, encoded by bincode), from
//! which a run continues bit for bit as if it had never stopped.
//!
//! Saved: the configuration, particles (storage order and its inverse), groups with their
//! motion phase and dynamic state, the pair table with every pair's history, the pair
//! constants, the neighbour search (its reference positions, so rebuilds happen at the same
//! steps), this step's and the last step's forces (the next half kick needs them), the ledger,
//! the open recording bin, the clock and the run guards' watch. Not saved: scratch space and the
//! per-thread partition, rebuilt on the next step (they never change a result).

use crate::error::EngineError;
use crate::system::System;

/// Version of the checkpoint layout; a checkpoint of another version is refused. Version 2
/// is version 1's state led by a checksum of it ([`checksum`]); version 1 is still read.
pub const FORMAT: u32 = 2;

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_fixed_int_encoding()
}

/// FNV-1a (64 bits) of `bytes`: a damaged checkpoint (a flipped bit anywhere, a pickle edited
/// by hand) is refused instead of loading a state the engine cannot run (an index beyond the
/// particles panicked, a root-finder constant of the wrong sign looped forever).
pub fn checksum(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}

impl System {
    /// The state as bytes (led by [`FORMAT`] and the state's [`checksum`]).
    pub fn to_bytes(&self) -> Vec<u8> {
        let body = bincode::serde::encode_to_vec(self, config()).expect("a system always encodes");
        let mut out = bincode::serde::encode_to_vec(FORMAT, config()).expect("a u32 always encodes");
        out.extend(bincode::serde::encode_to_vec(checksum(&body), config()).expect("a u64 always encodes"));
        out.extend(body);
        out
    }

    /// A system from [`System::to_bytes`]; damaged or foreign bytes are an error.
    pub fn from_bytes(bytes: &[u8]) -> Result<System, EngineError> {
        let bad = |why: String| EngineError::invalid("checkpoint", why);
        let (format, mut head): (u32, usize) =
            bincode::serde::decode_from_slice(bytes, config()).map_err(|e| bad(format!("cannot be read: {e}")))?;
        if format != FORMAT && format != 1 {
            return Err(bad(format!(
                "has layout version {format} (written by another version of powderdamp); this engine reads {FORMAT} and 1"
            )));
        }
        if format == FORMAT {
            let (sum, used): (u64, usize) = bincode::serde::decode_from_slice(&bytes[head..], config())
                .map_err(|e| bad(format!("cannot be read: {e}")))?;
            head += used;
            if checksum(&bytes[head..]) != sum {
                return Err(bad("is damaged: its checksum does not match its state".to_string()));
            }
        }
        let (system, used): (System, usize) = bincode::serde::decode_from_slice(&bytes[head..], config())
            .map_err(|e| bad(format!("cannot be read: {e}")))?;
        if head + used != bytes.len() {
            return Err(bad(format!("has {} bytes after its end", bytes.len() - head - used)));
        }
        Ok(system)
    }
}
