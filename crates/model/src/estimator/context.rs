//! The checked input with what every pass over it needs (`Ctx`): the sun, whether it is up,
//! the shadow edges, each pixel's jackknife tile.

use super::edges::shadow_edges;
use super::input::{check_sizes, tile_cells, Ctx, EstimateInput};
use super::types::{EstimateError, EstimateOptions, EDGE_CHECK_RADIUS, JACKKNIFE_GRID};

/// The checked input with what every pass over it needs (`Ctx`).
pub(super) fn context<'a>(inp: &'a EstimateInput<'a>, opt: &'a EstimateOptions) -> Result<Ctx<'a>, EstimateError> {
    check_sizes(inp)?;
    let l = glam::Vec3::from(inp.sun_direction);
    if !l.is_finite() || l.length() < 1e-6 {
        return Err(EstimateError::SunDirection(inp.sun_direction));
    }
    let l = l.normalize();
    let edges_of = |r| shadow_edges(inp.width, inp.height, inp.normal, inp.sun_shadow, r);
    Ok(Ctx {
        inp,
        opt,
        l: l.into(),
        // A sun at or below the horizon lights nothing.
        sun_up: crate::model::sun_up(l, glam::Vec3::from(inp.up)),
        edges: opt.drop_shadow_edges.then(|| edges_of(opt.shadow_edge_radius)),
        near_edge: edges_of(EDGE_CHECK_RADIUS),
        tile_cols: tile_cells(inp.width as usize, 1),
        tile_rows: tile_cells(inp.height as usize, JACKKNIFE_GRID as u16),
    })
}
