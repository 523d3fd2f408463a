//! The teacher's forward pass on one observation, in plain slices: no tensor, no allocation
//! per layer, no thread pool.
//!
//! Why not candle: every candle CPU matmul asks `candle_core::utils::get_num_threads()`, which,
//! when `RAYON_NUM_THREADS` is unset, calls `num_cpus::get_physical()`, which opens and parses
//! `/proc/cpuinfo` (candle 0.11.1, num_cpus 1.17). A rollout asks the network once a step, so
//! each step paid three file reads; with two rollout threads they serialised in the kernel
//! (6 s of sys time for 100 100 CartPole steps). The arithmetic itself never ran in parallel:
//! these products are below gemm's threading threshold.
//!
//! **Same bits as candle.** For a `(1, in)` observation, candle calls
//! `gemm::gemm` 0.19, which transposes the product (the destination is a row) and, for
//! `out · 1 ≤ 256`, runs its horizontal micro-kernel; for wider layers its row-major gemv. On
//! x86-64 with FMA (gemm's `fma` module, the one chosen without the `x86-v4` feature), both are
//! fused multiply-adds in eight f32 lanes followed by a fixed reduction, and this module does
//! exactly those operations in that order ([`dot_narrow`], [`dot_wide`]). A fused
//! multiply-add is exactly specified by IEEE 754, so the bits do not depend on how it is
//! executed: with the CPU's FMA unit when it has one (through `pulp`'s safe `V3` token), else
//! the correctly rounded `f32::mul_add` of the platform's libm. Candle on a CPU without FMA,
//! or on aarch64, sums in other orders; this path gives the x86-64 bits everywhere, which is
//! what the shipped teachers were trained, derived and measured with.
//!
//! One shape is left to candle ([`layer_is_plain`]): a layer wider than 256 with at most two
//! inputs (gemm's `gevv`).

/// gemm's f32 lane count in its `fma` module (AVX2: 8 × f32).
const LANES: usize = 8;

/// gemm's depth block for the horizontal kernel: depth beyond it is added to the partial sum.
const H_DEPTH_BLOCK: usize = 1024;

/// The widest layer gemm computes with its horizontal kernel (`m · n ≤ 16 · 16`, n = 1).
const H_MAX_OUT: usize = 256;

/// Whether this module computes a `(in → out)` layer (else candle does).
pub(crate) fn layer_is_plain(fan_in: usize, out: usize) -> bool {
    out <= H_MAX_OUT || fan_in > 2
}

/// gemm's horizontal-kernel dot product of one weight row with the input (`out ≤ 256`):
/// eight lanes of fused multiply-adds over each block of 1024, the tail loaded masked (zeros
/// in the unused lanes, which still take part in the fused multiply-add), the lanes reduced as
/// `((a0 + a4) + (a2 + a6)) + ((a1 + a5) + (a3 + a7))`; blocks after the first are added to
/// the sum so far.
#[inline(always)]
fn dot_narrow(w: &[f32], x: &[f32]) -> f32 {
    let mut total = 0.0f32;
    for (block, (wb, xb)) in w
        .chunks(H_DEPTH_BLOCK)
        .zip(x.chunks(H_DEPTH_BLOCK))
        .enumerate()
    {
        let mut acc = [0.0f32; LANES];
        let mut wc = wb.chunks_exact(LANES);
        let mut xc = xb.chunks_exact(LANES);
        for (w8, x8) in (&mut wc).zip(&mut xc) {
            for l in 0..LANES {
                acc[l] = w8[l].mul_add(x8[l], acc[l]);
            }
        }
        let (wt, xt) = (wc.remainder(), xc.remainder());
        if !wt.is_empty() {
            for l in 0..LANES {
                let (a, b) = if l < wt.len() {
                    (wt[l], xt[l])
                } else {
                    (0.0, 0.0)
                };
                acc[l] = a.mul_add(b, acc[l]);
            }
        }
        let sum = ((acc[0] + acc[4]) + (acc[2] + acc[6])) + ((acc[1] + acc[5]) + (acc[3] + acc[7]));
        // gemm: dst = beta·sum (beta = 1) for the first block, then fma(beta, sum, dst).
        total = if block == 0 { sum } else { total + sum };
    }
    total
}

/// gemm's row-major gemv dot product (`out > 256`, `in > 2`): eight accumulators of eight
/// lanes over blocks of 64, summed pairwise ((0+1) + (2+3)) + ((4+5) + (6+7)); then lanes of
/// eight into that sum; then its lanes added in order; then the last `in mod 8` products
/// fused one by one.
#[inline(always)]
fn dot_wide(w: &[f32], x: &[f32]) -> f32 {
    let k = w.len();
    let k_lane8 = k / (8 * LANES) * (8 * LANES);
    let k_lane = k / LANES * LANES;
    let mut accs = [[0.0f32; LANES]; 8];
    let mut depth = 0;
    while depth < k_lane8 {
        for (j, acc) in accs.iter_mut().enumerate() {
            let d = depth + j * LANES;
            for l in 0..LANES {
                acc[l] = w[d + l].mul_add(x[d + l], acc[l]);
            }
        }
        depth += 8 * LANES;
    }
    let add =
        |a: [f32; LANES], b: [f32; LANES]| -> [f32; LANES] { std::array::from_fn(|l| a[l] + b[l]) };
    let a01 = add(accs[0], accs[1]);
    let a23 = add(accs[2], accs[3]);
    let a45 = add(accs[4], accs[5]);
    let a67 = add(accs[6], accs[7]);
    let mut acc = add(add(a01, a23), add(a45, a67));
    while depth < k_lane {
        for l in 0..LANES {
            acc[l] = w[depth + l].mul_add(x[depth + l], acc[l]);
        }
        depth += LANES;
    }
    let mut sum = acc[0];
    for a in &acc[1..] {
        sum += *a;
    }
    while depth < k {
        sum = w[depth].mul_add(x[depth], sum);
        depth += 1;
    }
    sum
}

/// `y = W·x + b` for a row-major `(out, in)` weight, then ReLU when `relu` (candle's
/// `max(v, 0)`), into `y` (cleared first).
#[inline(always)]
fn layer(w: &[f32], b: &[f32], x: &[f32], relu: bool, y: &mut Vec<f32>) {
    let fan_in = x.len();
    let narrow = b.len() <= H_MAX_OUT;
    y.clear();
    for (row, &bias) in w.chunks_exact(fan_in).zip(b) {
        let s = if narrow {
            dot_narrow(row, x)
        } else {
            dot_wide(row, x)
        };
        let v = s + bias;
        y.push(if relu { v.max(0f32) } else { v });
    }
}

/// The MLP on one observation: `layers` are `(weight (out, in) row-major, bias)` from input to
/// output, every layer but the last followed by ReLU. Every layer must pass
/// [`layer_is_plain`] and the shapes must chain (the caller checked both).
pub(crate) fn forward(layers: &[(&[f32], &[f32])], x: &[f32]) -> Vec<f32> {
    let pass = Forward { layers, x };
    #[cfg(target_arch = "x86_64")]
    if let Some(v3) = pulp::x86::V3::try_new() {
        // Compiled with AVX2 and FMA, `f32::mul_add` is one instruction instead of a libm
        // call; the bits are the same either way.
        return v3.vectorize(pass);
    }
    pulp::NullaryFnOnce::call(pass)
}

/// The forward pass as a `pulp` job: its body must be inlined into the target-feature
/// function `vectorize` makes (a closure would be compiled on its own, without FMA).
struct Forward<'a> {
    layers: &'a [(&'a [f32], &'a [f32])],
    x: &'a [f32],
}

impl pulp::NullaryFnOnce for Forward<'_> {
    type Output = Vec<f32>;

    #[inline(always)]
    fn call(self) -> Vec<f32> {
        let mut h = self.x.to_vec();
        let mut next = Vec::new();
        let last = self.layers.len().saturating_sub(1);
        for (k, (w, b)) in self.layers.iter().enumerate() {
            layer(w, b, &h, k < last, &mut next);
            std::mem::swap(&mut h, &mut next);
        }
        h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn narrow_tail_lanes_and_reduction_order() {
        // Three inputs: lanes 0..3 fused, the rest fma(0, 0, 0) = 0; sum (a0 + 0) + (a2 + 0) ...
        let w = [1.0f32, 2.0, 3.0];
        let x = [4.0f32, 5.0, 6.0];
        assert_eq!(dot_narrow(&w, &x), (4.0 + 18.0) + 10.0);
        // Lane sums that cancel only in gemm's order: a0 = 1e8, a4 = -1e8, a1 = 1.
        let mut w = [0.0f32; 8];
        w[0] = 1e8;
        w[4] = -1e8;
        w[1] = 1.0;
        let x = [1.0f32; 8];
        assert_eq!(dot_narrow(&w, &x), 1.0);
        // Sequential summation would give (1e8 + 1) - 1e8 = 0 in f32.
        assert_eq!((1e8f32 + 1.0) - 1e8, 0.0);
    }

    #[test]
    fn blocks_beyond_1024_are_added_to_the_sum_so_far() {
        let w = vec![1.0f32; 1030];
        let x = vec![0.5f32; 1030];
        assert_eq!(dot_narrow(&w, &x), 512.0 + 3.0);
    }

    #[test]
    fn wide_rows_fuse_the_last_products_one_by_one() {
        let w: Vec<f32> = (0..70).map(|i| i as f32).collect();
        let x = vec![1.0f32; 70];
        assert_eq!(dot_wide(&w, &x), (0..70).sum::<i32>() as f32);
        assert!(layer_is_plain(2, 256) && layer_is_plain(3, 300) && !layer_is_plain(2, 300));
    }
}
