//! Round trip of a message over two iceoryx2 links between two threads (a quick latency probe).
use lifelong_bus::link::{Receiver, Sender};
use lifelong_bus::shm::{ShmNode, Waiting};
use lifelong_bus::wire::{Decoder, Encoder, Wire, WireError};
use std::time::{Duration, Instant};

#[derive(Clone, Debug, PartialEq)]
struct Blob(Vec<f32>);
impl Wire for Blob {
    fn encoded_len(&self) -> usize {
        8 + 4 * self.0.len()
    }
    fn encode(&self, out: &mut Encoder<'_>) {
        out.f32s(&self.0)
    }
    fn decode(d: &mut Decoder<'_>) -> Result<Self, WireError> {
        Ok(Blob(d.f32s()?))
    }
}

fn main() {
    let floats: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(363);
    let n = 5000;
    let prefix = format!("pingpong_{}_", std::process::id());
    let p = Duration::from_secs(10);
    let a = ShmNode::new(&prefix, "a").unwrap();
    let mut ping_tx = a.sender::<Blob>("ping", 1, p).unwrap();
    let mut pong_rx = a.receiver::<Blob>("pong", Waiting::Eager).unwrap();
    let echo = std::thread::spawn(move || {
        let b = ShmNode::new(&prefix, "b").unwrap();
        let mut ping_rx = b.receiver::<Blob>("ping", Waiting::Eager).unwrap();
        let mut pong_tx = b.sender::<Blob>("pong", 1, p).unwrap();
        for _ in 0..n {
            let m = ping_rx.recv(p, "ping").unwrap();
            pong_tx.send(&m).unwrap();
        }
    });
    let msg = Blob(vec![0.5; floats]);
    let mut times = Vec::with_capacity(n);
    for _ in 0..n {
        let t = Instant::now();
        ping_tx.send(&msg).unwrap();
        let back = pong_rx.recv(p, "pong").unwrap();
        times.push(t.elapsed().as_secs_f64() * 1e6);
        assert_eq!(back.0.len(), floats);
    }
    echo.join().unwrap();
    times.sort_by(|a, b| a.total_cmp(b));
    println!(
        "{floats} floats: round trip p50 {:.1} us, p99 {:.1} us",
        times[n / 2],
        times[n * 99 / 100]
    );
}
