//! PLY (Stanford polygon format): `ascii`, `binary_little_endian`, `binary_big_endian`.
//!
//! The header declares elements (`element vertex N`) and their properties, scalar
//! (`property float x`) or list (`property list uchar int vertex_indices`). The reader takes
//! the `x y z` properties of the `vertex` element (`float`/`float32` or `double`/`float64`),
//! skips every other property and list, walks past the elements before `vertex` and ignores
//! those after it. PLY has no image organization: the cloud is unorganized, NaN vertices
//! kept in order.
//!
//! Record counts are checked against the bytes present before anything is allocated.

use std::io::{self, Write};

use crate::cloud::{PointCloud, Real};
use crate::error::PlyError;

/// The data encodings of PLY.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlyEncoding {
    /// Whitespace-separated text.
    Ascii,
    /// Raw little-endian values.
    BinaryLittleEndian,
    /// Raw big-endian values.
    BinaryBigEndian,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            _ => return None,
        })
    }
    fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::F64 => 8,
        }
    }
    fn is_float(self) -> bool {
        matches!(self, Self::F32 | Self::F64)
    }
    fn name(self) -> &'static str {
        match self {
            Self::I8 => "char",
            Self::U8 => "uchar",
            Self::I16 => "short",
            Self::U16 => "ushort",
            Self::I32 => "int",
            Self::U32 => "uint",
            Self::F32 => "float",
            Self::F64 => "double",
        }
    }
}

#[derive(Debug)]
enum Property {
    Scalar { kind: Scalar, name: String },
    List { count: Scalar, item: Scalar },
}

#[derive(Debug)]
struct Element {
    name: String,
    count: u64,
    props: Vec<Property>,
}

impl Element {
    /// Bytes per record when it has no list property.
    fn fixed_size(&self) -> Option<usize> {
        let mut s = 0usize;
        for p in &self.props {
            match p {
                Property::Scalar { kind, .. } => s += kind.size(),
                Property::List { .. } => return None,
            }
        }
        Some(s)
    }
}

fn parse_header(bytes: &[u8]) -> Result<(PlyEncoding, Vec<Element>, usize), PlyError> {
    let mut pos = 0usize;
    let mut line_no = 0usize;
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        if pos >= bytes.len() {
            return Err(if line_no == 0 {
                PlyError::NotPly
            } else {
                PlyError::NoEndHeader
            });
        }
        let rest = &bytes[pos..];
        let (raw, adv) = match rest.iter().position(|&b| b == b'\n') {
            Some(i) => (&rest[..i], i + 1),
            None => (rest, rest.len()),
        };
        pos += adv;
        line_no += 1;
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        let line = match std::str::from_utf8(raw) {
            Ok(s) if s.is_ascii() => s.trim(),
            _ if line_no == 1 => return Err(PlyError::NotPly),
            _ => return Err(PlyError::NotText { line: line_no }),
        };
        if line_no == 1 {
            if line != "ply" {
                return Err(PlyError::NotPly);
            }
            continue;
        }
        let t: Vec<&str> = line.split_ascii_whitespace().collect();
        let bad = || PlyError::BadLine {
            line: line_no,
            text: line.to_string(),
        };
        match t.first().copied() {
            None | Some("comment" | "obj_info") => {}
            Some("format") => {
                if format.is_some() || t.len() != 3 {
                    return Err(bad());
                }
                let enc = match t[1] {
                    "ascii" => PlyEncoding::Ascii,
                    "binary_little_endian" => PlyEncoding::BinaryLittleEndian,
                    "binary_big_endian" => PlyEncoding::BinaryBigEndian,
                    other => {
                        return Err(PlyError::UnknownFormat {
                            found: other.to_string(),
                        });
                    }
                };
                if t[2] != "1.0" && t[2] != "1" {
                    return Err(PlyError::UnsupportedVersion {
                        found: t[2].to_string(),
                    });
                }
                format = Some(enc);
            }
            Some("element") => {
                if t.len() != 3 {
                    return Err(bad());
                }
                let count = t[2].parse::<u64>().map_err(|_| bad())?;
                elements.push(Element {
                    name: t[1].to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            Some("property") => {
                let el = elements
                    .last_mut()
                    .ok_or(PlyError::PropertyBeforeElement { line: line_no })?;
                let unknown = |s: &str| PlyError::UnknownType {
                    line: line_no,
                    found: s.to_string(),
                };
                if t.get(1) == Some(&"list") {
                    if t.len() != 5 {
                        return Err(bad());
                    }
                    let count = Scalar::parse(t[2]).ok_or_else(|| unknown(t[2]))?;
                    let item = Scalar::parse(t[3]).ok_or_else(|| unknown(t[3]))?;
                    if count.is_float() {
                        return Err(PlyError::BadListCountType {
                            line: line_no,
                            found: t[2].to_string(),
                        });
                    }
                    if el.name == "vertex" && ["x", "y", "z"].contains(&t[4]) {
                        return Err(PlyError::CoordinateNotFloat {
                            field: ["x", "y", "z"]
                                [["x", "y", "z"].iter().position(|n| *n == t[4]).unwrap_or(0)],
                            found: format!("list {} {}", t[2], t[3]),
                        });
                    }
                    el.props.push(Property::List { count, item });
                } else {
                    if t.len() != 3 {
                        return Err(bad());
                    }
                    let kind = Scalar::parse(t[1]).ok_or_else(|| unknown(t[1]))?;
                    el.props.push(Property::Scalar {
                        kind,
                        name: t[2].to_string(),
                    });
                }
            }
            Some("end_header") => break,
            Some(_) => return Err(bad()),
        }
    }
    let format = format.ok_or(PlyError::MissingFormat)?;
    Ok((format, elements, pos))
}

/// Index of `x`, `y`, `z` among the vertex properties.
fn coordinates(el: &Element) -> Result<[usize; 3], PlyError> {
    let mut out = [usize::MAX; 3];
    for (a, name) in ["x", "y", "z"].into_iter().enumerate() {
        let i = el
            .props
            .iter()
            .position(|p| matches!(p, Property::Scalar { name: n, .. } if n == name))
            .ok_or(PlyError::MissingCoordinate { field: name })?;
        if let Property::Scalar { kind, .. } = &el.props[i]
            && !kind.is_float()
        {
            return Err(PlyError::CoordinateNotFloat {
                field: name,
                found: kind.name().to_string(),
            });
        }
        out[a] = i;
    }
    Ok(out)
}

/// Reads a PLY file from its bytes.
///
/// # Errors
/// [`PlyError`] naming what is wrong with the header or the data.
///
/// # Example
/// ```
/// use omav_perception::ply::read_ply;
///
/// let text = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n\
///             property float z\nproperty uchar red\nend_header\n0 0 1 255\n0.5 0 1 7\n";
/// let cloud = read_ply::<f64>(text.as_bytes()).unwrap();
/// assert_eq!(cloud.points(), &[[0.0, 0.0, 1.0], [0.5, 0.0, 1.0]]);
/// assert!(read_ply::<f64>(text.replace("vertex 2", "vertex 3").as_bytes()).is_err());
/// ```
pub fn read_ply<T: Real>(bytes: &[u8]) -> Result<PointCloud<T>, PlyError> {
    let (format, elements, start) = parse_header(bytes)?;
    let vi = elements
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or(PlyError::NoVertexElement)?;
    let xyz = coordinates(&elements[vi])?;
    let data = &bytes[start..];
    let points = match format {
        PlyEncoding::Ascii => read_ascii(data, &elements[..=vi], xyz)?,
        PlyEncoding::BinaryLittleEndian => read_binary(data, &elements[..=vi], xyz, false)?,
        PlyEncoding::BinaryBigEndian => read_binary(data, &elements[..=vi], xyz, true)?,
    };
    Ok(PointCloud::unorganized(points))
}

struct Cursor<'a> {
    data: &'a [u8],
    pos: usize,
    big: bool,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let s = self.data.get(self.pos..self.pos.checked_add(n)?)?;
        self.pos += n;
        Some(s)
    }
    fn float(&mut self, kind: Scalar) -> Option<f64> {
        let big = self.big;
        let b = self.take(kind.size())?;
        Some(match (kind, big) {
            (Scalar::F32, false) => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            (Scalar::F32, true) => f64::from(f32::from_be_bytes([b[0], b[1], b[2], b[3]])),
            (_, false) => f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
            (_, true) => f64::from_be_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
        })
    }
    /// An integer list count (negative values come back negative).
    fn int(&mut self, kind: Scalar) -> Option<i64> {
        let big = self.big;
        let b = self.take(kind.size())?;
        let v2 = |b: &[u8]| if big { [b[0], b[1]] } else { [b[1], b[0]] };
        let v4 = |b: &[u8]| {
            if big {
                [b[0], b[1], b[2], b[3]]
            } else {
                [b[3], b[2], b[1], b[0]]
            }
        };
        Some(match kind {
            Scalar::I8 => i64::from(b[0] as i8),
            Scalar::U8 => i64::from(b[0]),
            Scalar::I16 => i64::from(i16::from_be_bytes(v2(b))),
            Scalar::U16 => i64::from(u16::from_be_bytes(v2(b))),
            Scalar::I32 => i64::from(i32::from_be_bytes(v4(b))),
            Scalar::U32 => i64::from(u32::from_be_bytes(v4(b))),
            Scalar::F32 | Scalar::F64 => return None,
        })
    }
}

fn read_binary<T: Real>(
    data: &[u8],
    elements: &[Element],
    xyz: [usize; 3],
    big: bool,
) -> Result<Vec<[T; 3]>, PlyError> {
    let mut cur = Cursor { data, pos: 0, big };
    let last = elements.len() - 1;
    let mut points = Vec::new();
    for (ei, el) in elements.iter().enumerate() {
        let truncated = |record| PlyError::Truncated {
            element: el.name.clone(),
            record,
            count: el.count,
        };
        let fixed = el.fixed_size();
        if let Some(size) = fixed {
            // Fixed-size records: check the whole element is present before allocating.
            let need = el
                .count
                .checked_mul(size as u64)
                .ok_or(PlyError::TooLarge {
                    what: "element size",
                })?;
            let avail = (data.len() - cur.pos) as u64;
            if need > avail {
                return Err(truncated(avail / (size.max(1) as u64)));
            }
            if ei != last {
                cur.pos += need as usize;
                continue;
            }
        }
        if ei == last {
            // At most one point per byte left (a record takes at least one byte when it is not
            // fixed-size; a fixed-size one was checked above).
            let cap = el.count.min((data.len() - cur.pos) as u64 + 1);
            points.reserve_exact(usize::try_from(cap).unwrap_or(0));
        }
        for r in 0..el.count {
            let mut p = [T::NAN; 3];
            for (pi, prop) in el.props.iter().enumerate() {
                match prop {
                    Property::Scalar { kind, .. } => {
                        if ei == last
                            && let Some(a) = xyz.iter().position(|&i| i == pi)
                        {
                            p[a] = T::from_f64(cur.float(*kind).ok_or_else(|| truncated(r))?);
                        } else {
                            cur.take(kind.size()).ok_or_else(|| truncated(r))?;
                        }
                    }
                    Property::List { count, item } => {
                        let n = cur.int(*count).ok_or_else(|| truncated(r))?;
                        if n < 0 {
                            return Err(PlyError::NegativeListCount {
                                element: el.name.clone(),
                                record: r,
                                value: n,
                            });
                        }
                        let bytes = (n as u64)
                            .checked_mul(item.size() as u64)
                            .and_then(|b| usize::try_from(b).ok())
                            .ok_or_else(|| truncated(r))?;
                        cur.take(bytes).ok_or_else(|| truncated(r))?;
                    }
                }
            }
            if ei == last {
                points.push(p);
            }
        }
    }
    Ok(points)
}

fn read_ascii<T: Real>(
    data: &[u8],
    elements: &[Element],
    xyz: [usize; 3],
) -> Result<Vec<[T; 3]>, PlyError> {
    // Non-UTF-8 bytes after the header cannot be numbers: cut the text there, and the first
    // record that needs them reports the truncation.
    let text = match std::str::from_utf8(data) {
        Ok(s) => s,
        Err(e) => std::str::from_utf8(&data[..e.valid_up_to()]).unwrap_or(""),
    };
    let mut tokens = text.split_ascii_whitespace();
    let last = elements.len() - 1;
    let mut points = Vec::new();
    for (ei, el) in elements.iter().enumerate() {
        if ei == last {
            // Each value takes at least two bytes.
            let cap = el
                .count
                .min((text.len() / (2 * el.props.len().max(1))) as u64 + 1);
            points.reserve_exact(usize::try_from(cap).unwrap_or(0));
        }
        if el.props.is_empty() {
            // No values to walk (the vertex element always has x y z, so this is not it).
            continue;
        }
        for r in 0..el.count {
            let mut next = || {
                tokens.next().ok_or_else(|| PlyError::Truncated {
                    element: el.name.clone(),
                    record: r,
                    count: el.count,
                })
            };
            let bad = |t: &str, kind: &'static str| PlyError::BadNumber {
                element: el.name.clone(),
                record: r,
                token: t.to_string(),
                kind,
            };
            let mut p = [T::NAN; 3];
            for (pi, prop) in el.props.iter().enumerate() {
                match prop {
                    Property::Scalar { .. } => {
                        let t = next()?;
                        if ei == last
                            && let Some(a) = xyz.iter().position(|&i| i == pi)
                        {
                            p[a] = T::from_f64(t.parse::<f64>().map_err(|_| bad(t, "number"))?);
                        }
                    }
                    Property::List { .. } => {
                        let t = next()?;
                        let n: i64 = t.parse().map_err(|_| bad(t, "list count"))?;
                        if n < 0 {
                            return Err(PlyError::NegativeListCount {
                                element: el.name.clone(),
                                record: r,
                                value: n,
                            });
                        }
                        for _ in 0..n {
                            next()?;
                        }
                    }
                }
            }
            if ei == last {
                points.push(p);
            }
        }
    }
    Ok(points)
}

/// Writes `cloud` as PLY with one `vertex` element of `x y z` (`float` for `f32`, `double`
/// for `f64`, as Open3D writes double clouds). The organization is not kept (PLY has none).
///
/// # Errors
/// The writer's I/O errors.
pub fn write_ply<T: Real, W: Write>(
    cloud: &PointCloud<T>,
    encoding: PlyEncoding,
    out: &mut W,
) -> io::Result<()> {
    let format = match encoding {
        PlyEncoding::Ascii => "ascii",
        PlyEncoding::BinaryLittleEndian => "binary_little_endian",
        PlyEncoding::BinaryBigEndian => "binary_big_endian",
    };
    let t = T::PLY_NAME;
    write!(
        out,
        "ply\nformat {format} 1.0\ncomment written by omav-perception\nelement vertex {}\n\
         property {t} x\nproperty {t} y\nproperty {t} z\nend_header\n",
        cloud.len()
    )?;
    match encoding {
        PlyEncoding::Ascii => {
            let mut buf = String::new();
            for p in cloud.points() {
                buf.clear();
                for (k, c) in p.iter().enumerate() {
                    if k > 0 {
                        buf.push(' ');
                    }
                    crate::pcd::push_ascii(&mut buf, c.to_f64(), T::SIZE);
                }
                buf.push('\n');
                out.write_all(buf.as_bytes())?;
            }
        }
        PlyEncoding::BinaryLittleEndian | PlyEncoding::BinaryBigEndian => {
            let mut buf = Vec::with_capacity(cloud.len() * 3 * T::SIZE);
            for p in cloud.points() {
                for c in p {
                    if encoding == PlyEncoding::BinaryBigEndian {
                        c.put_be(&mut buf);
                    } else {
                        c.put_le(&mut buf);
                    }
                }
            }
            out.write_all(&buf)?;
        }
    }
    Ok(())
}
