//! The rig's EtherCAT bridge: bridge-proc's library. The plant loop of the rig
//! (`cdpr_rig::plant`) with a bus exchange in its slot instead of the simulation: per tick one
//! process-data exchange with four CiA 402 drives in cyclic synchronous torque (encoder counts
//! in, target torques out), the counts turned into cable lengths and a state sample, the
//! controller's tensions into the next exchange's torques.
//!
//! - [`txrx`]: the bus's own send and receive loop on a raw socket, which counts and survives
//!   stray and late replies (ethercrab's own ends for good on one: upstream issue #293);
//! - [`bus`]: ethercrab's MainDevice over that loop;
//! - [`startup`]: from power-on to OP: the drives found and checked against the drive file,
//!   configured by SDO in PRE-OP (mode, PDO mapping, limits, stop and fault reactions,
//!   watchdog);
//! - [`enable`]: each drive's way to "operation enabled" and back, with the pre-load and the
//!   brakes a suspended platform needs;
//! - [`slot`]: the plant loop's slot ([`slot::BusSlot`]) and its books.

pub mod bus;
pub mod enable;
pub mod slot;
pub mod startup;
pub mod txrx;
