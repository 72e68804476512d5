//! Whether smaller weights pay before a kernel exists for them: a tick-like set of dense layers
//! (3.0 MB of f32 weights) run with f32, bf16 and int8 weights (int8: one scale a row applied
//! after the dot), each with `dfn::nn`'s summation order, warm and with a 64 MB buffer touched
//! between passes (the weights then come from memory, as in a game whose frame ran in
//! between). The kernels are local copies of the layer loop, compiled with AVX2 like the
//! runtime's default kernels (copies because the runtime has no int8 layer yet: once it has,
//! `cargo bench --bench tick -- "by precision"` measures the real ones and this bench can go);
//! docs/performance.md ("Smaller weights") has the figures.
//!
//! `cargo bench --bench weight_bytes` (x86-64 with AVX2; 400 passes of each, percentiles).

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::hint::black_box;
    use std::time::Instant;

    const LANES: usize = 16;

    /// A stored weight widened exactly to f32.
    trait Weight: Copy {
        fn widen(self) -> f32;
    }

    impl Weight for f32 {
        #[inline(always)]
        fn widen(self) -> f32 {
            self
        }
    }

    impl Weight for u16 {
        #[inline(always)]
        fn widen(self) -> f32 {
            f32::from_bits((self as u32) << 16)
        }
    }

    impl Weight for i8 {
        #[inline(always)]
        fn widen(self) -> f32 {
            self as f32
        }
    }

    /// `dfn::nn::dot`'s order: 16 lanes, the tail into lane 0, the lane tree.
    #[inline(always)]
    fn dot<W: Weight>(a: &[W], b: &[f32]) -> f32 {
        let (ca, ta) = a.as_chunks::<LANES>();
        let (cb, tb) = b.as_chunks::<LANES>();
        let mut acc = [0.0f32; LANES];
        for (x, y) in ca.iter().zip(cb) {
            for i in 0..LANES {
                acc[i] += x[i].widen() * y[i];
            }
        }
        let mut t = 0.0f32;
        for (x, y) in ta.iter().zip(tb) {
            t += x.widen() * y;
        }
        acc[0] += t;
        let mut w = LANES;
        while w > 1 {
            w /= 2;
            for i in 0..w {
                acc[i] += acc[i + w];
            }
        }
        acc[0]
    }

    /// `y[o] = dot(W[o], x) * scale[o] + b[o]` (no scale: `dot + b`).
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[target_feature(enable = "avx2")]
    unsafe fn rows<W: Weight>(w: &[W], scale: Option<&[f32]>, b: &[f32], x: &[f32], y: &mut [f32]) {
        let n = x.len();
        for (o, (yo, &bo)) in y.iter_mut().zip(b).enumerate() {
            let d = dot(&w[o * n..][..n], x);
            *yo = match scale {
                Some(s) => d * s[o] + bo,
                None => d + bo,
            };
        }
    }

    /// Deterministic values in [-0.5, 0.5).
    fn values(n: usize, k: u32) -> Vec<f32> {
        (0..n)
            .map(|i| {
                let h = (i as u32).wrapping_mul(2_654_435_761).wrapping_add(k) >> 8;
                h as f32 / 16_777_216.0 - 0.5
            })
            .collect()
    }

    pub fn main() {
        if !std::is_x86_feature_detected!("avx2") {
            println!("weight_bytes: skipped (needs x86-64 with AVX2)");
            return;
        }
        let shapes = [
            (256usize, 256usize),
            (512, 512),
            (256, 512),
            (128, 384),
            (384, 128),
            (128, 128),
            (256, 176),
            (512, 256),
        ];
        let total: usize = shapes.iter().map(|(o, i)| o * i).sum();
        let wf: Vec<Vec<f32>> = (0..shapes.len())
            .map(|j| values(shapes[j].0 * shapes[j].1, j as u32))
            .collect();
        let wb: Vec<Vec<u16>> = wf
            .iter()
            .map(|v| v.iter().map(|x| (x.to_bits() >> 16) as u16).collect())
            .collect();
        let wq: Vec<Vec<i8>> = wf
            .iter()
            .map(|v| v.iter().map(|x| (x * 254.0) as i8).collect())
            .collect();
        let scales: Vec<Vec<f32>> = shapes.iter().map(|&(o, _)| vec![1.0 / 254.0; o]).collect();
        let bias: Vec<Vec<f32>> = shapes.iter().map(|&(o, _)| vec![0.01; o]).collect();
        let xs: Vec<Vec<f32>> = shapes.iter().map(|&(_, i)| values(i, 99)).collect();
        let mut ys: Vec<Vec<f32>> = shapes.iter().map(|&(o, _)| vec![0.0; o]).collect();
        let mut junk = vec![0u8; 64 << 20];
        println!(
            "{total} weights: f32 {:.2} MB, bf16 {:.2} MB, int8 {:.2} MB",
            total as f64 * 4e-6,
            total as f64 * 2e-6,
            total as f64 * 1e-6
        );
        for evict in [false, true] {
            let mut t: [Vec<f64>; 3] = Default::default();
            for pass in 0..400u32 {
                for (p, times) in t.iter_mut().enumerate() {
                    if evict {
                        for k in (0..junk.len()).step_by(64) {
                            junk[k] = junk[k].wrapping_add(pass as u8);
                        }
                    }
                    let start = Instant::now();
                    for j in 0..shapes.len() {
                        let (b, x, y) = (&bias[j], &xs[j], &mut ys[j]);
                        // SAFETY: the CPU supports AVX2 (checked at the start of `main`).
                        unsafe {
                            match p {
                                0 => rows(&wf[j], None, b, x, y),
                                1 => rows(&wb[j], None, b, x, y),
                                _ => rows(&wq[j], Some(&scales[j]), b, x, y),
                            }
                        }
                    }
                    times.push(start.elapsed().as_secs_f64() * 1e6);
                    black_box(&ys);
                }
            }
            for v in t.iter_mut() {
                v.sort_by(f64::total_cmp);
            }
            let q = |v: &[f64], f: f64| v[((v.len() - 1) as f64 * f) as usize];
            for (name, f) in [("p50", 0.5), ("p99", 0.99)] {
                println!(
                    "{:<7} {name}: f32 {:6.1} µs, bf16 {:6.1} µs, int8 {:6.1} µs",
                    if evict { "evicted" } else { "warm" },
                    q(&t[0], f),
                    q(&t[1], f),
                    q(&t[2], f)
                );
            }
        }
        black_box(&junk);
    }
}

fn main() {
    #[cfg(target_arch = "x86_64")]
    x86::main();
    #[cfg(not(target_arch = "x86_64"))]
    println!("weight_bytes: skipped (needs x86-64 with AVX2)");
}
