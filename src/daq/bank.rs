//! The IIR filters of the analog channels (AC coupling, then the
//! Butterworth anti-alias sections), four channels at a time.
//!
//! Every channel whose chain is a cascade of second-order sections runs
//! them at the solver rate, one sample per step. The channels are
//! independent, so the bank puts four of them side by side, section by
//! section, in the lanes of one vector: each lane performs exactly the
//! operations of [`Biquad::process`] in the same order (products, then
//! differences and sums; no fused multiply-add), so the outputs are the
//! same bits as channel-by-channel filtering, with or without AVX2.
//!
//! Channels are grouped by the number of sections in their chain; a
//! group's last quad is padded with idle lanes. The bank owns the running
//! state; the channels' own [`Biquad`]s keep the coefficients (for
//! responses) and are where settling is computed, then loaded here.

use super::filter::Biquad;

/// Four lanes of one section: coefficients and transposed-direct-form-II
/// state.
#[derive(Clone, Debug, Default)]
struct Section4 {
    b0: [f64; 4],
    b1: [f64; 4],
    b2: [f64; 4],
    a1: [f64; 4],
    a2: [f64; 4],
    s1: [f64; 4],
    s2: [f64; 4],
}

/// Up to four channels with the same number of sections.
#[derive(Clone, Debug)]
struct Quad {
    sections: Vec<Section4>,
}

/// The banked channels' filters.
#[derive(Clone, Debug, Default)]
pub(super) struct IirBank {
    quads: Vec<Quad>,
    /// Per channel: its (quad, lane), if banked.
    slot: Vec<Option<(usize, usize)>>,
    /// Per quad: the lanes' input and output of the current step.
    x: Vec<[f64; 4]>,
    y: Vec<[f64; 4]>,
}

impl IirBank {
    /// A bank of the channels whose chain `chains[c]` is `Some` (the
    /// sections in order; channels with an empty chain are left out too).
    pub fn new(chains: &[Option<Vec<Biquad>>]) -> Self {
        let mut bank = IirBank {
            quads: Vec::new(),
            slot: vec![None; chains.len()],
            x: Vec::new(),
            y: Vec::new(),
        };
        let mut lens: Vec<usize> = chains.iter().flatten().map(Vec::len).collect();
        lens.sort_unstable();
        lens.dedup();
        for len in lens.into_iter().filter(|&l| l > 0) {
            let members: Vec<usize> = (0..chains.len())
                .filter(|&c| chains[c].as_ref().is_some_and(|s| s.len() == len))
                .collect();
            for group in members.chunks(4) {
                let q = bank.quads.len();
                let mut sections = vec![Section4::default(); len];
                for (lane, &c) in group.iter().enumerate() {
                    bank.slot[c] = Some((q, lane));
                    for (s, b) in sections.iter_mut().zip(chains[c].iter().flatten()) {
                        put(s, lane, b);
                    }
                }
                bank.quads.push(Quad { sections });
            }
        }
        bank.x = vec![[0.0; 4]; bank.quads.len()];
        bank.y = vec![[0.0; 4]; bank.quads.len()];
        bank
    }

    /// Channel `c`'s (quad, lane), if it is filtered here.
    #[inline]
    pub fn slot(&self, c: usize) -> Option<(usize, usize)> {
        self.slot.get(c).copied().flatten()
    }

    /// Loads channel `c`'s state from its sections `chain` (after they
    /// were settled).
    pub fn load(&mut self, c: usize, chain: impl IntoIterator<Item = Biquad>) {
        if let Some((q, lane)) = self.slot(c) {
            for (s, b) in self.quads[q].sections.iter_mut().zip(chain) {
                put(s, lane, &b);
            }
        }
    }

    /// Sets the input of the lane `(q, lane)` for the next [`Self::process`].
    #[inline]
    pub fn set_input(&mut self, (q, lane): (usize, usize), x: f64) {
        self.x[q][lane] = x;
    }

    /// The output of the lane `(q, lane)` after the last [`Self::process`].
    #[inline]
    pub fn output(&self, (q, lane): (usize, usize)) -> f64 {
        self.y[q][lane]
    }

    /// Filters the inputs set for this step, one sample per lane.
    pub fn process(&mut self) {
        for ((q, x), y) in self.quads.iter_mut().zip(&self.x).zip(&mut self.y) {
            *y = run(&mut q.sections, *x);
        }
    }
}

/// Writes section `b` into lane `lane` of `s`.
fn put(s: &mut Section4, lane: usize, b: &Biquad) {
    let (s1, s2) = b.state();
    s.b0[lane] = b.b[0];
    s.b1[lane] = b.b[1];
    s.b2[lane] = b.b[2];
    s.a1[lane] = b.a[0];
    s.a2[lane] = b.a[1];
    s.s1[lane] = s1;
    s.s2[lane] = s2;
}

/// The cascade on four lanes.
#[inline]
fn run(sections: &mut [Section4], x: [f64; 4]) -> [f64; 4] {
    #[cfg(target_arch = "x86_64")]
    if crate::linalg::avx2() {
        // SAFETY: AVX2 is present (checked at run time).
        return unsafe { simd::run(sections, x) };
    }
    let mut x = x;
    for s in sections {
        for l in 0..4 {
            // Biquad::process, lane by lane
            let y = s.b0[l] * x[l] + s.s1[l];
            s.s1[l] = s.b1[l] * x[l] - s.a1[l] * y + s.s2[l];
            s.s2[l] = s.b2[l] * x[l] - s.a2[l] * y;
            x[l] = y;
        }
    }
    x
}

#[cfg(target_arch = "x86_64")]
mod simd {
    use super::Section4;
    use std::arch::x86_64::*;

    #[target_feature(enable = "avx2")]
    pub unsafe fn run(sections: &mut [Section4], x: [f64; 4]) -> [f64; 4] {
        // SAFETY (all loads and stores): each array holds four f64.
        unsafe {
            let ld = |a: &[f64; 4]| _mm256_loadu_pd(a.as_ptr());
            let mut x = ld(&x);
            for s in sections {
                let y = _mm256_add_pd(_mm256_mul_pd(ld(&s.b0), x), ld(&s.s1));
                let s1 = _mm256_add_pd(
                    _mm256_sub_pd(_mm256_mul_pd(ld(&s.b1), x), _mm256_mul_pd(ld(&s.a1), y)),
                    ld(&s.s2),
                );
                let s2 = _mm256_sub_pd(_mm256_mul_pd(ld(&s.b2), x), _mm256_mul_pd(ld(&s.a2), y));
                _mm256_storeu_pd(s.s1.as_mut_ptr(), s1);
                _mm256_storeu_pd(s.s2.as_mut_ptr(), s2);
                x = y;
            }
            let mut out = [0.0; 4];
            _mm256_storeu_pd(out.as_mut_ptr(), x);
            out
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::daq::filter::{butterworth, highpass1};

    /// Six channels of three chain lengths, against each channel's own
    /// cascade run sample by sample: the same bits.
    #[test]
    fn bank_gives_the_bits_of_channel_by_channel_filtering() {
        let dt = 1e-5;
        let chain = |fc: f64, order: u32, ac: bool| {
            let mut c: Vec<Biquad> = ac
                .then(|| highpass1(0.1 * fc / 1000.0, dt))
                .into_iter()
                .collect();
            c.extend(butterworth(order, fc, dt));
            c
        };
        let chains = vec![
            Some(chain(2560.0, 8, true)),
            Some(chain(1000.0, 8, true)),
            None,
            Some(chain(2560.0, 4, false)),
            Some(chain(3000.0, 8, true)),
            Some(chain(500.0, 8, true)),
            Some(chain(2000.0, 8, true)),
        ];
        let mut bank = IirBank::new(&chains);
        let mut own: Vec<Vec<Biquad>> = chains
            .iter()
            .map(|c| c.clone().unwrap_or_default())
            .collect();
        assert!(bank.slot(2).is_none() && bank.slot(0).is_some() && bank.slot(6).is_some());
        // settle channel 1 on a constant, as the chain does at its start
        let mut v = 0.3;
        for b in &mut own[1] {
            v = b.settle(v);
        }
        bank.load(1, own[1].iter().copied());
        for k in 0..2000 {
            let x: Vec<f64> = (0..chains.len())
                .map(|c| ((k * (c + 3)) as f64 * 0.37).sin() + 1e-3 * c as f64)
                .collect();
            for (c, &xc) in x.iter().enumerate() {
                if let Some(s) = bank.slot(c) {
                    bank.set_input(s, xc);
                }
            }
            bank.process();
            let y: Vec<f64> = (0..chains.len())
                .map(|c| bank.slot(c).map_or(0.0, |s| bank.output(s)))
                .collect();
            for c in [0, 1, 3, 4, 5, 6] {
                let mut r = x[c];
                for b in &mut own[c] {
                    r = b.process(r);
                }
                assert_eq!(r.to_bits(), y[c].to_bits(), "channel {c}, step {k}");
            }
        }
    }
}
