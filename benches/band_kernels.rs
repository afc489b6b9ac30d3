//! Cost of the band kernels of a Newmark step on the rig's shape (83 DOF,
//! half-bandwidth 11, as `rotordaq simulate` reports for paper case 1):
//! the refactorization of an effective stiffness `K + a0 M + a1 C` in
//! reused storage (what a speed ramp does every few steps and at every
//! contact event after a speed update), the padded solve, and the product
//! `M p + C q`. The matrices are synthetic but diagonally dominant, so no
//! pivot fails. Rounds alternate between the kernels; prints the median and
//! range of the thread CPU time per call, ns (on a shared machine the wall
//! time includes the time other processes held the core).
//!
//!     cargo bench --bench band_kernels
//!     ROTORDAQ_BENCH_RUNS=15 cargo bench --bench band_kernels
//!     ROTORDAQ_NO_SIMD=1 cargo bench --bench band_kernels   # the baseline

use rotordaq::linalg::{BandLu, BandMatrix, Dense};
use std::hint::black_box;

/// CPU time of the calling thread, s (`CLOCK_THREAD_CPUTIME_ID`: ns
/// resolution, where `getrusage` counts in scheduler ticks).
fn thread_cpu() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime fills the struct we pass; nothing else is touched.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// A band matrix of half-bandwidth `b` with entries in -5..5 off the
/// diagonal and `diag` plus that on it; `seed` varies the pattern.
fn band(n: usize, b: usize, diag: f64, seed: usize) -> BandMatrix {
    let mut a = Dense::zeros(n);
    for i in 0..n {
        for j in i.saturating_sub(b)..(i + b + 1).min(n) {
            let v = ((i * 7 + j * 13 + seed) % 11) as f64 - 5.0;
            *a.at(i, j) = if i == j { diag + v } else { v };
        }
    }
    BandMatrix::from_dense(&a, b)
}

fn main() {
    let (n, b) = (83, 11);
    let runs: usize = std::env::var("ROTORDAQ_BENCH_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(9);
    let k = band(n, b, 200.0, 0);
    let m = band(n, b, 40.0, 3);
    let c = band(n, b, 20.0, 5);
    let terms = [(1.0, &k), (4e4, &m), (2e2, &c)];
    let mut lu = BandLu::combination(&terms).expect("diagonally dominant");
    let x: Vec<f64> = (0..n + 2 * b)
        .map(|i| {
            if (b..b + n).contains(&i) {
                (i as f64 * 0.7).sin()
            } else {
                0.0
            }
        })
        .collect();
    let (mut xp, mut y) = (x.clone(), vec![0.0; n]);
    let calls = 20_000;
    let mut per_call: [Vec<f64>; 3] = Default::default();
    for _ in 0..runs {
        let t = thread_cpu();
        for _ in 0..calls {
            assert!(lu.refactor_combination(black_box(&terms)));
        }
        per_call[0].push((thread_cpu() - t) / calls as f64);
        let t = thread_cpu();
        for _ in 0..calls {
            xp.copy_from_slice(&x);
            lu.solve_padded(black_box(&mut xp));
        }
        per_call[1].push((thread_cpu() - t) / calls as f64);
        let t = thread_cpu();
        for _ in 0..calls {
            BandMatrix::mul_vec2_padded(&m, black_box(&x), &c, &x, &mut y);
            black_box(&y);
        }
        per_call[2].push((thread_cpu() - t) / calls as f64);
    }
    let simd = if rotordaq::linalg::avx2() {
        "AVX2"
    } else {
        "baseline"
    };
    println!("band kernels, n {n}, b {b} ({simd}), {runs} rounds of {calls} calls:");
    for (name, v) in ["refactorization", "padded solve", "product M p + C q"]
        .iter()
        .zip(per_call.iter_mut())
    {
        v.sort_by(f64::total_cmp);
        println!(
            "  {name:<20} median {:7.0} ns per call (range {:.0}-{:.0})",
            v[v.len() / 2] * 1e9,
            v[0] * 1e9,
            v[v.len() - 1] * 1e9
        );
    }
}
