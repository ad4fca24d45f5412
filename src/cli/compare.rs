//! `sphlab compare`: two solvers from the identical initial state, in lockstep, logged into
//! one recording under two names (the paper's side-by-side figures in one window).

use super::setup::{check_memory, check_solver};
use super::summary::print_phase_table;
use super::{CompareArgs, summary};
use crate::driver::{self, Control, Lane, Series};
use crate::exit::{Error, Outcome, bad_input};
use crate::logging::{self, RerunLogger};
use crate::scenario::{self, Scenario};
use crate::signals;
use crate::solver::Solver;
use std::time::Instant;

/// Split `a=1,b=[0,1],c=x` at the commas outside brackets.
fn split_pairs(s: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut depth = 0;
    let mut cur = String::new();
    for ch in s.chars() {
        match ch {
            '[' | '{' => depth += 1,
            ']' | '}' => depth -= 1,
            ',' if depth == 0 => {
                out.push(std::mem::take(&mut cur));
                continue;
            }
            _ => {}
        }
        cur.push(ch);
    }
    if !cur.trim().is_empty() {
        out.push(cur);
    }
    out
}

/// A run's name and its scenario overrides, from a `--a`/`--b` value.
pub fn lane_settings(spec: &str, flag: &str) -> Result<(Option<String>, Vec<String>), String> {
    let mut name = None;
    let mut sets = Vec::new();
    for pair in split_pairs(spec) {
        let (k, v) = pair.split_once('=').ok_or_else(|| {
            format!("{flag} `{pair}`: expected KEY=VALUE, e.g. {flag} method=knn,cell_factor=1.26")
        })?;
        let (k, v) = (k.trim(), v.trim());
        let key = match k {
            "name" => {
                if v.is_empty() || v.contains('/') {
                    return Err(format!(
                        "{flag} name=`{v}`: a name must be non-empty and contain no '/'"
                    ));
                }
                name = Some(v.to_string());
                continue;
            }
            _ => k,
        };
        // A registry alias (`c`, `cfl`, `diffusion`, …) or any scenario key.
        sets.push(crate::params::resolve_alias(&format!("{key}={v}")));
    }
    Ok((name, sets))
}

fn load(args: &CompareArgs, spec: &str, flag: &str) -> Result<(String, Scenario), Error> {
    let (name, sets) = lane_settings(spec, flag).map_err(bad_input)?;
    let mut o = args.solver.overrides();
    o.extend(sets);
    let s =
        scenario::load(&args.solver.scenario, &o).map_err(|e| bad_input(format!("{flag}: {e}")))?;
    check_memory(&s)?;
    let name = name.unwrap_or_else(|| s.neighbors.method.name().to_string());
    Ok((name, s))
}

/// Largest relative difference between two kinetic-energy series, sampled on A's times
/// (B interpolated), relative to A's maximum.
pub fn max_relative_difference(ta: &[f64], a: &[f64], tb: &[f64], b: &[f64]) -> f64 {
    let scale = a.iter().cloned().fold(0.0, f64::max).max(1e-300);
    let mut worst: f64 = 0.0;
    for (&t, &va) in ta.iter().zip(a) {
        let k = tb.partition_point(|&x| x < t);
        if k == 0 || k >= tb.len() {
            continue;
        }
        let w = (t - tb[k - 1]) / (tb[k] - tb[k - 1]).max(1e-300);
        let vb = b[k - 1] + w * (b[k] - b[k - 1]);
        worst = worst.max((va - vb).abs() / scale);
    }
    worst
}

/// `sphlab compare`.
pub fn compare(args: CompareArgs) -> Outcome {
    if crate::scenario::gas::is_gas_file(&args.solver.scenario) {
        return super::gas::compare(&args, &args.solver.scenario);
    }
    let (name_a, sa) = load(&args, &args.a, "--a")?;
    let (mut name_b, sb) = load(&args, &args.b, "--b")?;
    if name_b == name_a {
        name_b = format!("{name_b}_b");
    }
    let (end, pool, log_opts) = args.control.prepare_with_log(&sa, &args.log)?;
    let threads = pool.current_num_threads();
    pool.install(|| {
        let mut a = Solver::new(sa.setup());
        let mut b = Solver::new(sb.setup());
        for (s, sol) in [(&sa, &a), (&sb, &b)] {
            check_solver(s, sol)?;
        }
        let rec = match args.log.open(&format!("{}-{name_a}-vs-{name_b}", sa.name)) {
            Ok(r) => r,
            Err(e) => return Err(bad_input(e)),
        };
        if let Some(r) = &rec
            && let Err(e) = logging::send_blueprint(r, &logging::blueprint_compare(&name_a, &name_b)) {
                eprintln!("warning: {e}");
            }
        let mut la = rec.clone().map(|r| RerunLogger::new(r, name_a.clone(), log_opts));
        let mut lb = rec.clone().map(|r| RerunLogger::new(r, name_b.clone(), log_opts));
        drop(rec);
        eprintln!(
            "sphlab compare: {} — {name_a} ({}) vs {name_b} ({}), {} fluid particles, {threads} thread(s)",
            sa.name,
            a.search.settings.method.name(),
            b.search.settings.method.name(),
            a.particles.n_fluid
        );
        let ctl = Control {
            end,
            sample_interval: sa.output.sample_interval,
            stop: signals::stop_flag(),
        };
        let mut series_a = Series::for_solver(&a);
        let mut series_b = Series::for_solver(&b);
        let start = Instant::now();
        let outcomes = {
            let mut lanes = [
                Lane {
                    solver: &mut a,
                    series: Some(&mut series_a),
                    observers: la.iter_mut().map(|l| l as &mut dyn driver::Observer).collect(),
                },
                Lane {
                    solver: &mut b,
                    series: Some(&mut series_b),
                    observers: lb.iter_mut().map(|l| l as &mut dyn driver::Observer).collect(),
                },
            ];
            driver::run_lockstep(&mut lanes, &ctl)
        };
        let wall = start.elapsed().as_secs_f64();
        drop(la);
        drop(lb);
        let ke = |s: &Series| s.get("kinetic_energy").unwrap_or(&[]).to_vec();
        let diff = max_relative_difference(&series_a.time, &ke(&series_a), &series_b.time, &ke(&series_b));
        let ta = a.totals.total() / a.step.max(1) as f64;
        let tb = b.totals.total() / b.step.max(1) as f64;
        if let Some(path) = &args.control.summary {
            let json = serde_json::json!({
                "a": summary::summary(&sa, &mut a, &series_a, &outcomes[0], wall, threads),
                "b": summary::summary(&sb, &mut b, &series_b, &outcomes[1], wall, threads),
                "names": [&name_a, &name_b],
                "kinetic_energy_max_rel_diff": diff,
                "step_time_ratio_b_over_a": tb / ta.max(1e-300),
            });
            if let Err(e) = std::fs::write(path, serde_json::to_string_pretty(&json).expect("serialises")) {
                return Err(Error::Failed(format!(
                    "cannot write the summary `{}`: {e}",
                    path.display()
                )));
            }
        }
        for (name, sol) in [(&name_a, &a), (&name_b, &b)] {
            out!("== {name}: {} steps, t = {:.4} s", sol.step, sol.time);
            print_phase_table(sol);
        }
        out!(
            "time per step: {name_b}/{name_a} = {:.2}; kinetic energy max relative difference: {:.2}%",
            tb / ta.max(1e-300),
            100.0 * diff
        );
        if let Some(b) = outcomes.iter().find_map(|o| o.blew_up.as_ref()) {
            return Err(Error::BlewUp(b.to_string()));
        }
        if outcomes.iter().any(|o| o.interrupted) {
            err!("interrupted by {}; the recording and the summary are complete up to that step", signals::name());
            return Err(Error::Interrupted(signals::exit_code()));
        }
        Ok(())
    })
}
