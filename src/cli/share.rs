//! `estimate --photo A --photo B --share-response --share-materials`: several photos of one
//! twin share what is the camera's or the twin's, each photo with its own light (issue 34).
//! - `--share-response`: one camera's response. A first pass fits each photo's curve with its
//!   light (`--response auto`, with whatever else `--calibrate` chooses), one curve is then
//!   fitted to all their samples (`photo::response::shared_curves`), and the photos are
//!   estimated again through it, as through a file's curve. Where the photos disagree on the
//!   curve, each first-pass estimate stands: it is the photo's own (`--response auto`).
//! - `--share-materials`: the materials' colour gains. Each photo's gains and their samples
//!   from a pass with `--material-gains` (through the shared curve where one is shared: one
//!   pass more), one fit over all of them (`photo::shared_gains`), then each photo's light
//!   again on the twin's colours times the shared gains.

use super::common::*;
use sunsky_render::photo::{PhotoEstimate, ResponseArg, SharedGains, SharedReport};

/// What is shared (the flags).
#[derive(Clone, Copy, Debug)]
pub(super) struct Share {
    pub response: bool,
    pub materials: bool,
}

/// How one photo is estimated in a pass: its response (None: as `--response` says), whether
/// its gains are fitted, the gains given.
#[derive(Clone, Debug, Default)]
pub(super) struct Pass {
    pub response: Option<ResponseArg>,
    pub materials: bool,
    pub gains: Option<SharedGains>,
    /// The curve was not shared: why, for the estimate's `response.shared`.
    pub refused: Option<SharedReport>,
}

/// What the last pass does with one photo.
pub(super) enum Second {
    /// Estimated (again) so.
    Through(Box<Pass>),
    /// Nothing more to share: the first pass's estimate, with the reason in its report.
    Own(Box<PhotoEstimate>),
}

/// The flags sharing needs (`response`: `--response`'s), before any device starts.
pub(super) fn check(share: Share, response: Option<&ResponseArg>, photos: usize) -> Result<()> {
    let flag = if share.response { "--share-response" } else { "--share-materials" };
    if photos < 2 {
        bail!("{flag}: sharing needs two photos or more (--photo A --photo B, or a folder); got {photos}");
    }
    match response {
        Some(r) if share.response && *r != ResponseArg::Auto => {
            bail!("--share-response fits the photos' curve: not with --response {} (a curve given or fixed)", r.mode())
        }
        _ => Ok(()),
    }
}

/// The passes before the last: `estimate` estimates each photo as its `Pass` says and writes
/// nothing; then what the last pass does with each photo, in order.
pub(super) fn shared(
    photos: &[PathBuf],
    share: Share,
    estimate: &mut dyn FnMut(&Path, Pass) -> Result<PhotoEstimate>,
) -> Result<Vec<Second>> {
    let first = Pass {
        response: share.response.then_some(ResponseArg::Auto),
        materials: share.materials,
        ..Default::default()
    };
    let mut found = passes(photos, &vec![first; photos.len()], "the first pass, its own fit", estimate)?;
    // The curve, shared or refused; each photo's response in the passes after.
    let mut responses: Vec<Option<ResponseArg>> = vec![None; photos.len()];
    let mut refused = None;
    if share.response {
        if let Some(i) = found.iter().position(|f| f.response.is_none()) {
            bail!("--share-response: {}: the first pass fitted no curve", photos[i].display());
        }
        let reports: Vec<_> = found.iter().filter_map(|f| f.response.as_ref()).collect();
        let (report, args) = sunsky_render::photo::shared_curves(&reports)?;
        match args {
            Some(args) => {
                responses = args.into_iter().map(Some).collect();
                if share.materials {
                    // The gains' samples through the shared curve.
                    let through: Vec<Pass> = responses
                        .iter()
                        .map(|r| Pass { response: r.clone(), materials: true, ..Default::default() })
                        .collect();
                    found = passes(photos, &through, "the pass through the shared curve", estimate)?;
                }
            }
            None if !share.materials => {
                return Ok(found
                    .into_iter()
                    .map(|mut f| {
                        if let Some(r) = f.response.as_mut() {
                            r.shared = Some(report.clone());
                            // Shared with nothing: its samples (3 a pixel) are done with.
                            r.fitted = Vec::new();
                        }
                        Second::Own(Box::new(f))
                    })
                    .collect());
            }
            None => {
                // Each photo keeps its own curve: fitted again, as the first pass did.
                responses = vec![Some(ResponseArg::Auto); photos.len()];
                refused = Some(report);
            }
        }
    }
    let gains = if share.materials {
        let reports = found
            .iter()
            .zip(photos)
            .map(|(f, p)| {
                f.materials.as_ref().with_context(|| format!("--share-materials: {}: no gains fitted", p.display()))
            })
            .collect::<Result<Vec<_>>>()?;
        sunsky_render::photo::shared_gains(&reports)?.into_iter().map(Some).collect()
    } else {
        vec![None; photos.len()]
    };
    Ok(responses
        .into_iter()
        .zip(gains)
        .map(|(response, gains)| {
            Second::Through(Box::new(Pass { response, materials: false, gains, refused: refused.clone() }))
        })
        .collect())
}

/// One pass over the photos, each with its `Pass`.
fn passes(
    photos: &[PathBuf],
    how: &[Pass],
    what: &str,
    estimate: &mut dyn FnMut(&Path, Pass) -> Result<PhotoEstimate>,
) -> Result<Vec<PhotoEstimate>> {
    let flag = "sharing";
    photos
        .iter()
        .zip(how)
        .map(|(p, h)| estimate(p, h.clone()).with_context(|| format!("{flag}: {} ({what})", p.display())))
        .collect()
}
