//! Who may talk to a cell: mutual TLS between every process and Zenoh access control
//! keyed on the certificates' common names.
//!
//! One certificate authority per cell signs one certificate per process role:
//! `coordinator`, `arm-<i>` (the agent of arm i), `world` (the simulated hardware)
//! and one per operator. Each process's Zenoh configuration (`<role>.json5`) carries
//! its certificate and key, the authority's certificate (mutual TLS: a session
//! without a certificate of this authority cannot connect), and the same access
//! control list. The list is enforced by every receiver on what it takes in
//! (ingress), so a message is accepted only from the one role allowed to publish it:
//!
//! | key (under `<prefix>/<cell>/`) | accepted from |
//! |---|---|
//! | `arm/<i>/state`, `sim/arm/<i>/torque`, liveliness `alive/arm/<i>` | `arm-<i>` |
//! | `arm/*/command`, `arm/*/calibration`, `coordinator/status`, liveliness `alive/coordinator` | `coordinator` |
//! | `sim/arm/*/sensors`, `sim/truth` | `world` |
//! | `estop`, queries on `task`, `task/control`, `obstacles` | the operators |
//! | queryables and replies on `task`, `task/control`, `obstacles` | `coordinator` |
//!
//! Subscriptions and liveliness queries are accepted from every member of the cell;
//! anything else, and anything from a certificate whose common name is not a member,
//! is denied. A liveliness query is answered with the matching tokens (Zenoh sends
//! each as a token declaration), so only the owner of `alive/arm/<i>` can answer one
//! for arm i; a task submission reaches only the coordinator, and only the
//! coordinator's answer reaches the operator.

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde_json::{Value, json};

/// Common name of the coordinator's certificate.
pub const COORDINATOR: &str = "coordinator";
/// Common name of the simulated world's certificate.
pub const WORLD: &str = "world";

/// Common name of arm `i`'s agent certificate.
pub fn arm(i: u16) -> String {
    format!("arm-{i}")
}

/// Every Zenoh message type the access control knows.
const ALL_MESSAGES: [&str; 9] = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
];

/// The members of one cell.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// Key prefix (`coop`).
    pub prefix: String,
    /// Cell name.
    pub cell: String,
    /// Number of arms.
    pub arms: u16,
    /// Common names of the operators allowed to publish the emergency stop.
    pub operators: Vec<String>,
}

impl Cell {
    fn key(&self, rest: &str) -> String {
        format!("{}/{}/{rest}", self.prefix, self.cell)
    }

    /// The coordinator's task service: its queryables (`coop task`'s submissions,
    /// and cancel, pause, resume; `coop obstacle`'s declarations).
    fn service_keys(&self) -> Vec<String> {
        vec![
            self.key("task"),
            self.key("task/control"),
            self.key("obstacles"),
        ]
    }

    /// Every role's common name: coordinator, world, arms, operators.
    pub fn roles(&self) -> Vec<String> {
        let mut r = vec![COORDINATOR.to_string(), WORLD.to_string()];
        r.extend((0..self.arms).map(arm));
        r.extend(self.operators.iter().cloned());
        r
    }

    /// The rules every role's policy picks from (the arms' own are added per arm):
    /// everyone may send and declare; only the coordinator puts commands and status
    /// and serves tasks, only the world puts sensors and truth, only an operator puts
    /// the e-stop and asks for tasks.
    fn role_rules(&self) -> Vec<Value> {
        let all = self.key("**");
        vec![
            allow("egress", "egress", &ALL_MESSAGES, vec![all.clone()]),
            allow(
                "declarations",
                "ingress",
                &[
                    "declare_subscriber",
                    "declare_liveliness_subscriber",
                    "liveliness_query",
                ],
                vec![all.clone()],
            ),
            allow(
                "coordinator-service",
                "ingress",
                &["declare_queryable", "reply"],
                self.service_keys(),
            ),
            allow(
                "coordinator-puts",
                "ingress",
                &["put"],
                vec![
                    self.key("arm/*/command"),
                    self.key("arm/*/calibration"),
                    self.key("coordinator/status"),
                    self.key("task/events"),
                ],
            ),
            allow(
                "coordinator-token",
                "ingress",
                &["liveliness_token"],
                vec![self.key("alive/coordinator")],
            ),
            allow(
                "world-puts",
                "ingress",
                &["put"],
                vec![self.key("sim/arm/*/sensors"), self.key("sim/truth")],
            ),
            allow(
                "operator-puts",
                "ingress",
                &["put"],
                vec![self.key("estop")],
            ),
            allow(
                "operator-queries",
                "ingress",
                &["query"],
                self.service_keys(),
            ),
        ]
    }

    /// The access control list (Zenoh's `access_control` section) of every process.
    pub fn access_control(&self) -> Value {
        let rule = allow;
        let mut rules = self.role_rules();
        let mut subjects = vec![
            json!({ "id": COORDINATOR, "cert_common_names": [COORDINATOR] }),
            json!({ "id": WORLD, "cert_common_names": [WORLD] }),
        ];
        let common = ["egress", "declarations"];
        let with = |extra: &[&str]| -> Vec<String> {
            common.iter().chain(extra).map(|s| s.to_string()).collect()
        };
        let mut policies = vec![
            json!({ "rules": with(&["coordinator-puts", "coordinator-token", "coordinator-service"]),
                    "subjects": [COORDINATOR] }),
            json!({ "rules": with(&["world-puts"]), "subjects": [WORLD] }),
        ];
        for i in 0..self.arms {
            let a = arm(i);
            rules.push(rule(
                &format!("{a}-puts"),
                "ingress",
                &["put"],
                vec![
                    self.key(&format!("arm/{i}/state")),
                    self.key(&format!("sim/arm/{i}/torque")),
                ],
            ));
            rules.push(rule(
                &format!("{a}-token"),
                "ingress",
                &["liveliness_token"],
                vec![self.key(&format!("alive/arm/{i}"))],
            ));
            subjects.push(json!({ "id": a, "cert_common_names": [a] }));
            let puts = format!("{a}-puts");
            let token = format!("{a}-token");
            policies.push(json!({ "rules": with(&[&puts, &token]), "subjects": [a] }));
        }
        if !self.operators.is_empty() {
            subjects.push(json!({ "id": "operators", "cert_common_names": self.operators }));
            policies.push(
                json!({ "rules": with(&["operator-puts", "operator-queries"]),
                                  "subjects": ["operators"] }),
            );
        }
        json!({
            "enabled": true,
            "default_permission": "deny",
            "rules": rules,
            "subjects": subjects,
            "policies": policies,
        })
    }

    /// Writes a new certificate authority and, for every role, a certificate, its
    /// key and its Zenoh configuration (`<role>.json5`: mutual TLS and the access
    /// control list) into `dir`. Certificates name `localhost`, `127.0.0.1` and
    /// `hosts` (the names and addresses the processes are reached at). Returns the
    /// configuration files by role.
    pub fn generate(&self, dir: &Path, hosts: &[String]) -> anyhow::Result<Vec<(String, PathBuf)>> {
        use rcgen::{
            BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer,
            KeyPair, KeyUsagePurpose,
        };
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let dir = dir
            .canonicalize()
            .with_context(|| format!("resolving {}", dir.display()))?;
        let write = |name: &str, text: &str| -> anyhow::Result<PathBuf> {
            let p = dir.join(name);
            std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))?;
            Ok(p)
        };
        let ca_key = KeyPair::generate()?;
        let mut ca = CertificateParams::new(Vec::<String>::new())?;
        ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
        ca.distinguished_name
            .push(DnType::CommonName, format!("coop cell {} CA", self.cell));
        ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
        let ca_cert = ca.self_signed(&ca_key)?;
        let ca_pem = write("ca.pem", &ca_cert.pem())?;
        write("ca.key", &ca_key.serialize_pem())?;
        let issuer = Issuer::new(ca, ca_key);
        let mut names = vec!["localhost".to_string(), "127.0.0.1".to_string()];
        names.extend(hosts.iter().cloned());
        let acl = self.access_control();
        let mut configs = Vec::new();
        for role in self.roles() {
            let key = KeyPair::generate()?;
            let mut p = CertificateParams::new(names.clone())?;
            p.distinguished_name.push(DnType::CommonName, role.clone());
            p.key_usages = vec![
                KeyUsagePurpose::DigitalSignature,
                KeyUsagePurpose::KeyEncipherment,
            ];
            p.extended_key_usages = vec![
                ExtendedKeyUsagePurpose::ServerAuth,
                ExtendedKeyUsagePurpose::ClientAuth,
            ];
            let cert = p.signed_by(&key, &issuer)?;
            let cert_pem = write(&format!("{role}.pem"), &cert.pem())?;
            let key_pem = write(&format!("{role}.key"), &key.serialize_pem())?;
            let config = tls_config(&ca_pem, &cert_pem, &key_pem, &acl);
            let path = write(
                &format!("{role}.json5"),
                &serde_json::to_string_pretty(&config)?,
            )?;
            configs.push((role, path));
        }
        Ok(configs)
    }
}

/// A process's Zenoh configuration: peer mode, mutual TLS with its certificate, and
/// the cell's access control list.
pub fn tls_config(ca: &Path, cert: &Path, key: &Path, acl: &Value) -> Value {
    let (ca, cert, key) = (
        ca.display().to_string(),
        cert.display().to_string(),
        key.display().to_string(),
    );
    json!({
        "mode": "peer",
        // Every process connects to the ones it talks to (docs/deploy.md); peers
        // learning of each other by gossip raced those connections over TLS and
        // sometimes left a pair unconnected.
        "scouting": { "gossip": { "enabled": false } },
        "transport": { "link": { "tls": {
            "root_ca_certificate": ca,
            "listen_certificate": cert,
            "listen_private_key": key,
            "connect_certificate": cert,
            "connect_private_key": key,
            "enable_mtls": true,
            "verify_name_on_connect": true,
        } } },
        "access_control": acl,
    })
}

/// A rule of the access control list: `id` allows `messages` on `keys` in `flow`.
fn allow(id: &str, flow: &str, messages: &[&str], keys: Vec<String>) -> Value {
    json!({ "id": id, "permission": "allow", "flows": [flow],
            "messages": messages, "key_exprs": keys })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell() -> Cell {
        Cell {
            prefix: "coop".into(),
            cell: "c".into(),
            arms: 2,
            operators: vec!["operator".into()],
        }
    }

    #[test]
    fn each_key_is_accepted_from_its_one_role() {
        let acl = cell().access_control();
        let rules = acl["rules"].as_array().unwrap();
        // A rule's list `field` ("key_exprs", "messages"), and a subject's rules.
        let list =
            |v: &serde_json::Value| -> Vec<String> { serde_json::from_value(v.clone()).unwrap() };
        let rule = |id: &str, field: &str| -> Vec<String> {
            list(&rules.iter().find(|r| r["id"] == id).unwrap()[field])
        };
        let policies = acl["policies"].as_array().unwrap();
        let rules_of = |subject: &str| -> Vec<String> {
            let p = policies.iter().find(|p| p["subjects"][0] == subject);
            list(&p.unwrap()["rules"])
        };
        assert_eq!(
            rule("arm-1-puts", "key_exprs"),
            ["coop/c/arm/1/state", "coop/c/sim/arm/1/torque"]
        );
        assert_eq!(rule("operator-puts", "key_exprs"), ["coop/c/estop"]);
        assert_eq!(acl["default_permission"], "deny");
        // arm-0's policy grants its own puts, never arm 1's nor the coordinator's.
        assert_eq!(
            rules_of("arm-0"),
            ["egress", "declarations", "arm-0-puts", "arm-0-token"]
        );
        // Answers on the task service only from the coordinator, submissions only
        // from the operators; subscribing and liveliness queries from anyone.
        assert_eq!(
            rule("coordinator-service", "key_exprs"),
            ["coop/c/task", "coop/c/task/control", "coop/c/obstacles"]
        );
        assert_eq!(
            rule("coordinator-service", "messages"),
            ["declare_queryable", "reply"]
        );
        assert_eq!(rule("operator-queries", "messages"), ["query"]);
        assert!(
            !rule("declarations", "messages")
                .iter()
                .any(|m| m == "reply" || m == "query")
        );
        assert!(rules_of("coordinator").contains(&"coordinator-service".to_string()));
        assert!(rules_of("operators").contains(&"operator-queries".to_string()));
    }

    #[test]
    fn generates_a_loadable_zenoh_config_per_role() {
        let dir = std::env::temp_dir().join(format!("coop-certs-{}", std::process::id()));
        let configs = cell().generate(&dir, &["ctl.example".into()]).unwrap();
        let roles: Vec<&str> = configs.iter().map(|(r, _)| r.as_str()).collect();
        assert_eq!(
            roles,
            ["coordinator", "world", "arm-0", "arm-1", "operator"]
        );
        for (_, p) in &configs {
            zenoh::Config::from_file(p).unwrap();
        }
        assert!(
            std::fs::read_to_string(dir.join("arm-1.pem"))
                .unwrap()
                .starts_with("-----BEGIN CERTIFICATE-----")
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
