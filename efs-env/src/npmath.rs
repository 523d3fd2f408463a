//! The exact floating-point primitives the Gymnasium ports need (SPEC §0.3, §2.5, §2.7).
//!
//! * [`pow2`]: glibc `pow(x, 2.0)`, which numpy's float64 scalar `x**2` calls and which is not
//!   always equal to `x * x`.
//! * [`np_cos_f32`] / [`np_sin_f32`]: numpy 2.4's float32 SIMD cosine and sine (the FMA
//!   Cody-Waite kernel), which differ from libm's `cosf` / `sinf` in some inputs.
//! * [`py_max`] / [`py_min`]: Python's `max` / `min` of two floats (NaN in the first argument
//!   propagates, as in Gymnasium's `bound` and numpy's `clip`).

use std::hint::black_box;

/// glibc `pow(x, 2.0)`.
///
/// LLVM rewrites `x.powf(2.0)` and `x.powi(2)` into `x * x`; passing the exponent through
/// [`black_box`] keeps the libm call (checked against `vectors/pow2_vectors.csv`).
#[inline]
pub fn pow2(x: f64) -> f64 {
    x.powf(black_box(2.0))
}

/// Python's `max(a, b)` for floats: `b` if `b > a`, else `a`.
#[inline]
pub fn py_max(a: f64, b: f64) -> f64 {
    if b > a { b } else { a }
}

/// Python's `min(a, b)` for floats: `b` if `b < a`, else `a`.
#[inline]
pub fn py_min(a: f64, b: f64) -> f64 {
    if b < a { b } else { a }
}

/// `min(max(x, lo), hi)` with Python semantics (Gymnasium's `bound`, numpy's scalar `clip`
/// for the finite bounds used here).
#[inline]
pub fn clip(x: f64, lo: f64, hi: f64) -> f64 {
    py_min(py_max(x, lo), hi)
}

const TWO_OVER_PI: f32 = f32::from_bits(0x3f22_f983);
const CW_HI: f32 = f32::from_bits(0xbfc9_0fd8);
const CW_MED: f32 = f32::from_bits(0xb4a8_885a);
const CW_LO: f32 = f32::from_bits(0xa7c2_34c4);
const RINT_MAGIC: f32 = f32::from_bits(0x4b40_0000);
const C8: f32 = f32::from_bits(0x37cc_730b);
const C6: f32 = f32::from_bits(0xbab6_036e);
const C4: f32 = f32::from_bits(0x3d2a_aa9e);
const S9: f32 = f32::from_bits(0x363e_9dde);
const S7: f32 = f32::from_bits(0xb950_35dd);
const S5: f32 = f32::from_bits(0x3c08_88cd);
const S3: f32 = f32::from_bits(0xbe2a_aaab);
/// Largest |x| numpy reduces with Cody-Waite for the cosine: `71476.0625f`.
const MAX_CODY_COS: f32 = f32::from_bits(0x478b_9a08);
/// Largest |x| numpy reduces with Cody-Waite for the sine: `117435.992f` (= 117435.9921875).
const MAX_CODY_SIN: f32 = f32::from_bits(0x47e5_5dff);

/// The shared kernel: `cosine` selects cos (quadrant + 1) or sin.
#[inline]
fn np_sincos_kernel(x: f32, cosine: bool) -> f32 {
    let q = (x * TWO_OVER_PI + RINT_MAGIC) - RINT_MAGIC;
    let mut r = q.mul_add(CW_HI, x);
    r = q.mul_add(CW_MED, r);
    r = q.mul_add(CW_LO, r);
    let r2 = r * r;
    let mut c = C8.mul_add(r2, C6);
    c = c.mul_add(r2, C4);
    c = c.mul_add(r2, -0.5);
    c = c.mul_add(r2, 1.0);
    let mut s = S9.mul_add(r2, S7);
    s = s.mul_add(r2, S5);
    s = s.mul_add(r2, S3);
    s = s.mul_add(r2, 0.0);
    s = s.mul_add(r, r);
    // q is an integer of magnitude below 2^17 here, so the conversion is exact.
    let k = (q as i32).wrapping_add(i32::from(cosine));
    let p = if k & 1 == 0 { s } else { c };
    if k & 2 == 2 { 0.0 - p } else { p }
}

/// numpy's float32 `cos` on CPUs with FMA (SPEC §2.5).
pub fn np_cos_f32(x: f32) -> f32 {
    if x.is_nan() {
        f32::NAN
    } else if x.abs() <= MAX_CODY_COS {
        np_sincos_kernel(x, true)
    } else {
        x.cos()
    }
}

/// numpy's float32 `sin` on CPUs with FMA (SPEC §2.5).
pub fn np_sin_f32(x: f32) -> f32 {
    if x.is_nan() {
        f32::NAN
    } else if x.abs() <= MAX_CODY_SIN {
        np_sincos_kernel(x, false)
    } else {
        x.sin()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vectors(name: &str) -> String {
        let path = crate::reference::classic_reference_dir()
            .unwrap()
            .join("vectors")
            .join(name);
        std::fs::read_to_string(&path).unwrap()
    }

    #[test]
    fn pow2_matches_glibc_on_every_hazard_vector() {
        let text = vectors("pow2_vectors.csv");
        let mut lines = text.lines();
        assert_eq!(
            lines.next().unwrap(),
            "x,x_bits,glibc_pow_x_2,pow_bits,x_times_x,mul_bits"
        );
        let mut rows = 0;
        let mut mul_equal = 0;
        for line in lines {
            let f: Vec<&str> = line.split(',').collect();
            let x = f64::from_bits(u64::from_str_radix(f[1], 16).unwrap());
            assert_eq!(x.to_bits(), f[0].parse::<f64>().unwrap().to_bits());
            let want = u64::from_str_radix(f[3], 16).unwrap();
            assert_eq!(pow2(x).to_bits(), want, "pow({x}, 2) for {line}");
            let mul = u64::from_str_radix(f[5], 16).unwrap();
            assert_eq!((x * x).to_bits(), mul);
            // What LLVM turns the "obvious" spellings into.
            let naive = black_box(x).powi(2);
            if naive.to_bits() == want {
                mul_equal += 1;
            }
            rows += 1;
        }
        assert_eq!(rows, 300);
        assert_eq!(mul_equal, 0, "powi(2) is x*x, which never matches here");
    }

    #[test]
    fn f32_trig_matches_numpy_on_every_vector() {
        let text = vectors("f32_trig_vectors.csv");
        let mut lines = text.lines();
        assert_eq!(
            lines.next().unwrap(),
            "x_bits,x,numpy_cos_bits,numpy_cos,numpy_sin_bits,numpy_sin,libm_cosf_bits,libm_sinf_bits"
        );
        let hex = |s: &str| u32::from_str_radix(s, 16).unwrap();
        let (mut rows, mut libm_differs, mut libm_cosf_ok, mut libm_sinf_ok) = (0, 0, 0, 0);
        for line in lines {
            let f: Vec<&str> = line.split(',').collect();
            let x = f32::from_bits(hex(f[0]));
            assert_eq!(np_cos_f32(x).to_bits(), hex(f[2]), "cos {line}");
            assert_eq!(np_sin_f32(x).to_bits(), hex(f[4]), "sin {line}");
            if hex(f[2]) != hex(f[6]) || hex(f[4]) != hex(f[7]) {
                libm_differs += 1;
            }
            // Rust's f32::cos/sin are glibc's cosf/sinf here.
            libm_cosf_ok += usize::from(black_box(x).cos().to_bits() == hex(f[6]));
            libm_sinf_ok += usize::from(black_box(x).sin().to_bits() == hex(f[7]));
            rows += 1;
        }
        assert_eq!(rows, 4808);
        assert_eq!(libm_differs, 548);
        assert_eq!((libm_cosf_ok, libm_sinf_ok), (4808, 4808));
    }

    #[test]
    fn f32_trig_edges() {
        assert_eq!(f64::from(MAX_CODY_COS), 71476.0625);
        assert_eq!(f64::from(MAX_CODY_SIN), 117435.9921875);
        assert!(np_cos_f32(f32::NAN).is_nan());
        assert!(np_sin_f32(f32::INFINITY).is_nan());
        assert_eq!(np_sin_f32(-0.0).to_bits(), (-0.0f32).to_bits());
        assert_eq!(np_cos_f32(0.0), 1.0);
        // Beyond Cody-Waite's range numpy falls back to libm.
        assert_eq!(
            np_cos_f32(1.0e6).to_bits(),
            black_box(1.0e6f32).cos().to_bits()
        );
        assert_eq!(
            np_sin_f32(-3.0e5).to_bits(),
            black_box(-3.0e5f32).sin().to_bits()
        );
    }

    #[test]
    fn python_min_max() {
        assert!(clip(f64::NAN, -1.0, 1.0).is_nan());
        assert_eq!(clip(2.0, -1.0, 1.0), 1.0);
        assert_eq!(clip(-2.0, -1.0, 1.0), -1.0);
        assert_eq!(clip(0.5, -1.0, 1.0), 0.5);
        assert_eq!(py_max(-0.0, 0.0).to_bits(), (-0.0f64).to_bits());
    }
}
