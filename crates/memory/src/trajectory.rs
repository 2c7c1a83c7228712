//! [`TrajectoryMemory`] over SQL (table `trajectory`).

use async_trait::async_trait;
use tpmddn_core::memory::{TrajectoryMemory, TrajectoryStep};
use tpmddn_core::{CoreError, ErrorKind};

use crate::SqlMemoryBank;
use crate::episodes::lock_episode;
use crate::error::db;
use crate::rows::StepRow;

#[async_trait]
impl TrajectoryMemory for SqlMemoryBank {
    async fn record_step(&self, episode_id: &str, step: TrajectoryStep) -> Result<(), CoreError> {
        if !step.pose.is_finite() {
            return Err(CoreError::invalid_argument(
                "trajectory step: pose must be finite",
            ));
        }
        let mut tx = self
            .pool
            .begin()
            .await
            .map_err(db("starting a transaction"))?;
        lock_episode(&mut tx, episode_id).await?;
        let done = sqlx::query(
            "INSERT INTO trajectory (episode_id, step, action_name, feedback, x, z, yaw_deg, \
             horizon_deg) VALUES ($1, $2, $3, $4, $5, $6, $7, $8) \
             ON CONFLICT (episode_id, step) DO NOTHING",
        )
        .bind(episode_id)
        .bind(i64::from(step.step))
        .bind(step.action.name())
        .bind(step.feedback.name())
        .bind(step.pose.x)
        .bind(step.pose.z)
        .bind(step.pose.yaw_deg)
        .bind(step.pose.horizon_deg)
        .execute(&mut *tx)
        .await
        .map_err(db("recording the step"))?;
        if done.rows_affected() == 0 {
            return Err(CoreError::new(
                ErrorKind::AlreadyExists,
                format!("episode {episode_id:?} has a step {} already", step.step),
            ));
        }
        tx.commit().await.map_err(db("committing"))
    }

    async fn trajectory(&self, episode_id: &str) -> Result<Vec<TrajectoryStep>, CoreError> {
        self.require_episode(episode_id).await?;
        let rows: Vec<StepRow> = sqlx::query_as(
            "SELECT step, action_name, feedback, x, z, yaw_deg, horizon_deg FROM trajectory \
             WHERE episode_id = $1 ORDER BY step",
        )
        .bind(episode_id)
        .fetch_all(&self.pool)
        .await
        .map_err(db("reading the trajectory"))?;
        Ok(rows.into_iter().map(|r| r.0).collect())
    }
}
