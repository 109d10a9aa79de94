//! Every example plan in deploy/faults/ and every example line of bus/FAULTS.md parses and
//! validates, so the documentation and the `sbw faults` matrix cannot drift from the schema.

use std::path::Path;

use sbw_bus::FaultPlan;

#[test]
fn deploy_fault_plans_parse() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/faults");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).expect("deploy/faults") {
        let path = entry.unwrap().path();
        // matrix.toml is the `sbw faults` matrix, not a plan (deploy/src/faults/matrix.rs).
        if path.extension().is_some_and(|e| e == "toml") && !path.ends_with("matrix.toml") {
            let text = std::fs::read_to_string(&path).unwrap();
            if let Err(e) = FaultPlan::from_toml(&text) {
                panic!("{}: {e}", path.display());
            }
            n += 1;
        }
    }
    assert!(n >= 4, "only {n} plans in {}", dir.display());
}

#[test]
fn faults_md_examples_parse() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("FAULTS.md");
    let text = std::fs::read_to_string(path).unwrap();
    let mut n = 0;
    for line in text.lines().filter(|l| l.starts_with("fault = [{")) {
        let line = line.split(" #").next().unwrap();
        let plan = format!("[[topic]]\nmatch = \"sensor\"\n{line}");
        if let Err(e) = FaultPlan::from_toml(&plan) {
            panic!("{line}: {e}");
        }
        n += 1;
    }
    assert!(n >= 11, "{n} examples");
}
