//! Photo mode's options, as the command line spells them and the C ABI maps them: how many
//! samples of a photo pixel's footprint the digital view takes (`Footprint`), how many bounces
//! of light off the twin the model has (`Bounces`), and the bounce maps' settings
//! (`BounceSettings`).

use crate::renderer::BounceConfig;

/// Largest `--footprint`: the digital view is rendered at footprint^2 times the photo's pixels.
pub const MAX_FOOTPRINT: u32 = 8;

/// `--footprint auto` (photo mode's default) takes at most this many samples per side...
pub const AUTO_FOOTPRINT: u32 = 4;
/// ...and at most this many digital-view pixels in all (2048 x 2048): 4 for photos up to 512 x
/// 512, 1 for a 1920 x 1080 one. 4 brings the direct-only path-traced photos to about 1 %
/// (docs/path-traced-reference.md); the cost is K^2 times the digital view's pixels.
pub const AUTO_FOOTPRINT_PIXELS: u64 = 2048 * 2048;

/// How many samples per side of a photo pixel the estimate's digital view takes
/// (`--footprint K|auto`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Footprint {
    /// [`AUTO_FOOTPRINT`], fewer when the photo is large (`resolve`).
    #[default]
    Auto,
    /// K x K samples, K in 1..=[`MAX_FOOTPRINT`] (1: one pixel-centre sample, right for images
    /// that were themselves point-sampled, as sunsky's own camera view is).
    Samples(u32),
}

impl Footprint {
    /// The K for a photo of `width` x `height`.
    pub fn resolve(self, width: u32, height: u32) -> u32 {
        match self {
            Footprint::Samples(k) => k,
            Footprint::Auto => {
                let px = width as u64 * height as u64;
                (1..=AUTO_FOOTPRINT).rev().find(|&k| (k as u64).pow(2) * px <= AUTO_FOOTPRINT_PIXELS).unwrap_or(1)
            }
        }
    }
}

impl std::str::FromStr for Footprint {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        if s.eq_ignore_ascii_case("auto") {
            return Ok(Footprint::Auto);
        }
        match s.trim().parse::<u32>() {
            Ok(k) if (1..=MAX_FOOTPRINT).contains(&k) => Ok(Footprint::Samples(k)),
            _ => Err(format!("'{s}': must be auto or a whole number in 1..={MAX_FOOTPRINT}")),
        }
    }
}

impl std::fmt::Display for Footprint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Footprint::Auto => f.write_str("auto"),
            Footprint::Samples(k) => write!(f, "{k}"),
        }
    }
}

/// `--bounces auto` compares the fits with 0 to this many bounces.
pub const AUTO_MAX_BOUNCES: u32 = 3;

/// How many bounces of light off the twin the model has (`--bounces auto|K`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bounces {
    /// Chosen from the data (`estimator::choose_bounces`) among 0..=[`AUTO_MAX_BOUNCES`].
    Auto,
    /// K bounces (0: none).
    Fixed(u32),
}

impl Bounces {
    /// The bounce light to compute: orders 1..=K, and for `--bounces 0` orders 1..=3 all the
    /// same: the fit without bounce light is checked against them (`flag_missing_bounces`).
    pub fn config(self, directions: u32, res: u32) -> BounceConfig {
        let k = match self {
            Bounces::Auto | Bounces::Fixed(0) => AUTO_MAX_BOUNCES,
            Bounces::Fixed(k) => k,
        };
        BounceConfig { directions, res, bounces: k, ..Default::default() }
    }
}

impl std::fmt::Display for Bounces {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Bounces::Auto => f.write_str("auto"),
            Bounces::Fixed(k) => write!(f, "{k}"),
        }
    }
}

impl std::str::FromStr for Bounces {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        if s.eq_ignore_ascii_case("auto") {
            return Ok(Bounces::Auto);
        }
        match s.trim().parse::<u32>() {
            Ok(k) if k <= 8 => Ok(Bounces::Fixed(k)),
            _ => Err(format!("'{s}': must be auto or a whole number in 0..=8")),
        }
    }
}

/// What photo mode's bounce light takes (`--bounces`, `--bounce-directions`, `--bounce-res`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BounceSettings {
    pub bounces: Bounces,
    pub directions: u32,
    pub res: u32,
    /// The discretization check (`CoarseView`): a second, coarser digital view whose estimate's
    /// difference joins the standard errors (`--no-coarse-check` turns it off).
    pub coarse_check: bool,
    /// The bounce maps' surfels' sun visibility (`--bounce-sun-visibility`; `BounceConfig`'s).
    pub surfel_sun: crate::renderer::SunVisibility,
}

impl BounceSettings {
    /// The bounce light to compute (`Bounces::config`, with the surfels' sun visibility).
    pub fn config(&self) -> BounceConfig {
        BounceConfig { sun_visibility: self.surfel_sun, ..self.bounces.config(self.directions, self.res) }
    }
}

impl Default for BounceSettings {
    fn default() -> Self {
        let d = BounceConfig::default();
        BounceSettings {
            bounces: Bounces::Auto,
            directions: d.directions,
            res: d.res,
            coarse_check: true,
            surfel_sun: d.sun_visibility,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_footprint_keeps_the_digital_view_within_its_pixel_budget() {
        let auto = |w, h| Footprint::Auto.resolve(w, h);
        assert_eq!(auto(160, 120), 4);
        assert_eq!(auto(512, 512), 4);
        assert_eq!(auto(513, 512), 3);
        assert_eq!(auto(640, 480), 3);
        assert_eq!(auto(1024, 768), 2);
        assert_eq!(auto(1920, 1080), 1);
        assert_eq!(auto(8000, 8000), 1, "never below one sample");
        assert_eq!(Footprint::Samples(7).resolve(1920, 1080), 7, "an explicit K is kept");
        assert_eq!("auto".parse::<Footprint>(), Ok(Footprint::Auto));
        assert_eq!("3".parse::<Footprint>(), Ok(Footprint::Samples(3)));
        for bad in ["0", "9", "-1", "2.5", "", "four"] {
            let e = bad.parse::<Footprint>().unwrap_err();
            assert!(e.contains("auto") && e.contains("1..=8"), "'{bad}': {e}");
        }
    }
}
