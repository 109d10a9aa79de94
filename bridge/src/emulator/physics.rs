//! The physics thread: the model ([`BenchModel`]) stepped in real time with the drive's logic
//! around it (enable, fault, torque limit) and the sensor's reading written back (noise, travel,
//! quantisation).

use std::sync::Mutex;

use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::registers::{Shared, apply_fault_reset, lock};
use super::settings::EmulatorSettings;
use crate::regmap::RegisterMap;

/// The mechanics the emulator steps: Eq. 5 in `sbw emulator`, anything in tests.
pub trait BenchModel: Send + 'static {
    /// Advances by `dt` [s] with motor torque τ_sm [N·m].
    fn step(&mut self, torque: f64, dt: f64);
    /// True steering angle δ_f [rad].
    fn angle(&self) -> f64;
}

/// One model step with the drive logic; runs on the physics thread.
pub(super) fn physics_step<M: BenchModel>(
    shared: &Mutex<Shared>,
    map: &RegisterMap,
    settings: &EmulatorSettings,
    model: &mut M,
    rng: &mut ChaCha8Rng,
) {
    let dt = settings.period_s;
    let mut s = lock(shared);
    let d = map.drive;
    // Fault injection and reset.
    if let Some(t) = settings.faults.drive_fault_at_s
        && !s.fault_injected
        && s.snap.t >= t
    {
        s.fault_injected = true;
        s.snap.fault = true;
    }
    apply_fault_reset(&mut s, map);
    let enable_cmd = s.bank.get_flag(&d.enable);
    let enabled = enable_cmd && !s.snap.fault;
    if enabled && !s.snap.enabled {
        s.snap.enables += 1;
    }
    s.snap.enabled = enabled;
    let torque = if enabled {
        let t = s.bank.get_number(&d.torque_setpoint, map);
        t.clamp(-settings.drive.max_torque, settings.drive.max_torque)
    } else {
        0.0
    };
    s.snap.applied_torque = torque;
    drop(s);
    model.step(torque, dt);
    let angle = model.angle();
    let n: f64 = StandardNormal.sample(rng);
    let (lo, hi) = map.sensor.angle.range();
    let reading = (angle + settings.sensor.noise_std * n).clamp(lo, hi);
    let mut s = lock(shared);
    s.snap.t += dt;
    s.snap.steps += 1;
    s.snap.angle = angle;
    s.snap.reading = reading;
    s.bank.set_number(&map.sensor.angle, map, reading);
    let fault = s.snap.fault;
    if let Some(f) = d.fault {
        s.bank.set_flag(&f, fault);
    }
    if let Some(f) = d.enabled {
        s.bank.set_flag(&f, enabled);
    }
    if let Some(f) = d.fault_code {
        s.bank.set_number(&f, map, if fault { 1.0 } else { 0.0 });
    }
}
