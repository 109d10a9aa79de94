//! The reader thread: every OK frame from the bus into the bounded queue of the writer.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Result;
use sbw_bus::{Subscriber, monotonic_ns};
use sbw_schemas::{
    ActuatorCommand, Control, ControllerTelemetry, E2eCounters, Message, NodeStatus,
    ReferenceSample, SensorSample,
};

use super::frames::{Batcher, Frame, Framed};

/// The frames read, or `return Ok(None)` from the enclosing function once the writer is gone.
macro_rules! or_done {
    ($read:expr) => {
        match $read {
            Some(n) => n,
            None => return Ok(None),
        }
    };
}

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

/// Longest a collected frame waits for its batch to fill while frames keep coming.
const HOLD: Duration = Duration::from_millis(2);

/// How long an idle reader sleeps on the busiest topic before it looks at all of them again.
const IDLE: Duration = Duration::from_millis(1);

/// Moves every OK frame of `sub` available now into `out`; returns how many frames were read,
/// or `None` once the writer is gone. Frames drained together share one reception time (read
/// once per drain: a clock read per frame was a tenth of the recorder's time). Blocks while the
/// writer's queue is full: with lossless topics that backpressure reaches the publishers
/// instead of dropping frames.
fn pump<T: Message>(
    sub: &mut Subscriber<T>,
    out: &mut Batcher,
    wrap: impl Fn(Framed<T>) -> Frame,
) -> Result<Option<u64>> {
    let mut n = 0;
    let mut received_ns = 0;
    while let Some(c) = sub.try_recv_checked()? {
        if n == 0 {
            received_ns = monotonic_ns();
        }
        n += 1;
        if let Some((header, message)) = c.ok() {
            let f = Framed {
                header,
                message,
                received_ns,
            };
            if !out.push(wrap(f)) {
                return Ok(None); // the writer is gone (it failed): nothing left to do
            }
        }
    }
    Ok(Some(n))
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

    /// One drain of every topic; `None` once the writer is gone.
    fn pass(&mut self, out: &mut Batcher) -> Result<Option<u64>> {
        let mut n = 0;
        n += or_done!(pump(&mut self.sensor, out, Frame::Sensor)?);
        n += or_done!(pump(&mut self.command, out, Frame::Command)?);
        n += or_done!(pump(&mut self.telemetry, out, |f| Frame::Telemetry(
            Box::new(f)
        ))?);
        n += or_done!(pump(&mut self.reference, out, Frame::Reference)?);
        n += or_done!(pump(&mut self.control, out, Frame::Control)?);
        for (i, st) in self.statuses.iter_mut().enumerate() {
            n += or_done!(pump(st, out, |f| Frame::Status(i, Box::new(f)))?);
        }
        Ok(Some(n))
    }

    /// All topics were empty: waits for the next frame on the busiest (sensor), for at most
    /// what is left of the hold of the frames collected, and hands them over when none comes.
    /// False once the writer is gone.
    fn idle(&mut self, out: &mut Batcher, held: Duration) -> Result<bool> {
        let wait = if out.is_empty() {
            IDLE
        } else {
            HOLD.saturating_sub(held)
        };
        Ok(
            match self.sensor.recv_checked_deadline(Instant::now() + wait)? {
                Some(c) => match c.ok() {
                    Some((header, message)) => out.push(Frame::Sensor(Framed {
                        header,
                        message,
                        received_ns: monotonic_ns(),
                    })),
                    None => true,
                },
                None => out.flush(),
            },
        )
    }

    /// The reader loop: drain every topic, sleep on the busiest (sensor) when all are empty,
    /// until `quit`; then one last pass.
    pub(crate) fn run(mut self, mut out: Batcher, quit: &AtomicBool) -> Result<()> {
        let mut reported = Instant::now();
        let mut last = [E2eCounters::default(); 5];
        while !quit.load(Ordering::Relaxed) {
            let Some(n) = self.pass(&mut out)? else {
                return Ok(());
            };
            // Hand over a full hold's frames; wait for the next frame on the busiest topic when
            // all are empty, handing over what is held when none comes.
            let held = out.held_since(Instant::now());
            if held >= HOLD && !out.flush() {
                return Ok(());
            }
            if n == 0 && !self.idle(&mut out, held)? {
                return Ok(());
            }
            if reported.elapsed() >= Duration::from_millis(50) {
                reported = Instant::now();
                let c = self.counters();
                if c != last {
                    last = c;
                    out.push(Frame::Counters(Box::new(c)));
                }
            }
        }
        if self.pass(&mut out)?.is_some() {
            out.push(Frame::Counters(Box::new(self.counters())));
            out.flush();
        }
        Ok(())
    }
}
