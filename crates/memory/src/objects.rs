//! [`ObjectMemory`] over SQL: object memory and map layers (tables `objects` and `map_layers`),
//! committed together against the episode's map revision.

use async_trait::async_trait;
use sqlx::Row;
use tpmddn_core::CoreError;
use tpmddn_core::memory::{
    EpisodeMemory, MapCommit, MapLayer, MapSnapshot, MapUpdate, ObjectMemory, ObjectMemoryEntry,
};

use crate::SqlMemoryBank;
use crate::episodes::{check_episode_id, lock_episode, no_episode};
use crate::error::{corrupt, db};
use crate::rows::{LayerRow, OBJECT_COLUMNS, ObjectRow, to_i64};

impl SqlMemoryBank {
    async fn objects_of(
        &self,
        executor: impl sqlx::Executor<'_, Database = sqlx::Any>,
        episode_id: &str,
    ) -> Result<Vec<ObjectMemoryEntry>, CoreError> {
        let rows: Vec<ObjectRow> = sqlx::query_as(sqlx::AssertSqlSafe(format!(
            "SELECT {OBJECT_COLUMNS} FROM objects WHERE episode_id = $1 ORDER BY object_id"
        )))
        .bind(episode_id)
        .fetch_all(executor)
        .await
        .map_err(db("reading object memory"))?;
        Ok(rows.into_iter().map(|r| r.0).collect())
    }
}

/// Objects written by one statement (14 parameters each; SQLite allows 32,766 a statement).
const OBJECTS_PER_STATEMENT: usize = 500;

/// `INSERT ... ON CONFLICT DO UPDATE` of `rows` objects (placeholders only: no input in it).
fn upsert_objects_sql(rows: usize) -> String {
    let mut sql = String::from(
        "INSERT INTO objects (episode_id, object_id, object_class, center_x, center_z, center_y, \
         min_x, min_z, max_x, max_z, score, observations, first_seen_step, last_seen_step) VALUES ",
    );
    for r in 0..rows {
        if r > 0 {
            sql.push_str(", ");
        }
        sql.push('(');
        for c in 0..14 {
            if c > 0 {
                sql.push_str(", ");
            }
            sql.push_str(&format!("${}", r * 14 + c + 1));
        }
        sql.push(')');
    }
    sql.push_str(
        " ON CONFLICT (episode_id, object_id) DO UPDATE SET object_class = excluded.object_class, \
         center_x = excluded.center_x, center_z = excluded.center_z, \
         center_y = excluded.center_y, min_x = excluded.min_x, min_z = excluded.min_z, \
         max_x = excluded.max_x, max_z = excluded.max_z, score = excluded.score, \
         observations = excluded.observations, first_seen_step = excluded.first_seen_step, \
         last_seen_step = excluded.last_seen_step",
    );
    sql
}

fn check_object(o: &ObjectMemoryEntry) -> Result<(), CoreError> {
    let finite = o
        .center_xz
        .iter()
        .chain(o.bbox_xz.iter())
        .all(|v| v.is_finite())
        && o.center_y.is_finite()
        && o.score.is_finite();
    if !finite || o.object_class.is_empty() {
        return Err(CoreError::invalid_argument(format!(
            "object {} ({:?}): class must be non-empty and every coordinate finite",
            o.object_id, o.object_class
        )));
    }
    Ok(())
}

#[async_trait]
impl ObjectMemory for SqlMemoryBank {
    async fn objects(
        &self,
        episode_id: &str,
        classes: &[String],
    ) -> Result<Vec<ObjectMemoryEntry>, CoreError> {
        self.require_episode(episode_id).await?;
        let mut objects = self.objects_of(&self.pool, episode_id).await?;
        if !classes.is_empty() {
            objects.retain(|o| {
                classes
                    .iter()
                    .any(|c| c.eq_ignore_ascii_case(&o.object_class))
            });
        }
        Ok(objects)
    }

    async fn map_snapshot(&self, episode_id: &str) -> Result<MapSnapshot, CoreError> {
        // The revision is read first: a commit landing between the reads makes the snapshot
        // newer than its revision, and a commit computed from it fails its revision check.
        let episode = self.episode(episode_id).await?;
        let objects = self.objects_of(&self.pool, episode_id).await?;
        let layers = self.map_layers(episode_id, &[]).await?;
        Ok(MapSnapshot {
            revision: episode.map_revision,
            objects,
            layers,
        })
    }

    async fn map_layers(
        &self,
        episode_id: &str,
        names: &[String],
    ) -> Result<Vec<MapLayer>, CoreError> {
        self.require_episode(episode_id).await?;
        let rows: Vec<LayerRow> = sqlx::query_as(
            "SELECT name, grid_cols, grid_rows, cell_m, origin_x, origin_z, cell_bytes, data \
             FROM map_layers WHERE episode_id = $1 ORDER BY name",
        )
        .bind(episode_id)
        .fetch_all(&self.pool)
        .await
        .map_err(db("reading map layers"))?;
        let mut layers: Vec<MapLayer> = rows.into_iter().map(|r| r.0).collect();
        if !names.is_empty() {
            layers.retain(|l| names.contains(&l.name));
        }
        Ok(layers)
    }

    async fn commit_map(
        &self,
        episode_id: &str,
        update: MapUpdate,
    ) -> Result<MapCommit, CoreError> {
        check_episode_id(episode_id)?;
        for o in &update.objects {
            check_object(o)?;
        }
        for l in &update.layers {
            l.validate()?;
            if l.name.is_empty() || l.name.len() > 64 {
                return Err(CoreError::invalid_argument(format!(
                    "map layer name {:?} must be 1 to 64 bytes",
                    l.name
                )));
            }
        }
        let expected = to_i64("map revision", update.expected_revision)?;
        let new_objects = update.objects.iter().filter(|o| o.object_id == 0).count() as i64;
        let mut tx = self
            .pool
            .begin()
            .await
            .map_err(db("starting a transaction"))?;
        // Compare-and-swap on the revision; the first statement writes (see the crate docs).
        let bumped = sqlx::query(
            "UPDATE episodes SET map_revision = map_revision + 1, \
             next_object_id = next_object_id + $3 \
             WHERE episode_id = $1 AND map_revision = $2 RETURNING map_revision, next_object_id",
        )
        .bind(episode_id)
        .bind(expected)
        .bind(new_objects)
        .fetch_optional(&mut *tx)
        .await
        .map_err(db("advancing the map revision"))?;
        let Some(bumped) = bumped else {
            let current: Option<(i64,)> =
                sqlx::query_as("SELECT map_revision FROM episodes WHERE episode_id = $1")
                    .bind(episode_id)
                    .fetch_optional(&mut *tx)
                    .await
                    .map_err(db("reading the map revision"))?;
            return match current {
                None => Err(no_episode(episode_id)),
                Some((rev,)) => Ok(MapCommit::Conflict {
                    current_revision: u64::try_from(rev)
                        .map_err(|_| corrupt("map revision", rev))?,
                }),
            };
        };
        let revision: i64 = bumped.try_get("map_revision").map_err(db("decoding"))?;
        let next_id: i64 = bumped.try_get("next_object_id").map_err(db("decoding"))?;
        let mut fresh_id = next_id - new_objects;
        // Objects to update must exist: one read of the episode's ids, then one batched upsert.
        if update.objects.iter().any(|o| o.object_id != 0) {
            let existing: Vec<(i64,)> =
                sqlx::query_as("SELECT object_id FROM objects WHERE episode_id = $1")
                    .bind(episode_id)
                    .fetch_all(&mut *tx)
                    .await
                    .map_err(db("reading object ids"))?;
            let existing: std::collections::HashSet<i64> =
                existing.into_iter().map(|(id,)| id).collect();
            if let Some(o) = update
                .objects
                .iter()
                .find(|o| o.object_id != 0 && !existing.contains(&(o.object_id as i64)))
            {
                // Dropping `tx` rolls everything back.
                return Err(CoreError::not_found(format!(
                    "episode {episode_id:?} has no object {} to update",
                    o.object_id
                )));
            }
        }
        let mut written = Vec::with_capacity(update.objects.len());
        for mut o in update.objects {
            if o.object_id == 0 {
                o.object_id =
                    u64::try_from(fresh_id).map_err(|_| corrupt("object id", fresh_id))?;
                fresh_id += 1;
            }
            written.push(o);
        }
        for chunk in written.chunks(OBJECTS_PER_STATEMENT) {
            let mut query = sqlx::query(sqlx::AssertSqlSafe(upsert_objects_sql(chunk.len())));
            for o in chunk {
                query = query
                    .bind(episode_id)
                    .bind(to_i64("object id", o.object_id)?)
                    .bind(&o.object_class)
                    .bind(o.center_xz[0])
                    .bind(o.center_xz[1])
                    .bind(o.center_y)
                    .bind(o.bbox_xz[0])
                    .bind(o.bbox_xz[1])
                    .bind(o.bbox_xz[2])
                    .bind(o.bbox_xz[3])
                    .bind(f64::from(o.score))
                    .bind(i64::from(o.observations))
                    .bind(i64::from(o.first_seen_step))
                    .bind(i64::from(o.last_seen_step));
            }
            query
                .execute(&mut *tx)
                .await
                .map_err(db("writing object memory"))?;
        }
        for &id in &update.removed {
            let done = sqlx::query("DELETE FROM objects WHERE episode_id = $1 AND object_id = $2")
                .bind(episode_id)
                .bind(to_i64("object id", id)?)
                .execute(&mut *tx)
                .await
                .map_err(db("removing merged objects"))?;
            if done.rows_affected() != 1 {
                return Err(CoreError::not_found(format!(
                    "episode {episode_id:?} has no object {id} to remove"
                )));
            }
        }
        for l in &update.layers {
            sqlx::query(
                "INSERT INTO map_layers (episode_id, name, grid_cols, grid_rows, cell_m, origin_x, \
                 origin_z, cell_bytes, data, revision) \
                 VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10) \
                 ON CONFLICT (episode_id, name) DO UPDATE SET grid_cols = excluded.grid_cols, \
                 grid_rows = excluded.grid_rows, cell_m = excluded.cell_m, origin_x = excluded.origin_x, \
                 origin_z = excluded.origin_z, cell_bytes = excluded.cell_bytes, \
                 data = excluded.data, revision = excluded.revision",
            )
            .bind(episode_id)
            .bind(&l.name)
            .bind(i64::from(l.cols))
            .bind(i64::from(l.rows))
            .bind(l.cell_m)
            .bind(l.origin_xz[0])
            .bind(l.origin_xz[1])
            .bind(i64::from(l.cell_bytes))
            .bind(l.data.clone())
            .bind(revision)
            .execute(&mut *tx)
            .await
            .map_err(db("writing map layers"))?;
        }
        tx.commit().await.map_err(db("committing"))?;
        Ok(MapCommit::Committed {
            revision: u64::try_from(revision).map_err(|_| corrupt("map revision", revision))?,
            objects: written,
        })
    }

    async fn reset_map(&self, episode_id: &str) -> Result<u32, CoreError> {
        let mut tx = self
            .pool
            .begin()
            .await
            .map_err(db("starting a transaction"))?;
        lock_episode(&mut tx, episode_id).await?;
        sqlx::query("UPDATE episodes SET map_revision = map_revision + 1 WHERE episode_id = $1")
            .bind(episode_id)
            .execute(&mut *tx)
            .await
            .map_err(db("advancing the map revision"))?;
        let removed = sqlx::query("DELETE FROM objects WHERE episode_id = $1")
            .bind(episode_id)
            .execute(&mut *tx)
            .await
            .map_err(db("clearing object memory"))?
            .rows_affected();
        sqlx::query("DELETE FROM map_layers WHERE episode_id = $1")
            .bind(episode_id)
            .execute(&mut *tx)
            .await
            .map_err(db("clearing map layers"))?;
        tx.commit().await.map_err(db("committing"))?;
        Ok(u32::try_from(removed).unwrap_or(u32::MAX))
    }
}
