//! `sunsky bench`: the real-time loop's budgets, measured in one process so that a shared, noisy
//! machine slows every configuration alike. Two loops live side by side on one device: N lights
//! (default 256) and 1 light, same scene, same day cycle. Blocks of frames alternate
//! (N with capture, N without, 1 with capture) for several rounds, and each configuration's FPS is
//! the median of its blocks, so a burst of load elsewhere costs one block, not a verdict.
//!
//! Budgets (ratios and counts only; absolute FPS is printed, never asserted):
//! - capture every frame costs at most 10%: FPS(N, capture) >= 0.90 FPS(N, no capture);
//! - the static maps are cached: FPS(N, capture) >= 0.90 FPS(1, capture);
//! - the pool allocates nothing after warm-up (both loops);
//! - resident memory grows by at most 4 MiB over all measured frames (at least 2000);
//! - the render thread never waits on a capture.

use crate::frame_loop::{rss_bytes, FrameLoop, LoopSettings, RunReport};
use crate::renderer::{InsertObject, RenderConfig};
use crate::scene::Scene;
use crate::vk::VulkanCore;
use anyhow::{bail, Result};
use std::sync::Arc;

#[derive(Clone, Debug)]
pub struct BenchSettings {
    pub width: u32,
    pub height: u32,
    /// Lights of the many-lights loop.
    pub lights: u32,
    /// Frames per block.
    pub block: u64,
    pub rounds: u32,
}

impl Default for BenchSettings {
    fn default() -> Self {
        BenchSettings { width: 640, height: 480, lights: 256, block: 100, rounds: 10 }
    }
}

/// One budget: its figure, its bound, and whether it was met.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Check {
    pub name: &'static str,
    pub value: f64,
    pub bound: f64,
    /// `value >= bound` (true) or `value <= bound` (false).
    pub at_least: bool,
    pub pass: bool,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct ConfigFigures {
    pub lights: u32,
    pub capture: bool,
    /// Median over blocks.
    pub fps: f64,
    pub block_fps: Vec<f64>,
    pub frame_ms_p50: f64,
    pub frame_ms_p99: f64,
    pub captures_done: u64,
    pub captures_skipped: u64,
    pub estimates_done: u64,
    pub estimate_ms: f64,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchReport {
    pub device: String,
    pub width: u32,
    pub height: u32,
    pub threads: usize,
    pub many_capture: ConfigFigures,
    pub many_no_capture: ConfigFigures,
    pub one_capture: ConfigFigures,
    pub measured_frames: u64,
    pub rss_start_bytes: u64,
    pub rss_end_bytes: u64,
    pub device_bytes: u64,
    pub checks: Vec<Check>,
    pub pass: bool,
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    if s.is_empty() {
        0.0
    } else if s.len() % 2 == 1 {
        s[s.len() / 2]
    } else {
        0.5 * (s[s.len() / 2 - 1] + s[s.len() / 2])
    }
}

fn figures(lights: u32, capture: bool, runs: &[RunReport]) -> ConfigFigures {
    let block_fps: Vec<f64> = runs.iter().map(|r| r.fps).collect();
    let sum = |f: fn(&RunReport) -> u64| runs.iter().map(f).sum::<u64>();
    let est: u64 = sum(|r| r.estimates_done);
    ConfigFigures {
        lights,
        capture,
        fps: median(&block_fps),
        block_fps,
        frame_ms_p50: median(&runs.iter().map(|r| r.frame_ms.p50).collect::<Vec<_>>()),
        frame_ms_p99: runs.iter().map(|r| r.frame_ms.p99).fold(0.0, f64::max),
        captures_done: sum(|r| r.captures_done),
        captures_skipped: sum(|r| r.captures_skipped),
        estimates_done: est,
        estimate_ms: if est > 0 {
            runs.iter().map(|r| r.estimate_ms * r.estimates_done as f64).sum::<f64>() / est as f64
        } else {
            0.0
        },
    }
}

/// Runs the benchmark; `progress(done, total)` after each block.
pub fn run(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    object: &InsertObject,
    s: &BenchSettings,
    progress: &mut dyn FnMut(u64, u64, &str),
) -> Result<BenchReport> {
    if s.block == 0 || s.rounds == 0 {
        bail!("bench: block ({}) and rounds ({}) must be at least 1", s.block, s.rounds);
    }
    let settings = |lights: u32| LoopSettings {
        config: RenderConfig { width: s.width, height: s.height, ref_shadow_res: 512, ..Default::default() },
        lights,
        ref_lights: 64,
        ..Default::default()
    };
    progress(0, 0, &format!("setting up {} lights", s.lights));
    let mut many = FrameLoop::new(core.clone(), scene.clone(), object.clone(), settings(s.lights))?;
    progress(0, 0, "setting up 1 light");
    let mut one = FrameLoop::new(core.clone(), scene.clone(), object.clone(), settings(1))?;
    // Pipelines, caches and allocator arenas settle in the first frames; one unmeasured block each.
    progress(0, 0, "warming up");
    for lp in [&mut many, &mut one] {
        lp.run(s.block.min(50), 1, None, &mut |_| {})?;
        lp.run(s.block.min(50), 0, None, &mut |_| {})?;
    }
    let rss_start = rss_bytes();
    let allocations0 = core.allocations_made();
    let total = 3 * s.block * s.rounds as u64;
    let (mut mc, mut mn, mut oc) = (Vec::new(), Vec::new(), Vec::new());
    let mut done = 0;
    let configs = [(0usize, "N lights, capture"), (1, "N lights, no capture"), (2, "1 light, capture")];
    for round in 0..s.rounds as usize {
        for j in 0..3 {
            let (which, name) = configs[(round + j) % 3];
            progress(done, total, name);
            let r = match which {
                0 => many.run(s.block, 1, None, &mut |_| {})?,
                1 => many.run(s.block, 0, None, &mut |_| {})?,
                _ => one.run(s.block, 1, None, &mut |_| {})?,
            };
            [&mut mc, &mut mn, &mut oc][which].push(r);
            done += s.block;
        }
    }
    progress(done, total, "done");
    let rss_end = rss_bytes();
    let device_bytes = core.allocator_totals().1;
    let many_capture = figures(s.lights, true, &mc);
    let many_no_capture = figures(s.lights, false, &mn);
    let one_capture = figures(1, true, &oc);
    let all: Vec<&RunReport> = mc.iter().chain(&mn).chain(&oc).collect();
    let allocations = core.allocations_made() - allocations0;
    let waits: u64 = all.iter().map(|r| r.render_thread_waits).sum();
    let mib = 1024.0 * 1024.0;
    let check = |name, value: f64, bound: f64, at_least: bool| Check {
        name,
        value,
        bound,
        at_least,
        pass: if at_least { value >= bound } else { value <= bound },
    };
    let paired =
        |a: &[RunReport], b: &[RunReport]| median(&a.iter().zip(b).map(|(a, b)| a.fps / b.fps).collect::<Vec<_>>());
    let checks = vec![
        check("fps_capture_over_no_capture", paired(&mc, &mn), 0.90, true),
        check("fps_many_lights_over_one", paired(&mc, &oc), 0.90, true),
        check("pool_allocations_after_warmup", allocations as f64, 0.0, false),
        check("rss_growth_mib", (rss_end as f64 - rss_start as f64) / mib, 4.0, false),
        check("measured_frames", total as f64, 2000.0, true),
        check("render_thread_waits", waits as f64, 0.0, false),
    ];
    let pass = checks.iter().all(|c| c.pass);
    Ok(BenchReport {
        device: core.device_name.clone(),
        width: s.width,
        height: s.height,
        threads: std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        many_capture,
        many_no_capture,
        one_capture,
        measured_frames: total,
        rss_start_bytes: rss_start,
        rss_end_bytes: rss_end,
        device_bytes,
        checks,
        pass,
    })
}
