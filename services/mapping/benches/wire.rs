//! A 12-view panorama (300×300, a generated val house) on the gRPC wire: domain frames to
//! messages and bytes, and back (validated), with RGB and segmentation run-length coded as the
//! conversions send them, against the same frames sent raw. Prints the encoded sizes first.
//!
//! `cargo bench -p tpmddn-mapping --bench wire`

mod common;

use criterion::{Criterion, criterion_group, criterion_main};
use prost::Message;
use tpmddn_core::Frame;
use tpmddn_proto::convert::{frames_from_wire, u32_to_le_bytes};
use tpmddn_proto::v1 as pb;

/// The message of `frame` with RGB and segmentation raw (no runs).
fn raw_message(frame: &Frame) -> pb::Frame {
    let mut m = pb::Frame::from(frame);
    m.rgb = frame.rgb.clone().into();
    m.rgb_runs = Default::default();
    m.instance = u32_to_le_bytes(&frame.instance).into();
    m.instance_runs = Default::default();
    m
}

fn encode(messages: Vec<pb::Frame>) -> Vec<u8> {
    pb::PanoramaResponse { frames: messages }.encode_to_vec()
}

fn decode(bytes: &[u8]) -> Vec<Frame> {
    let response = pb::PanoramaResponse::decode(bytes).expect("decodes");
    frames_from_wire(response.frames, "frames").expect("valid")
}

fn bench(c: &mut Criterion) {
    let frames = common::panorama();
    let coded = encode(frames.iter().map(pb::Frame::from).collect());
    let raw = encode(frames.iter().map(raw_message).collect());
    println!(
        "panorama on the wire: {} bytes with runs, {} bytes raw",
        coded.len(),
        raw.len()
    );
    assert_eq!(
        decode(&coded),
        decode(&raw),
        "both codings give the same frames"
    );
    let mut group = c.benchmark_group("panorama_on_the_wire");
    group.sample_size(30);
    group.bench_function("encode_with_runs", |b| {
        b.iter(|| encode(frames.iter().map(pb::Frame::from).collect()))
    });
    group.bench_function("encode_raw", |b| {
        b.iter(|| encode(frames.iter().map(raw_message).collect()))
    });
    group.bench_function("decode_with_runs", |b| b.iter(|| decode(&coded)));
    group.bench_function("decode_raw", |b| b.iter(|| decode(&raw)));
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
