//! ParaView export (`sphlab run … --vtk DIR`): the fluid as a time series of VTU files
//! (VTK's XML unstructured grid, one vertex cell per particle) with a `.pvd` index that
//! ParaView opens as one time-dependent data set, and the wall particles once in their own
//! VTU. Per particle: velocity, density, pressure, cut-off radius, neighbour count, the
//! zero-energy indicator `z_i` (see [`crate::analysis::zero_energy`]) and the particle id.
//!
//! Frames follow the Rerun logger's cadence (`--log-every` / `--log-fps`). The index is
//! rewritten after every frame through a temporary file and a rename, so that whatever stops
//! the run, the folder holds a valid series of the frames written so far.

use crate::analysis::zero_energy;
use crate::driver::{FrameClock, Observer, Outcome};
use crate::solver::{Solver, stats::neighbor_count};
use std::path::{Path, PathBuf};
use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataArray, DataSet, ElementType, IOBuffer,
    UnstructuredGridPiece, Version, VertexNumbers, Vtk,
};

/// Writes a run's frames as a VTU series.
pub struct VtkSeries {
    dir: PathBuf,
    stem: String,
    clock: FrameClock,
    /// (time, file name) of the frames written.
    frames: Vec<(f64, String)>,
    noise: Vec<f32>,
    /// The first write error (the run goes on; the error is reported at the end).
    error: Option<String>,
}

impl VtkSeries {
    /// A series in `dir` (created if needed) named `stem`, a frame every `every` steps or
    /// `fps` per simulated second.
    pub fn create(dir: &Path, stem: &str, every: u64, fps: f64) -> Result<VtkSeries, String> {
        std::fs::create_dir_all(dir).map_err(|e| {
            format!(
                "--vtk `{}`: cannot create the folder ({e}); give a writable folder",
                dir.display()
            )
        })?;
        let probe = dir.join(format!(".{stem}.write-test"));
        std::fs::write(&probe, b"").map_err(|e| {
            format!(
                "--vtk `{}`: the folder cannot be written ({e}); give a writable folder",
                dir.display()
            )
        })?;
        let _ = std::fs::remove_file(&probe);
        Ok(VtkSeries {
            dir: dir.to_path_buf(),
            stem: stem.to_string(),
            clock: FrameClock::new(every, fps),
            frames: Vec::new(),
            noise: Vec::new(),
            error: None,
        })
    }

    /// The index file ParaView opens.
    pub fn index_path(&self) -> PathBuf {
        self.dir.join(format!("{}.pvd", self.stem))
    }

    /// Frames written so far.
    pub fn frames(&self) -> usize {
        self.frames.len()
    }

    /// The first write error, if any.
    pub fn error(&self) -> Option<&str> {
        self.error.as_deref()
    }

    fn note(&mut self, r: Result<(), String>) {
        if let Err(e) = r
            && self.error.is_none()
        {
            eprintln!("sphlab: VTK export: {e}");
            self.error = Some(e);
        }
    }

    /// Write the wall particles once.
    fn write_walls(&self, solver: &Solver) -> Result<(), String> {
        let walls = solver.particles.wall_positions();
        let piece = points_piece(walls.iter().map(|p| p.to_array()), Vec::new());
        let file = self.dir.join(format!("{}_walls.vtu", self.stem));
        export(piece, &file, "sphlab walls")
    }

    /// Write one fluid frame and the updated index.
    fn write_frame(&mut self, solver: &Solver) -> Result<(), String> {
        let p = &solver.particles;
        let n = p.n_active;
        zero_energy::pressure_noise(solver, &mut self.noise);
        let vel: Vec<f32> = p.vel[..n].iter().flat_map(|v| v.to_array()).collect();
        let nb: Vec<u32> = (0..n).map(|i| neighbor_count(&solver.search, i)).collect();
        let attrs = vec![
            vectors("velocity", vel),
            scalars("density", p.rho[..n].to_vec()),
            scalars("pressure", p.pressure[..n].to_vec()),
            scalars("cutoff", p.cutoff[..n].to_vec()),
            Attribute::DataArray(DataArray {
                name: "neighbors".into(),
                elem: ElementType::Scalars {
                    num_comp: 1,
                    lookup_table: None,
                },
                data: IOBuffer::U32(nb),
            }),
            scalars("pressure_oscillation", self.noise[..n].to_vec()),
            Attribute::DataArray(DataArray {
                name: "id".into(),
                elem: ElementType::Scalars {
                    num_comp: 1,
                    lookup_table: None,
                },
                data: IOBuffer::U32(p.id[..n].to_vec()),
            }),
        ];
        let piece = points_piece(p.pos[..n].iter().map(|v| v.to_array()), attrs);
        let name = format!("{}_{:05}.vtu", self.stem, self.frames.len());
        export(
            piece,
            &self.dir.join(&name),
            &format!("sphlab t = {:.6} s", solver.time),
        )?;
        self.frames.push((solver.time, name));
        self.write_index()
    }

    /// The `.pvd` index, replaced atomically.
    fn write_index(&self) -> Result<(), String> {
        let mut x = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
        );
        for (t, f) in &self.frames {
            x.push_str(&format!(
                "    <DataSet timestep=\"{t:.9}\" group=\"\" part=\"0\" file=\"{f}\"/>\n"
            ));
        }
        x.push_str("  </Collection>\n</VTKFile>\n");
        let path = self.index_path();
        let tmp = self.dir.join(format!(".{}.pvd.tmp", self.stem));
        std::fs::write(&tmp, x)
            .and_then(|_| std::fs::rename(&tmp, &path))
            .map_err(|e| format!("cannot write {}: {e}", path.display()))
    }
}

fn scalars(name: &str, v: Vec<f32>) -> Attribute {
    Attribute::DataArray(DataArray {
        name: name.into(),
        elem: ElementType::Scalars {
            num_comp: 1,
            lookup_table: None,
        },
        data: IOBuffer::F32(v),
    })
}

fn vectors(name: &str, v: Vec<f32>) -> Attribute {
    Attribute::DataArray(DataArray {
        name: name.into(),
        elem: ElementType::Vectors,
        data: IOBuffer::F32(v),
    })
}

/// Points as vertex cells, with point data.
fn points_piece(
    points: impl Iterator<Item = [f32; 3]>,
    point_data: Vec<Attribute>,
) -> UnstructuredGridPiece {
    let pts: Vec<f32> = points.flatten().collect();
    let n = (pts.len() / 3) as u64;
    UnstructuredGridPiece {
        points: IOBuffer::F32(pts),
        cells: Cells {
            cell_verts: VertexNumbers::XML {
                connectivity: (0..n).collect(),
                offsets: (1..=n).collect(),
            },
            types: vec![CellType::Vertex; n as usize],
        },
        data: Attributes {
            point: point_data,
            cell: Vec::new(),
        },
    }
}

/// Write a piece as a VTU file, through a temporary name and a rename (a reader never sees
/// half a file).
fn export(piece: UnstructuredGridPiece, path: &Path, title: &str) -> Result<(), String> {
    let vtk = Vtk {
        version: Version::new_xml(1, 0),
        title: title.to_string(),
        byte_order: ByteOrder::LittleEndian,
        data: DataSet::inline(piece),
        file_path: None,
    };
    let name = path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let tmp = path.with_file_name(format!(".tmp.{name}"));
    vtk.export(&tmp)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| format!("cannot write {}: {e}", path.display()))
}

impl Observer for VtkSeries {
    fn started(&mut self, solver: &mut Solver) {
        let r = self.write_walls(solver);
        self.note(r);
        let r = self.write_frame(solver);
        self.note(r);
        self.clock.wrote(solver);
    }

    fn stepped(&mut self, solver: &mut Solver, _sampled: bool) {
        if self.error.is_none() && self.clock.due(solver) {
            let r = self.write_frame(solver);
            self.note(r);
            self.clock.wrote(solver);
        }
    }

    fn finished(&mut self, solver: &mut Solver, _outcome: &Outcome) {
        if self.error.is_none() && !self.clock.written_at(solver.step) {
            let r = self.write_frame(solver);
            self.note(r);
            self.clock.wrote(solver);
        }
    }

    fn save(&mut self) -> Vec<u8> {
        bincode::serialize(&(&self.clock, &self.frames)).expect("the series' state serialises")
    }

    fn restore(
        &mut self,
        state: &[u8],
        _solver: &mut Solver,
    ) -> Result<(), crate::driver::RestoreError> {
        let (clock, frames) = bincode::deserialize(state)
            .map_err(|e| format!("the ParaView series' saved state: {e}"))?;
        self.clock = clock;
        self.frames = frames;
        // Frames written after the checkpoint leave the index; the resumed run writes them
        // again.
        Ok(self.write_index()?)
    }
}
