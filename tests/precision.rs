//! Reduced-precision weight matrices (`docs/model-format.md`, "Tensors"). A model converted to
//! bf16 loads and streams the bits of the same model with its weights rounded to bf16 and
//! stored as f32 (the kernel widens exactly and sums in the f32 order), alone and in a crowd.
//! A model converted to int8 (per-row scales) loads, streams deterministically and finitely,
//! alone and in a crowd alike. The container refuses either where the format does not allow
//! it.

use dfn::model::{Dtype, ModelError, ModelFile, ModelWriter, bf16_to_f32, f32_to_bf16};
use dfn::{Character, Crowd, Model, fixture};
use std::sync::Arc;

mod common;
use common::{bits, seeded};

fn fixture_bytes() -> Vec<u8> {
    fixture::control_model_bytes(
        fixture::dfn_default_dims(),
        &fixture::Hidden::dfn_default(),
        3,
    )
}

/// `bytes` with every weight matrix stored as `dtype`.
fn converted(bytes: &[u8], dtype: Dtype) -> Vec<u8> {
    let f = ModelFile::from_bytes(bytes).unwrap();
    f.to_bytes_with_weights(&f.manifest, dtype).unwrap()
}

fn stream(model: &Arc<Model>, ticks: usize) -> Vec<Vec<u32>> {
    let mut c = Character::new(model.clone(), &seeded(1, 17)).unwrap();
    (0..ticks)
        .map(|_| {
            c.tick();
            bits(&c)
        })
        .collect()
}

#[test]
fn bf16_streams_the_bits_of_its_widened_f32_twin() {
    let f32_bytes = fixture_bytes();
    let bf16 = converted(&f32_bytes, Dtype::Bf16);
    // The twin: the rounded weights widened back and stored as f32.
    let twin = converted(&bf16, Dtype::F32);
    assert_eq!(bf16[8], 2, "a file with bf16 tensors is version 2");
    assert_eq!(twin[8], 1, "an all-f32 file stays version 1");
    // Converting the twin again gives the same bf16 file, byte for byte.
    assert_eq!(converted(&twin, Dtype::Bf16), bf16);
    let (fb, ft) = (
        ModelFile::from_bytes(&bf16).unwrap(),
        ModelFile::from_bytes(&twin).unwrap(),
    );
    assert_eq!(fb.weight_dtype(), Some(Dtype::Bf16));
    assert_eq!(ft.weight_dtype(), Some(Dtype::F32));
    // Only the weight matrices changed storage; biases, norms, seed states stay f32.
    for e in &fb.manifest.tensors {
        assert_eq!(
            e.dtype == Dtype::Bf16,
            dfn::model::is_weight_matrix(e),
            "{}",
            e.name
        );
        assert_eq!(fb.values(&e.name), ft.values(&e.name), "{}", e.name);
    }
    eprintln!(
        "file sizes: f32 {} B, bf16 {} B",
        f32_bytes.len(),
        bf16.len()
    );
    assert!(bf16.len() * 10 < f32_bytes.len() * 6);

    let mb = Arc::new(Model::from_bytes(&bf16).unwrap());
    let mt = Arc::new(Model::from_bytes(&twin).unwrap());
    let mf = Arc::new(Model::from_bytes(&f32_bytes).unwrap());
    let (sb, st, sf) = (stream(&mb, 300), stream(&mt, 300), stream(&mf, 300));
    assert!(sb == st, "bf16 differs from its f32 twin");
    assert!(sb != sf, "rounding the weights changes the stream");
    assert!(
        sb.iter().flatten().all(|&b| f32::from_bits(b).is_finite()),
        "a bf16 stream stays finite"
    );

    // In a crowd (the batched kernels), each character is still itself ticked alone.
    crowd_ticks_as_alone(&mb, &mt);
}

/// Five characters of `crowd_model` ticked by a `Crowd` give the bits of the same five of
/// `alone_model` ticked one by one, for 60 ticks.
fn crowd_ticks_as_alone(crowd_model: &Arc<Model>, alone_model: &Arc<Model>) {
    let chars_of = |m: &Arc<Model>| -> Vec<Character> {
        (0..5)
            .map(|i| Character::new(m.clone(), &seeded(i % 2, 17 + i as u64)).unwrap())
            .collect()
    };
    let mut crowd = Crowd::new(crowd_model.clone(), 5).unwrap();
    let (mut chars, mut alone) = (chars_of(crowd_model), chars_of(alone_model));
    for _ in 0..60 {
        crowd.tick(&mut chars).unwrap();
        for (a, c) in alone.iter_mut().zip(&chars) {
            a.tick();
            assert_eq!(bits(a), bits(c));
        }
    }
}

#[test]
fn rounding_is_to_nearest_even_and_widening_exact() {
    assert_eq!(f32_to_bf16(1.0), 0x3f80);
    assert_eq!(bf16_to_f32(0x3f80), 1.0);
    // 1 + 2^-8 lies halfway between 1 and 1 + 2^-7: ties go to the even mantissa (1).
    assert_eq!(f32_to_bf16(1.0 + 1.0 / 256.0), 0x3f80);
    // 1 + 3 * 2^-8 lies halfway between 1 + 2^-7 and 1 + 2^-6: to the even one (1 + 2^-6).
    assert_eq!(f32_to_bf16(1.0 + 3.0 / 256.0), 0x3f82);
    assert_eq!(f32_to_bf16(-2.5), 0xc020);
    assert!(bf16_to_f32(f32_to_bf16(f32::MAX)).is_infinite());
    assert!(bf16_to_f32(f32_to_bf16(f32::NAN)).is_nan());
    for bits in (0..=u16::MAX).step_by(7) {
        let x = bf16_to_f32(bits);
        if x.is_finite() {
            assert_eq!(f32_to_bf16(x), bits, "{bits:#x}");
        }
    }
}

fn rechecksum(b: &mut [u8]) {
    let n = b.len() - 8;
    let c = dfn::model::checksum(&b[..n]);
    b[n..].copy_from_slice(&c.to_le_bytes());
}

#[test]
fn bf16_where_the_format_forbids_it_is_refused() {
    let bf16 = converted(&fixture_bytes(), Dtype::Bf16);
    // A version-1 header over bf16 tensors: a layout error naming the tensor.
    let mut b = bf16.clone();
    b[8] = 1;
    rechecksum(&mut b);
    match Model::from_bytes(&b) {
        Err(ModelError::Layout(m)) => assert!(m.contains("bf16 needs version 2"), "{m}"),
        other => panic!("{other:?}"),
    }
    // A bias, a norm or a seed state stored as bf16.
    let f = ModelFile::from_bytes(&bf16).unwrap();
    for target in ["prior_f.0.bias", "norm.std", "seed.walk"] {
        let mut w = ModelWriter::new();
        for e in &f.manifest.tensors {
            let v = f.values(&e.name).unwrap();
            if e.name == target || e.dtype == Dtype::Bf16 {
                w.add_bf16(&e.name, &e.shape, &v);
            } else {
                w.add(&e.name, &e.shape, v);
            }
        }
        match Model::from_bytes(&w.to_bytes(&f.manifest)) {
            Err(ModelError::Invalid(m)) => assert!(m.contains(target), "{m}"),
            other => panic!("{target}: {other:?}"),
        }
    }
    // A non-finite bf16 weight (infinity, then a NaN) is found at its index.
    for bad in [0x7f80u16, 0xffc1] {
        let mut w = ModelWriter::new();
        for e in &f.manifest.tensors {
            match e.dtype {
                Dtype::Bf16 => {
                    let mut bits = f.bf16_bits(&e.name).unwrap().to_vec();
                    if e.name == "post_f.1.weight" {
                        bits[5] = bad;
                    }
                    w.add_bf16_bits(&e.name, &e.shape, bits)
                }
                Dtype::F32 => w.add(&e.name, &e.shape, f.values(&e.name).unwrap()),
                Dtype::I8 => unreachable!("no int8 tensor in a bf16 conversion"),
            };
        }
        assert_eq!(
            Model::from_bytes(&w.to_bytes(&f.manifest)).unwrap_err(),
            ModelError::NonFinite {
                tensor: "post_f.1.weight".into(),
                index: 5
            }
        );
    }
    // A bf16 tensor whose words run past the blob (the manifest edited by hand: the writer
    // would lay the tensor out).
    let mut m = f.manifest.clone();
    let last = m.tensors.iter_mut().max_by_key(|e| e.offset).unwrap();
    last.dtype = Dtype::Bf16;
    last.shape = vec![1 << 20, 4];
    let text = ron::ser::to_string(&m).unwrap();
    let blob_at = u64::from_le_bytes(bf16[24..32].try_into().unwrap()) as usize;
    let blob = &bf16[blob_at..bf16.len() - 8];
    let new_at = (40 + text.len()).div_ceil(64) * 64;
    let mut bytes = bf16[..16].to_vec();
    for v in [text.len(), new_at, blob.len()] {
        bytes.extend_from_slice(&(v as u64).to_le_bytes());
    }
    bytes.extend_from_slice(text.as_bytes());
    bytes.resize(new_at, 0);
    bytes.extend_from_slice(blob);
    bytes.extend_from_slice(&[0; 8]);
    rechecksum(&mut bytes);
    match ModelFile::from_bytes(&bytes) {
        Err(ModelError::Layout(msg)) => assert!(msg.contains("runs past the blob"), "{msg}"),
        other => panic!("{:?}", other.map(|_| ())),
    }
}

#[test]
fn int8_streams_alone_and_in_a_crowd_alike() {
    let f32_bytes = fixture_bytes();
    let int8 = converted(&f32_bytes, Dtype::I8);
    assert_eq!(int8[8], 3, "a file with int8 tensors is version 3");
    let (fi, ff) = (
        ModelFile::from_bytes(&int8).unwrap(),
        ModelFile::from_bytes(&f32_bytes).unwrap(),
    );
    assert_eq!(fi.weight_dtype(), Some(Dtype::I8));
    for e in &fi.manifest.tensors {
        let (a, b) = (fi.values(&e.name).unwrap(), ff.values(&e.name).unwrap());
        if dfn::model::is_weight_matrix(e) {
            assert_eq!(e.dtype, Dtype::I8, "{}", e.name);
            // Each value within half a step of its row's scale.
            let (scales, _) = fi.i8_rows(&e.name).unwrap();
            let cols = e.shape[1];
            for (k, (x, y)) in a.iter().zip(&b).enumerate() {
                assert!(
                    (x - y).abs() <= 0.5001 * scales[k / cols],
                    "{} [{k}]",
                    e.name
                );
            }
        } else {
            assert_eq!((e.dtype, a), (Dtype::F32, b), "{}", e.name);
        }
    }
    // Converting again keeps the file; widening gives scale * q.
    assert_eq!(converted(&int8, Dtype::I8), int8);
    let widened = ModelFile::from_bytes(&converted(&int8, Dtype::F32)).unwrap();
    for e in &fi.manifest.tensors {
        assert_eq!(widened.values(&e.name), fi.values(&e.name), "{}", e.name);
    }
    eprintln!(
        "file sizes: f32 {} B, int8 {} B",
        f32_bytes.len(),
        int8.len()
    );
    assert!(int8.len() * 10 < f32_bytes.len() * 4);

    let mi = Arc::new(Model::from_bytes(&int8).unwrap());
    let mf = Arc::new(Model::from_bytes(&f32_bytes).unwrap());
    let si = stream(&mi, 300);
    assert!(si == stream(&mi, 300), "an int8 stream repeats");
    assert!(
        si != stream(&mf, 300),
        "quantising the weights changes the stream"
    );
    assert!(
        si.iter().flatten().all(|&b| f32::from_bits(b).is_finite()),
        "an int8 stream stays finite"
    );
    crowd_ticks_as_alone(&mi, &mi);
}

#[test]
fn quantisation_rounds_each_row_to_its_own_steps() {
    let (s, q) = dfn::model::quantise_i8(&[1.0, -0.5, 0.25, 0.0, 0.0, 0.0, -3.0, 1.5, 0.0], 3);
    assert_eq!(s, vec![1.0 / 127.0, 0.0, 3.0 / 127.0]);
    assert_eq!(q, vec![127, -64, 32, 0, 0, 0, -127, 64, 0]);
}

#[test]
fn int8_where_the_format_forbids_it_is_refused() {
    let int8 = converted(&fixture_bytes(), Dtype::I8);
    // A version-2 header over int8 tensors.
    let mut b = int8.clone();
    b[8] = 2;
    rechecksum(&mut b);
    match Model::from_bytes(&b) {
        Err(ModelError::Layout(m)) => assert!(m.contains("int8 needs version 3"), "{m}"),
        other => panic!("{other:?}"),
    }
    let f = ModelFile::from_bytes(&int8).unwrap();
    // Every tensor as stored, `target` quantised too, and `scale` as row 1's scale of
    // post_f.1.weight.
    let rewrite = |target: &str, scale: Option<f32>| {
        let mut w = ModelWriter::new();
        for e in &f.manifest.tensors {
            if e.dtype == Dtype::I8 {
                let (s, q) = f.i8_rows(&e.name).unwrap();
                let mut s = s.to_vec();
                if let (Some(v), "post_f.1.weight") = (scale, e.name.as_str()) {
                    s[1] = v;
                }
                w.add_i8(&e.name, &e.shape, s, q.to_vec());
            } else if e.name == target {
                let cols = *e.shape.last().unwrap();
                let (s, q) = dfn::model::quantise_i8(&f.values(&e.name).unwrap(), cols);
                w.add_i8(&e.name, &e.shape, s, q);
            } else {
                w.add(&e.name, &e.shape, f.values(&e.name).unwrap());
            }
        }
        Model::from_bytes(&w.to_bytes(&f.manifest))
    };
    for target in ["prior_f.0.bias", "norm.std", "seed.walk"] {
        match rewrite(target, None) {
            Err(ModelError::Invalid(m)) => assert!(m.contains(target), "{m}"),
            other => panic!("{target}: {:?}", other.map(|_| ())),
        }
    }
    // A scale that is not finite or is negative is found at its row.
    for bad in [f32::NAN, f32::INFINITY, -1.0] {
        assert_eq!(
            rewrite("", Some(bad)).unwrap_err(),
            ModelError::NonFinite {
                tensor: "post_f.1.weight".into(),
                index: 1
            },
            "{bad}"
        );
    }
}
