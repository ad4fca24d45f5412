//! The SPH model's parameters (the `fluid` and `sph` sections, the wall slip and the
//! time-step criteria), declared beside the passes that read them and collected by
//! [`crate::params`].

use crate::param::{Choice, Fallback, Live, Param, Range, param, positive, real};

/// Rest density ρ0.
pub const FLUID_DENSITY: Param = Param {
    unit: "kg/m³",
    default: Fallback::Real(1000.0),
    range: positive(1e5),
    ..param("fluid.density", "rest density ρ0", "Rest density ρ0.")
};

/// Speed of sound c.
pub const SPEED_OF_SOUND: Param = Param {
    aliases: &["c", "speed_of_sound"],
    unit: "m/s",
    default: Fallback::Real(15.0),
    range: positive(1e4),
    live: Live::Shared,
    ..param(
        "fluid.speed_of_sound",
        "speed of sound c",
        "Numerical speed of sound of the weakly compressible fluid (the paper uses 15 m/s).",
    )
};

/// Monaghan's artificial viscosity α.
pub const ALPHA: Param = Param {
    aliases: &["alpha"],
    default: Fallback::Real(0.02),
    range: real(0.0, 1.0),
    live: Live::Shared,
    ..param(
        "fluid.alpha",
        "artificial viscosity α",
        "Monaghan's artificial viscosity α (0 = off).",
    )
};

/// Kinematic viscosity ν.
pub const VISCOSITY: Param = Param {
    aliases: &["nu", "viscosity"],
    unit: "m²/s",
    default: Fallback::Real(0.0),
    range: real(0.0, 1.0),
    live: Live::Shared,
    ..param(
        "fluid.viscosity",
        "viscosity ν",
        "Kinematic viscosity ν of the laminar (Morris) term; water is 1e-6 (0 = off).",
    )
};

/// The smoothing kernel.
pub const KERNEL: Param = Param {
    aliases: &["kernel"],
    flag: Some("kernel"),
    default: Fallback::Choice("cubic"),
    range: Range::Choice(&[
        Choice {
            name: "cubic",
            label: "cubic",
        },
        Choice {
            name: "wendland",
            label: "Wendland C2",
        },
    ]),
    live: Live::Shared,
    ..param(
        "sph.kernel",
        "kernel",
        "Smoothing kernel: the cubic B-spline or Wendland C2.",
    )
};

/// Continuity or summation density.
pub const DENSITY: Param = Param {
    aliases: &["density"],
    default: Fallback::Choice("continuity"),
    range: Range::Choice(&[
        Choice {
            name: "continuity",
            label: "continuity",
        },
        Choice {
            name: "summation",
            label: "summation",
        },
    ]),
    live: Live::Shared,
    ..param(
        "sph.density",
        "density",
        "Density by the continuity equation or by kernel summation.",
    )
};

/// The density-diffusion form.
pub const DENSITY_DIFFUSION: Param = Param {
    aliases: &["diffusion", "density_diffusion"],
    default: Fallback::Choice("fourtakas"),
    range: Range::Choice(&[
        Choice {
            name: "none",
            label: "none",
        },
        Choice {
            name: "molteni",
            label: "Molteni 2009",
        },
        Choice {
            name: "antuono",
            label: "Antuono 2010",
        },
        Choice {
            name: "fourtakas",
            label: "Fourtakas 2019",
        },
    ]),
    live: Live::Shared,
    ..param(
        "sph.density_diffusion",
        "density diffusion",
        "δ-SPH density diffusion of the continuity equation: none, Molteni & Colagrossi 2009, Antuono et al. 2010 (renormalised gradient) or Fourtakas et al. 2019 (hydrostatic part removed, walls included).",
    )
};

/// The pair scheme.
pub const SCHEME: Param = Param {
    aliases: &["scheme"],
    default: Fallback::Choice("delta_sph"),
    range: Range::Choice(&[
        Choice {
            name: "delta_sph",
            label: "δ-SPH + artificial viscosity",
        },
        Choice {
            name: "zhang2017",
            label: "Riemann (Zhang et al. 2017)",
        },
    ]),
    live: Live::Shared,
    ..param(
        "sph.scheme",
        "scheme",
        "Pair scheme: `delta_sph` (symmetric pressure gradient, Monaghan's artificial viscosity `fluid.alpha`, δ-SPH diffusion `sph.density_diffusion`) or `zhang2017` (the low-dissipation Riemann solver of Zhang, Hu & Adams 2017, η = 3, whose pressure and velocity jumps replace both; `fluid.alpha` and `sph.density_diffusion` are then unused).",
    )
};

/// Particle shifting.
pub const SHIFTING: Param = Param {
    aliases: &["shifting"],
    default: Fallback::Choice("none"),
    range: Range::Choice(&[
        Choice {
            name: "none",
            label: "none",
        },
        Choice {
            name: "lind2012",
            label: "Lind et al. 2012",
        },
    ]),
    live: Live::Shared,
    ..param(
        "sph.shifting",
        "shifting",
        "Particle shifting at the end of each step: `none` or `lind2012` (Fickian shifting down the particle concentration's gradient, δx = −A·h·|v|·dt·∇C, tangential in the free-surface layer and off for splashes, after Lind et al. 2012 and Skillen et al. 2013).",
    )
};

/// The shifting coefficient A.
pub const SHIFTING_COEFFICIENT: Param = Param {
    default: Fallback::Real(2.0),
    range: real(0.0, 10.0),
    live: Live::Shared,
    ..param(
        "sph.shifting_coefficient",
        "shifting A",
        "The coefficient A of `lind2012` shifting (Skillen et al. 2013 use 2; 1–6 is usual).",
    )
};

/// δ of the density diffusion.
pub const DELTA: Param = Param {
    aliases: &["delta"],
    default: Fallback::Real(0.1),
    range: positive(1.0),
    live: Live::Shared,
    ..param(
        "sph.delta",
        "δ",
        "δ of the density diffusion (0.1 is usual).",
    )
};

/// Grad-h terms for knn's per-particle cut-off.
pub const GRAD_H: Param = Param {
    aliases: &["grad_h"],
    default: Fallback::Flag(false),
    live: Live::Shared,
    ..param(
        "sph.grad_h",
        "grad-h terms",
        "knn: the terms the variable cut-off adds when the equations are derived from a Lagrangian (Springel & Hernquist 2002, with rcut_i the distance to the N-th neighbour): a pair force between each particle and its N-th neighbour and the matching density rate.",
    )
};

/// The wall condition of the viscous terms.
pub const SLIP: Param = Param {
    aliases: &["slip"],
    default: Fallback::Choice("no_slip"),
    range: Range::Choice(&[
        Choice {
            name: "no_slip",
            label: "no slip",
        },
        Choice {
            name: "free",
            label: "free slip",
        },
    ]),
    live: Live::Shared,
    ..param(
        "tank.slip",
        "walls",
        "Wall condition of the laminar viscosity (`fluid.viscosity`): `no_slip` (Adami's extrapolated wall velocity, the fluid's velocity vanishes at the wall face) or `free` (no tangential stress). The numerical dissipation (artificial viscosity, the Riemann jump) sees only the approach along the wall's normal either way, so with ν = 0 the two are the same flow.",
    )
};

/// CFL number.
pub const CFL: Param = Param {
    aliases: &["cfl"],
    default: Fallback::Real(0.2),
    range: positive(2.0),
    live: Live::Shared,
    ..param(
        "time.cfl",
        "CFL",
        "CFL number of the adaptive time step; 0.1–0.4 is usual.",
    )
};

/// Fixed time step.
pub const DT: Param = Param {
    unit: "s",
    default: Fallback::Derived("adaptive (CFL)"),
    range: positive(1.0),
    ..param(
        "time.dt",
        "fixed dt",
        "A fixed time step instead of the adaptive one.",
    )
};

/// The density update of a step.
pub const DENSITY_UPDATE: Param = Param {
    aliases: &["density_update"],
    default: Fallback::Choice("split"),
    range: Range::Choice(&[
        Choice {
            name: "split",
            label: "split (2nd order)",
        },
        Choice {
            name: "end",
            label: "end (1st order)",
        },
    ]),
    live: Live::Shared,
    ..param(
        "time.density_update",
        "density update",
        "How a step advances the continuity density: `split` (½dt before and ½dt after the drift, time-symmetric) or `end` (once at the end, first order).",
    )
};
