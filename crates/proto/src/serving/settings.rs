//! [`ServeSettings`]: the numbers of the guards, with their documented defaults.

use std::time::Duration;

use tpmddn_core::CoreError;

use crate::MAX_MESSAGE_BYTES;

/// What a shed request is told to wait before retrying.
pub(crate) const RETRY_AFTER: Duration = Duration::from_secs(1);

/// Requests a second allowed to one bearer token, and how many may come at once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TokenRate {
    /// Sustained requests a second (> 0).
    pub per_second: f64,
    /// Requests allowed in a burst (≥ 1).
    pub burst: u32,
}

/// The guards of one server (see the [module](super) documentation). `Default` gives the
/// documented defaults; `tpmddn serve` sets each from a flag or its `TPMDDN_*` variable.
#[derive(Debug, Clone, PartialEq)]
pub struct ServeSettings {
    /// Longest a request may take to its response headers (60 s). A gRPC caller's shorter
    /// `grpc-timeout` wins. Streams that have started are not cut.
    pub request_timeout: Duration,
    /// Longest an HTTP/1 client may take to send a request's headers, which is also how long an
    /// idle keep-alive connection is kept (10 s).
    pub header_read_timeout: Duration,
    /// Most connections open at once (4,096); a connection over the cap is closed when
    /// accepted.
    pub max_connections: usize,
    /// Most requests in flight at once across the server (512); more are shed at once
    /// (`UNAVAILABLE` / 503 with a retry-after of one second).
    pub max_in_flight: usize,
    /// Largest request: a gRPC message or a REST body, bytes (64 MiB for the services that
    /// carry frames; the episodes API and the leaderboard use [`API_MAX_REQUEST_BYTES`]).
    /// At most [`MAX_MESSAGE_BYTES`].
    pub max_request_bytes: usize,
    /// Rate limit of each bearer token; `None`: none (1,000 a second, bursts of 2,000, by
    /// default).
    pub token_rate: Option<TokenRate>,
    /// How long in-flight work may take to finish after a shutdown signal (30 s).
    pub shutdown_grace: Duration,
}

/// The largest request of the episodes API and the leaderboard, gRPC and REST alike (16 MiB:
/// a custom episode's house JSON is at most 8 MiB).
pub const API_MAX_REQUEST_BYTES: usize = 16 * 1024 * 1024;

impl Default for ServeSettings {
    fn default() -> Self {
        ServeSettings {
            request_timeout: Duration::from_secs(60),
            header_read_timeout: Duration::from_secs(10),
            max_connections: 4096,
            max_in_flight: 512,
            max_request_bytes: MAX_MESSAGE_BYTES,
            token_rate: Some(TokenRate {
                per_second: 1000.0,
                burst: 2000,
            }),
            shutdown_grace: Duration::from_secs(30),
        }
    }
}

impl ServeSettings {
    /// The defaults of an API server (the episodes API, the leaderboard): as
    /// [`Default`], with requests of at most [`API_MAX_REQUEST_BYTES`].
    pub fn api() -> Self {
        ServeSettings {
            max_request_bytes: API_MAX_REQUEST_BYTES,
            ..ServeSettings::default()
        }
    }

    /// Checks every number is in range, naming the setting.
    pub fn validate(&self) -> Result<(), CoreError> {
        let positive = |name: &str, d: Duration| {
            if d.is_zero() {
                Err(CoreError::invalid_argument(format!(
                    "{name} must be positive"
                )))
            } else {
                Ok(())
            }
        };
        positive("request_timeout", self.request_timeout)?;
        positive("header_read_timeout", self.header_read_timeout)?;
        if self.max_connections == 0 || self.max_in_flight == 0 {
            return Err(CoreError::invalid_argument(
                "max_connections and max_in_flight must be at least 1",
            ));
        }
        if self.max_request_bytes == 0 || self.max_request_bytes > MAX_MESSAGE_BYTES {
            return Err(CoreError::invalid_argument(format!(
                "max_request_bytes must be 1 to {MAX_MESSAGE_BYTES}, got {}",
                self.max_request_bytes
            )));
        }
        if let Some(rate) = self.token_rate
            && !(rate.per_second.is_finite() && rate.per_second > 0.0 && rate.burst >= 1)
        {
            return Err(CoreError::invalid_argument(format!(
                "token rate must be positive with a burst of at least 1, got {} a second, burst {}",
                rate.per_second, rate.burst
            )));
        }
        Ok(())
    }
}

/// Parses a duration: numbers with units (`250ms`, `30s`, `10m`, `2h`, `1h30m`, `1.5m`), or a
/// bare number of seconds (`600`, `1.5`). Negative, non-finite or unit-less garbage is
/// `InvalidArgument`.
pub fn parse_duration(text: &str) -> Result<Duration, CoreError> {
    let t = text.trim();
    let bad = || {
        CoreError::invalid_argument(format!(
            "{text:?} is not a duration like 10m, 30s, 1h30m, 250ms or 600"
        ))
    };
    if t.is_empty() {
        return Err(bad());
    }
    if let Ok(seconds) = t.parse::<f64>() {
        return Duration::try_from_secs_f64(seconds).map_err(|_| bad());
    }
    let mut total = Duration::ZERO;
    let mut rest = t;
    while !rest.is_empty() {
        let number_len = rest
            .find(|c: char| !(c.is_ascii_digit() || c == '.'))
            .ok_or_else(bad)?;
        let value: f64 = rest[..number_len].parse().map_err(|_| bad())?;
        rest = &rest[number_len..];
        let unit_len = rest
            .find(|c: char| c.is_ascii_digit() || c == '.')
            .unwrap_or(rest.len());
        let scale = match &rest[..unit_len] {
            "ms" => 1e-3,
            "s" => 1.0,
            "m" => 60.0,
            "h" => 3600.0,
            _ => return Err(bad()),
        };
        let part = Duration::try_from_secs_f64(value * scale).map_err(|_| bad())?;
        total = total.checked_add(part).ok_or_else(bad)?;
        rest = &rest[unit_len..];
    }
    Ok(total)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_parse_with_units_or_as_seconds() {
        assert_eq!(parse_duration("250ms").unwrap(), Duration::from_millis(250));
        assert_eq!(parse_duration("30s").unwrap(), Duration::from_secs(30));
        assert_eq!(parse_duration("10m").unwrap(), Duration::from_secs(600));
        assert_eq!(parse_duration("2h").unwrap(), Duration::from_secs(7200));
        assert_eq!(parse_duration("1.5").unwrap(), Duration::from_millis(1500));
        assert_eq!(parse_duration("1h30m").unwrap(), Duration::from_secs(5400));
        assert_eq!(parse_duration("1.5m").unwrap(), Duration::from_secs(90));
        assert_eq!(parse_duration("600").unwrap(), Duration::from_secs(600));
        for bad in [
            "",
            "ten",
            "5 parsecs",
            "-3s",
            "1e400",
            "m",
            "10 minutes",
            "5d",
        ] {
            assert!(parse_duration(bad).is_err(), "{bad:?} parsed");
        }
    }

    #[test]
    fn settings_out_of_range_are_refused_by_name() {
        assert!(ServeSettings::default().validate().is_ok());
        assert!(ServeSettings::api().validate().is_ok());
        let s = ServeSettings {
            max_request_bytes: MAX_MESSAGE_BYTES + 1,
            ..ServeSettings::default()
        };
        assert!(
            s.validate()
                .unwrap_err()
                .message
                .contains("max_request_bytes")
        );
        let s = ServeSettings {
            request_timeout: Duration::ZERO,
            ..ServeSettings::default()
        };
        assert!(
            s.validate()
                .unwrap_err()
                .message
                .contains("request_timeout")
        );
    }
}
