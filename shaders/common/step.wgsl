// The time-step state on the GPU (the host's StepState in src/sim/params.rs; tests/bindings.rs
// checks the layout).
// `vmax2_bits` and `amax2_bits` hold non-negative f32 values as their bit patterns, which
// order like u32, so atomicMax finds the largest; `count` is the number of steps taken.
struct StepState {
    tau: f32,
    vmax2_bits: u32,
    amax2_bits: u32,
    count: u32,
}

// The same state for the passes that gather the maxima (motion_max, verlet_kick with the
// adaptive step).
struct StepAtomics {
    tau: f32,
    vmax2_bits: atomic<u32>,
    amax2_bits: atomic<u32>,
    count: u32,
}
