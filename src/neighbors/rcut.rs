//! Constant cut-off radius (method A): j is a neighbour of i iff `r_ij < rcut`.

use super::{CellGrid, Layout, NeighborLists, Rows};
use glam::Vec3A;

/// Fill `lists` with, for each row, every other point closer than `rcut`, scanning the
/// cells within `rings` of the row's cell (27 cells when `rings == 1`). Lists are symmetric
/// between dynamic points.
pub fn fixed_radius(
    grid: &CellGrid,
    pos: &[Vec3A],
    layout: Layout,
    rows: Rows<'_>,
    rcut: f32,
    rings: usize,
    lists: &mut NeighborLists,
) {
    let r2 = rcut * rcut;
    lists.build(rows.len(), |row, out| {
        let (i, is_static) = rows.point(row);
        let x = pos[i];
        let c = grid.coords_clamped(x);
        grid.for_each_run(c, rings, |a, b| {
            let range = grid.dyn_range(a, b);
            push_within(pos, range.start, range.end, x, r2, i, out);
            if !is_static {
                let range = grid.static_range(a, b);
                let off = layout.static_offset;
                push_within(pos, off + range.start, off + range.end, x, r2, i, out);
            }
        });
    });
}

#[inline]
fn push_within(
    pos: &[Vec3A],
    start: usize,
    end: usize,
    x: Vec3A,
    r2: f32,
    skip: usize,
    out: &mut Vec<u32>,
) {
    for (k, &p) in pos[start..end].iter().enumerate() {
        let j = start + k;
        if (x - p).length_squared() < r2 && j != skip {
            out.push(j as u32);
        }
    }
}
