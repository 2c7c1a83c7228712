//! The session guard of the simulator's gRPC adapter: which caller opened each session, the
//! token that every later call must carry, when it was last used, and the background sweeper
//! that closes idle sessions. It wraps any [`Simulator`], so the same rules hold for every
//! simulator served over gRPC; one [`SimulatorSessions`] is shared by every listener of a
//! server (the agent-facing one and the trusted one), so a session opened on either is used on
//! either with its token.
//!
//! What a call must show:
//!
//! * **the session token** (`x-tpmddn-session-token` metadata, [`SESSION_TOKEN_METADATA`]) that
//!   `CreateSession` returned: missing or wrong is `PermissionDenied` (compared in constant
//!   time);
//! * nothing else: the caller's identity ([`Caller`]) only counts its sessions against
//!   [`SessionLimits::max_per_caller`].

use std::collections::HashMap;
use std::fmt;
use std::net::{IpAddr, SocketAddr};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, Weak};
use std::time::{Duration, Instant};

use tonic::metadata::MetadataMap;
use tpmddn_core::ports::Simulator;
use tpmddn_core::scene::{SessionInfo, SessionSpec};
use tpmddn_core::{CoreError, ErrorKind, limits};

/// The gRPC metadata key carrying a session's token on every call after `CreateSession`.
pub const SESSION_TOKEN_METADATA: &str = "x-tpmddn-session-token";

/// The gRPC metadata key naming the caller (`Bearer TOKEN`), when present.
pub const AUTHORIZATION_METADATA: &str = "authorization";

/// How long a session may go without a call before the server closes it (10 minutes).
pub const DEFAULT_SESSION_IDLE_TIMEOUT: Duration = Duration::from_secs(10 * 60);

/// How many open sessions one caller may hold (64).
pub const DEFAULT_MAX_SESSIONS_PER_CALLER: usize = 64;

/// Longest bearer token accepted in `authorization` metadata, bytes.
pub const MAX_BEARER_TOKEN_BYTES: usize = 1024;

/// Longest pause between two sweeps for idle sessions (a sweep runs every tenth of the idle
/// timeout, at most this long and at least [`MIN_SWEEP_PERIOD`]): a session is closed between
/// its idle timeout and that plus one sweep period after its last call, and refused from its
/// idle timeout on in any case.
pub const MAX_SWEEP_PERIOD: Duration = Duration::from_secs(30);

/// Shortest pause between two sweeps.
pub const MIN_SWEEP_PERIOD: Duration = Duration::from_millis(10);

/// The bounds on sessions a server enforces (besides the simulator's own `--max-sessions`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SessionLimits {
    /// A session unused this long is closed ([`DEFAULT_SESSION_IDLE_TIMEOUT`]).
    pub idle_timeout: Duration,
    /// Most open sessions one [`Caller`] may hold ([`DEFAULT_MAX_SESSIONS_PER_CALLER`]).
    pub max_per_caller: usize,
}

impl Default for SessionLimits {
    fn default() -> Self {
        SessionLimits {
            idle_timeout: DEFAULT_SESSION_IDLE_TIMEOUT,
            max_per_caller: DEFAULT_MAX_SESSIONS_PER_CALLER,
        }
    }
}

impl SessionLimits {
    /// Checks that the idle timeout is positive and a caller may hold at least one session.
    pub fn validate(&self) -> Result<(), CoreError> {
        if self.idle_timeout.is_zero() {
            return Err(CoreError::invalid_argument(
                "session idle timeout: must be positive",
            ));
        }
        if self.max_per_caller == 0 {
            return Err(CoreError::invalid_argument(
                "max sessions per caller: must be at least 1",
            ));
        }
        Ok(())
    }

    /// The pause between two sweeps for idle sessions: a tenth of the idle timeout, within
    /// [`MIN_SWEEP_PERIOD`] and [`MAX_SWEEP_PERIOD`].
    pub fn sweep_period(&self) -> Duration {
        (self.idle_timeout / 10).clamp(MIN_SWEEP_PERIOD, MAX_SWEEP_PERIOD)
    }
}

/// Which calls a listener serves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Listener {
    /// Facing agents: every call but the ground-truth ones (`GetSceneInfo`,
    /// `GeodesicDistance`), which answer `PermissionDenied`.
    Agent,
    /// Reachable only by trusted in-cluster callers (the evaluator, the leaderboard's
    /// replayer, tests): every call.
    Trusted,
}

/// Who opened a session, for the per-caller cap: the `authorization: Bearer TOKEN` metadata
/// when present, else the peer's IP address (IPv4-mapped IPv6 as IPv4). The bearer token is
/// not verified (it names the caller, nothing more) until participants have credentials.
#[derive(Clone, PartialEq, Eq, Hash)]
pub enum Caller {
    /// A caller that sent `authorization: Bearer TOKEN`.
    Bearer(String),
    /// A caller without `authorization`, by its IP address.
    Peer(IpAddr),
    /// A caller with neither (a transport that gives no peer address).
    Unknown,
}

impl fmt::Debug for Caller {
    // The token stays out of logs and messages.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(self, f)
    }
}

impl fmt::Display for Caller {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Caller::Bearer(_) => f.write_str("this caller (its bearer token)"),
            Caller::Peer(ip) => write!(f, "this caller (peer {ip})"),
            Caller::Unknown => f.write_str("this caller (no peer address)"),
        }
    }
}

impl Caller {
    /// The caller of a request with `metadata` from `peer`. An `authorization` value that is
    /// not `Bearer TOKEN` (visible ASCII) is `Unauthenticated`; a token longer than
    /// [`MAX_BEARER_TOKEN_BYTES`] is `InvalidArgument`.
    pub fn of(metadata: &MetadataMap, peer: Option<SocketAddr>) -> Result<Caller, CoreError> {
        let Some(value) = metadata.get(AUTHORIZATION_METADATA) else {
            return Ok(match peer {
                Some(addr) => Caller::Peer(addr.ip().to_canonical()),
                None => Caller::Unknown,
            });
        };
        let unauthenticated = || {
            CoreError::new(
                ErrorKind::Unauthenticated,
                "authorization metadata: expected `Bearer TOKEN`",
            )
        };
        let text = value.to_str().map_err(|_| unauthenticated())?;
        let token =
            crate::serving::rate_limit::bearer_token_of(text).ok_or_else(unauthenticated)?;
        limits::check_len("authorization bearer token", token, MAX_BEARER_TOKEN_BYTES)?;
        Ok(Caller::Bearer(token.to_string()))
    }
}

/// A duration as people write it: `10m`, `30s`, `1h30m`, `250ms`.
pub fn format_duration(d: Duration) -> String {
    let ms = d.as_millis();
    if ms == 0 || !ms.is_multiple_of(1000) {
        return format!("{ms}ms");
    }
    let mut s = (ms / 1000) as u64;
    let mut out = String::new();
    for (unit, size) in [("h", 3600), ("m", 60), ("s", 1)] {
        if s >= size {
            out.push_str(&format!("{}{unit}", s / size));
            s %= size;
        }
    }
    out
}

/// One open session as the guard sees it.
struct Entry {
    /// The token every call must carry.
    token: String,
    /// Who opened it.
    owner: Caller,
    /// When a call last started or ended on it.
    last_use: Instant,
    /// Calls on it in progress (a busy session never expires).
    busy: u32,
}

#[derive(Default)]
struct State {
    sessions: HashMap<String, Entry>,
    /// Sessions being opened, by caller (they count against the cap until they are open).
    opening: HashMap<Caller, usize>,
}

struct Shared<S: ?Sized> {
    limits: SessionLimits,
    state: Mutex<State>,
    sweeping: AtomicBool,
    simulator: Arc<S>,
}

/// The session table of a simulator served over gRPC: opens sessions for callers within their
/// cap, hands out and checks session tokens, and closes sessions left idle. Clones share the
/// table; give every listener of one server the same one
/// ([`SimulatorSessions::service`]).
pub struct SimulatorSessions<S: ?Sized> {
    shared: Arc<Shared<S>>,
}

impl<S: ?Sized> Clone for SimulatorSessions<S> {
    fn clone(&self) -> Self {
        SimulatorSessions {
            shared: Arc::clone(&self.shared),
        }
    }
}

impl<S: ?Sized> fmt::Debug for SimulatorSessions<S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("SimulatorSessions")
            .field("limits", &self.shared.limits)
            .field("open", &lock(&self.shared.state).sessions.len())
            .finish_non_exhaustive()
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic while holding the lock leaves plain data behind; keep serving.
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// Whether two tokens are equal, in time that depends only on their lengths.
fn same_token(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// A call in progress on a session: while it lives the session does not expire; when it ends
/// the session's last use is now.
pub struct Lease<'a, S: ?Sized> {
    shared: &'a Shared<S>,
    session_id: String,
}

impl<S: ?Sized> Drop for Lease<'_, S> {
    fn drop(&mut self) {
        let mut state = lock(&self.shared.state);
        if let Some(e) = state.sessions.get_mut(&self.session_id) {
            e.busy = e.busy.saturating_sub(1);
            e.last_use = Instant::now();
        }
    }
}

/// A reservation of one of a caller's session slots while its session is being opened.
struct Opening<'a, S: ?Sized> {
    shared: &'a Shared<S>,
    caller: Caller,
}

impl<S: ?Sized> Drop for Opening<'_, S> {
    fn drop(&mut self) {
        let mut state = lock(&self.shared.state);
        if let Some(n) = state.opening.get_mut(&self.caller) {
            *n = n.saturating_sub(1);
            if *n == 0 {
                state.opening.remove(&self.caller);
            }
        }
    }
}

impl<S> SimulatorSessions<S>
where
    S: Simulator + ?Sized + 'static,
{
    /// A table over `simulator` with `limits`. The sweeper starts with the first session
    /// opened (it needs a tokio runtime) and stops when the table is dropped.
    pub fn new(simulator: Arc<S>, limits: SessionLimits) -> Self {
        SimulatorSessions {
            shared: Arc::new(Shared {
                limits,
                state: Mutex::new(State::default()),
                sweeping: AtomicBool::new(false),
                simulator,
            }),
        }
    }

    /// The simulator behind the table.
    pub fn simulator(&self) -> &Arc<S> {
        &self.shared.simulator
    }

    /// The limits enforced.
    pub fn limits(&self) -> SessionLimits {
        self.shared.limits
    }

    /// Number of sessions open through this table.
    pub fn open_sessions(&self) -> usize {
        lock(&self.shared.state).sessions.len()
    }

    /// Opens a session for `caller` and returns it with its new token. `ResourceExhausted`
    /// when the caller already holds [`SessionLimits::max_per_caller`] sessions (counting
    /// those being opened); the simulator's own errors as they are.
    pub async fn create(
        &self,
        caller: Caller,
        spec: SessionSpec,
    ) -> Result<(SessionInfo, String), CoreError> {
        self.ensure_sweeper();
        let token = limits::unguessable_id("t")?;
        let opening = {
            let mut state = lock(&self.shared.state);
            let open = state
                .sessions
                .values()
                .filter(|e| e.owner == caller)
                .count();
            let held = open + state.opening.get(&caller).copied().unwrap_or(0);
            let max = self.shared.limits.max_per_caller;
            if held >= max {
                return Err(CoreError::resource_exhausted(format!(
                    "{caller} holds {held} open sessions, at most {max} per caller: close some \
                     first (idle ones close after {})",
                    format_duration(self.shared.limits.idle_timeout)
                )));
            }
            *state.opening.entry(caller.clone()).or_default() += 1;
            Opening {
                shared: &self.shared,
                caller: caller.clone(),
            }
        };
        let info = self.shared.simulator.create_session(spec).await?;
        {
            let mut state = lock(&self.shared.state);
            if state.sessions.contains_key(&info.session_id) {
                drop(state);
                return Err(CoreError::internal(format!(
                    "the simulator opened session {:?} twice",
                    info.session_id
                )));
            }
            state.sessions.insert(
                info.session_id.clone(),
                Entry {
                    token: token.clone(),
                    owner: caller,
                    last_use: Instant::now(),
                    busy: 0,
                },
            );
        }
        drop(opening);
        Ok((info, token))
    }

    /// Admits one call on `session_id` carrying `token`: `InvalidArgument` for an id over
    /// [`limits::MAX_ID_BYTES`], `NotFound` for a session that is unknown, closed or idle past
    /// the timeout (which is then closed), `PermissionDenied` for a missing or wrong token.
    pub async fn lease(
        &self,
        session_id: &str,
        token: Option<&str>,
    ) -> Result<Lease<'_, S>, CoreError> {
        limits::check_len("session_id", session_id, limits::MAX_ID_BYTES)?;
        let now = Instant::now();
        let expired = {
            let mut state = lock(&self.shared.state);
            let Some(entry) = state.sessions.get_mut(session_id) else {
                return Err(self.not_found(session_id));
            };
            if entry.busy == 0
                && now.duration_since(entry.last_use) >= self.shared.limits.idle_timeout
            {
                state.sessions.remove(session_id);
                true
            } else {
                let Some(token) = token else {
                    return Err(CoreError::permission_denied(format!(
                        "{SESSION_TOKEN_METADATA} metadata: missing; every call on session \
                         {session_id:?} must carry the session token CreateSession returned"
                    )));
                };
                if !same_token(token.as_bytes(), entry.token.as_bytes()) {
                    return Err(CoreError::permission_denied(format!(
                        "{SESSION_TOKEN_METADATA} metadata: not the token of session \
                         {session_id:?}"
                    )));
                }
                entry.busy += 1;
                entry.last_use = now;
                false
            }
        };
        if expired {
            self.close_expired(session_id).await;
            return Err(self.not_found(session_id));
        }
        Ok(Lease {
            shared: &self.shared,
            session_id: session_id.to_string(),
        })
    }

    /// Closes the session of `lease` in the simulator and forgets it (also when the simulator
    /// no longer had it).
    pub async fn close(&self, lease: Lease<'_, S>) -> Result<(), CoreError> {
        let result = self.shared.simulator.close_session(&lease.session_id).await;
        if result.is_ok()
            || result
                .as_ref()
                .is_err_and(|e| e.kind == ErrorKind::NotFound)
        {
            lock(&self.shared.state).sessions.remove(&lease.session_id);
        }
        result
    }

    /// The error for a session this table does not have.
    fn not_found(&self, session_id: &str) -> CoreError {
        CoreError::not_found(format!(
            "no session {session_id:?}: it expired (no call for {}), was closed, or never existed",
            format_duration(self.shared.limits.idle_timeout)
        ))
    }

    /// Closes an expired session in the simulator (already gone from the table).
    async fn close_expired(&self, session_id: &str) {
        close_expired(&self.shared, session_id).await;
    }

    /// Starts the sweeper, once, if there is a runtime to run it on.
    fn ensure_sweeper(&self) {
        let Ok(runtime) = tokio::runtime::Handle::try_current() else {
            return;
        };
        if self.shared.sweeping.swap(true, Ordering::AcqRel) {
            return;
        }
        let weak = Arc::downgrade(&self.shared);
        let period = self.shared.limits.sweep_period();
        runtime.spawn(sweep(weak, period));
    }
}

/// Closes `session_id` in the simulator after it expired, logging the outcome.
async fn close_expired<S: Simulator + ?Sized>(shared: &Shared<S>, session_id: &str) {
    match shared.simulator.close_session(session_id).await {
        Ok(()) => tracing::info!(
            session_id,
            idle = %format_duration(shared.limits.idle_timeout),
            "closed an idle session"
        ),
        Err(e) if e.kind == ErrorKind::NotFound => {}
        Err(e) => tracing::error!(session_id, error = %e, "closing an idle session failed"),
    }
}

/// Every `period`, closes the sessions idle past the timeout, until the table is dropped.
async fn sweep<S: Simulator + ?Sized + 'static>(weak: Weak<Shared<S>>, period: Duration) {
    loop {
        tokio::time::sleep(period).await;
        let Some(shared) = weak.upgrade() else {
            return;
        };
        let now = Instant::now();
        let expired: Vec<String> = {
            let mut state = lock(&shared.state);
            let idle = shared.limits.idle_timeout;
            let ids: Vec<String> = state
                .sessions
                .iter()
                .filter(|(_, e)| e.busy == 0 && now.duration_since(e.last_use) >= idle)
                .map(|(id, _)| id.clone())
                .collect();
            for id in &ids {
                state.sessions.remove(id);
            }
            ids
        };
        for id in expired {
            close_expired(&shared, &id).await;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_print_as_people_write_them() {
        assert_eq!(format_duration(Duration::from_secs(600)), "10m");
        assert_eq!(format_duration(Duration::from_secs(30)), "30s");
        assert_eq!(format_duration(Duration::from_secs(5400)), "1h30m");
        assert_eq!(format_duration(Duration::from_millis(250)), "250ms");
    }

    #[test]
    fn tokens_compare_equal_only_when_identical() {
        assert!(same_token(b"t-abc", b"t-abc"));
        assert!(!same_token(b"t-abc", b"t-abd"));
        assert!(!same_token(b"t-abc", b"t-ab"));
    }

    #[test]
    fn the_caller_is_the_bearer_token_else_the_peer_address() {
        let peer: SocketAddr = "[::ffff:10.0.0.7]:4000".parse().unwrap();
        let mut m = MetadataMap::new();
        assert_eq!(
            Caller::of(&m, Some(peer)).unwrap(),
            Caller::Peer("10.0.0.7".parse().unwrap())
        );
        assert_eq!(Caller::of(&m, None).unwrap(), Caller::Unknown);
        m.insert(AUTHORIZATION_METADATA, "Bearer abc".parse().unwrap());
        assert_eq!(
            Caller::of(&m, Some(peer)).unwrap(),
            Caller::Bearer("abc".into())
        );
        assert!(!format!("{:?}", Caller::Bearer("abc".into())).contains("abc"));
        m.insert(AUTHORIZATION_METADATA, "Basic abc".parse().unwrap());
        assert_eq!(
            Caller::of(&m, Some(peer)).unwrap_err().kind,
            ErrorKind::Unauthenticated
        );
        let long = format!("Bearer {}", "x".repeat(MAX_BEARER_TOKEN_BYTES + 1));
        m.insert(AUTHORIZATION_METADATA, long.parse().unwrap());
        assert_eq!(
            Caller::of(&m, Some(peer)).unwrap_err().kind,
            ErrorKind::InvalidArgument
        );
    }

    #[test]
    fn sweeps_run_every_tenth_of_the_timeout_within_bounds() {
        let at = |idle| SessionLimits {
            idle_timeout: idle,
            max_per_caller: 1,
        };
        assert_eq!(
            at(Duration::from_secs(600)).sweep_period(),
            MAX_SWEEP_PERIOD
        );
        assert_eq!(
            at(Duration::from_secs(10)).sweep_period(),
            Duration::from_secs(1)
        );
        assert_eq!(
            at(Duration::from_millis(20)).sweep_period(),
            MIN_SWEEP_PERIOD
        );
        assert!(at(Duration::ZERO).validate().is_err());
        assert!(SessionLimits::default().validate().is_ok());
    }
}
