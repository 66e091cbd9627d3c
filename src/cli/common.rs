//! What every command shares: the device flags and start-up, flag parsing, the checks'
//! errors as flags, the validation canary, exit codes, the default scene.

pub(super) use anyhow::{bail, Context, Result};
pub(super) use clap::{Args, Subcommand};
pub(super) use glam::Vec3;
pub(super) use std::path::{Path, PathBuf};
pub(super) use std::time::Instant;
pub(super) use sunsky_gpu::passes::shadow::ShadowPath;
pub(super) use sunsky_gpu::vk::{CoreOptions, VulkanCore};
pub(super) use sunsky_io::scene::load_scene;
pub(super) use sunsky_io::settings::SettingError;
pub(super) use sunsky_model::sun::sun_direction_from_angles;
pub(super) use sunsky_render::renderer::{FrameParams, RenderConfig, Renderer};

#[derive(Args, Debug, Clone)]
pub struct DeviceArgs {
    /// Pick the Vulkan device whose name contains this (case-insensitive); env SUNSKY_DEVICE.
    #[arg(long, value_name = "NAME")]
    pub device: Option<String>,
    /// Enable VK_LAYER_KHRONOS_validation and report its message counts; env SUNSKY_VALIDATION=1.
    #[arg(long)]
    pub validation: bool,
}

/// Parses "a,b,c" into three finite floats; `what` names the flag in errors.
pub fn parse_triple(s: &str, what: &str) -> Result<[f32; 3]> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        bail!("{what} '{s}': expected three comma-separated numbers");
    }
    let mut v = [0f32; 3];
    for (i, p) in parts.iter().enumerate() {
        v[i] = p.parse::<f32>().with_context(|| format!("{what} '{s}': '{p}' is not a number"))?;
        if !v[i].is_finite() {
            bail!("{what} '{s}': '{p}' is not finite");
        }
    }
    Ok(v)
}

/// A progress bar of `len` steps in `template` (hidden when `hidden`: --quiet, --json).
pub(super) fn progress_bar(hidden: bool, len: u64, template: &str) -> indicatif::ProgressBar {
    if hidden {
        return indicatif::ProgressBar::hidden();
    }
    let b = indicatif::ProgressBar::new(len);
    b.set_style(indicatif::ProgressStyle::with_template(template).expect("static template").progress_chars("=> "));
    b
}

/// Photo mode's progress on the terminal: a spinner with the time so far, the step now
/// running and how many came before (hidden when `hidden`: --quiet, --json). Each step the
/// request reports (`PhotoRequest`'s `progress`) replaces the message.
pub(super) fn photo_progress(hidden: bool, what: &str) -> indicatif::ProgressBar {
    if hidden {
        return indicatif::ProgressBar::hidden();
    }
    let b = indicatif::ProgressBar::new_spinner();
    let template = format!("{{spinner}} [{{elapsed_precise}}] {what}: step {{pos}}: {{msg}}");
    b.set_style(indicatif::ProgressStyle::with_template(&template).expect("static template"));
    // GPU phases take seconds without a callback: the spinner moves on its own.
    b.enable_steady_tick(std::time::Duration::from_millis(200));
    b
}

/// The callback a photo request reports its steps to (`photo_progress`'s bar).
pub(super) fn photo_step(bar: &indicatif::ProgressBar) -> impl FnMut(&str) + '_ {
    move |step| {
        bar.inc(1);
        bar.set_message(step.to_string());
    }
}

pub(super) fn core_options(a: &DeviceArgs) -> CoreOptions {
    let env = CoreOptions::from_env();
    CoreOptions { validation: a.validation || env.validation, device: a.device.clone().or(env.device) }
}

/// A library check's error, named by its flag (`--ref-lights: ...`).
pub(super) fn flagged(e: SettingError) -> anyhow::Error {
    anyhow::anyhow!(e.for_flag())
}

/// A hemisphere-light count given by `flag` (`settings::lights`).
pub(super) fn check_lights(flag: &'static str, n: u32) -> Result<()> {
    sunsky_io::settings::lights(flag, n).map_err(flagged)
}

/// The device for `a`'s choices.
pub(super) fn start_device(a: &DeviceArgs) -> Result<std::sync::Arc<VulkanCore>> {
    Ok(VulkanCore::new(&core_options(a))?)
}

/// How every command ends: an error if the validation layer reported any (the output is
/// written and printed first, so the user sees both).
pub(super) fn validation_clean(core: &VulkanCore) -> Result<()> {
    let errors = core.validation().errors();
    if errors > 0 {
        bail!("Vulkan validation reported {errors} errors");
    }
    Ok(())
}

/// How a command that ran to its end reports: its exit code (README, "Exit codes"). 0 done; 3 and
/// 4 when the result rests on one light estimate (`estimate`, `insert`) whose status is
/// `uncertain` or `degenerate`: the output is written and printed, and a script can still tell.
/// Errors exit with 1 (`Outcome::ERROR`), usage errors (clap's) with 2.
/// Ordered by severity (`max` of many photos: the worst).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Outcome {
    Done,
    Uncertain,
    Degenerate,
}

impl Outcome {
    pub const ERROR: i32 = 1;

    pub fn code(self) -> i32 {
        match self {
            Outcome::Done => 0,
            Outcome::Uncertain => 3,
            Outcome::Degenerate => 4,
        }
    }

    /// From an estimate's status (`Estimate::status`).
    pub fn of_status(status: &str) -> Outcome {
        match status {
            "degenerate" => Outcome::Degenerate,
            "uncertain" => Outcome::Uncertain,
            _ => Outcome::Done,
        }
    }
}

/// The default scene: `scenes/wall_holes.toml` in the working directory, else in the source tree.
pub fn default_scene() -> PathBuf {
    let local = Path::new("scenes/wall_holes.toml");
    if local.exists() {
        return local.into();
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/wall_holes.toml")
}

/// Says on stderr how a photo's EXIF orientation turned it, if it did (`Photo::orientation`).
pub(super) fn say_orientation(path: &Path, photo: &sunsky_io::photo::Photo) {
    if let Some(o) = photo.orientation {
        eprintln!("{}: {o} ({}x{} as the camera saw it)", path.display(), photo.width, photo.height);
    }
}
