//! The light estimator: La (sky) and Ld (sun) per RGB channel from the digital view's textures
//! and the camera view's radiance, by linear least squares on the model
//!
//!     radiance_k = [rho_k/pi * c,  rho_k/pi * s * max(0, n.l)] . [La_k, Ld_k]
//!
//! Plain Rust on the CPU, on in-memory slices (no file I/O here: the real-time loop and the C ABI
//! call it on mapped readback memory).
//!
//! Numerics. The solve uses the 2x2 normal equations accumulated in f64 in one pass. For two
//! columns this is safe: the relative error of the normal-equation solution is about
//! cond(A)^2 * eps_f64 = cond(A)^2 * 1.1e-16, and we refuse to call a fit identifiable once the
//! (column-scaled) condition number passes `collinear_condition` (default 1e3), so the worst
//! case stays near 1e-10, far below the f32 noise of the inputs (~6e-8). QR would buy nothing
//! measurable and needs the whole matrix (or a second pass); normal equations stream and merge
//! across threads by adding seven sums.
//!
//! Honesty. Each channel reports its estimate, standard errors (residual variance times the
//! normal-equation inverse), residual RMS, pixel count and condition number. A term that the data
//! cannot determine (no sunlit pixels, sun below the horizon, collinear columns, too few pixels,
//! no sky-lit pixels) is `None` with a reason; the other may be reported as a one-parameter fit,
//! labelled as such.

use std::fmt;

/// The textures of one capture, as slices of `width * height` pixels.
#[derive(Clone, Copy)]
pub struct EstimateInput<'a> {
    pub width: u32,
    pub height: u32,
    pub albedo: &'a [[f32; 3]],
    pub normal: &'a [[f32; 3]],
    pub shadow: &'a [f32],
    pub ambient: &'a [f32],
    pub radiance: &'a [[f32; 3]],
    /// View depth; non-finite marks background. Optional (normal (0,0,0) marks it too).
    pub depth: Option<&'a [f32]>,
    /// Unit vector towards the sun.
    pub sun_direction: [f32; 3],
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Ordinary least squares.
    Plain,
    /// Iteratively reweighted least squares: Huber iterations, then Tukey's biweight, which
    /// gives zero weight to pixels far outside the model (specular spots, missing objects).
    Robust,
}

#[derive(Clone, Debug)]
pub struct EstimateOptions {
    pub method: Method,
    /// Pixels whose albedo (in a channel) is below this are unusable in that channel.
    pub albedo_floor: f32,
    /// Radiance at or above this is clipped (LDR inputs); `None` for HDR.
    pub clip_level: Option<f32>,
    /// Drop pixels within `shadow_edge_radius` of a sun-shadow boundary.
    pub drop_shadow_edges: bool,
    pub shadow_edge_radius: u32,
    /// Fewer usable pixels than this: nothing is identifiable.
    pub min_pixels: usize,
    /// Fewer sunlit (resp. sky-lit) pixels than this: Ld (resp. La) is not identifiable.
    pub min_lit_pixels: usize,
    /// Column-scaled condition number above which the two terms are called collinear.
    pub collinear_condition: f64,
    /// Worker threads (0: all available cores).
    pub threads: usize,
}

impl Default for EstimateOptions {
    fn default() -> Self {
        EstimateOptions {
            method: Method::Robust,
            albedo_floor: 0.02,
            clip_level: None,
            drop_shadow_edges: false,
            shadow_edge_radius: 1,
            min_pixels: 16,
            min_lit_pixels: 8,
            collinear_condition: 1e3,
            threads: 0,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum EstimateError {
    #[error("{name} has {got} pixels, expected {want} ({w}x{h})")]
    Size { name: &'static str, got: usize, want: usize, w: u32, h: u32 },
    #[error("sun direction {0:?} is not a finite non-zero vector")]
    SunDirection([f32; 3]),
}

/// Which terms a channel's numbers come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fit {
    /// Both La and Ld fitted.
    Both,
    /// Ld not identifiable: La from a one-parameter fit (radiance = La * rho/pi * c).
    SkyOnly,
    /// La not identifiable: Ld from a one-parameter fit.
    SunOnly,
    /// Nothing identifiable.
    None,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct ChannelEstimate {
    pub la: Option<f64>,
    pub ld: Option<f64>,
    pub la_stderr: Option<f64>,
    pub ld_stderr: Option<f64>,
    pub residual_rms: Option<f64>,
    pub pixels: usize,
    pub sunlit_pixels: usize,
    /// Condition number of the design matrix A (2-norm), as fitted.
    pub condition: Option<f64>,
    /// Condition number with unit-norm columns (scale-free collinearity measure).
    pub condition_scaled: Option<f64>,
    pub fit: Fit,
    /// Why a term is missing (None when both are identified).
    pub reason: Option<String>,
    pub iterations: u32,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Estimate {
    pub channels: [ChannelEstimate; 3],
    /// Usable pixels (foreground, finite, unclipped in every channel).
    pub pixels: usize,
    pub method: Method,
    pub degenerate: bool,
    pub reason: Option<String>,
}

impl Estimate {
    pub fn la(&self) -> [Option<f64>; 3] {
        self.channels.clone().map(|c| c.la)
    }
    pub fn ld(&self) -> [Option<f64>; 3] {
        self.channels.clone().map(|c| c.ld)
    }
    pub fn status(&self) -> &'static str {
        if self.degenerate {
            "degenerate"
        } else {
            "ok"
        }
    }
}

/// Sums of the weighted normal equations for one channel.
#[derive(Clone, Copy, Debug, Default)]
struct Sums {
    aa: f64,
    ab: f64,
    bb: f64,
    ay: f64,
    by: f64,
    n: usize,
    sunlit: usize,
    skylit: usize,
}

impl Sums {
    fn add(&mut self, o: &Sums) {
        self.aa += o.aa;
        self.ab += o.ab;
        self.bb += o.bb;
        self.ay += o.ay;
        self.by += o.by;
        self.n += o.n;
        self.sunlit += o.sunlit;
        self.skylit += o.skylit;
    }
}

/// Model columns and observation of one usable pixel in one channel.
#[derive(Clone, Copy, Debug)]
struct Row {
    a: f32,
    b: f32,
    y: f32,
}

fn threads(opt: usize) -> usize {
    if opt > 0 {
        opt
    } else {
        std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
    }
}

/// Runs `f` over `n` items in contiguous chunks on up to `t` threads and merges the results.
fn par_chunks<T: Send, F: Fn(std::ops::Range<usize>) -> T + Sync>(n: usize, t: usize, f: F) -> Vec<T> {
    // Below ~64k items a thread costs more than it saves.
    let t = t.clamp(1, (n / 65536).max(1));
    if t == 1 {
        return vec![f(0..n)];
    }
    let chunk = n.div_ceil(t);
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..t)
            .map(|i| {
                let f = &f;
                s.spawn(move || f(i * chunk..((i + 1) * chunk).min(n)))
            })
            .collect();
        handles.into_iter().map(|h| h.join().expect("estimator worker")).collect()
    })
}

fn check_sizes(inp: &EstimateInput<'_>) -> Result<(), EstimateError> {
    let want = inp.width as usize * inp.height as usize;
    let sizes: [(&'static str, usize); 5] = [
        ("albedo", inp.albedo.len()),
        ("normal", inp.normal.len()),
        ("shadow", inp.shadow.len()),
        ("ambient", inp.ambient.len()),
        ("radiance", inp.radiance.len()),
    ];
    for (name, got) in sizes.into_iter().chain(inp.depth.map(|d| ("depth", d.len()))) {
        if got != want {
            return Err(EstimateError::Size { name, got, want, w: inp.width, h: inp.height });
        }
    }
    Ok(())
}

/// Per-pixel usability shared by all channels, and the shadow-edge mask.
fn usable_mask(inp: &EstimateInput<'_>, opt: &EstimateOptions) -> Vec<bool> {
    let n = inp.albedo.len();
    let finite3 = |v: &[f32; 3]| v.iter().all(|x| x.is_finite());
    let mut mask: Vec<bool> = (0..n)
        .map(|i| {
            let nrm = inp.normal[i];
            let fg = nrm.iter().any(|&x| x != 0.0) && inp.depth.is_none_or(|d| d[i].is_finite());
            fg && finite3(&nrm)
                && finite3(&inp.albedo[i])
                && finite3(&inp.radiance[i])
                && inp.shadow[i].is_finite()
                && inp.ambient[i].is_finite()
                && opt.clip_level.is_none_or(|c| inp.radiance[i].iter().all(|&r| r < c))
        })
        .collect();
    if opt.drop_shadow_edges {
        let (w, h) = (inp.width as i64, inp.height as i64);
        let r = opt.shadow_edge_radius as i64;
        let s = inp.shadow;
        let edge: Vec<bool> = (0..n)
            .map(|i| {
                let (x, y) = (i as i64 % w, i as i64 / w);
                // Fractional visibility is a penumbra texel; a neighbour on the other side of 0.5 is an edge.
                if s[i] > 0.02 && s[i] < 0.98 {
                    return true;
                }
                for dy in -r..=r {
                    for dx in -r..=r {
                        let (xx, yy) = (x + dx, y + dy);
                        if xx >= 0 && yy >= 0 && xx < w && yy < h {
                            let j = (yy * w + xx) as usize;
                            if (s[j] - 0.5).signum() != (s[i] - 0.5).signum() && inp.normal[j].iter().any(|&v| v != 0.0)
                            {
                                return true;
                            }
                        }
                    }
                }
                false
            })
            .collect();
        for (m, e) in mask.iter_mut().zip(edge) {
            *m &= !e;
        }
    }
    mask
}

const INV_PI: f32 = std::f32::consts::FRAC_1_PI;

fn rows(
    inp: &EstimateInput<'_>,
    mask: &[bool],
    opt: &EstimateOptions,
    l: [f32; 3],
    sun_up: bool,
    k: usize,
) -> Vec<Row> {
    let mut out = Vec::with_capacity(mask.iter().filter(|&&m| m).count());
    for i in 0..mask.len() {
        if !mask[i] {
            continue;
        }
        let rho = inp.albedo[i][k];
        if rho < opt.albedo_floor {
            continue;
        }
        let n = inp.normal[i];
        let ndl = (n[0] * l[0] + n[1] * l[1] + n[2] * l[2]).max(0.0);
        let sun = if sun_up { inp.shadow[i].clamp(0.0, 1.0) * ndl } else { 0.0 };
        out.push(Row {
            a: rho * INV_PI * inp.ambient[i].clamp(0.0, 1.0),
            b: rho * INV_PI * sun,
            y: inp.radiance[i][k],
        });
    }
    out
}

fn accumulate(rows: &[Row], weights: Option<&[f32]>, t: usize) -> Sums {
    let parts = par_chunks(rows.len(), t, |range| {
        let mut s = Sums::default();
        for i in range {
            let r = rows[i];
            let w = weights.map_or(1.0, |w| w[i]) as f64;
            let (a, b, y) = (r.a as f64, r.b as f64, r.y as f64);
            s.aa += w * a * a;
            s.ab += w * a * b;
            s.bb += w * b * b;
            s.ay += w * a * y;
            s.by += w * b * y;
            s.n += 1;
            s.sunlit += (r.b > 1e-6) as usize;
            s.skylit += (r.a > 1e-6) as usize;
        }
        s
    });
    let mut total = Sums::default();
    for p in &parts {
        total.add(p);
    }
    total
}

/// Eigenvalues of the symmetric 2x2 [[p, q], [q, r]], largest first.
fn eig2(p: f64, q: f64, r: f64) -> (f64, f64) {
    let m = 0.5 * (p + r);
    let d = (0.25 * (p - r) * (p - r) + q * q).sqrt();
    (m + d, (m - d).max(0.0))
}

fn residuals(rows: &[Row], la: f64, ld: f64, t: usize) -> Vec<f32> {
    let parts = par_chunks(rows.len(), t, |range| {
        range.map(|i| (rows[i].y as f64 - la * rows[i].a as f64 - ld * rows[i].b as f64) as f32).collect::<Vec<f32>>()
    });
    parts.concat()
}

fn median(v: &mut [f32]) -> f32 {
    if v.is_empty() {
        return 0.0;
    }
    let k = v.len() / 2;
    *v.select_nth_unstable_by(k, |a, b| a.total_cmp(b)).1
}

/// The fit as (La, Ld) for `fit`, from weighted sums.
fn solve(s: &Sums, fit: Fit) -> Option<(f64, f64)> {
    match fit {
        Fit::Both => {
            let det = s.aa * s.bb - s.ab * s.ab;
            (det > 0.0).then(|| ((s.bb * s.ay - s.ab * s.by) / det, (s.aa * s.by - s.ab * s.ay) / det))
        }
        Fit::SkyOnly => (s.aa > 0.0).then(|| (s.ay / s.aa, 0.0)),
        Fit::SunOnly => (s.bb > 0.0).then(|| (0.0, s.by / s.bb)),
        Fit::None => None,
    }
}

fn estimate_channel(rows: &[Row], opt: &EstimateOptions, sun_up: bool, t: usize) -> ChannelEstimate {
    let mut out = ChannelEstimate {
        la: None,
        ld: None,
        la_stderr: None,
        ld_stderr: None,
        residual_rms: None,
        pixels: rows.len(),
        sunlit_pixels: 0,
        condition: None,
        condition_scaled: None,
        fit: Fit::None,
        reason: None,
        iterations: 0,
    };
    let s0 = accumulate(rows, None, t);
    out.sunlit_pixels = s0.sunlit;
    if rows.len() < opt.min_pixels {
        out.reason = Some(format!("too few usable pixels ({} < {})", rows.len(), opt.min_pixels));
        return out;
    }
    // Identifiability, decided on the unweighted design.
    let (l1, l2) = eig2(s0.aa, s0.ab, s0.bb);
    out.condition = Some(if l2 > 0.0 { (l1 / l2).sqrt() } else { f64::INFINITY });
    let corr = if s0.aa > 0.0 && s0.bb > 0.0 { (s0.ab / (s0.aa * s0.bb).sqrt()).abs().min(1.0) } else { 1.0 };
    let cs = if corr < 1.0 { ((1.0 + corr) / (1.0 - corr)).sqrt() } else { f64::INFINITY };
    out.condition_scaled = Some(cs);
    let no_sun_reason = if !sun_up {
        Some("sun below the horizon: Ld is not identifiable".to_string())
    } else if s0.sunlit < opt.min_lit_pixels {
        Some(format!("no sunlit pixels ({} < {}): Ld is not identifiable", s0.sunlit, opt.min_lit_pixels))
    } else {
        None
    };
    let no_sky = s0.skylit < opt.min_lit_pixels;
    out.fit = match (no_sun_reason.is_some(), no_sky) {
        (true, true) => {
            out.reason = Some(format!("{}; no sky-lit pixels", no_sun_reason.unwrap()));
            return out;
        }
        (true, false) => {
            out.reason = no_sun_reason;
            Fit::SkyOnly
        }
        (false, true) => {
            out.reason =
                Some(format!("no sky-lit pixels ({} < {}): La is not identifiable", s0.skylit, opt.min_lit_pixels));
            Fit::SunOnly
        }
        (false, false) if cs > opt.collinear_condition => {
            out.reason = Some(format!(
                "sky and sun columns nearly collinear (scaled condition {cs:.3e} > {:.0e}): La and Ld cannot be separated",
                opt.collinear_condition
            ));
            return out;
        }
        (false, false) => Fit::Both,
    };

    let Some((mut la, mut ld)) = solve(&s0, out.fit) else {
        out.reason = Some("singular normal equations".into());
        out.fit = Fit::None;
        return out;
    };
    let mut weights: Option<Vec<f32>> = None;
    if opt.method == Method::Robust {
        // IRLS: Huber (k = 1.345) to get near the bulk, then Tukey (c = 4.685) to drop outliers.
        for it in 0..60u32 {
            let r = residuals(rows, la, ld, t);
            let mut absr: Vec<f32> = r.iter().map(|x| x.abs()).collect();
            let scale = 1.4826 * median(&mut absr) as f64;
            // Scale floor: residuals at float-noise level mean the model explains every pixel.
            let floor = 1e-6 * rows.iter().map(|r| r.y.abs() as f64).sum::<f64>() / rows.len() as f64;
            if scale <= floor {
                break;
            }
            let tukey = it >= 10;
            let w: Vec<f32> = r
                .iter()
                .map(|&ri| {
                    let u = ri.abs() as f64 / scale;
                    if tukey {
                        let c = 4.685;
                        if u < c {
                            let q = 1.0 - (u / c) * (u / c);
                            (q * q) as f32
                        } else {
                            0.0
                        }
                    } else {
                        let k = 1.345;
                        if u <= k {
                            1.0
                        } else {
                            (k / u) as f32
                        }
                    }
                })
                .collect();
            let s = accumulate(rows, Some(&w), t);
            let Some((nla, nld)) = solve(&s, out.fit) else { break };
            let change = (nla - la).abs() + (nld - ld).abs();
            la = nla;
            ld = nld;
            weights = Some(w);
            out.iterations = it + 1;
            if it >= 10 && change <= 1e-9 * (la.abs() + ld.abs()).max(1e-12) {
                break;
            }
        }
    }
    // Standard errors: sigma^2 (A^T W A)^-1 with sigma^2 from the weighted residuals.
    let r = residuals(rows, la, ld, t);
    let s = match &weights {
        Some(w) => accumulate(rows, Some(w), t),
        None => s0,
    };
    let (wrss, wsum) = r.iter().enumerate().fold((0.0f64, 0.0f64), |(a, b), (i, &ri)| {
        let w = weights.as_ref().map_or(1.0, |w| w[i]) as f64;
        (a + w * (ri as f64) * (ri as f64), b + w)
    });
    let params = if out.fit == Fit::Both { 2.0 } else { 1.0 };
    let sigma2 = wrss / (wsum - params).max(1.0);
    out.residual_rms = Some((r.iter().map(|&x| (x as f64) * (x as f64)).sum::<f64>() / r.len() as f64).sqrt());
    match out.fit {
        Fit::Both => {
            let det = s.aa * s.bb - s.ab * s.ab;
            out.la = Some(la);
            out.ld = Some(ld);
            out.la_stderr = Some((sigma2 * s.bb / det).sqrt());
            out.ld_stderr = Some((sigma2 * s.aa / det).sqrt());
        }
        Fit::SkyOnly => {
            out.la = Some(la);
            out.la_stderr = Some((sigma2 / s.aa).sqrt());
        }
        Fit::SunOnly => {
            out.ld = Some(ld);
            out.ld_stderr = Some((sigma2 / s.bb).sqrt());
        }
        Fit::None => {}
    }
    out
}

/// Estimates La and Ld per channel. Errors only for malformed input (sizes, sun direction);
/// everything the data cannot determine is reported in the result's status and reasons.
pub fn estimate(inp: &EstimateInput<'_>, opt: &EstimateOptions) -> Result<Estimate, EstimateError> {
    check_sizes(inp)?;
    let l = glam::Vec3::from(inp.sun_direction);
    if !l.is_finite() || l.length() < 1e-6 {
        return Err(EstimateError::SunDirection(inp.sun_direction));
    }
    let l = l.normalize();
    // The model's sky hemisphere is +Y; a sun at or below the horizon lights nothing.
    let sun_up = l.y > 0.0;
    let t = threads(opt.threads);
    let mask = usable_mask(inp, opt);
    let pixels = mask.iter().filter(|&&m| m).count();
    let per: Vec<ChannelEstimate> = (0..3)
        .map(|k| {
            let rows = rows(inp, &mask, opt, l.into(), sun_up, k);
            estimate_channel(&rows, opt, sun_up, t)
        })
        .collect();
    let channels: [ChannelEstimate; 3] = per.try_into().expect("three channels");
    let degenerate = channels.iter().any(|c| c.fit != Fit::Both);
    let reason = channels
        .iter()
        .enumerate()
        .filter_map(|(k, c)| c.reason.as_ref().map(|r| format!("{}: {r}", ["R", "G", "B"][k])))
        .collect::<Vec<_>>();
    Ok(Estimate {
        channels,
        pixels,
        method: opt.method,
        degenerate,
        reason: (!reason.is_empty()).then(|| reason.join("; ")),
    })
}

impl fmt::Display for Estimate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = |x: Option<f64>| x.map_or("     n/a".to_string(), |x| format!("{x:8.4}"));
        let e = |x: Option<f64>| x.map_or("      n/a".to_string(), |x| format!("±{x:8.2e}"));
        writeln!(f, "channel       La   ±stderr        Ld   ±stderr   resid.rms  pixels  cond(A)  fit")?;
        for (k, c) in self.channels.iter().enumerate() {
            writeln!(
                f,
                "{:>7} {} {} {} {} {:>10} {:>7} {:>8} {:?}",
                ["R", "G", "B"][k],
                v(c.la),
                e(c.la_stderr),
                v(c.ld),
                e(c.ld_stderr),
                c.residual_rms.map_or("n/a".into(), |x| format!("{x:.2e}")),
                c.pixels,
                c.condition.map_or("n/a".into(), |x| if x.is_finite() { format!("{x:.1}") } else { "inf".into() }),
                c.fit
            )?;
        }
        write!(f, "status: {} ({:?}, {} usable pixels)", self.status(), self.method, self.pixels)?;
        if let Some(r) = &self.reason {
            write!(f, "\nreason: {r}")?;
        }
        Ok(())
    }
}
