//! Whether two sun searches of one photo agree: the first on the photo read through sRGB, the
//! second through the response fitted after it (`PhotoRequest::estimate`). A tone curve read
//! as sRGB bends the shadows' contrast, and the search's score with it. Where they disagree the
//! estimate is made again at the second search's sun, its curve fitted again there
//! (`PhotoRequest::at_sun`).

use crate::sun_search::SunSearchResult;

/// The searches disagree where their suns lie further apart than this many of the larger
/// uncertainty, and at least `MIN_DEG`.
pub const SIGMAS: f64 = 3.0;
pub const MIN_DEG: f64 = 1.0;

/// How far the second search moved the sun from the first's (`disagreement`): what the
/// estimate's `response.sun_searched_again` says after it was made again at the second's sun.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SunMoved {
    /// The first search's sun (through sRGB), unit, towards it.
    pub first: [f32; 3],
    /// Degrees between the two searches' suns, and the bound they passed.
    pub degrees: f64,
    pub bound: f64,
}

/// Where the second search lies too far from the first to be the same sun, how far; None
/// where the two agree (or either is not determined: its own flag speaks for it).
pub fn disagreement(first: &SunSearchResult, second: &SunSearchResult) -> Option<SunMoved> {
    if !(first.determined && second.determined) {
        return None;
    }
    let (a, b) = (glam::Vec3::from(first.direction).as_dvec3(), glam::Vec3::from(second.direction).as_dvec3());
    let degrees = a.normalize().dot(b.normalize()).clamp(-1.0, 1.0).acos().to_degrees();
    let sigma = first.uncertainty_deg.unwrap_or(0.0).max(second.uncertainty_deg.unwrap_or(0.0));
    let bound = (SIGMAS * sigma).max(MIN_DEG);
    (degrees > bound).then_some(SunMoved { first: first.direction, degrees, bound })
}
