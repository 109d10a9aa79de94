//! The Modbus service of one connection: function codes 1-6, 15 and 16 on the four tables, with
//! the injected exceptions, silence and answer delay.

use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use tokio_modbus::{ExceptionCode, Request, Response, SlaveRequest};

use super::registers::{Shared, apply_fault_reset, lock};
use super::settings::FaultInjection;
use crate::regmap::RegisterMap;

/// The Modbus service of one connection.
#[derive(Debug, Clone)]
pub(super) struct Service {
    pub(super) shared: Arc<Mutex<Shared>>,
    pub(super) map: RegisterMap,
    pub(super) faults: FaultInjection,
    /// Accept any unit id (TCP clients often send 0 or 255).
    pub(super) any_unit: bool,
}

type Reply = Result<Option<Response>, ExceptionCode>;

fn bits(v: &[bool], a: u16, n: u16) -> Result<Vec<bool>, ExceptionCode> {
    let (a, n) = (a as usize, n as usize);
    if n == 0 || a + n > v.len() {
        return Err(ExceptionCode::IllegalDataAddress);
    }
    Ok(v[a..a + n].to_vec())
}

fn words(v: &[u16], a: u16, n: u16) -> Result<Vec<u16>, ExceptionCode> {
    let (a, n) = (a as usize, n as usize);
    if n == 0 || a + n > v.len() {
        return Err(ExceptionCode::IllegalDataAddress);
    }
    Ok(v[a..a + n].to_vec())
}

impl Service {
    fn handle(&self, slave: u8, req: Request<'static>) -> Reply {
        let mut s = lock(&self.shared);
        if !self.any_unit && slave != self.map.unit_id {
            // RTU: a request for another unit is not ours to answer.
            s.snap.unanswered += 1;
            return Ok(None);
        }
        if let Some(t) = self.faults.silent_after_s
            && s.snap.t >= t
        {
            s.snap.unanswered += 1;
            return Ok(None);
        }
        s.snap.requests += 1;
        if self.faults.exception_every > 0
            && s.snap.requests.is_multiple_of(self.faults.exception_every)
        {
            s.snap.exceptions += 1;
            let code = match self.faults.exception_code {
                0 => ExceptionCode::ServerDeviceFailure,
                c => ExceptionCode::new(c),
            };
            return Err(code);
        }
        let r = match req {
            Request::ReadCoils(a, n) => bits(&s.bank.coils, a, n).map(Response::ReadCoils),
            Request::ReadDiscreteInputs(a, n) => {
                bits(&s.bank.discrete, a, n).map(Response::ReadDiscreteInputs)
            }
            Request::ReadHoldingRegisters(a, n) => {
                words(&s.bank.holding, a, n).map(Response::ReadHoldingRegisters)
            }
            Request::ReadInputRegisters(a, n) => {
                words(&s.bank.input, a, n).map(Response::ReadInputRegisters)
            }
            Request::WriteSingleCoil(a, v) => {
                s.bank.coils[a as usize] = v;
                Ok(Response::WriteSingleCoil(a, v))
            }
            Request::WriteSingleRegister(a, v) => {
                s.bank.holding[a as usize] = v;
                Ok(Response::WriteSingleRegister(a, v))
            }
            Request::WriteMultipleRegisters(a, ref v) => {
                if a as usize + v.len() > 65_536 || v.is_empty() {
                    Err(ExceptionCode::IllegalDataAddress)
                } else {
                    for (i, w) in v.iter().enumerate() {
                        s.bank.holding[a as usize + i] = *w;
                    }
                    Ok(Response::WriteMultipleRegisters(a, v.len() as u16))
                }
            }
            Request::WriteMultipleCoils(a, ref v) => {
                if a as usize + v.len() > 65_536 || v.is_empty() {
                    Err(ExceptionCode::IllegalDataAddress)
                } else {
                    for (i, c) in v.iter().enumerate() {
                        s.bank.coils[a as usize + i] = *c;
                    }
                    Ok(Response::WriteMultipleCoils(a, v.len() as u16))
                }
            }
            _ => Err(ExceptionCode::IllegalFunction),
        };
        if r.is_err() {
            s.snap.exceptions += 1;
        }
        apply_fault_reset(&mut s, &self.map);
        if matches!(
            r,
            Ok(Response::WriteSingleCoil(..)
                | Response::WriteMultipleCoils(..)
                | Response::WriteSingleRegister(..)
                | Response::WriteMultipleRegisters(..))
        ) {
            s.note_writes(&self.map);
        }
        r.map(Some)
    }
}

impl tokio_modbus::server::Service for Service {
    type Request = SlaveRequest<'static>;
    type Response = Option<Response>;
    type Exception = ExceptionCode;
    type Future = Pin<Box<dyn Future<Output = Reply> + Send>>;

    fn call(&self, req: Self::Request) -> Self::Future {
        let reply = self.handle(req.slave, req.request);
        let delay = self.faults.answer_delay_us;
        Box::pin(async move {
            if delay > 0 {
                tokio::time::sleep(Duration::from_micros(delay)).await;
            }
            reply
        })
    }
}
