//! The validation matrix's coarse tier (issue 42): every row of `sphlab bench validate`
//! (`sphlab::scenario::matrix::ROWS`) on the same cases and measures, at coarse resolution and
//! short ends ([`Tier::coarse`]), so that a combination that breaks fails the default tier.
//! Each test runs one case over every row and fails naming every row that fails, with its
//! figure and tolerance; the table of every row is printed (`--nocapture`).
//!
//! The tolerances ([`COARSE`]) are the goals' where the coarse resolution allows it and
//! looser where it does not, each stated with what the good rows measure; they still catch a
//! real breakage: a 27% loss of the dam break's kinetic energy (the Riemann scheme with
//! no-slip walls, issue 42) is outside ±10% of the median, a still tank that rings or drains
//! by more than a few percent is outside the floor band, a leak is a leak.

use sphlab::bench::validate::{self, Case, Plan, Tier, Tolerances};
use sphlab::scenario::matrix::{self, Matrix, ROWS};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// The coarse tier's tolerances.
///
/// * Still tank at 2 cm (5 particles deep) over 1–1.5 s: the default row's floor pressure is
///   measured at +0.96% mean, 1.30% largest (tolerances 2% and 3%, the goals being 1% and 1.5%
///   at 1 cm);
/// * dam break at a/8 to 0.5 s: the front within 0.08 a in every row (the default row
///   0.070 a; the goal is 0.065 a at a/16), and the default walls' goal of 0.05 a left to
///   the full matrix; the largest kinetic energy within ±10% of the median (the goal); no leak;
/// * SPHERIC test 2 at 0.0732 m (two particles across the box's height): no blow-up and no
///   leak only, its figures need the full tier's resolution;
/// * the blob for 100 steps: the momentum drift below 10⁻⁵ of the largest Σ m|v| (the goal).
pub const COARSE: Tolerances = Tolerances {
    still_mean: 0.02,
    still_max: 0.03,
    front: 0.08,
    front_default_walls: f64::INFINITY,
    ke_median: 0.10,
    arrival: f64::INFINITY,
    impulse: f64::INFINITY,
    top: f64::NEG_INFINITY,
    momentum: 1e-5,
};

fn plan(case: Case) -> Plan {
    Plan {
        rows: ROWS.iter().collect(),
        cases: vec![case],
        sets: Vec::new(),
        tier: Tier::coarse(),
        scenarios: Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios"),
        store: None,
        stop: Arc::new(AtomicBool::new(false)),
    }
}

/// The rows that fail a case of the coarse tier, with why (measured at 48dd681; the full
/// tier's verdicts are in benches/results/validate.md). A row listed here that passes fails
/// the test too, so the list cannot go stale.
///
/// * still tank: no diffusion rings (+7.4%), Molteni's form drains the floor (−11%), summed
///   densities and knn_smooth (which sums them) lose the top layers' density at the free
///   surface of a 5-particle-deep tank (largest 97% and 62%), the Wendland kernel's mean sits
///   +2.2% high at 2 cm (+1.3% at 1 cm), and knn without the walls counted towards N gives the
///   wall rows too few fluid partners (+5.5%, largest 8.1%);
/// * dam break: knn with grad-h loses half the kinetic energy (−50%; front 0.20 a), knn
///   without the walls counted lets 4 particles through a wall.
pub const KNOWN_FAILURES: &[(&str, Case)] = &[
    ("knn_smooth-delta_sph-no_slip", Case::Still),
    ("knn_smooth-delta_sph-free", Case::Still),
    ("kernel-wendland", Case::Still),
    ("density-summation", Case::Still),
    ("diffusion-none", Case::Still),
    ("diffusion-molteni", Case::Still),
    ("knn-walls_out", Case::Still),
    ("knn-grad_h", Case::DamBreak),
    ("knn-walls_out", Case::DamBreak),
];

/// Run one case over every row, print the table, and fail naming every row whose verdict is
/// not the expected one ([`KNOWN_FAILURES`]).
fn every_row(case: Case) {
    let t0 = std::time::Instant::now();
    let p = plan(case);
    let runs = validate::run(&p);
    let m = Matrix {
        commit: "test".into(),
        command: format!("tests/integration/validate.rs: {}", case.name()),
        machine: String::new(),
        tier: "coarse".into(),
        rows: validate::evaluate(&runs, &COARSE),
    };
    eprintln!("{}", validate::markdown(&m, 0, &p.tier));
    eprintln!(
        "coarse {}: {} rows in {:.1} s; {}",
        case.name(),
        runs.len(),
        t0.elapsed().as_secs_f64(),
        validate::summary(&m.rows)
    );
    assert_eq!(m.rows.len(), ROWS.len(), "every row ran");
    let known = |row: &str| KNOWN_FAILURES.contains(&(row, case));
    let unexpected: Vec<String> = m
        .rows
        .iter()
        .filter(|r| !r.pass && !known(&r.row))
        .map(|r| format!("{}: {}", r.row, r.first_failure().unwrap_or_default()))
        .collect();
    let fixed: Vec<&str> = m
        .rows
        .iter()
        .filter(|r| r.pass && known(&r.row))
        .map(|r| r.row.as_str())
        .collect();
    assert!(
        unexpected.is_empty(),
        "coarse {}: {} of {} rows fail:\n{}",
        case.name(),
        unexpected.len(),
        ROWS.len(),
        unexpected.join("\n")
    );
    assert!(
        fixed.is_empty(),
        "coarse {}: rows listed in KNOWN_FAILURES now pass (take them out): {fixed:?}",
        case.name()
    );
}

#[test]
fn every_row_keeps_the_still_tank_at_rest() {
    every_row(Case::Still);
}

#[test]
fn every_row_breaks_the_dam_alike() {
    every_row(Case::DamBreak);
}

#[test]
fn every_row_runs_the_spheric_impact() {
    every_row(Case::Spheric);
}

#[test]
fn every_row_conserves_the_free_blobs_momentum() {
    every_row(Case::Blob);
}

/// The judging itself: a braked row is caught by the median check, a blow-up fails its case
/// with the reason, and the panel's line names the first failure.
#[test]
fn a_braked_row_and_a_blow_up_fail_with_their_reasons() {
    use validate::{CaseRun, Figures, RowRun};
    let dam = |ke_max: f64| CaseRun {
        case: Case::DamBreak,
        figures: Some(Figures::Dam {
            front: 0.04,
            ke_max,
            escaped: 0,
        }),
        failure: None,
        wall: 1.0,
        steps: 10,
    };
    let mut runs: Vec<RowRun> = ROWS[..5]
        .iter()
        .map(|row| RowRun {
            row,
            cases: vec![dam(0.1145)],
        })
        .collect();
    runs[2].cases[0] = dam(0.1145 * 0.73);
    runs[3].cases.push(CaseRun {
        case: Case::Still,
        figures: None,
        failure: Some("blew up at t = 0.2 s".into()),
        wall: 1.0,
        steps: 3,
    });
    let rows = validate::evaluate(&runs, &Tolerances::goals());
    let pass: Vec<bool> = rows.iter().map(|r| r.pass).collect();
    assert_eq!(pass, vec![true, true, false, false, true], "{rows:#?}");
    let braked = rows[2].first_failure().unwrap();
    assert!(braked.starts_with("dam_break (KE max"), "{braked}");
    assert!(braked.contains("-27.0%"), "{braked}");
    assert_eq!(
        rows[3].first_failure().unwrap(),
        "still (blew up at t = 0.2 s)"
    );
    let m = Matrix {
        commit: "abc1234".into(),
        rows,
        ..Matrix::default()
    };
    assert_eq!(m.verdict(&ROWS[1].settings()), "validated at abc1234");
    assert!(
        m.verdict(&ROWS[2].settings())
            .starts_with("fails: dam_break (KE max")
    );
    assert_eq!(
        m.verdict(&matrix::find("knn-exact").unwrap().settings()),
        "knn-exact: not run in the matrix at abc1234"
    );
}
