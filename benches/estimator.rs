//! Criterion benchmark of the light estimator on a 640x480 capture, single- and multi-threaded.
//! Run: `cargo bench --bench estimator`; criterion prints throughput in Melem/s (= Mpixel/s).
//! The capture is synthetic (no GPU needed): a ground/wall mix with sun and sky visibility
//! patterns and radiance from the model, so every pixel is usable.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use sunsky::estimator::{estimate, estimate_packed, pack_surface, EstimateInput, EstimateOptions, Method, PackedInput};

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
        let sh = if ((x / 40.0) as u32 + (y / 30.0) as u32) % 3 == 0 { 0.0 } else { 1.0 };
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

fn bench(c: &mut Criterion) {
    let (w, h) = (640u32, 480u32);
    let s = synthetic(w, h);
    let input = EstimateInput {
        width: w,
        height: h,
        albedo: &s.albedo,
        normal: &s.normal,
        shadow: &s.shadow,
        ambient: &s.ambient,
        radiance: &s.radiance,
        depth: None,
        bounce: None,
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
        bounce: None,
    };
    let loop_opts = EstimateOptions { method: Method::Plain, threads: 1, ..Default::default() };
    g.bench_with_input(BenchmarkId::new("Packed", "1-thread"), &loop_opts, |b, o| {
        b.iter(|| estimate_packed(&packed, o))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
