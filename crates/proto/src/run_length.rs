//! Run-length coding of a frame's per-pixel buffers on the wire (`Frame.rgb_runs`,
//! `Frame.instance_runs`, `Frame.depth_runs`).
//!
//! A segmentation mask is constant over each object it shows, and a flat-shaded render is
//! constant over each face, so a row-major scan of either is a few thousand runs where the raw
//! buffer is 90 000 pixels. A run is the pixel value followed by nothing else but its length: the
//! coding is lossless and the decoder checks that the runs cover exactly the frame.
//!
//! * instance runs: 8 bytes each, the run length (little-endian u32, at least 1) then the
//!   instance id (little-endian u32);
//! * RGB runs: 7 bytes each, the run length (little-endian u32, at least 1) then R, G, B.
//! * depth runs: a rendered depth image repeats a value along each row of a floor or a wall
//!   faced squarely and changes at every pixel elsewhere, so its coding mixes two kinds of run,
//!   each a header (little-endian u32) and values (little-endian IEEE-754 f32): a header below
//!   2^31 is a repeat, that many pixels (at least 1) of the one value that follows; a header
//!   with bit 31 set is a literal, `header − 2^31` pixels (at least 1) whose values follow one
//!   after the other. Values keep their exact bits.
//!
//! The encoders give `None` when the runs would not be smaller than the raw buffer (a camera
//! image with sensor noise, say); the sender then sends the raw buffer.

use tpmddn_core::CoreError;

/// Bytes of one instance run (length u32, id u32).
pub const INSTANCE_RUN_BYTES: usize = 8;

/// Bytes of one RGB run (length u32, R, G, B).
pub const RGB_RUN_BYTES: usize = 7;

/// Bit 31 of a depth run's header: set for a literal run, clear for a repeat.
pub const DEPTH_LITERAL_FLAG: u32 = 1 << 31;

/// Shortest stretch of equal depth values coded as a repeat (shorter ones stay in a literal:
/// a repeat of 2 saves nothing over two literal values).
const MIN_DEPTH_REPEAT: usize = 3;

/// Largest frame, in pixels, the decoders expand (4096 × 4096): runs are tiny on the wire, so
/// without a bound a message of a few bytes could claim gigabytes.
pub const MAX_DECODED_PIXELS: usize = 4096 * 4096;

/// `InvalidArgument` naming `field` when a frame of `pixels` pixels is too large to expand.
fn check_size(pixels: usize, field: &str) -> Result<(), CoreError> {
    if pixels > MAX_DECODED_PIXELS {
        return Err(CoreError::invalid_argument(format!(
            "{field}: a frame of {pixels} pixels is larger than the {MAX_DECODED_PIXELS} run-length \
             coded frames may have"
        )));
    }
    Ok(())
}

/// Runs of `values` (row-major instance ids), or `None` when they would take at least as many
/// bytes as the raw little-endian buffer (`4 * values.len()`).
pub fn encode_instance_runs(values: &[u32]) -> Option<Vec<u8>> {
    let raw_len = values.len() * 4;
    let mut out = Vec::new();
    let mut rest = values;
    while let Some(&value) = rest.first() {
        let length = equal_prefix(bytemuck::cast_slice(rest), 4) / 4;
        let length_u32 = u32::try_from(length).ok()?;
        if out.len() + INSTANCE_RUN_BYTES >= raw_len {
            return None;
        }
        out.extend_from_slice(&length_u32.to_le_bytes());
        out.extend_from_slice(&value.to_le_bytes());
        rest = &rest[length..];
    }
    Some(out)
}

/// Runs of `rgb` (3 bytes a pixel, row-major), or `None` when they would take at least as many
/// bytes as `rgb` itself, or `rgb` is not whole pixels.
pub fn encode_rgb_runs(rgb: &[u8]) -> Option<Vec<u8>> {
    if !rgb.len().is_multiple_of(3) {
        return None;
    }
    let mut out = Vec::new();
    let mut rest = rgb;
    while rest.len() >= 3 {
        let pixel = [rest[0], rest[1], rest[2]];
        // Within a run of one pixel value every byte equals the byte 3 before it.
        let length = equal_prefix(rest, 3) / 3;
        let length_u32 = u32::try_from(length).ok()?;
        if out.len() + RGB_RUN_BYTES >= rgb.len() {
            return None;
        }
        out.extend_from_slice(&length_u32.to_le_bytes());
        out.extend_from_slice(&pixel);
        rest = &rest[length * 3..];
    }
    Some(out)
}

/// Depth runs of `depth_m` (row-major planar depth, metres), or `None` when they would take at
/// least as many bytes as the raw little-endian buffer (`4 * depth_m.len()`).
pub fn encode_depth_runs(depth_m: &[f32]) -> Option<Vec<u8>> {
    let bits: &[u32] = bytemuck::cast_slice(depth_m);
    let raw_len = bits.len() * 4;
    let mut out = Vec::with_capacity(raw_len / 2);
    let mut literal_start = 0;
    let mut i = 0;
    while let Some(start) = next_repeat(bits, i) {
        let length = equal_prefix(bytemuck::cast_slice(&bits[start..]), 4) / 4;
        if length < MIN_DEPTH_REPEAT {
            i = start + length;
            continue;
        }
        push_depth_literal(&mut out, &bits[literal_start..start])?;
        // A repeat's header must keep bit 31 clear (`None` past 2^31 − 1 pixels).
        let header = u32::try_from(length)
            .ok()
            .filter(|&l| l < DEPTH_LITERAL_FLAG)?;
        out.extend_from_slice(&header.to_le_bytes());
        out.extend_from_slice(&bits[start].to_le_bytes());
        if out.len() >= raw_len {
            return None;
        }
        i = start + length;
        literal_start = i;
    }
    push_depth_literal(&mut out, &bits[literal_start..])?;
    (out.len() < raw_len).then_some(out)
}

/// The first index at or after `from` where a value equals the next one (where a stretch of
/// equal values starts), or `None`. Skips 16 values at a time where no two neighbours are
/// equal (a fold without early exit, which the compiler vectorises).
fn next_repeat(bits: &[u32], from: usize) -> Option<usize> {
    const BLOCK: usize = 16;
    let mut i = from;
    while i + BLOCK < bits.len() {
        let any_equal = bits[i..i + BLOCK]
            .iter()
            .zip(&bits[i + 1..i + BLOCK + 1])
            .fold(false, |equal, (a, b)| equal | (a == b));
        if any_equal {
            break;
        }
        i += BLOCK;
    }
    (i..bits.len().saturating_sub(1)).find(|&k| bits[k] == bits[k + 1])
}

/// Appends a literal run of `values` (nothing when empty); `None` when it is too long for a
/// header.
fn push_depth_literal(out: &mut Vec<u8>, values: &[u32]) -> Option<()> {
    if values.is_empty() {
        return Some(());
    }
    let count = u32::try_from(values.len())
        .ok()
        .filter(|&c| c < DEPTH_LITERAL_FLAG)?;
    out.extend_from_slice(&(count | DEPTH_LITERAL_FLAG).to_le_bytes());
    if cfg!(target_endian = "little") {
        out.extend_from_slice(bytemuck::cast_slice(values));
    } else {
        for v in values {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    Some(())
}

/// The length of the longest prefix of `bytes` in which every byte equals the one `lag`
/// before it (the first `lag` bytes always count). Over values of `lag` bytes each (RGB pixels,
/// u32 ids, f32 depths) that is `lag` times the run of the first value plus up to `lag − 1`
/// bytes the next value happens to share, so dividing by `lag` gives the run.
///
/// Compares 64 bytes at a time (a fold without early exit, which the compiler vectorises
/// inline; slice equality would call `memcmp` once a block), then 8 at a time as two words,
/// whose XOR's lowest set bit is the first byte that differs.
fn equal_prefix(bytes: &[u8], lag: usize) -> usize {
    const BLOCK: usize = 64;
    let n = bytes.len();
    if n <= lag {
        return n;
    }
    let mut i = lag;
    while i + BLOCK <= n
        && bytes[i..i + BLOCK]
            .iter()
            .zip(&bytes[i - lag..i - lag + BLOCK])
            .fold(true, |equal, (a, b)| equal & (a == b))
    {
        i += BLOCK;
    }
    while i + 8 <= n {
        let differ = word_at(bytes, i) ^ word_at(bytes, i - lag);
        if differ != 0 {
            return i + (differ.trailing_zeros() / 8) as usize;
        }
        i += 8;
    }
    while i < n && bytes[i] == bytes[i - lag] {
        i += 1;
    }
    i
}

/// The 8 bytes of `bytes` from `at` as a little-endian word (byte `at` is the lowest).
fn word_at(bytes: &[u8], at: usize) -> u64 {
    let mut word = [0u8; 8];
    word.copy_from_slice(&bytes[at..at + 8]);
    u64::from_le_bytes(word)
}

/// The little-endian u32 at the start of `run` (a run's length or header).
fn leading_u32(run: &[u8]) -> u32 {
    u32::from_le_bytes([run[0], run[1], run[2], run[3]])
}

/// A run's `length`, checked to be at least 1 and to fit in the pixels still to fill.
fn run_length(length: u32, filled: usize, pixels: usize, field: &str) -> Result<usize, CoreError> {
    let length = length as usize;
    if length == 0 {
        return Err(CoreError::invalid_argument(format!(
            "{field}: a run of length 0 after {filled} pixels"
        )));
    }
    if length > pixels - filled {
        return Err(CoreError::invalid_argument(format!(
            "{field}: runs cover more than the frame's {pixels} pixels"
        )));
    }
    Ok(length)
}

/// The `pixels` instance ids coded by `runs`; `InvalidArgument` naming `field` when the bytes
/// are not whole runs, a run is empty, or the runs do not cover exactly `pixels` pixels.
pub fn decode_instance_runs(
    runs: &[u8],
    pixels: usize,
    field: &str,
) -> Result<Vec<u32>, CoreError> {
    if !runs.len().is_multiple_of(INSTANCE_RUN_BYTES) {
        return Err(CoreError::invalid_argument(format!(
            "{field}: {} bytes are not whole {INSTANCE_RUN_BYTES}-byte runs",
            runs.len()
        )));
    }
    check_size(pixels, field)?;
    let mut out = Vec::with_capacity(pixels);
    for run in runs.chunks_exact(INSTANCE_RUN_BYTES) {
        let length = run_length(leading_u32(run), out.len(), pixels, field)?;
        let id = u32::from_le_bytes([run[4], run[5], run[6], run[7]]);
        out.extend(std::iter::repeat_n(id, length));
    }
    check_covered(out.len(), pixels, field)?;
    Ok(out)
}

/// The `3 * pixels` RGB bytes coded by `runs`; `InvalidArgument` naming `field` as for
/// [`decode_instance_runs`].
pub fn decode_rgb_runs(runs: &[u8], pixels: usize, field: &str) -> Result<Vec<u8>, CoreError> {
    if !runs.len().is_multiple_of(RGB_RUN_BYTES) {
        return Err(CoreError::invalid_argument(format!(
            "{field}: {} bytes are not whole {RGB_RUN_BYTES}-byte runs",
            runs.len()
        )));
    }
    check_size(pixels, field)?;
    let mut out = Vec::with_capacity(pixels * 3);
    let mut filled = 0usize;
    for run in runs.chunks_exact(RGB_RUN_BYTES) {
        let length = run_length(leading_u32(run), filled, pixels, field)?;
        // The pixel 16 times over, written a block at a time.
        let mut block = [0u8; 3 * 16];
        for p in block.chunks_exact_mut(3) {
            p.copy_from_slice(&run[4..7]);
        }
        let mut left = length;
        while left >= 16 {
            out.extend_from_slice(&block);
            left -= 16;
        }
        out.extend_from_slice(&block[..3 * left]);
        filled += length;
    }
    check_covered(filled, pixels, field)?;
    Ok(out)
}

/// The `pixels` depth values (metres) coded by `runs`; `InvalidArgument` naming `field` when a
/// header is cut short, a run is empty or has fewer values than it announces, or the runs do
/// not cover exactly `pixels` pixels. Values are not checked here (the frame's validation
/// does that).
pub fn decode_depth_runs(runs: &[u8], pixels: usize, field: &str) -> Result<Vec<f32>, CoreError> {
    check_size(pixels, field)?;
    let mut out: Vec<f32> = Vec::with_capacity(pixels);
    let mut rest = runs;
    while !rest.is_empty() {
        if rest.len() < 4 {
            return Err(CoreError::invalid_argument(format!(
                "{field}: {} bytes after {} pixels are not a whole run header",
                rest.len(),
                out.len()
            )));
        }
        let header = leading_u32(rest);
        let literal = header & DEPTH_LITERAL_FLAG != 0;
        let length = run_length(header & !DEPTH_LITERAL_FLAG, out.len(), pixels, field)?;
        let values = if literal { length } else { 1 };
        let Some(bytes) = rest.get(4..4 + 4 * values) else {
            return Err(CoreError::invalid_argument(format!(
                "{field}: a run after {} pixels announces {values} values but {} bytes are left",
                out.len(),
                rest.len() - 4
            )));
        };
        if literal {
            out.extend(
                bytes
                    .chunks_exact(4)
                    .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            );
        } else {
            let value = f32::from_bits(leading_u32(bytes));
            out.extend(std::iter::repeat_n(value, length));
        }
        rest = &rest[4 + 4 * values..];
    }
    check_covered(out.len(), pixels, field)?;
    Ok(out)
}

/// `InvalidArgument` when the runs filled fewer than `pixels` pixels.
fn check_covered(filled: usize, pixels: usize, field: &str) -> Result<(), CoreError> {
    if filled != pixels {
        return Err(CoreError::invalid_argument(format!(
            "{field}: runs cover {filled} pixels but the frame has {pixels}"
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instance_runs_round_trip_and_are_small_for_masks() {
        let mut mask = vec![7u32; 300 * 300];
        for row in 100..200 {
            mask[row * 300 + 50..row * 300 + 120].fill(42);
        }
        let runs = encode_instance_runs(&mask).unwrap();
        // One run before the box, then per box row: the box and the gap to the next row's box.
        assert_eq!(runs.len(), (1 + 2 * 100) * INSTANCE_RUN_BYTES);
        assert_eq!(&runs[..4], &(100u32 * 300 + 50).to_le_bytes());
        assert_eq!(&runs[4..8], &7u32.to_le_bytes());
        assert_eq!(decode_instance_runs(&runs, mask.len(), "m").unwrap(), mask);
    }

    #[test]
    fn noisy_buffers_are_left_raw() {
        let ids: Vec<u32> = (0..1000).collect();
        assert_eq!(encode_instance_runs(&ids), None);
        let rgb: Vec<u8> = (0..3000).map(|i| (i * 7 % 251) as u8).collect();
        assert_eq!(encode_rgb_runs(&rgb), None);
        assert_eq!(encode_rgb_runs(&[1, 2]), None);
    }

    #[test]
    fn rgb_runs_round_trip() {
        let mut rgb = Vec::new();
        for i in 0..900u32 {
            let shade = if i < 500 { [10, 20, 30] } else { [200, 100, 0] };
            rgb.extend_from_slice(&shade);
        }
        let runs = encode_rgb_runs(&rgb).unwrap();
        assert_eq!(runs.len(), 2 * RGB_RUN_BYTES);
        assert_eq!(decode_rgb_runs(&runs, 900, "rgb_runs").unwrap(), rgb);
    }

    #[test]
    fn bad_runs_name_the_field_and_the_fault() {
        let run = |len: u32, id: u32| [len.to_le_bytes(), id.to_le_bytes()].concat();
        let short = run(5, 1);
        let e = decode_instance_runs(&short, 6, "frame.instance_runs").unwrap_err();
        assert!(
            e.message.contains("cover 5 pixels but the frame has 6"),
            "{}",
            e.message
        );
        let long = [run(4, 1), run(4, 2)].concat();
        let e = decode_instance_runs(&long, 6, "f").unwrap_err();
        assert!(
            e.message.contains("more than the frame's 6 pixels"),
            "{}",
            e.message
        );
        let empty = [run(0, 1), run(6, 1)].concat();
        let e = decode_instance_runs(&empty, 6, "f").unwrap_err();
        assert!(e.message.contains("length 0"), "{}", e.message);
        let e = decode_instance_runs(&short[..7], 5, "f").unwrap_err();
        assert!(e.message.contains("not whole 8-byte runs"), "{}", e.message);
        let e = decode_instance_runs(&run(u32::MAX, 1), usize::MAX, "f").unwrap_err();
        assert!(e.message.contains("larger than"), "{}", e.message);
        let e = decode_rgb_runs(&[1, 0, 0, 0, 9, 9], 1, "rgb").unwrap_err();
        assert!(e.message.starts_with("rgb: 6 bytes"), "{}", e.message);
    }

    /// Depth like a render's: rows of one value (a floor), a ramp (a slanted wall), zeros.
    fn rendered_depth() -> Vec<f32> {
        let mut d = Vec::new();
        for row in 0..40 {
            for col in 0..50 {
                d.push(match row {
                    0..10 => 0.0,
                    10..25 => 1.0 + 0.01 * col as f32 + 0.1 * row as f32,
                    _ => 2.5 - 0.03 * row as f32,
                });
            }
        }
        d
    }

    #[test]
    fn depth_runs_round_trip_bit_exactly_and_are_smaller_for_renders() {
        let mut depth = rendered_depth();
        depth[7] = -0.0;
        depth[8] = f32::NAN;
        let runs = encode_depth_runs(&depth).unwrap();
        // Rows 0-9 and each of rows 25-39 are repeats; rows 10-24 are one literal, but for the
        // -0.0 and NaN that split the first repeat.
        assert!(runs.len() < depth.len() * 4 / 2, "{} bytes", runs.len());
        let back = decode_depth_runs(&runs, depth.len(), "d").unwrap();
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back), bits(&depth));
        // The first run: 7 zeros repeated.
        assert_eq!(&runs[..4], &7u32.to_le_bytes());
        assert_eq!(&runs[4..8], &0.0f32.to_le_bytes());
        // Then -0.0 and NaN as a literal of 2.
        assert_eq!(&runs[8..12], &(2 | DEPTH_LITERAL_FLAG).to_le_bytes());
    }

    #[test]
    fn depth_without_repeats_is_left_raw_and_short_stretches_stay_literal() {
        let ramp: Vec<f32> = (0..1000).map(|i| i as f32 * 0.001).collect();
        assert_eq!(encode_depth_runs(&ramp), None);
        // Pairs of equal values are not worth a repeat: one literal, still not smaller.
        let pairs: Vec<f32> = (0..1000).map(|i| (i / 2) as f32).collect();
        assert_eq!(encode_depth_runs(&pairs), None);
        let flat = vec![1.5f32; 1000];
        let runs = encode_depth_runs(&flat).unwrap();
        assert_eq!(runs.len(), 8);
        assert_eq!(decode_depth_runs(&runs, 1000, "d").unwrap(), flat);
        assert_eq!(encode_depth_runs(&[]), None);
    }

    #[test]
    fn bad_depth_runs_name_the_field_and_the_fault() {
        let repeat = |len: u32, v: f32| [len.to_le_bytes(), v.to_le_bytes()].concat();
        let e = decode_depth_runs(&repeat(0, 1.0), 4, "frame.depth_runs").unwrap_err();
        assert!(e.message.contains("length 0"), "{}", e.message);
        let e = decode_depth_runs(&repeat(3, 1.0), 4, "f").unwrap_err();
        assert!(
            e.message.contains("cover 3 pixels but the frame has 4"),
            "{}",
            e.message
        );
        let e = decode_depth_runs(&repeat(5, 1.0), 4, "f").unwrap_err();
        assert!(
            e.message.contains("more than the frame's 4"),
            "{}",
            e.message
        );
        let literal = [(3 | DEPTH_LITERAL_FLAG).to_le_bytes(), 1.0f32.to_le_bytes()].concat();
        let e = decode_depth_runs(&literal, 3, "f").unwrap_err();
        assert!(
            e.message.contains("announces 3 values but 4 bytes"),
            "{}",
            e.message
        );
        let e = decode_depth_runs(&[1, 0], 3, "f").unwrap_err();
        assert!(
            e.message.contains("not a whole run header"),
            "{}",
            e.message
        );
        let e = decode_depth_runs(&repeat(1, 1.0), usize::MAX, "f").unwrap_err();
        assert!(e.message.contains("larger than"), "{}", e.message);
    }

    #[test]
    fn equal_prefix_finds_the_first_differing_byte_in_every_position() {
        let naive = |b: &[u8], lag: usize| {
            (lag..b.len())
                .find(|&i| b[i] != b[i - lag])
                .unwrap_or(b.len())
                .min(b.len())
        };
        for lag in [1, 3, 4] {
            for len in [0, 1, 2, 3, 5, 8, 9, 63, 64, 65, 70, 130, 200] {
                // A repeating pattern of period `lag`, then one byte changed at each position.
                let base: Vec<u8> = (0..len).map(|i| (i % lag) as u8 * 17 + 1).collect();
                assert_eq!(equal_prefix(&base, lag), len, "lag {lag} len {len}");
                for at in 0..len {
                    let mut b = base.clone();
                    b[at] ^= 0x80;
                    assert_eq!(
                        equal_prefix(&b, lag),
                        naive(&b, lag),
                        "lag {lag} len {len} changed at {at}"
                    );
                }
            }
        }
    }

    #[test]
    fn arbitrary_bytes_decode_to_a_frame_or_an_error_never_a_panic() {
        // A small linear congruential generator: deterministic bytes of every kind.
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 33) as u8
        };
        for len in 0..200 {
            let mut bytes: Vec<u8> = (0..len).map(|_| next()).collect();
            // Small headers too, so some inputs get past the first run.
            if len >= 4 {
                bytes[1] = 0;
                bytes[2] = 0;
                bytes[3] &= 0x80;
            }
            for pixels in [0, 1, 7, 64] {
                if let Ok(depth) = decode_depth_runs(&bytes, pixels, "d") {
                    assert_eq!(depth.len(), pixels);
                }
                if let Ok(ids) = decode_instance_runs(&bytes, pixels, "i") {
                    assert_eq!(ids.len(), pixels);
                }
                if let Ok(rgb) = decode_rgb_runs(&bytes, pixels, "r") {
                    assert_eq!(rgb.len(), pixels * 3);
                }
            }
        }
    }
}
