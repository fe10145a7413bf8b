//! Reading and writing C3D motion-capture files: the 3D points (labels, descriptions, rate, first
//! frame, units, per-sample residual and camera mask) and the events, nothing else.
//!
//! We keep our own reader because the crate `c3dio` 0.8 refuses Dance.c3d (it insists that
//! ANALOG:OFFSET is int16 where that file stores floats) and folds the scale factor into residuals.
//!
//! What this module owns:
//! - [`read`]: the header block, the parameter section (groups, parameters, chained `LABELS2`...),
//!   the three processor types (Intel, DEC with its F-float, big-endian MIPS), integer and float
//!   data, the residual word, skipping analog samples, and events (EVENT group, else the header's).
//! - [`write()`]: an Intel, float-data file with `POINT:SCALE = -1`, readable by ezc3d and `c3d`.
//!
//! Analog channels, force plates and other groups are skipped on reading and never written.
//! [`read`] never panics and never trusts a count before checking it against the bytes present:
//! a damaged file gives a [`C3dError`] saying what is wrong.

use thiserror::Error;

/// One C3D trial: its 3D points and events.
#[derive(Debug, Clone, PartialEq)]
pub struct C3d {
    /// Point labels (`POINT:LABELS`, `LABELS2`, ...), trailing spaces trimmed, one per point;
    /// empty where the file names fewer labels than it has points. Prefixes such as
    /// "Subject:" are kept as written.
    pub labels: Vec<String>,
    /// Point descriptions (`POINT:DESCRIPTIONS`, `DESCRIPTIONS2`, ...), one per point.
    pub descriptions: Vec<String>,
    /// Frames per second (`POINT:RATE`, else the header's rate).
    pub rate_hz: f64,
    /// First frame number, 1-based as in the file (`TRIAL:ACTUAL_START_FIELD`, else the header).
    pub first_frame: u32,
    /// Unit of coordinates and residuals (`POINT:UNITS`, e.g. "mm"); empty if the file has none.
    pub units: String,
    /// Samples as `frames[frame][point]`; `None` is missing (negative residual word, or NaN).
    pub frames: Vec<Vec<Option<Sample>>>,
    /// Events, from the EVENT group or, when the file has none, from the header.
    pub events: Vec<Event>,
    /// Processor type the file was written for (byte order and float format).
    pub processor: Processor,
    /// Whether the data section holds floats (`POINT:SCALE < 0`) rather than scaled integers.
    pub float_data: bool,
}

/// One point in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Coordinates in `POINT:UNITS` (integer data already multiplied by `POINT:SCALE`).
    pub xyz: [f64; 3],
    /// Residual in `POINT:UNITS`: the residual byte times `|POINT:SCALE|`.
    /// 0.0 means the sample was interpolated or filled, not measured.
    pub residual: f64,
    /// Cameras that saw the point, one bit per camera (7 bits: the 8th is the word's sign).
    pub camera_mask: u8,
}

/// A named instant of the trial.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// Event name, e.g. "Foot Strike".
    pub label: String,
    /// Context, e.g. "Left"; empty for header events.
    pub context: String,
    /// Time from the start of the trial, in seconds.
    pub time_s: f64,
}

/// The processor a file was written on, which fixes its byte order and float format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Processor {
    /// Little-endian, IEEE floats (processor byte 84).
    Intel,
    /// Little-endian words, DEC VAX F-floats (processor byte 85).
    Dec,
    /// Big-endian, IEEE floats (processor byte 86; SGI/MIPS).
    Mips,
}

/// Why a file could not be read.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum C3dError {
    /// The file has no bytes at all.
    #[error("the file is empty")]
    Empty,
    /// The file is shorter than the 512-byte header.
    #[error("the file is {0} bytes long, too short for the 512-byte C3D header")]
    TooShort(usize),
    /// The second byte is not the C3D key 0x50.
    #[error("this is not a C3D file: its second byte is {0:#04x}, where C3D has 0x50")]
    NotC3d(u8),
    /// The header points to a parameter section that is not in the file.
    #[error("the parameter section should start at block {0}, which is not in the file")]
    NoParameters(u8),
    /// The processor byte of the parameter section is not 84, 85 or 86.
    #[error("unknown processor type {0}")]
    UnknownProcessor(u8),
    /// The groups and parameters cannot be walked.
    #[error("the parameter section is corrupt: {0}")]
    CorruptParameters(String),
    /// A parameter that the points need (`GROUP:NAME`) has an impossible value (the reason).
    #[error("the parameter {0} {1}")]
    BadParameter(&'static str, &'static str),
    /// Neither the header nor `POINT:DATA_START` gives a data section inside the file.
    #[error("the data section should start at block {0}, which is not in the file")]
    NoData(u32),
    /// The file ends before its last frame.
    #[error("the data section ends at frame {read} of {expected}")]
    Truncated {
        /// Frames present in full.
        read: u64,
        /// Frames the file announces (the smallest of its counts).
        expected: u64,
    },
}

const BLOCK: usize = 512;
/// Processor bytes are 83 + 1 (Intel), 83 + 2 (DEC), 83 + 3 (MIPS).
const PROCESSOR_BASE: u8 = 83;

/// `len` bytes at `at`, or None when they are not all there (never panics).
fn slice(bytes: &[u8], at: usize, len: usize) -> Option<&[u8]> {
    bytes.get(at..at.checked_add(len)?)
}

impl Processor {
    /// A 16-bit integer; `b` has 2 bytes.
    fn i16(self, b: &[u8]) -> i16 {
        match self {
            Processor::Mips => i16::from_be_bytes([b[0], b[1]]),
            _ => i16::from_le_bytes([b[0], b[1]]),
        }
    }

    /// A 16-bit count or block number: stored as int16, meant unsigned (65535 is stored as -1).
    fn u16(self, b: &[u8]) -> u16 {
        self.i16(b) as u16
    }

    /// A 32-bit float; `b` has 4 bytes.
    fn f32(self, b: &[u8]) -> f64 {
        let b = [b[0], b[1], b[2], b[3]];
        match self {
            Processor::Intel => f64::from(f32::from_le_bytes(b)),
            Processor::Mips => f64::from(f32::from_be_bytes(b)),
            Processor::Dec => dec_float(b),
        }
    }
}

/// Converts a DEC F-float. It is two little-endian 16-bit words, the first holding the sign, the
/// 8-bit exponent (bias 128) and the top of the fraction; the value is 0.1fff (binary) x
/// 2^(exp - 128) = (1 + f / 2^23) x 2^(exp - 129): IEEE's layout with another bias, which is
/// why the usual trick is "swap the words and divide by 4".
fn dec_float(b: [u8; 4]) -> f64 {
    let high = u32::from(u16::from_le_bytes([b[0], b[1]]));
    let bits = high << 16 | u32::from(u16::from_le_bytes([b[2], b[3]]));
    let exponent = ((bits >> 23) & 0xff) as i32;
    if exponent == 0 {
        return 0.0; // DEC has no denormals: exponent 0 is zero (or a "reserved operand")
    }
    let value = (1.0 + f64::from(bits & 0x7f_ffff) / 8_388_608.0) * 2f64.powi(exponent - 129);
    if bits >> 31 == 1 { -value } else { value }
}

/// Decodes C3D text: UTF-8 when it is valid, else Latin-1, so that no byte is lost.
fn text(bytes: &[u8]) -> String {
    match std::str::from_utf8(bytes) {
        Ok(s) => s.to_string(),
        Err(_) => bytes.iter().map(|&b| char::from(b)).collect(),
    }
}

/// Trims the padding writers put after names: spaces, and NULs from C writers.
fn trimmed(bytes: &[u8]) -> String {
    text(bytes).trim_end_matches([' ', '\0']).to_string()
}

/// One parameter, its data still raw (decoded on demand with the file's processor).
struct Param<'a> {
    group: u8,
    name: String,
    kind: i8,
    dims: &'a [u8],
    data: &'a [u8],
}

/// The parameter section: group names by id, and the parameters.
struct Params<'a> {
    processor: Processor,
    groups: Vec<(u8, String)>,
    params: Vec<Param<'a>>,
}

fn corrupt(why: String) -> C3dError {
    C3dError::CorruptParameters(why)
}

impl<'a> Params<'a> {
    /// Walks the groups and parameters from `start` (the 4-byte section head) to `end`.
    fn parse(bytes: &'a [u8], start: usize, end: usize, cpu: Processor) -> Result<Self, C3dError> {
        let mut out = Params {
            processor: cpu,
            groups: Vec::new(),
            params: Vec::new(),
        };
        let mut pos = start + 4;
        // Each step moves `pos` forward (offsets below 2 are refused), so the walk ends.
        while pos + 2 <= end {
            let name_len = usize::from((bytes[pos] as i8).unsigned_abs()); // negative = locked
            let id = bytes[pos + 1] as i8; // negative = a group, positive = its parameter
            if name_len == 0 || id == 0 {
                break; // the end marker many writers leave
            }
            let offset_at = pos + 2 + name_len;
            if offset_at + 2 > end {
                let at = pos - start;
                return Err(corrupt(format!(
                    "the item at byte {at} runs past the parameter section"
                )));
            }
            let name = text(&bytes[pos + 2..offset_at]).to_uppercase();
            let what = match id < 0 {
                true => format!("group {}", name.escape_debug()),
                false => {
                    let group = out.groups.iter().find(|g| g.0 == id.unsigned_abs());
                    let group = group.map_or(format!("number {id}"), |g| g.1.clone());
                    format!("parameter {} of group {group}", name.escape_debug())
                }
            };
            // The offset counts from the offset field to the next item; 0 marks the last item.
            let offset = cpu.i16(&bytes[offset_at..offset_at + 2]);
            let next = match offset {
                0 => end,
                o if o < 2 => return Err(corrupt(format!("{what} has the offset {o}"))),
                o => offset_at + o as usize,
            };
            if next > end {
                let (to, of) = (next - start, end - start);
                let why = format!("{what} runs past the parameter section (to byte {to} of {of})");
                return Err(corrupt(why));
            }
            let body = &bytes[offset_at + 2..next];
            if id < 0 {
                out.groups.push((id.unsigned_abs(), name));
            } else {
                match Self::param(id as u8, name, body) {
                    Ok(param) => out.params.push(param),
                    Err(why) => return Err(corrupt(format!("{what} {why}"))),
                }
            }
            if offset == 0 {
                break;
            }
            pos = next;
        }
        Ok(out)
    }

    /// A parameter's type, dimensions and data from the bytes after its offset field, or what
    /// is wrong with them.
    fn param(group: u8, name: String, body: &'a [u8]) -> Result<Param<'a>, &'static str> {
        const SHORT: &str = "has more data than fits before the next item";
        let [kind, ndims, ..] = *body else {
            return Err(SHORT);
        };
        let (kind, ndims) = (kind as i8, usize::from(ndims));
        let size: usize = match kind {
            -1 | 1 => 1,
            2 => 2,
            4 => 4,
            _ => return Err("has an unknown type"),
        };
        let dims = slice(body, 2, ndims).ok_or(SHORT)?;
        let len = dims.iter().try_fold(size, |n, &d| n.checked_mul(d.into()));
        let data = len.and_then(|len| slice(body, 2 + ndims, len));
        let data = data.ok_or(SHORT)?;
        Ok(Param {
            group,
            name,
            kind,
            dims,
            data,
        })
    }

    fn get(&self, group: &str, name: &str) -> Option<&Param<'a>> {
        let id = self.groups.iter().find(|g| g.1 == group)?.0;
        self.params.iter().find(|p| p.group == id && p.name == name)
    }

    /// All values of a numeric parameter as numbers (bytes unsigned, int16 signed).
    fn numbers(&self, group: &str, name: &str) -> Vec<f64> {
        let cpu = self.processor;
        match self.get(group, name) {
            Some(p) if p.kind == 1 => p.data.iter().map(|&b| f64::from(b)).collect(),
            Some(p) if p.kind == 2 => p.data.chunks_exact(2).map(|b| cpu.i16(b).into()).collect(),
            Some(p) if p.kind == 4 => p.data.chunks_exact(4).map(|b| cpu.f32(b)).collect(),
            _ => Vec::new(),
        }
    }

    fn float(&self, group: &str, name: &str) -> Option<f64> {
        self.numbers(group, name).first().copied()
    }

    /// The first value as a count (int16 read as unsigned, see [`Processor::u16`]).
    fn count(&self, group: &str, name: &str) -> Option<u32> {
        match self.get(group, name)? {
            p if p.kind == 2 => slice(p.data, 0, 2).map(|b| self.processor.u16(b).into()),
            _ => self.float(group, name).map(|v| v.max(0.0) as u32), // NaN and below 0 give 0
        }
    }

    /// A 32-bit frame number stored as two int16 words, low word first (TRIAL:*_FIELD).
    fn field(&self, group: &str, name: &str) -> Option<u32> {
        let p = self.get(group, name).filter(|p| p.kind == 2)?;
        let word = |i: usize| slice(p.data, 2 * i, 2).map(|b| u32::from(self.processor.u16(b)));
        Some(word(0)? | word(1)? << 16)
    }

    /// A char parameter as strings: one per column of its first dimension.
    fn strings(&self, group: &str, name: &str) -> Vec<String> {
        match self.get(group, name).filter(|p| p.kind == -1) {
            None => Vec::new(),
            Some(p) if p.dims.len() < 2 => vec![trimmed(p.data)],
            Some(p) if p.dims[0] == 0 => Vec::new(),
            Some(p) => p.data.chunks(p.dims[0].into()).map(trimmed).collect(),
        }
    }

    /// `NAME`, `NAME2`, `NAME3`... joined, up to `n` strings, padded with empty ones to `n`.
    /// More than 255 points need the chained parameters, since a dimension is one byte.
    fn chained(&self, group: &str, name: &str, n: usize) -> Vec<String> {
        let mut out = self.strings(group, name);
        for k in 2.. {
            let more = self.strings(group, &format!("{name}{k}"));
            if out.len() >= n || more.is_empty() {
                break;
            }
            out.extend(more);
        }
        out.resize(n, String::new()); // n is at most 65535 (a 16-bit count)
        out
    }
}

/// Reads a C3D file from its bytes.
///
/// Counts that disagree are settled against the bytes present: the frame count is the largest
/// of the header's, `POINT:FRAMES` and the TRIAL fields that the data section holds in full.
pub fn read(bytes: &[u8]) -> Result<C3d, C3dError> {
    match bytes {
        [] => return Err(C3dError::Empty),
        _ if bytes.len() < BLOCK => return Err(C3dError::TooShort(bytes.len())),
        [_, key, ..] if *key != 0x50 => return Err(C3dError::NotC3d(*key)),
        _ => {}
    }
    // The parameter section's fourth byte names the processor, which fixes the byte order of
    // the header too, so it is found first.
    let param_block = bytes[0];
    let start = usize::from(param_block).wrapping_sub(1).wrapping_mul(BLOCK);
    let Some(section_head) = slice(bytes, start, 4).filter(|_| param_block > 0) else {
        return Err(C3dError::NoParameters(param_block));
    };
    let cpu = match section_head[3].wrapping_sub(PROCESSOR_BASE) {
        1 => Processor::Intel,
        2 => Processor::Dec,
        3 => Processor::Mips,
        _ => return Err(C3dError::UnknownProcessor(section_head[3])),
    };
    // Header fields by byte offset (all 512 bytes are there).
    let word = |at: usize| u32::from(cpu.u16(&bytes[at..at + 2]));
    let float_at = |at: usize| cpu.f32(&bytes[at..at + 4]);
    let block_at = |block: u32| (block as usize).checked_sub(1).map(|b| b * BLOCK);
    let valid_data_block = |block: u32| {
        block > u32::from(param_block) && block_at(block).is_some_and(|o| o <= bytes.len())
    };

    // The parameter section ends where the data section starts. Its own block count is not
    // trusted: Dance.c3d says 3 blocks and uses 6.
    let header_data_block = word(16);
    let end = match valid_data_block(header_data_block) {
        true => block_at(header_data_block).unwrap_or(bytes.len()),
        false => bytes.len(),
    };
    let params = Params::parse(bytes, start, end, cpu)?;

    let n_points = params.count("POINT", "USED").unwrap_or(word(2)) as usize;
    let scale = params.float("POINT", "SCALE").unwrap_or(float_at(12));
    if n_points > 0 && (!scale.is_finite() || scale == 0.0) {
        // The sign of the scale is what says whether the data are floats.
        let why = "is zero or not a number, so the data type is unknown";
        return Err(C3dError::BadParameter("POINT:SCALE", why));
    }
    let positive = |r: &f64| r.is_finite() && *r > 0.0;
    let rate_hz = params.float("POINT", "RATE").filter(positive);
    let rate_hz = rate_hz.unwrap_or(float_at(20));
    if !positive(&rate_hz) {
        let why = "is not a positive number, nor is the header's rate";
        return Err(C3dError::BadParameter("POINT:RATE", why));
    }
    // Points and analog samples are all int16, or all floats when the scale is negative.
    let float = scale < 0.0;
    let size = if float { 4 } else { 2 };

    // Analog samples share the frame with the points and must be skipped: channels times
    // samples per point frame, from the ANALOG group, else the header's total per frame.
    let analog_rate = params.float("ANALOG", "RATE");
    let analog_values = match (params.count("ANALOG", "USED"), analog_rate) {
        (Some(used), Some(rate)) if positive(&rate) => {
            u64::from(used).saturating_mul(((rate / rate_hz).round() as u64).max(1))
        }
        (Some(used), _) => u64::from(used) * u64::from(word(18)).max(1),
        (None, _) => u64::from(word(4)),
    };

    let param_data_block = params.count("POINT", "DATA_START").unwrap_or(0);
    let blocks = [header_data_block, param_data_block];
    let data_block = blocks.into_iter().find(|&b| valid_data_block(b));
    let Some(data_at) = data_block.and_then(block_at) else {
        return Err(C3dError::NoData(header_data_block));
    };

    // Frame counts: the header's (16-bit), POINT:FRAMES (16-bit) and the 32-bit TRIAL fields.
    let (header_first, header_last) = (word(6), word(8));
    let trial_start = params.field("TRIAL", "ACTUAL_START_FIELD");
    let trial_end = params.field("TRIAL", "ACTUAL_END_FIELD");
    let first_frame = trial_start.filter(|&s| s > 0).unwrap_or(header_first); // 1-based
    let mut counts = vec![u64::from((header_last + 1).saturating_sub(header_first))];
    counts.extend(params.count("POINT", "FRAMES").map(u64::from));
    if let (Some(s), Some(e)) = (trial_start, trial_end) {
        counts.extend((e >= s).then(|| u64::from(e - s) + 1));
    }
    counts.sort_unstable_by(|a, b| b.cmp(a));
    let expected = counts.last().copied().unwrap_or(0);
    let frame_values = (n_points as u64 * 4).saturating_add(analog_values);
    let frame_bytes = frame_values.saturating_mul(size);
    let read = (bytes.len() - data_at) as u64 / frame_bytes.max(1); // frames held in full
    let n_frames = match counts.iter().find(|&&c| c <= read) {
        // Frames without points or analog hold no bytes: take the smallest count, in 16 bits.
        _ if frame_bytes == 0 => expected.min(u64::from(u16::MAX)),
        Some(&c) => c,
        None => return Err(C3dError::Truncated { read, expected }),
    } as usize;

    // n_frames x frame_bytes fits in the file, so these allocations are bounded by its size.
    let value = |at: usize| match float {
        true => cpu.f32(&bytes[at..at + 4]),
        false => f64::from(cpu.i16(&bytes[at..at + 2])),
    };
    let mut frames = Vec::with_capacity(n_frames);
    for f in 0..n_frames {
        let frame_at = data_at + f * frame_bytes as usize;
        let point = |p: usize| {
            let at = frame_at + p * 4 * size as usize;
            let v = |i: usize| value(at + i * size as usize);
            sample([v(0), v(1), v(2)], v(3), float, scale)
        };
        frames.push((0..n_points).map(point).collect());
    }

    let units = params.strings("POINT", "UNITS").into_iter().next();
    Ok(C3d {
        labels: params.chained("POINT", "LABELS", n_points),
        descriptions: params.chained("POINT", "DESCRIPTIONS", n_points),
        rate_hz,
        first_frame,
        units: units.unwrap_or_default(),
        frames,
        events: events(&params, bytes, cpu),
        processor: cpu,
        float_data: float,
    })
}

/// Decodes one point from its four stored values. The fourth is the residual word, an integer
/// (in float files the float's value): negative means missing, else the low byte is the residual
/// in units of |scale| and the high byte the camera mask.
fn sample(raw: [f64; 3], fourth: f64, float: bool, scale: f64) -> Option<Sample> {
    let scale = scale.abs();
    let xyz = if float { raw } else { raw.map(|v| v * scale) };
    // `as` truncates toward zero and saturates, as the `c3d` package's cast does.
    let word = fourth as i32;
    if word < 0 || !fourth.is_finite() || xyz.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let (residual, camera_mask) = (f64::from(word & 0xff) * scale, ((word >> 8) & 0x7f) as u8);
    Some(Sample {
        xyz,
        residual,
        camera_mask,
    })
}

/// Events from the EVENT group or, if the file has none, the header's (at most 18).
fn events(params: &Params, bytes: &[u8], cpu: Processor) -> Vec<Event> {
    if params.groups.iter().any(|g| g.1 == "EVENT") {
        // TIMES holds [minutes, seconds] pairs; labels or contexts may be short or absent.
        let times = params.numbers("EVENT", "TIMES");
        let used = params.count("EVENT", "USED").unwrap_or(u32::MAX) as usize;
        let n = used.min(times.len() / 2);
        let labels = params.chained("EVENT", "LABELS", n);
        let contexts = params.chained("EVENT", "CONTEXTS", n);
        let event = |i: usize| Event {
            label: labels[i].clone(),
            context: contexts[i].clone(),
            time_s: times[2 * i] * 60.0 + times[2 * i + 1],
        };
        return (0..n).map(event).collect();
    }
    // Header bytes 300 (count), 304.. (18 float times, s), 396.. (18 labels of 4 bytes);
    // 4-character labels when bytes 298-299 hold the key 12345, 2-character ones in older files.
    let count = usize::from(cpu.u16(&bytes[300..302])).min(18);
    let key = cpu.i16(&bytes[298..300]);
    let label_len = if key == 12345 { 4 } else { 2 };
    let event = |i: usize| Event {
        label: trimmed(&bytes[396 + 4 * i..396 + 4 * i + label_len]),
        context: String::new(),
        time_s: cpu.f32(&bytes[304 + 4 * i..308 + 4 * i]),
    };
    (0..count).map(event).collect()
}

/// What the WINGFIT:PROVENANCE parameter of a file we write says about its residuals.
pub const PROVENANCE: &str = "residual -1: missing; residual 0: filled by wingfit (gap-filled or \
                              fitted, not measured); residual > 0: measured, the reconstruction \
                              residual";

/// At most 255 bytes of `s` (a dimension is one byte), cut on a character boundary.
fn cut(s: &str) -> &str {
    &s[..s.floor_char_boundary(255)]
}

/// Builds a parameter section, item by item, the Intel way.
#[derive(Default)]
struct ParamWriter {
    out: Vec<u8>,
    /// Where the last item's offset field is, to set it to 0 ("last item") at the end.
    last_offset: usize,
}

impl ParamWriter {
    fn item(&mut self, name: &str, id: i8, body: &[u8]) {
        self.out.extend_from_slice(&[name.len() as u8, id as u8]);
        self.out.extend_from_slice(name.as_bytes());
        self.last_offset = self.out.len();
        // Offsets are signed 16-bit; callers keep bodies under 32000 bytes.
        let offset = body.len() as i16 + 2;
        self.out.extend_from_slice(&offset.to_le_bytes());
        self.out.extend_from_slice(body);
    }

    fn group(&mut self, id: i8, name: &str) {
        self.item(name, -id, &[0]); // no description
    }

    fn param(&mut self, group: i8, name: &str, kind: i8, dims: &[usize], data: &[u8]) {
        let mut body = vec![kind as u8, dims.len() as u8];
        body.extend(dims.iter().map(|&d| d as u8));
        body.extend_from_slice(data);
        body.push(0); // no description
        self.item(name, group, &body);
    }

    fn int16(&mut self, group: i8, name: &str, value: u16) {
        self.param(group, name, 2, &[], &value.to_le_bytes());
    }

    /// A 32-bit frame number as two int16 words, low word first (TRIAL:*_FIELD).
    fn field(&mut self, group: i8, name: &str, value: u32) {
        let data = [value as u16, (value >> 16) as u16].map(u16::to_le_bytes);
        self.param(group, name, 2, &[2], data.as_flattened());
    }

    fn float(&mut self, group: i8, name: &str, value: f32) {
        self.param(group, name, 4, &[], &value.to_le_bytes());
    }

    /// A char parameter of `strings` padded to one width. Each dimension is one byte and an
    /// item's size must fit its 16-bit offset, so long lists go on in `NAME2`, `NAME3`...
    fn strings(&mut self, group: i8, name: &str, strings: &[&str]) {
        let strings: Vec<&str> = strings.iter().map(|s| cut(s)).collect();
        let width = strings.iter().map(|s| s.len()).max().unwrap_or(0).max(1);
        let mut chunks: Vec<&[&str]> = strings.chunks((32_000 / width).min(255)).collect();
        if chunks.is_empty() {
            chunks.push(&[]); // zero points still get an (empty) LABELS parameter
        }
        for (k, chunk) in chunks.iter().enumerate() {
            let mut data = Vec::with_capacity(width * chunk.len());
            for s in chunk.iter() {
                data.extend_from_slice(s.as_bytes());
                data.resize(data.len() + width - s.len(), b' ');
            }
            let name = match k {
                0 => name.to_string(),
                _ => format!("{name}{}", k + 1),
            };
            self.param(group, &name, -1, &[width, chunk.len()], &data);
        }
    }

    /// A single char string, at least one byte long.
    fn text(&mut self, group: i8, name: &str, value: &str) {
        let value = cut(value);
        let padded = if value.is_empty() { " " } else { value };
        self.param(group, name, -1, &[padded.len()], padded.as_bytes());
    }
}

/// Writes a C3D file: Intel, float data, `POINT:SCALE = -1`, no analog channels.
///
/// There is one point per label. A sample whose residual is negative, or whose coordinates are
/// not finite, is written missing (coordinates 0, residual word -1). With scale -1 a residual is
/// stored in whole units (1 to 255): a measured residual below 1 is stored as 1, so that it never
/// reads back as 0, "filled"; a NaN residual is stored as 1 too. Camera masks keep 7 bits.
/// Limits of the format: at most 65535 points, labels of at most 255 bytes, at most 255 events.
pub fn write(c3d: &C3d) -> Vec<u8> {
    let n_points = c3d.labels.len().min(usize::from(u16::MAX));
    let n_frames = c3d.frames.len().min(u32::MAX as usize) as u32;
    let first = c3d.first_frame.max(1);
    let last = first.saturating_add(n_frames).saturating_sub(1);
    let sat16 = |v: u32| v.min(u32::from(u16::MAX)) as u16;
    let events = &c3d.events[..c3d.events.len().min(255)];
    let rate = c3d.rate_hz as f32;

    // Parameter section: 4-byte head (processor Intel), then groups and their parameters.
    let mut pw = ParamWriter::default();
    pw.out.extend([1, 0x50, 0, PROCESSOR_BASE + 1]);
    let (point, analog, trial, event, wingfit) = (1, 2, 3, 4, 5);
    pw.group(point, "POINT");
    pw.int16(point, "USED", n_points as u16);
    pw.float(point, "SCALE", -1.0);
    pw.float(point, "RATE", rate);
    pw.int16(point, "FRAMES", sat16(n_frames));
    // DATA_START's value, patched once the section's size is known, follows its 2-byte head,
    // 10-byte name, offset, type and dimension count.
    let data_start_at = pw.out.len() + 2 + "DATA_START".len() + 4;
    pw.int16(point, "DATA_START", 0);
    pw.text(point, "UNITS", &c3d.units);
    let labels: Vec<&str> = c3d.labels[..n_points].iter().map(String::as_str).collect();
    pw.strings(point, "LABELS", &labels);
    let description = |i: usize| c3d.descriptions.get(i).map_or("", String::as_str);
    let descriptions: Vec<&str> = (0..n_points).map(description).collect();
    pw.strings(point, "DESCRIPTIONS", &descriptions);
    pw.group(analog, "ANALOG");
    pw.int16(analog, "USED", 0);
    pw.float(analog, "RATE", rate);
    pw.group(trial, "TRIAL");
    pw.field(trial, "ACTUAL_START_FIELD", first); // 32 bits, for trials past 65535 frames
    pw.field(trial, "ACTUAL_END_FIELD", last);
    if !events.is_empty() {
        pw.group(event, "EVENT");
        pw.int16(event, "USED", events.len() as u16);
        let labels: Vec<&str> = events.iter().map(|e| e.label.as_str()).collect();
        pw.strings(event, "LABELS", &labels);
        let contexts: Vec<&str> = events.iter().map(|e| e.context.as_str()).collect();
        pw.strings(event, "CONTEXTS", &contexts);
        let minutes_seconds = |e: &Event| {
            let minutes = (e.time_s / 60.0).floor();
            [minutes as f32, (e.time_s - minutes * 60.0) as f32]
        };
        let times = events.iter().flat_map(minutes_seconds);
        let times: Vec<u8> = times.flat_map(f32::to_le_bytes).collect();
        pw.param(event, "TIMES", 4, &[2, events.len()], &times);
    }
    pw.group(wingfit, "WINGFIT");
    pw.text(wingfit, "PROVENANCE", PROVENANCE);
    let at = pw.last_offset;
    pw.out[at..at + 2].copy_from_slice(&0i16.to_le_bytes());
    let mut section = pw.out;
    section.resize(section.len().div_ceil(BLOCK) * BLOCK, 0);
    let section_blocks = section.len() / BLOCK;
    section[2] = section_blocks.min(255) as u8; // readers go by DATA_START past 255 blocks
    let data_block = sat16(2 + section_blocks as u32);
    section[data_start_at..data_start_at + 2].copy_from_slice(&data_block.to_le_bytes());

    // Header block, fields by byte offset as in `read`.
    let mut out = vec![0u8; BLOCK];
    let mut put = |at: usize, bytes: &[u8]| out[at..at + bytes.len()].copy_from_slice(bytes);
    put(0, &[2, 0x50]); // parameters start at block 2; 0x50 is the C3D key
    put(2, &(n_points as u16).to_le_bytes());
    put(6, &sat16(first).to_le_bytes());
    put(8, &sat16(last).to_le_bytes());
    put(12, &(-1.0f32).to_le_bytes());
    put(16, &data_block.to_le_bytes());
    // One analog sample per frame (of zero channels) agrees with ANALOG:RATE = POINT:RATE, as
    // the `c3d` package checks.
    put(18, &1u16.to_le_bytes());
    put(20, &rate.to_le_bytes());
    put(298, &12345u16.to_le_bytes()); // header events, were there any, have 4-byte labels

    out.extend_from_slice(&section);
    for frame in &c3d.frames[..n_frames as usize] {
        for p in 0..n_points {
            let sample = frame.get(p).copied().flatten();
            let sample = sample.filter(|s| s.xyz.iter().all(|v| v.is_finite()));
            let values = match sample.map(|s| (s, residual_byte(s.residual))) {
                Some((s, Some(residual))) => {
                    let word = u16::from(s.camera_mask & 0x7f) << 8 | residual;
                    let [x, y, z] = s.xyz.map(|v| v as f32);
                    [x, y, z, f32::from(word)]
                }
                _ => [0.0, 0.0, 0.0, -1.0], // missing
            };
            out.extend(values.iter().flat_map(|v| v.to_le_bytes()));
        }
    }
    out.resize(out.len().div_ceil(BLOCK) * BLOCK, 0);
    out
}

/// The residual byte for scale -1 (whole units), None for missing (negative): 0 stays "filled";
/// anything measured (positive, or unknown) is 1 to 255, so it never reads back as filled.
fn residual_byte(residual: f64) -> Option<u16> {
    match residual {
        r if r < 0.0 => None,
        0.0 => Some(0),
        r if r.is_nan() => Some(1),
        r => Some(r.round().clamp(1.0, 255.0) as u16),
    }
}
