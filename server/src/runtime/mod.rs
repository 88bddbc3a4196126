//! Threads, clock, iceoryx2 transport, telemetry and the daemon.
