//! `--response`: how a photo's codes become radiance. `srgb` (the default) reads an 8-bit
//! photo through the sRGB curve; `linear` takes its codes as radiance; a FILE gives the curve
//! (sunsky's own JSON: `sunsky_io::photo::read_response`), for example one fitted to another
//! photo of the same camera. `auto` fits the camera's inverse response to the photo with the
//! light (`sunsky_model::response`), on the digital view's columns with the bounces the first
//! fit chose; the light is then fitted again on the photo read through it (`calibrate`), and
//! where that fit chooses other bounces the curve is fitted again with them, until the two
//! agree. The light comes out in the curve's units (`g(1) = 1`: up to the camera's exposure,
//! as any photo's).
//!
//! Several photos of one camera share one curve (`estimate --photo A --photo B
//! --share-response`): each photo's samples as `auto` fitted them (`ResponseReport::fitted`),
//! one curve fitted to all of them with a light per photo (`shared_curves`), then each photo
//! read through it as through a file's curve (`ResponseArg::Shared`).
//!
//! Whatever the curve, the photo keeps it (`Photo::curve`): a composite goes back through its
//! forward curve into the photo's own tone (`tone`); `composite.exr` stays linear.

use anyhow::{anyhow, Result};
use serde::Serialize;
use sunsky_io::photo::Photo;
use sunsky_io::settings::SettingError;
use sunsky_model::estimator::{response_samples, Estimate, EstimateInput, EstimateOptions};
use sunsky_model::model::TermImage;
use sunsky_model::response::{
    fit_response, fit_response_shared, fit_response_spread, median_residual, ForwardCurve, InverseResponse,
    ResponseFit, ResponseSample, ResponseSpread,
};

/// What `--response` asks for.
#[derive(Clone, Debug, PartialEq, Default)]
pub enum ResponseArg {
    /// The sRGB curve (a linear EXR is read as it is).
    #[default]
    Srgb,
    /// The codes are radiance (a linear EXR is read as it is).
    Linear,
    /// Fitted to the photo (8-bit photos only).
    Auto,
    /// A curve from a file (8-bit photos only).
    Given { curve: InverseResponse, file: String },
    /// `--share-response`: one curve fitted to several photos of the camera (`shared_curves`),
    /// with what the photo's own fit gave of the spread (the shared curve is no looser: it
    /// joins the light's standard errors as the photo's own would) and where its sun's codes
    /// rest on extrapolation over every photo's codes.
    Shared(Box<SharedResponse>),
}

impl std::str::FromStr for ResponseArg {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "srgb" => Ok(ResponseArg::Srgb),
            "linear" => Ok(ResponseArg::Linear),
            "auto" => Ok(ResponseArg::Auto),
            _ if !std::path::Path::new(s).exists() => Err(format!(
                "{s:?}: expected srgb (the sRGB curve), linear (codes are radiance), auto (fitted to the photo) \
                 or a response file (the JSON of estimate --response auto --json); no such file"
            )),
            _ => sunsky_io::photo::read_response(std::path::Path::new(s))
                .map(|curve| ResponseArg::Given { curve, file: s.to_string() })
                .map_err(|e| e.to_string()),
        }
    }
}

impl ResponseArg {
    /// The curve this argument fixes before any fit (None: sRGB as read, or fitted).
    fn fixed(&self) -> Option<InverseResponse> {
        match self {
            ResponseArg::Linear => Some(InverseResponse::linear()),
            ResponseArg::Given { curve, .. } => Some(curve.clone()),
            ResponseArg::Shared(s) => Some(s.curve.clone()),
            ResponseArg::Srgb | ResponseArg::Auto => None,
        }
    }

    pub fn mode(&self) -> &'static str {
        match self {
            ResponseArg::Srgb => "srgb",
            ResponseArg::Linear => "linear",
            ResponseArg::Auto => "auto",
            ResponseArg::Given { .. } => "file",
            ResponseArg::Shared(_) => "shared",
        }
    }
}

/// The curve a photo was read through, for the JSON: its coefficients on `BASIS` (a response
/// file holds these), the curve at 17 codes; when fitted, the samples per channel and the
/// light the sRGB curve gave before.
#[derive(Clone, Debug, Serialize)]
pub struct ResponseReport {
    pub mode: &'static str,
    /// `--response FILE`: the file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    pub basis: Vec<String>,
    pub coefs: Vec<f64>,
    /// `[code, radiance]` at codes 0, 1/16, ..., 1.
    pub curve: Vec<[f64; 2]>,
    /// Fitted: the samples per channel (zero for a given curve).
    pub samples: [usize; 3],
    /// Fitted: La and Ld through the sRGB curve (before calibration); null for a given curve.
    pub srgb_la: [Option<f64>; 3],
    pub srgb_ld: [Option<f64>; 3],
    /// Fitted: how far the light moves (relative, after one common gain) when the curve is
    /// fitted to bootstrap draws of the photo's tiles, and to draws of its 8-bit codes'
    /// rounding (`rounding`); both join the light's standard errors.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spread: Option<ResponseSpread>,
    /// Fitted: the bounce orders the curve was fitted with, in turn (`calibrate`), and whether
    /// the light's fit through the last curve chose the same (false: the rounds ended on a
    /// cycle or at their limit, and the estimate says `uncertain`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub bounces: Vec<usize>,
    pub bounces_agreed: bool,
    /// Fitted: per channel, where its sun's codes rest on the curve's extrapolation
    /// (`sunsky_model::response::extrapolated_sun`): the median sunlit code and the others'
    /// 95th percentile. The estimate is then `uncertain`, naming the channel.
    pub extrapolated: [Option<(f64, f64)>; 3],
    /// `--share-response`: whether the curve is shared, and why not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shared: Option<SharedReport>,
    /// With `--sun-search`: the sun searched again through this curve lay this far from the
    /// first search's (through sRGB), and the estimate was made again at it (`sun_choice`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sun_searched_again: Option<super::sun_choice::SunMoved>,
    /// Fitted: the samples of the last round (the photo's usable pixel-channels with the
    /// model's columns), for a curve shared with other photos.
    #[serde(skip)]
    pub fitted: Vec<ResponseSample>,
    /// Fitted: the photo's own fit to `fitted` (what a shared curve is compared with).
    #[serde(skip)]
    pub own_fit: Option<ResponseFit>,
}

/// Bootstrap draws of the photo's tiles for the response's spread (`fit_response_spread`).
pub const SPREAD_DRAWS: usize = 64;

impl ResponseReport {
    /// The spread's share of each term's error, absolute at `e`'s values, for
    /// `add_response_spread` (none where the curve was given); and `uncertain` where a
    /// channel's sun rests on the curve's extrapolation (`extrapolated`).
    pub fn widen(&self, e: &mut Estimate, opts: &EstimateOptions) {
        let names = ["R", "G", "B"];
        let far: Vec<String> = (0..3)
            .filter_map(|c| {
                self.extrapolated[c]
                    .map(|(m, p)| format!("{}'s sunlit codes ({m:.2}) lie above 95 % of the rest ({p:.2})", names[c]))
            })
            .collect();
        if !self.bounces_agreed {
            let why = format!(
                "response: the curve and the light's bounces did not agree (the curve fitted with {:?} bounces in turn)",
                self.bounces
            );
            flag(e, Some(why));
        }
        if !far.is_empty() {
            let why = format!(
                "response: {}, so its Ld rests on the fitted curve's extrapolation (a photo with sunlit codes of other parts there, or a curve from another photo of the camera: --response FILE)",
                far.join("; ")
            );
            flag(e, Some(why));
        }
        let Some(sp) = &self.spread else { return };
        let (la, ld) = sp.total();
        let extra = std::array::from_fn(|k| {
            let ch = &e.channels[k];
            // A term at 0 has no relative spread (its own standard error speaks for it): an
            // unmeasured (infinite) spread times 0 must not make a NaN.
            let of = |v: f64, sp: f64| if v == 0.0 { 0.0 } else { sp * v.abs() };
            [ch.la.map(|v| of(v, la[k])), ch.ld.map(|v| of(v, ld[k]))]
        });
        sunsky_model::estimator::add_response_spread(e, extra, opts);
    }
}

impl ResponseReport {
    fn new(arg: &ResponseArg, g: &InverseResponse) -> Self {
        ResponseReport {
            mode: arg.mode(),
            file: match arg {
                ResponseArg::Given { file, .. } => Some(file.clone()),
                _ => None,
            },
            basis: InverseResponse::basis_names(),
            coefs: g.coefs.to_vec(),
            curve: g.table(16),
            samples: [0; 3],
            srgb_la: [None; 3],
            srgb_ld: [None; 3],
            spread: match arg {
                ResponseArg::Shared(s) => s.spread.clone(),
                _ => None,
            },
            bounces: Vec::new(),
            bounces_agreed: true,
            extrapolated: match arg {
                ResponseArg::Shared(s) => s.extrapolated,
                _ => [None; 3],
            },
            shared: match arg {
                ResponseArg::Shared(s) => Some(s.report.clone()),
                _ => None,
            },
            sun_searched_again: None,
            fitted: Vec::new(),
            own_fit: None,
        }
    }
}

/// Whether `arg` can be applied to `photo` (`PhotoRequest::config_for`, before any device).
pub(super) fn check(arg: &ResponseArg, photo: &Photo) -> Result<(), SettingError> {
    if matches!(arg, ResponseArg::Auto | ResponseArg::Given { .. } | ResponseArg::Shared(_)) && photo.codes.is_none() {
        let why = format!(
            "{}: a response maps an 8-bit photo's codes (PNG, JPEG) to radiance; this photo is linear ({})",
            arg.mode(),
            photo.kind
        );
        return Err(SettingError::new("response", why));
    }
    Ok(())
}

/// `photo` read through the curve `arg` fixes (`linear`, a file), and its report; the photo as
/// it is for `srgb`, `auto` (fitted later) and a linear photo.
pub(super) fn read_fixed(arg: &ResponseArg, photo: &Photo) -> (Option<Photo>, Option<ResponseReport>) {
    match arg.fixed().and_then(|g| photo.read_through(&g).map(|p| (p, g))) {
        Some((p, g)) => (Some(p), Some(ResponseReport::new(arg, &g))),
        None => (None, None),
    }
}

/// The inverse response fitted to `photo` (`--response auto`): `input` the digital view with
/// the sRGB-read photo, `orders`/`bounces` the first fit's bounce light, `srgb` its estimate.
/// Returns the photo read through it, and the report.
pub fn calibrated_photo(
    photo: &Photo,
    input: &EstimateInput<'_>,
    orders: &[TermImage],
    bounces: usize,
    srgb: &Estimate,
    opts: &EstimateOptions,
) -> Result<(Photo, ResponseReport)> {
    check(&ResponseArg::Auto, photo).map_err(|e| anyhow!("{}", e.for_flag()))?;
    let codes = photo.codes.as_ref().expect("checked: an 8-bit photo's codes");
    let with = super::fit::with_bounces(input, orders, bounces);
    let samples = response_samples(&with, codes, opts)?;
    let (fit, spread) =
        fit_response_spread(samples.iter().copied(), SPREAD_DRAWS).map_err(|e| anyhow!("--response auto: {e}"))?;
    let extrapolated = sunsky_model::response::extrapolated_sun(&samples, &fit);
    let read = photo.read_through(&fit.response).expect("checked: an 8-bit photo");
    let report = ResponseReport {
        spread: Some(spread),
        samples: fit.samples,
        srgb_la: srgb.la(),
        srgb_ld: srgb.ld(),
        bounces: vec![bounces],
        extrapolated,
        fitted: samples,
        own_fit: Some(fit.clone()),
        ..ResponseReport::new(&ResponseArg::Auto, &fit.response)
    };
    Ok((read, report))
}

/// `--share-response` shares the curve only where it fits every photo: each photo's median
/// residual through the shared curve (and its light there) at most this many times its median
/// residual through its own. Where the photos disagree (another camera, another tone curve)
/// each keeps its own. On four path-traced scenes (160x120) through a filmic curve, an S-curve
/// and gamma 2.6, pairs a stop and two stops apart, one camera gave 0.98-1.44x (24 pairs); a
/// filmic photo with a gamma-2.6 one gave 4.6-9.3x for the worse photo (8 pairs), and sharing
/// would have put it 27-75 % off.
pub const SHARE_TOLERANCE: f64 = 2.0;

/// What `--share-response` did for one photo (the JSON's `response.shared`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SharedReport {
    /// The photos the curve was fitted to.
    pub photos: usize,
    pub shared: bool,
    /// Per photo, its median residual through the shared curve over that through its own.
    pub residual_over_own: Vec<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub why_not: Option<String>,
}

/// One photo's share of `--share-response` (`ResponseArg::Shared`).
#[derive(Clone, Debug, PartialEq)]
pub struct SharedResponse {
    pub curve: InverseResponse,
    pub spread: Option<ResponseSpread>,
    pub extrapolated: [Option<(f64, f64)>; 3],
    pub report: SharedReport,
}

/// One curve for several photos of one camera, from each photo's `--response auto` report
/// (`fitted`: its samples): `sunsky_model::response::fit_response_shared`, each photo with its
/// own light, kept where it fits every photo (`SHARE_TOLERANCE`). Returns what was decided and,
/// where shared, per photo the `ResponseArg` that reads it (refused: each photo's own fit
/// stands as it is).
pub fn shared_curves(reports: &[&ResponseReport]) -> Result<(SharedReport, Option<Vec<ResponseArg>>)> {
    let Some(owns) =
        reports.iter().map(|r| r.own_fit.as_ref().filter(|_| !r.fitted.is_empty())).collect::<Option<Vec<_>>>()
    else {
        return Err(anyhow!("--share-response: a photo's curve was not fitted (no samples to share)"));
    };
    let samples: Vec<&[ResponseSample]> = reports.iter().map(|r| r.fitted.as_slice()).collect();
    let fits = fit_response_shared(&samples).map_err(|e| anyhow!("--share-response: {e}"))?;
    let ratios: Vec<f64> = samples
        .iter()
        .zip(&fits)
        .zip(&owns)
        .map(|((s, shared), own)| median_residual(shared, s) / median_residual(own, s).max(f64::MIN_POSITIVE))
        .collect();
    let worst = ratios.iter().copied().fold(0.0, f64::max);
    let shared = worst <= SHARE_TOLERANCE;
    let why_not = (!shared).then(|| {
        format!(
            "a photo's median residual through the shared curve is {worst:.2}x its own (at most {SHARE_TOLERANCE}x): the photos disagree on the curve (another camera or tone curve), so each keeps its own"
        )
    });
    let report = SharedReport { photos: reports.len(), shared, residual_over_own: ratios, why_not };
    if !shared {
        return Ok((report, None));
    }
    let args = reports
        .iter()
        .enumerate()
        .map(|(p, r)| {
            // Where this photo's sun rests on extrapolation, the other photos' codes count as
            // the rest (their sun zeroed: none of them is this photo's sun).
            let mut union = samples[p].to_vec();
            for s in samples.iter().enumerate().filter(|(q, _)| *q != p).map(|(_, s)| s) {
                union.extend(s.iter().map(|x| ResponseSample { sun: 0.0, ..*x }));
            }
            ResponseArg::Shared(Box::new(SharedResponse {
                curve: fits[p].response.clone(),
                spread: r.spread.clone(),
                extrapolated: sunsky_model::response::extrapolated_sun(&union, &fits[p]),
                report: report.clone(),
            }))
        })
        .collect();
    Ok((report, Some(args)))
}

/// Rounds of `calibrate` at most: one per bounce order `--bounces auto` compares.
const CALIBRATION_ROUNDS: usize = super::options::AUTO_MAX_BOUNCES as usize + 1;

/// `--response auto`: the curve fitted with the bounces of `first` (the fit of the photo read
/// through sRGB), the light fitted again (`refit`) on the photo read through it, and while that
/// fit chooses other bounces, the curve fitted again with those. A tone curve read as sRGB
/// hides bounce light the photo has: on the path-traced fence through an S-curve the sRGB fit
/// chose none, and the curve fitted without bounce light put the light 37.5 % off (`ok`);
/// fitted with the bounces its own fit then chose (one, then two), 3.2 % (docs/response.md).
/// The rounds end where the fit chooses bounces a curve was fitted with already: agreement,
/// or a cycle (`bounces_agreed` false). Returns the photo read through the last curve, its
/// report (`bounces`: the orders in turn) and the light's fit.
pub fn calibrate(
    photo: &Photo,
    input: &EstimateInput<'_>,
    orders: &[TermImage],
    first: &super::fit::BounceFit,
    opts: &EstimateOptions,
    refit: &mut dyn FnMut(&Photo) -> Result<super::fit::BounceFit>,
) -> Result<(Photo, ResponseReport, super::fit::BounceFit)> {
    let (mut bounces, mut tried) = (first.bounces, Vec::new());
    let (read, mut report, fit) = loop {
        let (read, report) = calibrated_photo(photo, input, orders, bounces, &first.estimate, opts)?;
        tried.push(bounces);
        let fit = refit(&read)?;
        match super::fit::next_bounces(&tried, fit.bounces, CALIBRATION_ROUNDS) {
            Some(b) => bounces = b,
            None => break (read, report, fit),
        }
    };
    // The rounding's draws once, for the curve kept (16 robust fits: not every round's).
    if let Some(sp) = report.spread.as_mut() {
        sp.rounding = sunsky_model::response::rounding_spread(&report.fitted, sunsky_model::response::ROUNDING_DRAWS);
    }
    report.bounces_agreed = tried.last() == Some(&fit.bounces);
    report.bounces = tried;
    Ok((read, report, fit))
}

/// `radiance` (the photo's units) in the photo's own tone: codes in [0, 1] through the forward
/// curve of the one it was read through, times its exposure. Where `keep` holds, the photo's
/// own code is taken (a pixel the object did not change is the photo's, bit for bit). None for
/// a linear photo.
pub fn tone(photo: &Photo, radiance: &[[f32; 3]], keep: &dyn Fn(usize) -> bool) -> Option<Vec<[f32; 3]>> {
    let codes = photo.codes.as_ref()?;
    let g = photo.curve.clone().unwrap_or_else(InverseResponse::srgb);
    let forward = ForwardCurve::new(&g);
    let e = photo.exposure as f64;
    Some(
        radiance
            .iter()
            .enumerate()
            .map(|(i, l)| if keep(i) { codes[i] } else { l.map(|v| forward.code(v as f64 * e) as f32) })
            .collect(),
    )
}

/// Through sRGB (the default), an 8-bit photo whose codes fit another curve far better is
/// doubted: the light through the best-fitting curve and through sRGB, each the plain fit of
/// the same samples, differing by more than this after one common gain. On path-traced
/// photos through gamma 1.8 and 2.6 the sRGB-read light was `ok` while 12.6 % and 22.8 % off
/// (docs/response.md); through sRGB itself the two differ by about 1 %.
pub const SRGB_DOUBT: f64 = 0.05;

/// The doubt `SRGB_DOUBT` describes, for a photo read through sRGB (None: no doubt, or not
/// an sRGB-read 8-bit photo, or too few samples to tell). Costs one response fit (ms).
pub(super) fn srgb_doubt(
    photo: &Photo,
    input: &EstimateInput<'_>,
    orders: &[TermImage],
    bounces: usize,
    opts: &EstimateOptions,
) -> Option<String> {
    let codes = photo.codes.as_ref()?;
    if photo.curve.as_ref() != Some(&InverseResponse::srgb()) {
        return None;
    }
    let with = super::fit::with_bounces(input, orders, bounces);
    let samples = response_samples(&with, codes, opts).ok()?;
    let best = fit_response(samples.iter().copied()).ok()?;
    // Both lights the plain fit of the same samples, each through its curve.
    let fit = |g: &InverseResponse| sunsky_model::response::fit_light(g, samples.iter().copied()).ok();
    let ((bla, bld), (la, ld)) = (fit(&best.response)?, fit(&InverseResponse::srgb())?);
    let r: Vec<f64> = bla.iter().zip(la).chain(bld.iter().zip(ld)).map(|(b, s)| b / s).collect();
    if r.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
        return None;
    }
    let gain = (r.iter().map(|x| x.ln()).sum::<f64>() / r.len() as f64).exp();
    let off = r.iter().map(|x| (x / gain - 1.0).abs()).fold(0.0, f64::max);
    (off > SRGB_DOUBT).then(|| {
        format!(
            "response: the photo's codes fit a tone curve other than sRGB, and the light through it differs by \
             {:.0} % after one common gain (--response auto fits the curve)",
            100.0 * off
        )
    })
}

/// Marks `e` uncertain (unless degenerate) with `why` joined to its reason.
pub(super) fn flag(e: &mut Estimate, why: Option<String>) {
    let Some(why) = why else { return };
    if !e.degenerate {
        e.uncertain = true;
    }
    e.reason = Some(e.reason.take().map_or(why.clone(), |r| format!("{r}; {why}")));
}
