//! The twin placed as the photo shows it, before its digital view: the camera
//! (`--pose-search`, `photo::pose`) and then the sun (`--sun-search`, `crate::sun_search`).

use super::digital_view::digital_view;
use super::options::{BounceSettings, Bounces};
use crate::renderer::RenderConfig;
use crate::sun_search::{SunSearchMode, SunSearchResult, SunSearchSettings};
use crate::timings::scoped;
use anyhow::Result;
use glam::Vec3;
use std::sync::Arc;
use sunsky_gpu::vk::VulkanCore;
use sunsky_io::photo::Photo;
use sunsky_io::scene::Scene;
use sunsky_model::estimator::EstimateOptions;

/// The twin placed as the photo shows it (`Placement::place`): the pose search's result
/// and `--calibrate auto`'s test of it, the sun search's.
pub(super) struct Placed {
    pub pose: Option<super::pose::PoseSearchResult>,
    pub pose_check: Option<super::pose::PoseCheck>,
    pub sun_search: Option<SunSearchResult>,
}

/// What placing the twin takes of a request (`PhotoRequest::placement`).
pub(super) struct Placement<'a> {
    pub pose_search: bool,
    /// `--calibrate auto` may take the pose (its held-out test first).
    pub check_pose: bool,
    pub sun_search: Option<SunSearchMode>,
    pub lights: u32,
    pub bounce: BounceSettings,
    pub estimate: &'a EstimateOptions,
}

impl Placement<'_> {
    /// The twin placed as the photo shows it, each when asked and timed as its phase: the
    /// camera first (`--pose-search`, `photo::pose`: the scene's camera replaced by the
    /// photo's where the photo determines it), then the sun (`--sun-search`).
    pub(super) fn place(
        &self,
        core: &Arc<VulkanCore>,
        scene: &mut Scene,
        config: &RenderConfig,
        footprint: u32,
        photo: &Photo,
        progress: &mut dyn FnMut(&str),
    ) -> Result<Placed> {
        let clock = config.timings.as_ref();
        let check = !self.pose_search && self.check_pose;
        let (pose, pose_check) = if self.pose_search || check {
            let _g = scoped(clock, "pose");
            // The round's model has bounce light unless none was asked for (`pose::POSE_BOUNCES`).
            let bounce = (self.bounce.bounces != Bounces::Fixed(0)).then(|| self.bounce.config());
            let (lights, opts) = (self.lights, &self.estimate);
            super::pose::search(core, scene, config, lights, footprint, bounce, photo, opts, check, progress)?
        } else {
            (None, None)
        };
        let _g = scoped(clock, "sun_search");
        let sun_search = self.find_sun(core, scene, config, footprint, photo, progress)?;
        Ok(Placed { pose, pose_check, sun_search })
    }

    /// The sun search, when asked: the scene's sun replaced by the one found where the photo's
    /// shadows determine it.
    pub(super) fn find_sun(
        &self,
        core: &Arc<VulkanCore>,
        scene: &mut Scene,
        config: &RenderConfig,
        footprint: u32,
        photo: &Photo,
        progress: &mut dyn FnMut(&str),
    ) -> Result<Option<SunSearchResult>> {
        let Some(mode) = self.sun_search else { return Ok(None) };
        let settings = SunSearchSettings::for_mode(mode, scene.sun_direction);
        progress("the sun from the photo's shadows");
        let (view, _) = digital_view(core, scene, config, self.lights, footprint, None)?;
        let radiance = photo.estimate_radiance();
        let found = crate::sun_search::search(
            core,
            scene,
            config,
            footprint,
            &view,
            &radiance,
            photo.clip_level,
            &settings,
            progress,
        )?;
        if found.determined {
            scene.sun_direction = Vec3::from(found.direction);
        }
        Ok(Some(found))
    }
}
