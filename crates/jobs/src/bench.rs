//! `sunsky bench`: the real-time loop's budgets, measured in one process so that a shared, noisy
//! machine slows every configuration alike. Two loops live side by side on one device: N lights
//! (default 256) and 1 light, same scene, same day cycle.
//!
//! How it compares (the machines are shared: load from elsewhere comes and goes within seconds,
//! and a frame's cost changes with the sun's height, so what is compared must run close in time
//! and over the same frames of the day):
//! - a run is two segments of `segment` frames, capture on then off or off then on (alternating
//!   from run to run, so a drift favours neither), without draining the pipeline between them;
//! - a segment's FPS is taken from the render thread's frame times after its first `settle`
//!   frames, by when the frames in flight and the estimate of the other setting are done;
//! - the two loops take turns (N lights, 1 light, then 1, N, ...) and each pair of turns replays
//!   the same frames of the day cycle; later pairs walk on through the cycle;
//! - capture on / off is the median over the runs of both loops (N lights and 1 light) of
//!   on-FPS / off-FPS within a run, N lights over 1 the median over turn pairs of their on-FPS.
//!
//! Why both loops' runs count for capture on / off: a within-run ratio scatters by about 15 %
//! at 320x240 with bounce light (a run's two segments are half a second each, and what the
//! machine's other threads and a bounce refresh's steps take differs from one half second to
//! the next), so 15 runs leave the median about 4 % uncertain: too close to a 5 % budget. The
//! 1-light loop captures the same textures and runs the same estimate; its frames are no slower
//! than the N-lights loop's (the budget below holds them within 10 %), so the capture's share
//! of its frame is at least as large and counting its runs doubles the ratios without
//! flattering the budget. Both loops' medians are printed too.
//!
//! With `compare_copy`, a further loop (N lights, captures copied: `CapturePath::Copy`) takes
//! turns with them over the same frames: the loops' capture path against the copy path, in one
//! run (issue 19's before and after). With `compare_full_barriers`, a loop with full barriers
//! where its passes need one (as before barriers were derived from the passes' uses) does the
//! same.
//!
//! Budgets (ratios and counts only; absolute FPS is printed, never asserted):
//! - capture every frame costs at most 5% with zero-copy captures: FPS(N, capture) >= 0.95
//!   FPS(N, no capture) (measured 0.996, quartiles 0.979-1.001, on 2026-12-21 over the N-lights
//!   loop's runs alone), and at most 10% where they are copied (measured 0.977);
//! - the static maps are cached: FPS(N, capture) >= 0.90 FPS(1, capture);
//! - the pool allocates nothing after warm-up (both loops);
//! - resident memory grows by at most 4 MiB over all measured frames (at least 2000);
//! - the render thread never waits on a capture.

use anyhow::{bail, Result};
use std::sync::Arc;
use std::time::Instant;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::scene::Scene;
use sunsky_render::frame_loop::{rss_bytes, FrameLoop, LoopSettings, RunReport};
use sunsky_render::renderer::{CapturePath, CapturePathChoice, InsertObject, RenderConfig};

#[derive(Clone, Debug)]
pub struct BenchSettings {
    pub width: u32,
    pub height: u32,
    /// Lights of the many-lights loop.
    pub lights: u32,
    /// Frames per segment (capture on or off).
    pub segment: u64,
    /// Frames at the start of each segment that are not measured.
    pub settle: u64,
    /// Runs (pairs of segments, capture on and off) per loop and round.
    pub pairs: u64,
    pub rounds: u32,
    /// Bounce light in both loops (`renderer::loop_bounce`); with `bounce_cost`, a third loop,
    /// N lights without it, takes turns with them over the same frames for the cost of bounce
    /// light.
    pub bounce: Option<sunsky_render::renderer::LoopBounceSettings>,
    pub bounce_cost: bool,
    /// How the loops' captures reach the worker (`Auto`: zero-copy where the device can).
    pub capture_path: CapturePath,
    /// A further loop, N lights with captures copied, over the same frames.
    pub compare_copy: bool,
    /// A further loop, N lights with full barriers where its passes need one, over the same frames.
    pub compare_full_barriers: bool,
}

impl Default for BenchSettings {
    fn default() -> Self {
        BenchSettings {
            width: 640,
            height: 480,
            lights: 256,
            segment: 25,
            settle: 8,
            pairs: 3,
            rounds: 20,
            bounce: None,
            bounce_cost: true,
            capture_path: CapturePath::Auto,
            compare_copy: false,
            compare_full_barriers: false,
        }
    }
}

impl BenchSettings {
    fn check(&self) -> Result<()> {
        if self.segment == 0 || self.pairs == 0 || self.rounds == 0 {
            bail!(
                "bench: segment ({}), pairs ({}) and rounds ({}) must be at least 1",
                self.segment,
                self.pairs,
                self.rounds
            );
        }
        if self.settle + 2 > self.segment {
            bail!(
                "bench: segment ({}) must be at least settle ({}) + 2 frames (a segment's FPS needs two measured frames)",
                self.segment,
                self.settle
            );
        }
        Ok(())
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
    /// Median over segments.
    pub fps: f64,
    pub segment_fps: Vec<f64>,
    /// Over the measured frames of its segments.
    pub frame_ms_p50: f64,
    pub frame_ms_p99: f64,
    /// Over the loop's runs (captures happen in capture-on segments only).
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
    pub segment: u64,
    pub settle: u64,
    pub many_capture: ConfigFigures,
    pub many_no_capture: ConfigFigures,
    pub one_capture: ConfigFigures,
    /// FPS(capture) / FPS(no capture) within a run, over the runs of the N-lights loop and then
    /// of the 1-light loop: the budget's median is over all of them.
    pub capture_ratios: Vec<f64>,
    /// The same for the N-lights loop alone (the first half of `capture_ratios`).
    pub capture_ratios_many: Vec<f64>,
    /// Per pair of runs of the two loops (same frames of the day, one after the other):
    /// FPS(N, capture) / FPS(1, capture).
    pub lights_ratios: Vec<f64>,
    /// With bounce light: the N-lights loop without it, and per pair of runs over the same
    /// frames FPS(N, capture, bounce light) / FPS(N, capture, none): the cost of bounce light.
    pub no_bounce_capture: Option<ConfigFigures>,
    pub bounce_ratios: Vec<f64>,
    /// The bounce caches' counters over the measured rounds (both loops with bounce light):
    /// refreshes, steps, the longest refresh (frames), the largest lag of the cache (degrees).
    pub bounce: Option<sunsky_render::renderer::BounceCounters>,
    pub bounce_settings: Option<sunsky_render::renderer::LoopBounceSettings>,
    /// The path the loops' captures took, and why.
    pub capture_path: CapturePathChoice,
    /// With `compare_copy`: the N-lights loop with captures copied, with and without capture,
    /// its capture on / off per run, and per pair of runs over the same frames
    /// FPS(N, capture, the loops' path) / FPS(N, capture, copied).
    pub copy_capture: Option<ConfigFigures>,
    pub copy_no_capture: Option<ConfigFigures>,
    pub copy_capture_ratios: Vec<f64>,
    pub path_ratios: Vec<f64>,
    /// With `compare_full_barriers`: the N-lights loop with full barriers (capture on), and per
    /// pair of runs over the same frames FPS(N, capture, derived) / FPS(N, capture, full).
    pub full_barriers_capture: Option<ConfigFigures>,
    pub barrier_ratios: Vec<f64>,
    /// Frames rendered in the measured rounds: allocations, memory and waits are measured over
    /// all of them, FPS over all but each segment's first `settle`.
    pub measured_frames: u64,
    pub rss_start_bytes: u64,
    pub rss_end_bytes: u64,
    pub device_bytes: u64,
    pub checks: Vec<Check>,
    pub pass: bool,
}

fn median(v: &[f64]) -> f64 {
    quantile(v, 0.5)
}

/// Linear-interpolated quantile (0 for an empty list).
pub fn quantile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    if s.is_empty() {
        return 0.0;
    }
    let x = q.clamp(0.0, 1.0) * (s.len() - 1) as f64;
    let (i, f) = (x.floor() as usize, x.fract());
    if i + 1 < s.len() {
        s[i] * (1.0 - f) + s[i + 1] * f
    } else {
        s[i]
    }
}

/// One pair of segments of one loop's run: FPS and the measured frames' times (ms) of its
/// capture-on and capture-off segment.
struct Pair {
    on_fps: f64,
    off_fps: f64,
    on_ms: Vec<f64>,
    off_ms: Vec<f64>,
    report: RunReport,
}

/// Runs two segments, capture on then off (`on_first`) or off then on, from protocol frame
/// `phase`, without draining the pipeline between them.
fn run_pair(
    lp: &mut FrameLoop,
    s: &BenchSettings,
    phase: u64,
    on_first: bool,
    progress: &mut dyn FnMut(u64),
) -> Result<Pair> {
    let (seg, frames) = (s.segment, 2 * s.segment);
    lp.seek_protocol(phase);
    let first = lp.frames_submitted() + 1;
    let due = move |frame: u64| ((frame - first) / seg == 0) == on_first;
    // Frame end times, allocated before the run.
    let mut t: Vec<Instant> = Vec::with_capacity(frames as usize);
    let report = lp.run_with(frames, &due, None, &mut |i| {
        t.push(Instant::now());
        // Progress once a segment: its message formatting is kept out of the measured frames.
        if i % seg == 0 {
            progress(i);
        }
    })?;
    let segment = |k: u64| {
        // Frames [a, b) of the run are measured: their times are t[a] - t[a - 1], ...
        let (a, b) = ((k * seg + s.settle).max(1) as usize, ((k + 1) * seg) as usize);
        let fps = (b - a) as f64 / (t[b - 1] - t[a - 1]).as_secs_f64().max(1e-9);
        (fps, (a..b).map(|j| (t[j] - t[j - 1]).as_secs_f64() * 1e3).collect::<Vec<_>>())
    };
    let ((on_fps, on_ms), (off_fps, off_ms)) =
        if on_first { (segment(0), segment(1)) } else { (segment(1), segment(0)) };
    Ok(Pair { on_fps, off_fps, on_ms, off_ms, report })
}

fn figures(lights: u32, capture: bool, fps: Vec<f64>, ms: &[f64], runs: &[&RunReport]) -> ConfigFigures {
    let sum = |f: fn(&RunReport) -> u64| runs.iter().map(|r| f(r)).sum::<u64>();
    let est: u64 = sum(|r| r.estimates_done);
    ConfigFigures {
        lights,
        capture,
        fps: median(&fps),
        segment_fps: fps,
        frame_ms_p50: quantile(ms, 0.5),
        frame_ms_p99: quantile(ms, 0.99),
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

/// Runs the benchmark; `progress(done, total, what)` after each frame.
pub fn run(
    core: &Arc<VulkanCore>,
    scene: &Scene,
    object: &InsertObject,
    s: &BenchSettings,
    progress: &mut dyn FnMut(u64, u64, &str),
) -> Result<BenchReport> {
    s.check()?;
    let settings = |lights: u32, bounce, capture_path| LoopSettings {
        config: RenderConfig { width: s.width, height: s.height, ref_shadow_res: 512, ..Default::default() },
        lights,
        ref_lights: 64,
        bounce,
        capture_path,
        ..Default::default()
    };
    let full_barriers =
        |lights: u32| LoopSettings { full_barriers: true, ..settings(lights, s.bounce, s.capture_path) };
    let path = s.capture_path;
    progress(0, 0, &format!("setting up {} lights", s.lights));
    let mut many = FrameLoop::new(core.clone(), scene.clone(), object.clone(), settings(s.lights, s.bounce, path))?;
    progress(0, 0, "setting up 1 light");
    let mut one = FrameLoop::new(core.clone(), scene.clone(), object.clone(), settings(1, s.bounce, path))?;
    // A comparison loop of N lights, when asked for.
    let mut extra = |on: bool, what: &str, ls: LoopSettings| -> Result<Option<FrameLoop>> {
        if !on {
            return Ok(None);
        }
        progress(0, 0, &format!("setting up {} lights {what}", s.lights));
        Ok(Some(FrameLoop::new(core.clone(), scene.clone(), object.clone(), ls)?))
    };
    let mut plain = extra(s.bounce.is_some() && s.bounce_cost, "without bounce light", settings(s.lights, None, path))?;
    let mut copy = extra(s.compare_copy, "with captures copied", settings(s.lights, s.bounce, CapturePath::Copy))?;
    let mut full = extra(s.compare_full_barriers, "with full barriers", full_barriers(s.lights))?;
    // Pipelines, caches and allocator arenas settle in the first frames: one unmeasured round.
    progress(0, 0, "warming up");
    for lp in [Some(&mut many), Some(&mut one), plain.as_mut(), copy.as_mut(), full.as_mut()].into_iter().flatten() {
        for on_first in [true, false] {
            run_pair(lp, s, 0, on_first, &mut |_| {})?;
        }
    }
    let rss_start = rss_bytes();
    let allocations0 = core.allocations_made();
    let per_run = 2 * s.segment;
    let loops = 2 + plain.is_some() as u64 + copy.is_some() as u64 + full.is_some() as u64;
    let total = loops * per_run * s.pairs * s.rounds as u64;
    let cycle = settings(1, None, path).cycle.frames.max(1) as u64;
    let (mut many_pairs, mut one_pairs, mut plain_pairs, mut copy_pairs, mut full_pairs) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    // The extra loops, in turn order after N lights and 1 light.
    let mut extras: Vec<(&mut FrameLoop, &str, &mut Vec<Pair>)> = Vec::new();
    if let Some(lp) = plain.as_mut() {
        extras.push((lp, "N lights, no bounce light", &mut plain_pairs));
    }
    if let Some(lp) = copy.as_mut() {
        extras.push((lp, "N lights, captures copied", &mut copy_pairs));
    }
    if let Some(lp) = full.as_mut() {
        extras.push((lp, "N lights, full barriers", &mut full_pairs));
    }
    let mut done = 0;
    for round in 0..s.rounds as u64 {
        for p in 0..s.pairs {
            // The loops replay the same frames of the day cycle; the rounds walk on through it.
            let k = round * s.pairs + p;
            let phase = (k * per_run) % cycle;
            for j in 0..loops {
                // Two loops: N, 1, then 1, N, ...; more: each starts a turn in its turn.
                let which = if loops == 2 { (k / 2 + j) % 2 } else { (k + j) % loops };
                let (lp, name, pairs): (&mut FrameLoop, &str, &mut Vec<Pair>) = match which {
                    0 => (&mut many, "N lights", &mut many_pairs),
                    1 => (&mut one, "1 light", &mut one_pairs),
                    x => {
                        let e = &mut extras[x as usize - 2];
                        (&mut *e.0, e.1, &mut *e.2)
                    }
                };
                let r = run_pair(lp, s, phase, k.is_multiple_of(2), &mut |i| progress(done + i, total, name))?;
                done += per_run;
                pairs.push(r);
            }
        }
    }
    progress(done, total, "done");
    let rss_end = rss_bytes();
    let device_bytes = core.allocator_totals().1;
    let capture_ratios_many: Vec<f64> = many_pairs.iter().map(|r| r.on_fps / r.off_fps).collect();
    let capture_ratios: Vec<f64> =
        capture_ratios_many.iter().copied().chain(one_pairs.iter().map(|r| r.on_fps / r.off_fps)).collect();
    let lights_ratios: Vec<f64> = many_pairs.iter().zip(&one_pairs).map(|(m, o)| m.on_fps / o.on_fps).collect();
    drop(extras);
    let bounce_ratios: Vec<f64> = many_pairs.iter().zip(&plain_pairs).map(|(m, o)| m.on_fps / o.on_fps).collect();
    let path_ratios: Vec<f64> = many_pairs.iter().zip(&copy_pairs).map(|(m, o)| m.on_fps / o.on_fps).collect();
    let copy_capture_ratios: Vec<f64> = copy_pairs.iter().map(|r| r.on_fps / r.off_fps).collect();
    let barrier_ratios: Vec<f64> = many_pairs.iter().zip(&full_pairs).map(|(m, o)| m.on_fps / o.on_fps).collect();
    let fps = |runs: &[Pair], on: bool| runs.iter().map(|r| if on { r.on_fps } else { r.off_fps }).collect::<Vec<_>>();
    let ms = |runs: &[Pair], on: bool| {
        runs.iter().flat_map(|r| if on { r.on_ms.clone() } else { r.off_ms.clone() }).collect::<Vec<_>>()
    };
    fn reports(runs: &[Pair]) -> Vec<&RunReport> {
        runs.iter().map(|r| &r.report).collect()
    }
    let many_capture = figures(s.lights, true, fps(&many_pairs, true), &ms(&many_pairs, true), &reports(&many_pairs));
    // The loop's captures and estimates all fall in its capture-on segments.
    let many_no_capture = figures(s.lights, false, fps(&many_pairs, false), &ms(&many_pairs, false), &[]);
    let one_capture = figures(1, true, fps(&one_pairs, true), &ms(&one_pairs, true), &reports(&one_pairs));
    let no_bounce_capture = plain
        .as_ref()
        .map(|_| figures(s.lights, true, fps(&plain_pairs, true), &ms(&plain_pairs, true), &reports(&plain_pairs)));
    let copy_capture = copy
        .as_ref()
        .map(|_| figures(s.lights, true, fps(&copy_pairs, true), &ms(&copy_pairs, true), &reports(&copy_pairs)));
    let copy_no_capture =
        copy.as_ref().map(|_| figures(s.lights, false, fps(&copy_pairs, false), &ms(&copy_pairs, false), &[]));
    let full_barriers_capture = full
        .as_ref()
        .map(|_| figures(s.lights, true, fps(&full_pairs, true), &ms(&full_pairs, true), &reports(&full_pairs)));
    let bounce = s.bounce.map(|_| {
        let mut c = sunsky_render::renderer::BounceCounters::default();
        for lp in [&many, &one] {
            if let Some(b) = lp.renderer().bounce_counters() {
                c.refreshes += b.refreshes;
                c.steps += b.steps;
                c.last_refresh_frames = c.last_refresh_frames.max(b.last_refresh_frames);
                c.max_lag_deg = c.max_lag_deg.max(b.max_lag_deg);
                c.postponed += b.postponed;
            }
        }
        c
    });
    let runs: Vec<&RunReport> = many_pairs
        .iter()
        .chain(&one_pairs)
        .chain(&plain_pairs)
        .chain(&copy_pairs)
        .chain(&full_pairs)
        .map(|r| &r.report)
        .collect();
    let allocations = core.allocations_made() - allocations0;
    let waits: u64 = runs.iter().map(|r| r.render_thread_waits).sum();
    let submitted: u64 = runs.iter().map(|r| r.submissions).sum();
    let mib = 1024.0 * 1024.0;
    let check = |name, value: f64, bound: f64, at_least: bool| Check {
        name,
        value,
        bound,
        at_least,
        pass: if at_least { value >= bound } else { value <= bound },
    };
    let capture_path = many.renderer().capture_path().clone();
    let capture_bound = if capture_path.path == "zero-copy" { 0.95 } else { 0.90 };
    let checks = vec![
        // Zero-copy captures cost little enough for 5 %; copied ones keep the 10 % they met.
        check("fps_capture_over_no_capture", median(&capture_ratios), capture_bound, true),
        check("fps_many_lights_over_one", median(&lights_ratios), 0.90, true),
        check("pool_allocations_after_warmup", allocations as f64, 0.0, false),
        check("rss_growth_mib", (rss_end as f64 - rss_start as f64) / mib, 4.0, false),
        // Frames the loops' rings really submitted over the measured rounds (not the count
        // asked for): allocations, memory and waits are measured over at least this many.
        check("measured_frames", submitted as f64, 2000.0, true),
        check("render_thread_waits", waits as f64, 0.0, false),
    ];
    let pass = checks.iter().all(|c| c.pass);
    Ok(BenchReport {
        device: core.device_name.clone(),
        width: s.width,
        height: s.height,
        threads: std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        segment: s.segment,
        settle: s.settle,
        many_capture,
        many_no_capture,
        one_capture,
        capture_ratios,
        capture_ratios_many,
        lights_ratios,
        no_bounce_capture,
        bounce_ratios,
        bounce,
        bounce_settings: s.bounce,
        capture_path,
        copy_capture,
        copy_no_capture,
        copy_capture_ratios,
        path_ratios,
        full_barriers_capture,
        barrier_ratios,
        measured_frames: submitted,
        rss_start_bytes: rss_start,
        rss_end_bytes: rss_end,
        device_bytes,
        checks,
        pass,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate() {
        assert_eq!(quantile(&[3.0, 1.0, 2.0], 0.5), 2.0);
        assert_eq!(quantile(&[1.0, 2.0, 3.0, 4.0], 0.5), 2.5);
        assert_eq!(quantile(&[], 0.5), 0.0);
        assert!((quantile(&[0.0, 10.0], 0.99) - 9.9).abs() < 1e-12);
    }

    #[test]
    fn bad_settings_are_refused() {
        let ok = BenchSettings::default();
        assert!(ok.check().is_ok());
        for bad in [
            BenchSettings { segment: 0, ..ok.clone() },
            BenchSettings { pairs: 0, ..ok.clone() },
            BenchSettings { rounds: 0, ..ok.clone() },
            BenchSettings { settle: 24, ..ok.clone() },
        ] {
            assert!(bad.check().is_err(), "{bad:?}");
        }
    }
}
