//! VTK XML unstructured grids (`.vtu`) of quadratic tetrahedra, and `.pvd` collections, for
//! ParaView. ASCII, so files can be read and diffed; the numbers are round-trip exact.

use crate::{FaceKind, TetMesh};
use std::fmt::Write as _;
use std::io::{self, Write};
use std::path::Path;

/// VTK cell type of the 10-node tetrahedron.
pub const VTK_QUADRATIC_TETRA: u8 = 24;

/// A field on the nodes: a name and one vector (3 components) or scalar per node.
pub enum PointField<'a> {
    /// One 3-vector per node.
    Vector(&'a str, &'a [[f64; 3]]),
    /// One value per node.
    Scalar(&'a str, &'a [f64]),
    /// One symmetric tensor per node in cuffsim's Voigt order (xx, yy, zz, yz, xz, xy, tensor
    /// components), written as ParaView's 6-component symmetric tensor (XX, YY, ZZ, XY, YZ,
    /// XZ), so ParaView's eigenvalue and von Mises filters read it directly.
    Tensor(&'a str, &'a [[f64; 6]]),
}

/// Per-node footprint tag: k + 1 for nodes on footprint k, 0 elsewhere.
pub fn footprint_tags(m: &TetMesh) -> Vec<f64> {
    let mut tag = vec![0.0; m.nodes.len()];
    for f in &m.faces {
        if let FaceKind::Skin { footprint: Some(k) } = f.kind {
            for &n in &f.nodes {
                tag[n] = (k + 1) as f64;
            }
        }
    }
    tag
}

/// Write the mesh with its region tags, footprint tags and the given point fields.
pub fn write_vtu(path: &Path, m: &TetMesh, fields: &[PointField<'_>]) -> io::Result<()> {
    let mut s = String::with_capacity(64 * m.nodes.len() + 64 * m.tets.len());
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n<UnstructuredGrid>\n");
    let _ = writeln!(
        s,
        "<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">",
        m.nodes.len(),
        m.tets.len()
    );
    s.push_str(
        "<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n",
    );
    for p in &m.nodes {
        let _ = writeln!(s, "{} {} {}", p[0], p[1], p[2]);
    }
    s.push_str("</DataArray>\n</Points>\n<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
    for t in &m.tets {
        let line: Vec<String> = t.iter().map(|v| v.to_string()).collect();
        let _ = writeln!(s, "{}", line.join(" "));
    }
    s.push_str("</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
    for i in 0..m.tets.len() {
        let _ = writeln!(s, "{}", 10 * (i + 1));
    }
    s.push_str("</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n");
    for _ in &m.tets {
        let _ = writeln!(s, "{VTK_QUADRATIC_TETRA}");
    }
    s.push_str("</DataArray>\n</Cells>\n<CellData Scalars=\"region\">\n<DataArray type=\"Int32\" Name=\"region\" format=\"ascii\">\n");
    for r in &m.regions {
        let _ = writeln!(s, "{r}");
    }
    s.push_str("</DataArray>\n</CellData>\n<PointData>\n");
    let tags = footprint_tags(m);
    let mut all: Vec<&PointField<'_>> = fields.iter().collect();
    let tag_field = PointField::Scalar("footprint", &tags);
    all.push(&tag_field);
    write_point_fields(&mut s, &all);
    s.push_str("</PointData>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    let mut f = io::BufWriter::new(std::fs::File::create(path)?);
    f.write_all(s.as_bytes())?;
    f.flush()
}

/// The `<PointData>` arrays of `fields`, in order.
fn write_point_fields(s: &mut String, fields: &[&PointField<'_>]) {
    for f in fields {
        match f {
            PointField::Vector(name, v) => {
                let _ = writeln!(
                    s,
                    "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"3\" format=\"ascii\">"
                );
                for p in v.iter() {
                    let _ = writeln!(s, "{} {} {}", p[0], p[1], p[2]);
                }
            }
            PointField::Tensor(name, v) => {
                let _ = writeln!(
                    s,
                    "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"6\" \
                     ComponentName0=\"XX\" ComponentName1=\"YY\" ComponentName2=\"ZZ\" \
                     ComponentName3=\"XY\" ComponentName4=\"YZ\" ComponentName5=\"XZ\" format=\"ascii\">"
                );
                for t in v.iter() {
                    let _ = writeln!(s, "{} {} {} {} {} {}", t[0], t[1], t[2], t[5], t[3], t[4]);
                }
            }
            PointField::Scalar(name, v) => {
                let _ = writeln!(
                    s,
                    "<DataArray type=\"Float64\" Name=\"{name}\" format=\"ascii\">"
                );
                for p in v.iter() {
                    let _ = writeln!(s, "{p}");
                }
            }
        }
        s.push_str("</DataArray>\n");
    }
}

/// Write a `.pvd` collection of (time, file name) frames.
pub fn write_pvd(path: &Path, frames: &[(f64, String)]) -> io::Result<()> {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n",
    );
    for (t, file) in frames {
        let _ = writeln!(s, "<DataSet timestep=\"{t}\" part=\"0\" file=\"{file}\"/>");
    }
    s.push_str("</Collection>\n</VTKFile>\n");
    std::fs::write(path, s)
}

/// VTK cell type of the 6-node triangle.
pub const VTK_QUADRATIC_TRIANGLE: u8 = 22;

/// Write an axisymmetric (r, z) mesh as quadratic triangles in the x-z plane (x = r), with
/// point vectors given as (u_r, u_z) pairs per node, written as (u_r, 0, u_z).
pub fn write_vtu_axisym(
    path: &Path,
    m: &crate::axisym::AxisymMesh,
    fields: &[(&str, &[f64])],
) -> io::Result<()> {
    let vectors: Vec<Vec<[f64; 3]>> = fields
        .iter()
        .map(|(_, v)| v.chunks_exact(2).map(|u| [u[0], 0.0, u[1]]).collect())
        .collect();
    let fields: Vec<PointField<'_>> = fields
        .iter()
        .zip(&vectors)
        .map(|((name, _), v)| PointField::Vector(name, v))
        .collect();
    write_vtu_section(path, m, &fields)
}

/// Write an axisymmetric (r, z) mesh as quadratic triangles in the x-z plane (x = r, y the
/// hoop direction), with point fields in that frame.
pub fn write_vtu_section(
    path: &Path,
    m: &crate::axisym::AxisymMesh,
    fields: &[PointField<'_>],
) -> io::Result<()> {
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n<UnstructuredGrid>\n");
    let _ = writeln!(
        s,
        "<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">",
        m.nodes.len(),
        m.tris.len()
    );
    s.push_str(
        "<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n",
    );
    for p in &m.nodes {
        let _ = writeln!(s, "{} 0 {}", p[0], p[1]);
    }
    s.push_str("</DataArray>\n</Points>\n<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
    for t in &m.tris {
        let line: Vec<String> = t.iter().map(|v| v.to_string()).collect();
        let _ = writeln!(s, "{}", line.join(" "));
    }
    s.push_str("</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
    for i in 0..m.tris.len() {
        let _ = writeln!(s, "{}", 6 * (i + 1));
    }
    s.push_str("</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n");
    for _ in &m.tris {
        let _ = writeln!(s, "{VTK_QUADRATIC_TRIANGLE}");
    }
    s.push_str("</DataArray>\n</Cells>\n<PointData>\n");
    write_point_fields(&mut s, &fields.iter().collect::<Vec<_>>());
    s.push_str("</PointData>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    std::fs::write(path, s)
}

/// The skin of a 3D mesh as a surface of 6-node triangles, renumbered: (node coordinates,
/// triangles, the original node index of each surface node, the footprint tag of each triangle
/// (k + 1, or 0 off the footprints)).
pub type Skin = (Vec<[f64; 3]>, Vec<[usize; 6]>, Vec<usize>, Vec<f64>);

/// Extract the skin surface of a mesh.
pub fn skin_surface(m: &TetMesh) -> Skin {
    let mut local = vec![usize::MAX; m.nodes.len()];
    let (mut pts, mut tris, mut orig, mut tags) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for f in &m.faces {
        let FaceKind::Skin { footprint } = f.kind else {
            continue;
        };
        let t: [usize; 6] = std::array::from_fn(|a| {
            let n = f.nodes[a];
            if local[n] == usize::MAX {
                local[n] = pts.len();
                pts.push(m.nodes[n]);
                orig.push(n);
            }
            local[n]
        });
        tris.push(t);
        tags.push(footprint.map_or(0.0, |k| (k + 1) as f64));
    }
    (pts, tris, orig, tags)
}

/// Write a surface of 6-node triangles with one displacement vector per node and a tag per
/// triangle.
pub fn write_vtu_surface(
    path: &Path,
    pts: &[[f64; 3]],
    tris: &[[usize; 6]],
    tags: &[f64],
    displacement: &[[f64; 3]],
) -> io::Result<()> {
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n<UnstructuredGrid>\n");
    let _ = writeln!(
        s,
        "<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">",
        pts.len(),
        tris.len()
    );
    s.push_str(
        "<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n",
    );
    for p in pts {
        let _ = writeln!(s, "{} {} {}", p[0], p[1], p[2]);
    }
    s.push_str("</DataArray>\n</Points>\n<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
    for t in tris {
        let line: Vec<String> = t.iter().map(|v| v.to_string()).collect();
        let _ = writeln!(s, "{}", line.join(" "));
    }
    s.push_str("</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
    for i in 0..tris.len() {
        let _ = writeln!(s, "{}", 6 * (i + 1));
    }
    s.push_str("</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n");
    for _ in tris {
        let _ = writeln!(s, "{VTK_QUADRATIC_TRIANGLE}");
    }
    s.push_str("</DataArray>\n</Cells>\n<CellData Scalars=\"footprint\">\n<DataArray type=\"Float64\" Name=\"footprint\" format=\"ascii\">\n");
    for t in tags {
        let _ = writeln!(s, "{t}");
    }
    s.push_str("</DataArray>\n</CellData>\n<PointData Vectors=\"displacement_m\">\n");
    s.push_str("<DataArray type=\"Float64\" Name=\"displacement_m\" NumberOfComponents=\"3\" format=\"ascii\">\n");
    for u in displacement {
        let _ = writeln!(s, "{} {} {}", u[0], u[1], u[2]);
    }
    s.push_str("</DataArray>\n</PointData>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    std::fs::write(path, s)
}
