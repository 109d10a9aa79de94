//! In-process backend: deterministic delivery into per-subscriber ring buffers.
//!
//! `publish` copies the frame synchronously into the ring of every subscriber of the topic, so
//! delivery order is publication order and nothing depends on thread scheduling. Rings are
//! allocated when the subscriber is created (`queue_depth` slots of `max_message_len` bytes);
//! when a ring is full the oldest frame is overwritten (the receiver sees a counter gap).

use std::collections::HashMap;
use std::sync::{Arc, Condvar, Mutex, OnceLock, RwLock, Weak};
use std::time::Instant;

use sbw_schemas::Topic;

use crate::error::BusError;
use crate::transport::{
    PublisherOptions, RawPublisher, RawSubscriber, SubscriberOptions, Transport,
};

const NAME: &str = "inproc";

fn registry() -> &'static Mutex<HashMap<String, Weak<Domain>>> {
    static DOMAINS: OnceLock<Mutex<HashMap<String, Weak<Domain>>>> = OnceLock::new();
    DOMAINS.get_or_init(Default::default)
}

#[derive(Debug, Default)]
struct Domain {
    topics: Mutex<HashMap<String, Arc<TopicState>>>,
}

#[derive(Debug, Default)]
struct TopicState {
    subscribers: RwLock<Vec<Arc<Queue>>>,
}

#[derive(Debug)]
struct Ring {
    slots: Vec<Vec<u8>>,
    /// Full length of each stored frame (may exceed the slot when truncated).
    lens: Vec<usize>,
    head: usize,
    len: usize,
    waiters: usize,
    max_len: usize,
}

#[derive(Debug)]
struct Queue {
    ring: Mutex<Ring>,
    cond: Condvar,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    // A panic in another thread while holding the lock cannot leave a ring inconsistent
    // (every update is a few index assignments), so poisoning is ignored.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl Queue {
    fn new(depth: usize, max_len: usize) -> Queue {
        Queue {
            ring: Mutex::new(Ring {
                slots: (0..depth).map(|_| Vec::with_capacity(max_len)).collect(),
                lens: vec![0; depth],
                head: 0,
                len: 0,
                waiters: 0,
                max_len,
            }),
            cond: Condvar::new(),
        }
    }

    fn push(&self, frame: &[u8]) {
        let mut r = lock(&self.ring);
        let depth = r.slots.len();
        if r.len == depth {
            // Full: drop the oldest.
            r.head = (r.head + 1) % depth;
            r.len -= 1;
        }
        let idx = (r.head + r.len) % depth;
        let keep = frame.len().min(r.max_len);
        let slot = &mut r.slots[idx];
        slot.clear();
        slot.extend_from_slice(&frame[..keep]);
        r.lens[idx] = frame.len();
        r.len += 1;
        let wake = r.waiters > 0;
        drop(r);
        if wake {
            self.cond.notify_one();
        }
    }

    fn pop_locked(r: &mut Ring, buf: &mut [u8]) -> Option<usize> {
        if r.len == 0 {
            return None;
        }
        let idx = r.head;
        let slot = &r.slots[idx];
        let n = slot.len().min(buf.len());
        buf[..n].copy_from_slice(&slot[..n]);
        let full = r.lens[idx];
        r.head = (r.head + 1) % r.slots.len();
        r.len -= 1;
        Some(full)
    }
}

/// The in-process transport. Transports created with the same domain name share topics.
#[derive(Debug, Clone)]
pub struct InprocTransport {
    domain: Arc<Domain>,
}

impl InprocTransport {
    /// The process-wide domain `name` (created on first use, freed when its last user drops).
    pub fn new(name: &str) -> InprocTransport {
        let mut reg = lock(registry());
        reg.retain(|_, w| w.strong_count() > 0);
        if let Some(d) = reg.get(name).and_then(Weak::upgrade) {
            return InprocTransport { domain: d };
        }
        let d = Arc::new(Domain::default());
        reg.insert(name.to_owned(), Arc::downgrade(&d));
        InprocTransport { domain: d }
    }

    /// A private domain no other transport can join.
    pub fn isolated() -> InprocTransport {
        InprocTransport {
            domain: Arc::new(Domain::default()),
        }
    }

    fn topic(&self, topic: &Topic) -> Arc<TopicState> {
        lock(&self.domain.topics)
            .entry(topic.as_str().to_owned())
            .or_default()
            .clone()
    }
}

impl Transport for InprocTransport {
    fn name(&self) -> &'static str {
        NAME
    }

    fn publisher(
        &self,
        topic: &Topic,
        options: &PublisherOptions,
    ) -> Result<Box<dyn RawPublisher>, BusError> {
        Ok(Box::new(InprocPublisher {
            state: self.topic(topic),
            topic: topic.as_str().to_owned(),
            max_len: options.max_message_len,
        }))
    }

    fn subscriber(
        &self,
        topic: &Topic,
        options: &SubscriberOptions,
    ) -> Result<Box<dyn RawSubscriber>, BusError> {
        let state = self.topic(topic);
        let queue = Arc::new(Queue::new(
            options.queue_depth.max(1),
            options.max_message_len,
        ));
        state
            .subscribers
            .write()
            .unwrap_or_else(|p| p.into_inner())
            .push(queue.clone());
        Ok(Box::new(InprocSubscriber { state, queue }))
    }
}

#[derive(Debug)]
struct InprocPublisher {
    state: Arc<TopicState>,
    topic: String,
    max_len: usize,
}

impl RawPublisher for InprocPublisher {
    fn publish(&mut self, frame: &[u8]) -> Result<(), BusError> {
        BusError::check_frame_len(&self.topic, frame.len(), self.max_len)?;
        let subs = self
            .state
            .subscribers
            .read()
            .unwrap_or_else(|p| p.into_inner());
        for q in subs.iter() {
            q.push(frame);
        }
        Ok(())
    }

    fn has_subscribers(&self) -> Result<bool, BusError> {
        Ok(!self
            .state
            .subscribers
            .read()
            .unwrap_or_else(|p| p.into_inner())
            .is_empty())
    }
}

#[derive(Debug)]
struct InprocSubscriber {
    state: Arc<TopicState>,
    queue: Arc<Queue>,
}

impl RawSubscriber for InprocSubscriber {
    fn try_recv(&mut self, buf: &mut [u8]) -> Result<Option<usize>, BusError> {
        Ok(Queue::pop_locked(&mut lock(&self.queue.ring), buf))
    }

    fn recv_deadline(
        &mut self,
        buf: &mut [u8],
        deadline: Instant,
    ) -> Result<Option<usize>, BusError> {
        let mut r = lock(&self.queue.ring);
        loop {
            if let Some(n) = Queue::pop_locked(&mut r, buf) {
                return Ok(Some(n));
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            r.waiters += 1;
            let (g, _) = self
                .queue
                .cond
                .wait_timeout(r, deadline - now)
                .unwrap_or_else(|p| p.into_inner());
            r = g;
            r.waiters -= 1;
        }
    }
}

impl Drop for InprocSubscriber {
    fn drop(&mut self) {
        self.state
            .subscribers
            .write()
            .unwrap_or_else(|p| p.into_inner())
            .retain(|q| !Arc::ptr_eq(q, &self.queue));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::WaitStrategy;
    use sbw_schemas::Signal;
    use std::time::Duration;

    fn opts(depth: usize) -> (PublisherOptions, SubscriberOptions) {
        (
            PublisherOptions {
                max_message_len: 8,
                control_path: true,
                never_block: false,
            },
            SubscriberOptions {
                max_message_len: 8,
                queue_depth: depth,
                wait: WaitStrategy::Block,
                lossless: false,
            },
        )
    }

    #[test]
    fn fan_out_in_order_and_overflow_drops_oldest() {
        let t = InprocTransport::isolated();
        let topic = Topic::new("r", Signal::Sensor).unwrap();
        let (po, so) = opts(3);
        let mut p = t.publisher(&topic, &po).unwrap();
        assert!(!p.has_subscribers().unwrap());
        let mut a = t.subscriber(&topic, &so).unwrap();
        let mut b = t.subscriber(&topic, &so).unwrap();
        assert!(p.has_subscribers().unwrap());
        for i in 0..5u8 {
            p.publish(&[i; 2]).unwrap();
        }
        let mut buf = [0u8; 8];
        for sub in [&mut a, &mut b] {
            for want in 2..5u8 {
                assert_eq!(sub.try_recv(&mut buf).unwrap(), Some(2));
                assert_eq!(&buf[..2], &[want; 2]);
            }
            assert_eq!(sub.try_recv(&mut buf).unwrap(), None);
        }
        assert!(matches!(
            p.publish(&[0; 9]),
            Err(BusError::MessageTooLarge { len: 9, max: 8, .. })
        ));
        drop(a);
        drop(b);
        assert!(!p.has_subscribers().unwrap());
    }

    #[test]
    fn truncates_to_the_callers_buffer_and_reports_full_length() {
        let t = InprocTransport::isolated();
        let topic = Topic::new("r", Signal::Sensor).unwrap();
        let (po, so) = opts(2);
        let mut p = t.publisher(&topic, &po).unwrap();
        let mut s = t.subscriber(&topic, &so).unwrap();
        p.publish(&[1, 2, 3, 4, 5]).unwrap();
        let mut small = [0u8; 3];
        assert_eq!(s.try_recv(&mut small).unwrap(), Some(5));
        assert_eq!(small, [1, 2, 3]);
    }

    #[test]
    fn named_domains_are_shared_and_isolated_ones_are_not() {
        let topic = Topic::new("r", Signal::Command).unwrap();
        let (po, so) = opts(2);
        let name = format!("test-{}", std::process::id());
        let t1 = InprocTransport::new(&name);
        let t2 = InprocTransport::new(&name);
        let t3 = InprocTransport::isolated();
        let mut s2 = t2.subscriber(&topic, &so).unwrap();
        let mut s3 = t3.subscriber(&topic, &so).unwrap();
        t1.publisher(&topic, &po).unwrap().publish(&[7]).unwrap();
        let mut buf = [0u8; 8];
        assert_eq!(s2.try_recv(&mut buf).unwrap(), Some(1));
        assert_eq!(s3.try_recv(&mut buf).unwrap(), None);
    }

    #[test]
    fn blocking_receive_wakes_up_and_times_out() {
        let t = InprocTransport::isolated();
        let topic = Topic::new("r", Signal::Sensor).unwrap();
        let (po, so) = opts(4);
        let mut s = t.subscriber(&topic, &so).unwrap();
        let mut p = t.publisher(&topic, &po).unwrap();
        let mut buf = [0u8; 8];
        let got = s
            .recv_deadline(&mut buf, Instant::now() + Duration::from_millis(20))
            .unwrap();
        assert_eq!(got, None);
        let h = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(20));
            p.publish(&[9, 9]).unwrap();
        });
        let got = s
            .recv_deadline(&mut buf, Instant::now() + Duration::from_secs(10))
            .unwrap();
        assert_eq!(got, Some(2));
        h.join().unwrap();
    }
}
