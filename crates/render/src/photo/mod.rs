//! Photo mode: the light of a photograph registered to the twin's camera, and a virtual
//! object inserted into it. The digital view is rendered at the photo's size (each pixel's
//! footprint sampled and box-averaged); the light is estimated from the photo's pixels where
//! the twin has geometry; the object is shaded with it and its shadow composited onto the
//! photo by the irradiance ratio. Every pixel the object cannot affect (background, and
//! wherever E_after == E_before) is the photo's, bit for bit. With a truth photo (the scene
//! with the object really there) the composite is scored.
//!
//! Start with [`PhotoRequest`] (`request`): the one request the command line and the C ABI
//! fill. The parts, one concern each:
//! - `options`: the footprint, bounces and bounce maps a request takes;
//! - `digital_view`: the twin at the photo's size with its column terms and bounce orders;
//! - `sky_choice`: the sky's shape, fixed or chosen by held-out residual;
//! - `fit`: the fit with the bounce light asked for (auto, a check of 0, or K);
//! - `response`: how the photo's codes become radiance (a fixed curve, or fitted);
//! - `materials`: the materials' colour gains fitted with the light;
//! - `pose`: the camera's pose corrected to the photo's (`--pose-search`);
//! - `placement`: the twin placed as the photo shows it (the pose, then the sun);
//! - `calibrate`: which of the response, materials and pose the photo needs (`--calibrate auto`);
//! - `coarse`: the discretization check;
//! - `sun_rays`: the sun visibility by shadow rays against the twin (`--sun-visibility rays`);
//! - `twin`: [`PhotoTwin`], what an insertion renders once for any number of photos;
//! - `composite`: a photo through its twin (estimate, composite, score);
//! - `result`: what an insertion reports and writes;
//! - `probe`: the engine light's probe at the object's spot.

mod calibrate;
mod coarse;
mod composite;
mod digital_view;
mod fit;
mod materials;
mod options;
mod placement;
mod pose;
mod probe;
mod request;
mod response;
mod result;
pub mod sky_choice;
mod sky_views;
mod sun_choice;
mod sun_rays;
mod twin;

pub use crate::bake::{BakeCache, BakeEvent};
pub use calibrate::{AutoCalibrate, CalibrationReport};
pub use coarse::CoarseView;
pub use digital_view::{digital_view, digital_view_timed, ViewTimes};
pub use fit::{fit_bounces, flag_missing_bounces, BounceChoiceReport, BounceFit};
pub use materials::{
    calibrated_scene, material_gain, material_names, shared_gains, MaterialReport, MaterialsReport, SharedGains,
    SharedGainsReport,
};
pub use options::{
    BounceSettings, Bounces, Footprint, AUTO_FOOTPRINT, AUTO_FOOTPRINT_PIXELS, AUTO_MAX_BOUNCES, MAX_FOOTPRINT,
};
pub use pose::{camera_error, perturbed, PoseCheck, PoseSearchResult, MAX_ANGLE_SIGMA_DEG, POSE_MARGIN};
pub use probe::engine_probe;
pub use request::{PhotoEstimate, PhotoObject, PhotoRequest};
pub use response::{shared_curves, ResponseArg, ResponseReport, SharedReport, SharedResponse, SHARE_TOLERANCE};
pub use result::{light_of, PhotoInfo, PhotoInsertResult, PhotoMetrics, TruthScore, OUTPUT_FILES};
pub use twin::{PhotoTwin, TwinBounce};
