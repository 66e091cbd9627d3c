//! `estimate --photo A --photo B --share-response`: one camera response for several photos of
//! one camera (issue 34). A first pass fits each photo's curve with its light (`--response
//! auto`, with whatever else `--calibrate` chooses), one curve is then fitted to all their
//! samples, each photo with its own light (`photo::response::shared_curves`), and the photos
//! are estimated again through it, as through a file's curve.

use super::common::*;
use sunsky_render::photo::{PhotoEstimate, ResponseArg};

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

/// The first pass: `first` estimates each photo with `--response auto` and writes nothing; the
/// shared curve's `ResponseArg` per photo, in order.
pub(super) fn shared(
    photos: &[PathBuf],
    first: &mut dyn FnMut(&Path) -> Result<PhotoEstimate>,
) -> Result<Vec<ResponseArg>> {
    let mut reports = Vec::with_capacity(photos.len());
    for p in photos {
        let found =
            first(p).with_context(|| format!("--share-response: {} (the first pass, its own curve)", p.display()))?;
        reports.push(found.response.context("--share-response: the first pass fitted no curve")?);
    }
    sunsky_render::photo::shared_curves(&reports.iter().collect::<Vec<_>>())
}
