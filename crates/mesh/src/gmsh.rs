//! Import of a user's tetrahedral mesh from Gmsh (MSH 4.1, ASCII): 10-node tetrahedra whose
//! physical volume groups name the tissue regions, and 6-node triangles whose physical surface
//! groups name the bone (`bone`), the bladder footprints (`bladder_1` ... `bladder_n`), the
//! ends (`bottom_end`, `top_end`) and, optionally, the rest of the skin (`skin`). Boundary faces
//! in no group are free skin.
//!
//! Why not the `mshio` crate: it drops `$PhysicalNames` (the region and footprint names are
//! the point of the import) and discards node tags when they are dense, so the node order
//! across blocks cannot be checked. MSH 4.1 ASCII is a short, documented format
//! (gmsh.info, "MSH file format"); the reader below follows it section by section.

use crate::{BoundaryFace, FaceKind, MeshError, TetMesh};
use serde::Serialize;
use std::collections::HashMap;
use std::path::Path;

/// Gmsh's 10-node tetrahedron orders its last two mid-side nodes (2,3), (1,3); cuffsim (VTK)
/// orders them (1,3), (2,3): `GMSH_TO_TET10[i]` is the Gmsh position of cuffsim's node i.
const GMSH_TO_TET10: [usize; 10] = [0, 1, 2, 3, 4, 5, 6, 7, 9, 8];
const TYPE_TRI6: u32 = 9;
const TYPE_TET10: u32 = 11;
const TYPE_TET4: u32 = 4;
const TYPE_TRI3: u32 = 2;

/// A mesh imported from Gmsh, with its region names.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportedMesh {
    /// File name it came from.
    pub source: String,
    /// The mesh; `regions[e]` indexes `region_names`.
    pub mesh: TetMesh,
    /// Names of the tissue regions (physical volume groups), in region order.
    pub region_names: Vec<String>,
}

impl Serialize for ImportedMesh {
    /// Source, sizes and region names (the mesh itself belongs in `tissue.vtu`).
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for p in &self.mesh.nodes {
            for c in p {
                for b in c.to_bits().to_le_bytes() {
                    h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
                }
            }
        }
        let mut st = s.serialize_struct("ImportedMesh", 6)?;
        st.serialize_field("source", &self.source)?;
        st.serialize_field("nodes", &self.mesh.nodes.len())?;
        st.serialize_field("elements", &self.mesh.tets.len())?;
        st.serialize_field("footprints", &self.mesh.footprints)?;
        st.serialize_field("region_names", &self.region_names)?;
        st.serialize_field("node_checksum", &format!("{h:016x}"))?;
        st.end()
    }
}

struct Sections<'a> {
    text: &'a str,
    path: &'a Path,
}

impl<'a> Sections<'a> {
    /// The body of `$name ... $Endname`, and the line it starts on.
    fn body(&self, name: &str) -> Result<Option<(&'a str, usize)>, MeshError> {
        let start = format!("${name}");
        let end = format!("$End{name}");
        let Some(i) = self.text.lines().position(|l| l.trim() == start) else {
            return Ok(None);
        };
        let offset: usize = self
            .text
            .lines()
            .take(i + 1)
            .map(|l| l.len() + 1)
            .sum::<usize>()
            .min(self.text.len());
        let rest = &self.text[offset..];
        let Some(j) = rest.find(&end) else {
            return Err(self.err(i + 1, format!("section ${name} has no {end}")));
        };
        Ok(Some((&rest[..j], i + 2)))
    }

    fn err(&self, line: usize, what: String) -> MeshError {
        MeshError::Geometry(format!("Gmsh mesh {}:{line}: {what}", self.path.display()))
    }
}

/// Whitespace-separated numbers of a section, with the line each came from.
struct Tokens<'a> {
    items: Vec<(&'a str, usize)>,
    next: usize,
    sections: &'a Sections<'a>,
    section: &'static str,
}

impl<'a> Tokens<'a> {
    fn new(
        body: &'a str,
        first_line: usize,
        sections: &'a Sections<'a>,
        section: &'static str,
    ) -> Self {
        let items = body
            .lines()
            .enumerate()
            .flat_map(|(k, l)| l.split_whitespace().map(move |t| (t, first_line + k)))
            .collect();
        Tokens {
            items,
            next: 0,
            sections,
            section,
        }
    }

    fn line(&self) -> usize {
        self.items
            .get(self.next.saturating_sub(1))
            .map_or(0, |t| t.1)
    }

    fn take<T: std::str::FromStr>(&mut self, what: &str) -> Result<T, MeshError> {
        let Some(&(t, line)) = self.items.get(self.next) else {
            return Err(self.sections.err(
                self.line(),
                format!("${} ends early (expected {what})", self.section),
            ));
        };
        self.next += 1;
        t.parse().map_err(|_| {
            self.sections.err(
                line,
                format!("expected {what} in ${}, found `{t}`", self.section),
            )
        })
    }
}

/// Group names by (dimension, physical tag).
type Names = HashMap<(u32, i64), String>;
/// Physical tags by (dimension, entity tag).
type Physical = HashMap<(u32, i64), Vec<i64>>;
/// Tetrahedra's and triangles' node tags, each with its entity tag.
type Elements = (Vec<([u64; 10], i64)>, Vec<([u64; 3], i64)>);

/// `$MeshFormat`: version 4.1, ASCII.
fn check_format(s: &Sections) -> Result<(), MeshError> {
    let Some((fmt, line)) = s.body("MeshFormat")? else {
        return Err(s.err(1, "no $MeshFormat section: not a Gmsh mesh".into()));
    };
    let mut t = Tokens::new(fmt, line, s, "MeshFormat");
    let version: String = t.take("the version")?;
    let file_type: u32 = t.take("the file type")?;
    if version != "4.1" {
        return Err(s.err(
            line,
            format!("MSH version {version}: cuffsim reads 4.1 (set Mesh.MshFileVersion = 4.1)"),
        ));
    }
    if file_type != 0 {
        return Err(s.err(
            line,
            "binary MSH: save it as ASCII (Mesh.Binary = 0)".into(),
        ));
    }
    Ok(())
}

/// `$PhysicalNames`: (dim, tag) -> name.
fn physical_names(s: &Sections) -> Result<Names, MeshError> {
    let mut names: Names = HashMap::new();
    if let Some((body, line)) = s.body("PhysicalNames")? {
        for (k, l) in body.lines().enumerate().skip(1) {
            let l = l.trim();
            if l.is_empty() {
                continue;
            }
            let mut it = l.splitn(3, char::is_whitespace);
            let dim = it.next().and_then(|x| x.parse::<u32>().ok());
            let tag = it.next().and_then(|x| x.parse::<i64>().ok());
            let name = it.next().map(|x| x.trim().trim_matches('"').to_string());
            match (dim, tag, name) {
                (Some(d), Some(t), Some(n)) => {
                    names.insert((d, t), n);
                }
                _ => {
                    return Err(s.err(
                        line + k,
                        format!("expected `dim tag \"name\"` in $PhysicalNames, found `{l}`"),
                    ));
                }
            }
        }
    }
    Ok(names)
}

/// `$Entities`: (dim, entity tag) -> physical tags.
fn entities(s: &Sections) -> Result<Physical, MeshError> {
    let Some((body, line)) = s.body("Entities")? else {
        return Err(s.err(
            1,
            "no $Entities section: physical groups cannot be read".into(),
        ));
    };
    let mut t = Tokens::new(body, line, s, "Entities");
    let counts: [usize; 4] = [
        t.take("the number of points")?,
        t.take("the number of curves")?,
        t.take("the number of surfaces")?,
        t.take("the number of volumes")?,
    ];
    let mut physical: Physical = HashMap::new();
    for (dim, &n) in counts.iter().enumerate() {
        for _ in 0..n {
            let tag: i64 = t.take("an entity tag")?;
            let coords = if dim == 0 { 3 } else { 6 };
            for _ in 0..coords {
                t.take::<f64>("a coordinate")?;
            }
            let np: usize = t.take("the number of physical tags")?;
            let tags = (0..np)
                .map(|_| t.take::<i64>("a physical tag"))
                .collect::<Result<Vec<_>, _>>()?;
            if dim > 0 {
                let nb: usize = t.take("the number of bounding entities")?;
                for _ in 0..nb {
                    t.take::<i64>("a bounding entity")?;
                }
            }
            physical.insert((dim as u32, tag), tags);
        }
    }
    Ok(physical)
}

/// `$Nodes`: tag -> position, m.
fn node_positions(s: &Sections, unit_m: f64) -> Result<HashMap<u64, [f64; 3]>, MeshError> {
    let Some((body, line)) = s.body("Nodes")? else {
        return Err(s.err(1, "no $Nodes section".into()));
    };
    let mut t = Tokens::new(body, line, s, "Nodes");
    let blocks: usize = t.take("the number of node blocks")?;
    let total: usize = t.take("the number of nodes")?;
    t.take::<u64>("the smallest node tag")?;
    t.take::<u64>("the largest node tag")?;
    let mut position: HashMap<u64, [f64; 3]> = HashMap::with_capacity(total);
    for _ in 0..blocks {
        t.take::<u32>("the block's entity dimension")?;
        t.take::<i64>("the block's entity tag")?;
        let parametric: u32 = t.take("the parametric flag")?;
        let n: usize = t.take("the number of nodes in the block")?;
        let tags = (0..n)
            .map(|_| t.take::<u64>("a node tag"))
            .collect::<Result<Vec<_>, _>>()?;
        for tag in tags {
            let p = [
                t.take::<f64>("x")? * unit_m,
                t.take::<f64>("y")? * unit_m,
                t.take::<f64>("z")? * unit_m,
            ];
            if parametric == 1 {
                return Err(s.err(
                    t.line(),
                    "parametric node coordinates are not supported: save without them (Mesh.SaveParametric = 0)".into(),
                ));
            }
            position.insert(tag, p);
        }
    }
    Ok(position)
}

/// `$Elements`: tetrahedra with their volume entity, triangles with their surface entity.
fn elements(s: &Sections) -> Result<Elements, MeshError> {
    let Some((body, line)) = s.body("Elements")? else {
        return Err(s.err(1, "no $Elements section".into()));
    };
    let mut t = Tokens::new(body, line, s, "Elements");
    let blocks: usize = t.take("the number of element blocks")?;
    for _ in 0..3 {
        t.take::<u64>("the element counts")?;
    }
    let mut tets: Vec<([u64; 10], i64)> = Vec::new();
    let mut tris: Vec<([u64; 3], i64)> = Vec::new();
    for _ in 0..blocks {
        let dim: u32 = t.take("the block's entity dimension")?;
        let entity: i64 = t.take("the block's entity tag")?;
        let ty: u32 = t.take("the element type")?;
        let n: usize = t.take("the number of elements in the block")?;
        let per = match ty {
            TYPE_TET10 => 10,
            TYPE_TRI6 => 6,
            1 => 2,
            8 => 3,
            15 => 1,
            TYPE_TET4 | TYPE_TRI3 => {
                return Err(s.err(
                    t.line(),
                    "first-order elements: cuffsim needs 10-node tetrahedra (set Mesh.ElementOrder = 2)".into(),
                ));
            }
            other => {
                return Err(s.err(
                    t.line(),
                    format!("element type {other} is not supported (10-node tetrahedra and 6-node triangles are)"),
                ));
            }
        };
        for _ in 0..n {
            t.take::<u64>("an element tag")?;
            let nodes = (0..per)
                .map(|_| t.take::<u64>("a node tag"))
                .collect::<Result<Vec<_>, _>>()?;
            match (ty, dim) {
                (TYPE_TET10, 3) => {
                    tets.push((std::array::from_fn(|i| nodes[GMSH_TO_TET10[i]]), entity));
                }
                (TYPE_TRI6, 2) => tris.push(([nodes[0], nodes[1], nodes[2]], entity)),
                _ => {}
            }
        }
    }
    if tets.is_empty() {
        return Err(s.err(1, "no 10-node tetrahedra in the mesh".into()));
    }
    Ok((tets, tris))
}

/// Read a Gmsh MSH 4.1 ASCII mesh of 10-node tetrahedra; coordinates times `unit_m`.
pub fn read_gmsh(path: &Path, unit_m: f64) -> Result<ImportedMesh, MeshError> {
    let text = std::fs::read(path).map_err(|e| {
        MeshError::Geometry(format!("Gmsh mesh {}: cannot read: {e}", path.display()))
    })?;
    let text = String::from_utf8(text).map_err(|_| {
        MeshError::Geometry(format!(
            "Gmsh mesh {}: not an ASCII file: save it with Mesh.Binary = 0 (File > Export, ASCII)",
            path.display()
        ))
    })?;
    let s = Sections { text: &text, path };
    check_format(&s)?;
    let names = physical_names(&s)?;
    let physical = entities(&s)?;
    let position = node_positions(&s, unit_m)?;
    let (tets, tris) = elements(&s)?;
    build(path, &names, &physical, &position, &tets, &tris)
}

/// An error about the mesh file `path`.
fn bad(path: &Path, what: String) -> MeshError {
    MeshError::Geometry(format!("Gmsh mesh {}: {what}", path.display()))
}

/// The file's physical groups, looked up by entity.
struct Groups<'a> {
    path: &'a Path,
    names: &'a Names,
    physical: &'a Physical,
}

impl Groups<'_> {
    /// The group name of an entity, from its one physical group of that dimension.
    fn group_of(&self, dim: u32, entity: i64) -> Result<Option<String>, MeshError> {
        let tags = self
            .physical
            .get(&(dim, entity))
            .cloned()
            .unwrap_or_default();
        match tags.as_slice() {
            [] => Ok(None),
            [t] => Ok(Some(
                self.names
                    .get(&(dim, *t))
                    .cloned()
                    .unwrap_or_else(|| format!("group {t}")),
            )),
            more => Err(bad(
                self.path,
                format!(
                    "entity {entity} (dimension {dim}) is in {} physical groups: give each one group",
                    more.len()
                ),
            )),
        }
    }

    /// Each tetrahedron's region, the physical volume groups numbered in order of their first
    /// element, and the regions' names.
    fn regions(&self, tets: &[([u64; 10], i64)]) -> Result<(Vec<u32>, Vec<String>), MeshError> {
        let mut region_names: Vec<String> = Vec::new();
        let mut regions = Vec::with_capacity(tets.len());
        let mut region_of_entity: HashMap<i64, u32> = HashMap::new();
        for (_, entity) in tets {
            let r = match region_of_entity.get(entity) {
                Some(r) => *r,
                None => {
                    let name = self.group_of(3, *entity)?.ok_or_else(|| {
                        bad(self.path, format!(
                            "volume {entity} is in no physical group: name every tissue region (Physical Volume(\"muscle\") = ...)"
                        ))
                    })?;
                    let r = match region_names.iter().position(|n| *n == name) {
                        Some(r) => r,
                        None => {
                            region_names.push(name);
                            region_names.len() - 1
                        }
                    } as u32;
                    region_of_entity.insert(*entity, r);
                    r
                }
            };
            regions.push(r);
        }
        Ok((regions, region_names))
    }

    /// The kind of face each labelled triangle is, by its sorted corner indices, and the
    /// number of footprints (the largest `bladder_k`).
    fn face_labels(
        &self,
        tris: &[([u64; 3], i64)],
        index: &HashMap<u64, usize>,
    ) -> Result<(HashMap<[usize; 3], FaceKind>, usize), MeshError> {
        let mut label: HashMap<[usize; 3], FaceKind> = HashMap::new();
        let mut footprints = 0usize;
        for (t, entity) in tris {
            let Some(name) = self.group_of(2, *entity)? else {
                continue;
            };
            let kind = match name.as_str() {
                "bone" => FaceKind::Bone,
                "bottom_end" => FaceKind::EndBottom,
                "top_end" => FaceKind::EndTop,
                "skin" => FaceKind::Skin { footprint: None },
                other => match other
                    .strip_prefix("bladder_")
                    .and_then(|k| k.parse::<usize>().ok())
                {
                    Some(k) if k >= 1 => {
                        footprints = footprints.max(k);
                        FaceKind::Skin {
                            footprint: Some(k - 1),
                        }
                    }
                    _ => {
                        return Err(bad(
                            self.path,
                            format!(
                                "surface group `{other}` is not one cuffsim knows: use bone, skin, bottom_end, top_end or bladder_1 ... bladder_n"
                            ),
                        ));
                    }
                },
            };
            let mut key = [0usize; 3];
            for i in 0..3 {
                key[i] = *index.get(&t[i]).ok_or_else(|| {
                    bad(
                        self.path,
                        format!(
                            "surface group `{name}` has a triangle on node {}, which no tetrahedron uses",
                            t[i]
                        ),
                    )
                })?;
            }
            key.sort_unstable();
            label.insert(key, kind);
        }
        Ok((label, footprints))
    }
}

/// The nodes in cuffsim's numbering, corners first (the mixed form's pressure lives on them),
/// then mid-side nodes; the elements over them; the node tags' indices; and the corner count.
#[allow(clippy::type_complexity)]
fn numbered_nodes(
    path: &Path,
    position: &HashMap<u64, [f64; 3]>,
    tets: &[([u64; 10], i64)],
) -> Result<(Vec<[f64; 3]>, Vec<[usize; 10]>, HashMap<u64, usize>, usize), MeshError> {
    let mut index: HashMap<u64, usize> = HashMap::new();
    let mut nodes: Vec<[f64; 3]> = Vec::new();
    let mut node = |tag: u64, nodes: &mut Vec<[f64; 3]>| -> Result<usize, MeshError> {
        if let Some(&i) = index.get(&tag) {
            return Ok(i);
        }
        let p = *position.get(&tag).ok_or_else(|| {
            bad(
                path,
                format!("an element uses node {tag}, which $Nodes does not list"),
            )
        })?;
        nodes.push(p);
        index.insert(tag, nodes.len() - 1);
        Ok(nodes.len() - 1)
    };
    for (t, _) in tets {
        for &tag in &t[..4] {
            node(tag, &mut nodes)?;
        }
    }
    let vertices = nodes.len();
    let mut elems = Vec::with_capacity(tets.len());
    for (t, _) in tets {
        let mut e = [0usize; 10];
        for i in 0..10 {
            e[i] = node(t[i], &mut nodes)?;
            if i >= 4 && e[i] < vertices {
                return Err(bad(
                    path,
                    format!(
                        "node {} is a corner of one tetrahedron and a mid-side node of another",
                        t[i]
                    ),
                ));
            }
        }
        elems.push(e);
    }
    Ok((nodes, elems, index, vertices))
}

/// The mesh from the file's sections: regions by volume group, nodes renumbered, boundary
/// faces labelled by surface group, and the mesh's quality checked.
fn build(
    path: &Path,
    names: &Names,
    physical: &Physical,
    position: &HashMap<u64, [f64; 3]>,
    tets: &[([u64; 10], i64)],
    tris: &[([u64; 3], i64)],
) -> Result<ImportedMesh, MeshError> {
    let groups = Groups {
        path,
        names,
        physical,
    };
    let (regions, region_names) = groups.regions(tets)?;
    let (nodes, elems, index, vertices) = numbered_nodes(path, position, tets)?;
    // Boundary faces (faces of one element only), outward, labelled by their surface group.
    let (label, footprints) = groups.face_labels(tris, &index)?;
    let boundary = crate::boundary::boundary_faces(&elems);
    let mut faces = Vec::with_capacity(boundary.len());
    let mut used = vec![false; footprints];
    for nodes6 in boundary {
        let mut key = [nodes6[0], nodes6[1], nodes6[2]];
        key.sort_unstable();
        let kind = label
            .get(&key)
            .copied()
            .unwrap_or(FaceKind::Skin { footprint: None });
        if let FaceKind::Skin { footprint: Some(j) } = kind {
            used[j] = true;
        }
        faces.push(BoundaryFace {
            nodes: nodes6,
            kind,
        });
    }
    if let Some(j) = used.iter().position(|u| !u) {
        return Err(bad(
            path,
            format!(
                "bladder_{} has no face on the boundary of the mesh (the groups go up to bladder_{footprints})",
                j + 1
            ),
        ));
    }
    let mesh = TetMesh {
        nodes,
        tets: elems,
        regions,
        faces,
        footprints,
        vertices,
    };
    crate::quality::check(&mesh).map_err(|e| bad(path, e.to_string()))?;
    Ok(ImportedMesh {
        source: path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        ),
        mesh,
        region_names,
    })
}

/// Area of each footprint of a mesh on its curved (6-node) faces, m^2.
pub fn footprint_areas_m2(m: &TetMesh) -> Vec<f64> {
    let mut a = vec![0.0; m.footprints];
    for f in &m.faces {
        if let FaceKind::Skin { footprint: Some(j) } = f.kind {
            let x: [[f64; 3]; 6] = std::array::from_fn(|i| m.nodes[f.nodes[i]]);
            a[j] += crate::p2::tri6_area(&x);
        }
    }
    a
}
