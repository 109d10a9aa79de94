//! [`FaultTransport`]: the decorator, its ports and its run-time [`FaultHandle`].

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, RwLock};
use std::time::{Duration, Instant};

use sbw_schemas::Topic;

use super::clock::{FaultClock, MonotonicClock};
use super::config::{ApplySide, FaultPlan};
use super::counters::{Counters, FaultCounts, TopicFaultCounts, bump};
use super::engine::Engine;
use super::error::FaultError;
use super::report::FaultReport;
use crate::error::BusError;
use crate::transport::{
    PublisherOptions, RawPublisher, RawSubscriber, SubscriberOptions, Transport,
};

const NAME: &str = "fault";

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// State shared by the transport, its ports and its handles.
#[derive(Debug)]
struct Shared {
    plan: RwLock<Arc<FaultPlan>>,
    generation: AtomicU64,
    enabled: AtomicBool,
    origin_ns: AtomicU64,
    clock: Arc<dyn FaultClock>,
    counters: Mutex<Vec<(String, ApplySide, Arc<Counters>)>>,
}

impl Shared {
    fn plan(&self) -> Arc<FaultPlan> {
        self.plan.read().unwrap_or_else(|p| p.into_inner()).clone()
    }

    fn counters_for(&self, topic: &Topic, side: ApplySide) -> Arc<Counters> {
        let mut all = lock(&self.counters);
        if let Some((_, _, c)) = all
            .iter()
            .find(|(t, s, _)| t == topic.as_str() && *s == side)
        {
            return c.clone();
        }
        let c = Arc::new(Counters::default());
        all.push((topic.as_str().to_owned(), side, c.clone()));
        c
    }

    fn engine(&self, topic: &Topic, side: ApplySide, max_len: usize) -> Engine {
        // generation first: a plan swapped in between is picked up at the next frame
        let generation = self.generation.load(Ordering::Acquire);
        let plan = self.plan();
        Engine::new(
            topic,
            side,
            &plan,
            generation,
            max_len,
            self.counters_for(topic, side),
        )
    }

    /// Brings `engine` up to date with the plan; returns whether faults are enabled.
    fn sync(&self, engine: &mut Engine) -> bool {
        let generation = self.generation.load(Ordering::Acquire);
        engine.refresh(generation, || self.plan());
        self.enabled.load(Ordering::Relaxed)
    }

    /// Brings `engine` up to date; returns (now, origin, enabled). The clock is read only
    /// here, so a pass-through port never reads it.
    fn refresh(&self, engine: &mut Engine) -> (u64, u64, bool) {
        let enabled = self.sync(engine);
        (
            self.clock.now_ns(),
            self.origin_ns.load(Ordering::Relaxed),
            enabled,
        )
    }
}

/// The fault-injection decorator: wraps any backend and implements [`Transport`] again.
///
/// Per topic, the first matching rule of the [`FaultPlan`] decides the faults and the side
/// where they apply (publisher or subscriber, see [`ApplySide`]). Every random decision comes
/// from a ChaCha8 stream seeded by (`seed`, topic name, fault index), so a run is reproducible
/// and one topic's faults do not depend on another's traffic. No background thread: held
/// frames are released by the port's next `publish` (publisher side) or by its receive calls
/// (subscriber side, which also wakes up at the release time within `recv_deadline`).
#[derive(Debug)]
pub struct FaultTransport {
    inner: Arc<dyn Transport>,
    shared: Arc<Shared>,
    /// Where [`FaultHandle::counts`] is written (JSON) when the transport is dropped.
    report: Option<std::path::PathBuf>,
}

/// A run-time handle on a [`FaultTransport`]: swap, enable or disable the plan, restart the
/// schedule, read the counters. Cheap to clone, usable from any thread.
#[derive(Debug, Clone)]
pub struct FaultHandle {
    shared: Arc<Shared>,
}

impl FaultTransport {
    /// Wraps `inner` with `plan` on the process's monotonic clock. The schedule starts now.
    pub fn new(inner: Arc<dyn Transport>, plan: FaultPlan) -> Result<FaultTransport, FaultError> {
        FaultTransport::with_clock(inner, plan, Arc::new(MonotonicClock))
    }

    /// Wraps `inner` with `plan` on a given clock (a [`super::ManualClock`] in tests, a
    /// simulation clock in lockstep runs). The schedule starts at the clock's current reading.
    pub fn with_clock(
        inner: Arc<dyn Transport>,
        plan: FaultPlan,
        clock: Arc<dyn FaultClock>,
    ) -> Result<FaultTransport, FaultError> {
        plan.validate()?;
        let origin = clock.now_ns();
        Ok(FaultTransport {
            inner,
            shared: Arc::new(Shared {
                plan: RwLock::new(Arc::new(plan)),
                generation: AtomicU64::new(0),
                enabled: AtomicBool::new(true),
                origin_ns: AtomicU64::new(origin),
                clock,
                counters: Mutex::new(Vec::new()),
            }),
            report: None,
        })
    }

    /// Writes the counters as a JSON [`super::FaultReport`] to `path` when the transport is
    /// dropped (the end of a node: `sbw faults` compares them with what receivers counted).
    /// A process killed by a signal writes nothing.
    pub fn report_to(mut self, path: std::path::PathBuf) -> FaultTransport {
        self.report = Some(path);
        self
    }

    /// The run-time handle.
    pub fn handle(&self) -> FaultHandle {
        FaultHandle {
            shared: self.shared.clone(),
        }
    }

    /// The wrapped backend.
    pub fn inner(&self) -> &Arc<dyn Transport> {
        &self.inner
    }
}

impl FaultHandle {
    /// Replaces the plan (validated first; on error the running plan stays). Ports recompile
    /// at their next frame; random streams restart from the new plan's seed, frames already
    /// held keep their release times. `hold_capacity` applies to ports created afterwards.
    pub fn set_plan(&self, plan: FaultPlan) -> Result<(), FaultError> {
        plan.validate()?;
        *self.shared.plan.write().unwrap_or_else(|p| p.into_inner()) = Arc::new(plan);
        self.shared.generation.fetch_add(1, Ordering::AcqRel);
        Ok(())
    }

    /// The running plan.
    pub fn plan(&self) -> Arc<FaultPlan> {
        self.shared.plan()
    }

    /// Switches every fault on or off (off: pure pass-through; held frames still leave on time).
    pub fn set_enabled(&self, enabled: bool) {
        self.shared.enabled.store(enabled, Ordering::Relaxed);
    }

    /// Whether faults are on.
    pub fn is_enabled(&self) -> bool {
        self.shared.enabled.load(Ordering::Relaxed)
    }

    /// Restarts the schedule: windows with `origin = "start"` count from now.
    pub fn restart_schedule(&self) {
        self.shared
            .origin_ns
            .store(self.shared.clock.now_ns(), Ordering::Relaxed);
    }

    /// Time since the schedule's origin [ns] (the `t` that windows are compared with when
    /// `origin = "start"`).
    pub fn schedule_time_ns(&self) -> u64 {
        self.shared
            .clock
            .now_ns()
            .saturating_sub(self.shared.origin_ns.load(Ordering::Relaxed))
    }

    /// Counters of every topic and side that has a port in this process, in creation order.
    pub fn counts(&self) -> Vec<TopicFaultCounts> {
        lock(&self.shared.counters)
            .iter()
            .map(|(topic, side, c)| TopicFaultCounts {
                topic: topic.clone(),
                side: *side,
                counts: c.snapshot(),
            })
            .collect()
    }

    /// Counters of one topic and side (zero if it has no port).
    pub fn counts_for(&self, topic: &Topic, side: ApplySide) -> FaultCounts {
        lock(&self.shared.counters)
            .iter()
            .find(|(t, s, _)| t == topic.as_str() && *s == side)
            .map(|(_, _, c)| c.snapshot())
            .unwrap_or_default()
    }

    /// Sets every counter to zero.
    pub fn reset_counts(&self) {
        for (_, _, c) in lock(&self.shared.counters).iter() {
            c.reset();
        }
    }
}

impl Drop for FaultTransport {
    fn drop(&mut self) {
        if let Some(path) = &self.report {
            let report = FaultReport {
                plan: self.handle().plan().as_ref().clone(),
                counts: self.handle().counts(),
            };
            // Drop cannot fail: a report that cannot be written is logged, not fatal.
            if let Err(e) = report.write(path) {
                tracing::error!("fault layer: writing {}: {e}", path.display());
            }
        }
    }
}

impl Transport for FaultTransport {
    fn name(&self) -> &'static str {
        NAME
    }

    fn publisher(
        &self,
        topic: &Topic,
        options: &PublisherOptions,
    ) -> Result<Box<dyn RawPublisher>, BusError> {
        let inner = self.inner.publisher(topic, options)?;
        Ok(Box::new(FaultPublisher {
            inner,
            engine: self
                .shared
                .engine(topic, ApplySide::Publisher, options.max_message_len),
            shared: self.shared.clone(),
            topic: topic.as_str().to_owned(),
            max_len: options.max_message_len,
        }))
    }

    fn subscriber(
        &self,
        topic: &Topic,
        options: &SubscriberOptions,
    ) -> Result<Box<dyn RawSubscriber>, BusError> {
        let inner = self.inner.subscriber(topic, options)?;
        Ok(Box::new(FaultSubscriber {
            inner,
            engine: self
                .shared
                .engine(topic, ApplySide::Subscriber, options.max_message_len),
            shared: self.shared.clone(),
            inbuf: vec![0; options.max_message_len],
        }))
    }
}

/// Publisher port: applies publisher-side faults, then publishes what is due.
#[derive(Debug)]
struct FaultPublisher {
    inner: Box<dyn RawPublisher>,
    engine: Engine,
    shared: Arc<Shared>,
    topic: String,
    max_len: usize,
}

impl RawPublisher for FaultPublisher {
    fn publish(&mut self, frame: &[u8]) -> Result<(), BusError> {
        BusError::check_frame_len(&self.topic, frame.len(), self.max_len)?;
        let enabled = self.shared.sync(&mut self.engine);
        if !self.engine.busy(enabled) {
            // pass-through: no copy, no clock read, no allocation
            bump(&self.engine.counters.frames_in);
            self.inner.publish(frame)?;
            bump(&self.engine.counters.frames_out);
            return Ok(());
        }
        let (now, origin, enabled) = self.shared.refresh(&mut self.engine);
        if self.engine.failing(now, origin, enabled) {
            return Err(self.engine.disconnected());
        }
        self.engine
            .process(now, origin, enabled, frame, frame.len());
        // Release everything due; the first backend error is returned after the ring is
        // drained of due frames (a frame the backend refused is lost, as on a real link).
        let mut result = Ok(());
        while let Some(i) = self.engine.ring.next_due(now) {
            let (bytes, _) = self.engine.ring.get(i);
            let r = self.inner.publish(bytes);
            self.engine.ring.remove(i);
            match r {
                Ok(()) => bump(&self.engine.counters.frames_out),
                Err(e) => {
                    if result.is_ok() {
                        result = Err(e);
                    }
                }
            }
        }
        result
    }

    fn has_subscribers(&self) -> Result<bool, BusError> {
        self.inner.has_subscribers()
    }
}

/// Subscriber port: applies subscriber-side faults to what the backend delivers and hands out
/// what is due.
#[derive(Debug)]
struct FaultSubscriber {
    inner: Box<dyn RawSubscriber>,
    engine: Engine,
    shared: Arc<Shared>,
    inbuf: Vec<u8>,
}

impl FaultSubscriber {
    fn take_due(&mut self, now: u64, buf: &mut [u8]) -> Option<usize> {
        let i = self.engine.ring.next_due(now)?;
        let (bytes, full) = self.engine.ring.get(i);
        let n = bytes.len().min(buf.len());
        buf[..n].copy_from_slice(&bytes[..n]);
        let reported = full.max(bytes.len());
        self.engine.ring.remove(i);
        bump(&self.engine.counters.frames_out);
        Some(reported)
    }

    /// Pulls every frame the backend has now through the engine; returns a due frame if any.
    fn pump(&mut self, buf: &mut [u8]) -> Result<Option<usize>, BusError> {
        loop {
            let (now, origin, enabled) = self.shared.refresh(&mut self.engine);
            if self.engine.failing(now, origin, enabled) {
                return Err(self.engine.disconnected());
            }
            if let Some(n) = self.take_due(now, buf) {
                return Ok(Some(n));
            }
            match self.inner.try_recv(&mut self.inbuf)? {
                Some(n) => {
                    let k = n.min(self.inbuf.len());
                    self.engine
                        .process(now, origin, enabled, &self.inbuf[..k], n);
                }
                None => return Ok(None),
            }
        }
    }

    fn passing_through(&mut self) -> bool {
        let enabled = self.shared.sync(&mut self.engine);
        !self.engine.busy(enabled)
    }

    fn counted(&self, r: Option<usize>) -> Option<usize> {
        if r.is_some() {
            bump(&self.engine.counters.frames_in);
            bump(&self.engine.counters.frames_out);
        }
        r
    }
}

impl RawSubscriber for FaultSubscriber {
    fn try_recv(&mut self, buf: &mut [u8]) -> Result<Option<usize>, BusError> {
        if self.passing_through() {
            let r = self.inner.try_recv(buf)?;
            return Ok(self.counted(r));
        }
        self.pump(buf)
    }

    fn recv_deadline(
        &mut self,
        buf: &mut [u8],
        deadline: Instant,
    ) -> Result<Option<usize>, BusError> {
        if self.passing_through() {
            let r = self.inner.recv_deadline(buf, deadline)?;
            return Ok(self.counted(r));
        }
        loop {
            if let Some(n) = self.pump(buf)? {
                return Ok(Some(n));
            }
            let real_now = Instant::now();
            if real_now >= deadline {
                return Ok(None);
            }
            // Sleep in the backend until a frame arrives, the next held frame is due, or the
            // deadline: no helper thread, and the deadline holds.
            let wake = match self.engine.ring.next_release() {
                Some(at) => {
                    let now = self.shared.clock.now_ns();
                    let wait = Duration::from_nanos(at.saturating_sub(now).max(1));
                    deadline.min(real_now + wait)
                }
                None => deadline,
            };
            if let Some(n) = self.inner.recv_deadline(&mut self.inbuf, wake)? {
                let (now, origin, enabled) = self.shared.refresh(&mut self.engine);
                let k = n.min(self.inbuf.len());
                self.engine
                    .process(now, origin, enabled, &self.inbuf[..k], n);
            }
        }
    }
}
