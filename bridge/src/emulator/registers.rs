//! The emulated device's memory: the four Modbus tables, the snapshot, and the lock that the
//! server and the physics thread share.

use std::sync::{Mutex, MutexGuard};
use std::time::Instant;

use super::snapshot::EmulatorSnapshot;
use crate::regmap::{FlagField, NumberField, RegisterKind, RegisterMap};

/// The four Modbus tables.
#[derive(Debug)]
pub(super) struct Bank {
    pub(super) coils: Vec<bool>,
    pub(super) discrete: Vec<bool>,
    pub(super) holding: Vec<u16>,
    pub(super) input: Vec<u16>,
}

impl Bank {
    pub(super) fn new() -> Self {
        Self {
            coils: vec![false; 65_536],
            discrete: vec![false; 65_536],
            holding: vec![0; 65_536],
            input: vec![0; 65_536],
        }
    }

    fn word(&self, kind: RegisterKind, a: u16) -> u16 {
        let a = a as usize;
        match kind {
            RegisterKind::Coil => self.coils[a] as u16,
            RegisterKind::DiscreteInput => self.discrete[a] as u16,
            RegisterKind::Holding => self.holding[a],
            RegisterKind::Input => self.input[a],
        }
    }

    pub(super) fn get_flag(&self, f: &FlagField) -> bool {
        f.decode(self.word(f.kind, f.address))
    }

    pub(super) fn set_flag(&mut self, f: &FlagField, on: bool) {
        let a = f.address as usize;
        let bits = f.encode(on);
        match f.kind {
            RegisterKind::Coil => self.coils[a] = bits != 0,
            RegisterKind::DiscreteInput => self.discrete[a] = bits != 0,
            RegisterKind::Holding => self.holding[a] = (self.holding[a] & !f.mask) | bits,
            RegisterKind::Input => self.input[a] = (self.input[a] & !f.mask) | bits,
        }
    }

    pub(super) fn get_number(&self, f: &NumberField, map: &RegisterMap) -> f64 {
        let w = [
            self.word(f.kind, f.address),
            self.word(f.kind, f.address.saturating_add(1)),
        ];
        f.decode(&w, map.orders()).unwrap_or(0.0)
    }

    pub(super) fn set_number(&mut self, f: &NumberField, map: &RegisterMap, v: f64) {
        let (lo, hi) = f.range();
        let Ok(w) = f.encode(v.clamp(lo, hi), map.orders()) else {
            return;
        };
        let table = match f.kind {
            RegisterKind::Holding => &mut self.holding,
            _ => &mut self.input,
        };
        for i in 0..f.words() as usize {
            table[f.address as usize + i] = w[i];
        }
    }
}

#[derive(Debug)]
pub(super) struct Shared {
    pub(super) bank: Bank,
    pub(super) snap: EmulatorSnapshot,
    pub(super) fault_injected: bool,
    /// Wall-clock origin of the `*_s` event times.
    pub(super) start: Instant,
    /// The enable coil has been written on at least once.
    pub(super) coil_was_on: bool,
}

impl Shared {
    /// Records when the commanded torque and the enable coil change, as the bridge writes them.
    pub(super) fn note_writes(&mut self, map: &RegisterMap) {
        let now = self.start.elapsed().as_secs_f64();
        let enable = self.bank.get_flag(&map.drive.enable);
        let torque = self.bank.get_number(&map.drive.torque_setpoint, map);
        if enable && torque != 0.0 {
            self.snap.last_torque_command_s = Some(now);
            self.snap.torque_zero_since_s = None;
        } else if self.snap.last_torque_command_s.is_some()
            && self.snap.torque_zero_since_s.is_none()
        {
            self.snap.torque_zero_since_s = Some(now);
        }
        if enable {
            self.coil_was_on = true;
            self.snap.disabled_since_s = None;
        } else if self.coil_was_on && self.snap.disabled_since_s.is_none() {
            self.snap.disabled_since_s = Some(now);
        }
    }
}

pub(super) fn lock(m: &Mutex<Shared>) -> MutexGuard<'_, Shared> {
    // A panicking holder cannot leave the tables half-written in a way that matters here.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// A written `fault_reset` clears the drive fault at once (and reads back as 0), so a status
/// read right after the reset already shows it cleared.
pub(super) fn apply_fault_reset(s: &mut Shared, map: &RegisterMap) {
    if let Some(r) = map.drive.fault_reset
        && s.bank.get_flag(&r)
    {
        s.snap.fault = false;
        s.bank.set_flag(&r, false);
        if let Some(f) = map.drive.fault {
            s.bank.set_flag(&f, false);
        }
    }
}
