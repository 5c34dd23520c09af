//! PCD, the Point Cloud Library's format (v0.5 to v0.7): `ascii`, `binary` and
//! `binary_compressed` (LZF).
//!
//! Layout: a text header (`VERSION`, `FIELDS`, `SIZE`, `TYPE`, `COUNT`, `WIDTH`, `HEIGHT`,
//! `VIEWPOINT`, `POINTS`, `DATA`), then the data. `binary` stores points one after the other
//! (array of structures), `binary_compressed` stores a `u32` compressed size, a `u32`
//! uncompressed size and an LZF block that holds each field for all points in turn
//! (structure of arrays). Values are little-endian. The reader takes `x y z` (TYPE `F`,
//! SIZE 4 or 8, COUNT 1) and skips every other field by its `SIZE * COUNT`; it keeps
//! `WIDTH x HEIGHT` and NaN points in place.
//!
//! Every count in the header is checked against the bytes present before anything is
//! allocated, so a lying header is an error, not a panic or a huge allocation.

use std::io::{self, Write};

use crate::cloud::{PointCloud, Real};
use crate::error::PcdError;
use crate::lzf;

/// The data encodings of PCD.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PcdEncoding {
    /// One text line per point.
    Ascii,
    /// Raw little-endian points, one after the other.
    Binary,
    /// LZF-compressed fields, one field for all points after the other.
    BinaryCompressed,
}

#[derive(Debug)]
struct Field {
    name: String,
    size: usize,
    kind: char,
    count: usize,
}

#[derive(Debug)]
struct Header {
    fields: Vec<Field>,
    width: usize,
    height: usize,
    points: usize,
    viewpoint: [f64; 3],
    encoding: PcdEncoding,
    /// Header lines (for line numbers in ASCII data errors).
    lines: usize,
}

/// Splits the next line off `bytes[*pos..]` (without `\n` and a trailing `\r`).
fn next_line<'a>(bytes: &'a [u8], pos: &mut usize) -> Option<&'a [u8]> {
    if *pos >= bytes.len() {
        return None;
    }
    let rest = &bytes[*pos..];
    let (line, adv) = match rest.iter().position(|&b| b == b'\n') {
        Some(i) => (&rest[..i], i + 1),
        None => (rest, rest.len()),
    };
    *pos += adv;
    Some(line.strip_suffix(b"\r").unwrap_or(line))
}

fn parse_list<V: std::str::FromStr>(
    key: &'static str,
    tokens: &[&str],
) -> Result<Vec<V>, PcdError> {
    tokens
        .iter()
        .map(|t| {
            t.parse::<V>().map_err(|_| PcdError::BadValue {
                key,
                value: (*t).to_string(),
            })
        })
        .collect()
}

fn parse_one<V: std::str::FromStr>(key: &'static str, tokens: &[&str]) -> Result<V, PcdError> {
    match tokens {
        [t] => t.parse::<V>().map_err(|_| PcdError::BadValue {
            key,
            value: (*t).to_string(),
        }),
        _ => Err(PcdError::BadValue {
            key,
            value: tokens.join(" "),
        }),
    }
}

fn parse_header(bytes: &[u8], pos: &mut usize) -> Result<Header, PcdError> {
    let mut names: Option<Vec<String>> = None;
    let mut sizes: Option<Vec<usize>> = None;
    let mut kinds: Option<Vec<char>> = None;
    let mut counts: Option<Vec<usize>> = None;
    let mut width: Option<u64> = None;
    let mut height: Option<u64> = None;
    let mut points: Option<u64> = None;
    let mut viewpoint: Option<[f64; 3]> = None;
    let mut version_seen = false;
    let mut line_no = 0usize;
    let encoding = loop {
        let Some(raw) = next_line(bytes, pos) else {
            return Err(PcdError::MissingData);
        };
        line_no += 1;
        let line = std::str::from_utf8(raw)
            .ok()
            .filter(|s| s.is_ascii())
            .ok_or(PcdError::NotText { line: line_no })?;
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let tokens: Vec<&str> = line.split_ascii_whitespace().collect();
        let (key, vals) = (tokens[0].to_ascii_uppercase(), &tokens[1..]);
        let dup = |seen: bool| {
            if seen {
                Err(PcdError::DuplicateKey {
                    key: key.clone(),
                    line: line_no,
                })
            } else {
                Ok(())
            }
        };
        match key.as_str() {
            "VERSION" => {
                dup(version_seen)?;
                version_seen = true;
            }
            "FIELDS" | "COLUMNS" => {
                dup(names.is_some())?;
                if vals.is_empty() {
                    return Err(PcdError::BadValue {
                        key: "FIELDS",
                        value: String::new(),
                    });
                }
                names = Some(vals.iter().map(|s| (*s).to_string()).collect());
            }
            "SIZE" => {
                dup(sizes.is_some())?;
                sizes = Some(parse_list("SIZE", vals)?);
            }
            "TYPE" => {
                dup(kinds.is_some())?;
                let mut k = Vec::with_capacity(vals.len());
                for v in vals {
                    let mut chars = v.chars();
                    match (chars.next(), chars.next()) {
                        (Some(c @ ('I' | 'U' | 'F' | 'i' | 'u' | 'f')), None) => {
                            k.push(c.to_ascii_uppercase())
                        }
                        _ => {
                            return Err(PcdError::BadValue {
                                key: "TYPE",
                                value: (*v).to_string(),
                            });
                        }
                    }
                }
                kinds = Some(k);
            }
            "COUNT" => {
                dup(counts.is_some())?;
                counts = Some(parse_list("COUNT", vals)?);
            }
            "WIDTH" => {
                dup(width.is_some())?;
                width = Some(parse_one("WIDTH", vals)?);
            }
            "HEIGHT" => {
                dup(height.is_some())?;
                height = Some(parse_one("HEIGHT", vals)?);
            }
            "POINTS" => {
                dup(points.is_some())?;
                points = Some(parse_one("POINTS", vals)?);
            }
            "VIEWPOINT" => {
                dup(viewpoint.is_some())?;
                let v: Vec<f64> = parse_list("VIEWPOINT", vals)?;
                if v.len() != 7 || v.iter().any(|x| !x.is_finite()) {
                    return Err(PcdError::BadValue {
                        key: "VIEWPOINT",
                        value: vals.join(" "),
                    });
                }
                viewpoint = Some([v[0], v[1], v[2]]);
            }
            "DATA" => {
                break match parse_one::<String>("DATA", vals)?
                    .to_ascii_lowercase()
                    .as_str()
                {
                    "ascii" => PcdEncoding::Ascii,
                    "binary" => PcdEncoding::Binary,
                    "binary_compressed" => PcdEncoding::BinaryCompressed,
                    other => {
                        return Err(PcdError::UnknownEncoding {
                            found: other.to_string(),
                        });
                    }
                };
            }
            _ => {
                return Err(PcdError::UnknownKey {
                    key: tokens[0].to_string(),
                    line: line_no,
                });
            }
        }
    };
    let names = names.ok_or(PcdError::MissingKey { key: "FIELDS" })?;
    let n = names.len();
    let sizes = sizes.ok_or(PcdError::MissingKey { key: "SIZE" })?;
    let kinds = kinds.ok_or(PcdError::MissingKey { key: "TYPE" })?;
    let counts = counts.unwrap_or_else(|| vec![1; n]);
    for (key, found) in [
        ("SIZE", sizes.len()),
        ("TYPE", kinds.len()),
        ("COUNT", counts.len()),
    ] {
        if found != n {
            return Err(PcdError::LengthMismatch {
                key,
                expected: n,
                found,
            });
        }
    }
    let mut fields = Vec::with_capacity(n);
    for (((name, size), kind), count) in names.into_iter().zip(sizes).zip(kinds).zip(counts) {
        let ok_size = match kind {
            'F' => size == 4 || size == 8,
            _ => matches!(size, 1 | 2 | 4 | 8),
        };
        if !ok_size || count == 0 {
            return Err(PcdError::BadField {
                field: name,
                size,
                kind,
                count,
            });
        }
        fields.push(Field {
            name,
            size,
            kind,
            count,
        });
    }
    let width = width.ok_or(PcdError::MissingKey { key: "WIDTH" })?;
    // PCD v0.5 files may lack HEIGHT: one row then.
    let height = height.unwrap_or(1);
    let total = width.checked_mul(height).ok_or(PcdError::TooLarge {
        what: "WIDTH x HEIGHT",
    })?;
    let points = points.unwrap_or(total);
    if points != total {
        return Err(PcdError::PointsMismatch {
            points,
            width,
            height,
        });
    }
    let to_usize = |v: u64, what| usize::try_from(v).map_err(|_| PcdError::TooLarge { what });
    Ok(Header {
        fields,
        width: to_usize(width, "WIDTH")?,
        height: to_usize(height, "HEIGHT")?,
        points: to_usize(points, "POINTS")?,
        viewpoint: viewpoint.unwrap_or([0.0; 3]),
        encoding,
        lines: line_no,
    })
}

/// Where a coordinate sits: byte offset in a binary point, token index in an ASCII line,
/// field index, and its size.
#[derive(Debug, Clone, Copy)]
struct Coord {
    byte: usize,
    token: usize,
    field: usize,
    size: usize,
}

fn locate(fields: &[Field]) -> Result<[Coord; 3], PcdError> {
    let mut out = [None; 3];
    let (mut byte, mut token) = (0usize, 0usize);
    for (i, f) in fields.iter().enumerate() {
        if let Some(axis) = ["x", "y", "z"].iter().position(|n| *n == f.name) {
            // The first field of a name wins, as in PCL.
            if out[axis].is_none() {
                if f.kind != 'F' || f.count != 1 {
                    return Err(PcdError::CoordinateNotFloat {
                        field: ["x", "y", "z"][axis],
                        size: f.size,
                        kind: f.kind,
                        count: f.count,
                    });
                }
                out[axis] = Some(Coord {
                    byte,
                    token,
                    field: i,
                    size: f.size,
                });
            }
        }
        byte = f
            .size
            .checked_mul(f.count)
            .and_then(|b| byte.checked_add(b))
            .ok_or(PcdError::TooLarge { what: "point size" })?;
        token = token.checked_add(f.count).ok_or(PcdError::TooLarge {
            what: "values per point",
        })?;
    }
    let get = |i: usize| {
        out[i].ok_or(PcdError::MissingCoordinate {
            field: ["x", "y", "z"][i],
        })
    };
    Ok([get(0)?, get(1)?, get(2)?])
}

#[inline]
fn read_float<T: Real>(b: &[u8], size: usize) -> T {
    if size == 4 {
        let mut a = [0u8; 4];
        a.copy_from_slice(&b[..4]);
        T::from_f64(f64::from(f32::from_le_bytes(a)))
    } else {
        let mut a = [0u8; 8];
        a.copy_from_slice(&b[..8]);
        T::from_f64(f64::from_le_bytes(a))
    }
}

/// Reads a PCD file from its bytes.
///
/// # Errors
/// [`PcdError`] naming what is wrong with the header or the data.
///
/// # Example
/// ```
/// use omav_perception::pcd::read_pcd;
///
/// let text = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n\
///             WIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n1 2 3\nnan nan nan\n";
/// let cloud = read_pcd::<f64>(text.as_bytes()).unwrap();
/// assert_eq!(cloud.len(), 2);
/// assert_eq!(cloud.points()[0], [1.0, 2.0, 3.0]);
/// assert!(cloud.points()[1][0].is_nan());
/// // A header that promises more points than the data holds is an error.
/// let lying = text.replace("WIDTH 2", "WIDTH 3").replace("POINTS 2", "POINTS 3");
/// assert!(read_pcd::<f64>(lying.as_bytes()).is_err());
/// ```
pub fn read_pcd<T: Real>(bytes: &[u8]) -> Result<PointCloud<T>, PcdError> {
    let mut pos = 0usize;
    let h = parse_header(bytes, &mut pos)?;
    let coords = locate(&h.fields)?;
    let data = &bytes[pos..];
    let point_size: usize = h.fields.iter().map(|f| f.size * f.count).sum();
    let needed = (h.points as u64)
        .checked_mul(point_size as u64)
        .ok_or(PcdError::TooLarge { what: "data size" })?;
    let points = match h.encoding {
        PcdEncoding::Binary => {
            if (data.len() as u64) < needed {
                return Err(PcdError::Truncated {
                    encoding: "binary",
                    needed,
                    found: data.len() as u64,
                });
            }
            // `needed <= data.len()` and a point is at least 12 bytes: the allocation is bounded
            // by the file.
            let mut pts = Vec::with_capacity(h.points);
            for rec in data.chunks_exact(point_size).take(h.points) {
                pts.push(coords.map(|c| read_float::<T>(&rec[c.byte..], c.size)));
            }
            pts
        }
        PcdEncoding::BinaryCompressed => read_compressed(data, &h, &coords, needed)?,
        PcdEncoding::Ascii => read_ascii(data, &h, &coords)?,
    };
    Ok(PointCloud::organized(h.width, h.height, points)
        .map_err(|_| PcdError::TooLarge {
            what: "WIDTH x HEIGHT",
        })?
        .with_sensor_origin_m(h.viewpoint))
}

fn read_compressed<T: Real>(
    data: &[u8],
    h: &Header,
    coords: &[Coord; 3],
    needed: u64,
) -> Result<Vec<[T; 3]>, PcdError> {
    let head = data.get(..8).ok_or(PcdError::Truncated {
        encoding: "binary_compressed",
        needed: 8,
        found: data.len() as u64,
    })?;
    let compressed = u64::from(u32::from_le_bytes([head[0], head[1], head[2], head[3]]));
    let uncompressed = u64::from(u32::from_le_bytes([head[4], head[5], head[6], head[7]]));
    if uncompressed != needed {
        return Err(PcdError::CompressedSizeMismatch {
            declared: uncompressed,
            needed,
        });
    }
    if 8 + compressed > data.len() as u64 {
        return Err(PcdError::Truncated {
            encoding: "binary_compressed",
            needed: 8 + compressed,
            found: data.len() as u64,
        });
    }
    if uncompressed > compressed.saturating_mul(lzf::MAX_RATIO) {
        return Err(PcdError::ImpossibleRatio {
            compressed,
            uncompressed,
        });
    }
    // Both sizes are now bounded by the file length (times 88 for the output).
    let block = &data[8..8 + compressed as usize];
    let mut raw = Vec::new();
    lzf::decompress(block, uncompressed as usize, &mut raw).map_err(PcdError::Lzf)?;
    let n = h.points;
    // Start of each coordinate's block: the fields before it, for all points.
    let starts = coords.map(|c| {
        let before: usize = h.fields[..c.field].iter().map(|f| f.size * f.count).sum();
        before * n
    });
    let mut pts = Vec::with_capacity(n);
    for i in 0..n {
        let mut p = [T::NAN; 3];
        for a in 0..3 {
            let at = starts[a] + i * coords[a].size;
            p[a] = read_float::<T>(&raw[at..], coords[a].size);
        }
        pts.push(p);
    }
    Ok(pts)
}

fn read_ascii<T: Real>(
    data: &[u8],
    h: &Header,
    coords: &[Coord; 3],
) -> Result<Vec<[T; 3]>, PcdError> {
    let ntok: usize = h.fields.iter().map(|f| f.count).sum();
    // Each value takes at least two bytes ("0 "): bound the reservation by the data.
    let mut pts = Vec::with_capacity(h.points.min(data.len() / (2 * ntok).max(1) + 1));
    let mut pos = 0usize;
    let mut line_no = h.lines;
    while let Some(raw) = next_line(data, &mut pos) {
        line_no += 1;
        let line = std::str::from_utf8(raw).map_err(|_| PcdError::NotText { line: line_no })?;
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        if pts.len() == h.points {
            return Err(PcdError::ExtraData {
                line: line_no,
                expected: h.points as u64,
            });
        }
        let mut p = [T::NAN; 3];
        let mut found = 0usize;
        for (k, tok) in line.split_ascii_whitespace().enumerate() {
            found += 1;
            for a in 0..3 {
                if coords[a].token == k {
                    let v: f64 = tok.parse().map_err(|_| PcdError::BadNumber {
                        line: line_no,
                        field: ["x", "y", "z"][a],
                        token: tok.to_string(),
                    })?;
                    p[a] = T::from_f64(v);
                }
            }
        }
        if found != ntok {
            return Err(PcdError::TokenCount {
                line: line_no,
                expected: ntok,
                found,
            });
        }
        pts.push(p);
    }
    if pts.len() != h.points {
        return Err(PcdError::TooFewPoints {
            expected: h.points as u64,
            found: pts.len() as u64,
        });
    }
    Ok(pts)
}

/// Writes `cloud` as PCD v0.7 with fields `x y z` (SIZE 4 for `f32`, 8 for `f64`), its
/// `WIDTH`/`HEIGHT`, and its sensor origin as `VIEWPOINT`, in the layout PCL writes.
///
/// # Errors
/// The writer's I/O errors; `InvalidInput` when a compressed block exceeds 4 GiB.
pub fn write_pcd<T: Real, W: Write>(
    cloud: &PointCloud<T>,
    encoding: PcdEncoding,
    out: &mut W,
) -> io::Result<()> {
    let s = T::SIZE;
    let o = cloud.sensor_origin_m();
    let data = match encoding {
        PcdEncoding::Ascii => "ascii",
        PcdEncoding::Binary => "binary",
        PcdEncoding::BinaryCompressed => "binary_compressed",
    };
    write!(
        out,
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE {s} {s} {s}\n\
         TYPE F F F\nCOUNT 1 1 1\nWIDTH {}\nHEIGHT {}\nVIEWPOINT {} {} {} 1 0 0 0\nPOINTS {}\nDATA {data}\n",
        cloud.width(),
        cloud.height(),
        o[0],
        o[1],
        o[2],
        cloud.len()
    )?;
    match encoding {
        PcdEncoding::Ascii => {
            let mut buf = String::new();
            for p in cloud.points() {
                buf.clear();
                for (k, c) in p.iter().enumerate() {
                    if k > 0 {
                        buf.push(' ');
                    }
                    push_ascii(&mut buf, c.to_f64(), T::SIZE);
                }
                buf.push('\n');
                out.write_all(buf.as_bytes())?;
            }
        }
        PcdEncoding::Binary => {
            let mut buf = Vec::with_capacity(cloud.len() * 3 * s);
            for p in cloud.points() {
                for c in p {
                    c.put_le(&mut buf);
                }
            }
            out.write_all(&buf)?;
        }
        PcdEncoding::BinaryCompressed => {
            let mut raw = Vec::with_capacity(cloud.len() * 3 * s);
            for a in 0..3 {
                for p in cloud.points() {
                    p[a].put_le(&mut raw);
                }
            }
            let packed = lzf::compress(&raw);
            let too_big = || {
                io::Error::new(
                    io::ErrorKind::InvalidInput,
                    "PCD compressed block over 4 GiB",
                )
            };
            let c = u32::try_from(packed.len()).map_err(|_| too_big())?;
            let u = u32::try_from(raw.len()).map_err(|_| too_big())?;
            out.write_all(&c.to_le_bytes())?;
            out.write_all(&u.to_le_bytes())?;
            out.write_all(&packed)?;
        }
    }
    Ok(())
}

/// Shortest text that reads back to the same value (`nan` for NaN, as PCL writes).
pub(crate) fn push_ascii(buf: &mut String, v: f64, size: usize) {
    use std::fmt::Write as _;
    if v.is_nan() {
        buf.push_str("nan");
    } else if size == 4 {
        let _ = write!(buf, "{}", v as f32);
    } else {
        let _ = write!(buf, "{v}");
    }
}
