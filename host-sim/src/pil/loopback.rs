//! The MCU side in this process: the firmware's link server behind an in-memory byte stream, for
//! tests of the protocol without QEMU.

use firmware::controller::{Controller, Tuning};
use firmware::mpc::PlannerFloat;
use firmware::pil::{self, Bench, Server};
use std::io::{Read, Write};

/// The MCU side in this process: the firmware's link server, controller and benchmark planner
/// behind an in-memory byte stream.
#[derive(Debug)]
pub struct Loopback<P: PlannerFloat = f64> {
    ctrl: Box<Controller<P>>,
    bench: Box<Bench<P>>,
    server: Box<Server>,
    out: std::collections::VecDeque<u8>,
}

impl<P: PlannerFloat> Loopback<P> {
    /// A fresh controller of `tuning` (planner in `P`) behind the server.
    pub fn new(tuning: Tuning) -> Self {
        Loopback {
            ctrl: Box::new(Controller::new(tuning)),
            bench: Box::default(),
            server: Box::default(),
            out: Default::default(),
        }
    }
}

impl<P: PlannerFloat> Write for Loopback<P> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        for b in buf {
            if let Some(reply) =
                self.server
                    .on_byte(*b, &mut self.ctrl, &mut self.bench, &mut pil::NoStopwatch)
            {
                self.out.extend(reply);
            }
        }
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl<P: PlannerFloat> Read for Loopback<P> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.out.is_empty() {
            return Err(std::io::ErrorKind::WouldBlock.into());
        }
        let n = buf.len().min(self.out.len());
        for (d, s) in buf.iter_mut().zip(self.out.drain(..n)) {
            *d = s;
        }
        Ok(n)
    }
}
