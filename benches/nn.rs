//! Benchmarks of the dense kernels in `dfn::nn` at the shapes the DFN runtime uses.

use criterion::{Criterion, criterion_group, criterion_main};
use dfn::nn::{GruCell, Linear, Precision};
use std::hint::black_box;

/// Deterministic pseudo-random parameters in `[-0.1, 0.1)`.
fn params(len: usize) -> Vec<f32> {
    let mut s = 0x2545_F491_4F6C_DD1Du64;
    (0..len)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            ((s >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.2
        })
        .collect()
}

fn linear(input: usize, output: usize) -> (Linear, Vec<f32>) {
    let layer = Linear {
        input,
        output,
        weight: 0,
        bias: output * input,
        precision: Precision::F32,
    };
    (layer, params(output * input + output))
}

fn bench_linear(c: &mut Criterion) {
    for (output, input) in [(256, 256), (128, 48 + 128)] {
        let (layer, p) = linear(input, output);
        let x = params(input);
        let mut y = vec![0.0; output];
        c.bench_function(&format!("linear_forward_{output}x{input}"), |b| {
            b.iter(|| layer.forward(black_box(&p), black_box(&x), black_box(&mut y)))
        });
    }
    for (output, input, batch) in [(256, 256, 8), (1024, 1024, 8)] {
        let (layer, p) = linear(input, output);
        let x = params(batch * input);
        let mut y = vec![0.0; batch * output];
        c.bench_function(
            &format!("linear_forward_batch_{output}x{input}_b{batch}"),
            |b| {
                b.iter(|| {
                    layer.forward_batch(black_box(&p), black_box(&x), black_box(&mut y), batch)
                })
            },
        );
        c.bench_function(&format!("linear_forward_x{batch}_{output}x{input}"), |b| {
            b.iter(|| {
                for (xr, yr) in x.chunks_exact(input).zip(y.chunks_exact_mut(output)) {
                    layer.forward(black_box(&p), black_box(xr), black_box(yr));
                }
            })
        });
    }
}

fn bench_gru(c: &mut Criterion) {
    let (input, hidden) = (48, 128);
    let g = 3 * hidden;
    let cell = GruCell {
        input,
        hidden,
        weight_ih: 0,
        weight_hh: g * input,
        bias_ih: g * input + g * hidden,
        bias_hh: g * input + g * hidden + g,
        precision_ih: Precision::F32,
        precision_hh: Precision::F32,
    };
    let p = params(g * input + g * hidden + 2 * g);
    for batch in [1, 8] {
        let x = params(batch * input);
        let h = params(batch * hidden);
        let mut h_out = vec![0.0; batch * hidden];
        let mut scratch = vec![0.0; cell.scratch_len(batch)];
        let name = if batch == 1 {
            format!("gru_forward_h{hidden}_i{input}")
        } else {
            format!("gru_forward_batch_h{hidden}_i{input}_b{batch}")
        };
        c.bench_function(&name, |b| {
            b.iter(|| {
                if batch == 1 {
                    cell.forward(
                        black_box(&p),
                        black_box(&x),
                        black_box(&h),
                        &mut h_out,
                        &mut scratch,
                    )
                } else {
                    cell.forward_batch(black_box(&p), &x, &h, &mut h_out, batch, &mut scratch)
                }
                black_box(&h_out);
            })
        });
    }
}

/// One DFN-sized layer with the kernel of each instruction set this CPU has, side by side.
fn bench_isa(c: &mut Criterion) {
    use dfn::nn::isa::Isa;
    for (output, input) in [(256, 256), (512, 512)] {
        let (layer, p) = linear(input, output);
        let x = params(input);
        let mut y = vec![0.0; output];
        let mut g = c.benchmark_group(format!(
            "linear_forward_{output}x{input} by instruction set"
        ));
        for set in Isa::ALL.into_iter().filter(|i| i.is_supported()) {
            g.bench_function(set.name(), |b| {
                b.iter(|| layer.forward_on(set, black_box(&p), black_box(&x), black_box(&mut y)))
            });
        }
        g.finish();
    }
}

criterion_group!(benches, bench_linear, bench_gru, bench_isa);
criterion_main!(benches);
