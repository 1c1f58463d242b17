//! VTK files for ParaView: particle snapshots as XML `UnstructuredGrid`s (`.vtu`) of vertex
//! cells, and `.pvd` collections that put a series of them on a time axis.
//!
//! Values are stored as base64-encoded `Float64` arrays (no compression), so they read back
//! bit-exact; NaN and infinities are stored like any other value.

use std::collections::HashSet;
use std::path::Path;

use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataArray, DataSet, ElementType, IOBuffer,
    Piece, UnstructuredGridPiece, Version, VertexNumbers, Vtk,
};

use crate::error::{check_len, Error, Result};

/// A point-data field of a VTK snapshot: a name, its number of components (1 scalar, 2 or 3
/// vector), and N*components values (row-major).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VtkField<'a> {
    /// The array's name as ParaView shows it (non-empty, unique within a snapshot).
    pub name: &'a str,
    /// Components per particle: 1 (a scalar), 2 or 3 (a vector; 2 is padded to 3 on writing).
    pub components: usize,
    /// N * components values, particle by particle.
    pub values: &'a [f64],
}

/// A `.vtu` file read back by [`read_vtu`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VtuData {
    /// Point positions, N x 3 row-major (lower-dimensional positions come back zero-padded).
    pub points: Vec<f64>,
    /// The point-data arrays in file order: (name, components, N * components values).
    /// Two-component vectors come back as three components with a zero third.
    pub fields: Vec<(String, usize, Vec<f64>)>,
}

impl VtuData {
    /// The number of points.
    pub fn len(&self) -> usize {
        self.points.len() / 3
    }

    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// A field by name: (components, values).
    pub fn field(&self, name: &str) -> Option<(usize, &[f64])> {
        self.fields
            .iter()
            .find(|(n, _, _)| n == name)
            .map(|(_, c, v)| (*c, v.as_slice()))
    }
}

/// Pads rows of `width` values to rows of 3 with zeros.
fn pad_to_3(values: &[f64], width: usize) -> Vec<f64> {
    if width == 3 {
        return values.to_vec();
    }
    let mut out = Vec::with_capacity(values.len() / width * 3);
    for row in values.chunks_exact(width) {
        out.extend_from_slice(row);
        out.extend(std::iter::repeat_n(0.0, 3 - width));
    }
    out
}

/// Writes particles as an UnstructuredGrid of vertex cells to `path` (.vtu, XML).
///
/// `positions` is flat N x `dim` (`dim` in 1..=3), padded with zeros to 3D as VTK wants. Each
/// field needs N * `components` values with `components` in 1..=3; vector fields of 2
/// components are padded to 3 so ParaView shows them as vectors. The first scalar and the first
/// vector field are marked as the active ones. ParaView chooses its reader by the extension, so
/// `path` should end in `.vtu`.
pub fn write_vtu(
    path: &Path,
    dim: usize,
    positions: &[f64],
    fields: &[VtkField<'_>],
) -> Result<()> {
    if !(1..=3).contains(&dim) {
        return Err(Error::invalid(
            "VTK dimension",
            format!("{dim} (expected 1, 2 or 3)"),
        ));
    }
    if !positions.len().is_multiple_of(dim) {
        return Err(Error::invalid(
            "VTK positions",
            format!(
                "{} values is not a whole number of {dim}-dimensional points",
                positions.len()
            ),
        ));
    }
    let n = positions.len() / dim;
    // vtkio writes NumberOfPoints / NumberOfCells as u32 (and panics beyond).
    if u32::try_from(n).is_err() {
        return Err(Error::invalid(
            "VTK positions",
            format!("{n} points is more than a .vtu piece holds (2^32 - 1)"),
        ));
    }
    let mut names = HashSet::new();
    for f in fields {
        if f.name.is_empty() {
            return Err(Error::invalid("VTK field name", "empty"));
        }
        if !names.insert(f.name) {
            return Err(Error::invalid(
                "VTK field name",
                format!("'{}' appears twice", f.name),
            ));
        }
        if !(1..=3).contains(&f.components) {
            return Err(Error::invalid(
                "VTK field components",
                format!(
                    "field '{}' has {} (expected 1, 2 or 3)",
                    f.name, f.components
                ),
            ));
        }
        check_len("VTK field values", n * f.components, f.values.len())?;
    }

    let point_data = fields
        .iter()
        .map(|f| {
            let (elem, values) = if f.components == 1 {
                let elem = ElementType::Scalars {
                    num_comp: 1,
                    lookup_table: None,
                };
                (elem, f.values.to_vec())
            } else {
                (ElementType::Vectors, pad_to_3(f.values, f.components))
            };
            Attribute::DataArray(DataArray {
                name: f.name.to_string(),
                elem,
                data: IOBuffer::F64(values),
            })
        })
        .collect();
    let vertices: Vec<u64> = (0..n as u64).collect();
    let piece = UnstructuredGridPiece {
        points: IOBuffer::F64(pad_to_3(positions, dim)),
        cells: Cells {
            cell_verts: VertexNumbers::XML {
                connectivity: vertices.clone(),
                // The end of each cell in `connectivity`: cell i is vertex i alone.
                offsets: vertices.iter().map(|i| i + 1).collect(),
            },
            types: vec![CellType::Vertex; n],
        },
        data: Attributes {
            point: point_data,
            cell: Vec::new(),
        },
    };
    let vtk = Vtk {
        // 1.0: the version that goes with the UInt64 `header_type` vtkio writes.
        version: Version::new((1, 0)),
        title: String::new(),
        byte_order: ByteOrder::LittleEndian,
        data: DataSet::inline(piece),
        file_path: None,
    };
    let mut bytes = Vec::new();
    vtk.write_xml(&mut bytes).map_err(|e| Error::Parse {
        path: path.into(),
        reason: format!("encoding the VTK file failed: {e}"),
    })?;
    std::fs::write(path, bytes).map_err(|e| Error::io(path, e))
}

/// Counts the `DataArray` elements inside the (first) `PointData` element of a serial XML
/// file, to catch arrays that vtkio drops silently when they do not decode.
fn count_point_arrays(text: &str) -> usize {
    let Some(start) = text.find("<PointData") else {
        return 0;
    };
    let rest = &text[start..];
    // `<PointData .../>` (empty) or `<PointData ...>...</PointData>`.
    let open_end = rest.find('>').unwrap_or(rest.len());
    if rest[..open_end].ends_with('/') {
        return 0;
    }
    let end = rest.find("</PointData>").unwrap_or(rest.len());
    rest[..end].matches("<DataArray").count()
}

/// Reads back a `.vtu` written by [`write_vtu`]: positions padded to 3D and the point-data
/// fields as (name, components, values).
///
/// The file must hold one UnstructuredGrid piece; arrays of any numeric type are converted to
/// f64 (exactly for `Float64`).
pub fn read_vtu(path: &Path) -> Result<VtuData> {
    let parse_error = |reason: String| Error::Parse {
        path: path.into(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    // vtkio unwraps a piece's points (a panic on a file without them).
    if !text.contains("<Points") {
        return Err(parse_error("no <Points> element".into()));
    }
    // vtkio also indexes into decoded arrays without checking their length (a base64 payload
    // shorter than its 8-byte size header panics): a damaged file is an error, not a panic.
    let parsed = std::panic::catch_unwind(|| Vtk::parse_xml(text.as_bytes()));
    let vtk = match parsed {
        Ok(vtk) => vtk.map_err(|e| parse_error(e.to_string()))?,
        Err(_) => return Err(parse_error("malformed data array (vtkio panicked)".into())),
    };
    let pieces = match vtk.data {
        DataSet::UnstructuredGrid { pieces, .. } => pieces,
        _ => return Err(parse_error("not an UnstructuredGrid".into())),
    };
    let piece = match <[_; 1]>::try_from(pieces) {
        Ok([Piece::Inline(piece)]) => piece,
        Ok(_) => return Err(parse_error("the piece is not stored inline".into())),
        Err(pieces) => {
            return Err(parse_error(format!(
                "{} pieces, expected one",
                pieces.len()
            )))
        }
    };
    let UnstructuredGridPiece { points, data, .. } = *piece;
    let points: Vec<f64> = points
        .cast_into()
        .ok_or_else(|| parse_error("points are not numbers".into()))?;
    if !points.len().is_multiple_of(3) {
        return Err(parse_error(format!(
            "{} point coordinates is not a multiple of 3",
            points.len()
        )));
    }
    let n = points.len() / 3;
    let mut fields = Vec::with_capacity(data.point.len());
    for attribute in data.point {
        // Field attributes are legacy-only; XML files have data arrays.
        let Attribute::DataArray(array) = attribute else {
            continue;
        };
        let components = array.elem.num_comp() as usize;
        let values: Vec<f64> = array
            .data
            .cast_into()
            .ok_or_else(|| parse_error(format!("array '{}' is not numeric", array.name)))?;
        if values.len() != n * components {
            return Err(parse_error(format!(
                "array '{}' has {} values, expected {n} x {components}",
                array.name,
                values.len()
            )));
        }
        fields.push((array.name, components, values));
    }
    let declared = count_point_arrays(&text);
    if fields.len() != declared {
        return Err(parse_error(format!(
            "{declared} point-data arrays in the file but only {} decode",
            fields.len()
        )));
    }
    Ok(VtuData { points, fields })
}

/// Escapes the five XML special characters for an attribute value.
fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// Writes a ParaView `.pvd` collection: one `DataSet` entry per (time, file name relative to
/// the `.pvd`), in the order given.
///
/// Times are written in Rust's round-trip `{:?}` form and must be finite.
pub fn write_pvd(path: &Path, entries: &[(f64, String)]) -> Result<()> {
    if let Some(index) = entries.iter().position(|(t, _)| !t.is_finite()) {
        return Err(Error::NonFinite {
            what: "pvd time",
            index,
            value: entries[index].0,
        });
    }
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n  <Collection>\n",
    );
    for (t, file) in entries {
        s.push_str(&format!(
            "    <DataSet timestep=\"{t:?}\" part=\"0\" file=\"{}\"/>\n",
            xml_escape(file)
        ));
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    std::fs::write(path, s).map_err(|e| Error::io(path, e))
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use super::*;

    /// A fresh directory under the system temp dir, removed on drop.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(name: &str) -> Self {
            use std::sync::atomic::{AtomicUsize, Ordering};
            static COUNTER: AtomicUsize = AtomicUsize::new(0);
            let k = COUNTER.fetch_add(1, Ordering::Relaxed);
            let dir =
                std::env::temp_dir().join(format!("lmc-sph-vtk-{}-{k}-{name}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).unwrap();
            TempDir(dir)
        }

        fn path(&self, file: &str) -> PathBuf {
            self.0.join(file)
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    /// Values whose decimal forms are long, so that any rounding would show.
    fn awkward(k: usize) -> f64 {
        (k as f64 + 0.1).sqrt() * std::f64::consts::PI * 1e-3 - 1.0 / 3.0
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn two_d_round_trip_pads_positions_and_vectors() {
        let dir = TempDir::new("2d");
        let path = dir.path("snap.vtu");
        let n = 7;
        let positions: Vec<f64> = (0..2 * n).map(awkward).collect();
        let mut density: Vec<f64> = (0..n).map(|k| 1.0 + awkward(k + 100)).collect();
        density[3] = f64::NAN;
        density[4] = f64::NEG_INFINITY;
        density[5] = -0.0;
        let velocity: Vec<f64> = (0..2 * n).map(|k| awkward(k + 200) * 1e10).collect();
        write_vtu(
            &path,
            2,
            &positions,
            &[
                VtkField {
                    name: "density",
                    components: 1,
                    values: &density,
                },
                VtkField {
                    name: "velocity",
                    components: 2,
                    values: &velocity,
                },
            ],
        )
        .unwrap();

        let data = read_vtu(&path).unwrap();
        assert_eq!(data.len(), n);
        let padded: Vec<f64> = positions
            .chunks(2)
            .flat_map(|p| [p[0], p[1], 0.0])
            .collect();
        assert_eq!(bits(&data.points), bits(&padded));
        assert_eq!(data.fields.len(), 2);
        assert_eq!(data.fields[0].0, "density");
        assert_eq!(data.fields[0].1, 1);
        assert_eq!(bits(&data.fields[0].2), bits(&density));
        let (components, v) = data.field("velocity").unwrap();
        assert_eq!(components, 3);
        let padded_v: Vec<f64> = velocity.chunks(2).flat_map(|p| [p[0], p[1], 0.0]).collect();
        assert_eq!(bits(v), bits(&padded_v));

        // What ParaView needs: vertex cells (type 1) and Float64 arrays, marked active.
        let text = std::fs::read_to_string(&path).unwrap();
        eprintln!("TEMPDUMP\n{text}\nTEMPDUMP");
        assert!(text.contains("type=\"UnstructuredGrid\""), "{text}");
        assert!(text.contains("Scalars=\"density\""), "{text}");
        assert!(text.contains("Vectors=\"velocity\""), "{text}");
        assert!(!text.contains("Float32"), "{text}");
    }

    #[test]
    fn three_d_round_trip_is_bit_exact() {
        let dir = TempDir::new("3d");
        let path = dir.path("snap.vtu");
        let n = 11;
        let positions: Vec<f64> = (0..3 * n).map(|k| awkward(k) * 1e-300).collect();
        let pressure: Vec<f64> = (0..n).map(|k| awkward(k + 50) * 1e300).collect();
        let velocity: Vec<f64> = (0..3 * n).map(|k| awkward(k + 300)).collect();
        write_vtu(
            &path,
            3,
            &positions,
            &[
                VtkField {
                    name: "velocity",
                    components: 3,
                    values: &velocity,
                },
                VtkField {
                    name: "pressure",
                    components: 1,
                    values: &pressure,
                },
            ],
        )
        .unwrap();
        let data = read_vtu(&path).unwrap();
        assert_eq!(bits(&data.points), bits(&positions));
        let names: Vec<&str> = data.fields.iter().map(|f| f.0.as_str()).collect();
        assert_eq!(names, ["velocity", "pressure"]);
        assert_eq!(data.field("velocity").unwrap().0, 3);
        assert_eq!(bits(data.field("velocity").unwrap().1), bits(&velocity));
        assert_eq!(data.field("pressure").unwrap().0, 1);
        assert_eq!(bits(data.field("pressure").unwrap().1), bits(&pressure));
    }

    #[test]
    fn one_d_empty_and_fieldless_sets_round_trip() {
        let dir = TempDir::new("1d");
        let path = dir.path("line.vtu");
        let x = [0.25, 0.5, 0.75];
        write_vtu(&path, 1, &x, &[]).unwrap();
        let data = read_vtu(&path).unwrap();
        assert_eq!(data.points, [0.25, 0.0, 0.0, 0.5, 0.0, 0.0, 0.75, 0.0, 0.0]);
        assert!(data.fields.is_empty());

        let path = dir.path("empty.vtu");
        let f = VtkField {
            name: "m",
            components: 1,
            values: &[],
        };
        write_vtu(&path, 2, &[], &[f]).unwrap();
        let data = read_vtu(&path).unwrap();
        assert!(data.is_empty());
        assert_eq!(data.fields, [("m".to_string(), 1, vec![])]);
    }

    #[test]
    fn names_with_xml_characters_round_trip() {
        let dir = TempDir::new("names");
        let path = dir.path("names.vtu");
        let name = "a<b & \"c\" 'd'>";
        write_vtu(
            &path,
            2,
            &[1.0, 2.0],
            &[VtkField {
                name,
                components: 1,
                values: &[3.0],
            }],
        )
        .unwrap();
        let data = read_vtu(&path).unwrap();
        assert_eq!(data.fields, [(name.to_string(), 1, vec![3.0])]);
    }

    #[test]
    fn bad_input_is_an_error_and_writes_nothing() {
        let dir = TempDir::new("bad");
        let path = dir.path("bad.vtu");
        let positions = [0.0; 6];
        let field = |components, values: &'static [f64]| VtkField {
            name: "f",
            components,
            values,
        };
        let invalid = |r: Result<()>| matches!(r, Err(Error::InvalidParameter { .. }));
        assert!(invalid(write_vtu(&path, 0, &positions, &[])));
        assert!(invalid(write_vtu(&path, 4, &positions, &[])));
        assert!(invalid(write_vtu(&path, 3, &positions[..5], &[])));
        // 3 particles in 2D: a scalar needs 3 values, a 2-vector 6.
        assert!(matches!(
            write_vtu(&path, 2, &positions, &[field(1, &[1.0, 2.0])]),
            Err(Error::LengthMismatch {
                expected: 3,
                got: 2,
                ..
            })
        ));
        assert!(matches!(
            write_vtu(&path, 2, &positions, &[field(2, &[1.0; 3])]),
            Err(Error::LengthMismatch {
                expected: 6,
                got: 3,
                ..
            })
        ));
        assert!(invalid(write_vtu(&path, 2, &positions, &[field(0, &[])])));
        assert!(invalid(write_vtu(
            &path,
            2,
            &positions,
            &[field(4, &[0.0; 12])]
        )));
        let twice = [field(1, &[0.0; 3]), field(1, &[1.0; 3])];
        assert!(invalid(write_vtu(&path, 2, &positions, &twice)));
        let unnamed = VtkField {
            name: "",
            ..field(1, &[0.0; 3])
        };
        assert!(invalid(write_vtu(&path, 2, &positions, &[unnamed])));
        assert!(!path.exists());

        assert!(matches!(
            write_vtu(&dir.path("no/such/dir.vtu"), 2, &positions, &[]),
            Err(Error::Io { .. })
        ));
        assert!(matches!(read_vtu(&path), Err(Error::Io { .. })));
    }

    #[test]
    fn damaged_files_are_parse_errors() {
        let dir = TempDir::new("damaged");
        let path = dir.path("snap.vtu");
        let positions = [0.0, 1.0, 2.0, 3.0];
        let rho = [1.5, 2.5];
        let f = VtkField {
            name: "rho",
            components: 1,
            values: &rho,
        };
        write_vtu(&path, 2, &positions, &[f]).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();

        std::fs::write(&path, "not xml at all").unwrap();
        assert!(matches!(read_vtu(&path), Err(Error::Parse { .. })));
        std::fs::write(&path, &text[..text.len() / 2]).unwrap();
        assert!(matches!(read_vtu(&path), Err(Error::Parse { .. })));
        // The text of the first DataArray after `marker`.
        let payload = |marker: &str| {
            let start = text.find(marker).unwrap();
            let start = start + text[start..].find("<DataArray").unwrap();
            let data_start = start + text[start..].find('>').unwrap() + 1;
            let data_end = data_start + text[data_start..].find('<').unwrap();
            data_start..data_end
        };
        let rho_range = payload("<PointData");
        let with_rho = |data: &str| {
            format!(
                "{}{data}{}",
                &text[..rho_range.start],
                &text[rho_range.end..]
            )
        };
        // A payload shorter than its size header (vtkio would panic).
        std::fs::write(&path, with_rho("AAAA")).unwrap();
        assert!(matches!(read_vtu(&path), Err(Error::Parse { .. })));
        // A well-formed array of the wrong length: the 6 point coordinates as `rho` (vtkio
        // alone would drop the array silently).
        let points = text[payload("<Points")].to_string();
        std::fs::write(&path, with_rho(&points)).unwrap();
        let e = read_vtu(&path).unwrap_err();
        assert!(e.to_string().contains("decode"), "{e}");
        // No <Points> (vtkio would panic).
        let p0 = text.find("<Points").unwrap();
        let p1 = text.find("</Points>").unwrap() + "</Points>".len();
        let broken = format!("{}{}", &text[..p0], &text[p1..]);
        std::fs::write(&path, broken).unwrap();
        assert!(matches!(read_vtu(&path), Err(Error::Parse { .. })));
    }

    /// The attributes of every `<DataSet .../>` element of a `.pvd`, unescaped, after checking
    /// the document's structure line by line.
    fn parse_pvd(text: &str) -> Vec<Vec<(String, String)>> {
        let lines: Vec<&str> = text.lines().map(str::trim).collect();
        assert_eq!(lines[0], "<?xml version=\"1.0\"?>");
        assert_eq!(lines[1], "<VTKFile type=\"Collection\" version=\"0.1\">");
        assert_eq!(lines[2], "<Collection>");
        assert_eq!(lines[lines.len() - 2], "</Collection>");
        assert_eq!(lines[lines.len() - 1], "</VTKFile>");
        lines[3..lines.len() - 2]
            .iter()
            .map(|line| {
                let inner = line
                    .strip_prefix("<DataSet ")
                    .and_then(|l| l.strip_suffix("/>"))
                    .unwrap_or_else(|| panic!("not a DataSet element: {line}"));
                let mut attributes = Vec::new();
                let mut rest = inner.trim();
                while !rest.is_empty() {
                    let (key, after) = rest.split_once("=\"").unwrap();
                    let (value, after) = after.split_once('"').unwrap();
                    assert!(!value.contains(['<', '>', '\'']), "unescaped: {value}");
                    let value = value
                        .replace("&lt;", "<")
                        .replace("&gt;", ">")
                        .replace("&quot;", "\"")
                        .replace("&apos;", "'")
                        .replace("&amp;", "&");
                    attributes.push((key.trim().to_string(), value));
                    rest = after.trim();
                }
                attributes
            })
            .collect()
    }

    #[test]
    fn pvd_lists_times_and_escaped_names() {
        let dir = TempDir::new("pvd");
        let path = dir.path("run.pvd");
        let entries = vec![
            (0.0, "snap_0000.vtu".to_string()),
            (0.1 + 0.2, "snap_0001.vtu".to_string()),
            (1e-7, "a&b <c> \"d\" 'e'.vtu".to_string()),
            (12345.678, "sub/snap_0003.vtu".to_string()),
        ];
        write_pvd(&path, &entries).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let datasets = parse_pvd(&text);
        assert_eq!(datasets.len(), entries.len());
        for (attributes, (t, file)) in datasets.iter().zip(&entries) {
            let keys: Vec<&str> = attributes.iter().map(|a| a.0.as_str()).collect();
            assert_eq!(keys, ["timestep", "part", "file"]);
            assert_eq!(attributes[0].1, format!("{t:?}"));
            assert_eq!(
                attributes[0].1.parse::<f64>().unwrap().to_bits(),
                t.to_bits()
            );
            assert_eq!(attributes[1].1, "0");
            assert_eq!(&attributes[2].1, file);
        }
        assert!(text.contains("timestep=\"0.30000000000000004\""), "{text}");

        write_pvd(&path, &[]).unwrap();
        assert!(parse_pvd(&std::fs::read_to_string(&path).unwrap()).is_empty());

        let bad = [(0.0, "a.vtu".to_string()), (f64::NAN, "b.vtu".to_string())];
        assert!(matches!(
            write_pvd(&path, &bad),
            Err(Error::NonFinite { index: 1, .. })
        ));
    }
}
