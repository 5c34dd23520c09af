//! The PCD and PLY readers: round trips through the writers for every encoding and both
//! float widths, hand-written files in the exact layouts PCL and Open3D write (padding and
//! extra fields, organized clouds with NaN, double coordinates, faces and lists), and
//! truncated, garbage and lying headers rejected with the error naming what is wrong.

use omav_perception::{
    PcdEncoding, PcdError, PlyEncoding, PlyError, PointCloud, ReadError, Real, read_cloud,
    read_pcd, read_ply, write_pcd, write_ply,
};

fn same<T: Real>(a: &[[T; 3]], b: &[[T; 3]]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(p, q)| {
            p.iter().zip(q).all(|(x, y)| {
                let (x, y) = (x.to_f64(), y.to_f64());
                x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan())
            })
        })
}

fn organized<T: Real>() -> PointCloud<T> {
    let mut pts = Vec::new();
    for v in 0..7 {
        for u in 0..11 {
            if (u * 7 + v) % 5 == 0 {
                pts.push([T::NAN; 3]);
            } else {
                let x = (u as f64 - 5.0) * 0.0123456789;
                pts.push([
                    T::from_f64(x),
                    T::from_f64(v as f64 * -0.01 + 1e-7),
                    T::from_f64(0.5 + x * x / 3.0),
                ]);
            }
        }
    }
    PointCloud::organized(11, 7, pts)
        .unwrap()
        .with_sensor_origin_m([0.03, -0.01, 0.25])
}

fn pcd_round_trip<T: Real>() {
    let c = organized::<T>();
    for enc in [
        PcdEncoding::Ascii,
        PcdEncoding::Binary,
        PcdEncoding::BinaryCompressed,
    ] {
        let mut bytes = Vec::new();
        write_pcd(&c, enc, &mut bytes).unwrap();
        let back = read_pcd::<T>(&bytes).unwrap();
        assert_eq!((back.width(), back.height()), (11, 7), "{enc:?}");
        assert!(same(back.points(), c.points()), "{enc:?}");
        assert_eq!(back.sensor_origin_m(), c.sensor_origin_m());
        let auto = read_cloud::<T>(&bytes).unwrap();
        assert!(same(auto.points(), c.points()));
    }
}

fn ply_round_trip<T: Real>() {
    let c = organized::<T>();
    for enc in [
        PlyEncoding::Ascii,
        PlyEncoding::BinaryLittleEndian,
        PlyEncoding::BinaryBigEndian,
    ] {
        let mut bytes = Vec::new();
        write_ply(&c, enc, &mut bytes).unwrap();
        let back = read_ply::<T>(&bytes).unwrap();
        assert_eq!((back.width(), back.height()), (77, 1), "{enc:?}");
        assert!(same(back.points(), c.points()), "{enc:?}");
        assert!(same(read_cloud::<T>(&bytes).unwrap().points(), c.points()));
    }
}

#[test]
fn round_trips_for_every_encoding_and_width() {
    pcd_round_trip::<f32>();
    pcd_round_trip::<f64>();
    ply_round_trip::<f32>();
    ply_round_trip::<f64>();
    // A double file read into f32 rounds to nearest.
    let mut bytes = Vec::new();
    write_pcd(&organized::<f64>(), PcdEncoding::Binary, &mut bytes).unwrap();
    let narrow = read_pcd::<f32>(&bytes).unwrap();
    assert!((f64::from(narrow.points()[1][0]) - organized::<f64>().points()[1][0]).abs() < 1e-8);
}

#[test]
fn file_round_trip_and_missing_file() {
    let dir = std::env::temp_dir().join(format!("omav-perception-readers-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("frame.pcd");
    let mut f = std::fs::File::create(&path).unwrap();
    write_pcd(&organized::<f32>(), PcdEncoding::BinaryCompressed, &mut f).unwrap();
    drop(f);
    let back = omav_perception::read_file::<f32>(&path).unwrap();
    assert!(same(back.points(), organized::<f32>().points()));
    let missing = omav_perception::read_file::<f32>(dir.join("nope.pcd")).unwrap_err();
    assert!(matches!(missing, ReadError::Io { .. }));
    assert!(missing.to_string().contains("nope.pcd"));
    std::fs::remove_dir_all(&dir).unwrap();
}

fn f32s(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// PCL 1.7's PointXYZI: padding fields `_` (SIZE 1 COUNT 4 and COUNT 12) around intensity,
/// 32 bytes per point, an organized 2 x 2 cloud with one NaN point, binary.
#[test]
fn pcl_padded_binary_organized() {
    let mut bytes = b"# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z _ intensity _\n\
SIZE 4 4 4 1 4 1\nTYPE F F F U F U\nCOUNT 1 1 1 4 1 12\nWIDTH 2\nHEIGHT 2\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\nDATA binary\n"
        .to_vec();
    let pts = [
        [0.1f32, 0.2, 0.9],
        [f32::NAN; 3],
        [-0.1, 0.2, 1.1],
        [0.0, -0.2, 1.0],
    ];
    for (k, p) in pts.iter().enumerate() {
        bytes.extend(f32s(p));
        bytes.extend([0xAA; 4]);
        bytes.extend(f32s(&[100.0 + k as f32]));
        bytes.extend([0xBB; 12]);
    }
    let c = read_pcd::<f32>(&bytes).unwrap();
    assert_eq!((c.width(), c.height()), (2, 2));
    assert!(c.is_organized());
    assert!(same(c.points(), &pts));
    assert_eq!(c.get(0, 1), Some(pts[2]));
    assert_eq!(c.finite_count(), 3);
}

/// PCL ascii (it writes `nan` for no return) with an rgb field and a COUNT 3 normal.
#[test]
fn pcl_ascii_with_extra_fields() {
    let text = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z rgb normal\n\
SIZE 4 4 4 4 4\nTYPE F F F U F\nCOUNT 1 1 1 1 3\nWIDTH 3\nHEIGHT 1\nVIEWPOINT 0.5 0 0 1 0 0 0\nPOINTS 3\nDATA ascii\n\
0.1 0.2 1.5 4278190335 0 0 -1\nnan nan nan 0 nan nan nan\n-0.25 3e-2 1.25e0 16711680 0 0.70710677 -0.70710677\n";
    let c = read_pcd::<f64>(text.as_bytes()).unwrap();
    assert_eq!(c.len(), 3);
    // ASCII values are parsed as decimals, without a detour through f32.
    assert_eq!(c.points()[0], [0.1, 0.2, 1.5]);
    assert!(c.points()[1][2].is_nan());
    assert_eq!(c.points()[2], [-0.25, 0.03, 1.25]);
    assert_eq!(c.sensor_origin_m(), [0.5, 0.0, 0.0]);
}

/// PCL binary_compressed: a u32 compressed size, a u32 uncompressed size, then LZF of the
/// fields one after the other (x of all points, then y, then z, then intensity). The LZF
/// stream here is written by hand: literal runs only (control byte = length - 1), which is
/// valid LZF, plus a back reference.
#[test]
fn pcl_binary_compressed_by_hand() {
    let xs = [0.5f32, -0.5, 0.0];
    let ys = [0.25f32, 0.25, f32::NAN];
    let zs = [1.0f32, 1.0, 2.0];
    let is = [7.0f32, 8.0, 9.0];
    let mut raw = Vec::new();
    for block in [&xs, &ys, &zs, &is] {
        raw.extend(f32s(block));
    }
    let mut lzf = Vec::new();
    for chunk in raw.chunks(32) {
        lzf.push((chunk.len() - 1) as u8);
        lzf.extend_from_slice(chunk);
    }
    let mut bytes = b"# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\n\
TYPE F F F F\nCOUNT 1 1 1 1\nWIDTH 3\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA binary_compressed\n"
        .to_vec();
    bytes.extend((lzf.len() as u32).to_le_bytes());
    bytes.extend((raw.len() as u32).to_le_bytes());
    bytes.extend(&lzf);
    let c = read_pcd::<f32>(&bytes).unwrap();
    assert!(same(
        c.points(),
        &[[0.5, 0.25, 1.0], [-0.5, 0.25, 1.0], [0.0, f32::NAN, 2.0]]
    ));

    // All-zero points: a literal run of one zero byte, then a back reference of distance 1
    // and length 47 (control 7 << 5, extension 47 - 2 - 7, distance - 1 = 0).
    let mut zero = b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 4\nHEIGHT 1\nPOINTS 4\nDATA binary_compressed\n".to_vec();
    let stream = [0u8, 0, 0xE0, 47 - 2 - 7, 0x00];
    zero.extend(5u32.to_le_bytes());
    zero.extend(48u32.to_le_bytes());
    zero.extend(stream);
    let c = read_pcd::<f64>(&zero).unwrap();
    assert_eq!(c.points(), &[[0.0; 3]; 4]);
}

/// Open3D's PCD: `WIDTH n HEIGHT 1` (unorganized) with NaN points kept in order, and its
/// `rgb` packed as a float.
#[test]
fn open3d_pcd_layout() {
    let mut bytes = b"# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\n\
TYPE F F F F\nCOUNT 1 1 1 1\nWIDTH 4\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\nDATA binary\n"
        .to_vec();
    let pts = [
        [0.0f32, 0.0, 1.0],
        [f32::NAN; 3],
        [0.1, 0.0, 1.0],
        [0.0, 0.1, 1.0],
    ];
    for p in &pts {
        bytes.extend(f32s(p));
        bytes.extend(f32s(&[f32::from_bits(0x00FF_8040)]));
    }
    let c = read_pcd::<f32>(&bytes).unwrap();
    assert!(!c.is_organized());
    assert_eq!((c.width(), c.height()), (4, 1));
    assert!(same(c.points(), &pts));
}

/// Open3D's PLY: binary little endian, coordinates as double, then normals and colours.
#[test]
fn open3d_ply_layout() {
    let mut bytes = b"ply\nformat binary_little_endian 1.0\ncomment Created by Open3D\nelement vertex 3\n\
property double x\nproperty double y\nproperty double z\nproperty double nx\nproperty double ny\nproperty double nz\n\
property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
        .to_vec();
    let pts = [
        [0.125f64, -0.5, 1.0000000001],
        [1e-9, 2.0, 3.0],
        [-1.0, -2.0, 0.75],
    ];
    for p in &pts {
        for v in p {
            bytes.extend(v.to_le_bytes());
        }
        for v in [0.0f64, 0.0, -1.0] {
            bytes.extend(v.to_le_bytes());
        }
        bytes.extend([255u8, 128, 0]);
    }
    let c = read_ply::<f64>(&bytes).unwrap();
    assert_eq!(c.points(), &pts);
}

/// A mesh, big endian, with the face element (lists) before the vertices and a list
/// property inside the vertex element, `float32` spelling of the type.
#[test]
fn ply_lists_and_elements_before_the_vertices() {
    let mut bytes = b"ply\r\nformat binary_big_endian 1.0\r\nobj_info generated by hand\r\nelement face 2\r\n\
property list uchar int vertex_indices\r\nproperty uchar flags\r\nelement vertex 2\r\nproperty float32 z\r\n\
property list ushort short tags\r\nproperty float32 x\r\nproperty float32 y\r\nelement edge 1\r\nproperty int v1\r\nend_header\r\n"
        .to_vec();
    // Faces: 3 indices + flag, then 4 indices + flag.
    bytes.push(3);
    for i in [0i32, 1, 2] {
        bytes.extend(i.to_be_bytes());
    }
    bytes.push(1);
    bytes.push(4);
    for i in [0i32, 1, 2, 3] {
        bytes.extend(i.to_be_bytes());
    }
    bytes.push(0);
    // Vertices: z, tags (2 then 0 items), x, y.
    bytes.extend(1.5f32.to_be_bytes());
    bytes.extend(2u16.to_be_bytes());
    bytes.extend([0, 1, 0, 2]);
    bytes.extend(0.25f32.to_be_bytes());
    bytes.extend((-0.25f32).to_be_bytes());
    bytes.extend(2.5f32.to_be_bytes());
    bytes.extend(0u16.to_be_bytes());
    bytes.extend(1.0f32.to_be_bytes());
    bytes.extend(2.0f32.to_be_bytes());
    // (the edge element is not read)
    let c = read_ply::<f32>(&bytes).unwrap();
    assert_eq!(c.points(), &[[0.25, -0.25, 1.5], [1.0, 2.0, 2.5]]);

    let text = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
property list uchar float extra\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n\
0 0 1 2 9 9\n0.5 0 1 0\nnan 0 inf 1 -3\n3 0 1 2\n";
    let c = read_ply::<f64>(text.as_bytes()).unwrap();
    assert_eq!(c.points()[..2], [[0.0, 0.0, 1.0], [0.5, 0.0, 1.0]]);
    assert!(c.points()[2][0].is_nan() && c.points()[2][2] == f64::INFINITY);
}

fn pcd_err(text: &str) -> PcdError {
    read_pcd::<f64>(text.as_bytes()).unwrap_err()
}

const HEAD: &str = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n";

#[test]
fn bad_pcd_headers_are_named_errors() {
    let ok = format!("{HEAD}WIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n0 0 1\n");
    assert!(read_pcd::<f64>(ok.as_bytes()).is_ok());
    assert_eq!(
        pcd_err(&ok.replace("POINTS 1", "POINTS 2")),
        PcdError::PointsMismatch {
            points: 2,
            width: 1,
            height: 1
        }
    );
    assert_eq!(
        pcd_err(&ok.replace("DATA ascii\n0 0 1\n", "")),
        PcdError::MissingData
    );
    assert_eq!(
        pcd_err(&ok.replace("FIELDS x y z", "FIELDS x y q")),
        PcdError::MissingCoordinate { field: "z" }
    );
    assert_eq!(
        pcd_err(&ok.replace("TYPE F F F", "TYPE F F U")),
        PcdError::CoordinateNotFloat {
            field: "z",
            size: 4,
            kind: 'U',
            count: 1
        }
    );
    assert_eq!(
        pcd_err(&ok.replace("SIZE 4 4 4", "SIZE 4 4")),
        PcdError::LengthMismatch {
            key: "SIZE",
            expected: 3,
            found: 2
        }
    );
    assert!(matches!(
        pcd_err(&ok.replace("SIZE 4 4 4", "SIZE 4 4 3")),
        PcdError::BadField { size: 3, .. }
    ));
    assert!(matches!(
        pcd_err(&ok.replace("COUNT 1 1 1", "COUNT 1 1 0")),
        PcdError::BadField { count: 0, .. }
    ));
    assert!(matches!(
        pcd_err(&ok.replace("WIDTH 1", "WIDTH -1")),
        PcdError::BadValue { key: "WIDTH", .. }
    ));
    assert!(matches!(
        pcd_err(&ok.replace("WIDTH 1", "WIDTH 1\nWIDTH 1")),
        PcdError::DuplicateKey { .. }
    ));
    assert!(matches!(
        pcd_err(&ok.replace("VERSION 0.7", "COLOR 0.7")),
        PcdError::UnknownKey { line: 1, .. }
    ));
    assert!(matches!(
        pcd_err(&ok.replace("DATA ascii", "DATA zip")),
        PcdError::UnknownEncoding { .. }
    ));
    assert!(matches!(
        pcd_err(&ok.replace("TYPE F F F\n", "")),
        PcdError::MissingKey { key: "TYPE" }
    ));
    assert!(matches!(
        pcd_err(&ok.replace(
            "WIDTH 1\nHEIGHT 1\nPOINTS 1",
            "WIDTH 4294967296\nHEIGHT 4294967296"
        )),
        PcdError::TooLarge { .. }
    ));
    assert!(matches!(
        pcd_err(&ok.replace("VERSION 0.7", "VERSION 0.7 \u{e9}")),
        PcdError::NotText { line: 1 }
    ));
}

#[test]
fn bad_pcd_data_is_a_named_error() {
    let ascii = format!("{HEAD}WIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n0 0 1\n0 0 2\n");
    assert_eq!(
        pcd_err(&ascii.replace("0 0 2\n", "")),
        PcdError::TooFewPoints {
            expected: 2,
            found: 1
        }
    );
    assert_eq!(
        pcd_err(&ascii.replace("0 0 2", "0 0")),
        PcdError::TokenCount {
            line: 11,
            expected: 3,
            found: 2
        }
    );
    assert!(matches!(
        pcd_err(&ascii.replace("0 0 2", "0 zero 2")),
        PcdError::BadNumber {
            line: 11,
            field: "y",
            ..
        }
    ));
    assert!(matches!(
        pcd_err(&format!("{ascii}1 1 1\n")),
        PcdError::ExtraData { line: 12, .. }
    ));

    // A binary file that claims 4e9 points is rejected before any allocation.
    let mut bin =
        format!("{HEAD}WIDTH 4000000000\nHEIGHT 1\nPOINTS 4000000000\nDATA binary\n").into_bytes();
    bin.extend(f32s(&[0.0, 0.0, 1.0]));
    assert_eq!(
        read_pcd::<f32>(&bin).unwrap_err(),
        PcdError::Truncated {
            encoding: "binary",
            needed: 48_000_000_000,
            found: 12
        }
    );
    // One byte short.
    let mut bin = format!("{HEAD}WIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary\n").into_bytes();
    bin.extend(f32s(&[0.0, 0.0, 1.0, 0.0, 0.0]));
    bin.extend([0, 0, 0]);
    assert!(matches!(
        read_pcd::<f32>(&bin).unwrap_err(),
        PcdError::Truncated {
            needed: 24,
            found: 23,
            ..
        }
    ));

    let comp_head = format!("{HEAD}WIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA binary_compressed\n");
    let with = |c: u32, u: u32, body: &[u8]| {
        let mut b = comp_head.clone().into_bytes();
        b.extend(c.to_le_bytes());
        b.extend(u.to_le_bytes());
        b.extend(body);
        read_pcd::<f32>(&b).unwrap_err()
    };
    assert!(matches!(
        with(0, 0, &[]),
        PcdError::CompressedSizeMismatch {
            declared: 0,
            needed: 24
        }
    ));
    assert!(matches!(
        with(1000, 24, &[0; 10]),
        PcdError::Truncated {
            needed: 1008,
            found: 18,
            ..
        }
    ));
    // 24 bytes cannot come out of a 0-byte stream; a lying 4 GB header for 2 bytes neither.
    assert!(matches!(with(0, 24, &[]), PcdError::ImpossibleRatio { .. }));
    let huge =
        format!("{HEAD}WIDTH 300000000\nHEIGHT 1\nPOINTS 300000000\nDATA binary_compressed\n");
    let mut b = huge.into_bytes();
    b.extend(2u32.to_le_bytes());
    b.extend(3_600_000_000u32.to_le_bytes());
    b.extend([0, 0]);
    assert!(matches!(
        read_pcd::<f32>(&b).unwrap_err(),
        PcdError::ImpossibleRatio { .. }
    ));
    assert!(matches!(with(3, 24, &[0x20, 0x05, 0x00]), PcdError::Lzf(_)));
    let mut short = comp_head.into_bytes();
    short.extend([1, 0]);
    assert!(matches!(
        read_pcd::<f32>(&short).unwrap_err(),
        PcdError::Truncated { needed: 8, .. }
    ));
}

#[test]
fn bad_ply_files_are_named_errors() {
    let ok = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 1\n";
    let err = |t: &str| read_ply::<f64>(t.as_bytes()).unwrap_err();
    assert!(read_ply::<f64>(ok.as_bytes()).is_ok());
    assert_eq!(err("plyx\n"), PlyError::NotPly);
    assert_eq!(err(""), PlyError::NotPly);
    assert_eq!(
        err(&ok.replace("end_header\n0 0 1\n", "")),
        PlyError::NoEndHeader
    );
    assert_eq!(
        err(&ok.replace("format ascii 1.0\n", "")),
        PlyError::MissingFormat
    );
    assert!(matches!(
        err(&ok.replace("ascii 1.0", "binary 1.0")),
        PlyError::UnknownFormat { .. }
    ));
    assert!(matches!(
        err(&ok.replace("ascii 1.0", "ascii 2.0")),
        PlyError::UnsupportedVersion { .. }
    ));
    assert!(matches!(
        err(&ok.replace("float y", "quad y")),
        PlyError::UnknownType { line: 5, .. }
    ));
    assert_eq!(
        err(&ok.replace("float z", "int z")),
        PlyError::CoordinateNotFloat {
            field: "z",
            found: "int".into()
        }
    );
    assert!(matches!(
        err(&ok.replace("property float z", "property list uchar float z")),
        PlyError::CoordinateNotFloat { field: "z", .. }
    ));
    assert!(matches!(
        err(&ok.replace("property float z", "property list float float w")),
        PlyError::BadListCountType { .. }
    ));
    assert_eq!(
        err(&ok.replace("property float z\n", "")),
        PlyError::MissingCoordinate { field: "z" }
    );
    assert_eq!(
        err(&ok.replace("vertex", "point")),
        PlyError::NoVertexElement
    );
    assert!(matches!(
        err(&ok.replace("element vertex 1\n", "property float w\nelement vertex 1\n")),
        PlyError::PropertyBeforeElement { line: 3 }
    ));
    assert!(matches!(
        err(&ok.replace("vertex 1", "vertex -1")),
        PlyError::BadLine { line: 3, .. }
    ));
    assert!(matches!(
        err(&ok.replace("end_header", "end_header_x")),
        PlyError::BadLine { .. }
    ));
    assert!(matches!(
        err(&ok.replace("vertex 1", "vertex 2")),
        PlyError::Truncated {
            record: 1,
            count: 2,
            ..
        }
    ));
    assert!(matches!(
        err(&ok.replace("0 0 1", "0 zero 1")),
        PlyError::BadNumber { record: 0, .. }
    ));
    let list = "ply\nformat ascii 1.0\nelement face 1\nproperty list char int idx\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n-2 1 2\n0 0 1\n";
    assert!(matches!(
        err(list),
        PlyError::NegativeListCount { value: -2, .. }
    ));

    // A binary vertex count of 10^15 for 12 bytes of data: rejected before allocation.
    let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n".to_vec();
    b.extend(f32s(&[0.0, 0.0, 1.0]));
    assert!(matches!(
        read_ply::<f32>(&b).unwrap_err(),
        PlyError::Truncated { record: 1, .. }
    ));
    // A face list claiming 2^31 indices.
    let mut b = b"ply\nformat binary_little_endian 1.0\nelement face 1\nproperty list int int idx\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n".to_vec();
    b.extend(i32::MAX.to_le_bytes());
    b.extend(f32s(&[0.0, 0.0, 1.0]));
    assert!(matches!(
        read_ply::<f32>(&b).unwrap_err(),
        PlyError::Truncated { record: 0, .. }
    ));
    let mut b = b"ply\nformat binary_big_endian 1.0\nelement face 1\nproperty list short int idx\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n".to_vec();
    b.extend((-1i16).to_be_bytes());
    assert!(matches!(
        read_ply::<f32>(&b).unwrap_err(),
        PlyError::NegativeListCount { value: -1, .. }
    ));
    let too_large = "ply\nformat binary_little_endian 1.0\nelement vertex 18446744073709551615\nproperty double x\nproperty double y\nproperty double z\nend_header\n";
    assert!(matches!(err(too_large), PlyError::TooLarge { .. }));
}

#[test]
fn garbage_is_not_a_point_cloud() {
    assert!(matches!(
        read_cloud::<f32>(b"\x89PNG\r\n\x1a\n...."),
        Err(ReadError::UnknownFormat { .. })
    ));
    assert!(matches!(
        read_cloud::<f32>(b""),
        Err(ReadError::UnknownFormat { .. })
    ));
    assert!(matches!(
        read_cloud::<f32>(b"# just a comment\n"),
        Err(ReadError::Pcd(PcdError::MissingData))
    ));
    assert!(matches!(
        read_cloud::<f32>(b"ply\n\xff\xfe"),
        Err(ReadError::Ply(PlyError::NotText { line: 2 }))
    ));
}
