//! The memory banks' integration tests in one binary: the episode ports, the runs store, the
//! leaderboard store and the Arena's stores, each on SQLite and, when `DATABASE_URL` names one,
//! Postgres.

mod arena;
mod bank;
mod leaderboard;
mod runs;
