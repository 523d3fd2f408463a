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

/// Rows of a batch computed together by the AVX2 kernel: each weight vector is loaded once
/// for this many observations (eight accumulators of eight lanes stay in registers).
#[cfg(target_arch = "x86_64")]
const ROWS: usize = 8;

/// The batched forward pass in AVX2 + FMA through `pulp`'s safe `V3` token.
#[cfg(target_arch = "x86_64")]
mod avx {
    use super::{H_DEPTH_BLOCK, LANES, ROWS, dot_wide};
    use pulp::{Simd as _, cast, f32x8, x86::V3};

    /// [`dot_narrow`] of one weight row with `ROWS` inputs at once: for each input the same
    /// fused multiply-adds in the same lanes and order (the tail a masked load, zeros
    /// beyond it), the same lane reduction and block sums, so each result has its bits;
    /// only the weights' loads are shared.
    #[inline(always)]
    fn dots<const R: usize>(v3: V3, w: &[f32], xs: &[&[f32]; R]) -> [f32; R] {
        let mut total = [0.0f32; R];
        let mut start = 0;
        while start < w.len() {
            let end = (start + H_DEPTH_BLOCK).min(w.len());
            let (w8s, w_tail) = pulp::as_arrays::<LANES, f32>(&w[start..end]);
            let x8s: [(&[[f32; LANES]], &[f32]); R] =
                std::array::from_fn(|i| pulp::as_arrays::<LANES, f32>(&xs[i][start..end]));
            let mut acc = [v3.splat_f32s(0.0); R];
            for (k, w8) in w8s.iter().enumerate() {
                let w8: f32x8 = cast(*w8);
                for (a, x) in acc.iter_mut().zip(&x8s) {
                    *a = v3.mul_add_f32s(w8, cast(x.0[k]), *a);
                }
            }
            if !w_tail.is_empty() {
                let w8 = v3.partial_load_f32s(w_tail);
                for (a, x) in acc.iter_mut().zip(&x8s) {
                    *a = v3.mul_add_f32s(w8, v3.partial_load_f32s(x.1), *a);
                }
            }
            for (t, a) in total.iter_mut().zip(acc) {
                let a: [f32; LANES] = cast(a);
                let sum = ((a[0] + a[4]) + (a[2] + a[6])) + ((a[1] + a[5]) + (a[3] + a[7]));
                *t = if start == 0 { sum } else { *t + sum };
            }
            start = end;
        }
        total
    }

    /// One layer on `x.len() / fan_in` inputs stored row after row, into `y` (cleared
    /// first), every row's outputs with the bits [`super::layer`] gives that row.
    #[inline(always)]
    fn layer_rows(
        v3: V3,
        (w, b): (&[f32], &[f32]),
        x: &[f32],
        fan_in: usize,
        relu: bool,
        y: &mut Vec<f32>,
    ) {
        let out = b.len();
        let n = x.len() / fan_in;
        y.clear();
        y.resize(n * out, 0.0);
        let finish = |s: f32, bias: f32| {
            let v = s + bias;
            if relu { v.max(0f32) } else { v }
        };
        let rows = |r: usize| &x[r * fan_in..(r + 1) * fan_in];
        if out > super::H_MAX_OUT {
            for r in 0..n {
                for (j, (row, &bias)) in w.chunks_exact(fan_in).zip(b).enumerate() {
                    y[r * out + j] = finish(dot_wide(row, rows(r)), bias);
                }
            }
            return;
        }
        let mut r0 = 0;
        while r0 + ROWS <= n {
            let xs: [&[f32]; ROWS] = std::array::from_fn(|i| rows(r0 + i));
            for (j, (row, &bias)) in w.chunks_exact(fan_in).zip(b).enumerate() {
                for (i, s) in dots(v3, row, &xs).into_iter().enumerate() {
                    y[(r0 + i) * out + j] = finish(s, bias);
                }
            }
            r0 += ROWS;
        }
        for r in r0..n {
            let xs = [rows(r)];
            for (j, (row, &bias)) in w.chunks_exact(fan_in).zip(b).enumerate() {
                y[r * out + j] = finish(dots(v3, row, &xs)[0], bias);
            }
        }
    }

    /// The batched pass as a `pulp` job, its body inlined into `vectorize`'s target-feature
    /// function.
    pub(super) struct Rows<'a> {
        pub(super) v3: V3,
        pub(super) layers: &'a [(&'a [f32], &'a [f32])],
        pub(super) x: &'a [f32],
        pub(super) fan_in: usize,
    }

    impl pulp::NullaryFnOnce for Rows<'_> {
        type Output = Vec<f32>;

        #[inline(always)]
        fn call(self) -> Vec<f32> {
            let mut h = self.x.to_vec();
            let mut next = Vec::new();
            let mut fan_in = self.fan_in;
            let last = self.layers.len().saturating_sub(1);
            for (k, &(w, b)) in self.layers.iter().enumerate() {
                layer_rows(self.v3, (w, b), &h, fan_in, k < last, &mut next);
                fan_in = b.len();
                std::mem::swap(&mut h, &mut next);
            }
            h
        }
    }
}

/// [`forward`] on a batch: `x` holds the inputs row after row (`n · in` values, `in` the
/// first layer's); returns the `n · out` scores row after row, each row with the bits
/// [`forward`] gives it alone. With AVX2 and FMA the rows run together; without, one by one.
pub(crate) fn forward_rows(layers: &[(&[f32], &[f32])], x: &[f32]) -> Vec<f32> {
    let Some(&(w0, b0)) = layers.first() else {
        return x.to_vec();
    };
    let fan_in = if b0.is_empty() {
        0
    } else {
        w0.len() / b0.len()
    };
    if fan_in == 0 {
        return Vec::new();
    }
    #[cfg(target_arch = "x86_64")]
    if let Some(v3) = pulp::x86::V3::try_new() {
        return v3.vectorize(avx::Rows {
            v3,
            layers,
            x,
            fan_in,
        });
    }
    x.chunks_exact(fan_in)
        .flat_map(|row| forward_scalar(layers, row))
        .collect()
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
    #[cfg(target_arch = "x86_64")]
    if let Some(v3) = pulp::x86::V3::try_new() {
        // The same operations as below, in eight-lane AVX2 registers (the compiler does not
        // find that layout itself).
        return v3.vectorize(avx::Rows {
            v3,
            layers,
            x,
            fan_in: x.len(),
        });
    }
    forward_scalar(layers, x)
}

/// [`forward`] without AVX2: each fused multiply-add by `f32::mul_add` (the platform's
/// correctly rounded one), the same bits.
pub(crate) fn forward_scalar(layers: &[(&[f32], &[f32])], x: &[f32]) -> Vec<f32> {
    pulp::NullaryFnOnce::call(Forward { layers, x })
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

    /// A deterministic pseudo-random f32 in [-1, 1).
    fn draw(state: &mut u64) -> f32 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*state >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    }

    #[test]
    fn a_batch_gives_every_row_the_bits_it_gets_alone() {
        let mut s = 7u64;
        // Shapes: the shipped teachers' (4 and 6 inputs, 256 wide), a tail in every layer,
        // a layer deeper than 1024, one wider than 256.
        for dims in [
            vec![4, 256, 256, 2],
            vec![6, 256, 256, 3],
            vec![3, 13, 27],
            vec![1030, 5, 2],
            vec![9, 300, 4],
        ] {
            let weights: Vec<(Vec<f32>, Vec<f32>)> = dims
                .windows(2)
                .map(|d| {
                    let w = (0..d[0] * d[1]).map(|_| draw(&mut s)).collect();
                    let b = (0..d[1]).map(|_| draw(&mut s)).collect();
                    (w, b)
                })
                .collect();
            let layers: Vec<(&[f32], &[f32])> =
                weights.iter().map(|(w, b)| (&w[..], &b[..])).collect();
            for n in [1, 7, 8, 9, 21] {
                let x: Vec<f32> = (0..n * dims[0]).map(|_| 3.0 * draw(&mut s)).collect();
                let batch = forward_rows(&layers, &x);
                let out = *dims.last().unwrap();
                assert_eq!(batch.len(), n * out);
                let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                for r in 0..n {
                    let row = &x[r * dims[0]..(r + 1) * dims[0]];
                    // The reference: the scalar loop, gemm's operations one by one.
                    let reference = forward_scalar(&layers, row);
                    let at = format!("{dims:?} n {n} row {r}");
                    assert_eq!(
                        bits(&batch[r * out..(r + 1) * out]),
                        bits(&reference),
                        "{at}"
                    );
                    assert_eq!(bits(&forward(&layers, row)), bits(&reference), "{at}");
                }
            }
        }
    }

    #[test]
    fn wide_rows_fuse_the_last_products_one_by_one() {
        let w: Vec<f32> = (0..70).map(|i| i as f32).collect();
        let x = vec![1.0f32; 70];
        assert_eq!(dot_wide(&w, &x), (0..70).sum::<i32>() as f32);
        assert!(layer_is_plain(2, 256) && layer_is_plain(3, 300) && !layer_is_plain(2, 300));
    }
}
