//! The sky's shape: how its radiance varies over the upper hemisphere.
//!
//! The model keeps `La` as the irradiance an unoccluded horizontal surface gets from the sky.
//! A sky model gives the sky's radiance as `La / pi * f(w)` with a relative shape `f` that is
//! normalised so that `(1/pi) * integral over the upper hemisphere of f(w) w.up dw = 1`: the
//! uniform sky has `f = 1`, and a horizontal unoccluded point gets `c = 1` under every shape.
//! The sky visibility becomes `c = (1/pi) * integral V(w) f(w) max(0, n.w) dw`, with N
//! hemisphere lights `c = (2/N) sum_i V_i f(d_i) max(0, n.d_i)`: each light record carries
//! `f(d_i)` in `dir.w` (`renderer::context::write_lights`), and every pass that sums the sky
//! over lights (sky visibility, the object's visibilities, the bounce maps' direct light)
//! weighs by it. The fit stays linear: one sky column per channel, built from the same
//! hemisphere visibility.
//!
//! Models:
//! - `uniform`: `f = 1`.
//! - `hosek-wilkie` at turbidity T (1..=10): the Hosek-Wilkie clear sky (`hw-skymodel`, its RGB
//!   dataset, ground albedo 0.3 as Mitsuba's `sunsky` emitter defaults to), at the sun's
//!   elevation (clamped to 0 below the horizon). Brighter near the horizon and around the sun
//!   than at the zenith, and whiter near the horizon: each channel has its own shape
//!   (`ShapeChannel::Rgb`), each normalised on its own (its colour is the fit's La). One shape
//!   serves where a pass takes one for all channels (the object's visibilities, the bounce
//!   light's sky): the luminance `0.2126 R + 0.7152 G + 0.0722 B`. The estimate's digital view
//!   renders c under the green shape and adds red's and blue's differences to their channels'
//!   columns (`photo::digital_view`).

use glam::Vec3;

/// Ground albedo of the Hosek-Wilkie sky (Mitsuba's `sunsky` default).
pub const GROUND_ALBEDO: f32 = 0.3;
/// The turbidities `--sky auto` tries (the 1-D search over the model's one parameter).
pub const AUTO_TURBIDITIES: [f32; 5] = [2.0, 3.0, 4.5, 6.5, 9.0];
/// Directions of the normalisation integral (the hemisphere lights' spiral).
const NORMALISE_DIRECTIONS: u32 = 16384;

/// A sky model, chosen by the scene file (`[sky] model`, `turbidity`) or by `--sky`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum SkyModel {
    #[default]
    Uniform,
    HosekWilkie {
        turbidity: f32,
    },
}

impl SkyModel {
    /// `uniform`, or `hosek-wilkie:T` (T in 1..=10).
    pub fn parse(s: &str) -> Result<SkyModel, String> {
        match s.split_once(':') {
            None if s == "uniform" => Ok(SkyModel::Uniform),
            Some(("hosek-wilkie", t)) => {
                let turbidity: f32 = t.parse().map_err(|_| format!("{s:?}: the turbidity {t:?} is not a number"))?;
                SkyModel::hosek_wilkie(turbidity).map_err(|e| format!("{s:?}: {e}"))
            }
            _ => Err(format!("{s:?}: expected uniform or hosek-wilkie:T (T the turbidity, 1..=10)")),
        }
    }

    /// The Hosek-Wilkie sky at `turbidity`, which must be in 1..=10 (the model's range).
    pub fn hosek_wilkie(turbidity: f32) -> Result<SkyModel, String> {
        if !(1.0..=10.0).contains(&turbidity) {
            return Err(format!("turbidity {turbidity} is not in 1..=10 (the Hosek-Wilkie model's range)"));
        }
        Ok(SkyModel::HosekWilkie { turbidity })
    }

    /// The model as `parse` takes it.
    pub fn label(&self) -> String {
        match self {
            SkyModel::Uniform => "uniform".into(),
            SkyModel::HosekWilkie { turbidity } => format!("hosek-wilkie:{turbidity}"),
        }
    }

    /// The normalised shape (luminance) under the sun towards `sun` (unit, world; +Y up).
    pub fn shape(&self, sun: Vec3) -> SkyShape {
        self.shape_of(sun, ShapeChannel::Luminance)
    }

    /// The normalised shape of `channel` under the sun towards `sun`.
    pub fn shape_of(&self, sun: Vec3, channel: ShapeChannel) -> SkyShape {
        match *self {
            SkyModel::Uniform => SkyShape { hw: None, sun, norm: 1.0, channel },
            SkyModel::HosekWilkie { turbidity } => {
                let sun = sun.normalize_or(Vec3::Y);
                let elevation = sun.y.clamp(0.0, 1.0).asin();
                let params = hw_skymodel::rgb::SkyParams { elevation, turbidity, albedo: [GROUND_ALBEDO; 3] };
                // The parameters were checked (`hosek_wilkie`) or clamped into range here.
                let state = hw_skymodel::rgb::SkyState::new(&params).ok();
                let mut shape = SkyShape { hw: state, sun, norm: 1.0, channel };
                if shape.hw.is_some() {
                    let dirs = crate::hemisphere::hemisphere_directions(NORMALISE_DIRECTIONS);
                    let sum: f64 = dirs.iter().map(|d| (shape.raw(*d) * d.y) as f64).sum();
                    let c = sum * crate::hemisphere::sky_weight(NORMALISE_DIRECTIONS) as f64;
                    shape.norm = if c > 0.0 && c.is_finite() { (1.0 / c) as f32 } else { 1.0 };
                }
                shape
            }
        }
    }
}

impl std::fmt::Display for SkyModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.label())
    }
}

/// Whose shape: the luminance (one shape for all channels), or one RGB channel's.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ShapeChannel {
    #[default]
    Luminance,
    Rgb(u8),
    /// The three channels' shapes at once, for the digital view's sky visibility: green's is
    /// the light records' weight (`c`, as `Rgb(1)`), red's and blue's ride along in the
    /// records' spare lanes and weigh the same shadow fetches into two more targets
    /// (`shaders/sky_visibility_rgb.frag`). Evaluated alone (`SkyShape::factor`) it is green's.
    GreenRedBlue,
}

/// A sky model evaluated for one sun: `factor(w)` is `f(w)`.
#[derive(Clone)]
pub struct SkyShape {
    hw: Option<hw_skymodel::rgb::SkyState>,
    sun: Vec3,
    norm: f32,
    channel: ShapeChannel,
}

impl SkyShape {
    /// Whether this is the uniform sky (`f = 1` everywhere above the horizon).
    pub fn is_uniform(&self) -> bool {
        self.hw.is_none()
    }

    /// The relative radiance `f(w)` towards unit `w` (world, +Y up); 0 at and below the horizon.
    pub fn factor(&self, w: Vec3) -> f32 {
        if w.y <= 0.0 {
            return 0.0;
        }
        self.raw(w) * self.norm
    }

    fn raw(&self, w: Vec3) -> f32 {
        let Some(hw) = &self.hw else { return 1.0 };
        use hw_skymodel::rgb::Channel;
        let theta = w.y.clamp(-1.0, 1.0).acos();
        let gamma = w.dot(self.sun).clamp(-1.0, 1.0).acos();
        let y = match self.channel {
            ShapeChannel::Luminance => {
                0.2126 * hw.radiance(theta, gamma, Channel::R)
                    + 0.7152 * hw.radiance(theta, gamma, Channel::G)
                    + 0.0722 * hw.radiance(theta, gamma, Channel::B)
            }
            ShapeChannel::Rgb(0) => hw.radiance(theta, gamma, Channel::R),
            ShapeChannel::Rgb(1) | ShapeChannel::GreenRedBlue => hw.radiance(theta, gamma, Channel::G),
            ShapeChannel::Rgb(_) => hw.radiance(theta, gamma, Channel::B),
        };
        if y.is_finite() {
            y.max(0.0)
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hemisphere::{hemisphere_directions, sky_weight};

    fn horizontal_c(shape: &SkyShape, n: u32) -> f32 {
        let d = hemisphere_directions(n);
        d.iter().map(|v| shape.factor(*v) * v.y).sum::<f32>() * sky_weight(n)
    }

    #[test]
    fn every_shape_gives_an_unoccluded_horizontal_point_c_one() {
        let sun = crate::sun::sun_direction_from_angles(35.0, 120.0);
        for model in
            [SkyModel::Uniform, SkyModel::HosekWilkie { turbidity: 2.0 }, SkyModel::HosekWilkie { turbidity: 9.0 }]
        {
            for ch in [ShapeChannel::Luminance, ShapeChannel::Rgb(0), ShapeChannel::Rgb(1), ShapeChannel::Rgb(2)] {
                let c = horizontal_c(&model.shape_of(sun, ch), 4096);
                assert!((c - 1.0).abs() < 2e-3, "{model} {ch:?}: c = {c}");
            }
        }
        // The normalisation against an independent quadrature (midpoints of a 256 x 1024
        // theta-phi grid, not the lights' spiral): c = (1/pi) integral f cos dw = 1.
        let m = SkyModel::HosekWilkie { turbidity: 3.0 };
        for ch in [ShapeChannel::Luminance, ShapeChannel::Rgb(0), ShapeChannel::Rgb(2)] {
            let shape = m.shape_of(sun, ch);
            let (nt, np) = (256usize, 1024usize);
            let (dt, dp) = (std::f64::consts::FRAC_PI_2 / nt as f64, 2.0 * std::f64::consts::PI / np as f64);
            let mut c = 0.0f64;
            for i in 0..nt {
                let t = (i as f64 + 0.5) * dt;
                for j in 0..np {
                    let p = (j as f64 + 0.5) * dp;
                    let w = Vec3::new((t.sin() * p.cos()) as f32, t.cos() as f32, (t.sin() * p.sin()) as f32);
                    c += shape.factor(w) as f64 * t.cos() * t.sin() * dt * dp;
                }
            }
            c /= std::f64::consts::PI;
            assert!((c - 1.0).abs() < 5e-3, "{ch:?}: c = {c} by the grid");
        }
        // The clear sky is bluer at the zenith than at the horizon, relative to its mean.
        let (r, b) = (m.shape_of(sun, ShapeChannel::Rgb(0)), m.shape_of(sun, ShapeChannel::Rgb(2)));
        let low = crate::sun::sun_direction_from_angles(5.0, 300.0);
        assert!(b.factor(Vec3::Y) / r.factor(Vec3::Y) > b.factor(low) / r.factor(low));
    }

    #[test]
    fn the_clear_sky_is_brighter_near_the_sun_and_the_horizon_than_at_the_zenith() {
        let sun = crate::sun::sun_direction_from_angles(30.0, 0.0);
        let s = SkyModel::HosekWilkie { turbidity: 3.0 }.shape(sun);
        let zenith = s.factor(Vec3::Y);
        let near_sun = s.factor(crate::sun::sun_direction_from_angles(35.0, 0.0));
        let horizon_away = s.factor(crate::sun::sun_direction_from_angles(3.0, 180.0));
        let mid_away = s.factor(crate::sun::sun_direction_from_angles(45.0, 180.0));
        assert!(near_sun > 3.0 * zenith, "near sun {near_sun}, zenith {zenith}");
        assert!(horizon_away > mid_away, "horizon {horizon_away}, 45 deg {mid_away}");
        assert_eq!(s.factor(-Vec3::Y), 0.0);
        let u = SkyModel::Uniform.shape(Vec3::Y);
        assert!(u.is_uniform() && u.factor(Vec3::Y) == 1.0 && u.factor(Vec3::new(1.0, -0.1, 0.0)) == 0.0);
    }

    #[test]
    fn parse_names_the_model_and_refuses_what_it_cannot_be() {
        assert_eq!(SkyModel::parse("uniform"), Ok(SkyModel::Uniform));
        assert_eq!(SkyModel::parse("hosek-wilkie:3"), Ok(SkyModel::HosekWilkie { turbidity: 3.0 }));
        for bad in ["hosek-wilkie:0.5", "hosek-wilkie:11", "hosek-wilkie:NaN", "hosek-wilkie:x", "perez", ""] {
            let e = SkyModel::parse(bad).unwrap_err();
            assert!(e.contains(&format!("{bad:?}")), "{bad}: {e}");
        }
        assert_eq!(
            SkyModel::parse(&SkyModel::HosekWilkie { turbidity: 4.5 }.label()),
            Ok(SkyModel::HosekWilkie { turbidity: 4.5 })
        );
    }
}
