//! Streaming anti-alias decimation for [`super::synthesis::Synthesiser::run_streaming`]:
//! the same Kaiser stages as [`crate::dsp::Decimator`], fed sample by
//! sample, computing only the kept outputs, in polyphase form so that the
//! dot products run across consecutive outputs (SIMD lanes, no horizontal
//! sums) instead of along the taps. No allocation once the buffers have
//! grown to one block.
//!
//! Each output is `sum_p sum_j h[j f + p] x[(k + j) f + p]` summed in that
//! order (phase outer, tap inner), in every lane and in the scalar tail
//! alike, so the AVX2 and the portable builds give the same bits. The order
//! differs from [`crate::dsp::FirDecimator::process`]'s eight-lane dot
//! product: results agree to round-off (~1e-16 relative), not bit for bit,
//! which is why only the shortcut path (not the committed fixtures' full
//! path) uses it.

use crate::dsp::{Biquad, FirDecimator};

/// Outputs computed together (eight AVX2 vectors of four: eight
/// independent sums per tap, enough to cover the addition's latency; four
/// left the kernel bound by it).
const LANES: usize = 32;

/// One decimating FIR stage fed sample by sample.
#[derive(Debug, Clone)]
pub struct StreamFir {
    factor: usize,
    /// Polyphase taps: `phase_taps[p][j] = h[j factor + p]`.
    phase_taps: Vec<Vec<f64>>,
    /// Pending input by phase: `buffers[p][i] = x[(base + i) factor + p]`.
    buffers: Vec<Vec<f64>>,
    /// Input samples seen.
    seen: usize,
    /// Index (in phase samples) of `buffers[p][0]`.
    base: usize,
    /// Next output index.
    next_out: usize,
    taps_len: usize,
}

impl StreamFir {
    /// A stage with the taps and factor of `stage`.
    pub fn new(stage: &FirDecimator) -> Self {
        let f = stage.factor();
        let h = stage.taps();
        let phase_taps = (0..f)
            .map(|p| h.iter().skip(p).step_by(f).copied().collect())
            .collect();
        Self {
            factor: f,
            phase_taps,
            buffers: vec![Vec::new(); f],
            seen: 0,
            base: 0,
            next_out: 0,
            taps_len: h.len(),
        }
    }

    /// Appends input samples (consecutive, after all earlier ones).
    #[inline]
    pub fn push(&mut self, x: &[f64]) {
        let f = self.factor;
        if f == 1 {
            self.buffers[0].extend_from_slice(x);
            self.seen += x.len();
            return;
        }
        // Sample j of `x` is x[seen + j], of phase (seen + j) mod f.
        let first_phase = self.seen % f;
        for (q, b) in self.buffers.iter_mut().enumerate() {
            let skip = (q + f - first_phase) % f;
            if skip < x.len() {
                // Every f-th sample from `skip` on: the first of each chunk
                // of f (an exact-length iterator, so `extend` writes without
                // a capacity check per sample, unlike `step_by`'s).
                b.extend(x[skip..].chunks(f).map(|c| c[0]));
            }
        }
        self.seen += x.len();
    }

    /// Computes every output whose support has arrived, appending them to
    /// `out`, and drops the input no later output needs.
    pub fn drain_outputs(&mut self, kernel: Kernel, out: &mut Vec<f64>) {
        if self.seen < self.taps_len {
            return;
        }
        // Output k needs x[k f .. k f + L).
        let available = (self.seen - self.taps_len) / self.factor + 1;
        if available <= self.next_out {
            return;
        }
        let n = available - self.next_out;
        let offset = self.next_out - self.base;
        let start = out.len();
        out.resize(start + n, 0.0);
        kernel(&self.phase_taps, &self.buffers, offset, &mut out[start..]);
        self.next_out = available;
        // Keep from the next output's first input on.
        let drop = self.next_out - self.base;
        for b in &mut self.buffers {
            let d = drop.min(b.len());
            b.drain(..d);
        }
        self.base = self.next_out;
    }
}

/// The FIR kernel: `out[i] = sum_p sum_j taps[p][j] buffers[p][offset + i + j]`.
pub type Kernel = fn(&[Vec<f64>], &[Vec<f64>], usize, &mut [f64]);

#[inline(always)]
fn kernel_impl(taps: &[Vec<f64>], buffers: &[Vec<f64>], offset: usize, out: &mut [f64]) {
    let n = out.len();
    let full = n / LANES * LANES;
    let mut i = 0;
    while i < full {
        let mut acc = [0.0f64; LANES];
        for (h, x) in taps.iter().zip(buffers) {
            let x = &x[offset + i..];
            for (j, &hj) in h.iter().enumerate() {
                let xs: &[f64; LANES] = x[j..j + LANES].try_into().expect("lane block");
                for w in 0..LANES {
                    acc[w] += hj * xs[w];
                }
            }
        }
        out[i..i + LANES].copy_from_slice(&acc);
        i += LANES;
    }
    for (i, o) in out.iter_mut().enumerate().skip(full) {
        let mut acc = 0.0;
        for (h, x) in taps.iter().zip(buffers) {
            let x = &x[offset + i..];
            for (j, &hj) in h.iter().enumerate() {
                acc += hj * x[j];
            }
        }
        *o = acc;
    }
}

/// The kernel compiled for AVX2 (same operations in the same order, no FMA
/// contraction: the bits equal the portable build's).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn kernel_avx2(taps: &[Vec<f64>], buffers: &[Vec<f64>], offset: usize, out: &mut [f64]) {
    kernel_impl(taps, buffers, offset, out)
}

fn kernel_portable(taps: &[Vec<f64>], buffers: &[Vec<f64>], offset: usize, out: &mut [f64]) {
    kernel_impl(taps, buffers, offset, out)
}

/// The kernel for this CPU.
pub fn pick_kernel() -> Kernel {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return |t, b, o, out| unsafe { kernel_avx2(t, b, o, out) };
        }
    }
    kernel_portable
}

/// The transposed direct form II state `[s1, s2]` of `q` in the DC steady
/// state for a constant input `x0`, as [`Biquad::filter_in_place`] starts.
pub fn biquad_steady_state(q: &Biquad, x0: f64) -> [f64; 2] {
    let [_, b1, b2] = q.b;
    let [a1, a2] = q.a;
    let y0 = q.dc_gain() * x0;
    let s2 = b2 * x0 - a2 * y0;
    let s1 = b1 * x0 - a1 * y0 + s2;
    [s1, s2]
}

/// [`Biquad::filter_in_place`] on the first `len` samples of two series at
/// once, continuing from and updating their states (the same operations in
/// the same order per series: the two recursions interleave, which hides
/// the latency of each).
pub fn biquad_pair_in_place(
    q: &Biquad,
    x: &mut [Vec<f64>; 2],
    len: usize,
    state: &mut [[f64; 2]; 2],
) {
    let [b0, b1, b2] = q.b;
    let [a1, a2] = q.a;
    let [[mut p1, mut p2], [mut q1, mut q2]] = *state;
    let [xa, xb] = x;
    for (u, v) in xa[..len].iter_mut().zip(&mut xb[..len]) {
        let (xu, xv) = (*u, *v);
        let yu = b0 * xu + p1;
        let yv = b0 * xv + q1;
        p1 = b1 * xu - a1 * yu + p2;
        q1 = b1 * xv - a1 * yv + q2;
        p2 = b2 * xu - a2 * yu;
        q2 = b2 * xv - a2 * yv;
        *u = yu;
        *v = yv;
    }
    *state = [[p1, p2], [q1, q2]];
}

/// [`biquad_pair_in_place`] one sample at a time, for running inside
/// another loop: the recursion is a chain of four dependent operations per
/// sample (~16 cycles), which alone leaves the core idle; stepped from the
/// force sampler's serial loop (the previous block's samples while the
/// next block's forces are computed) it runs in that loop's shadow. Same
/// operations in the same order per series as [`biquad_pair_in_place`].
pub struct BiquadLag<'a> {
    b: [f64; 3],
    a: [f64; 2],
    /// The two series' states side by side, `[s1 of a, s1 of b]` and
    /// `[s2 of a, s2 of b]` (one two-lane vector each).
    s1: [f64; 2],
    s2: [f64; 2],
    xa: &'a mut [f64],
    xb: &'a mut [f64],
    pos: usize,
}

impl<'a> BiquadLag<'a> {
    /// Filters `xa` and `xb` (equal lengths) in place from `state`.
    pub fn new(q: &Biquad, state: [[f64; 2]; 2], xa: &'a mut [f64], xb: &'a mut [f64]) -> Self {
        let len = xa.len().min(xb.len());
        let (xa, _) = xa.split_at_mut(len);
        let (xb, _) = xb.split_at_mut(len);
        let [[p1, p2], [q1, q2]] = state;
        Self {
            b: q.b,
            a: q.a,
            s1: [p1, q1],
            s2: [p2, q2],
            xa,
            xb,
            pos: 0,
        }
    }

    /// An idle lag (nothing to filter).
    pub fn idle() -> BiquadLag<'static> {
        BiquadLag {
            b: [0.0; 3],
            a: [0.0; 2],
            s1: [0.0; 2],
            s2: [0.0; 2],
            xa: &mut [],
            xb: &mut [],
            pos: 0,
        }
    }

    /// Filters the next sample of both series, if any is left.
    #[inline(always)]
    pub fn step(&mut self) {
        let j = self.pos;
        if let (Some(u), Some(v)) = (self.xa.get_mut(j), self.xb.get_mut(j)) {
            let [b0, b1, b2] = self.b;
            let [a1, a2] = self.a;
            let (s1, s2) = (self.s1, self.s2);
            let x = [*u, *v];
            let y: [f64; 2] = std::array::from_fn(|i| b0 * x[i] + s1[i]);
            self.s1 = std::array::from_fn(|i| b1 * x[i] - a1 * y[i] + s2[i]);
            self.s2 = std::array::from_fn(|i| b2 * x[i] - a2 * y[i]);
            *u = y[0];
            *v = y[1];
            self.pos = j + 1;
        }
    }

    /// Filters what is left and returns the state.
    pub fn finish(mut self) -> [[f64; 2]; 2] {
        while self.pos < self.xa.len() {
            self.step();
        }
        [[self.s1[0], self.s2[0]], [self.s1[1], self.s2[1]]]
    }
}

/// Both kernels, for the test that they agree bit for bit.
#[cfg(test)]
fn kernels() -> Vec<Kernel> {
    vec![kernel_portable, pick_kernel()]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dsp::Decimator;

    fn signal(n: usize) -> Vec<f64> {
        (0..n)
            .map(|i| {
                let t = i as f64 / 4096.0;
                (2.0 * std::f64::consts::PI * 14.6 * t).sin() + 0.3 * (977.0 * t).cos()
            })
            .collect()
    }

    /// The streamed cascade gives the decimator's outputs to round-off,
    /// whatever the block sizes, and both kernel builds the same bits.
    #[test]
    fn streamed_cascade_equals_the_decimator() {
        let dec = Decimator::design(4096.0, 8, 204.8, 90.0);
        let x = signal(20_000);
        let (mut scratch, mut want) = (Vec::new(), Vec::new());
        dec.process(&x, &mut scratch, &mut want);
        let mut results = Vec::new();
        for kernel in kernels() {
            for block in [1usize, 7, 1000, 20_000] {
                let mut stages: Vec<StreamFir> = dec.stages().iter().map(StreamFir::new).collect();
                let mut got = Vec::new();
                let mut mid = Vec::new();
                for chunk in x.chunks(block) {
                    stages[0].push(chunk);
                    mid.clear();
                    stages[0].drain_outputs(kernel, &mut mid);
                    stages[1].push(&mid);
                    stages[1].drain_outputs(kernel, &mut got);
                }
                assert_eq!(got.len(), want.len());
                let err = got
                    .iter()
                    .zip(&want)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert!(err < 1e-14, "block {block}: {err}");
                results.push(got);
            }
        }
        for r in &results[1..] {
            assert_eq!(r, &results[0]);
        }
    }

    /// The lagged housing filter, stepped for part of a block and finished,
    /// gives `biquad_pair_in_place`'s bits and state.
    #[test]
    fn biquad_lag_equals_the_pair_filter() {
        let q = Biquad {
            b: [0.2, 0.1, -0.05],
            a: [-1.6, 0.7],
        };
        let xa = signal(5000);
        let xb: Vec<f64> = xa.iter().map(|v| 0.3 * v - 0.1).collect();
        let start = [
            biquad_steady_state(&q, xa[0]),
            biquad_steady_state(&q, xb[0]),
        ];
        let mut want = [xa.clone(), xb.clone()];
        let mut want_state = start;
        biquad_pair_in_place(&q, &mut want, 5000, &mut want_state);
        for stepped in [0usize, 1, 2500, 5000, 9000] {
            let (mut a, mut b) = (xa.clone(), xb.clone());
            let mut state = start;
            for (lo, hi) in [(0usize, 1234usize), (1234, 5000)] {
                let mut lag = BiquadLag::new(&q, state, &mut a[lo..hi], &mut b[lo..hi]);
                for _ in 0..stepped {
                    lag.step();
                }
                state = lag.finish();
            }
            assert_eq!(a, want[0], "stepped {stepped}");
            assert_eq!(b, want[1], "stepped {stepped}");
            assert_eq!(state, want_state);
        }
    }
}
