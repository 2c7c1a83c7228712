//! A 12-view panorama (300×300, a generated val house) on the gRPC wire: domain frames to
//! messages and bytes, and back (validated), with RGB, segmentation and depth run-length coded
//! as the conversions send them, against the same frames with depth raw (what they sent before
//! depth runs) and with every buffer raw; and alone, the run encoders over the 12 frames and
//! the frames' validation (every decode ends with it). Prints the encoded sizes first.
//!
//! `cargo bench -p tpmddn-mapping --bench wire`

mod common;

use criterion::{Criterion, criterion_group, criterion_main};
use prost::Message;
use tpmddn_core::Frame;
use tpmddn_proto::convert::{
    f32_to_le_bytes, frames_from_wire, matrix_from_isometry, u32_to_le_bytes,
};
use tpmddn_proto::run_length;
use tpmddn_proto::v1 as pb;

/// The message of `frame` built field by field, its depth and its RGB and segmentation each
/// run-length coded when asked (and smaller) or raw: with both asked it equals what the
/// conversions send.
fn message(frame: &Frame, depth_runs: bool, other_runs: bool) -> pb::Frame {
    let runs_or_raw = |runs: Option<Vec<u8>>, raw: &dyn Fn() -> Vec<u8>| match runs {
        Some(r) => (Vec::new(), r),
        None => (raw(), Vec::new()),
    };
    let (depth_m, depth_coded) = runs_or_raw(
        depth_runs
            .then(|| run_length::encode_depth_runs(&frame.depth_m))
            .flatten(),
        &|| f32_to_le_bytes(&frame.depth_m),
    );
    let (rgb, rgb_runs) = runs_or_raw(
        other_runs
            .then(|| run_length::encode_rgb_runs(&frame.rgb))
            .flatten(),
        &|| frame.rgb.clone(),
    );
    let (instance, instance_runs) = runs_or_raw(
        other_runs
            .then(|| run_length::encode_instance_runs(&frame.instance))
            .flatten(),
        &|| u32_to_le_bytes(&frame.instance),
    );
    pb::Frame {
        width: frame.width,
        height: frame.height,
        rgb: rgb.into(),
        rgb_runs: rgb_runs.into(),
        depth_m: depth_m.into(),
        depth_runs: depth_coded.into(),
        instance: instance.into(),
        instance_runs: instance_runs.into(),
        instance_types: frame.instance_types.clone(),
        intrinsics: Some(frame.intrinsics.into()),
        world_from_camera: matrix_from_isometry(&frame.world_from_camera),
        agent_pose: Some(frame.agent_pose.into()),
    }
}

/// The message of `frame` with its depth raw, RGB and segmentation as runs (what the
/// conversions sent before depth runs).
fn raw_depth_message(frame: &Frame) -> pb::Frame {
    message(frame, false, true)
}

/// The message of `frame` with every buffer raw (no runs).
fn raw_message(frame: &Frame) -> pb::Frame {
    message(frame, false, false)
}

fn encode(messages: Vec<pb::Frame>) -> Vec<u8> {
    pb::PanoramaResponse { frames: messages }.encode_to_vec()
}

fn decode(bytes: &[u8]) -> Vec<Frame> {
    let response = pb::PanoramaResponse::decode(bytes).expect("decodes");
    frames_from_wire(response.frames, "frames").expect("valid")
}

/// The malloc setting of the `tpmddn` binary's `main` (glibc keeps freed memory in the process
/// instead of giving each frame buffer a fresh mmap): without it the decode times depend on
/// what ran before.
fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets malloc parameters; it has no memory-safety precondition.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 64 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}

fn bench(c: &mut Criterion) {
    keep_freed_memory();
    let frames = common::panorama();
    assert!(
        frames
            .iter()
            .all(|f| message(f, true, true) == pb::Frame::from(f)),
        "the field-by-field message is what the conversions send"
    );
    let coded = encode(frames.iter().map(pb::Frame::from).collect());
    let raw_depth = encode(frames.iter().map(raw_depth_message).collect());
    let raw = encode(frames.iter().map(raw_message).collect());
    println!(
        "panorama on the wire: {} bytes with runs, {} bytes with depth raw, {} bytes raw",
        coded.len(),
        raw_depth.len(),
        raw.len()
    );
    let decoded = decode(&coded);
    assert_eq!(decoded, decode(&raw), "every coding gives the same frames");
    assert_eq!(
        decoded,
        decode(&raw_depth),
        "every coding gives the same frames"
    );
    let mut group = c.benchmark_group("panorama_on_the_wire");
    group.sample_size(30);
    group.bench_function("encode_with_runs", |b| {
        b.iter(|| encode(frames.iter().map(pb::Frame::from).collect()))
    });
    group.bench_function("encode_depth_raw", |b| {
        b.iter(|| encode(frames.iter().map(raw_depth_message).collect()))
    });
    group.bench_function("encode_raw", |b| {
        b.iter(|| encode(frames.iter().map(raw_message).collect()))
    });
    group.bench_function("decode_with_runs", |b| b.iter(|| decode(&coded)));
    group.bench_function("run_coders", |b| {
        b.iter(|| {
            frames
                .iter()
                .map(|f| {
                    run_length::encode_rgb_runs(&f.rgb).map_or(0, |r| r.len())
                        + run_length::encode_instance_runs(&f.instance).map_or(0, |r| r.len())
                        + run_length::encode_depth_runs(&f.depth_m).map_or(0, |r| r.len())
                })
                .sum::<usize>()
        })
    });
    group.bench_function("validate", |b| {
        b.iter(|| frames.iter().all(|f| f.validate().is_ok()))
    });
    group.bench_function("decode_depth_raw", |b| b.iter(|| decode(&raw_depth)));
    group.bench_function("decode_raw", |b| b.iter(|| decode(&raw)));
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
