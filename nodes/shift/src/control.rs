//! The link between the shift scheduler node and the environment node: an injected command on
//! its way to the world, the world's answer, and the end of the run. Not a ROS topic: the
//! scheduler is the run's one ROS entry for commands, and this is what it forwards.

use lifelong_msgs::ShiftCommand;
use lifelong_msgs::wire::{Decoder, Encoder, Wire, WireError, seq_len};

/// Between the shift scheduler and the environment.
#[derive(Debug, Clone, PartialEq)]
pub enum ControlMsg {
    /// Scheduler to environment: apply this command.
    Inject(ShiftCommand),
    /// Environment to scheduler: the step it takes effect, or why not.
    InjectReply {
        /// The command's id.
        request_id: String,
        /// Effective step, or the reason for refusing.
        result: Result<u64, String>,
    },
    /// Environment to scheduler: the run is over.
    Finished,
    /// Environment to scheduler: still stepping, at this step. Sent about once a second, so a
    /// scheduler on another host can tell an environment that died from a quiet run.
    Alive {
        /// The step the environment is at.
        step: u64,
    },
}

impl ControlMsg {
    fn cdr(command: &ShiftCommand) -> Vec<u8> {
        lifelong_msgs::to_cdr(command).expect("a ShiftCommand always encodes")
    }
}

impl Wire for ControlMsg {
    fn encoded_len(&self) -> usize {
        4 + match self {
            ControlMsg::Inject(c) => seq_len(Self::cdr(c).len(), 1),
            ControlMsg::InjectReply { request_id, result } => {
                seq_len(request_id.len(), 1)
                    + 4
                    + match result {
                        Ok(_) => 8,
                        Err(reason) => seq_len(reason.len(), 1),
                    }
            }
            ControlMsg::Finished => 0,
            ControlMsg::Alive { .. } => 8,
        }
    }
    fn encode(&self, out: &mut Encoder<'_>) {
        match self {
            ControlMsg::Inject(c) => {
                out.u32(0);
                out.blob(&Self::cdr(c));
            }
            ControlMsg::InjectReply { request_id, result } => {
                out.u32(1);
                out.blob(request_id.as_bytes());
                match result {
                    Ok(step) => {
                        out.u32(0);
                        out.u64(*step);
                    }
                    Err(reason) => {
                        out.u32(1);
                        out.blob(reason.as_bytes());
                    }
                }
            }
            ControlMsg::Finished => out.u32(2),
            ControlMsg::Alive { step } => {
                out.u32(3);
                out.u64(*step);
            }
        }
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, WireError> {
        let text = |b: &[u8]| String::from_utf8(b.to_vec()).map_err(|e| WireError(e.to_string()));
        match d.u32()? {
            0 => Ok(ControlMsg::Inject(
                lifelong_msgs::from_cdr(d.blob()?).map_err(|e| WireError(e.to_string()))?,
            )),
            1 => {
                let request_id = text(d.blob()?)?;
                let result = match d.u32()? {
                    0 => Ok(d.u64()?),
                    1 => Err(text(d.blob()?)?),
                    k => return Err(WireError(format!("reply kind {k}"))),
                };
                Ok(ControlMsg::InjectReply { request_id, result })
            }
            2 => Ok(ControlMsg::Finished),
            3 => Ok(ControlMsg::Alive { step: d.u64()? }),
            k => Err(WireError(format!("control kind {k}"))),
        }
    }
}
