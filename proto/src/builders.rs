//! Service builders with the agreed QoS, so the server's `open_or_create`
//! and a client's `open` ask for the same limits ([`crate::qos`]).
//! Each function returns the configured builder; the caller decides whether
//! to `open()` (clients) or `open_or_create()` (the server).

use iceoryx2::prelude::{Node, ServiceName};
use iceoryx2::service::Service;
use iceoryx2::service::builder::{event, publish_subscribe, request_response};

use crate::view::{ViewCell, ViewHeader, ViewMeshHeader, ViewPoint};
use crate::{
    ContactForce, ControlReply, ControlRequest, HelloReply, HelloRequest, ProbePose, ServerStatus,
    qos, service,
};

/// The service name could not be formed from the instance name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ServiceNameError {
    /// The instance name is not valid (see [`service::validate_instance`]).
    #[error(transparent)]
    Instance(#[from] service::InstanceNameError),
    /// iceoryx2 refused the composed name.
    #[error("iceoryx2 refused the service name {0:?}")]
    Refused(String),
}

/// The iceoryx2 name of `service` of `instance`.
pub fn service_name(instance: &str, svc: &str) -> Result<ServiceName, ServiceNameError> {
    service::validate_instance(instance)?;
    let name = service::name(instance, svc);
    ServiceName::new(&name).map_err(|_| ServiceNameError::Refused(name))
}

/// Publish-subscribe of [`ProbePose`]: many client publishers, one server subscriber.
pub fn pose<S: Service>(
    node: &Node<S>,
    instance: &str,
) -> Result<publish_subscribe::Builder<ProbePose, (), S>, ServiceNameError> {
    Ok(node
        .service_builder(&service_name(instance, service::POSE)?)
        .publish_subscribe::<ProbePose>()
        .max_publishers(qos::MAX_CLIENTS)
        .max_subscribers(2)
        .max_nodes(qos::MAX_NODES)
        .subscriber_max_buffer_size(qos::POSE_BUFFER)
        .history_size(0)
        .enable_safe_overflow(true))
}

/// Publish-subscribe of [`ContactForce`]: one server publisher, many client subscribers.
pub fn force<S: Service>(
    node: &Node<S>,
    instance: &str,
) -> Result<publish_subscribe::Builder<ContactForce, (), S>, ServiceNameError> {
    Ok(node
        .service_builder(&service_name(instance, service::FORCE)?)
        .publish_subscribe::<ContactForce>()
        .max_publishers(2)
        .max_subscribers(qos::MAX_CLIENTS)
        .max_nodes(qos::MAX_NODES)
        .subscriber_max_buffer_size(qos::FORCE_BUFFER)
        .history_size(0)
        .enable_safe_overflow(true))
}

/// Publish-subscribe of [`ServerStatus`], keeping the last status for late subscribers.
pub fn status<S: Service>(
    node: &Node<S>,
    instance: &str,
) -> Result<publish_subscribe::Builder<ServerStatus, (), S>, ServiceNameError> {
    Ok(node
        .service_builder(&service_name(instance, service::STATUS)?)
        .publish_subscribe::<ServerStatus>()
        .max_publishers(2)
        .max_subscribers(qos::MAX_CLIENTS)
        .max_nodes(qos::MAX_NODES)
        .subscriber_max_buffer_size(qos::STATUS_HISTORY)
        .history_size(qos::STATUS_HISTORY)
        .enable_safe_overflow(true))
}

/// Publish-subscribe of view frames: one server publisher, up to
/// [`qos::MAX_VIEWERS`] subscribers, the newest frames kept for a late one.
pub fn view<S: Service>(
    node: &Node<S>,
    instance: &str,
) -> Result<publish_subscribe::Builder<[ViewPoint], ViewHeader, S>, ServiceNameError> {
    Ok(node
        .service_builder(&service_name(instance, service::VIEW)?)
        .publish_subscribe::<[ViewPoint]>()
        .user_header::<ViewHeader>()
        .max_publishers(2)
        .max_subscribers(qos::MAX_VIEWERS)
        .max_nodes(qos::MAX_NODES)
        .subscriber_max_buffer_size(qos::VIEW_BUFFER)
        .history_size(qos::VIEW_BUFFER)
        .enable_safe_overflow(true))
}

/// Publish-subscribe of the view's surface connectivity, the newest kept
/// for late subscribers.
pub fn view_mesh<S: Service>(
    node: &Node<S>,
    instance: &str,
) -> Result<publish_subscribe::Builder<[ViewCell], ViewMeshHeader, S>, ServiceNameError> {
    Ok(node
        .service_builder(&service_name(instance, service::VIEW_MESH)?)
        .publish_subscribe::<[ViewCell]>()
        .user_header::<ViewMeshHeader>()
        .max_publishers(2)
        .max_subscribers(qos::MAX_VIEWERS)
        .max_nodes(qos::MAX_NODES)
        .subscriber_max_buffer_size(1)
        .history_size(1)
        .enable_safe_overflow(true))
}

/// Event service of the same name as a publish-subscribe service (`pose` or
/// `force`): a client notifies `pose` after each pose; the server notifies
/// `force` once per drained batch of poses, not after each force
/// (`docs/protocol.md`, "Event semantics").
pub fn wakeup<S: Service>(
    node: &Node<S>,
    instance: &str,
    svc: &str,
) -> Result<event::Builder<S>, ServiceNameError> {
    Ok(node
        .service_builder(&service_name(instance, svc)?)
        .event()
        .max_notifiers(qos::MAX_CLIENTS + 2)
        .max_listeners(qos::MAX_CLIENTS + 2)
        .max_nodes(qos::MAX_NODES))
}

/// Request-response [`ControlRequest`] → [`ControlReply`].
pub fn control<S: Service>(
    node: &Node<S>,
    instance: &str,
) -> Result<request_response::Builder<ControlRequest, (), ControlReply, (), S>, ServiceNameError> {
    Ok(node
        .service_builder(&service_name(instance, service::CONTROL)?)
        .request_response::<ControlRequest, ControlReply>()
        .max_clients(qos::MAX_CLIENTS)
        .max_servers(2)
        .max_nodes(qos::MAX_NODES))
}

/// Request-response [`HelloRequest`] → [`HelloReply`] (version-neutral handshake).
pub fn hello<S: Service>(
    node: &Node<S>,
    instance: &str,
) -> Result<request_response::Builder<HelloRequest, (), HelloReply, (), S>, ServiceNameError> {
    Ok(node
        .service_builder(&service_name(instance, service::HELLO)?)
        .request_response::<HelloRequest, HelloReply>()
        .max_clients(qos::MAX_CLIENTS)
        .max_servers(2)
        .max_nodes(qos::MAX_NODES))
}

/// The prefix is not usable as an iceoryx2 file-name prefix.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("iceoryx2 prefix {0:?} is not a valid file name (ASCII letters, digits, '-', '_', '.')")]
pub struct InvalidPrefix(pub String);

/// The iceoryx2 configuration both sides must share: the global one
/// (config file lookup as iceoryx2 does it), with the file prefix of every
/// shared-memory and node file replaced by `prefix` when given. Processes
/// only see each other if they use the same prefix; tests use a unique one
/// to isolate themselves and to check that nothing is left behind.
pub fn iceoryx_config(prefix: Option<&str>) -> Result<iceoryx2::config::Config, InvalidPrefix> {
    use iceoryx2::prelude::{FileName, LogLevel, SemanticString, set_log_level_from_env_or};
    // iceoryx2 warns on stderr when it finds no config file; keep only
    // errors unless IOX2_LOG_LEVEL says otherwise.
    set_log_level_from_env_or(LogLevel::Error);
    let mut config = iceoryx2::config::Config::global_config().clone();
    if let Some(prefix) = prefix {
        config.global.prefix =
            FileName::new(prefix.as_bytes()).map_err(|_| InvalidPrefix(prefix.to_owned()))?;
    }
    Ok(config)
}
