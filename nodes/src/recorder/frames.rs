//! What the reader thread hands to the writer: a received message with its header and
//! reception time, or the end-to-end counts so far, in batches.

use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::time::{Duration, Instant};

use sbw_schemas::{
    ActuatorCommand, Control, ControllerTelemetry, E2eCounters, Header, NodeStatus,
    ReferenceSample, SensorSample,
};

/// A received message with its header and reception time.
#[derive(Debug, Clone)]
pub(crate) struct Framed<T> {
    pub header: Header,
    pub message: T,
    /// CLOCK_MONOTONIC at reception (the MCAP log time).
    pub received_ns: u64,
}

/// What the reader thread hands to the writer. The variants of every step are inline; the
/// large ones that come at most once in ten steps (telemetry, statuses, counters) are boxed,
/// so that the frames of every step are a third of the size to move.
#[derive(Debug)]
pub(crate) enum Frame {
    Sensor(Framed<SensorSample>),
    Command(Framed<ActuatorCommand>),
    Reference(Framed<ReferenceSample>),
    Telemetry(Box<Framed<ControllerTelemetry>>),
    Control(Framed<Control>),
    /// Status of node `.0` (index into `recorder.nodes`).
    Status(usize, Box<Framed<NodeStatus>>),
    /// E2E counts of the data and control topics so far, in [`TOPICS`] order.
    Counters(Box<[E2eCounters; 5]>),
}

/// The data and control topics, in the order of their counters.
pub(crate) const TOPICS: [&str; 5] = ["sensor", "command", "reference", "telemetry", "control"];

/// Frames per batch between the reader and the writer: one hand-over (and at most one wake-up of
/// the writer) per batch instead of per frame.
pub(crate) const BATCH: usize = 64;

/// The reader's end of the queue: frames are collected into batches, and the writer hands the
/// emptied batches back, so that the steady state allocates nothing.
#[derive(Debug)]
pub(crate) struct Batcher {
    batch: Vec<Frame>,
    /// When the first frame of `batch` came.
    since: Option<Instant>,
    size: usize,
    tx: SyncSender<Vec<Frame>>,
    spare: Receiver<Vec<Frame>>,
}

/// The writer's end: full batches in, empty ones back.
#[derive(Debug)]
pub(crate) struct Batches {
    pub rx: Receiver<Vec<Frame>>,
    spare: SyncSender<Vec<Frame>>,
}

/// A queue of at most about `frames` frames (whole batches, at least one) from a [`Batcher`] to
/// its [`Batches`].
pub(crate) fn batch_queue(frames: usize) -> (Batcher, Batches) {
    let size = frames.clamp(1, BATCH);
    let slots = frames.div_ceil(size).max(1);
    let (tx, rx) = sync_channel(slots);
    let (spare_tx, spare) = sync_channel(slots + 2);
    (
        Batcher {
            batch: Vec::with_capacity(size),
            since: None,
            size,
            tx,
            spare,
        },
        Batches {
            rx,
            spare: spare_tx,
        },
    )
}

impl Batcher {
    /// Adds a frame; hands the batch over once it is full. False once the writer is gone.
    pub fn push(&mut self, frame: Frame) -> bool {
        if self.batch.is_empty() {
            self.since = Some(Instant::now());
        }
        self.batch.push(frame);
        self.batch.len() < self.size || self.flush()
    }

    /// Hands over what is collected (waiting while the queue is full). False once the writer is
    /// gone.
    pub fn flush(&mut self) -> bool {
        if self.batch.is_empty() {
            return true;
        }
        self.since = None;
        let next = self
            .spare
            .try_recv()
            .unwrap_or_else(|_| Vec::with_capacity(self.size));
        self.tx
            .send(std::mem::replace(&mut self.batch, next))
            .is_ok()
    }

    /// Whether nothing is collected.
    pub fn is_empty(&self) -> bool {
        self.batch.is_empty()
    }

    /// How long the oldest frame collected has waited (zero with none).
    pub fn held_since(&self, now: Instant) -> Duration {
        self.since
            .map_or(Duration::ZERO, |t| now.saturating_duration_since(t))
    }
}

impl Batches {
    /// Gives an emptied batch back to the reader (dropped if the reader has enough).
    pub fn recycle(&self, mut batch: Vec<Frame>) {
        batch.clear();
        let _ = self.spare.try_send(batch);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn counters(n: u64) -> Frame {
        let mut c = [E2eCounters::default(); 5];
        c[0].ok = n;
        Frame::Counters(Box::new(c))
    }

    fn numbers(batch: &[Frame]) -> Vec<u64> {
        batch
            .iter()
            .map(|f| match f {
                Frame::Counters(c) => c[0].ok,
                _ => u64::MAX,
            })
            .collect()
    }

    #[test]
    fn frames_arrive_in_order_in_full_batches_and_the_rest_on_flush() {
        let (mut tx, rx) = batch_queue(3 * BATCH);
        for i in 0..(BATCH as u64 + 5) {
            assert!(tx.push(counters(i)));
        }
        let first = rx.rx.try_recv().expect("a full batch is handed over");
        assert_eq!(numbers(&first), (0..BATCH as u64).collect::<Vec<_>>());
        assert!(rx.rx.try_recv().is_err(), "the rest waits for its batch");
        assert!(tx.held_since(Instant::now()) < Duration::from_secs(60));
        assert!(tx.flush());
        let rest = rx.rx.try_recv().expect("flushed");
        assert_eq!(
            numbers(&rest),
            (BATCH as u64..BATCH as u64 + 5).collect::<Vec<_>>()
        );
        assert!(tx.is_empty());
        assert_eq!(tx.held_since(Instant::now()), Duration::ZERO);
        assert!(tx.flush(), "flushing nothing hands nothing over");
        assert!(rx.rx.try_recv().is_err());
    }

    #[test]
    fn emptied_batches_come_back_and_a_gone_writer_is_reported() {
        let (mut tx, rx) = batch_queue(2);
        assert!(tx.push(counters(1)));
        assert!(
            tx.push(counters(2)),
            "a batch of two is full and handed over"
        );
        let b = rx.rx.try_recv().expect("handed over");
        let ptr = b.as_ptr();
        rx.recycle(b);
        assert!(tx.push(counters(3)));
        assert!(tx.push(counters(4)));
        let again = rx.rx.try_recv().expect("handed over");
        assert_eq!(numbers(&again), vec![3, 4]);
        assert!(tx.push(counters(5)));
        assert!(tx.push(counters(6)));
        let third = rx.rx.try_recv().expect("handed over");
        assert_eq!(numbers(&third), vec![5, 6]);
        assert_eq!(third.as_ptr(), ptr, "the recycled batch is used again");
        drop(rx);
        assert!(tx.push(counters(7)));
        assert!(!tx.push(counters(8)), "the writer is gone");
    }
}
