//! Whether two sun searches of one photo agree: the first on the photo read through sRGB, the
//! second through the response fitted after it (`PhotoRequest::estimate`). A tone curve read
//! as sRGB bends the shadows' contrast, and the search's score with it.

use crate::sun_search::SunSearchResult;

/// The searches disagree where their suns lie further apart than this many of the larger
/// uncertainty, and at least `MIN_DEG`.
pub const SIGMAS: f64 = 3.0;
pub const MIN_DEG: f64 = 1.0;

/// The reason to doubt the first search, or None where the two agree (or either is not
/// determined: its own flag speaks for it).
pub fn disagreement(first: &SunSearchResult, second: &SunSearchResult) -> Option<String> {
    if !(first.determined && second.determined) {
        return None;
    }
    let (a, b) = (glam::Vec3::from(first.direction).as_dvec3(), glam::Vec3::from(second.direction).as_dvec3());
    let deg = a.normalize().dot(b.normalize()).clamp(-1.0, 1.0).acos().to_degrees();
    let sigma = first.uncertainty_deg.unwrap_or(0.0).max(second.uncertainty_deg.unwrap_or(0.0));
    let bound = (SIGMAS * sigma).max(MIN_DEG);
    (deg > bound).then(|| {
        format!(
            "sun search: searched again through the fitted response the sun lies {deg:.1} degrees from where the search through sRGB put it (more than {bound:.1}): the sun was found before the photo's curve was known (--share-response, or --response FILE with the curve, searches through it)"
        )
    })
}
