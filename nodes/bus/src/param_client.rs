//! A client of another node's ROS 2 parameter services (`rcl_interfaces`), as `ros2 param list`,
//! `get`, `set` and `describe` use them: the `ros2` CLI is not among the PyPI wheels, so
//! `lifelong param` gives the same four commands.

use crate::ros::{BusError, RosNode};
use ros2_client::rcl_interfaces::{
    DescribeParametersRequest, DescribeParametersResponse, GetParametersRequest,
    GetParametersResponse, ListParametersRequest, ListParametersResponse, SetParametersRequest,
    SetParametersResponse,
};
use ros2_client::service::{Client, ServiceMapping};
use ros2_client::{Message, Name, ParameterValue, ServiceTypeName};
use std::time::{Duration, Instant};

/// The parameter services of one remote node.
pub struct ParameterClient {
    target: String,
    list: Client<ListParametersRequest, ListParametersResponse>,
    get: Client<GetParametersRequest, GetParametersResponse>,
    set: Client<SetParametersRequest, SetParametersResponse>,
    describe: Client<DescribeParametersRequest, DescribeParametersResponse>,
}

/// What a node says of one of its parameters (`ros2 param describe`).
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterDescription {
    /// The parameter.
    pub name: String,
    /// Its type, as `ros2 param describe` names it (`double`, `boolean`, ...; `not set` for a
    /// parameter the node does not have).
    pub type_name: &'static str,
    /// What it is.
    pub description: String,
    /// The values it takes, in words.
    pub constraints: String,
    /// Whether it can be changed at all.
    pub read_only: bool,
}

/// A fully qualified node name's namespace and name: `/demo/seed1/learner` is
/// (`/demo/seed1`, `learner`), `/talker` is (`/`, `talker`). `None` for a relative name or one
/// ending in `/`.
pub fn split_node_name(target: &str) -> Option<(&str, &str)> {
    match target.rsplit_once('/') {
        Some((ns, name)) if target.starts_with('/') && !name.is_empty() => {
            Some((if ns.is_empty() { "/" } else { ns }, name))
        }
        _ => None,
    }
}

impl RosNode {
    /// A client of the parameter services of `target`, a fully qualified node name such as
    /// `/jbw_colour_swap/seed1/learner`. The node must spin ([`RosNode::spin_in_background`])
    /// for [`ParameterClient::wait_for_services`] to see the services.
    pub fn parameter_client(&mut self, target: &str) -> Result<ParameterClient, BusError> {
        let fail = |reason: String| BusError::Create {
            what: format!("parameter client of {target}"),
            reason,
        };
        let Some((namespace, node)) = split_node_name(target) else {
            return Err(fail(format!(
                "found {target:?}: expected a fully qualified node name such as /demo/seed1/learner"
            )));
        };
        let base = format!("{}/{node}", namespace.trim_end_matches('/'));
        let qos = crate::qos::services();
        let node = self.inner_mut();
        macro_rules! client {
            ($service:literal, $type:literal) => {{
                let name = Name::new(&base, $service).map_err(|e| fail(format!("{e:?}")))?;
                node.create_client(
                    ServiceMapping::Enhanced,
                    &name,
                    &ServiceTypeName::new("rcl_interfaces", $type),
                    qos.clone(),
                    qos.clone(),
                )
                .map_err(|e| fail(format!("{e:?}")))?
            }};
        }
        let list = client!("list_parameters", "ListParameters");
        let get = client!("get_parameters", "GetParameters");
        let set = client!("set_parameters", "SetParameters");
        let describe = client!("describe_parameters", "DescribeParameters");
        Ok(ParameterClient {
            target: base,
            list,
            get,
            set,
            describe,
        })
    }
}

/// Runs `future` until it is ready or `deadline` passes.
fn until<T>(deadline: Instant, future: impl Future<Output = T>) -> Option<T> {
    let left = deadline.saturating_duration_since(Instant::now());
    let work = std::pin::pin!(future);
    match futures::executor::block_on(futures::future::select(
        work,
        futures_timer::Delay::new(left),
    )) {
        futures::future::Either::Left((value, _)) => Some(value),
        futures::future::Either::Right(_) => None,
    }
}

impl ParameterClient {
    /// The node whose parameters these are.
    pub fn target(&self) -> &str {
        &self.target
    }

    /// One request to `service` of the node and its answer, within `timeout`.
    fn call<Q, A>(
        &self,
        client: &Client<Q, A>,
        service: &str,
        request: Q,
        timeout: Duration,
    ) -> Result<A, BusError>
    where
        Q: Message + 'static,
        A: Message + 'static,
    {
        let fail = |reason| BusError::Call {
            service: format!("{}/{service}", self.target),
            reason,
        };
        until(Instant::now() + timeout, client.async_call_service(request))
            .ok_or_else(|| fail(format!("no answer in {:.0} s", timeout.as_secs_f64())))?
            .map_err(|e| fail(format!("{e:?}")))
    }

    /// Waits until the four services are matched (a server reads requests and writes
    /// replies), at most `timeout`.
    pub fn wait_for_services(&self, node: &RosNode, timeout: Duration) -> Result<(), BusError> {
        // ros2-client's wait reads the match state when it starts and then again only on a
        // discovery event, which its spinner hands over through an 8-slot channel with
        // `try_send`: when a burst of events (a run's five nodes announcing themselves) fills
        // the channel before this thread drains it, the event of the match is dropped and the
        // wait goes on for ever with the server there (seen once in CI: 60 s, then "not
        // found"). Starting the wait again every RECHECK reads the match state afresh.
        const RECHECK: Duration = Duration::from_millis(250);
        let deadline = Instant::now() + timeout;
        loop {
            let all = async {
                self.list.wait_for_service(node.inner()).await;
                self.get.wait_for_service(node.inner()).await;
                self.set.wait_for_service(node.inner()).await;
                self.describe.wait_for_service(node.inner()).await;
            };
            if until((Instant::now() + RECHECK).min(deadline), all).is_some() {
                return Ok(());
            }
            if Instant::now() >= deadline {
                return Err(BusError::Call {
                    service: format!("{}/list_parameters", self.target),
                    reason: format!(
                        "no such node's parameter services found in {:.0} s (is the run live, on this ROS domain?)",
                        timeout.as_secs_f64()
                    ),
                });
            }
        }
    }

    /// The names of the node's parameters.
    pub fn list(&self, timeout: Duration) -> Result<Vec<String>, BusError> {
        let request = ListParametersRequest {
            prefixes: Vec::new(),
            depth: 0,
        };
        let answer = self.call(&self.list, "list_parameters", request, timeout)?;
        Ok(answer.result.names)
    }

    /// The values of `names`, in their order (`NotSet` for one the node does not have).
    pub fn get(
        &self,
        names: &[String],
        timeout: Duration,
    ) -> Result<Vec<ParameterValue>, BusError> {
        let request = GetParametersRequest {
            names: names.to_vec(),
        };
        let answer = self.call(&self.get, "get_parameters", request, timeout)?;
        Ok(answer
            .values
            .into_iter()
            .map(ParameterValue::from)
            .collect())
    }

    /// Asks the node to set `name` to `value`: `Ok(Err(reason))` when the node refuses it.
    pub fn set(
        &self,
        name: &str,
        value: ParameterValue,
        timeout: Duration,
    ) -> Result<Result<(), String>, BusError> {
        let request = SetParametersRequest {
            parameter: vec![
                ros2_client::Parameter {
                    name: name.to_string(),
                    value,
                }
                .into(),
            ],
        };
        let answer = self.call(&self.set, "set_parameters", request, timeout)?;
        match answer.results.first() {
            Some(r) if r.successful => Ok(Ok(())),
            Some(r) => Ok(Err(r.reason.clone())),
            None => Err(BusError::Call {
                service: format!("{}/set_parameters", self.target),
                reason: "the answer holds no result".into(),
            }),
        }
    }

    /// What the node says of `names`, in their order.
    pub fn describe(
        &self,
        names: &[String],
        timeout: Duration,
    ) -> Result<Vec<ParameterDescription>, BusError> {
        let request = DescribeParametersRequest {
            names: names.to_vec(),
        };
        let answer = self.call(&self.describe, "describe_parameters", request, timeout)?;
        // rcl_interfaces/msg/ParameterType, named as ros2param prints them.
        let type_name = |t: u8| match t {
            1 => "boolean",
            2 => "integer",
            3 => "double",
            4 => "string",
            5 => "byte array",
            6 => "boolean array",
            7 => "integer array",
            8 => "double array",
            9 => "string array",
            _ => "not set",
        };
        Ok(answer
            .values
            .into_iter()
            .map(|d| ParameterDescription {
                name: d.name,
                type_name: type_name(d.r#type),
                description: d.description,
                constraints: d.additional_constraints,
                read_only: d.read_only,
            })
            .collect())
    }
}
