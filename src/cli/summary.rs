//! What a run reports when it ends: the JSON summary written by `--summary` (its schema is
//! documented in README.md) and the table of the five phases.

use crate::driver::{Outcome, Series};
use crate::scenario::Scenario;
use crate::solver::Solver;
use serde_json::{Map, Value, json};

/// Build the summary of a finished run.
pub fn summary(
    scenario: &Scenario,
    solver: &mut Solver,
    series: &Series,
    outcome: &Outcome,
    wall_time: f64,
    threads: usize,
) -> Value {
    let st = &solver.search.settings;
    let p = &solver.particles;
    let mut phases = Map::new();
    for (ph, t) in solver.totals.iter() {
        phases.insert(ph.name().to_string(), json!(t));
    }
    let mut ser = Map::new();
    ser.insert("time".into(), json!(series.time));
    for (name, col) in series.names.iter().zip(&series.columns) {
        ser.insert(name.clone(), json!(col));
    }
    let steps = solver.step.max(1) as f64;
    let active_mean = series
        .get("active")
        .map(|a| a.iter().sum::<f64>() / a.len().max(1) as f64)
        .unwrap_or(p.n_active as f64);
    json!({
        "scenario": scenario.name,
        "config": scenario,
        "method": st.method.name(),
        "neighbors": st.neighbors,
        "rcut": st.rcut,
        "cell_factor": st.cell_factor,
        "exact": st.exact,
        "skin": st.skin,
        "neighbor_lists": {
            "builds": solver.search.verlet.builds,
            "kept": solver.search.verlet.reuses,
            "skin_m": solver.search.skin_length(),
        },
        "kernel": solver.params.kernel.name(),
        "density_mode": solver.density_mode().name(),
        "h_iteration": (st.method == crate::neighbors::Method::KnnSmooth).then(|| {
            let t = solver.smooth_totals;
            json!({
                "iterations_per_row": t.iterations as f64 / t.rows.max(1) as f64,
                "capped_rows": t.capped,
                "unconverged_rows": t.unconverged,
            })
        }),
        "scheme": solver.params.scheme.name(),
        "shifting": solver.params.shifting.name(),
        "density_diffusion": solver.params.diffusion.name(),
        "slip": solver.params.slip.name(),
        "spacing": solver.spacing,
        "particles": {
            "fluid": p.n_fluid,
            "boundary": p.n_wall,
            "active": p.n_active,
            "retired": solver.retired,
            "escaped": solver.escaped,
            "over_top": solver.over_top,
            "leaks": solver.leaks.iter().map(|l| json!({
                "t": l.time,
                "id": l.id,
                "pos": l.pos,
                "vel": l.vel,
                "acc": l.acc,
                "pressure": l.pressure,
            })).collect::<Vec<_>>(),
        },
        "steps": solver.step,
        "sim_time": solver.time,
        "wall_time": wall_time,
        "threads": threads,
        "steps_per_second": solver.step as f64 / wall_time.max(1e-12),
        "particle_steps_per_second": active_mean * solver.step as f64 / solver.totals.total().max(1e-12),
        "phases": phases,
        "phases_per_step_ms": solver.totals.iter().map(|(ph, t)| (ph.name().to_string(), json!(1e3 * t / steps))).collect::<Map<_, _>>(),
        "memory_bytes": solver.memory_bytes(),
        "peak_rss_bytes": crate::bench::scaling::peak_rss_bytes(),
        "outcome": {
            "completed": outcome.completed,
            "interrupted": outcome.interrupted,
            "stopped_by": outcome.interrupted.then(crate::signals::name),
            "blew_up": outcome.blew_up.as_ref().map(|b| b.to_string()),
        },
        "observer_time": outcome.observer_time,
        "final": *solver.stats(),
        "series": ser,
    })
}

/// Print the five phases: total seconds, ms per step and share.
pub fn print_phase_table(solver: &Solver) {
    let steps = solver.step.max(1) as f64;
    let total = solver.totals.total().max(1e-300);
    out!(
        "{:<14} {:>10} {:>12} {:>7}",
        "phase",
        "total s",
        "ms/step",
        "share"
    );
    for (ph, t) in solver.totals.iter() {
        out!(
            "{:<14} {:>10.3} {:>12.4} {:>6.1}%",
            ph.name(),
            t,
            1e3 * t / steps,
            100.0 * t / total
        );
    }
    out!(
        "{:<14} {:>10.3} {:>12.4} {:>6.1}%",
        "total",
        total,
        1e3 * total / steps,
        100.0
    );
}
