//! A small writer of VTK XML PolyData (`.vtp`) with appended binary data, and of `.pvd`
//! collections.
//!
//! Why not vtkio's writer: vtkio 0.7.0-rc2 writes binary data only inline (base64 inside each
//! `DataArray`), builds the whole file as one string in memory, has no `String` arrays for
//! field data, and labels data as LZMA-compressed without compressing it when its LZMA
//! feature is off (which ParaView cannot read). The appended layout written here is what
//! VTK's own `vtkXMLPolyDataWriter` writes: every array is a header (`UInt64` byte count)
//! followed by its little-endian bytes, in one `<AppendedData>` block after the XML, either
//! raw (compact, fastest) or base64 (plain text, which vtkio's reader can also read).
//!
//! The file is streamed through a buffered writer to a temporary file that is renamed over
//! the target at the end: offsets are computed from the array sizes first, so no copy of the
//! payload is ever held in memory, and a reader never sees a half-written file.

use crate::error::{Error, Result};
use std::fmt::Write as _;
use std::io::{self, Write};
use std::path::Path;

/// How the appended binary block is encoded. Neither is ASCII: ASCII VTK is several times
/// larger and slower to read and write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Encoding {
    /// Raw little-endian bytes after an underscore (`encoding="raw"`): the smallest and
    /// fastest, what VTK itself writes by default.
    #[default]
    Raw,
    /// Base64 text (`encoding="base64"`): 4/3 larger, but the file stays valid text (and
    /// vtkio's reader can read it).
    Base64,
}

impl std::fmt::Display for Encoding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Encoding::Raw => "raw",
            Encoding::Base64 => "base64",
        })
    }
}

impl std::str::FromStr for Encoding {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "raw" | "binary" => Ok(Encoding::Raw),
            "base64" => Ok(Encoding::Base64),
            _ => Err(Error::invalid(
                "vtk encoding",
                s,
                "expected raw or base64 (ASCII is not offered: too large for real blocks)",
            )),
        }
    }
}

/// The values of one array, in VTK's scalar types.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Values {
    F64(Vec<f64>),
    I64(Vec<i64>),
    /// One string per tuple; written NUL-terminated, as VTK's `vtkStringArray`.
    Str(Vec<String>),
}

/// One named array with `ncomp` components per tuple.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Array {
    pub name: String,
    pub ncomp: usize,
    pub values: Values,
}

impl Array {
    pub fn f64(name: &str, ncomp: usize, values: Vec<f64>) -> Self {
        Self {
            name: name.to_string(),
            ncomp,
            values: Values::F64(values),
        }
    }

    pub fn i64(name: &str, ncomp: usize, values: Vec<i64>) -> Self {
        Self {
            name: name.to_string(),
            ncomp,
            values: Values::I64(values),
        }
    }

    pub fn strings(name: &str, values: Vec<String>) -> Self {
        Self {
            name: name.to_string(),
            ncomp: 1,
            values: Values::Str(values),
        }
    }

    fn vtk_type(&self) -> &'static str {
        match self.values {
            Values::F64(_) => "Float64",
            Values::I64(_) => "Int64",
            Values::Str(_) => "String",
        }
    }

    fn ntuples(&self) -> usize {
        match &self.values {
            Values::F64(v) => v.len() / self.ncomp.max(1),
            Values::I64(v) => v.len() / self.ncomp.max(1),
            Values::Str(v) => v.len(),
        }
    }

    /// Bytes of the payload, without the size header.
    fn payload_len(&self) -> usize {
        match &self.values {
            Values::F64(v) => 8 * v.len(),
            Values::I64(v) => 8 * v.len(),
            Values::Str(v) => v.iter().map(|s| s.len() + 1).sum(),
        }
    }

    /// Streams the payload bytes (little-endian) to `out`.
    fn write_payload(&self, out: &mut dyn Write) -> io::Result<()> {
        // Convert in chunks so that no second full copy of a large array is made.
        const CHUNK: usize = 8192;
        let mut buf = Vec::with_capacity(8 * CHUNK);
        match &self.values {
            Values::F64(v) => {
                for chunk in v.chunks(CHUNK) {
                    buf.clear();
                    for x in chunk {
                        buf.extend_from_slice(&x.to_le_bytes());
                    }
                    out.write_all(&buf)?;
                }
            }
            Values::I64(v) => {
                for chunk in v.chunks(CHUNK) {
                    buf.clear();
                    for x in chunk {
                        buf.extend_from_slice(&x.to_le_bytes());
                    }
                    out.write_all(&buf)?;
                }
            }
            Values::Str(v) => {
                for s in v {
                    out.write_all(s.as_bytes())?;
                    out.write_all(&[0])?;
                }
            }
        }
        Ok(())
    }

    /// Bytes this array takes in the appended block, header included.
    fn appended_len(&self, encoding: Encoding) -> usize {
        let raw = 8 + self.payload_len();
        match encoding {
            Encoding::Raw => raw,
            Encoding::Base64 => raw.div_ceil(3) * 4,
        }
    }

    fn write_appended(&self, out: &mut dyn Write, encoding: Encoding) -> io::Result<()> {
        let header = (self.payload_len() as u64).to_le_bytes();
        match encoding {
            Encoding::Raw => {
                out.write_all(&header)?;
                self.write_payload(out)
            }
            Encoding::Base64 => {
                // Header and data form one base64 stream, as VTK's reader (and vtkio's)
                // decode them for uncompressed appended data.
                let mut enc = Base64Writer::new(out);
                enc.write_all(&header)?;
                self.write_payload(&mut enc)?;
                enc.finish()
            }
        }
    }
}

/// A streaming base64 encoder (standard alphabet, padded).
pub(crate) struct Base64Writer<'a> {
    out: &'a mut dyn Write,
    carry: [u8; 3],
    ncarry: usize,
    buf: Vec<u8>,
}

const B64: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

impl<'a> Base64Writer<'a> {
    pub fn new(out: &'a mut dyn Write) -> Self {
        Self {
            out,
            carry: [0; 3],
            ncarry: 0,
            buf: Vec::with_capacity(1 << 16),
        }
    }

    fn push_triple(buf: &mut Vec<u8>, t: [u8; 3]) {
        let n = (u32::from(t[0]) << 16) | (u32::from(t[1]) << 8) | u32::from(t[2]);
        buf.extend_from_slice(&[
            B64[(n >> 18) as usize & 63],
            B64[(n >> 12) as usize & 63],
            B64[(n >> 6) as usize & 63],
            B64[n as usize & 63],
        ]);
    }

    /// Writes the last partial group with `=` padding and flushes.
    pub fn finish(mut self) -> io::Result<()> {
        if self.ncarry > 0 {
            let mut t = [0u8; 3];
            t[..self.ncarry].copy_from_slice(&self.carry[..self.ncarry]);
            Self::push_triple(&mut self.buf, t);
            let len = self.buf.len();
            for b in &mut self.buf[len - (3 - self.ncarry)..] {
                *b = b'=';
            }
        }
        self.out.write_all(&self.buf)?;
        self.buf.clear();
        Ok(())
    }
}

impl Write for Base64Writer<'_> {
    fn write(&mut self, mut data: &[u8]) -> io::Result<usize> {
        let total = data.len();
        while self.ncarry > 0 && self.ncarry < 3 && !data.is_empty() {
            self.carry[self.ncarry] = data[0];
            self.ncarry += 1;
            data = &data[1..];
        }
        if self.ncarry == 3 {
            Self::push_triple(&mut self.buf, self.carry);
            self.ncarry = 0;
        }
        if self.ncarry > 0 {
            // `data` was used up topping up the carry.
            return Ok(total);
        }
        let mut chunks = data.chunks_exact(3);
        for c in &mut chunks {
            Self::push_triple(&mut self.buf, [c[0], c[1], c[2]]);
            if self.buf.len() >= (1 << 16) {
                self.out.write_all(&self.buf)?;
                self.buf.clear();
            }
        }
        let rest = chunks.remainder();
        self.carry[..rest.len()].copy_from_slice(rest);
        self.ncarry = rest.len();
        Ok(total)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.out.write_all(&self.buf)?;
        self.buf.clear();
        self.out.flush()
    }
}

/// Cells of one kind as VTK's `connectivity` and `offsets` arrays.
pub(crate) fn topology(connectivity: Vec<i64>, offsets: Vec<i64>) -> [Array; 2] {
    [
        Array::i64("connectivity", 1, connectivity),
        Array::i64("offsets", 1, offsets),
    ]
}

/// A PolyData file with point vertices and optional line cells.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PolyData {
    pub field_data: Vec<Array>,
    /// Point coordinates (3 components).
    pub points: Array,
    pub point_data: Vec<Array>,
    /// Names of the active point Scalars and Vectors.
    pub active_scalars: Option<String>,
    pub active_vectors: Option<String>,
    /// Vertex cells, then line cells (see [`topology`]).
    pub verts: [Array; 2],
    pub lines: [Array; 2],
    /// Cell data: one tuple per vertex cell, then one per line cell (VTK's cell order).
    pub cell_data: Vec<Array>,
    pub active_cell_scalars: Option<String>,
}

/// Escapes text for an XML attribute value.
pub(crate) fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            _ => out.push(c),
        }
    }
    out
}

impl PolyData {
    /// Writes the file atomically; returns its size in bytes.
    pub fn write(&self, path: &Path, encoding: Encoding) -> Result<u64> {
        let points = &self.points;
        let topo = [
            &self.verts[0],
            &self.verts[1],
            &self.lines[0],
            &self.lines[1],
        ];
        let npoints = points.ntuples();
        let nverts = self.verts[1].ntuples();
        let nlines = self.lines[1].ntuples();
        let ncells = nverts + nlines;
        for a in &self.point_data {
            check_len(a, npoints, "point")?;
        }
        for a in &self.cell_data {
            check_len(a, ncells, "cell")?;
        }

        // Document order of appended arrays, with their offsets.
        let mut order: Vec<&Array> = Vec::new();
        order.extend(self.field_data.iter());
        order.extend(self.point_data.iter());
        order.extend(self.cell_data.iter());
        order.push(points);
        order.extend(topo.iter().copied());
        let mut offsets = Vec::with_capacity(order.len());
        let mut at = 0usize;
        for a in &order {
            offsets.push(at);
            at += a.appended_len(encoding);
        }
        let offset_of = |a: &Array| -> usize {
            let i = order
                .iter()
                .position(|b| std::ptr::eq(*b, a))
                .expect("array is in the appended list");
            offsets[i]
        };

        let mut x = String::with_capacity(4096);
        x.push_str("<?xml version=\"1.0\"?>\n");
        x.push_str(
            "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" \
             header_type=\"UInt64\">\n  <PolyData>\n",
        );
        if !self.field_data.is_empty() {
            x.push_str("    <FieldData>\n");
            for a in &self.field_data {
                data_array_tag(&mut x, "      ", a, offset_of(a), true);
            }
            x.push_str("    </FieldData>\n");
        }
        let _ = writeln!(
            x,
            "    <Piece NumberOfPoints=\"{npoints}\" NumberOfVerts=\"{nverts}\" \
             NumberOfLines=\"{nlines}\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">"
        );
        x.push_str("      <PointData");
        if let Some(s) = &self.active_scalars {
            let _ = write!(x, " Scalars=\"{}\"", xml_escape(s));
        }
        if let Some(v) = &self.active_vectors {
            let _ = write!(x, " Vectors=\"{}\"", xml_escape(v));
        }
        x.push_str(">\n");
        for a in &self.point_data {
            data_array_tag(&mut x, "        ", a, offset_of(a), false);
        }
        x.push_str("      </PointData>\n      <CellData");
        if let Some(s) = &self.active_cell_scalars {
            let _ = write!(x, " Scalars=\"{}\"", xml_escape(s));
        }
        x.push_str(">\n");
        for a in &self.cell_data {
            data_array_tag(&mut x, "        ", a, offset_of(a), false);
        }
        x.push_str("      </CellData>\n      <Points>\n");
        data_array_tag(&mut x, "        ", points, offset_of(points), false);
        x.push_str("      </Points>\n");
        for (tag, pair) in [("Verts", &topo[0..2]), ("Lines", &topo[2..4])] {
            let _ = writeln!(x, "      <{tag}>");
            for a in pair {
                data_array_tag(&mut x, "        ", a, offset_of(a), false);
            }
            let _ = writeln!(x, "      </{tag}>");
        }
        x.push_str("    </Piece>\n  </PolyData>\n");
        let _ = write!(x, "  <AppendedData encoding=\"{encoding}\">\n   _");

        write_streaming_atomic(path, |out| {
            out.write_all(x.as_bytes())?;
            for a in &order {
                a.write_appended(out, encoding)?;
            }
            out.write_all(b"\n  </AppendedData>\n</VTKFile>\n")
        })
    }
}

fn check_len(a: &Array, expected: usize, what: &str) -> Result<()> {
    let n = a.ntuples();
    let whole = match &a.values {
        Values::F64(v) => v.len() == n * a.ncomp,
        Values::I64(v) => v.len() == n * a.ncomp,
        Values::Str(_) => true,
    };
    if n != expected || !whole {
        return Err(Error::invalid(
            "vtk array",
            &a.name,
            format!(
                "has {n} tuples of {} components; expected {expected} {what} tuples",
                a.ncomp
            ),
        ));
    }
    Ok(())
}

fn data_array_tag(x: &mut String, indent: &str, a: &Array, offset: usize, field: bool) {
    // VTK writes string arrays as <Array>, numeric ones as <DataArray>.
    let elem = if matches!(a.values, Values::Str(_)) {
        "Array"
    } else {
        "DataArray"
    };
    let _ = write!(
        x,
        "{indent}<{elem} type=\"{}\" Name=\"{}\"",
        a.vtk_type(),
        xml_escape(&a.name)
    );
    if a.ncomp != 1 {
        let _ = write!(x, " NumberOfComponents=\"{}\"", a.ncomp);
    }
    if field {
        let _ = write!(x, " NumberOfTuples=\"{}\"", a.ntuples());
    }
    let _ = writeln!(x, " format=\"appended\" offset=\"{offset}\"/>");
}

/// Streams a file atomically (see [`crate::io::atomic::write_atomic_with`]). Returns the size.
pub(crate) fn write_streaming_atomic(
    path: &Path,
    body: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<u64> {
    crate::io::atomic::write_atomic_with(path, body)
}

/// One dataset of a `.pvd` collection.
#[derive(Debug, Clone, PartialEq)]
pub struct PvdEntry {
    /// The time value ParaView shows for this dataset.
    pub timestep: f64,
    /// The file, relative to the folder of the `.pvd`.
    pub file: String,
}

/// Writes a `.pvd` collection (atomically). Timesteps are written with full precision
/// (shortest round-trip form) so that nearly equal values stay distinct.
pub fn write_pvd(path: &Path, entries: &[PvdEntry]) -> Result<()> {
    let mut x = String::new();
    x.push_str("<?xml version=\"1.0\"?>\n");
    x.push_str("<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n");
    x.push_str("  <Collection>\n");
    for e in entries {
        if !e.timestep.is_finite() {
            return Err(Error::invalid("pvd timestep", e.timestep, "must be finite"));
        }
        let _ = writeln!(
            x,
            "    <DataSet timestep=\"{:?}\" group=\"\" part=\"0\" file=\"{}\"/>",
            e.timestep,
            xml_escape(&e.file)
        );
    }
    x.push_str("  </Collection>\n</VTKFile>\n");
    crate::io::atomic::write_atomic(path, x.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b64(data: &[u8], split: usize) -> String {
        let mut out = Vec::new();
        let mut w = Base64Writer::new(&mut out);
        let (a, b) = data.split_at(split.min(data.len()));
        w.write_all(a).unwrap();
        w.write_all(b).unwrap();
        w.finish().unwrap();
        String::from_utf8(out).unwrap()
    }

    fn b64_bytewise(data: &[u8]) -> String {
        let mut out = Vec::new();
        let mut w = Base64Writer::new(&mut out);
        for b in data {
            w.write_all(std::slice::from_ref(b)).unwrap();
        }
        w.finish().unwrap();
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn base64_matches_rfc4648_vectors_for_any_split() {
        // RFC 4648, section 10.
        let cases = [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ];
        for (plain, enc) in cases {
            for split in 0..=plain.len() {
                assert_eq!(b64(plain.as_bytes(), split), enc, "{plain:?} split {split}");
            }
            assert_eq!(
                b64_bytewise(plain.as_bytes()),
                enc,
                "{plain:?} byte by byte"
            );
        }
    }

    #[test]
    fn appended_len_matches_what_is_written() {
        for n in 0..7 {
            let a = Array::f64("x", 1, (0..n).map(f64::from).collect());
            let s = Array::strings("s", vec!["ab".into(); n as usize]);
            for arr in [&a, &s] {
                for enc in [Encoding::Raw, Encoding::Base64] {
                    let mut out = Vec::new();
                    arr.write_appended(&mut out, enc).unwrap();
                    assert_eq!(out.len(), arr.appended_len(enc));
                }
            }
        }
    }

    #[test]
    fn encodings_parse_and_print() {
        for e in [Encoding::Raw, Encoding::Base64] {
            assert_eq!(e.to_string().parse::<Encoding>().unwrap(), e);
        }
        assert!("ascii".parse::<Encoding>().is_err());
    }

    #[test]
    fn escapes_attribute_text() {
        assert_eq!(xml_escape("a<b&\"c'"), "a&lt;b&amp;&quot;c&apos;");
    }
}
