//! The pose's inputs, settings and result (`super`).

/// The length of `v`.
fn norm(v: [f64; 3]) -> f64 {
    glam::DVec3::from(v).length()
}

/// One usable pixel's model columns in one channel (`estimator::pose_rows`).
#[derive(Clone, Copy, Debug)]
pub struct PoseRow {
    pub pixel: u32,
    pub channel: u8,
    pub sky: f32,
    pub sun: f32,
}

/// The digital view the rows come from: its size, field of view and depth along the view
/// direction (+inf or 0 where it has no geometry).
#[derive(Clone, Copy, Debug)]
pub struct PoseView<'a> {
    pub width: u32,
    pub height: u32,
    pub fov_y_deg: f64,
    pub depth: &'a [f32],
}

impl PoseView<'_> {
    /// `photo` is this view's size (and the depth is too).
    pub(super) fn check(&self, photo: &[[f32; 3]]) -> Result<(), PoseError> {
        let (w, h) = (self.width as usize, self.height as usize);
        if photo.len() != w * h || self.depth.len() != w * h {
            return Err(PoseError::Size {
                got: format!("{} pixels", photo.len()),
                want: format!("{w}x{h} ({} depths)", self.depth.len()),
            });
        }
        Ok(())
    }
}

/// How the alignment runs.
#[derive(Clone, Copy, Debug)]
pub struct PoseSettings {
    /// Pyramid levels (1: the photo's size only).
    pub levels: usize,
    /// Levenberg-Marquardt iterations at most per level.
    pub iterations: usize,
    /// The prior's widths: how far the photo's camera may be from the twin's (a Gaussian on
    /// the rotation's angle per axis, degrees, and the translation per axis, scene units). It
    /// keeps a level with little to align (a coarse level of a lawn) from running away.
    pub prior_deg: f64,
    pub prior_distance: f64,
}

impl Default for PoseSettings {
    /// 5 levels (at 320 x 240 the coarsest is 20 x 15: 3 degrees are a pixel of it), 60
    /// iterations a level at most, a prior of 3 degrees and 0.2 (metres) per axis: the
    /// registration a twin's camera has (issue 34).
    fn default() -> Self {
        PoseSettings { levels: 5, iterations: 60, prior_deg: 3.0, prior_distance: 0.2 }
    }
}

/// The pose found, and the light with it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PoseFit {
    /// `R` as axis times angle, radians, in the twin camera's frame (module docs).
    pub rotation: [f64; 3],
    /// `t`, scene units, in the twin camera's frame.
    pub translation: [f64; 3],
    /// Standard errors of `rotation` (radians) and `translation` (scene units) per axis.
    pub rotation_sigma: [f64; 3],
    pub translation_sigma: [f64; 3],
    /// The light fitted with the pose, in the photo's units.
    pub la: [f64; 3],
    pub ld: [f64; 3],
    /// Pixels of the finest level that took part, and iterations over all levels.
    pub pixels: usize,
    pub iterations: usize,
}

impl PoseFit {
    /// The rotation's angle, degrees.
    pub fn angle_deg(&self) -> f64 {
        norm(self.rotation).to_degrees()
    }
    /// The rotation's standard error as one angle, degrees (the root of the sum over axes).
    pub fn angle_sigma_deg(&self) -> f64 {
        norm(self.rotation_sigma).to_degrees()
    }
    /// How far the photo's camera sits from the twin's, scene units.
    pub fn distance(&self) -> f64 {
        norm(self.translation)
    }
    pub fn distance_sigma(&self) -> f64 {
        norm(self.translation_sigma)
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PoseError {
    #[error("the photo is {got}, the digital view {want}: the pose needs them the same size")]
    Size { got: String, want: String },
    #[error("{got} pixels of the digital view can be aligned; the pose needs {MIN_PIXELS}")]
    TooFew { got: usize },
    #[error("the alignment has nothing to weigh (its residuals' robust scale is 0, or its light cannot be solved)")]
    Degenerate,
}

/// At least this many pixels at the finest level.
pub const MIN_PIXELS: usize = 256;
