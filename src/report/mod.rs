//! Reports of benchmarks: CSV, markdown tables and PNG plots (plotters, with a bundled
//! DejaVu Sans font so no system font library is needed).

pub mod plot;
pub mod table;
