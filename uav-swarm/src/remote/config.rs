//! The Zenoh configuration of every session of ours: the given endpoint only,
//! multicast scouting and gossip off (nothing is discovered, nothing is
//! contacted but that endpoint), a short lease so that a UAV that loses its
//! network is noticed within seconds.

use std::path::Path;
use std::time::Duration;

use anyhow::Context;

/// The largest Zenoh configuration file read (`--zenoh-config`): 1 MiB.
const MAX_CONFIG_BYTES: u64 = 1 << 20;
/// How long a remote UAV tries to reach its gateway before giving up.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(3);
/// A session's lease: a peer silent this long (no keep-alive; its network
/// is gone) is dropped, and its liveliness tokens with it.
const LEASE: Duration = Duration::from_secs(3);

pub use crate::endpoint::Endpoint;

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
        Some(path) => {
            let text = shared::limits::read_text_capped(path, MAX_CONFIG_BYTES)
                .map_err(|e| match e {
                    shared::limits::CappedRead::Io(e) => anyhow::Error::new(e),
                    shared::limits::CappedRead::TooLarge(n) => anyhow::anyhow!(
                        "{n} bytes, over the {MAX_CONFIG_BYTES} a Zenoh configuration may have"
                    ),
                })
                .with_context(|| format!("reading the Zenoh configuration {}", path.display()))?;
            zenoh::Config::from_json5(&text)
                .map_err(|e| anyhow::anyhow!("{e}"))
                .with_context(|| format!("reading the Zenoh configuration {}", path.display()))?
        }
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
    use crate::endpoint::DEFAULT_LISTEN;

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
