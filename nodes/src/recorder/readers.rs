//! The reader thread: every OK frame from the bus into the bounded queue of the writer.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::SyncSender;
use std::time::{Duration, Instant};

use anyhow::Result;
use sbw_bus::{Subscriber, monotonic_ns};
use sbw_schemas::{
    ActuatorCommand, Control, ControllerTelemetry, E2eCounters, Message, NodeStatus,
    ReferenceSample, SensorSample,
};

use super::frames::{Frame, Framed};

/// The subscribers, owned by the reader thread.
#[derive(Debug)]
pub(crate) struct Readers {
    pub sensor: Subscriber<SensorSample>,
    pub command: Subscriber<ActuatorCommand>,
    pub reference: Subscriber<ReferenceSample>,
    pub telemetry: Subscriber<ControllerTelemetry>,
    pub control: Subscriber<Control>,
    pub statuses: Vec<Subscriber<NodeStatus>>,
}

/// Moves every OK frame of `sub` available now into `tx`; returns how many frames were read.
/// Blocks while the writer's queue is full: with lossless topics that backpressure reaches
/// the publishers instead of dropping frames.
fn pump<T: Message>(
    sub: &mut Subscriber<T>,
    tx: &SyncSender<Frame>,
    wrap: impl Fn(Framed<T>) -> Frame,
) -> Result<u64> {
    let mut n = 0;
    while let Some(c) = sub.try_recv_checked()? {
        n += 1;
        if let Some((header, message)) = c.ok() {
            let f = Framed {
                header,
                message,
                received_ns: monotonic_ns(),
            };
            if tx.send(wrap(f)).is_err() {
                break; // the writer is gone (it failed): nothing left to do
            }
        }
    }
    Ok(n)
}

impl Readers {
    fn counters(&self) -> [E2eCounters; 5] {
        [
            *self.sensor.counters(),
            *self.command.counters(),
            *self.reference.counters(),
            *self.telemetry.counters(),
            *self.control.counters(),
        ]
    }

    fn pass(&mut self, tx: &SyncSender<Frame>) -> Result<u64> {
        let mut n = pump(&mut self.sensor, tx, Frame::Sensor)?;
        n += pump(&mut self.command, tx, Frame::Command)?;
        n += pump(&mut self.telemetry, tx, Frame::Telemetry)?;
        n += pump(&mut self.reference, tx, Frame::Reference)?;
        n += pump(&mut self.control, tx, Frame::Control)?;
        for (i, st) in self.statuses.iter_mut().enumerate() {
            n += pump(st, tx, |f| Frame::Status(i, f))?;
        }
        Ok(n)
    }

    /// The reader loop: drain every topic, sleep on the busiest (sensor) when all are empty,
    /// until `quit`; then one last pass.
    pub(crate) fn run(mut self, tx: SyncSender<Frame>, quit: &AtomicBool) -> Result<()> {
        let mut reported = Instant::now();
        let mut last = [E2eCounters::default(); 5];
        while !quit.load(Ordering::Relaxed) {
            let n = self.pass(&tx)?;
            if n == 0 {
                let deadline = Instant::now() + Duration::from_millis(1);
                if let Some(c) = self.sensor.recv_checked_deadline(deadline)?
                    && let Some((header, message)) = c.ok()
                {
                    let f = Framed {
                        header,
                        message,
                        received_ns: monotonic_ns(),
                    };
                    if tx.send(Frame::Sensor(f)).is_err() {
                        return Ok(());
                    }
                }
            }
            if reported.elapsed() >= Duration::from_millis(50) {
                reported = Instant::now();
                let c = self.counters();
                if c != last {
                    last = c;
                    let _ = tx.send(Frame::Counters(c));
                }
            }
        }
        self.pass(&tx)?;
        let _ = tx.send(Frame::Counters(self.counters()));
        Ok(())
    }
}
