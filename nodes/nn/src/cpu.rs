//! How a node's thread runs numerics: burn's products on the calling thread, and no subnormal
//! floats. Call both at the start of every thread that trains or evaluates a network.

/// Keeps burn's matrix products on the calling thread, unless `RAYON_NUM_THREADS` says
/// otherwise. Each node is one thread of a graph that fills the machine's cores (a process of its
/// own, or a thread of an in-process run), so a product split across a rayon pool only contends
/// with the other nodes: burn sends products of 7M multiply-adds and more to the pool (the
/// ICM's second convolution on 128 images), and on 2 cores in-process PPO+ICM ran at 1,343
/// steps/s with the default pool against 2,139 with one thread; PPO JellyBean in the
/// multi-process graph 3,123 -> 3,567. Call before any product; a second call changes nothing.
pub fn one_thread_per_node() {
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        // Fails only when the global pool already exists, which then stays as it is.
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build_global();
    }
}

/// Sets the CPU's flush-to-zero and denormals-are-zero flags for the calling thread.
///
/// Adam's second moments decay towards subnormal floats after about a thousand updates, and
/// subnormal arithmetic is many times slower on x86 (measured: Adam 0.17 -> 0.68 ms per step,
/// docs/dependencies.md section 4). Values that small change nothing a float32 network computes.
pub fn flush_subnormals() {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: reading and writing MXCSR only changes how this thread rounds tiny floats.
    unsafe {
        #[allow(deprecated)]
        use std::arch::x86_64::{_mm_getcsr, _mm_setcsr};
        const FTZ: u32 = 1 << 15;
        const DAZ: u32 = 1 << 6;
        #[allow(deprecated)]
        _mm_setcsr(_mm_getcsr() | FTZ | DAZ);
    }
}
