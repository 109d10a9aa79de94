//! Round trips over raw iceoryx2: publish-subscribe of byte slices, an event service to wake a
//! blocked side; no frame, no checks.

use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;

use super::exchange::{frame_len, round_trips, spawn_pong, timeout_err, unique, with_pong};
use super::report::BenchOptions;
use crate::config::WaitStrategy;
use crate::error::BusError;

fn iox_node() -> Result<Node<ipc::Service>, BusError> {
    crate::iox2::node::init_logging();
    NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| BusError::backend("iceoryx2", "-", "raw node", format!("{e:?}")))
}

/// Raw iceoryx2 ports of one side: publisher + notifier on `out`, subscriber (+ listener) on `inp`.
struct RawIox {
    publisher: iceoryx2::port::publisher::Publisher<ipc::Service, [u8], ()>,
    notifier: Option<iceoryx2::port::notifier::Notifier<ipc::Service>>,
    subscriber: iceoryx2::port::subscriber::Subscriber<ipc::Service, [u8], ()>,
    listener: Option<iceoryx2::port::listener::Listener<ipc::Service>>,
    out_service:
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [u8], ()>,
    _keep: Vec<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>>,
    _in_service:
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, [u8], ()>,
    _node: Node<ipc::Service>,
}

fn e<T: std::fmt::Debug>(what: &'static str) -> impl FnOnce(T) -> BusError {
    move |err| BusError::backend("iceoryx2", "-", what, format!("{err:?}"))
}

impl RawIox {
    fn new(out: &str, inp: &str, len: usize, wait: WaitStrategy) -> Result<RawIox, BusError> {
        let node = iox_node()?;
        let svc = |name: &str| -> Result<_, BusError> {
            let name = ServiceName::new(name).map_err(e("name"))?;
            node.service_builder(&name)
                .publish_subscribe::<[u8]>()
                .subscriber_max_buffer_size(64)
                .history_size(0)
                .enable_safe_overflow(true)
                .open_or_create()
                .map_err(e("service"))
        };
        let evt = |name: &str| -> Result<_, BusError> {
            let name = ServiceName::new(name).map_err(e("name"))?;
            node.service_builder(&name)
                .event()
                .open_or_create()
                .map_err(e("event service"))
        };
        let out_service = svc(out)?;
        let in_service = svc(inp)?;
        let publisher = out_service
            .publisher_builder()
            .initial_max_slice_len(len)
            .allocation_strategy(AllocationStrategy::Static)
            .create()
            .map_err(e("publisher"))?;
        let subscriber = in_service
            .subscriber_builder()
            .buffer_size(64)
            .create()
            .map_err(e("subscriber"))?;
        let mut keep = Vec::new();
        let (notifier, listener) = if wait.may_block() {
            let out_evt = evt(out)?;
            let in_evt = evt(inp)?;
            let n = out_evt.notifier_builder().create().map_err(e("notifier"))?;
            let l = in_evt.listener_builder().create().map_err(e("listener"))?;
            keep.push(out_evt);
            keep.push(in_evt);
            (Some(n), Some(l))
        } else {
            (None, None)
        };
        Ok(RawIox {
            publisher,
            notifier,
            subscriber,
            listener,
            out_service,
            _keep: keep,
            _in_service: in_service,
            _node: node,
        })
    }

    fn send(&self, data: &[u8]) -> Result<(), BusError> {
        let s = self
            .publisher
            .loan_slice_uninit(data.len())
            .map_err(e("loan"))?;
        s.write_from_slice(data).send().map_err(e("send"))?;
        if let Some(n) = &self.notifier {
            n.notify().map_err(e("notify"))?;
        }
        Ok(())
    }

    /// Waits for one sample with `wait`; copies it into `buf`.
    fn recv(
        &self,
        buf: &mut [u8],
        wait: WaitStrategy,
        deadline: Instant,
    ) -> Result<bool, BusError> {
        let mut spins = match wait {
            WaitStrategy::SpinThenBlock { spins } => spins,
            _ => 0,
        };
        loop {
            if let Some(s) = self.subscriber.receive().map_err(e("receive"))? {
                let p = s.payload();
                let k = p.len().min(buf.len());
                buf[..k].copy_from_slice(&p[..k]);
                return Ok(true);
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(false);
            }
            match (&self.listener, wait) {
                (_, WaitStrategy::Spin) => std::hint::spin_loop(),
                (Some(_), WaitStrategy::SpinThenBlock { .. }) if spins > 0 => {
                    spins -= 1;
                    std::hint::spin_loop();
                }
                (Some(l), _) => {
                    let left = crate::iox2::node::listener_timeout(deadline - now);
                    l.timed_wait(|_| {}, left).map_err(e("wait"))?;
                }
                (None, _) => std::hint::spin_loop(),
            }
        }
    }

    fn connected(&self) -> bool {
        self.out_service.dynamic_config().number_of_subscribers() > 0
    }
}

/// Round trips over raw iceoryx2 ports (default `ipc` service), frames of our length.
pub(super) fn raw_iceoryx2(
    wait: WaitStrategy,
    n: usize,
    opts: &BenchOptions,
) -> Result<Vec<u64>, BusError> {
    let id = unique();
    let (ping, pong) = (format!("sbwbench/{id}/ping"), format!("sbwbench/{id}/pong"));
    let len = frame_len();
    let me = RawIox::new(&ping, &pong, len, wait)?;
    let (p2, q2) = (ping.clone(), pong.clone());
    let pong_side = spawn_pong(move |stop, ready| {
        let side = RawIox::new(&q2, &p2, len, wait)?;
        let deadline = Instant::now() + Duration::from_secs(10);
        while !side.connected() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(1));
        }
        let _ = ready.send(Ok(()));
        let mut buf = vec![0u8; len];
        while !stop.load(Ordering::Relaxed) {
            if side.recv(&mut buf, wait, Instant::now() + Duration::from_millis(20))? {
                side.send(&buf)?;
            }
        }
        Ok(())
    })?;
    with_pong(pong_side, || {
        let deadline = Instant::now() + Duration::from_secs(10);
        while !me.connected() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(1));
        }
        let data = vec![0x5au8; len];
        let mut buf = vec![0u8; len];
        round_trips(n, opts, |_, t0| {
            me.send(&data)?;
            if !me.recv(&mut buf, wait, t0 + opts.timeout)? {
                return Err(timeout_err("raw iceoryx2"));
            }
            Ok(())
        })
    })
}
