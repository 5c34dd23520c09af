//! Deterministic "garbage never panics" checks for both readers (the fuzz targets in
//! `perception/fuzz` run the same entry points under libFuzzer): random bytes, random
//! headers, and valid files with bytes flipped, cut or spliced must give `Ok` or `Err`,
//! never a panic, and a result never holds more points than the bytes can carry.

use omav_perception::{
    PcdEncoding, PlyEncoding, PointCloud, read_cloud, read_pcd, read_ply, write_pcd, write_ply,
};
use proptest::prelude::*;

fn sample_files() -> Vec<Vec<u8>> {
    let pts: Vec<[f32; 3]> = (0..24)
        .map(|i| {
            if i % 5 == 0 {
                [f32::NAN; 3]
            } else {
                [i as f32 * 0.01, -0.02, 1.0]
            }
        })
        .collect();
    let c = PointCloud::organized(6, 4, pts).unwrap();
    let mut out = Vec::new();
    for e in [
        PcdEncoding::Ascii,
        PcdEncoding::Binary,
        PcdEncoding::BinaryCompressed,
    ] {
        let mut b = Vec::new();
        write_pcd(&c, e, &mut b).unwrap();
        out.push(b);
    }
    for e in [
        PlyEncoding::Ascii,
        PlyEncoding::BinaryLittleEndian,
        PlyEncoding::BinaryBigEndian,
    ] {
        let mut b = Vec::new();
        write_ply(&c, e, &mut b).unwrap();
        out.push(b);
    }
    out.push(b"ply\nformat binary_little_endian 1.0\nelement face 2\nproperty list uchar int idx\nelement vertex 2\nproperty double x\nproperty double y\nproperty double z\nend_header\n\x01\0\0\0\0\x00".to_vec());
    out
}

fn check(bytes: &[u8]) {
    for r in [
        read_pcd::<f32>(bytes).map(|c| c.len()).ok(),
        read_ply::<f64>(bytes).map(|c| c.len()).ok(),
        read_cloud::<f32>(bytes).map(|c| c.len()).ok(),
    ]
    .into_iter()
    .flatten()
    {
        // Compressed PCD expands at most 88:1 and a point takes at least 12 bytes there.
        assert!(
            r <= bytes.len() * 8,
            "{r} points from {} bytes",
            bytes.len()
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        check(&bytes);
    }

    #[test]
    fn random_headers_never_panic(
        pcd in "(VERSION 0.7\n)?FIELDS( [xyz_a-c]){1,5}\nSIZE( [0-9]){1,5}\nTYPE( [FUI]){1,5}\n(COUNT( [0-9]){1,5}\n)?WIDTH [0-9]{1,12}\nHEIGHT [0-9]{1,3}\n(POINTS [0-9]{1,12}\n)?DATA (ascii|binary|binary_compressed)\n",
        ply in "ply\nformat (ascii|binary_little_endian|binary_big_endian) 1.0\n(element (vertex|face) [0-9]{1,12}\n(property (float|double|uchar|int|list uchar int|list int short) [xyz]\n){0,4}){1,3}end_header\n",
        body in proptest::collection::vec(any::<u8>(), 0..256),
    ) {
        for head in [pcd.as_bytes(), ply.as_bytes()] {
            let mut b = head.to_vec();
            b.extend(&body);
            check(&b);
        }
    }

    #[test]
    fn mutated_valid_files_never_panic(which in 0usize..7, edits in proptest::collection::vec((any::<usize>(), any::<u8>(), 0u8..4), 1..8)) {
        let mut b = sample_files()[which].clone();
        for (at, byte, op) in edits {
            if b.is_empty() { break; }
            let i = at % b.len();
            match op {
                0 => b[i] = byte,
                1 => b.truncate(i),
                2 => b.insert(i, byte),
                _ => { b.remove(i); }
            }
        }
        check(&b);
    }
}
