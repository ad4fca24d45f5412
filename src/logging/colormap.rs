//! Small colour maps, piecewise linear through published control points (sRGB).
//!
//! * [`coolwarm`]: Moreland's diverging "cool to warm" map (blue → light grey → red), used
//!   for density: perceptually even, and the neutral middle marks the rest density.
//! * [`viridis`]: the matplotlib default sequential map (dark purple → green → yellow),
//!   used for the cut-off radius.

/// Moreland cool-warm control points at t = 0, ¼, ½, ¾, 1.
const COOLWARM: [[u8; 3]; 5] = [
    [59, 76, 192],
    [141, 176, 254],
    [221, 221, 221],
    [244, 154, 123],
    [180, 4, 38],
];

/// Viridis control points at t = 0, ⅛, …, 1.
const VIRIDIS: [[u8; 3]; 9] = [
    [68, 1, 84],
    [71, 44, 122],
    [59, 81, 139],
    [44, 113, 142],
    [33, 144, 141],
    [39, 173, 129],
    [92, 200, 99],
    [170, 220, 50],
    [253, 231, 37],
];

fn lerp_table(table: &[[u8; 3]], t: f32) -> [u8; 3] {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.5
    };
    let x = t * (table.len() - 1) as f32;
    let k = (x.floor() as usize).min(table.len() - 2);
    let f = x - k as f32;
    let (a, b) = (table[k], table[k + 1]);
    std::array::from_fn(|c| (a[c] as f32 + f * (b[c] as f32 - a[c] as f32)).round() as u8)
}

/// `t` in `[0, 1]` (clamped; NaN → middle) on the cool-warm map.
pub fn coolwarm(t: f32) -> [u8; 3] {
    lerp_table(&COOLWARM, t)
}

/// `t` in `[0, 1]` (clamped; NaN → middle) on the viridis map.
pub fn viridis(t: f32) -> [u8; 3] {
    lerp_table(&VIRIDIS, t)
}

/// Where `v` lies in `[lo, hi]`, as a fraction (not clamped; `lo == hi` → ½).
pub fn normalize(v: f32, (lo, hi): (f32, f32)) -> f32 {
    if hi > lo { (v - lo) / (hi - lo) } else { 0.5 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_and_clamping() {
        assert_eq!(coolwarm(0.0), COOLWARM[0]);
        assert_eq!(coolwarm(1.0), COOLWARM[4]);
        assert_eq!(coolwarm(-3.0), COOLWARM[0]);
        assert_eq!(coolwarm(7.0), COOLWARM[4]);
        assert_eq!(viridis(0.5), VIRIDIS[4]);
        assert_eq!(coolwarm(f32::NAN), COOLWARM[2]);
    }
}
