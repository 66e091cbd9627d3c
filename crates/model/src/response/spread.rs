//! How far a fitted response's light moves over draws: of the photo's tiles (the bootstrap,
//! `fit_response_spread`) and of its 8-bit codes' rounding (`rounding_spread`). Both are
//! relative spreads of the six terms after each draw's common gain (`TermSpread`), and both
//! join the light's standard errors (`ResponseSpread::total`).

// The six terms index small arrays as the formulas write them.
#![allow(clippy::needless_range_loop)]

/// How far the light moves when the curve is fitted to other draws of the photo's tiles
/// (`fit_response_spread`): per channel, the standard deviation over the draws of La and of
/// Ld relative to the fit's, after each draw's one common gain (a curve's scale is the
/// exposure's, which the light does not fix).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ResponseSpread {
    pub la: [f64; 3],
    pub ld: [f64; 3],
    pub draws: usize,
    pub tiles: usize,
    /// 8-bit codes: how far the light moves over draws of their rounding (`rounding_spread`);
    /// None for finer codes, or not measured.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rounding: Option<RoundingSpread>,
}

impl ResponseSpread {
    /// Each term's whole relative spread, the tiles' and the rounding's in quadrature: La's and
    /// Ld's per channel.
    pub fn total(&self) -> ([f64; 3], [f64; 3]) {
        let r = self.rounding.as_ref();
        (
            std::array::from_fn(|c| self.la[c].hypot(r.map_or(0.0, |r| r.la[c]))),
            std::array::from_fn(|c| self.ld[c].hypot(r.map_or(0.0, |r| r.ld[c]))),
        )
    }
}

/// The light's relative spread over the rounding's draws (`ResponseSpread::rounding`).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RoundingSpread {
    pub la: [f64; 3],
    pub ld: [f64; 3],
    pub draws: usize,
    /// The (channel, code) pairs the draws moved.
    pub codes: usize,
}

/// The spread of a fit's six terms (La, then Ld, per channel) over draws, relative to the
/// fit's, each draw's common gain removed (a curve's scale is the exposure's). A term near 0 (a
/// weak sun's Ld) has no relative spread to speak of and must not spoil the others', so each
/// term is judged alone and the common gain is taken from the terms well away from 0.
pub(crate) struct TermSpread {
    terms: [f64; 6],
    usable: [bool; 6],
    sq: [f64; 6],
    used: [usize; 6],
    pub draws: usize,
}

/// La then Ld per channel: the six terms.
fn six(la: [f64; 3], ld: [f64; 3]) -> [f64; 6] {
    std::array::from_fn(|j| if j < 3 { la[j] } else { ld[j - 3] })
}

impl TermSpread {
    /// Around a fit's La and Ld per channel.
    pub fn new(la: [f64; 3], ld: [f64; 3]) -> Self {
        let terms = six(la, ld);
        let top = terms.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        TermSpread { terms, usable: terms.map(|v| v > 1e-6 * top), sq: [0.0; 6], used: [0; 6], draws: 0 }
    }

    /// One draw's La and Ld.
    pub fn add(&mut self, la: [f64; 3], ld: [f64; 3]) {
        let drawn = six(la, ld);
        let r: [Option<f64>; 6] = std::array::from_fn(|j| {
            Some(drawn[j] / self.terms[j]).filter(|x| self.usable[j] && x.is_finite() && *x > 0.0)
        });
        let logs: Vec<f64> = r.iter().flatten().map(|x| x.ln()).collect();
        if logs.is_empty() {
            return;
        }
        let gain = (logs.iter().sum::<f64>() / logs.len() as f64).exp();
        for j in 0..6 {
            if let Some(x) = r[j] {
                self.sq[j] += (x / gain - 1.0).powi(2);
                self.used[j] += 1;
            }
        }
        self.draws += 1;
    }

    /// The standard deviations, La's and Ld's per channel. A term near 0 carries no relative
    /// spread (0: its own standard error speaks for it); a term the draws could not measure,
    /// an infinite one.
    pub fn sd(&self) -> ([f64; 3], [f64; 3]) {
        let sd = |j: usize| match (self.usable[j], self.used[j]) {
            (false, _) => 0.0,
            (true, n) if n > 1 => (self.sq[j] / (n - 1) as f64).sqrt(),
            _ => f64::INFINITY,
        };
        (std::array::from_fn(sd), std::array::from_fn(|c| sd(3 + c)))
    }
}
