//! The node API and the loop around it.
//!
//! A node is a struct that implements [`Node`]: it opens its own ports on the runtime's bus,
//! then the [`Runtime`] owns everything around its work (in the spirit of copper-rs's tasks,
//! dora's node API and ros2_control's controller manager):
//!
//! 1. `Ready` is announced (and repeated every heartbeat): the node's subscribers exist, so
//!    nothing published to it from now on is lost;
//! 2. the start: at once, or when the nodes it waits for announced Ready (and, with
//!    [`StartPolicy::Control`], a `Control::Start` came); meanwhile other control messages go
//!    to [`Node::on_control`];
//! 3. [`Node::start`], then `Running` and [`Node::step`] until the node finishes, a control
//!    message makes it finish, or SIGINT / SIGTERM set the stop flag; between two steps the
//!    runtime reads the control topic and publishes the heartbeat;
//! 4. [`Node::finish`] on **every** exit path (finished, stopped, failed), then `Stopped` (or
//!    `Fault` after a failure).
//!
//! A step must return by [`Ctx::until`] (at most [`POLL`] away), so that control messages and
//! heartbeats are never held up for longer.

use std::time::{Duration, Instant};

use sbw_bus::{Bus, Subscriber};
use sbw_schemas::{Control, ControlCommand, NodeRole, NodeState, NodeStatus, Topic};

use crate::error::NodeError;
use crate::header::{NodeHeader, Start, StartPolicy};
use crate::realtime::Applied;
use crate::signals::StopFlag;
use crate::status::StatusReporter;

/// The longest a step may run before the runtime reads the control topic again.
pub const POLL: Duration = Duration::from_millis(20);

/// What a step or a control message asks of the runtime.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flow {
    /// Go on.
    Continue,
    /// The node is done: finish it.
    Finish,
}

/// How a run ended, as [`Node::finish`] is told.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Exit {
    /// The node finished its work ([`Flow::Finish`] from a step).
    Finished,
    /// A control message or a signal stopped it (before or after the start).
    Stopped,
    /// A step (or the start) failed.
    Failed,
}

/// What a node does. The runtime owns the loop around it (see the module docs).
pub trait Node {
    /// What a finished run returns.
    type Report;

    /// Called once, after the start and before the first step (e.g. wait for subscribers).
    /// `by_control`: the start was a `Control::Start`.
    fn start(&mut self, ctx: &mut Ctx<'_>, by_control: bool) -> Result<Flow, NodeError> {
        let _ = (ctx, by_control);
        Ok(Flow::Continue)
    }

    /// One unit of work; returns by [`Ctx::until`].
    fn step(&mut self, ctx: &mut Ctx<'_>) -> Result<Flow, NodeError>;

    /// A control message addressed to this node (or to every node). Default: Stop and EStop
    /// finish the node, the rest is ignored.
    fn on_control(
        &mut self,
        command: ControlCommand,
        ctx: &mut Ctx<'_>,
    ) -> Result<Flow, NodeError> {
        let _ = ctx;
        Ok(match command {
            ControlCommand::Stop | ControlCommand::EStop => Flow::Finish,
            _ => Flow::Continue,
        })
    }

    /// Fills the counters of the status before it is published (state and heartbeat are the
    /// runtime's).
    fn status(&self, status: &mut NodeStatus) {
        let _ = status;
    }

    /// Called once on every exit path; returns the report.
    fn finish(&mut self, ctx: &mut Ctx<'_>, exit: Exit) -> Result<Self::Report, NodeError>;
}

/// What a node sees of the runtime during a call.
#[derive(Debug)]
pub struct Ctx<'a> {
    bus: &'a Bus,
    header: &'a NodeHeader,
    until: Instant,
    state: NodeState,
    sim_time_ns: u64,
}

impl Ctx<'_> {
    /// The bus.
    pub fn bus(&self) -> &Bus {
        self.bus
    }

    /// The node's header (name, rig, node id).
    pub fn header(&self) -> &NodeHeader {
        self.header
    }

    /// When the call must return at the latest.
    #[inline]
    pub fn until(&self) -> Instant {
        self.until
    }

    /// The state the runtime will report.
    pub fn state(&self) -> NodeState {
        self.state
    }

    /// Reports `state` from now on (published at once when it changes).
    #[inline]
    pub fn set_state(&mut self, state: NodeState) {
        self.state = state;
    }

    /// The simulation time shown in the status headers (progress of a run).
    #[inline]
    pub fn set_sim_time(&mut self, ns: u64) {
        self.sim_time_ns = ns;
    }
}

/// A node's bus, status and control topic, and the loop around a [`Node`].
#[derive(Debug)]
pub struct Runtime {
    header: NodeHeader,
    bus: Bus,
    status: StatusReporter,
    control: Subscriber<Control>,
    stop: StopFlag,
    /// FOREIGN frames counted at the last status, and when their count last grew.
    foreign: u64,
    foreign_at: Option<Instant>,
    /// The real-time settings in force.
    realtime: Applied,
}

impl Runtime {
    /// Opens the bus of `header` and the node's status and control topics.
    pub fn open(header: &NodeHeader, role: NodeRole, stop: StopFlag) -> Result<Self, NodeError> {
        header.validate()?;
        // Before the bus starts its threads: they inherit the affinity.
        let realtime = header.realtime.apply_process()?;
        let bus = Bus::new(&header.bus, header.node_id)?;
        let control = header.subscriber::<Control>(&bus)?;
        let status =
            StatusReporter::new(&bus, &header.rig, &header.name, role, header.heartbeat())?;
        Ok(Self {
            header: header.clone(),
            bus,
            status,
            control,
            stop,
            foreign: 0,
            foreign_at: None,
            realtime,
        })
    }

    /// The bus, for the node's own ports.
    pub fn bus(&self) -> &Bus {
        &self.bus
    }

    /// The node's header.
    pub fn header(&self) -> &NodeHeader {
        &self.header
    }

    /// Runs `node` through its whole life (see the module docs): the report and how it ended.
    pub fn run<N: Node>(
        &mut self,
        node: &mut N,
        start: &Start,
    ) -> Result<(N::Report, Exit), NodeError> {
        let mut state = NodeState::Ready;
        let mut sim = 0;
        self.status.set_state(NodeState::Ready, 0)?;
        let outcome = self.life(node, start, &mut state, &mut sim);
        let exit = match &outcome {
            Ok(exit) => *exit,
            Err(_) => Exit::Failed,
        };
        let mut ctx = self.ctx(state, sim, Instant::now() + POLL);
        let report = node.finish(&mut ctx, exit);
        let sim = ctx.sim_time_ns;
        node.status(self.status.status_mut());
        self.add_control_counters();
        let last = if exit == Exit::Failed || report.is_err() {
            NodeState::Fault
        } else {
            NodeState::Stopped
        };
        self.status.set_state(last, sim)?;
        outcome?;
        Ok((report?, exit))
    }

    fn ctx(&self, state: NodeState, sim_time_ns: u64, until: Instant) -> Ctx<'_> {
        Ctx {
            bus: &self.bus,
            header: &self.header,
            until,
            state,
            sim_time_ns,
        }
    }

    /// Start, then steps until the end; the state and sim time as they stand at the end.
    fn life<N: Node>(
        &mut self,
        node: &mut N,
        start: &Start,
        state: &mut NodeState,
        sim: &mut u64,
    ) -> Result<Exit, NodeError> {
        let Some(by_control) = self.wait_for_start(node, start, state)? else {
            return Ok(Exit::Stopped);
        };
        self.realtime.priority = self.header.realtime.apply_thread()?;
        if self.header.realtime.is_set() {
            tracing::info!(
                priority = ?self.realtime.priority,
                locked = self.realtime.locked,
                cpus = ?self.realtime.cpus,
                nice = ?self.realtime.nice,
                "real-time settings in force"
            );
        }
        let mut ctx = self.ctx(NodeState::Running, 0, Instant::now() + POLL);
        let flow = node.start(&mut ctx, by_control);
        let started_state = ctx.state;
        if flow? == Flow::Finish {
            return Ok(Exit::Finished);
        }
        *state = started_state;
        self.status.set_state(started_state, 0)?;
        loop {
            if self.stop.is_set() {
                return Ok(Exit::Stopped);
            }
            if self.dispatch_control(node, state, sim)? == Flow::Finish {
                return Ok(Exit::Stopped);
            }
            let now = Instant::now();
            let until = (now + POLL).min(self.status.next_due().max(now));
            let mut ctx = self.ctx(*state, *sim, until);
            let flow = node.step(&mut ctx);
            (*state, *sim) = (ctx.state, ctx.sim_time_ns);
            self.after_call(node, *state, *sim)?;
            if flow? == Flow::Finish {
                return Ok(Exit::Finished);
            }
        }
    }

    /// Publishes the status when the node changed its state or the heartbeat is due.
    fn after_call<N: Node>(
        &mut self,
        node: &N,
        state: NodeState,
        sim_time_ns: u64,
    ) -> Result<(), NodeError> {
        let now = Instant::now();
        let shown = self.shown(state);
        if shown != self.status.state() || self.status.due(now) {
            node.status(self.status.status_mut());
            self.add_control_counters();
            self.watch_foreign(now);
            self.status.status_mut().state = self.shown(state);
            self.status.publish(now, sim_time_ns)?;
        }
        Ok(())
    }

    /// The state to report: a running node that refuses frames of a second publisher on its
    /// control path reports Degraded while they keep coming.
    fn shown(&self, state: NodeState) -> NodeState {
        match (state, self.foreign_at) {
            (NodeState::Running, Some(_)) => NodeState::Degraded,
            _ => state,
        }
    }

    /// Notes FOREIGN frames since the last status (a second live publisher on a control-path
    /// topic): a log line when they start and when they stop.
    fn watch_foreign(&mut self, now: Instant) {
        let foreign = self.status.status().e2e.foreign;
        if foreign > self.foreign {
            if self.foreign_at.is_none() {
                tracing::warn!(
                    node = %self.header.name,
                    refused = foreign - self.foreign,
                    "frames from a source this node is not pinned to (a second publisher on a \
                     control-path topic, or one masquerading as a peer): refused; Degraded"
                );
            }
            self.foreign = foreign;
            self.foreign_at = Some(now);
        } else if self
            .foreign_at
            .is_some_and(|at| now.saturating_duration_since(at) > 2 * self.header.heartbeat())
        {
            tracing::info!(node = %self.header.name, "no more foreign frames");
            self.foreign_at = None;
        }
    }

    fn add_control_counters(&mut self) {
        let c = *self.control.counters();
        self.status.status_mut().e2e.add(&c);
    }

    /// Hands every control message addressed to this node to it; Finish when one asks.
    fn dispatch_control<N: Node>(
        &mut self,
        node: &mut N,
        state: &mut NodeState,
        sim: &mut u64,
    ) -> Result<Flow, NodeError> {
        while let Some(c) = self.control.try_recv()? {
            if !addressed(&c.message, self.header.node_id) {
                continue;
            }
            let mut ctx = self.ctx(*state, *sim, Instant::now() + POLL);
            let flow = node.on_control(c.message.command, &mut ctx);
            *state = ctx.state;
            self.after_call(node, *state, *sim)?;
            if flow? == Flow::Finish {
                return Ok(Flow::Finish);
            }
        }
        Ok(Flow::Continue)
    }

    /// Waits for the start of `start`: `Some(by_control)`, or None when stopped first.
    fn wait_for_start<N: Node>(
        &mut self,
        node: &mut N,
        start: &Start,
        state: &mut NodeState,
    ) -> Result<Option<bool>, NodeError> {
        if start.policy == StartPolicy::Immediately {
            return Ok(Some(false));
        }
        let mut peers = Vec::new();
        for n in &start.wait_for {
            let topic = Topic::status(&self.header.rig, n)?;
            peers.push((n.clone(), self.bus.subscriber::<NodeStatus>(&topic)?, false));
        }
        let deadline = Instant::now() + start.timeout;
        let mut started = false;
        loop {
            if self.stop.is_set() {
                return Ok(None);
            }
            match self.start_control(node, state)? {
                StartSignal::Stop => return Ok(None),
                StartSignal::Start => started = true,
                StartSignal::None => {}
            }
            for (_, sub, ready) in &mut peers {
                while let Some(s) = sub.try_recv()? {
                    *ready |= peer_up(s.message.state);
                }
            }
            let peers_ready = peers.iter().all(|(_, _, r)| *r);
            if peers_ready && (started || start.policy == StartPolicy::Ready) {
                return Ok(Some(started));
            }
            let now = Instant::now();
            if now >= deadline {
                let missing: Vec<&str> = peers
                    .iter()
                    .filter(|(_, _, r)| !*r)
                    .map(|(n, _, _)| n.as_str())
                    .collect();
                return Err(NodeError::StartTimeout {
                    timeout_s: start.timeout.as_secs_f64(),
                    detail: format!(
                        "start = {:?}; start received: {started}; not ready: {missing:?}",
                        start.policy
                    ),
                });
            }
            self.status.tick(now, 0)?;
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Reads the control topic before the start: Start and Stop decide, the rest goes to the
    /// node (an operator may enable or e-stop a rig before it runs).
    fn start_control<N: Node>(
        &mut self,
        node: &mut N,
        state: &mut NodeState,
    ) -> Result<StartSignal, NodeError> {
        let mut signal = StartSignal::None;
        while let Some(c) = self.control.try_recv()? {
            if !addressed(&c.message, self.header.node_id) {
                continue;
            }
            match c.message.command {
                ControlCommand::Start => signal = StartSignal::Start,
                ControlCommand::Stop => return Ok(StartSignal::Stop),
                other => {
                    let mut ctx = self.ctx(*state, 0, Instant::now() + POLL);
                    let flow = node.on_control(other, &mut ctx);
                    *state = ctx.state;
                    self.after_call(node, *state, 0)?;
                    if flow? == Flow::Finish {
                        return Ok(StartSignal::Stop);
                    }
                }
            }
        }
        Ok(signal)
    }
}

enum StartSignal {
    None,
    Start,
    Stop,
}

/// Whether a control message is for the node with source id `node_id`.
#[inline]
pub fn addressed(c: &Control, node_id: u32) -> bool {
    c.target.is_none_or(|t| t == node_id)
}

/// Whether a peer in `state` is up for a node that waits for it: subscribed and answering. A
/// node restarted into a running graph finds its peers Running, or Degraded or in SafeState
/// (they missed its inputs while it was gone); starting or stopping peers, and failed ones, are
/// not up.
fn peer_up(state: NodeState) -> bool {
    matches!(
        state,
        NodeState::Ready | NodeState::Running | NodeState::Degraded | NodeState::SafeState
    )
}
