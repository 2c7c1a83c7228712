//! The memory banks' integration tests in one binary: the episode ports, the runs store and the
//! leaderboard store, each on SQLite and, when `DATABASE_URL` names one, Postgres.

mod bank;
mod leaderboard;
mod runs;
