//! Which arithmetic this machine does: the matrix-product kernel burn's CPU backend dispatches
//! to, the cache that sets its blocking, and a fingerprint of fixed products, so a run directory
//! can say what made its bytes and two runs can be told to be bit-for-bit comparable or not.
//!
//! burn-flex multiplies matrices with the `gemm` crate, which picks its kernel at run time from
//! the CPU's instruction set (AVX-512, else FMA, else scalar) and splits the inner dimension `k`
//! into blocks whose size it derives from the L1 data cache (size, ways, line). The products of
//! each block are summed in turn, so two CPUs with other L1 caches round differently wherever
//! `k` exceeds a block (at least 512): an L1 of 32 KiB and 8 ways gives blocks of 512, one of
//! 48 KiB and 12 ways blocks of 1024. The weight gradients of a minibatch have `k` in the
//! thousands (the first convolution's: 64 images x 36 patches), so the same seed and build
//! train differently from the first update on such machines.

use burn::tensor::{Device, Tensor, TensorData};

/// What this machine's matrix products are.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Kernel {
    /// The instruction set gemm dispatches to: `avx512f`, `fma` or `scalar`.
    pub isa: &'static str,
    /// The L1 data cache as gemm reads it: "48 KiB, 12-way, 64 B lines" (`unknown` where the
    /// system does not say).
    pub l1d: String,
    /// 16 hex digits: a hash of the bits of fixed products whose inner dimension spans
    /// several blocks, a reduction and the activations. Equal fingerprints: the same
    /// arithmetic.
    pub fingerprint: String,
}

impl std::fmt::Display for Kernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "gemm {} (L1d {}), fingerprint {}",
            self.isa, self.l1d, self.fingerprint
        )
    }
}

/// This machine's [`Kernel`] (a few milliseconds: the fingerprint multiplies two small
/// matrices pairs on the calling thread).
pub fn kernel() -> Kernel {
    Kernel {
        isa: isa(),
        l1d: l1_data_cache().unwrap_or_else(|| "unknown".into()),
        fingerprint: fingerprint(),
    }
}

/// The kernel gemm 0.19 dispatches to (with its `x86-v4` feature on, as this workspace builds
/// it).
fn isa() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            return "avx512f";
        }
        if std::arch::is_x86_feature_detected!("fma") {
            return "fma";
        }
    }
    "scalar"
}

/// The first CPU's level-1 data cache from sysfs, as gemm reads it on Linux.
fn l1_data_cache() -> Option<String> {
    let base = std::path::Path::new("/sys/devices/system/cpu/cpu0/cache");
    for entry in std::fs::read_dir(base).ok()?.flatten() {
        let read = |name: &str| {
            std::fs::read_to_string(entry.path().join(name))
                .ok()
                .map(|s| s.trim().to_string())
        };
        if read("level").as_deref() == Some("1") && read("type").as_deref() == Some("Data") {
            let size = read("size")?;
            let ways = read("ways_of_associativity").unwrap_or_else(|| "?".into());
            let line = read("coherency_line_size").unwrap_or_else(|| "?".into());
            let size = size
                .strip_suffix('K')
                .map_or(size.clone(), |k| format!("{k} KiB"));
            return Some(format!("{size}, {ways}-way, {line} B lines"));
        }
    }
    None
}

/// Inner dimensions of the fingerprint's products: one block or two at 512, one at 1024
/// (600); several at both (2304, the first convolution's weight gradient on 64 images).
const FINGERPRINT_K: [usize; 2] = [600, 2304];

/// A hash of the bits of `x (16 x k) . y (k x 16)` for each [`FINGERPRINT_K`], of the sum of
/// the results, and of their `exp` and `tanh`: what differs between two machines' arithmetic
/// shows here. Products this small stay on the calling thread.
fn fingerprint() -> String {
    let device = Device::flex();
    let mut state = 0x1234_5678_9abc_def0u64;
    let mut uniform = move || {
        // SplitMix64 to [-1, 1).
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let z = lifelong_numerics::rng::mix64(state);
        (z >> 40) as f32 / (1u64 << 23) as f32 - 1.0
    };
    let mut bits: Vec<f32> = Vec::new();
    for k in FINGERPRINT_K {
        let x: Vec<f32> = (0..16 * k).map(|_| uniform()).collect();
        let y: Vec<f32> = (0..k * 16).map(|_| uniform()).collect();
        let x = Tensor::<2>::from_data(TensorData::new(x, [16, k]), &device);
        let y = Tensor::<2>::from_data(TensorData::new(y, [k, 16]), &device);
        let p = x.matmul(y);
        bits.extend(crate::params::to_vec(p.clone()));
        bits.extend(crate::params::to_vec(p.clone().sum()));
        bits.extend(crate::params::to_vec((p.clone() / 16.0).exp()));
        bits.extend(crate::params::to_vec(p.tanh()));
    }
    // FNV-1a over the bits.
    let hash = bits
        .iter()
        .flat_map(|v| v.to_bits().to_le_bytes())
        .fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        });
    format!("{hash:016x}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fingerprint_is_the_same_every_time_and_the_kernel_says_what_it_is() {
        let k = kernel();
        assert_eq!(k.fingerprint, kernel().fingerprint);
        assert_eq!(k.fingerprint.len(), 16);
        assert!(["avx512f", "fma", "scalar"].contains(&k.isa));
        let shown = k.to_string();
        assert!(
            shown.starts_with("gemm ") && shown.contains(&k.fingerprint),
            "{shown}"
        );
    }
}
