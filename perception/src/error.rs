//! Error types. Every variant names what is wrong; readers never panic on bad input.

use std::path::PathBuf;

/// A point cloud or camera model that does not hold together.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CloudError {
    /// The point count is not `width * height`.
    #[error("cloud size mismatch: {width} x {height} pixels but {points} points")]
    SizeMismatch {
        /// Columns.
        width: usize,
        /// Rows.
        height: usize,
        /// Points given.
        points: usize,
    },
    /// An intrinsics field is out of range.
    #[error("bad pinhole intrinsics: {field} = {value}")]
    BadIntrinsics {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
}

/// A setting of the estimator or the stream filter that is out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A numeric setting is out of its range.
    #[error("bad setting {field} = {value}: {expected}")]
    OutOfRange {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        expected: &'static str,
    },
    /// The tool axis is not usable.
    #[error("bad tool axis: {0}")]
    Axis(&'static str),
}

/// A corrupt LZF stream (the compression of PCD `binary_compressed`).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LzfError {
    /// The stream ends inside a token.
    #[error("LZF stream truncated at byte {at}")]
    Truncated {
        /// Offset in the compressed stream.
        at: usize,
    },
    /// A back reference points before the start of the output.
    #[error("LZF back reference {distance} bytes back at output byte {at}")]
    BadBackReference {
        /// How far back it points.
        distance: usize,
        /// Output length when it was met.
        at: usize,
    },
    /// The output would exceed the declared size.
    #[error("LZF output exceeds the declared {declared} bytes")]
    Overflow {
        /// The declared uncompressed size.
        declared: usize,
    },
    /// The output is shorter than the declared size.
    #[error("LZF output is {found} bytes, declared {declared}")]
    Short {
        /// The declared uncompressed size.
        declared: usize,
        /// Bytes produced.
        found: usize,
    },
}

/// A PCD file that cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PcdError {
    /// The header ends before its `DATA` line.
    #[error("PCD header has no DATA line")]
    MissingData,
    /// A header line is not text.
    #[error("PCD header line {line} is not ASCII text")]
    NotText {
        /// 1-based line number.
        line: usize,
    },
    /// A required header key is absent.
    #[error("PCD header lacks {key}")]
    MissingKey {
        /// The key.
        key: &'static str,
    },
    /// A header key appears twice.
    #[error("PCD header has {key} twice (line {line})")]
    DuplicateKey {
        /// The key.
        key: String,
        /// 1-based line number.
        line: usize,
    },
    /// A header key this reader does not know.
    #[error("PCD header line {line}: unknown key {key:?}")]
    UnknownKey {
        /// The key.
        key: String,
        /// 1-based line number.
        line: usize,
    },
    /// A header value does not parse.
    #[error("PCD header {key}: bad value {value:?}")]
    BadValue {
        /// The key.
        key: &'static str,
        /// The offending text.
        value: String,
    },
    /// `SIZE`, `TYPE` or `COUNT` do not list one entry per field.
    #[error("PCD header {key} has {found} entries for {expected} FIELDS")]
    LengthMismatch {
        /// The key.
        key: &'static str,
        /// Number of fields.
        expected: usize,
        /// Entries found.
        found: usize,
    },
    /// A field's size, type or count is not one PCD allows.
    #[error("PCD field {field:?}: size {size}, type {kind}, count {count} is not valid")]
    BadField {
        /// The field name.
        field: String,
        /// SIZE entry.
        size: usize,
        /// TYPE entry.
        kind: char,
        /// COUNT entry.
        count: usize,
    },
    /// `x`, `y` or `z` is absent.
    #[error("PCD has no field {field}")]
    MissingCoordinate {
        /// The coordinate.
        field: &'static str,
    },
    /// `x`, `y` or `z` is not a single float of 4 or 8 bytes.
    #[error("PCD field {field} must be TYPE F, SIZE 4 or 8, COUNT 1; got {kind} {size} x{count}")]
    CoordinateNotFloat {
        /// The coordinate.
        field: &'static str,
        /// SIZE entry.
        size: usize,
        /// TYPE entry.
        kind: char,
        /// COUNT entry.
        count: usize,
    },
    /// `POINTS` disagrees with `WIDTH * HEIGHT`.
    #[error("PCD POINTS {points} is not WIDTH {width} x HEIGHT {height}")]
    PointsMismatch {
        /// POINTS.
        points: u64,
        /// WIDTH.
        width: u64,
        /// HEIGHT.
        height: u64,
    },
    /// A size computed from the header overflows.
    #[error("PCD header sizes overflow ({what})")]
    TooLarge {
        /// What overflowed.
        what: &'static str,
    },
    /// `DATA` names an unknown encoding.
    #[error("PCD DATA {found:?} is not ascii, binary or binary_compressed")]
    UnknownEncoding {
        /// The value.
        found: String,
    },
    /// The data is shorter than the header says.
    #[error("PCD {encoding} data truncated: header needs {needed} bytes, file has {found}")]
    Truncated {
        /// Encoding.
        encoding: &'static str,
        /// Bytes the header implies.
        needed: u64,
        /// Bytes present.
        found: u64,
    },
    /// The compressed block's declared uncompressed size is not the header's point data size.
    #[error("PCD binary_compressed declares {declared} uncompressed bytes, header needs {needed}")]
    CompressedSizeMismatch {
        /// Declared.
        declared: u64,
        /// From the header.
        needed: u64,
    },
    /// The declared sizes are impossible for LZF (more than 88:1).
    #[error("PCD binary_compressed cannot expand {compressed} bytes to {uncompressed}")]
    ImpossibleRatio {
        /// Compressed size.
        compressed: u64,
        /// Uncompressed size.
        uncompressed: u64,
    },
    /// The LZF stream is corrupt.
    #[error("PCD binary_compressed: {0}")]
    Lzf(LzfError),
    /// An ASCII data line has the wrong number of values.
    #[error("PCD ascii line {line}: {found} values, header says {expected}")]
    TokenCount {
        /// 1-based line number.
        line: usize,
        /// Values per point.
        expected: usize,
        /// Values found.
        found: usize,
    },
    /// An ASCII coordinate does not parse.
    #[error("PCD ascii line {line}: {field} = {token:?} is not a number")]
    BadNumber {
        /// 1-based line number.
        line: usize,
        /// The coordinate.
        field: &'static str,
        /// The text.
        token: String,
    },
    /// Fewer ASCII points than `POINTS`.
    #[error("PCD ascii data has {found} points, header says {expected}")]
    TooFewPoints {
        /// POINTS.
        expected: u64,
        /// Points found.
        found: u64,
    },
    /// More ASCII lines than `POINTS`.
    #[error("PCD ascii line {line}: more points than POINTS {expected}")]
    ExtraData {
        /// 1-based line number.
        line: usize,
        /// POINTS.
        expected: u64,
    },
}

/// A PLY file that cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlyError {
    /// The file does not start with `ply`.
    #[error("not a PLY file (no `ply` magic line)")]
    NotPly,
    /// The header has no `end_header` line.
    #[error("PLY header has no end_header line")]
    NoEndHeader,
    /// A header line is not text.
    #[error("PLY header line {line} is not ASCII text")]
    NotText {
        /// 1-based line number.
        line: usize,
    },
    /// The `format` line is absent.
    #[error("PLY header lacks a format line")]
    MissingFormat,
    /// A header line does not parse.
    #[error("PLY header line {line}: cannot parse {text:?}")]
    BadLine {
        /// 1-based line number.
        line: usize,
        /// The line.
        text: String,
    },
    /// An unknown data format.
    #[error("PLY format {found:?} is not ascii, binary_little_endian or binary_big_endian")]
    UnknownFormat {
        /// The value.
        found: String,
    },
    /// A PLY version other than 1.0.
    #[error("PLY version {found:?} is not 1.0")]
    UnsupportedVersion {
        /// The value.
        found: String,
    },
    /// An unknown property type.
    #[error("PLY header line {line}: unknown type {found:?}")]
    UnknownType {
        /// 1-based line number.
        line: usize,
        /// The type name.
        found: String,
    },
    /// A list count of a float type.
    #[error("PLY header line {line}: list count type {found:?} is not an integer type")]
    BadListCountType {
        /// 1-based line number.
        line: usize,
        /// The type name.
        found: String,
    },
    /// A `property` line before any `element` line.
    #[error("PLY header line {line}: property before any element")]
    PropertyBeforeElement {
        /// 1-based line number.
        line: usize,
    },
    /// There is no `vertex` element.
    #[error("PLY has no vertex element")]
    NoVertexElement,
    /// The vertex element lacks a coordinate.
    #[error("PLY vertex has no property {field}")]
    MissingCoordinate {
        /// The coordinate.
        field: &'static str,
    },
    /// A coordinate is not `float`/`double`, or is a list.
    #[error("PLY vertex property {field} must be float or double, got {found}")]
    CoordinateNotFloat {
        /// The coordinate.
        field: &'static str,
        /// The declared type.
        found: String,
    },
    /// A size computed from the header overflows.
    #[error("PLY header sizes overflow ({what})")]
    TooLarge {
        /// What overflowed.
        what: &'static str,
    },
    /// Binary data ends inside an element.
    #[error("PLY data truncated in element {element:?} record {record} of {count}")]
    Truncated {
        /// The element.
        element: String,
        /// 0-based record.
        record: u64,
        /// Records the header declares.
        count: u64,
    },
    /// An ASCII value does not parse.
    #[error("PLY ascii element {element:?} record {record}: {token:?} is not a {kind}")]
    BadNumber {
        /// The element.
        element: String,
        /// 0-based record.
        record: u64,
        /// The text.
        token: String,
        /// The expected type.
        kind: &'static str,
    },
    /// A list count is negative.
    #[error("PLY element {element:?} record {record}: negative list count {value}")]
    NegativeListCount {
        /// The element.
        element: String,
        /// 0-based record.
        record: u64,
        /// The count.
        value: i64,
    },
}

/// A point-cloud file that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file cannot be opened or read (the cause is the error's `source`).
    #[error("cannot read {}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// Neither PCD nor PLY.
    #[error("not a PCD or PLY file (starts with {start:?})")]
    UnknownFormat {
        /// The first bytes, lossily as text.
        start: String,
    },
    /// A bad PCD file.
    #[error(transparent)]
    Pcd(#[from] PcdError),
    /// A bad PLY file.
    #[error(transparent)]
    Ply(#[from] PlyError),
}
