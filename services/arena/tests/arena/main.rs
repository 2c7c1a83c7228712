//! The Arena end to end: a real `tpmddn.v1.Arena` server on 127.0.0.1:0 over the real
//! simulator and bench evaluator, played by real gRPC streams.

mod protocol;
mod support;
mod wire;
