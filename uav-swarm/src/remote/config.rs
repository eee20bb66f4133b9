//! The endpoints a user gives (`--listen`, `--connect`) and the Zenoh
//! configuration of every session of ours: the given endpoint only,
//! multicast scouting and gossip off (nothing is discovered, nothing is
//! contacted but that endpoint), a short lease so that a UAV that loses its
//! network is noticed within seconds.

use std::path::Path;
use std::time::Duration;

use anyhow::Context;
use shared::limits::echo;

/// The gateway's default endpoint: loopback only.
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:7447";
/// How long a remote UAV tries to reach its gateway before giving up.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(3);
/// A session's lease: a peer silent this long (no keep-alive; its network
/// is gone) is dropped, and its liveliness tokens with it.
const LEASE: Duration = Duration::from_secs(3);

/// The transports this build can use.
#[cfg(not(feature = "secure"))]
const SCHEMES: &[&str] = &["tcp"];
#[cfg(feature = "secure")]
const SCHEMES: &[&str] = &["tcp", "tls"];

/// A checked Zenoh endpoint, `SCHEME/HOST:PORT`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Endpoint {
    scheme: String,
    host: String,
    port: u16,
}

impl Endpoint {
    /// Parses `tcp/HOST:PORT` (`HOST` a name, an IPv4 address or a
    /// bracketed IPv6 address).
    pub fn parse(s: &str) -> Result<Endpoint, String> {
        let example = "give SCHEME/HOST:PORT, e.g. tcp/127.0.0.1:7447";
        let Some((scheme, address)) = s.split_once('/') else {
            return Err(format!("'{}' is not a Zenoh endpoint: {example}", echo(s)));
        };
        if !SCHEMES.contains(&scheme) {
            return Err(format!(
                "'{}': scheme '{}' is not supported by this build (supported: {}); {example}",
                echo(s),
                echo(scheme),
                SCHEMES.join(", ")
            ));
        }
        let Some((host, port)) = address.rsplit_once(':') else {
            return Err(format!("'{}' has no port: {example}", echo(s)));
        };
        let port: u16 = port
            .parse()
            .map_err(|_| format!("'{}': '{}' is not a port (0 to 65535)", echo(s), echo(port)))?;
        let bracketed = host.starts_with('[') && host.ends_with(']') && host.len() > 2;
        let plain = !host.is_empty()
            && host
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '.' || c == '-');
        if !(bracketed || plain) || host.len() > 253 {
            return Err(format!(
                "'{}': '{}' is not a host name or address",
                echo(s),
                echo(host)
            ));
        }
        if bracketed
            && host[1..host.len() - 1]
                .parse::<std::net::Ipv6Addr>()
                .is_err()
        {
            return Err(format!(
                "'{}': '{}' is not an IPv6 address",
                echo(s),
                echo(host)
            ));
        }
        Ok(Endpoint {
            scheme: scheme.to_string(),
            host: host.to_string(),
            port,
        })
    }

    /// The port (0: any free port, for a listener).
    pub fn port(&self) -> u16 {
        self.port
    }

    /// This endpoint on `port` instead.
    pub fn with_port(&self, port: u16) -> Endpoint {
        Endpoint {
            port,
            ..self.clone()
        }
    }

    /// The host, as written (IPv6 in brackets).
    pub fn host(&self) -> &str {
        &self.host
    }
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}:{}", self.scheme, self.host, self.port)
    }
}

/// Whose session a configuration is for.
pub enum Side<'a> {
    /// The gateway: a peer listening on the endpoint.
    Listen(&'a Endpoint),
    /// A remote UAV: a client of the gateway at the endpoint.
    Connect(&'a Endpoint),
}

/// The configuration of one session: `file` (JSON5; e.g. TLS or
/// authentication settings) or Zenoh's defaults, then the mode, the one
/// endpoint, scouting and gossip off, the lease.
pub fn session_config(side: Side<'_>, file: Option<&Path>) -> anyhow::Result<zenoh::Config> {
    let mut config = match file {
        Some(path) => zenoh::Config::from_file(path)
            .map_err(|e| anyhow::anyhow!("{e}"))
            .with_context(|| format!("reading the Zenoh configuration {}", path.display()))?,
        None => zenoh::Config::default(),
    };
    let connect_ms = CONNECT_TIMEOUT.as_millis().to_string();
    let mut settings = vec![
        ("scouting/multicast/enabled", "false".to_string()),
        ("scouting/gossip/enabled", "false".to_string()),
        ("transport/link/tx/lease", LEASE.as_millis().to_string()),
    ];
    match side {
        Side::Listen(endpoint) => {
            settings.push(("mode", "\"peer\"".to_string()));
            settings.push(("listen/endpoints", format!("[\"{endpoint}\"]")));
            settings.push(("connect/endpoints", "[]".to_string()));
        }
        Side::Connect(endpoint) => {
            settings.push(("mode", "\"client\"".to_string()));
            settings.push(("connect/endpoints", format!("[\"{endpoint}\"]")));
            settings.push(("connect/timeout_ms", connect_ms));
            settings.push(("connect/exit_on_failure", "true".to_string()));
            settings.push(("listen/endpoints", "[]".to_string()));
        }
    }
    for (key, value) in settings {
        config
            .insert_json5(key, &value)
            .map_err(|e| anyhow::anyhow!("setting Zenoh's {key} to {value}: {e}"))?;
    }
    Ok(config)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_checked() {
        let ok = Endpoint::parse("tcp/127.0.0.1:7447").expect("valid");
        assert_eq!(ok.to_string(), "tcp/127.0.0.1:7447");
        assert_eq!(
            Endpoint::parse("tcp/[::1]:0").expect("valid").to_string(),
            "tcp/[::1]:0"
        );
        for (bad, why) in [
            ("nonsense", "is not a Zenoh endpoint"),
            ("udp/127.0.0.1:7447", "scheme 'udp' is not supported"),
            ("tcp/127.0.0.1", "has no port"),
            ("tcp/127.0.0.1:99999", "is not a port"),
            ("tcp/127.0.0.1:x", "is not a port"),
            ("tcp/:7447", "is not a host"),
            ("tcp/a b:7447", "is not a host"),
            ("tcp/[zz]:7447", "is not an IPv6 address"),
        ] {
            let e = Endpoint::parse(bad).expect_err(bad);
            assert!(e.contains(why), "{bad}: {e}");
        }
    }

    #[test]
    fn every_session_has_scouting_and_gossip_off() {
        let endpoint = Endpoint::parse(DEFAULT_LISTEN).expect("valid");
        for side in [Side::Listen(&endpoint), Side::Connect(&endpoint)] {
            let config = session_config(side, None).expect("a config");
            for key in ["scouting/multicast/enabled", "scouting/gossip/enabled"] {
                assert_eq!(config.get_json(key).expect(key), "false", "{key}");
            }
        }
    }
}
