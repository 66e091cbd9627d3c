//! What a bounce bake is made of: its settings (`BounceConfig`) and the steps it records
//! (`BounceStep`), which the real-time loop spreads over frames.

/// How the bounce light is computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct BounceConfig {
    /// M: directions over the whole sphere.
    pub directions: u32,
    /// R: bounce-map texels a side.
    pub res: u32,
    /// K: bounces (1: light that reflected once).
    pub bounces: u32,
    /// The surfels' sun visibility in the direct light R0: the sun's map (the real-time
    /// loop's), or a shadow ray per surfel against the twin and the object (photo mode's `--bounce-sun-visibility rays`:
    /// `surfel_sun`).
    pub sun_visibility: crate::renderer::SunVisibility,
}

impl Default for BounceConfig {
    fn default() -> Self {
        BounceConfig { directions: 64, res: 128, bounces: 2, sun_visibility: Default::default() }
    }
}

impl BounceConfig {
    pub fn check(&self) -> Result<(), sunsky_io::settings::SettingError> {
        sunsky_io::settings::within(
            "bounce_directions",
            "bounce directions",
            self.directions,
            8,
            sunsky_gpu::passes::bounce::MAX_BOUNCE_DIRECTIONS,
        )?;
        sunsky_io::settings::within("bounce_res", "bounce-map resolution", self.res, 16, 2048)?;
        sunsky_io::settings::within("bounces", "bounces", self.bounces, 1, 8)?;
        Ok(())
    }
}

/// One piece of a bake, recorded into any command buffer of the device's queue
/// (`BounceRenderer::record_step`): the real-time loop records a few per frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BounceStep {
    /// The bounce maps: every layer, or the suns' layers alone.
    Maps { sun_only: bool },
    /// Direct light R0 on surfel layers `first..first + count` (and T_a = R0); with
    /// `sun_only` its sky part is kept (one lookup a texel instead of M: the sun moved).
    Direct { first: u32, count: u32, sun_only: bool },
    /// One bounce more on surfel layers: `input` to `output` (1 T_a, 2 T_b).
    Iterate { input: u32, output: u32, first: u32, count: u32 },
    /// The gather at points `first..first + count` from `input`, written at `out_offset + point`.
    Gather { input: u32, first: u32, count: u32, out_offset: u32 },
    /// A light probe at the first point from `input` (`BounceRenderer::probe`).
    Probe { input: u32 },
    /// Where each surfel's shadow ray starts, on every surfel layer (`surfel_sun`).
    SurfelStarts,
    /// The gathers of orders 1..`orders` (2 or 3) at points `first..first + count` at once,
    /// order K' written at `(K' - 1) max_points + point` (`gather_orders`: after the direct
    /// pass and `orders - 1` iterations, R0, T_b and T_a hold T_0, T_1, T_2).
    GatherOrders { orders: u32, first: u32, count: u32 },
}

/// Orders that `gather_orders` gathers at once (`BounceStep::GatherOrders`): R0 and the two
/// transport buffers hold T_0, T_1, T_2 after two iterations.
pub const FUSED_ORDERS: std::ops::RangeInclusive<u32> = 2..=3;
