//! The echo node (`sbw node echo`): the far end of the raw round trip of `sbw bench`. Every frame
//! of `sbw/<rig>/sensor` is republished unchanged on `sbw/<rig>/command` (raw bytes, no
//! decoding), until Control::Stop.

use std::process::ExitCode;

use anyhow::Result;
use sbw_bus::{RawPublisher, RawSubscriber, WaitStrategy, recv_with};
use sbw_runtime::{Ctx, Exit, Flow, Node, NodeError, Runtime, Start, StopFlag};
use sbw_schemas::{NodeRole, Signal};

use crate::config::NodeConfig;

/// The echo node: its two raw ports.
#[derive(Debug)]
pub struct Echo {
    input: Box<dyn RawSubscriber>,
    output: Box<dyn RawPublisher>,
    buf: Vec<u8>,
    wait: WaitStrategy,
}

impl Node for Echo {
    type Report = ();

    fn step(&mut self, ctx: &mut Ctx<'_>) -> Result<Flow, NodeError> {
        if let Some(n) = recv_with(self.input.as_mut(), &mut self.buf, self.wait, ctx.until())? {
            self.output.publish(&self.buf[..n.min(self.buf.len())])?;
        }
        Ok(Flow::Continue)
    }

    fn on_control(
        &mut self,
        command: sbw_schemas::ControlCommand,
        _ctx: &mut Ctx<'_>,
    ) -> Result<Flow, NodeError> {
        Ok(match command {
            sbw_schemas::ControlCommand::Stop => Flow::Finish,
            _ => Flow::Continue,
        })
    }

    fn finish(&mut self, _ctx: &mut Ctx<'_>, _exit: Exit) -> Result<(), NodeError> {
        Ok(())
    }
}

/// Runs the echo node until Control::Stop or a signal.
pub fn echo(cfg: &NodeConfig, stop: &StopFlag) -> Result<ExitCode> {
    let header = cfg.header();
    let mut runtime = Runtime::open(&header, NodeRole::Other, stop.clone())?;
    let bus = runtime.bus();
    let mut node = Echo {
        input: bus.raw_subscriber(&header.topic(Signal::Sensor)?)?,
        output: bus.raw_publisher(&header.topic(Signal::Command)?)?,
        buf: vec![0u8; cfg.bus.max_message_len],
        wait: cfg.bus.effective_wait(),
    };
    runtime.run(&mut node, &Start::immediately())?;
    Ok(ExitCode::SUCCESS)
}
