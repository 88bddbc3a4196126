//! Answers to the daemon's request-response services: the handshake and
//! control commands.

use std::sync::atomic::Ordering;
use std::time::Duration;

use crossbeam::channel::{Sender, bounded};
use sphaptic_proto::{
    ControlCommand, ControlReply, ControlRequest, HELLO_MAGIC, HelloReply, HelloRequest,
    PROTOCOL_VERSION, control_status,
};

use crate::runtime::shared::Counters;
use crate::runtime::solver::{ControlJob, SolverCommand};

/// The handshake: accepts a client of this protocol version with a valid
/// probe id; counts and logs clients of other versions.
pub fn answer_hello(request: &HelloRequest, max_probes: usize, counters: &Counters) -> HelloReply {
    let same_version = request.magic == HELLO_MAGIC && request.protocol_version == PROTOCOL_VERSION;
    if !same_version {
        counters.version_mismatches.fetch_add(1, Ordering::Relaxed);
        log::warn!(
            "refused client pid {}: it speaks protocol v{}, this server v{PROTOCOL_VERSION}",
            request.client_pid,
            request.protocol_version
        );
    } else if request.probe_id as usize >= max_probes {
        log::warn!(
            "refused client pid {}: probe {} does not exist ({max_probes} probe(s))",
            request.client_pid,
            request.probe_id
        );
    }
    HelloReply {
        magic: HELLO_MAGIC,
        protocol_version: PROTOCOL_VERSION,
        accepted: u32::from(same_version && (request.probe_id as usize) < max_probes),
        max_probes: max_probes as u32,
    }
}

/// How long a control request may wait for the solver thread.
const CONTROL_TIMEOUT: Duration = Duration::from_secs(2);

/// Forwards a control request to the solver thread and waits for the outcome.
pub fn answer_control(request: &ControlRequest, jobs: &Sender<ControlJob>) -> ControlReply {
    let command = match ControlCommand::from_u32(request.command) {
        None => {
            return ControlReply::new(
                control_status::UNKNOWN_COMMAND,
                &format!("unknown control command {}", request.command),
            );
        }
        Some(ControlCommand::Reset) => SolverCommand::Reset,
        Some(ControlCommand::Pause) => SolverCommand::Pause,
        Some(ControlCommand::Resume) => SolverCommand::Resume,
        Some(ControlCommand::SetParameter) => SolverCommand::SetParameter {
            key: request.key_str().to_owned(),
            value: request.value_str().to_owned(),
        },
    };
    let label = format!("{command:?}");
    let (reply, outcome) = bounded(1);
    if jobs.send(ControlJob { command, reply }).is_err() {
        return ControlReply::new(control_status::TIMEOUT, "solver thread is gone");
    }
    match outcome.recv_timeout(CONTROL_TIMEOUT) {
        Ok(Ok(())) => {
            log::info!("control: {label} applied");
            ControlReply::new(control_status::OK, "ok")
        }
        Ok(Err(why)) => ControlReply::new(control_status::REJECTED, &why),
        Err(_) => ControlReply::new(
            control_status::TIMEOUT,
            "the solver did not apply the command within 2 s",
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hello_of_another_version_is_refused_and_counted() {
        let counters = Counters::default();
        let mut request = HelloRequest::new(0);
        assert_eq!(answer_hello(&request, 1, &counters).accepted, 1);
        request.protocol_version = PROTOCOL_VERSION + 1;
        let reply = answer_hello(&request, 1, &counters);
        assert_eq!(reply.accepted, 0);
        assert_eq!(reply.protocol_version, PROTOCOL_VERSION);
        assert_eq!(counters.version_mismatches.load(Ordering::Relaxed), 1);
        let reply = answer_hello(&HelloRequest::new(3), 1, &counters);
        assert_eq!(reply.accepted, 0);
        assert_eq!(counters.version_mismatches.load(Ordering::Relaxed), 1);
    }

    #[test]
    fn unknown_control_command_is_answered_without_the_solver() {
        let (jobs, _queue) = bounded(1);
        let mut request = ControlRequest::new(ControlCommand::Reset);
        request.command = 42;
        let reply = answer_control(&request, &jobs);
        assert_eq!(reply.status, control_status::UNKNOWN_COMMAND);
    }
}
