//! What one read of the pixels sums (`Raw`): each channel's normal-equation sums split into the
//! checks' parts, the misfit column's sums, the usable pixels. The slice pass (`slice_pass`)
//! and its eight-lane loop (`slice_lanes`) both fill it.

use super::misfit::Occluded;
use super::sums::Parts;

/// What a pass over some rows sums, with y shifted per channel (see the module doc).
#[derive(Clone, Default)]
pub(super) struct Raw {
    pub(super) parts: [Parts; 3],
    pub(super) occluded: [Occluded; 3],
    pub(super) usable: usize,
}

impl Raw {
    pub(super) fn add(&mut self, o: &Raw) {
        for k in 0..3 {
            self.parts[k].add(&o.parts[k]);
            self.occluded[k].add(&o.occluded[k]);
        }
        self.usable += o.usable;
    }
}
