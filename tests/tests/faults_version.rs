//! Protocol versions: a client of another version is refused by the
//! handshake (and counted by the server), and the versioned services cannot
//! even be opened with another version's types, so nothing is misread.

use std::time::Duration;

use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
use sphaptic_proto::{HelloRequest, PROTOCOL_VERSION, builders, service};
use sphaptic_tests::{ServerProcess, unique_name, within};

const FIXTURE: &str = env!("CARGO_BIN_EXE_sphaptic-fixture-server");

/// The pose of a hypothetical next protocol version: same layout, new name.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("sphaptic_v5_ProbePose")]
struct ProbePoseNext {
    bytes: [u64; 21],
}

/// The pose of protocol v3, the version before a pose could state the
/// device's limits: 136 bytes under the v3 name.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("sphaptic_v3_ProbePose")]
struct ProbePoseV3 {
    bytes: [u64; 17],
}

#[test]
fn client_of_another_protocol_version_is_refused_on_both_sides() {
    within(Duration::from_secs(30), || {
        let server = ServerProcess::spawn(
            FIXTURE,
            &[],
            &unique_name("ver"),
            Some(&unique_name("sphx")),
            Duration::from_secs(10),
        );
        let config = builders::iceoryx_config(server.prefix.as_deref()).unwrap();
        let node = NodeBuilder::new()
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .unwrap();

        // The frozen handshake: a hello of the previous version (an old
        // client, v3, whose poses stated no limits) and of the next one are
        // both answered with a refusal naming this version.
        let hello = builders::hello(&node, &server.instance)
            .unwrap()
            .open()
            .unwrap();
        let hello_client = hello.client_builder().create().unwrap();
        assert_eq!(
            PROTOCOL_VERSION, 4,
            "ProbePoseV3 below names the old version"
        );
        for version in [PROTOCOL_VERSION - 1, PROTOCOL_VERSION + 1] {
            let mut request = HelloRequest::new(0);
            request.protocol_version = version;
            let pending = hello_client.send_copy(request).unwrap();
            let reply = loop {
                if let Some(r) = pending.receive().unwrap() {
                    break *r.payload();
                }
                std::thread::sleep(Duration::from_millis(1));
            };
            assert_eq!(reply.accepted, 0, "v{version} hello accepted");
            assert_eq!(reply.protocol_version, PROTOCOL_VERSION);
        }

        // An old client cannot even open the pose service with its
        // smaller pose type, so the server never misreads a v3 pose.
        let name = builders::service_name(&server.instance, service::POSE).unwrap();
        let old_pose = node
            .service_builder(&name)
            .publish_subscribe::<ProbePoseV3>()
            .open();
        assert_eq!(
            old_pose.err(),
            Some(PublishSubscribeOpenError::IncompatibleTypes)
        );

        // The versioned services refuse another version's types outright.
        let opened = node
            .service_builder(&name)
            .publish_subscribe::<ProbePoseNext>()
            .open();
        assert_eq!(
            opened.err(),
            Some(PublishSubscribeOpenError::IncompatibleTypes)
        );

        // The server counted the refusal.
        let mut client = server.client_builder(0).connect().unwrap();
        let status = client.fresh_status(Duration::from_secs(3)).unwrap();
        assert_eq!(status.version_mismatches, 2);
        assert_eq!(status.protocol_version, PROTOCOL_VERSION);
    });
}
