//! The thesis's protocol tables (`thesis-protocols.json`, a copy of
//! `shared/reference/thesis-protocols.json` embedded at build time; `tests/eval.rs` checks the
//! copy): true lights and the thesis's published estimates per protocol and scene. The light
//! protocols (`protocol`) and the evaluation (`eval`) both read them.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

type Rgb = [f64; 3];

/// The thesis's tables, embedded (`thesis-protocols.json`).
pub const THESIS_PROTOCOLS_JSON: &str = include_str!("thesis-protocols.json");

#[derive(Clone, Debug, Deserialize)]
pub struct ThesisEstimates {
    #[serde(rename = "La")]
    pub la: Vec<Rgb>,
    #[serde(rename = "Ld")]
    pub ld: Vec<Rgb>,
}

#[derive(Clone, Debug, Deserialize)]
pub struct StaticProtocolRef {
    #[serde(rename = "true_La")]
    pub true_la: Vec<Rgb>,
    #[serde(rename = "true_Ld")]
    pub true_ld: Vec<Rgb>,
    pub thesis_estimated: BTreeMap<String, ThesisEstimates>,
}

#[derive(Clone, Debug, Deserialize, Serialize)]
pub struct MinMax {
    #[serde(rename = "La_max")]
    pub la_max: Rgb,
    #[serde(rename = "La_min")]
    pub la_min: Rgb,
    #[serde(rename = "Ld_max")]
    pub ld_max: Rgb,
    #[serde(rename = "Ld_min")]
    pub ld_min: Rgb,
}

#[derive(Clone, Debug, Deserialize)]
pub struct DayCycleRef {
    pub frames: u32,
    pub hemisphere_lights: u32,
    pub hemisphere_colour_rgb8: [u8; 3],
    pub sun_colour_start_rgb8: [u8; 3],
    pub sun_colour_end_rgb8: [u8; 3],
    pub thesis_estimated_min_max: BTreeMap<String, MinMax>,
}

#[derive(Clone, Debug, Deserialize)]
pub struct ThesisProtocols {
    pub day_cycle: DayCycleRef,
    pub sun_strength: StaticProtocolRef,
    pub sun_colour: StaticProtocolRef,
    pub hemisphere_colour: StaticProtocolRef,
}

impl ThesisProtocols {
    pub fn embedded() -> Self {
        serde_json::from_str(THESIS_PROTOCOLS_JSON).expect("the embedded thesis-protocols.json parses (tests/eval.rs)")
    }
}
