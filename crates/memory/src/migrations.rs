//! The schema migrations, embedded in the binary from `migrations/sqlite/` and
//! `migrations/postgres/` at the repository root (one folder per dialect).
//!
//! They are embedded with `include_str!` and handed to sqlx's [`Migrator`] (which checksums and
//! applies them exactly as `sqlx::migrate!` would) because `sqlx::migrate!` needs sqlx's
//! `macros` feature, and that builds sqlx and the bundled SQLite a second time for the
//! proc-macro host. A test checks that every `.sql` file in the folders is listed here.

use std::borrow::Cow;

use sqlx::SqlStr;
use sqlx::migrate::{Migration, MigrationType, Migrator};

/// Which SQL dialect a database speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dialect {
    /// SQLite 3 (bundled).
    Sqlite,
    /// PostgreSQL (12 or newer).
    Postgres,
}

/// One embedded migration: version, description, SQL.
type Embedded = (i64, &'static str, &'static str);

/// SQLite migrations, by version.
pub const SQLITE: &[Embedded] = &[
    (
        1,
        "memory banks",
        include_str!("../../../migrations/sqlite/0001_memory_banks.sql"),
    ),
    (
        2,
        "runs",
        include_str!("../../../migrations/sqlite/0002_runs.sql"),
    ),
    (
        3,
        "leaderboard",
        include_str!("../../../migrations/sqlite/0003_leaderboard.sql"),
    ),
    (
        4,
        "error kinds",
        include_str!("../../../migrations/sqlite/0004_error_kinds.sql"),
    ),
    (
        5,
        "run fairness",
        include_str!("../../../migrations/sqlite/0005_run_fairness.sql"),
    ),
    (
        6,
        "bank identity",
        include_str!("../../../migrations/sqlite/0006_bank_identity.sql"),
    ),
    (
        7,
        "arena",
        include_str!("../../../migrations/sqlite/0007_arena.sql"),
    ),
];

/// Postgres migrations, by version.
pub const POSTGRES: &[Embedded] = &[
    (
        1,
        "memory banks",
        include_str!("../../../migrations/postgres/0001_memory_banks.sql"),
    ),
    (
        2,
        "runs",
        include_str!("../../../migrations/postgres/0002_runs.sql"),
    ),
    (
        3,
        "leaderboard",
        include_str!("../../../migrations/postgres/0003_leaderboard.sql"),
    ),
    (
        4,
        "error kinds",
        include_str!("../../../migrations/postgres/0004_error_kinds.sql"),
    ),
    (
        5,
        "run fairness",
        include_str!("../../../migrations/postgres/0005_run_fairness.sql"),
    ),
    (
        6,
        "bank identity",
        include_str!("../../../migrations/postgres/0006_bank_identity.sql"),
    ),
    (
        7,
        "arena",
        include_str!("../../../migrations/postgres/0007_arena.sql"),
    ),
];

/// The migrator for `dialect`: every embedded migration of that dialect, each in its own
/// transaction, with sqlx's bookkeeping table `_sqlx_migrations` (and, on Postgres, an advisory
/// lock so replicas starting together migrate once).
pub fn migrator(dialect: Dialect) -> Migrator {
    let embedded = match dialect {
        Dialect::Sqlite => SQLITE,
        Dialect::Postgres => POSTGRES,
    };
    Migrator::with_migrations(
        embedded
            .iter()
            .map(|&(version, description, sql)| {
                Migration::new(
                    version,
                    Cow::Borrowed(description),
                    MigrationType::Simple,
                    SqlStr::from_static(sql),
                    false,
                )
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use crate::migrations;

    #[test]
    fn every_migration_file_is_embedded() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../migrations");
        for (dir, embedded) in [
            ("sqlite", migrations::SQLITE),
            ("postgres", migrations::POSTGRES),
        ] {
            let mut files: Vec<String> = std::fs::read_dir(root.join(dir))
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .filter(|n| n.ends_with(".sql"))
                .collect();
            files.sort();
            assert_eq!(files.len(), embedded.len(), "{dir}: {files:?}");
            for (file, (version, _, sql)) in files.iter().zip(embedded) {
                let v: i64 = file.split('_').next().unwrap().parse().unwrap();
                assert_eq!(v, *version, "{dir}/{file}");
                let on_disk = std::fs::read_to_string(root.join(dir).join(file)).unwrap();
                assert_eq!(&on_disk, sql, "{dir}/{file}");
            }
        }
    }
}
