//! Criterion benchmark of the light estimator on a 640x480 capture, single- and multi-threaded,
//! with the machine's limit beside it: a streaming read of the same bytes each path reads
//! (`stream_read/*`). Run: `cargo bench --bench estimator`; criterion prints throughput in
//! Melem/s (= Mpixel/s). At the end a table gives each path as a fraction of its limit, timed in
//! the same run (the median of 31 runs each, interleaved).
//! The capture is synthetic (no GPU needed): a ground/wall mix with sun and sky visibility
//! patterns and radiance from the model, so every pixel is usable.

use criterion::{criterion_group, BenchmarkId, Criterion, Throughput};
use std::hint::black_box;
use sunsky_model::estimator::{
    estimate, estimate_packed, pack_surface, EstimateInput, EstimateOptions, Method, PackedInput,
};

struct Synthetic {
    albedo: Vec<[f32; 3]>,
    normal: Vec<[f32; 3]>,
    shadow: Vec<f32>,
    ambient: Vec<f32>,
    radiance: Vec<[f32; 3]>,
}

fn synthetic(w: u32, h: u32) -> Synthetic {
    let n = (w * h) as usize;
    let l = glam::Vec3::new(0.3, 0.7, 0.5).normalize();
    let (la, ld) = ([0.3f32, 0.35, 0.4], [1.0f32, 0.85, 0.8]);
    let mut s = Synthetic { albedo: vec![], normal: vec![], shadow: vec![], ambient: vec![], radiance: vec![] };
    for i in 0..n {
        let (x, y) = ((i as u32 % w) as f32, (i as u32 / w) as f32);
        let wall = y < h as f32 * 0.4;
        let nrm = if wall { glam::Vec3::Z } else { glam::Vec3::Y };
        let rho = [0.3 + 0.4 * ((x * 0.05).sin() * 0.5 + 0.5), 0.35, 0.25 + 0.2 * ((y * 0.07).cos() * 0.5 + 0.5)];
        let sh = if ((x / 40.0) as u32 + (y / 30.0) as u32).is_multiple_of(3) { 0.0 } else { 1.0 };
        let c = if wall { 0.5 } else { 0.6 + 0.4 * (y / h as f32) };
        let ndl = nrm.dot(l).max(0.0);
        // 1 % deterministic "noise" so the robust fit actually iterates.
        let k = 1.0 + 0.01 * (((i as u32).wrapping_mul(2654435761) >> 16) as f32 / 65535.0 - 0.5);
        s.radiance
            .push(std::array::from_fn(|ch| k * rho[ch] / std::f32::consts::PI * (la[ch] * c + ld[ch] * sh * ndl)));
        s.albedo.push(rho);
        s.normal.push(nrm.into());
        s.shadow.push(sh);
        s.ambient.push(c);
    }
    s
}

/// Every byte of `slices`, read once in order and summed (sixteen independent lanes, so the
/// adds do not chain and the loop vectorizes): what reading the estimator's input costs, with
/// nothing computed from it.
fn stream_read(slices: &[&[f32]]) -> f32 {
    let mut acc = [0.0f32; 16];
    for s in slices {
        let chunks = s.chunks_exact(16);
        let rest: f32 = chunks.remainder().iter().sum();
        for c in chunks {
            for (a, x) in acc.iter_mut().zip(c) {
                *a += x;
            }
        }
        acc[0] += rest;
    }
    acc.iter().sum()
}

/// The f32s of a slice of f32 arrays.
fn floats<const N: usize>(v: &[[f32; N]]) -> &[f32] {
    v.as_flattened()
}

fn bench(c: &mut Criterion) {
    let (w, h) = (640u32, 480u32);
    let s = synthetic(w, h);
    let input = EstimateInput {
        width: w,
        height: h,
        albedo: &s.albedo,
        normal: &s.normal,
        sun_shadow: &s.shadow,
        sky_visibility: &s.ambient,
        radiance: &s.radiance,
        depth: None,
        terms: None,
        sun_direction: [0.3, 0.7, 0.5],
        up: [0.0, 1.0, 0.0],
    };
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let mut g = c.benchmark_group("estimate_640x480");
    g.throughput(Throughput::Elements((w * h) as u64));
    g.sample_size(20);
    // The solver uses at most one thread per 64k pixels (5 at 640x480) and no more than `cores`.
    for method in [Method::Plain, Method::Robust] {
        for threads in [1, cores] {
            let opts = EstimateOptions { method, threads, ..Default::default() };
            let id = BenchmarkId::new(format!("{method:?}"), format!("{threads}-thread"));
            g.bench_with_input(id, &opts, |b, o| b.iter(|| estimate(&input, o).unwrap()));
        }
    }
    // The real-time loop's path: the worker estimates from the packed capture slot in place.
    let surface = pack_surface(&input);
    let radiance: Vec<[f32; 4]> = s.radiance.iter().map(|r| [r[0], r[1], r[2], 1.0]).collect();
    let packed = PackedInput {
        surface: &surface,
        radiance: &radiance,
        sun_shadow: &s.shadow,
        sun_direction: glam::Vec3::new(0.3, 0.7, 0.5).normalize().into(),
        sun_up: true,
        width: 0,
        row_step: 1,
        terms: None,
    };
    let loop_opts = EstimateOptions { method: Method::Plain, threads: 1, ..Default::default() };
    g.bench_with_input(BenchmarkId::new("Packed", "1-thread"), &loop_opts, |b, o| {
        b.iter(|| estimate_packed(&packed, o))
    });
    // The limits: the same bytes read and summed, nothing else.
    let slice_bytes = slice_layout(&s);
    let packed_bytes = packed_layout(&packed);
    g.bench_function(BenchmarkId::new("stream_read", "slice-layout"), |b| {
        b.iter(|| stream_read(black_box(&slice_bytes)))
    });
    g.bench_function(BenchmarkId::new("stream_read", "packed-layout"), |b| {
        b.iter(|| stream_read(black_box(&packed_bytes)))
    });
    g.finish();
    if std::env::args().any(|a| a == "--bench") {
        fractions(&input, &packed);
    }
}

/// What the offline path reads: albedo, normal, sun shadow, sky visibility, radiance.
fn slice_layout(s: &Synthetic) -> Vec<&[f32]> {
    vec![floats(&s.albedo), floats(&s.normal), &s.shadow, &s.ambient, floats(&s.radiance)]
}

/// What the loop's path reads: the packed surface, radiance, sun shadow.
fn packed_layout<'a>(p: &PackedInput<'a>) -> Vec<&'a [f32]> {
    vec![floats(p.surface), floats(p.radiance), p.sun_shadow]
}

/// Each path against its limit, timed in one run: 31 rounds, each timing every path once in
/// turn, medians printed (single-threaded, as the loop's worker runs).
fn fractions(input: &EstimateInput<'_>, packed: &PackedInput<'_>) {
    use std::time::Instant;
    let px = input.albedo.len() as f64;
    let slices = [input.albedo.as_flattened(), input.normal.as_flattened(), input.sun_shadow, input.sky_visibility];
    let slice_bytes: Vec<&[f32]> = slices.into_iter().chain([input.radiance.as_flattened()]).collect();
    let packed_bytes = packed_layout(packed);
    let one = |method| EstimateOptions { method, threads: 1, ..Default::default() };
    let (plain, robust) = (one(Method::Plain), one(Method::Robust));
    type Run<'a> = (&'static str, Box<dyn Fn() + 'a>, Vec<f64>);
    let mut runs: Vec<Run> = vec![
        (
            "limit: stream read, packed layout",
            Box::new(|| {
                black_box(stream_read(&packed_bytes));
            }),
            vec![],
        ),
        ("packed (the loop's path)", Box::new(|| drop(black_box(estimate_packed(packed, &plain)))), vec![]),
        (
            "limit: stream read, slice layout",
            Box::new(|| {
                black_box(stream_read(&slice_bytes));
            }),
            vec![],
        ),
        ("slice, plain (offline, with checks)", Box::new(|| drop(black_box(estimate(input, &plain)))), vec![]),
        ("slice, robust (offline, with checks)", Box::new(|| drop(black_box(estimate(input, &robust)))), vec![]),
    ];
    for _ in 0..31 {
        for (_, f, t) in runs.iter_mut() {
            let t0 = Instant::now();
            f();
            t.push(t0.elapsed().as_secs_f64());
        }
    }
    let mps: Vec<f64> = runs
        .iter_mut()
        .map(|(_, _, t)| {
            t.sort_by(f64::total_cmp);
            px / t[t.len() / 2] / 1e6
        })
        .collect();
    let bytes = |v: &[&[f32]]| v.iter().map(|s| s.len() * 4).sum::<usize>() as f64 / px;
    println!(
        "\nestimator throughput, {} pixels, 1 thread (Mpixel/s, median of 31 interleaved runs):",
        input.albedo.len()
    );
    let limit = |k: usize| if k < 2 { mps[0] } else { mps[2] };
    for (k, (name, _, _)) in runs.iter().enumerate() {
        let frac = match k {
            0 => format!("{:.0} B/pixel, {:.1} GB/s", bytes(&packed_bytes), mps[0] * bytes(&packed_bytes) / 1e3),
            2 => format!("{:.0} B/pixel, {:.1} GB/s", bytes(&slice_bytes), mps[2] * bytes(&slice_bytes) / 1e3),
            1 => format!("{:.0} % of its limit", 100.0 * mps[1] / limit(1)),
            _ => format!("{:.0} % of its limit; packed is {:.1}x faster", 100.0 * mps[k] / limit(k), mps[1] / mps[k]),
        };
        println!("  {name:<38} {:8.1}   {frac}", mps[k]);
    }
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
}
