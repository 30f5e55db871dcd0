//! One Zenoh session configuration for the appliance, the simulated robot and remote monitors.

use serde::Deserialize;

use crate::access::{ZenohAccess, ZenohAuth};
use crate::TransportError;

/// The `[zenoh]` table of the appliance config. Defaults: peer mode on loopback, no multicast
/// scouting (nothing leaves the machine); a real robot names its router or bridge in `connect`.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ZenohSettings {
    /// "peer", "client" or "router".
    pub mode: String,
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    pub multicast_scouting: bool,
    /// zenoh-bridge-ros1's namespace chunk: "" for every released bridge (keys
    /// `{type}/{md5}/{topic}`), the bridge's `bridge_namespace` setting for one built from its main
    /// branch (keys `{type}/{md5}/{namespace}/{topic}`).
    #[serde(default)]
    pub bridge_namespace: String,
    /// Who this node is to its peers and whom it lets in (none by default: loopback development).
    pub auth: ZenohAuth,
    /// Which authenticated users may do what (none by default: no access control).
    pub access: ZenohAccess,
}

impl Default for ZenohSettings {
    fn default() -> Self {
        ZenohSettings {
            mode: "peer".into(),
            listen: vec!["tcp/127.0.0.1:7447".into()],
            connect: vec![],
            multicast_scouting: false,
            bridge_namespace: String::new(),
            auth: ZenohAuth::default(),
            access: ZenohAccess::default(),
        }
    }
}

impl ZenohSettings {
    /// Settings for a second peer that connects to `endpoint` and listens nowhere.
    pub fn peer_connecting_to(endpoint: &str) -> Self {
        ZenohSettings {
            listen: vec![],
            connect: vec![endpoint.to_string()],
            ..Default::default()
        }
    }

    /// The same, presenting `auth`'s user (the simulated robot or a monitor of an appliance that
    /// requires authentication).
    pub fn peer_connecting_as(endpoint: &str, auth: ZenohAuth) -> Self {
        ZenohSettings {
            auth,
            ..Self::peer_connecting_to(endpoint)
        }
    }

    pub fn to_config(&self) -> Result<zenoh::Config, TransportError> {
        if !["peer", "client", "router"].contains(&self.mode.as_str()) {
            return Err(TransportError::Config(format!(
                "zenoh.mode: '{}' is not peer, client or router",
                self.mode
            )));
        }
        let mut c = zenoh::Config::default();
        let set = set_json5;
        set(&mut c, "mode", format!("\"{}\"", self.mode))?;
        set(
            &mut c,
            "scouting/multicast/enabled",
            self.multicast_scouting.to_string(),
        )?;
        set(&mut c, "scouting/gossip/enabled", "false".into())?;
        set(
            &mut c,
            "listen/endpoints",
            serde_json::to_string(&self.listen).expect("strings"),
        )?;
        set(
            &mut c,
            "connect/endpoints",
            serde_json::to_string(&self.connect).expect("strings"),
        )?;
        // Retry a missing peer quickly and keep at it: the demo starts both sides at once, and a monitor
        // started first must join an episode (seconds long in simulation) while it runs.
        set(
            &mut c,
            "connect/retry",
            "{period_init_ms: 100, period_max_ms: 250, period_increase_factor: 2}".into(),
        )?;
        crate::access::configure(&mut c, &self.auth, &self.access, &self.bridge_namespace)?;
        Ok(c)
    }

    pub async fn open(&self) -> Result<zenoh::Session, TransportError> {
        zenoh::open(self.to_config()?).await.map_err(|e| {
            TransportError::Zenoh(format!(
                "opening a session ({:?} listen {:?} connect {:?}): {e}",
                self.mode, self.listen, self.connect
            ))
        })
    }
}

/// Sets Zenoh config key `k` (a path like "scouting/multicast/enabled") to the JSON5 value `v`.
pub(crate) fn set_json5(c: &mut zenoh::Config, k: &str, v: String) -> Result<(), TransportError> {
    c.insert_json5(k, &v)
        .map_err(|e| TransportError::Config(format!("zenoh.{k}: {e}")))
}
