//! A small counter-based random number generator: every pixel sample gets its own
//! stream from (seed, pixel, sample), so a render is the same whatever the threads do.

pub struct Rng {
    state: u64,
}

fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
    z ^ (z >> 31)
}

impl Rng {
    pub fn new(seed: u64, pixel: u64, sample: u64) -> Self {
        Rng { state: mix(mix(seed ^ 0x9e3779b97f4a7c15).wrapping_add(pixel).wrapping_mul(0x2545f4914f6cdd1d) ^ mix(sample)) }
    }

    /// Uniform in [0, 1).
    pub fn f(&mut self) -> f32 {
        self.state = self.state.wrapping_add(0x9e3779b97f4a7c15);
        (mix(self.state) >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }
}
