//! The `collecting` phase: fluid (and, when they move or the cells change, walls) binned
//! into cells by a counting sort and reordered in memory by cell.

use super::*;

impl Solver {
    /// Sort the walls into the cells (once per grid shape: walls do not move).
    pub(super) fn bin_walls(&mut self) {
        let p = &mut self.particles;
        let off = p.n_fluid;
        let perm = &mut self.scratch.perm;
        self.search.grid.sort_static(&p.pos[off..], perm);
        permute(&mut p.pos[off..], perm, &mut self.scratch.v3);
        permute(&mut p.rho[off..], perm, &mut self.scratch.f);
        permute(&mut p.pressure[off..], perm, &mut self.scratch.f);
        permute(&mut p.wall_normal, perm, &mut self.scratch.v3);
    }

    /// collecting: bin the fluid into cells and reorder it in memory by cell; particles
    /// outside the domain fall to the end and are retired.
    pub(super) fn collect(&mut self) {
        if !self.skips.static_walls {
            // The reference without the skip: walls re-sorted with the fluid every step.
            self.bin_walls();
        }
        let p = &mut self.particles;
        let n = p.n_active;
        let s = &mut self.scratch;
        let inside = if self.skips.retire {
            self.search.grid.sort_dynamic(&p.pos[..n], &mut s.perm)
        } else {
            self.search
                .grid
                .sort_dynamic_keep_outside(&p.pos[..n], &mut s.perm)
        };
        let perm = &s.perm;
        permute(&mut p.pos[..n], perm, &mut s.v3);
        permute(&mut p.vel[..n], perm, &mut s.v3);
        permute(&mut p.acc[..n], perm, &mut s.v3);
        permute(&mut p.rho[..n], perm, &mut s.f);
        permute(&mut p.drho[..n], perm, &mut s.f);
        // The last cut-offs guide knn's next selection (`knn::select_nearest`); rcut's are
        // all the same.
        if self.search.settings.method != Method::Rcut {
            permute(&mut p.cutoff[..n], perm, &mut s.f);
        }
        permute(&mut p.id[..n], perm, &mut s.u);
        if self.geometry.tracks_exits() || !self.skips.exits_only_when_needed {
            permute(&mut p.exited[..n], perm, &mut s.b);
        }
        let gone = n - inside;
        // Leaked particles were already counted as escaped; the rest left the domain.
        let leaked_now: usize = s.moves.iter().map(|c| c.leaked).sum();
        self.retired += gone.saturating_sub(leaked_now);
        s.moves.iter_mut().for_each(|c| c.leaked = 0);
        p.n_active = inside;
    }
}

/// Reorder `data` so that slot `k` receives `data[perm[k]]`.
pub(super) fn permute<T: Copy + Send + Sync>(data: &mut [T], perm: &[u32], scratch: &mut Vec<T>) {
    debug_assert_eq!(data.len(), perm.len());
    scratch.clear();
    // Blocks of 4096 at least: smaller tasks cost more to hand out than they save.
    scratch.par_extend(
        perm.par_iter()
            .with_min_len(4096)
            .map(|&k| data[k as usize]),
    );
    // The copy back in parallel too: it moves as many bytes as the gather.
    data.par_chunks_mut(1 << 14)
        .zip(scratch.par_chunks(1 << 14))
        .for_each(|(d, s)| d.copy_from_slice(s));
}
