//! Sun-shadow edges: the pixels near a boundary of `s` (dropped from the fit when asked, refitted
//! without for the consistency check), by dilating both shadow sides at once, two bits a byte,
//! with shifted ORs over a ring of 2r + 1 rows (no image-sized scratch: freed and faulted in
//! again, that cost a back-to-back caller a quarter of the estimate's time) or, for large radii,
//! running counts. The sides come eight pixels at a time where the CPU can (`slice_lanes::sides`).

use super::input::side;

/// Radii up to this are dilated by shifted ORs (`shadow_edges`: O(r) byte ORs a pixel, which the
/// compiler vectorises, 32 an instruction), larger ones by running counts (`dilate_counting`:
/// O(1) a pixel, an index and a branch each).
const SHIFTED_OR_RADIUS: usize = 16;

/// Pixels within `radius` of a sun-shadow boundary (fractional `s`, or a foreground pixel on
/// the other side of s = 0.5 in the (2 radius + 1)^2 square around it). Separable: the
/// foreground pixels of each side are dilated by the square, row then column.
pub(super) fn shadow_edges(width: u32, height: u32, normal: &[[f32; 3]], s: &[f32], radius: u32) -> Vec<bool> {
    let (w, h, r) = (width as usize, height as usize, radius as usize);
    if w == 0 || h == 0 || s.len() != w * h || normal.len() != w * h {
        return vec![false; s.len()];
    }
    // Each foreground pixel's side of s = 0.5 as a bit, both sides dilated at once: 1 lit,
    // 2 unlit (NaN visibility counts as unlit, `!(s >= 0.5)`, as the side test below does).
    let sides_of = |range: std::ops::Range<usize>, out: &mut [u8]| {
        let (normal, shadow) = (&normal[range.clone()], &s[range]);
        if !super::slice_lanes::sides(normal, shadow, out) {
            out.iter_mut().zip(normal.iter().zip(shadow)).for_each(|(o, (&n, &s))| *o = side(n, s));
        }
    };
    // Fractional visibility, or the other side within reach.
    let edge = |(&s, &m): (&f32, &u8)| ((s > 0.02) & (s < 0.98)) | (m & (1 + (s >= 0.5) as u8) != 0);
    if r > SHIFTED_OR_RADIUS {
        let mut side = vec![0u8; s.len()];
        sides_of(0..s.len(), &mut side);
        return s.iter().zip(&dilate_counting(&side, w, h, r)).map(edge).collect();
    }
    // Each row OR-ed with itself shifted by 1..=r either way, into a ring of the 2r + 1 rows
    // a row's vertical window needs (row j in slot j mod 2r + 1: O(r w) memory, not a second
    // image); then each row's window OR-ed together.
    let rv = r.min(h - 1);
    let slots = 2 * rv + 1;
    let (mut ring, mut side) = (vec![0u8; slots * w], vec![0u8; w]);
    let mut fill = |j: usize, ring: &mut [u8]| {
        sides_of(j * w..(j + 1) * w, &mut side);
        let out = &mut ring[(j % slots) * w..(j % slots + 1) * w];
        out.copy_from_slice(&side);
        for d in 1..=r.min(w - 1) {
            out[d..].iter_mut().zip(&side[..w - d]).for_each(|(o, &v)| *o |= v);
            out[..w - d].iter_mut().zip(&side[d..]).for_each(|(o, &v)| *o |= v);
        }
    };
    (0..rv).for_each(|j| fill(j, &mut ring));
    let mut near = vec![0u8; w];
    let mut edges = Vec::with_capacity(s.len());
    for y in 0..h {
        if y + rv < h {
            fill(y + rv, &mut ring);
        }
        near.fill(0);
        for j in y.saturating_sub(rv)..(y + rv + 1).min(h) {
            near.iter_mut().zip(&ring[(j % slots) * w..(j % slots + 1) * w]).for_each(|(o, &v)| *o |= v);
        }
        edges.extend(s[y * w..(y + 1) * w].iter().zip(&near).map(edge));
    }
    edges
}

/// The two bits of `m` (w x h, row-major) each dilated by a (2r + 1)^2 square: a running count
/// of each bit in the window along each row, then along each column.
fn dilate_counting(m: &[u8], w: usize, h: usize, r: usize) -> Vec<u8> {
    let pass = |src: &[u8], len: usize, lines: usize, at: &dyn Fn(usize, usize) -> usize| {
        let mut out = vec![0u8; src.len()];
        for line in 0..lines {
            // Pixels with each bit in the window [i - r, i + r], kept as it slides.
            let mut count = [0usize; 2];
            let add = |count: &mut [usize; 2], v: u8, sign: isize| {
                for (b, c) in count.iter_mut().enumerate() {
                    if v >> b & 1 == 1 {
                        *c = c.wrapping_add_signed(sign);
                    }
                }
            };
            (0..r.min(len)).for_each(|i| add(&mut count, src[at(line, i)], 1));
            for i in 0..len {
                if i + r < len {
                    add(&mut count, src[at(line, i + r)], 1);
                }
                if i > r {
                    add(&mut count, src[at(line, i - r - 1)], -1);
                }
                out[at(line, i)] = (count[0] > 0) as u8 | ((count[1] > 0) as u8) << 1;
            }
        }
        out
    };
    let rows = pass(m, w, h, &|y, x| y * w + x);
    pass(&rows, h, w, &|x, y| y * w + x)
}

#[cfg(test)]
mod tests {
    use super::super::input::side;
    use super::*;

    /// The separable `shadow_edges` marks exactly what the direct (2r + 1)^2 neighbourhood scan
    /// marks, on patterns with background (signed zeros), NaN and tiny normals, fractional and
    /// NaN visibility, for several image sizes and radii.
    #[test]
    fn shadow_edges_match_the_direct_neighbourhood_scan() {
        for (w, h) in [(23usize, 17usize), (1, 9), (9, 1), (5, 30), (40, 3)] {
            shadow_edges_match_the_direct_neighbourhood_scan_at(w, h);
        }
    }

    /// On a w x h pattern, for radii of both methods (shifted ORs up to `SHIFTED_OR_RADIUS`,
    /// running counts beyond), within, between and beyond the image's sides.
    fn shadow_edges_match_the_direct_neighbourhood_scan_at(w: usize, h: usize) {
        let mut seed = 9u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 33) as u32
        };
        let shadow: Vec<f32> = (0..w * h)
            .map(|i| match next() % 11 {
                0 => 0.5,
                1 => f32::NAN,
                _ => ((i % w) / 5 + (i / w) / 4) as f32 % 2.0,
            })
            .collect();
        // Background (zero normals, signed zeros too), foreground (a NaN normal is foreground).
        let normal: Vec<[f32; 3]> = (0..w * h)
            .map(|_| match next() % 9 {
                0 => [0.0; 3],
                1 => [-0.0, 0.0, -0.0],
                2 => [f32::NAN, 0.0, 0.0],
                3 => [0.0, 0.0, -1e-30],
                _ => [0.0, 1.0, 0.0],
            })
            .collect();
        for r in [0i64, 1, 2, 3, 5, 16, 17, 20, 40] {
            let direct: Vec<bool> = (0..w * h)
                .map(|i| {
                    let s = &shadow;
                    if s[i] > 0.02 && s[i] < 0.98 {
                        return true;
                    }
                    let (x, y) = ((i % w) as i64, (i / w) as i64);
                    (-r..=r).any(|dy| {
                        (-r..=r).any(|dx| {
                            let (xx, yy) = (x + dx, y + dy);
                            let j = (yy * w as i64 + xx) as usize;
                            xx >= 0
                                && yy >= 0
                                && xx < w as i64
                                && yy < h as i64
                                && (s[j] >= 0.5) != (s[i] >= 0.5)
                                && normal[j].iter().any(|&v| v != 0.0)
                        })
                    })
                })
                .collect();
            assert_eq!(shadow_edges(w as u32, h as u32, &normal, &shadow, r as u32), direct, "{w}x{h}, radius {r}");
        }
        // The sides eight pixels at a time (where the CPU can) are the one-pixel rule's.
        let mut lanes = vec![9u8; w * h];
        if super::super::slice_lanes::sides(&normal, &shadow, &mut lanes) {
            let one: Vec<u8> = normal.iter().zip(&shadow).map(|(&n, &s)| side(n, s)).collect();
            assert_eq!(lanes, one, "{w}x{h}: sides");
        }
    }
}
