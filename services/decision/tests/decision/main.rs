//! The decision modules' integration tests in one binary: the embedded backend, its knowledge,
//! and the OpenAI-compatible backend against a local HTTP server speaking its protocol.

mod embedded_backend;
mod knowledge;
mod openai_backend;
