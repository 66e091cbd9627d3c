//! `estimate --photo A --photo B --share-response`: one camera response for several photos of
//! one camera (issue 34). A first pass fits each photo's curve with its light (`--response
//! auto`, with whatever else `--calibrate` chooses), one curve is then fitted to all their
//! samples, each photo with its own light (`photo::response::shared_curves`), and the photos
//! are estimated again through it, as through a file's curve. Where the photos disagree on the
//! curve, each first-pass estimate stands: it is the photo's own (`--response auto`).

use super::common::*;
use sunsky_render::photo::{PhotoEstimate, ResponseArg};

/// What the second pass does with one photo.
pub(super) enum Second {
    /// Estimated (again) with this response: `auto` in the first pass, the shared curve after.
    Through(ResponseArg),
    /// The curve was not shared: the first pass's estimate, with the reason in its report.
    Own(Box<PhotoEstimate>),
}

/// The flags `--share-response` needs (`response`: `--response`'s), before any device starts.
pub(super) fn check(response: Option<&ResponseArg>, photos: usize) -> Result<()> {
    if photos < 2 {
        bail!(
            "--share-response: one curve for several photos needs two or more (--photo A --photo B, or a folder); got {photos}"
        );
    }
    match response {
        None | Some(ResponseArg::Auto) => Ok(()),
        Some(r) => {
            bail!("--share-response fits the photos' curve: not with --response {} (a curve given or fixed)", r.mode())
        }
    }
}

/// The first pass: `first` estimates each photo with `--response auto` and writes nothing;
/// then what the second pass does with each photo, in order.
pub(super) fn shared(photos: &[PathBuf], first: &mut dyn FnMut(&Path) -> Result<PhotoEstimate>) -> Result<Vec<Second>> {
    let mut found = Vec::with_capacity(photos.len());
    for p in photos {
        let f =
            first(p).with_context(|| format!("--share-response: {} (the first pass, its own curve)", p.display()))?;
        if f.response.is_none() {
            bail!("--share-response: {}: the first pass fitted no curve", p.display());
        }
        found.push(f);
    }
    let reports: Vec<_> = found.iter().filter_map(|f| f.response.as_ref()).collect();
    let (report, args) = sunsky_render::photo::shared_curves(&reports)?;
    Ok(match args {
        Some(args) => args.into_iter().map(Second::Through).collect(),
        None => found
            .into_iter()
            .map(|mut f| {
                if let Some(r) = f.response.as_mut() {
                    r.shared = Some(report.clone());
                }
                Second::Own(Box::new(f))
            })
            .collect(),
    })
}
