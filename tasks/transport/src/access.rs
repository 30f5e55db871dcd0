//! Who may reach the appliance and what each may do: Zenoh's user/password authentication and its
//! access control (ACL), built from the appliance config's typed roles.
//!
//! The appliance is the hub: the robot's zenoh-bridge-ros1 (which listens nowhere), the speech peer,
//! monitors and remote task hosts all connect to it. Every peer must present a user from
//! `users_file` (only the accepting side learns who the other is, so the ACL can name it); the ACL
//! (default deny, both directions) then grants each role only its keys. A message the ACL denies is dropped inside Zenoh before any subscriber
//! of the appliance sees it.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use serde_json::{json, Value};

use crate::keys;
use crate::ros1;
use crate::TransportError;

/// `[zenoh.auth]`: the user this node presents, and the users it accepts.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ZenohAuth {
    /// The user this node presents when it connects to a peer ("" = none).
    pub user: String,
    /// A file holding that user's password on its first line (keep it mode 0600).
    pub password_file: Option<PathBuf>,
    /// A file of `user:password` lines. Set, every peer that connects to this node must present
    /// one of them, or its session is refused.
    pub users_file: Option<PathBuf>,
}

/// `[zenoh.access]`: which authenticated users play which role. All empty: no access control (the
/// loopback development profile).
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ZenohAccess {
    /// The robot's zenoh-bridge-ros1 (or the simulated robot): joint states, the head camera and the
    /// controllers' results in; goals, cancels and speech out.
    pub bridge: Vec<String>,
    /// The speech peer: the person's requests and answers in; what the robot says and the monitor
    /// stream out.
    pub speech: Vec<String>,
    /// Monitors: may subscribe to (and query) the monitor and log streams, and put nothing.
    pub monitors: Vec<String>,
    /// Hosts serving graph tasks (`invigorate serve`): the graph's edges and liveliness.
    pub graph_hosts: Vec<String>,
}

impl ZenohAccess {
    pub fn is_enabled(&self) -> bool {
        self.roles().iter().any(|(_, users, _)| !users.is_empty())
    }

    /// Each role: its name in the config, its users, and its keys in a bridge namespace.
    fn roles(&self) -> [Role<'_>; 4] {
        [
            ("bridge", &self.bridge, bridge_grants),
            ("speech", &self.speech, speech_grants),
            ("monitors", &self.monitors, |_| monitor_grants()),
            ("graph_hosts", &self.graph_hosts, |_| graph_grants()),
        ]
    }
}

type Role<'a> = (&'static str, &'a Vec<String>, fn(&str) -> Grants);

/// What a role may send to the appliance (`inbound`: their puts are let in, the appliance's
/// subscriptions are declared to them) and receive from it (`outbound`: their subscriptions are
/// let in, the appliance's puts reach them).
struct Grants {
    inbound: Vec<String>,
    outbound: Vec<String>,
}

/// The robot side's keys: exactly the types the appliance decodes, in the configured namespace.
fn bridge_grants(ns: &str) -> Grants {
    let mut inbound = vec![
        keys::ros_key(ros1::JOINT_STATE, ns, keys::JOINT_STATES),
        keys::ros_key(ros1::IMAGE, ns, keys::HEAD_CAMERA_IMAGE),
        keys::ros_key(ros1::POINT_CLOUD2, ns, keys::HEAD_CAMERA_POINTS),
        // The built-in simulated table's frames (the simulated robot plays the bridge).
        keys::SIM_FRAME.to_string(),
    ];
    let mut outbound = vec![keys::ros_key(ros1::STRING, ns, keys::SAY)];
    // (point_head is not used: the head is moved by a joint trajectory.)
    for a in [keys::ARM, keys::TORSO, keys::HEAD, keys::GRIPPER] {
        inbound.push(keys::ros_key(a.result, ns, &a.result_topic()));
        outbound.push(keys::ros_key(a.goal, ns, &a.goal_topic()));
        outbound.push(keys::ros_key(ros1::GOAL_ID, ns, &a.cancel_topic()));
    }
    Grants { inbound, outbound }
}

/// The ROS topics the robot's bridge carries for the appliance, as zenoh-bridge-ros1 names them
/// (a leading '/'): `published` by ROS nodes on the robot (joint states, the head camera,
/// controller results, a speech-to-text node's answers and requests), `subscribed` by them (goals,
/// cancels, speech). Read from the bridge's and the speech role's grants, which the access control
/// enforces, so nothing the appliance uses is missing and nothing else is there.
pub fn bridged_ros_topics() -> (Vec<String>, Vec<String>) {
    let topic = |key: &String| keys::ros_topic(key);
    let (bridge, speech) = (bridge_grants(""), speech_grants(""));
    let mut published: Vec<String> = bridge
        .inbound
        .iter()
        .chain(&speech.inbound)
        .filter_map(topic)
        .collect();
    let mut subscribed: Vec<String> = bridge
        .outbound
        .iter()
        .chain(&speech.outbound)
        .filter_map(topic)
        .collect();
    for v in [&mut published, &mut subscribed] {
        v.sort();
        v.dedup();
    }
    (published, subscribed)
}

fn speech_grants(ns: &str) -> Grants {
    Grants {
        inbound: vec![
            keys::ros_key(ros1::STRING, ns, keys::ANSWER),
            keys::ros_key(ros1::STRING, ns, keys::REQUEST),
        ],
        outbound: vec![
            keys::ros_key(ros1::STRING, ns, keys::SAY),
            format!("{}/**", keys::MONITOR_PREFIX),
        ],
    }
}

fn monitor_grants() -> Grants {
    Grants {
        inbound: vec![],
        outbound: vec![
            format!("{}/**", keys::MONITOR_PREFIX),
            format!("{}/**", keys::LOG_PREFIX),
        ],
    }
}

fn graph_grants() -> Grants {
    Grants {
        inbound: vec!["invigorate/graph/**".into()],
        outbound: vec!["invigorate/graph/**".into()],
    }
}

/// The ACL's messages of whoever has something to say, and of whoever wants to hear it.
const SENDING: &[&str] = &["put", "reply", "declare_queryable", "liveliness_token"];
const LISTENING: &[&str] = &[
    "declare_subscriber",
    "query",
    "declare_liveliness_subscriber",
    "liveliness_query",
];

fn rule(id: String, keys: &[String], messages: &[&str], flow: &str) -> Value {
    json!({
        "id": id,
        "permission": "allow",
        "flows": [flow],
        "messages": messages,
        "key_exprs": keys,
    })
}

/// The `access_control` section of the appliance's Zenoh config: default deny, in both
/// directions, and for each role the rules of its grants.
pub fn access_control_json(access: &ZenohAccess, namespace: &str) -> Value {
    let (mut rules, mut subjects, mut policies) = (vec![], vec![], vec![]);
    for (role, users, grants) in access.roles() {
        if users.is_empty() {
            continue;
        }
        let g = grants(namespace);
        let mut ids = vec![];
        let mut add = |what: &str, keys: &[String], messages: &[&str], flow: &str| {
            if !keys.is_empty() {
                let id = format!("{role}-{what}");
                rules.push(rule(id.clone(), keys, messages, flow));
                ids.push(id);
            }
        };
        // Theirs to send: their puts and replies in; the appliance's subscriptions and queries
        // declared to them (Zenoh routes a put only towards a declared subscriber).
        add("sends", &g.inbound, SENDING, "ingress");
        add("is-heard", &g.inbound, LISTENING, "egress");
        // Theirs to hear: their subscriptions and queries in; the appliance's puts out to them.
        add("listens", &g.outbound, LISTENING, "ingress");
        add("hears", &g.outbound, SENDING, "egress");
        let subject = format!("{role}-users");
        subjects.push(json!({ "id": subject, "usernames": users }));
        policies.push(json!({ "id": role, "rules": ids, "subjects": [subject] }));
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

fn read_password(path: &Path) -> Result<String, TransportError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        TransportError::Config(format!("zenoh.auth.password_file {}: {e}", path.display()))
    })?;
    match text.lines().next().map(str::trim) {
        Some(p) if !p.is_empty() => Ok(p.to_string()),
        _ => Err(TransportError::Config(format!(
            "zenoh.auth.password_file {}: empty (the password goes on its first line)",
            path.display()
        ))),
    }
}

/// The users `users_file` accepts, each line checked as Zenoh reads it (`user:password`).
pub fn read_users(path: &Path) -> Result<Vec<String>, TransportError> {
    let bad = |why: String| {
        TransportError::Config(format!("zenoh.auth.users_file {}: {why}", path.display()))
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
    let mut users = vec![];
    for (n, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match line.split_once(':') {
            Some((u, p)) if !u.is_empty() && !p.is_empty() => users.push(u.to_string()),
            _ => {
                return Err(bad(format!(
                    "line {}: not 'user:password' with both parts non-empty",
                    n + 1
                )))
            }
        }
    }
    if users.is_empty() {
        return Err(bad("no users in it".into()));
    }
    Ok(users)
}

/// Puts authentication and access control into `c`, checking what Zenoh would only log: files that
/// are missing or empty, roles naming users nobody can log in as, and an ACL without
/// authentication (it would match no one and deny everything).
pub fn configure(
    c: &mut zenoh::Config,
    auth: &ZenohAuth,
    access: &ZenohAccess,
    namespace: &str,
) -> Result<(), TransportError> {
    let set = crate::session::set_json5;
    match (auth.user.is_empty(), &auth.password_file) {
        (true, None) => {}
        (false, Some(path)) => {
            let password = read_password(path)?;
            set(
                c,
                "transport/auth/usrpwd/user",
                json!(auth.user).to_string(),
            )?;
            set(
                c,
                "transport/auth/usrpwd/password",
                json!(password).to_string(),
            )?;
        }
        (false, None) => {
            return Err(TransportError::Config(format!(
                "zenoh.auth.user '{}' has no password_file",
                auth.user
            )))
        }
        (true, Some(path)) => {
            return Err(TransportError::Config(format!(
                "zenoh.auth.password_file {} is set but zenoh.auth.user is empty",
                path.display()
            )))
        }
    }
    let accepted = match &auth.users_file {
        Some(path) => {
            let users = read_users(path)?;
            set(
                c,
                "transport/auth/usrpwd/dictionary_file",
                json!(path.to_string_lossy()).to_string(),
            )?;
            users
        }
        None => vec![],
    };
    if access.is_enabled() {
        if auth.users_file.is_none() {
            return Err(TransportError::Config(
                "zenoh.access grants roles but zenoh.auth.users_file is not set: no peer could prove \
                 who it is, so every one would be denied"
                    .into(),
            ));
        }
        for (role, users, _) in access.roles() {
            if let Some(u) = users.iter().find(|u| !accepted.contains(u)) {
                return Err(TransportError::Config(format!(
                    "zenoh.access.{role}: user '{u}' is not in zenoh.auth.users_file {}",
                    auth.users_file.as_ref().expect("checked").display()
                )));
            }
        }
        set(
            c,
            "access_control",
            access_control_json(access, namespace).to_string(),
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str, text: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("invigorate-access-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    /// Zenoh's own config parser takes the generated section, and the rules say what the roles
    /// promise: a monitor's grants hold no put towards the appliance, the speech peer's answer key
    /// is in its inbound rules, the bridge's goals in its outbound ones.
    #[test]
    fn the_generated_acl_is_zenohs_and_grants_each_role_its_keys() {
        let access = ZenohAccess {
            bridge: vec!["robot".into()],
            speech: vec!["speech".into()],
            monitors: vec!["monitor".into()],
            graph_hosts: vec![],
        };
        let acl = access_control_json(&access, "");
        let mut c = zenoh::Config::default();
        c.insert_json5("access_control", &acl.to_string()).unwrap();
        let rules = acl["rules"].as_array().unwrap();
        let find = |id: &str| rules.iter().find(|r| r["id"] == id).cloned();
        assert!(find("monitors-sends").is_none(), "{acl}");
        assert!(find("monitors-is-heard").is_none());
        let answer = keys::ros_key(ros1::STRING, "", keys::ANSWER);
        let speech_in = find("speech-sends").unwrap();
        assert_eq!(speech_in["flows"], json!(["ingress"]));
        assert!(speech_in["key_exprs"]
            .as_array()
            .unwrap()
            .contains(&json!(answer)));
        let goal = keys::ros_key(keys::ARM.goal, "", &keys::ARM.goal_topic());
        let bridge_out = find("bridge-hears").unwrap();
        assert!(bridge_out["key_exprs"]
            .as_array()
            .unwrap()
            .contains(&json!(goal)));
        assert!(!bridge_out["key_exprs"]
            .as_array()
            .unwrap()
            .contains(&json!(answer)));
        assert_eq!(acl["policies"].as_array().unwrap().len(), 3);
        assert_eq!(acl["default_permission"], "deny");
    }

    #[test]
    fn bad_credentials_and_roles_are_named() {
        let users = tmp("users", "robot:a\nmonitor:b\n");
        let pw = tmp("pw", "secret\n");
        let empty = tmp("empty", "\n");
        let access = ZenohAccess {
            monitors: vec!["monitor".into(), "ghost".into()],
            ..Default::default()
        };
        let err = |auth: ZenohAuth, access: &ZenohAccess| {
            configure(&mut zenoh::Config::default(), &auth, access, "")
                .unwrap_err()
                .to_string()
        };
        let e = err(
            ZenohAuth {
                users_file: Some(users.clone()),
                ..Default::default()
            },
            &access,
        );
        assert!(
            e.contains("zenoh.access.monitors: user 'ghost' is not in"),
            "{e}"
        );
        let e = err(
            ZenohAuth::default(),
            &ZenohAccess {
                speech: vec!["s".into()],
                ..Default::default()
            },
        );
        assert!(e.contains("zenoh.auth.users_file is not set"), "{e}");
        let e = err(
            ZenohAuth {
                user: "robot".into(),
                ..Default::default()
            },
            &ZenohAccess::default(),
        );
        assert!(e.contains("'robot' has no password_file"), "{e}");
        let e = err(
            ZenohAuth {
                user: "robot".into(),
                password_file: Some(empty.clone()),
                ..Default::default()
            },
            &ZenohAccess::default(),
        );
        assert!(
            e.contains("empty (the password goes on its first line)"),
            "{e}"
        );
        let bad = tmp("bad-users", "robot:a\nnocolon\n");
        let e = err(
            ZenohAuth {
                users_file: Some(bad),
                ..Default::default()
            },
            &ZenohAccess::default(),
        );
        assert!(e.contains("line 2: not 'user:password'"), "{e}");
        let missing = std::env::temp_dir().join("invigorate-no-such-users-file");
        let e = err(
            ZenohAuth {
                users_file: Some(missing.clone()),
                ..Default::default()
            },
            &ZenohAccess::default(),
        );
        assert!(e.contains(&missing.display().to_string()), "{e}");
        // And the good case goes through.
        configure(
            &mut zenoh::Config::default(),
            &ZenohAuth {
                user: "robot".into(),
                password_file: Some(pw),
                users_file: Some(users),
            },
            &ZenohAccess {
                monitors: vec!["monitor".into()],
                ..Default::default()
            },
            "",
        )
        .unwrap();
    }
}
