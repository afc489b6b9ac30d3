//! Cost of one standard normal deviate: the acquisition's ziggurat
//! (`rotordaq::daq::noise::Gauss`, 256 layers) against the Box-Muller it
//! replaced (written out below as it was: 53-bit uniforms, `ln`, `sqrt`,
//! `sin_cos`, both deviates of a pair used), on the same ChaCha8 stream.
//! Rounds alternate between the two; prints the median ns of thread CPU
//! time per deviate (on a shared machine the wall time includes the time
//! other processes held the core).
//!
//!     cargo bench --bench noise
//!     ROTORDAQ_BENCH_RUNS=9 cargo bench --bench noise

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{RngCore, SeedableRng};
use rotordaq::daq::noise::Gauss;
use std::hint::black_box;

/// The Box-Muller sampler of `Gauss` before the ziggurat.
struct BoxMuller {
    rng: ChaCha8Rng,
    spare: Option<f64>,
}

impl BoxMuller {
    fn new(seed: u64, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Self { rng, spare: None }
    }

    fn uniform(&mut self) -> f64 {
        (self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    #[inline]
    fn sample(&mut self) -> f64 {
        if let Some(s) = self.spare.take() {
            return s;
        }
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (2.0 * std::f64::consts::PI * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

/// CPU time of the calling thread, ns.
fn thread_ns() -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime fills the struct we pass; nothing else is touched.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    t.tv_sec as f64 * 1e9 + t.tv_nsec as f64
}

/// ns per deviate of `n` draws, each kept alive by `black_box` (a running
/// sum would add its own loop-carried latency to every draw).
fn time(n: usize, mut draw: impl FnMut() -> f64) -> f64 {
    let t = thread_ns();
    for _ in 0..n {
        black_box(draw());
    }
    (thread_ns() - t) / n as f64
}

/// ns per raw 64-bit word of the ChaCha8 stream (the floor of both).
fn time_words(n: usize, rng: &mut ChaCha8Rng) -> f64 {
    let t = thread_ns();
    for _ in 0..n {
        black_box(rng.next_u64());
    }
    (thread_ns() - t) / n as f64
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let runs: usize = std::env::var("ROTORDAQ_BENCH_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let n = 20_000_000;
    let (mut zig, mut bm, mut words) = (Vec::new(), Vec::new(), Vec::new());
    let mut g = Gauss::new(1, 2);
    let mut b = BoxMuller::new(1, 2);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..runs {
        zig.push(time(n, || g.sample()));
        bm.push(time(n, || b.sample()));
        words.push(time_words(n, &mut rng));
    }
    let show = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:.2}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    println!("{n} deviates per round, {runs} rounds (ns per deviate)");
    println!(
        "ziggurat (Gauss):    median {:.2} ns  [{}]",
        median(zig.clone()),
        show(&zig)
    );
    println!(
        "Box-Muller (before): median {:.2} ns  [{}]",
        median(bm.clone()),
        show(&bm)
    );
    println!(
        "ChaCha8 next_u64:    median {:.2} ns  [{}]",
        median(words.clone()),
        show(&words)
    );
}
