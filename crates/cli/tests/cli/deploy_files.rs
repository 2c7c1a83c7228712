//! Offline checks of the deployment files: `docker-compose.yml`, the `Dockerfile` and the
//! Kubernetes manifests under `deploy/` (no Docker engine, no cluster).
//!
//! The files are parsed and cross-checked (kustomization resources exist, Services select a
//! workload and target its ports, probes and autoscalers name what exists, every command is a
//! `tpmddn serve <service>` subcommand taking the flags and `TPMDDN_*` variables given), and
//! each container's command is run as it is written — with `--listen 127.0.0.1:0`, the test
//! Postgres of `DATABASE_URL` (else a temporary SQLite file) as memory bank and the other
//! services' addresses instead of their DNS names — until it announces its address, answers its healthcheck and `/metrics`, and
//! stops on SIGTERM.
//!
//! `tpmddn serve orchestrator` is skipped (saying so) while that subcommand does not exist; the
//! decision service is skipped without the embedded reasoner's model files
//! (`tpmddn models install`).

use std::collections::{BTreeMap, BTreeSet};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use serde::Deserialize;
use serde_norway::Value;

/// The services of AWMSystem and the benchmark that the deployment files run (Postgres
/// aside).
const SERVICES: [&str; 7] = [
    "simulator",
    "mapping",
    "planner",
    "decision",
    "orchestrator",
    "leaderboard",
    "arena",
];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_tpmddn")
}

/// Every YAML document of `path`.
fn docs(path: &Path) -> Vec<Value> {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_norway::Deserializer::from_str(&text)
        .map(|d| {
            Value::deserialize(d).unwrap_or_else(|e| panic!("parsing {}: {e}", path.display()))
        })
        .filter(|v| !v.is_null())
        .collect()
}

/// The YAML files under `dir`, sorted.
fn yaml_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let p = entry.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|e| e == "yaml" || e == "yml") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// The value at `path` (mapping keys) under `v`.
fn at<'a>(v: &'a Value, path: &[&str]) -> Option<&'a Value> {
    path.iter().try_fold(v, |v, k| v.get(*k))
}

fn text(v: &Value, path: &[&str]) -> Option<String> {
    at(v, path).and_then(scalar)
}

/// A scalar as text (strings, numbers, booleans).
fn scalar(v: &Value) -> Option<String> {
    match v {
        Value::String(s) => Some(s.clone()),
        Value::Number(n) => Some(n.to_string()),
        Value::Bool(b) => Some(b.to_string()),
        _ => None,
    }
}

fn seq<'a>(v: &'a Value, path: &[&str]) -> &'a [Value] {
    at(v, path)
        .and_then(Value::as_sequence)
        .map_or(&[], Vec::as_slice)
}

fn strings(v: &Value, path: &[&str]) -> Vec<String> {
    seq(v, path).iter().filter_map(scalar).collect()
}

/// Compose's variable interpolation with no variables set: `${NAME:-default}` and
/// `${NAME-default}` give the default, `${NAME}` the empty string.
fn interpolate(s: &str) -> String {
    let mut out = String::new();
    let mut rest = s;
    while let Some(start) = rest.find("${") {
        out.push_str(&rest[..start]);
        let after = &rest[start + 2..];
        let end = after.find('}').expect("unclosed ${ in docker-compose.yml");
        let inner = &after[..end];
        if let Some((_, default)) = inner.split_once(":-").or_else(|| inner.split_once('-')) {
            out.push_str(default);
        }
        rest = &after[end + 1..];
    }
    out.push_str(rest);
    out
}

/// `tpmddn ARGS --help`, when it succeeds.
fn help(args: &[&str]) -> Option<String> {
    let out = Command::new(bin())
        .args(args)
        .arg("--help")
        .output()
        .unwrap();
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).into_owned())
}

fn serve_help(service: &str) -> Option<String> {
    help(&["serve", service])
}

/// Whether the decision service can start here (the embedded reasoner's model is installed).
fn model_installed() -> bool {
    tpmddn_decision::model::missing_files(&tpmddn_decision::default_model_dir()).is_empty()
}

/// One container as a deployment file describes it.
#[derive(Debug, Clone)]
struct Container {
    /// Where it is described (for messages).
    origin: String,
    /// The service (`tpmddn serve <service>`).
    service: String,
    /// The arguments after the entrypoint `tpmddn`.
    args: Vec<String>,
    /// Its environment.
    env: BTreeMap<String, String>,
    /// The healthcheck command after `tpmddn` (compose), if any.
    healthcheck: Option<Vec<String>>,
    /// The gRPC service its readiness probe asks about (Kubernetes), if any.
    probe_service: Option<String>,
}

impl Container {
    /// The value following `flag` in the arguments.
    fn flag(&self, flag: &str) -> Option<&str> {
        self.args
            .iter()
            .position(|a| a == flag)
            .and_then(|i| self.args.get(i + 1))
            .map(String::as_str)
    }

    /// The port of `--listen`.
    fn listen_port(&self) -> u16 {
        let listen = self
            .flag("--listen")
            .unwrap_or_else(|| panic!("{}: no --listen", self.origin));
        listen.rsplit(':').next().unwrap().parse().unwrap()
    }

    /// The port of `--trusted-listen` (the simulator's ground-truth listener), if any.
    fn trusted_port(&self) -> Option<u16> {
        self.flag("--trusted-listen")
            .map(|l| l.rsplit(':').next().unwrap().parse().unwrap())
    }

    /// The `host:port` of each `http://NAME:PORT` argument naming a service.
    fn upstream_addrs(&self) -> Vec<String> {
        self.args
            .iter()
            .filter_map(|a| a.strip_prefix("http://"))
            .filter(|a| a.split(':').next().is_some_and(|h| SERVICES.contains(&h)))
            .map(str::to_string)
            .collect()
    }

    /// The services named by `http://NAME:PORT` arguments.
    fn upstreams(&self) -> Vec<String> {
        self.args
            .iter()
            .filter_map(|a| a.strip_prefix("http://"))
            .filter_map(|a| a.split(':').next())
            .filter(|h| SERVICES.contains(h))
            .map(str::to_string)
            .collect()
    }
}

fn compose() -> Value {
    let mut d = docs(&root().join("docker-compose.yml"));
    assert_eq!(d.len(), 1, "docker-compose.yml is one document");
    d.remove(0)
}

/// The tpmddn containers of docker-compose.yml.
fn compose_containers() -> Vec<Container> {
    let c = compose();
    let services = at(&c, &["services"])
        .and_then(Value::as_mapping)
        .expect("services");
    let mut out = Vec::new();
    for (name, s) in services {
        let name = name.as_str().unwrap().to_string();
        if name == "postgres" {
            continue;
        }
        let args: Vec<String> = strings(s, &["command"])
            .iter()
            .map(|a| interpolate(a))
            .collect();
        let env = at(s, &["environment"])
            .and_then(Value::as_mapping)
            .map(|m| {
                m.iter()
                    .map(|(k, v)| {
                        (
                            k.as_str().unwrap().to_string(),
                            interpolate(&scalar(v).unwrap_or_default()),
                        )
                    })
                    .collect()
            })
            .unwrap_or_default();
        let test = strings(s, &["healthcheck", "test"]);
        let healthcheck = match test.first().map(String::as_str) {
            Some("CMD") if test.get(1).is_some_and(|t| t == "tpmddn") => Some(test[2..].to_vec()),
            _ => None,
        };
        out.push(Container {
            origin: format!("docker-compose.yml service {name}"),
            service: name,
            args,
            env,
            healthcheck,
            probe_service: None,
        });
    }
    out
}

/// Every document of the base manifests, with the file it is in.
fn base_docs() -> Vec<(PathBuf, Value)> {
    yaml_files(&root().join("deploy/base"))
        .into_iter()
        .filter(|p| !p.ends_with("kustomization.yaml"))
        .flat_map(|p| docs(&p).into_iter().map(move |d| (p.clone(), d)))
        .collect()
}

fn kind(v: &Value) -> String {
    text(v, &["kind"]).unwrap_or_default()
}

fn name(v: &Value) -> String {
    text(v, &["metadata", "name"]).unwrap_or_default()
}

/// The tpmddn containers of the base Deployments, their environment resolved from the
/// ConfigMap and the Secret.
fn k8s_containers() -> Vec<Container> {
    let docs = base_docs();
    let mut config: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
    for (_, d) in &docs {
        let data = match kind(d).as_str() {
            "ConfigMap" => at(d, &["data"]),
            "Secret" => at(d, &["stringData"]),
            _ => None,
        };
        if let Some(m) = data.and_then(Value::as_mapping) {
            let entry = config.entry(name(d)).or_default();
            for (k, v) in m {
                entry.insert(k.as_str().unwrap().into(), scalar(v).unwrap_or_default());
            }
        }
    }
    let mut out = Vec::new();
    for (path, d) in &docs {
        if kind(d) != "Deployment" {
            continue;
        }
        for c in seq(d, &["spec", "template", "spec", "containers"]) {
            let image = text(c, &["image"]).unwrap_or_default();
            if !image.starts_with("tpmddn") {
                continue;
            }
            let mut env = BTreeMap::new();
            for from in seq(c, &["envFrom"]) {
                if let Some(cm) = text(from, &["configMapRef", "name"]) {
                    let data = config
                        .get(&cm)
                        .unwrap_or_else(|| panic!("{}: no ConfigMap {cm}", path.display()));
                    env.extend(data.clone());
                }
            }
            for e in seq(c, &["env"]) {
                let key = text(e, &["name"]).unwrap();
                let value = if let Some(v) = text(e, &["value"]) {
                    v
                } else if let Some(secret) = text(e, &["valueFrom", "secretKeyRef", "name"]) {
                    let k = text(e, &["valueFrom", "secretKeyRef", "key"]).unwrap();
                    config
                        .get(&secret)
                        .and_then(|s| s.get(&k))
                        .cloned()
                        .unwrap_or_else(|| {
                            panic!("{}: no key {k} in Secret {secret}", path.display())
                        })
                } else {
                    panic!(
                        "{}: env {key} has neither value nor secretKeyRef",
                        path.display()
                    );
                };
                env.insert(key, value);
            }
            let args = strings(c, &["args"]);
            out.push(Container {
                origin: format!(
                    "{} Deployment {}",
                    path.strip_prefix(root()).unwrap_or(path).display(),
                    name(d)
                ),
                service: args.get(1).cloned().unwrap_or_default(),
                args,
                env,
                healthcheck: None,
                probe_service: Some(
                    text(c, &["readinessProbe", "grpc", "service"]).unwrap_or_default(),
                ),
            });
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// The files themselves.

#[test]
fn compose_file_describes_every_service_on_one_image() {
    let c = compose();
    let services = at(&c, &["services"]).and_then(Value::as_mapping).unwrap();
    let names: BTreeSet<String> = services
        .keys()
        .map(|k| k.as_str().unwrap().to_string())
        .collect();
    for s in SERVICES.iter().chain(&["postgres"]) {
        assert!(names.contains(*s), "docker-compose.yml lacks service {s}");
    }
    let postgres = &services["postgres"];
    assert!(
        text(postgres, &["image"]).unwrap().starts_with("postgres:"),
        "the official postgres image"
    );
    assert!(at(postgres, &["healthcheck", "test"]).is_some());
    let healthy: BTreeSet<String> = services
        .iter()
        .filter(|(_, s)| at(s, &["healthcheck", "test"]).is_some())
        .map(|(k, _)| k.as_str().unwrap().to_string())
        .collect();
    for (key, s) in services {
        let key = key.as_str().unwrap();
        // depends_on names services; a condition service_healthy needs their healthcheck.
        match at(s, &["depends_on"]) {
            Some(Value::Mapping(m)) => {
                for (dep, cond) in m {
                    let dep = dep.as_str().unwrap();
                    assert!(names.contains(dep), "{key} depends on unknown {dep}");
                    if text(cond, &["condition"]).as_deref() == Some("service_healthy") {
                        assert!(
                            healthy.contains(dep),
                            "{key} waits for {dep}'s missing healthcheck"
                        );
                    }
                }
            }
            Some(Value::Sequence(list)) => {
                for dep in list {
                    assert!(names.contains(dep.as_str().unwrap()), "{key}: {dep:?}");
                }
            }
            _ => {}
        }
        if key == "postgres" {
            continue;
        }
        let image = interpolate(&text(s, &["image"]).unwrap());
        assert!(image.starts_with("tpmddn:"), "{key} runs image {image}");
        let context = text(s, &["build", "context"]).unwrap();
        let dockerfile = text(s, &["build", "dockerfile"]).unwrap();
        assert!(
            root().join(&context).join(&dockerfile).is_file(),
            "{key}: {dockerfile}"
        );
    }
    for c in compose_containers() {
        assert_eq!(c.args[0], "serve", "{}", c.origin);
        assert_eq!(c.args[1], c.service, "{} serves its own name", c.origin);
        // The healthcheck asks the port the service listens on.
        let health = c
            .healthcheck
            .as_ref()
            .unwrap_or_else(|| panic!("{}", c.origin));
        assert_eq!(health[0], "health", "{}", c.origin);
        let addr = health
            .iter()
            .position(|a| a == "--addr")
            .map(|i| health[i + 1].clone())
            .unwrap();
        assert!(
            addr.ends_with(&format!(":{}", c.listen_port())),
            "{}: {addr}",
            c.origin
        );
        // Upstreams are compose services that it waits for.
        let deps: BTreeSet<String> = at(&services[c.service.as_str()], &["depends_on"])
            .and_then(Value::as_mapping)
            .map(|m| m.keys().map(|k| k.as_str().unwrap().to_string()).collect())
            .unwrap_or_default();
        for up in c.upstreams() {
            assert!(
                deps.contains(&up),
                "{} calls {up} without depending on it",
                c.origin
            );
        }
        if let Some(url) = c.env.get("TPMDDN_DATABASE_URL") {
            assert!(url.starts_with("postgres://"), "{}: {url}", c.origin);
            assert!(url.contains("@postgres:5432/"), "{}: {url}", c.origin);
            assert!(deps.contains("postgres"), "{} uses postgres", c.origin);
        }
    }
}

#[test]
fn docker_compose_config_accepts_the_file_when_docker_compose_is_here() {
    // Debian's `docker-compose` (v1) validates offline; `docker compose` (v2) needs no engine
    // for `config` either. Neither is required.
    let tries: [&[&str]; 2] = [&["docker-compose"], &["docker", "compose"]];
    for argv in tries {
        let out = Command::new(argv[0])
            .args(&argv[1..])
            .args(["-f", "docker-compose.yml", "config", "-q"])
            .current_dir(root())
            .output();
        match out {
            Ok(o) if o.status.success() => return,
            Ok(o) if argv[0] == "docker" && !o.status.success() => {
                let err = String::from_utf8_lossy(&o.stderr);
                if err.contains("is not a docker command") || err.contains("unknown") {
                    continue;
                }
                panic!("docker compose config: {err}");
            }
            Ok(o) => panic!(
                "{} config: {}",
                argv.join(" "),
                String::from_utf8_lossy(&o.stderr)
            ),
            Err(_) => continue,
        }
    }
    eprintln!("SKIPPED: neither docker-compose nor docker compose is installed");
}

#[test]
fn dockerfile_builds_the_binary_and_installs_the_models() {
    let text = std::fs::read_to_string(root().join("Dockerfile")).unwrap();
    assert!(text.contains("FROM rust:1.95"), "a rust:1.95 builder");
    assert!(text.contains("cargo build --release -p tpmddn-cli --locked"));
    assert!(text.contains("tpmddn models install"));
    assert!(text.contains("ENTRYPOINT [\"tpmddn\"]"));
    let froms = text.lines().filter(|l| l.starts_with("FROM ")).count();
    assert!(froms >= 2, "multi-stage");
    // The model install step's flags exist.
    let models = help(&["models", "install"]).unwrap();
    assert!(models.contains("--dir"));
    let ignore = std::fs::read_to_string(root().join(".dockerignore")).unwrap();
    assert!(
        ignore.lines().any(|l| l.trim() == "target/"),
        "target/ stays out of the context"
    );
}

#[test]
fn every_manifest_parses_and_every_kustomization_resource_exists() {
    let deploy = root().join("deploy");
    let files = yaml_files(&deploy);
    assert!(!files.is_empty());
    let mut referenced = BTreeSet::new();
    let mut kustomizations = 0;
    for f in &files {
        let d = docs(f);
        assert!(!d.is_empty(), "{} is empty", f.display());
        if !f.ends_with("kustomization.yaml") {
            for doc in &d {
                assert!(
                    text(doc, &["apiVersion"]).is_some(),
                    "{}: apiVersion",
                    f.display()
                );
                assert!(!kind(doc).is_empty(), "{}: kind", f.display());
                assert!(!name(doc).is_empty(), "{}: metadata.name", f.display());
            }
            continue;
        }
        kustomizations += 1;
        let k = &d[0];
        assert_eq!(kind(k), "Kustomization", "{}", f.display());
        let dir = f.parent().unwrap();
        let mut paths = strings(k, &["resources"]);
        paths.extend(
            seq(k, &["patches"])
                .iter()
                .filter_map(|p| text(p, &["path"])),
        );
        paths.extend(strings(k, &["patchesStrategicMerge"]));
        for r in paths {
            let p = dir.join(&r);
            assert!(p.exists(), "{}: resource {r} does not exist", f.display());
            if p.is_dir() {
                assert!(
                    p.join("kustomization.yaml").is_file(),
                    "{}: {r} has no kustomization.yaml",
                    f.display()
                );
            }
            referenced.insert(p.canonicalize().unwrap());
        }
    }
    assert!(
        kustomizations >= 2,
        "deploy/base and deploy/overlays/cluster"
    );
    assert!(deploy.join("base/kustomization.yaml").is_file());
    assert!(deploy.join("overlays/cluster/kustomization.yaml").is_file());
    for f in &files {
        if !f.ends_with("kustomization.yaml") {
            assert!(
                referenced.contains(&f.canonicalize().unwrap()),
                "{} is in no kustomization",
                f.display()
            );
        }
    }
}

/// The labels of a workload's pod template.
fn pod_labels(d: &Value) -> BTreeMap<String, String> {
    at(d, &["spec", "template", "metadata", "labels"])
        .and_then(Value::as_mapping)
        .map(|m| {
            m.iter()
                .map(|(k, v)| (k.as_str().unwrap().into(), scalar(v).unwrap()))
                .collect()
        })
        .unwrap_or_default()
}

/// The named and numbered container ports of a workload.
fn container_ports(d: &Value) -> (BTreeSet<String>, BTreeSet<String>) {
    let mut names = BTreeSet::new();
    let mut numbers = BTreeSet::new();
    for c in seq(d, &["spec", "template", "spec", "containers"]) {
        for p in seq(c, &["ports"]) {
            if let Some(n) = text(p, &["name"]) {
                names.insert(n);
            }
            numbers.insert(text(p, &["containerPort"]).unwrap());
        }
    }
    (names, numbers)
}

fn selects(selector: &Value, labels: &BTreeMap<String, String>) -> bool {
    selector.as_mapping().is_some_and(|m| {
        !m.is_empty()
            && m.iter()
                .all(|(k, v)| labels.get(k.as_str().unwrap()).map(String::as_str) == v.as_str())
    })
}

#[test]
fn services_select_workloads_and_target_their_ports() {
    let base = base_docs();
    let workloads: Vec<&Value> = base
        .iter()
        .map(|(_, d)| d)
        .filter(|d| matches!(kind(d).as_str(), "Deployment" | "StatefulSet"))
        .collect();
    let names: BTreeSet<(String, String)> = base.iter().map(|(_, d)| (kind(d), name(d))).collect();
    for s in SERVICES {
        assert!(
            names.contains(&("Deployment".into(), s.into())),
            "no Deployment {s}"
        );
        assert!(
            names.contains(&("Service".into(), s.into())),
            "no Service {s}"
        );
    }
    assert!(names.contains(&("StatefulSet".into(), "postgres".into())));
    for (path, d) in &base {
        match kind(d).as_str() {
            "Service" => {
                let selector = at(d, &["spec", "selector"]).unwrap();
                let targets: Vec<&&Value> = workloads
                    .iter()
                    .filter(|w| selects(selector, &pod_labels(w)))
                    .collect();
                assert_eq!(
                    targets.len(),
                    1,
                    "{}: Service {} selects one workload",
                    path.display(),
                    name(d)
                );
                let (port_names, port_numbers) = container_ports(targets[0]);
                for p in seq(d, &["spec", "ports"]) {
                    let target = text(p, &["targetPort"])
                        .or_else(|| text(p, &["port"]))
                        .unwrap();
                    assert!(
                        port_names.contains(&target) || port_numbers.contains(&target),
                        "{}: Service {} targets port {target}, not a container port",
                        path.display(),
                        name(d)
                    );
                }
            }
            "Deployment" | "StatefulSet" => {
                let selector = at(d, &["spec", "selector", "matchLabels"]).unwrap();
                assert!(
                    selects(selector, &pod_labels(d)),
                    "{}: {} selects its pods",
                    path.display(),
                    name(d)
                );
                let (port_names, port_numbers) = container_ports(d);
                for c in seq(d, &["spec", "template", "spec", "containers"]) {
                    for probe in ["startupProbe", "readinessProbe", "livenessProbe"] {
                        if let Some(port) = text(c, &[probe, "grpc", "port"]) {
                            assert!(
                                port_numbers.contains(&port),
                                "{}: {probe} port {port}",
                                path.display()
                            );
                        }
                    }
                    assert!(
                        at(c, &["readinessProbe"]).is_some(),
                        "{}: readiness",
                        path.display()
                    );
                    assert!(
                        at(c, &["livenessProbe"]).is_some(),
                        "{}: liveness",
                        path.display()
                    );
                    assert!(
                        at(c, &["resources", "requests"]).is_some(),
                        "{}: resources",
                        path.display()
                    );
                    let image = text(c, &["image"]).unwrap();
                    if image.starts_with("tpmddn") {
                        let listen: u16 = strings(c, &["args"])
                            .iter()
                            .skip_while(|a| *a != "--listen")
                            .nth(1)
                            .and_then(|l| l.rsplit(':').next()?.parse().ok())
                            .unwrap_or_else(|| panic!("{}: --listen", path.display()));
                        assert!(port_numbers.contains(&listen.to_string()));
                        assert!(port_names.contains("grpc"));
                        let grpc_port = text(c, &["readinessProbe", "grpc", "port"]);
                        assert_eq!(
                            grpc_port,
                            Some(listen.to_string()),
                            "{}: gRPC readiness",
                            path.display()
                        );
                    }
                }
            }
            _ => {}
        }
    }
    // The overlay's autoscalers, patches and disruption budgets name base workloads.
    let overlay = root().join("deploy/overlays/cluster");
    let mut hpas = BTreeSet::new();
    for f in yaml_files(&overlay) {
        for d in docs(&f) {
            match kind(&d).as_str() {
                "HorizontalPodAutoscaler" => {
                    let target = text(&d, &["spec", "scaleTargetRef", "name"]).unwrap();
                    let k = text(&d, &["spec", "scaleTargetRef", "kind"]).unwrap();
                    assert!(
                        names.contains(&(k, target.clone())),
                        "{}: {target}",
                        f.display()
                    );
                    let min: u32 = text(&d, &["spec", "minReplicas"]).unwrap().parse().unwrap();
                    let max: u32 = text(&d, &["spec", "maxReplicas"]).unwrap().parse().unwrap();
                    assert!((1..=max).contains(&min), "{}", f.display());
                    hpas.insert(target);
                }
                "Deployment" => {
                    assert!(
                        names.contains(&("Deployment".into(), name(&d))),
                        "{}: patch of {}",
                        f.display(),
                        name(&d)
                    );
                    for c in seq(&d, &["spec", "template", "spec", "containers"]) {
                        assert_eq!(
                            text(c, &["name"]),
                            Some(name(&d)),
                            "{}: container name",
                            f.display()
                        );
                    }
                }
                "PodDisruptionBudget" => {
                    let selector = at(&d, &["spec", "selector", "matchLabels"]).unwrap();
                    assert!(
                        workloads.iter().any(|w| selects(selector, &pod_labels(w))),
                        "{}",
                        f.display()
                    );
                }
                _ => {}
            }
        }
    }
    for scaled in ["mapping", "decision", "planner"] {
        assert!(
            hpas.contains(scaled),
            "the cluster overlay autoscales {scaled}"
        );
    }
    let slow = docs_of(&overlay.join("hpa-slow-tempo.yaml"));
    let fast = docs_of(&overlay.join("hpa-fast-tempo.yaml"));
    assert_eq!(slow, ["decision", "mapping"], "slow tempo");
    assert_eq!(fast, ["planner"], "fast tempo");
}

#[test]
fn the_evaluators_call_the_simulators_trusted_listener_and_only_they_may() {
    for containers in [compose_containers(), k8s_containers()] {
        let sim = containers
            .iter()
            .find(|c| c.service == "simulator")
            .expect("a simulator container");
        let trusted = sim
            .trusted_port()
            .unwrap_or_else(|| panic!("{}: no --trusted-listen", sim.origin));
        assert_ne!(trusted, sim.listen_port(), "{}", sim.origin);
        let mut callers = BTreeSet::new();
        for c in &containers {
            let mut addrs = c.upstream_addrs();
            if let Some(url) = c.env.get("TPMDDN_SIMULATOR_URL") {
                addrs.push(url.trim_start_matches("http://").to_string());
            }
            for addr in addrs.iter().filter(|a| a.starts_with("simulator:")) {
                assert_eq!(
                    addr,
                    &format!("simulator:{trusted}"),
                    "{}: the evaluator reads ground truth: it calls the trusted listener",
                    c.origin
                );
                callers.insert(c.service.as_str());
            }
        }
        assert_eq!(
            callers,
            BTreeSet::from(["arena", "leaderboard", "orchestrator"]),
            "{}",
            sim.origin
        );
    }
    // Kubernetes: the Service exposes the trusted port, and a NetworkPolicy admits only the
    // evaluators' pods to it while the agent port and metrics stay open.
    let base = base_docs();
    let find = |k: &str, n: &str| {
        base.iter()
            .map(|(_, d)| d)
            .find(|d| kind(d) == k && name(d) == n)
            .unwrap_or_else(|| panic!("no {k} {n}"))
    };
    let deployment = find("Deployment", "simulator");
    let (port_names, _) = container_ports(deployment);
    assert!(port_names.contains("grpc-trusted"), "{port_names:?}");
    let service = find("Service", "simulator");
    assert!(
        seq(service, &["spec", "ports"])
            .iter()
            .any(|p| text(p, &["targetPort"]).as_deref() == Some("grpc-trusted")),
        "the simulator Service exposes grpc-trusted"
    );
    let policy = find("NetworkPolicy", "simulator");
    assert!(selects(
        at(policy, &["spec", "podSelector", "matchLabels"]).unwrap(),
        &pod_labels(deployment)
    ));
    let mut open_ports = BTreeSet::new();
    let mut trusted_from = BTreeSet::new();
    for rule in seq(policy, &["spec", "ingress"]) {
        let ports: BTreeSet<String> = seq(rule, &["ports"])
            .iter()
            .filter_map(|p| text(p, &["port"]))
            .collect();
        let from = seq(rule, &["from"]);
        if from.is_empty() {
            open_ports.extend(ports);
        } else if ports.contains("grpc-trusted") {
            for peer in from {
                let app = text(
                    peer,
                    &["podSelector", "matchLabels", "app.kubernetes.io/name"],
                )
                .expect("a pod selector by app name");
                trusted_from.insert(app);
            }
        }
    }
    assert!(
        !open_ports.contains("grpc-trusted") && !open_ports.contains("50057"),
        "the trusted port is open to everyone: {open_ports:?}"
    );
    assert!(open_ports.contains("grpc") && open_ports.contains("metrics"));
    assert_eq!(
        trusted_from,
        BTreeSet::from(["arena", "leaderboard", "orchestrator"].map(String::from))
    );
}

/// The sorted names of a file's documents.
fn docs_of(path: &Path) -> Vec<String> {
    let mut v: Vec<String> = docs(path).iter().map(name).collect();
    v.sort();
    v
}

#[test]
fn kubectl_kustomize_builds_both_when_kubectl_is_here() {
    for dir in ["deploy/base", "deploy/overlays/cluster"] {
        let out = match Command::new("kubectl")
            .args(["kustomize", dir])
            .current_dir(root())
            .output()
        {
            Ok(o) => o,
            Err(_) => {
                eprintln!("SKIPPED: no kubectl to run `kubectl kustomize {dir}`");
                return;
            }
        };
        assert!(
            out.status.success(),
            "kubectl kustomize {dir}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let built = String::from_utf8_lossy(&out.stdout);
        let docs: Vec<Value> = serde_norway::Deserializer::from_str(&built)
            .map(|d| Value::deserialize(d).unwrap())
            .filter(|d| !d.is_null())
            .collect();
        assert!(docs.len() >= 10, "{dir}: {} objects", docs.len());
        for d in &docs {
            assert!(
                kind(d) == "Namespace"
                    || text(d, &["metadata", "namespace"]).as_deref() == Some("tpmddn"),
                "{dir}: {} {} is outside the tpmddn namespace",
                kind(d),
                name(d)
            );
        }
    }
}

#[test]
fn every_command_is_a_serve_subcommand_with_its_flags_and_variables() {
    let mut all_help = String::new();
    let mut containers = compose_containers();
    containers.extend(k8s_containers());
    assert_eq!(
        containers
            .iter()
            .filter(|c| c.origin.contains("Deployment"))
            .count(),
        SERVICES.len()
    );
    for c in &containers {
        assert_eq!(
            c.args.first().map(String::as_str),
            Some("serve"),
            "{}",
            c.origin
        );
        assert!(SERVICES.contains(&c.service.as_str()), "{}", c.origin);
        let Some(h) = serve_help(&c.service) else {
            panic!("{}: `tpmddn serve {}` does not exist", c.origin, c.service);
        };
        for flag in c.args.iter().filter(|a| a.starts_with("--")) {
            assert!(
                h.contains(&format!("{flag} "))
                    || h.contains(&format!("{flag}\n"))
                    || h.contains(&format!("{flag}=")),
                "{}: `tpmddn serve {}` has no {flag}",
                c.origin,
                c.service
            );
        }
        if c.origin.starts_with("docker-compose") {
            for key in c.env.keys().filter(|k| k.starts_with("TPMDDN_")) {
                assert!(
                    h.contains(&format!("env: {key}")),
                    "{}: `tpmddn serve {}` reads no {key}",
                    c.origin,
                    c.service
                );
            }
        }
        if let Some(health) = &c.healthcheck {
            let args: Vec<&str> = health.iter().map(String::as_str).collect();
            let hh = help(&args[..1]).unwrap();
            for flag in args.iter().filter(|a| a.starts_with("--")) {
                assert!(
                    hh.contains(flag),
                    "{}: `tpmddn health` has no {flag}",
                    c.origin
                );
            }
        }
        all_help.push_str(&h);
    }
    // Every ConfigMap setting is read by some service (orchestrator-only ones aside while it is
    // missing).
    for (_, d) in base_docs() {
        if kind(&d) == "ConfigMap" {
            for key in at(&d, &["data"])
                .and_then(Value::as_mapping)
                .unwrap()
                .keys()
            {
                let key = key.as_str().unwrap();
                assert!(
                    all_help.contains(&format!("env: {key}")),
                    "the ConfigMap sets {key}, which no service reads"
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Running the containers' commands.

/// A started service, stopped (SIGTERM, then kill) when dropped.
struct Running {
    service: String,
    child: Child,
    addr: String,
    /// The simulator's trusted listener, when it has one.
    trusted: Option<String>,
    metrics: Option<String>,
    stderr: PathBuf,
}

impl Running {
    /// Stops the server with SIGTERM and asserts it exits cleanly.
    fn stop(mut self) {
        let pid = self.child.id().to_string();
        let _ = Command::new("kill").args(["-TERM", &pid]).status();
        let deadline = Instant::now() + Duration::from_secs(15);
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                assert!(
                    status.success(),
                    "{} exited with {status} on SIGTERM; stderr:\n{}",
                    self.service,
                    self.log()
                );
                return;
            }
            assert!(
                Instant::now() < deadline,
                "{} ignored SIGTERM",
                self.service
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn log(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        if matches!(self.child.try_wait(), Ok(None)) {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Starts `c` as written, but on 127.0.0.1 port 0, over the SQLite bank `db_url`, calling the
/// already started services by their addresses: `started` maps each `NAME:PORT` the files
/// use (a service's `--listen` and `--trusted-listen` ports) to where it really listens.
fn start(c: &Container, db_url: &str, started: &BTreeMap<String, String>, tmp: &Path) -> Running {
    let mut args = Vec::new();
    for (i, a) in c.args.iter().enumerate() {
        let prev = if i == 0 { "" } else { c.args[i - 1].as_str() };
        let a = match prev {
            "--listen" | "--http-listen" | "--metrics-listen" | "--trusted-listen" => {
                "127.0.0.1:0".to_string()
            }
            "--database-url" => db_url.to_string(),
            _ => match a.strip_prefix("http://") {
                Some(name_port) if started.contains_key(name_port) => {
                    format!("http://{}", started[name_port])
                }
                Some(name_port)
                    if started
                        .keys()
                        .any(|k| k.split(':').next() == name_port.split(':').next()) =>
                {
                    panic!(
                        "{}: calls {name_port}, a port that service does not listen on \
                         (it listens on {:?})",
                        c.origin,
                        started.keys().collect::<Vec<_>>()
                    )
                }
                _ => a.clone(),
            },
        };
        args.push(a);
    }
    let stderr = tmp.join(format!("{}.log", c.service));
    let mut command = Command::new(bin());
    command.args(&args);
    // Only the container's settings (the model directory aside, which CI may set).
    for (k, _) in std::env::vars() {
        if k.starts_with("TPMDDN_") && k != "TPMDDN_MODEL_DIR" {
            command.env_remove(k);
        }
    }
    // Any service that opens a memory bank opens this one, even without the variable.
    command.env("TPMDDN_DATABASE_URL", db_url);
    // The image's dataset is the repository's.
    command.env("TPMDDN_DATASET_DIR", root().join("data").join("tpmddn-v1"));
    for (k, v) in &c.env {
        let v = match k.as_str() {
            "TPMDDN_DATABASE_URL" => db_url.to_string(),
            "TPMDDN_LISTEN"
            | "TPMDDN_METRICS_LISTEN"
            | "TPMDDN_HTTP_LISTEN"
            | "TPMDDN_TRUSTED_LISTEN" => "127.0.0.1:0".to_string(),
            "TPMDDN_MODEL_DIR" | "TPMDDN_DATASET_DIR" => continue,
            _ => v.clone(),
        };
        command.env(k, v);
    }
    let mut child = command
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&stderr).unwrap())
        .spawn()
        .unwrap();
    let (tx, rx) = mpsc::channel();
    let stdout = child.stdout.take().unwrap();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let mut running = Running {
        service: c.service.clone(),
        child,
        addr: String::new(),
        trusted: None,
        metrics: None,
        stderr,
    };
    let wants_metrics =
        c.env.contains_key("TPMDDN_METRICS_LISTEN") || c.flag("--metrics-listen").is_some();
    let wants_trusted =
        c.env.contains_key("TPMDDN_TRUSTED_LISTEN") || c.flag("--trusted-listen").is_some();
    let grpc_prefix = format!("{} listening on ", c.service);
    let metrics_prefix = format!("{} metrics listening on ", c.service);
    let trusted_prefix = format!("{} trusted listening on ", c.service);
    let deadline = Instant::now() + Duration::from_secs(90);
    while running.addr.is_empty()
        || (wants_metrics && running.metrics.is_none())
        || (wants_trusted && running.trusted.is_none())
    {
        let left = deadline.saturating_duration_since(Instant::now());
        match rx.recv_timeout(left) {
            Ok(line) => {
                if let Some(a) = line.strip_prefix(&grpc_prefix) {
                    running.addr = a.trim().to_string();
                } else if let Some(a) = line.strip_prefix(&metrics_prefix) {
                    running.metrics = Some(a.trim().to_string());
                } else if let Some(a) = line.strip_prefix(&trusted_prefix) {
                    running.trusted = Some(a.trim().to_string());
                }
            }
            Err(_) => panic!(
                "{}: no `{grpc_prefix}ADDR`{} line on stdout; stderr:\n{}",
                c.origin,
                if wants_metrics { " and metrics" } else { "" },
                running.log()
            ),
        }
    }
    running
}

/// `GET http://addr/metrics`: the status line and the body.
fn scrape(addr: &str) -> (String, String) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    write!(
        s,
        "GET /metrics HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut response = String::new();
    s.read_to_string(&mut response).unwrap();
    let (head, body) = response.split_once("\r\n\r\n").unwrap_or((&response, ""));
    (
        head.lines().next().unwrap_or_default().to_string(),
        body.to_string(),
    )
}

/// Runs `containers` (upstreams first), checks each one's healthcheck (or probe) and metrics,
/// then stops them.
fn run_all(containers: &[Container]) {
    let tmp = tempfile::tempdir().unwrap();
    // The Postgres of the memory-bank suite when there is one (CI), else a SQLite file.
    let db_url = std::env::var("DATABASE_URL")
        .ok()
        .filter(|u| u.starts_with("postgres://") || u.starts_with("postgresql://"))
        .unwrap_or_else(|| {
            format!(
                "sqlite://{}?mode=rwc",
                tmp.path().join("memory.db").display()
            )
        });
    eprintln!("memory bank: {}", tpmddn_memory::redact_url(&db_url));
    let model = model_installed();
    let mut order: Vec<&Container> = Vec::new();
    let mut pending: Vec<&Container> = containers.iter().collect();
    while !pending.is_empty() {
        let before = pending.len();
        pending.retain(|c| {
            let ready = c.upstreams().iter().all(|u| {
                order.iter().any(|o| &o.service == u) || !containers.iter().any(|o| &o.service == u)
            });
            if ready {
                order.push(c);
            }
            !ready
        });
        assert!(
            pending.len() < before,
            "a dependency cycle among {pending:?}"
        );
    }
    assert!(
        model || std::env::var_os("CI").is_none(),
        "CI must install the embedded reasoner's model (`tpmddn models install`)"
    );
    let mut started: BTreeMap<String, String> = BTreeMap::new();
    let mut skipped: Vec<String> = Vec::new();
    let mut running = Vec::new();
    for c in order {
        // Without the model the decision service cannot start, nor anything that needs it.
        let needs_skipped = c.upstreams().iter().any(|u| skipped.contains(u));
        if (c.service == "decision" && !model) || needs_skipped {
            eprintln!(
                "SKIPPED {}: the embedded reasoner's model is not installed (`tpmddn models install`)",
                c.origin
            );
            skipped.push(c.service.clone());
            continue;
        }
        let r = start(c, &db_url, &started, tmp.path());
        // The healthcheck as written, at the printed address.
        let mut health: Vec<String> = match (&c.healthcheck, &c.probe_service) {
            (Some(h), _) => h.clone(),
            (None, Some(service)) => vec![
                "health".into(),
                "--addr".into(),
                String::new(),
                "--service".into(),
                service.clone(),
            ],
            (None, None) => vec!["health".into(), "--addr".into(), String::new()],
        };
        if let Some(i) = health.iter().position(|a| a == "--addr") {
            health[i + 1] = r.addr.clone();
        }
        let out = Command::new(bin()).args(&health).output().unwrap();
        assert!(
            out.status.success(),
            "{}: `tpmddn {}` failed: {}{}\nserver stderr:\n{}",
            c.origin,
            health.join(" "),
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr),
            r.log()
        );
        // SERVING, then the memory bank of the services that have one.
        let said = String::from_utf8_lossy(&out.stdout);
        assert_eq!(said.lines().next(), Some("SERVING"), "{said}");
        assert!(
            said.lines()
                .skip(1)
                .all(|l| l.starts_with("memory bank bank-")),
            "{said}"
        );
        if let Some(m) = &r.metrics {
            let (status, body) = scrape(m);
            assert!(status.contains(" 200 "), "{}: /metrics: {status}", c.origin);
            assert!(
                body.contains("# TYPE tpmddn_grpc_requests_total counter"),
                "{}: {body}",
                c.origin
            );
        }
        eprintln!(
            "{}: serving on {} (metrics {:?})",
            c.origin, r.addr, r.metrics
        );
        started.insert(format!("{}:{}", c.service, c.listen_port()), r.addr.clone());
        if let (Some(port), Some(addr)) = (c.trusted_port(), &r.trusted) {
            started.insert(format!("{}:{port}", c.service), addr.clone());
        }
        running.push(r);
    }
    assert!(
        running.len() >= 3,
        "simulator, mapping and planner at least"
    );
    // Downstream first, as a cluster would drain.
    while let Some(r) = running.pop() {
        r.stop();
    }
}

#[test]
fn compose_services_start_answer_health_and_metrics_and_stop() {
    run_all(&compose_containers());
}

#[test]
fn kubernetes_containers_start_answer_their_probes_and_stop() {
    run_all(&k8s_containers());
}

#[test]
fn metrics_count_calls_per_service_method_and_code() {
    let tmp = tempfile::tempdir().unwrap();
    let c = Container {
        origin: "serve mapping with --metrics-listen".into(),
        service: "mapping".into(),
        args: [
            "serve",
            "mapping",
            "--listen",
            "0",
            "--metrics-listen",
            "0",
            "--database-url",
            "replaced",
        ]
        .map(String::from)
        .to_vec(),
        env: BTreeMap::new(),
        healthcheck: None,
        probe_service: None,
    };
    let db_url = format!("sqlite://{}?mode=rwc", tmp.path().join("m.db").display());
    let r = start(&c, &db_url, &BTreeMap::new(), tmp.path());
    let rt = tokio::runtime::Runtime::new().unwrap();
    let result = rt.block_on(async {
        use tpmddn_core::perception::Mapper;
        let client = tpmddn_proto::mapping::MappingClient::connect(&r.addr)
            .await
            .unwrap();
        client.objects("no-such-episode", &[]).await
    });
    let code = match &result {
        Ok(_) => "Ok".to_string(),
        Err(e) => format!("{:?}", tpmddn_proto::status_from_error(e).code()),
    };
    let (status, body) = scrape(r.metrics.as_deref().unwrap());
    assert!(status.contains(" 200 "), "{status}");
    let line = format!(
        "tpmddn_grpc_requests_total{{service=\"tpmddn.v1.Mapping\",method=\"ListObjects\",code=\"{code}\"}} 1"
    );
    assert!(body.lines().any(|l| l == line), "no `{line}` in\n{body}");
    assert!(body.contains(
        "tpmddn_grpc_request_seconds_total{service=\"tpmddn.v1.Mapping\",method=\"ListObjects\""
    ));
    // Health and reflection are not counted.
    assert!(!body.contains("grpc.health"), "{body}");
    r.stop();
}
