//! Round trip of a message over a shared-memory link between two processes (this program starts
//! its own echo child): the floor under the lock-step env <-> actor exchange of the node graph,
//! whose observation is 363 floats.
//!
//!     cargo run --release -p lifelong-bus --example pingpong [FLOATS]
use lifelong_bus::link::{Receiver, Sender};
use lifelong_bus::shm::{ShmNode, Waiting};
use lifelong_bus::wire::{Decoder, Encoder, Wire, WireError};
use std::time::{Duration, Instant};

#[derive(Debug, Clone)]
struct Step(Vec<f32>);

impl Wire for Step {
    fn encoded_len(&self) -> usize {
        lifelong_bus::wire::seq_len(self.0.len(), 4)
    }
    fn encode(&self, out: &mut Encoder<'_>) {
        out.f32s(&self.0);
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, WireError> {
        Ok(Step(d.f32s()?))
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let p = Duration::from_secs(10);
    if args.len() > 2 && args[1] == "echo" {
        let node = ShmNode::new(&args[2], "echo").unwrap();
        let mut rx = node.receiver::<Step>("ping", Waiting::Eager).unwrap();
        let mut tx = node.sender::<Step>("pong", 1, p).unwrap();
        while let Some(m) = rx.recv_timeout(Duration::from_secs(2)).unwrap() {
            tx.send(&m).unwrap();
        }
        return;
    }
    let prefix = format!("pingpong_{}_", std::process::id());
    let node = ShmNode::new(&prefix, "main").unwrap();
    let mut rx = node.receiver::<Step>("pong", Waiting::Eager).unwrap();
    let mut child = std::process::Command::new(&args[0])
        .args(["echo", &prefix])
        .spawn()
        .unwrap();
    let mut tx = node.sender::<Step>("ping", 1, p).unwrap();
    let len: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(363);
    let msg = Step(vec![0.5; len]);
    let n = 200_000;
    let start = Instant::now();
    for _ in 0..n {
        tx.send(&msg).unwrap();
        rx.recv(p, "pong").unwrap();
    }
    let us = start.elapsed().as_secs_f64() * 1e6 / n as f64;
    println!(
        "{len} floats: {us:.2} us per round trip ({:.0} per s)",
        1e6 / us
    );
    drop(tx);
    child.wait().unwrap();
    drop(rx);
    drop(node);
    if let Err(e) = lifelong_bus::shm::remove_run(&prefix) {
        eprintln!("{e}");
    }
}
