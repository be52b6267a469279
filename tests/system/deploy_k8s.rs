//! Checks of the Kubernetes manifests in `deploy/k8s`: YAML, cross-references
//! (ConfigMap, Secret, Service, StatefulSet probes, mounts and flags) and schema
//! validation with PyPI `kubernetes-validate` (in the venv that
//! `deploy_artifacts` makes).

use super::deploy_artifacts::{deploy, files_under, py_tools};
use serde::Deserialize;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Every YAML document of every manifest under deploy/k8s, with its file.
pub(super) fn k8s_docs() -> Vec<(PathBuf, Value)> {
    let mut docs = Vec::new();
    for f in files_under(&deploy().join("k8s")) {
        if f.extension().is_none_or(|e| e != "yaml") {
            continue;
        }
        let text = std::fs::read_to_string(&f).expect("read manifest");
        for d in serde_yaml_ng::Deserializer::from_str(&text) {
            let v = Value::deserialize(d).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            if !v.is_null() {
                docs.push((f.clone(), v));
            }
        }
    }
    assert!(
        docs.len() >= 5,
        "expected the k8s manifests, found {docs:?}"
    );
    docs
}

pub(super) fn find<'a>(
    docs: &'a [(PathBuf, Value)],
    kind: &str,
    name: &str,
) -> Vec<&'a (PathBuf, Value)> {
    docs.iter()
        .filter(|(_, d)| d["kind"] == kind && d["metadata"]["name"] == name)
        .collect()
}

pub(super) fn s(v: &Value) -> &str {
    v.as_str()
        .unwrap_or_else(|| panic!("expected a string, got {v}"))
}

/// The named entry of an array of `{name: ...}` objects.
fn named<'a>(list: &'a Value, name: &str) -> &'a Value {
    list.as_array()
        .and_then(|a| a.iter().find(|x| x["name"] == name))
        .unwrap_or_else(|| panic!("no entry named {name} in {list}"))
}

/// The mount of volume `vol` in `container`.
fn mount<'a>(container: &'a Value, vol: &str) -> &'a Value {
    container["volumeMounts"]
        .as_array()
        .and_then(|a| a.iter().find(|m| m["name"] == vol))
        .unwrap_or_else(|| panic!("container {} does not mount {vol}", container["name"]))
}

#[derive(Deserialize)]
pub(super) struct DaemonToml {
    pub(super) listen: String,
    pub(super) data_dir: String,
    pub(super) auth_file: Option<String>,
}

/// Cross-checks one StatefulSet against the ConfigMap, Secret and Services.
fn check_statefulset(docs: &[(PathBuf, Value)], file: &Path, sts: &Value) -> DaemonToml {
    let at = file.display();
    let pod = &sts["spec"]["template"];
    let spec = &pod["spec"];
    let c = named(&spec["containers"], "orientd");
    let volumes = &spec["volumes"];

    // --config points at the ConfigMap's orientd.toml.
    let args: Vec<&str> = c["args"].as_array().expect("args").iter().map(s).collect();
    let cfg_pos = args
        .iter()
        .position(|a| *a == "--config")
        .expect("--config arg");
    let cfg_path = args[cfg_pos + 1];
    let cfg_vol = volumes
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["configMap"].is_object())
        .expect("a configMap volume");
    let cfg_mount = mount(c, s(&cfg_vol["name"]));
    let key = s(&cfg_mount["subPath"]);
    assert_eq!(s(&cfg_mount["mountPath"]), cfg_path, "{at}: --config path");
    let cm = find(docs, "ConfigMap", s(&cfg_vol["configMap"]["name"]));
    assert_eq!(cm.len(), 1, "{at}: the ConfigMap it names");
    let toml_text = s(&cm[0].1["data"][key]);
    let cfg: DaemonToml = toml::from_str(toml_text).expect("ConfigMap TOML");

    // The container port is the one the daemon listens on.
    let port: u16 = cfg
        .listen
        .rsplit(':')
        .next()
        .unwrap()
        .parse()
        .expect("port");
    assert!(
        cfg.listen.starts_with("0.0.0.0:"),
        "{at}: a pod must listen beyond loopback"
    );
    let http = named(&c["ports"], "http");
    assert_eq!(http["containerPort"], port, "{at}: containerPort vs listen");
    let port_ok = |p: &Value| *p == "http" || *p == port;

    // Probes.
    for (probe, path) in [("readinessProbe", "/readyz"), ("livenessProbe", "/healthz")] {
        let g = &c[probe]["httpGet"];
        assert_eq!(g["path"], path, "{at}: {probe}");
        assert!(port_ok(&g["port"]), "{at}: {probe} port {}", g["port"]);
    }

    // The data dir is the persistent volume claim.
    let claims = sts["spec"]["volumeClaimTemplates"]
        .as_array()
        .expect("volumeClaimTemplates");
    assert_eq!(claims.len(), 1, "{at}");
    let claim = s(&claims[0]["metadata"]["name"]);
    assert_eq!(
        s(&mount(c, claim)["mountPath"]),
        cfg.data_dir,
        "{at}: data_dir"
    );

    // The Secret's key is mounted exactly where auth_file points.
    let auth_file = cfg
        .auth_file
        .as_deref()
        .expect("auth_file in the ConfigMap");
    let (auth_dir, auth_name) = auth_file.rsplit_once('/').expect("absolute auth_file");
    let sec_vol = volumes
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["secret"].is_object())
        .expect("a secret volume");
    assert_eq!(
        s(&mount(c, s(&sec_vol["name"]))["mountPath"]),
        auth_dir,
        "{at}"
    );
    assert_eq!(mount(c, s(&sec_vol["name"]))["readOnly"], true, "{at}");
    let item = named_by(&sec_vol["secret"]["items"], "path", auth_name);
    let secret = find(docs, "Secret", s(&sec_vol["secret"]["secretName"]));
    assert_eq!(secret.len(), 1, "{at}: the Secret it names");
    assert!(
        secret[0].1["stringData"][s(&item["key"])].is_string(),
        "{at}: Secret key {}",
        item["key"]
    );

    // Shared memory: a Memory emptyDir at /dev/shm.
    let shm = volumes
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["emptyDir"]["medium"] == "Memory")
        .expect("a medium: Memory emptyDir");
    assert_eq!(
        s(&mount(c, s(&shm["name"]))["mountPath"]),
        "/dev/shm",
        "{at}"
    );

    // Prometheus scrape annotations.
    let ann = &pod["metadata"]["annotations"];
    assert_eq!(ann["prometheus.io/scrape"], "true", "{at}");
    assert_eq!(ann["prometheus.io/path"], "/metrics", "{at}");
    assert_eq!(ann["prometheus.io/port"], port.to_string(), "{at}");

    // Resources, identity, graceful stop.
    for r in ["cpu", "memory"] {
        assert!(
            c["resources"]["requests"][r].is_string(),
            "{at}: request {r}"
        );
    }
    assert!(c["resources"]["limits"]["memory"].is_string(), "{at}");
    assert_eq!(spec["securityContext"]["runAsNonRoot"], true, "{at}");
    assert_eq!(c["securityContext"]["readOnlyRootFilesystem"], true, "{at}");
    assert_eq!(
        c["securityContext"]["allowPrivilegeEscalation"], false,
        "{at}"
    );
    assert!(spec["terminationGracePeriodSeconds"].as_u64() >= Some(10));

    // Services select these pods and the named port exists.
    let labels = &pod["metadata"]["labels"];
    let headless = find(docs, "Service", s(&sts["spec"]["serviceName"]));
    assert_eq!(headless.len(), 1, "{at}: serviceName");
    assert_eq!(headless[0].1["spec"]["clusterIP"], "None", "{at}");
    for (f, svc) in docs.iter().filter(|(_, d)| d["kind"] == "Service") {
        for (k, v) in svc["spec"]["selector"].as_object().expect("selector") {
            assert_eq!(&labels[k], v, "{}: selector {k}", f.display());
        }
        for p in svc["spec"]["ports"].as_array().expect("ports") {
            assert!(port_ok(&p["targetPort"]), "{}: targetPort", f.display());
        }
    }
    cfg
}

fn named_by<'a>(list: &'a Value, field: &str, value: &str) -> &'a Value {
    list.as_array()
        .and_then(|a| a.iter().find(|x| x[field] == value))
        .unwrap_or_else(|| panic!("no entry with {field} = {value} in {list}"))
}

#[test]
fn k8s_manifests_parse_and_cross_reference() {
    let docs = k8s_docs();
    for (f, d) in &docs {
        for field in ["apiVersion", "kind"] {
            assert!(d[field].is_string(), "{}: {field}", f.display());
        }
        assert!(d["metadata"]["name"].is_string(), "{}", f.display());
    }
    let sets = find(&docs, "StatefulSet", "orientd");
    assert_eq!(
        sets.len(),
        2,
        "statefulset.yaml and the shm sidecar variant"
    );
    for (f, sts) in &sets {
        check_statefulset(&docs, f, sts);
    }
    // The sidecar variant is the main StatefulSet plus one container that
    // shares the shm volumes; nothing else may drift.
    let (main, side) = if sets[0].0.ends_with("statefulset.yaml") {
        (&sets[0].1, &sets[1].1)
    } else {
        (&sets[1].1, &sets[0].1)
    };
    let mut stripped = side.clone();
    let containers = stripped["spec"]["template"]["spec"]["containers"]
        .as_array_mut()
        .unwrap();
    let i = containers
        .iter()
        .position(|c| c["name"] != "orientd")
        .expect("a sidecar container");
    let sidecar = containers.remove(i);
    assert_eq!(
        &stripped, main,
        "the sidecar variant drifted from statefulset.yaml"
    );
    assert_eq!(s(&mount(&sidecar, "dshm")["mountPath"]), "/dev/shm");
    let orientd_tmp = mount(
        named(&main["spec"]["template"]["spec"]["containers"], "orientd"),
        "iceoryx2",
    );
    assert_eq!(
        mount(&sidecar, "iceoryx2")["mountPath"],
        orientd_tmp["mountPath"]
    );
}

#[test]
fn k8s_manifests_pass_schema_validation() {
    let files: Vec<PathBuf> = files_under(&deploy().join("k8s"))
        .into_iter()
        .filter(|f| f.extension().is_some_and(|e| e == "yaml"))
        .collect();
    let out = Command::new(py_tools().join("bin/kubernetes-validate"))
        .arg("--strict")
        .args(&files)
        .output()
        .expect("run kubernetes-validate");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "kubernetes-validate:\n{text}");
    // One "passed" line per resource: nothing was skipped as unknown.
    let resources = k8s_docs().len();
    assert_eq!(text.matches(" passed ").count(), resources, "{text}");
}
