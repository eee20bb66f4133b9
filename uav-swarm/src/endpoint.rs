//! The endpoints a user gives (`--listen`, `--connect`), checked at the
//! command line in every build, so that a flag is refused for what it says
//! before the build is asked whether it has remote UAVs at all
//! ([`crate::remote`], the `remote` feature).

use shared::limits::echo;

/// The gateway's default endpoint: loopback only.
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:7447";
/// The transports this build can use (`tls` with the `secure` feature).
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
    #[cfg(feature = "remote")]
    pub fn port(&self) -> u16 {
        self.port
    }

    /// This endpoint on `port` instead.
    #[cfg(feature = "remote")]
    pub fn with_port(&self, port: u16) -> Endpoint {
        Endpoint {
            port,
            ..self.clone()
        }
    }

    /// The host, as written (IPv6 in brackets).
    #[cfg(feature = "remote")]
    pub fn host(&self) -> &str {
        &self.host
    }
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}:{}", self.scheme, self.host, self.port)
    }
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
}
