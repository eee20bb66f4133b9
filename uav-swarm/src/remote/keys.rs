//! The Zenoh key expressions of remote UAVs.
//!
//! - `active-perception/gateway/<run>`: the gateway's liveliness token.
//! - `active-perception/uav/<id>/<zid>`: a remote UAV's liveliness token,
//!   naming its id and its session's Zenoh id.
//! - `active-perception/uav/<id>/<zid>/<what>`: the remote UAV's queryable,
//!   `what` one of [`ANNOUNCE`], [`WELCOME`], [`OBSERVE`], [`BYE`] (one key
//!   per session, so that two sessions claiming one id never share a key).

use zenoh::session::ZenohId;

/// The prefix of every key.
const ROOT: &str = "active-perception";
/// The remote UAV's announcement (id, cost, sensor, patrol).
pub const ANNOUNCE: &str = "announce";
/// The run's answer to the join (seed, map, resolved patrol).
pub const WELCOME: &str = "welcome";
/// One observe request.
pub const OBSERVE: &str = "observe";
/// The gateway is done with the UAV (run over, refused, stopped).
pub const BYE: &str = "bye";

/// The gateway tokens of every run.
pub fn gateways() -> String {
    format!("{ROOT}/gateway/*")
}

/// The gateway token of run `run`.
pub fn gateway(run: &str) -> String {
    format!("{ROOT}/gateway/{run}")
}

/// The run of a gateway token's key.
pub fn gateway_run(key: &str) -> Option<&str> {
    key.strip_prefix(ROOT)?.strip_prefix("/gateway/")
}

/// The tokens of every remote UAV.
pub fn uavs() -> String {
    format!("{ROOT}/uav/*/*")
}

/// The token of UAV `id` of session `zid`.
pub fn uav(id: u32, zid: &ZenohId) -> String {
    format!("{ROOT}/uav/{id}/{zid}")
}

/// The queryables of UAV `id` of session `zid`.
pub fn uav_queries(id: u32, zid: &ZenohId) -> String {
    format!("{ROOT}/uav/{id}/{zid}/*")
}

/// The key of `what` of UAV `id` of session `zid`.
pub fn uav_query(id: u32, zid: &ZenohId, what: &str) -> String {
    format!("{ROOT}/uav/{id}/{zid}/{what}")
}

/// The id and session of a UAV token's key (`None` if it is not one).
pub fn parse_uav(key: &str) -> Option<(u32, ZenohId)> {
    let rest = key.strip_prefix(ROOT)?.strip_prefix("/uav/")?;
    let (id, zid) = rest.split_once('/')?;
    if zid.contains('/') || id.len() > 10 {
        return None;
    }
    Some((id.parse().ok()?, zid.parse().ok()?))
}

/// The last part of a queryable's key.
pub fn what(key: &str) -> &str {
    key.rsplit('/').next().unwrap_or("")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_uav_key_names_its_id_and_session() {
        let zid: ZenohId = "a1b2c3".parse().expect("a zid");
        let key = uav(20, &zid);
        assert_eq!(parse_uav(&key), Some((20, zid)));
        assert_eq!(parse_uav("active-perception/uav/x/a1b2c3"), None);
        assert_eq!(parse_uav("active-perception/uav/20/a1b2c3/observe"), None);
        assert_eq!(parse_uav("other/uav/20/a1b2c3"), None);
        assert_eq!(what(&uav_query(20, &zid, OBSERVE)), OBSERVE);
        assert_eq!(gateway_run(&gateway("t1")), Some("t1"));
    }
}
